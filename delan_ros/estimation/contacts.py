"""Synthetic contacts for checking collision detection, and detection scoring (delay, misses, false
alarms). Free motion: a smooth multi-sine per joint; contacts: force pulses of a given magnitude in
random directions on the flange; currents from the nominal RNEA (``RobotModel.rnea`` with the
wrench) plus white sensor noise."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from delan_ros.robot.model import RobotModel


@dataclass
class Contact:
    """One injected contact: start/end stamps [ns], force vector in base [N]."""

    start_ns: int
    end_ns: int
    force_base: np.ndarray


@dataclass
class ContactData:
    """A synthetic run: arrays (N, 6) in CONTRACT joint order, stamps [ns], the injected contacts."""

    stamps: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    current: np.ndarray
    wrench: np.ndarray  # true environment wrench on the flange, tool0
    contacts: list[Contact] = field(default_factory=list)


def free_motion(robot: RobotModel, duration_s: float, rate_hz: float, rng: np.random.Generator,
                amplitude: float = 0.6, max_freq_hz: float = 0.4,
                start_s: float = 1.0) -> tuple[np.ndarray, ...]:
    """Stamps [ns] and q, qd, qdd (N, 6) of a multi-sine around a mid pose (analytic derivatives)."""
    n = int(round(duration_s * rate_hz))
    t = np.arange(n) / rate_hz
    home = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    q, qd, qdd = (np.tile(home, (n, 1)) if k == 0 else np.zeros((n, 6)) for k in range(3))
    for j in range(6):
        for _ in range(3):
            f = rng.uniform(0.05, max_freq_hz)
            a = amplitude / 3 * rng.uniform(0.5, 1.0)
            w, ph = 2 * np.pi * f, rng.uniform(0, 2 * np.pi)
            q[:, j] += a * np.sin(w * t + ph)
            qd[:, j] += a * w * np.cos(w * t + ph)
            qdd[:, j] -= a * w * w * np.sin(w * t + ph)
    stamps = (np.round((start_s + t) * 1e9)).astype(np.int64)
    return stamps, q, qd, qdd


def synthesize(robot: RobotModel, duration_s: float, *, rate_hz: float = 500.0, n_contacts: int = 0,
               force_n: float = 10.0, contact_s: float = 0.2, rise_s: float = 0.005,
               current_noise: float = 0.05, velocity_noise: float = 2e-4, seed: int = 0,
               quiet_s: float = 1.0) -> ContactData:
    """A free-motion run with ``n_contacts`` force pulses of ``force_n`` N (random directions).

    Args:
        robot: nominal model generating the currents (payload/gravity as set on it).
        duration_s: length [s]; rate_hz: sample rate [Hz].
        n_contacts: pulses spread evenly after ``quiet_s``; each lasts ``contact_s`` with a
            ``rise_s`` linear onset.
        current_noise: white noise std on currents [A]; velocity_noise: on qd [rad/s].
    """
    rng = np.random.default_rng(seed)
    stamps, q, qd, qdd = free_motion(robot, duration_s, rate_hz, rng)
    n = stamps.shape[0]
    t = (stamps - stamps[0]) * 1e-9
    force = np.zeros((n, 3))
    contacts = []
    if n_contacts:
        slots = np.linspace(quiet_s, duration_s - contact_s - 0.3, n_contacts)
        for t0 in slots:
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            shape = np.clip((t - t0) / rise_s, 0, 1) * (t < t0 + contact_s)
            force += shape[:, None] * (force_n * d)
            contacts.append(Contact(int(stamps[0] + t0 * 1e9), int(stamps[0] + (t0 + contact_s) * 1e9),
                                    force_n * d))
    rot = robot.pose_batch(q).rotation
    wrench = np.zeros((n, 6))
    wrench[:, :3] = np.einsum("nji,nj->ni", rot, force)  # R^T f: base -> tool0
    tau = robot.rnea_batch(q, qd, qdd, wrench)
    current = robot.current(tau) + rng.normal(size=(n, 6)) * current_noise
    qd_meas = qd + rng.normal(size=(n, 6)) * velocity_noise
    return ContactData(stamps, q, qd_meas, qdd, current, wrench, contacts)


def score_detection(stamps: np.ndarray, flags: np.ndarray, contacts: list[Contact], *,
                    max_delay_s: float = 0.03, after_s: float = 0.3) -> dict[str, Any]:
    """Detection delay per contact, missed contacts and false alarms.

    A contact is detected when the flag rises in [start, start + max_delay_s]; a rising edge outside
    every [start, end + after_s] window is a false alarm.
    """
    flags = np.asarray(flags, dtype=bool)
    rises = np.flatnonzero(flags & ~np.concatenate([[False], flags[:-1]]))
    rise_ns = stamps[rises]
    delays: list[float | None] = []
    for c in contacts:
        on = np.flatnonzero(flags & (stamps >= c.start_ns) & (stamps <= c.end_ns + after_s * 1e9))
        delays.append(None if on.size == 0 else float((stamps[on[0]] - c.start_ns) * 1e-9))
    missed = [i for i, d in enumerate(delays) if d is None or d > max_delay_s]
    false = [int(r) for r in rise_ns
             if not any(c.start_ns <= r <= c.end_ns + after_s * 1e9 for c in contacts)]
    hit = [d for d in delays if d is not None]
    return {"contacts": len(contacts), "detected": len(contacts) - len(missed),
            "missed": len(missed), "false_alarms": len(false), "false_alarm_stamps_ns": false,
            "delay_s": delays,
            "delay_max_s": max(hit) if hit else None,
            "delay_mean_s": float(np.mean(hit)) if hit else None,
            "samples": int(stamps.shape[0])}


def score_simulator_folder(folder: str | Path, config: Any, *, min_force: float = 10.0,
                           min_torque: float = 5.0, max_delay_s: float = 0.03) -> dict[str, Any]:
    """Score detection on the bags + truth.json written by ``delan simulate`` (delan_ros/sim).

    Contacts are the truth's force pulses (``starts_s``, ``widths_s``, ``peaks_n``, base frame at
    the flange) with a peak of at least ``min_force`` N that load some joint with at least
    ``min_torque`` N m (J_v(q)^T F at the pulse's middle: a push along a singular direction makes
    no joint torque, and no current-based method can see it); the others are neither required nor
    counted as false alarms (``weak_pulses``).

    Args:
        folder: output folder of ``delan simulate``.
        config: an :class:`~delan_ros.estimation.core.EstimatorConfig` (rate_hz from the truth).
    Returns:
        Totals over the folder: contacts, detected, missed, false_alarms, delays.
    """
    import json
    from dataclasses import replace

    from delan_ros.data.bags import read_bag
    from delan_ros.estimation.core import EstimatorCore, make_model

    folder = Path(folder)
    truth = json.loads((folder / "truth.json").read_text())
    robot = truth["config"]["robot"]
    # the nominal model is the simulator's exact model: detection on whatever the params file says
    config = replace(config, rate_hz=float(truth["rate_hz"]), collision_without_model=True)
    totals: dict[str, Any] = {"recordings": 0, "seconds": 0.0, "contacts": 0, "detected": 0,
                              "missed": 0, "false_alarms": 0, "weak_pulses": 0}
    delays: list[float] = []
    for entry in truth["recordings"]:
        rec = read_bag(folder / entry["file"], robot=robot)
        force = entry.get("force", {})
        core = EstimatorCore(make_model("nominal", robot), config)
        strong, weak = [], []
        for t0, width, peak in zip(force.get("starts_s", []), force.get("widths_s", []),
                                   force.get("peaks_n", [])):
            start = int(rec.stamps[0] + float(t0) * 1e9)
            c = Contact(start, int(start + float(width) * 1e9), np.asarray(peak, dtype=float))
            mid = min(int(np.searchsorted(rec.stamps, (c.start_ns + c.end_ns) // 2)), len(rec) - 1)
            jv = core.robot.jacobian_batch(rec.q[mid:mid + 1])[0, :3, :]
            loads = float(np.abs(jv.T @ np.asarray(peak, dtype=float)[:3]).max())
            (strong if np.linalg.norm(peak) >= min_force and loads >= min_torque
             else weak).append(c)
        out = core.process_batch(rec.stamps, rec.q, rec.qd, rec.current)
        scored = score_detection(rec.stamps, out.collision, strong, max_delay_s=max_delay_s)
        everything = score_detection(rec.stamps, out.collision, strong + weak,
                                     max_delay_s=max_delay_s)
        totals["recordings"] += 1
        totals["seconds"] += float(rec.t[-1])
        totals["weak_pulses"] += len(weak)
        for key in ("contacts", "detected", "missed"):
            totals[key] += scored[key]
        totals["false_alarms"] += everything["false_alarms"]
        delays += [d for d in scored["delay_s"] if d is not None and d <= max_delay_s]
    totals["delay_ms_p50"] = float(np.median(delays) * 1e3) if delays else None
    totals["delay_ms_max"] = float(max(delays) * 1e3) if delays else None
    totals["preset"] = truth["config"].get("preset")
    totals["scenario"] = truth["config"].get("scenario")
    return totals


def push_schedule(t: np.ndarray, rng: np.random.Generator, force: float, *, first_s=(1.0, 2.0),
                  gap_s=(3.0, 5.0), duration_s=(0.3, 0.8), after_s: float = 0.3) -> list[dict]:
    """Smooth pushes for real runs: start (first one ``first_s`` after t[0], then ``gap_s``
    apart), duration, force vector in base [N] (|F| = ``force``, direction uniform on the sphere)."""
    pushes, t0 = [], float(t[0]) + rng.uniform(*first_s)
    while True:
        dur = rng.uniform(*duration_s)
        if t0 + dur + after_s > t[-1]:
            return pushes
        d = rng.normal(size=3)
        pushes.append({"start": t0, "duration": dur, "force": force * d / np.linalg.norm(d)})
        t0 += dur + rng.uniform(*gap_s)


def push_profile(t: np.ndarray, pushes: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """Force (N, 3) in base and the shape (N,) in [0, 1]: a raised cosine per push."""
    f, shape = np.zeros((t.size, 3)), np.zeros(t.size)
    for p in pushes:
        u = (t - p["start"]) / p["duration"]
        s = np.where((u >= 0) & (u <= 1), 0.5 * (1 - np.cos(2 * np.pi * u)), 0.0)
        f += s[:, None] * p["force"]
        shape = np.maximum(shape, s)
    return f, shape


def add_push(robot: RobotModel, q: np.ndarray, current: np.ndarray, force_base: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured currents with a force at tool0 added (-J^T F / gain: the torque the push takes off
    the motors), the tool0 wrench (N, 6) and J^T F (N, 6)."""
    rot = robot.pose_batch(q).rotation
    wrench = np.zeros((q.shape[0], 6))
    wrench[:, :3] = np.einsum("nji,nj->ni", rot, force_base)  # R^T f: base -> tool0
    tau = robot.wrench_torque_batch(q, wrench)
    return current - tau / robot.drive_gain, wrench, tau
