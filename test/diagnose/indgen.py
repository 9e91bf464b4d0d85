"""An independent generator of measured-like currents for the diagnosis suite (test-only).

Written from the formulas of CONTRACT section 6 and nothing else: it does not call
``delan_ros.sim.effects`` (nor the closed loop). Rigid-body torque comes from Pinocchio's RNEA on a
*copy* of the Pinocchio model (payload added as a body inertia, gravity rotated with scipy);
friction, rotor inertia, gain and offset terms are written out here; a delay is produced by
evaluating the analytic trajectory at ``t - d`` (no interpolation); Coulomb friction with memory
(Dahl) by backward-Euler steps of its differential equation along the analytic path sampled at
2.5 kHz or finer (not the catalogue's exact exponential steps). Trajectories: Fourier series
and point-to-point quintic moves with dwells; measurements: positions quantised to 1e-4 rad,
velocities as the encoder's, accelerations as the data layer computes them (zero-phase low-pass
of the velocities, then central differences), white
or coloured (AR(1)) current noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from delan_ros.data.datasets import joint_accelerations
from delan_ros.diagnose.data import DiagnoseData
from delan_ros.robot import load_robot

Q_HOME = np.array([0.2, -1.5, 1.3, -1.4, -1.6, 0.3])
SPAN = np.array([1.0, 0.55, 0.75, 1.0, 1.0, 1.3])  # [rad] motion range around home
QUANTUM = 1e-4  # [rad] position resolution of the logs
SMOOTH = 0.01  # [rad/s] tanh(qd / 0.01)
PAYLOAD_RATING = {"ur3": 3.0, "ur5": 5.0, "ur10": 10.0, "ur3e": 3.0, "ur5e": 5.0, "ur10e": 12.5,
                  "ur16e": 16.0, "ur15": 15.0, "ur20": 20.0, "ur30": 30.0}

Motion = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


# -- trajectories (analytic q, qd, qdd at any time) ---------------------------------------------
def fourier(rng: np.random.Generator, period: float) -> Motion:
    """Band-limited Fourier series, base frequency 1 / period, 3-6 harmonics per joint."""
    nh = int(rng.integers(3, 7))
    w = 2 * np.pi / period * np.arange(1, nh + 1)
    a = rng.normal(size=(6, nh)) / np.arange(1, nh + 1)
    b = rng.normal(size=(6, nh)) / np.arange(1, nh + 1)
    scale = SPAN / (np.abs(a).sum(1) + np.abs(b).sum(1))
    a, b = a * scale[:, None], b * scale[:, None]

    def motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
        q = Q_HOME + s @ a.T + c @ b.T
        qd = (c * w) @ a.T - (s * w) @ b.T
        qdd = -(s * w ** 2) @ a.T - (c * w ** 2) @ b.T
        return q, qd, qdd
    return motion


def point_to_point(rng: np.random.Generator, duration: float) -> Motion:
    """Rest-to-rest quintic moves between random waypoints with dwells, as in a pick-and-place cell:
    moves of 0.8-3 s in which a random subset of the joints moves (the others hold), each followed
    by a dwell of 0.3-2 s (all joints at rest) with probability 0.6."""
    knots: list[list[float]] = [[0.0] for _ in range(6)]
    goals: list[list[float]] = [[float(Q_HOME[j])] for j in range(6)]
    t = 0.0
    while t < duration + 5:
        length = float(rng.uniform(0.8, 3.0))
        moving = rng.random(6) < 0.6
        moving[int(rng.integers(6))] = True
        t += length
        for j in range(6):
            knots[j].append(t)
            goals[j].append(float(Q_HOME[j] + rng.uniform(-1, 1) * SPAN[j]) if moving[j]
                            else goals[j][-1])
        if rng.random() < 0.6:  # dwell: every joint at rest
            t += float(rng.uniform(0.3, 2.0))
            for j in range(6):
                knots[j].append(t)
                goals[j].append(goals[j][-1])
    knots_a = [np.array(ts) for ts in knots]
    goals_a = [np.array(qs) for qs in goals]

    def motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, qd, qdd = (np.empty((t.size, 6)) for _ in range(3))
        for j in range(6):
            ts, qs = knots_a[j], goals_a[j]
            k = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ts.size - 2)
            h = ts[k + 1] - ts[k]
            s = np.clip((t - ts[k]) / h, 0.0, 1.0)
            dq = qs[k + 1] - qs[k]
            q[:, j] = qs[k] + dq * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
            qd[:, j] = dq * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / h
            qdd[:, j] = dq * (60 * s - 180 * s ** 2 + 120 * s ** 3) / h ** 2
        return q, qd, qdd
    return motion


# -- the arm under effects ----------------------------------------------------------------------
class Arm:
    """A UR type with hidden effects, evaluated from the CONTRACT section 6 formulas."""

    def __init__(self, robot: str, effects: dict[str, dict[str, Any]]) -> None:
        nominal = load_robot(robot)
        self.name = robot
        self.gain = np.array(nominal.drive_gain, dtype=float)
        self.nominal = pin.Model(nominal.model)
        self.true = pin.Model(nominal.model)
        self.effects = effects
        if "payload" in effects:
            p = effects["payload"]
            frame = self.true.frames[nominal.tool0_id]
            body = pin.Inertia(float(p["mass"]), np.asarray(p.get("com", np.zeros(3)), dtype=float),
                               np.zeros((3, 3)))
            self.true.inertias[frame.parent] = self.true.inertias[frame.parent] + frame.placement.act(body)
        if "gravity_tilt" in effects:
            p = effects["gravity_tilt"]
            axis = np.asarray(p["axis"], dtype=float)
            rot = Rotation.from_rotvec(axis / np.linalg.norm(axis) * float(p["angle_rad"]))
            self.true.gravity = pin.Motion(rot.apply(self.nominal.gravity.linear), np.zeros(3))

    @staticmethod
    def _rnea(model: pin.Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        data = model.createData()
        return np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(q.shape[0])])

    def current(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                memory: np.ndarray | None = None) -> np.ndarray:
        """Noise-free motor current (N, 6) [A] at the given (true) states (``memory``: the Dahl
        friction torque (N, 6) along the path, see :func:`dahl_along`)."""
        e = self.effects
        tau = self._rnea(self.true, q, qd, qdd)
        if memory is not None:
            tau = tau + memory
        sgn = np.tanh(qd / SMOOTH)
        if "viscous_friction" in e:
            tau = tau + np.asarray(e["viscous_friction"]["b"]) * qd
        if "coulomb_friction" in e:
            tau = tau + np.asarray(e["coulomb_friction"]["c"]) * sgn
        if "asymmetric_coulomb" in e:
            tau_nom = self._rnea(self.nominal, q, qd, qdd)
            drive = qd * tau_nom >= 0
            level = np.where(drive, np.asarray(e["asymmetric_coulomb"]["t_dir"]),
                             np.asarray(e["asymmetric_coulomb"]["t_rev"]))
            tau = tau + level * sgn
        if "stribeck" in e:
            p = e["stribeck"]
            c, s = np.asarray(p["c"]), np.asarray(p["s"])
            tau = tau + (c + (s - c) * np.exp(-(qd / float(p["v_s"])) ** 2)) * sgn
        if "rotor_inertia" in e:
            tau = tau + np.asarray(e["rotor_inertia"]["inertia"]) * qdd
        gain = np.asarray(e["drive_gain_error"]["gain"]) if "drive_gain_error" in e else self.gain
        i = tau / gain
        if "current_offset" in e:
            i = i + np.asarray(e["current_offset"]["offset"])
        return i


def dahl_along(motion: Motion, t: np.ndarray, c: np.ndarray, x0: np.ndarray, sub: int = 20
               ) -> np.ndarray:
    """Dahl friction (N, 6) [N m] at the times t (uniform), F = 0 at t[0]: dF/dq = (c / x0)
    (1 - F sign(dq) / c) integrated by backward Euler, F_new = (F + s c u) / (1 + u) with
    u = |dq| / x0, over ``sub`` steps of the analytic path per sample."""
    dt = (t[1] - t[0]) / sub
    fine = t[0] + np.arange((t.size - 1) * sub + 1) * dt
    q, _, _ = motion(fine)
    c, x0 = np.asarray(c, dtype=float), np.asarray(x0, dtype=float)
    f = np.zeros(6)
    out = np.zeros((t.size, 6))
    for k in range(1, fine.size):
        dq = q[k] - q[k - 1]
        u = np.abs(dq) / x0
        f = (f + np.sign(dq) * c * u) / (1.0 + u)
        if k % sub == 0:
            out[k // sub] = f
    return out


@dataclass
class Recording:
    """Generated data plus the truth."""

    data: DiagnoseData
    clean: np.ndarray  # (N, 6) noise-free currents [A]
    nominal: np.ndarray  # (N, 6) nominal-model currents at the measured states [A]
    noise: float
    effects: dict[str, dict[str, Any]] = field(default_factory=dict)


def record(robot: str, effects: dict[str, dict[str, Any]], seed: int, *, rate: float = 125.0,
           duration: float = 60.0, n_traj: int = 2, family: str = "fourier", noise: float = 0.02,
           coloured: bool = False) -> Recording:
    """Measured-like recordings of ``robot`` with hidden ``effects`` (see the module doc)."""
    rng = np.random.default_rng(seed)
    arm = Arm(robot, effects)
    delay = float(effects.get("time_delay", {}).get("delay_s", 0.0))
    parts = []
    for k in range(n_traj):
        motion = fourier(rng, float(rng.uniform(10, 20))) if family == "fourier" \
            else point_to_point(rng, duration)
        t = np.arange(int(duration * rate)) / rate
        q, qd, _ = motion(t)
        memory = None
        if "friction_memory" in effects:
            p = effects["friction_memory"]
            memory = dahl_along(motion, t - delay, p["c"], p["x0"], sub=max(4, int(2500 / rate)))
        i_true = arm.current(*motion(t - delay), memory=memory)
        qm = np.round(q / QUANTUM) * QUANTUM
        qdd = joint_accelerations(np.round(t * 1e9).astype(np.int64), qd)  # as the data layer does
        if coloured:
            rho = float(rng.uniform(0.5, 0.9))
            white = rng.normal(0, noise * np.sqrt(1 - rho ** 2), (t.size + 200, 6))
            eps = np.zeros_like(white)
            for n in range(1, white.shape[0]):
                eps[n] = rho * eps[n - 1] + white[n]
            eps = eps[200:]
        else:
            eps = rng.normal(0, noise, (t.size, 6))
        nominal = Arm._rnea(arm.nominal, qm, qd, qdd) / arm.gain
        parts.append((t, qm, qd, qdd, i_true + eps, i_true, nominal, k))
    cat = [np.concatenate([p[m] for p in parts]) for m in range(7)]
    stamps = np.round(cat[0] * 1e9).astype(np.int64)
    traj = np.concatenate([np.full(p[0].size, p[7]) for p in parts])
    data = DiagnoseData(q=cat[1], qd=cat[2], qdd=cat[3], current=cat[4], stamps=stamps,
                        trajectory=traj, sources=[f"{family}{k}" for k in range(n_traj)],
                        rate_hz=rate)
    return Recording(data=data, clean=cat[5], nominal=cat[6], noise=noise, effects=effects)


# -- random effects -----------------------------------------------------------------------------
def _joints(rng: np.random.Generator, pool: tuple[int, ...] = tuple(range(6)), most: int = 3
            ) -> list[int]:
    k = int(rng.integers(1, min(most, len(pool)) + 1))
    return sorted(int(j) for j in rng.choice(pool, k, replace=False))


def _sized(rng: np.random.Generator, unit_rms: np.ndarray, joints: list[int], noise: float,
           lo: float = 5.0, hi: float = 40.0) -> np.ndarray:
    """Per-joint values whose current RMS is log-uniform in [lo, hi] noise std on ``joints``."""
    out = np.zeros(6)
    snr = np.exp(rng.uniform(np.log(lo), np.log(hi), len(joints)))
    out[joints] = snr * noise / np.maximum(unit_rms[joints], 1e-12)
    return out


def random_effect(name: str, rng: np.random.Generator, robot: str, probe: Recording,
                  noise: float) -> tuple[dict[str, Any], list[int] | None]:
    """Parameters of ``name`` at a random, visible size (a few to 40 noise std) on random joints.

    ``probe``: an effect-free recording of the same motion (its states size the per-joint terms).
    Returns (parameters, joints), joints None for shared effects.
    """
    d = probe.data
    gain = np.array(load_robot(robot).drive_gain)
    rms = lambda x: np.sqrt(np.mean(x ** 2, axis=0))  # noqa: E731
    sgn = np.tanh(d.qd / SMOOTH)
    if name == "viscous_friction":
        j = _joints(rng)
        return {"b": _sized(rng, rms(d.qd / gain), j, noise)}, j
    if name == "coulomb_friction":
        j = _joints(rng)
        return {"c": _sized(rng, rms(sgn / gain), j, noise)}, j
    if name == "asymmetric_coulomb":
        j = _joints(rng)
        t_dir = _sized(rng, rms(sgn / gain), j, noise, 8.0, 40.0)
        return {"t_dir": t_dir, "t_rev": t_dir * rng.uniform(0.2, 0.6, 6)}, j
    if name == "stribeck":
        j = _joints(rng)
        c = _sized(rng, rms(sgn / gain), j, noise, 6.0, 30.0)
        return {"c": c, "s": c * rng.uniform(1.8, 3.0, 6), "v_s": float(rng.uniform(0.05, 0.2))}, j
    if name == "friction_memory":  # held +-c at standstill: sized by c / gain, x0 per joint
        j = _joints(rng)
        x0 = np.full(6, float(np.exp(rng.uniform(np.log(0.002), np.log(0.03)))))
        c = _sized(rng, 1.0 / gain, j, noise, 6.0, 30.0)
        # the further joints' own x0 drawn after c: the first joint's x0 and every c as before
        x0[j[1:]] = np.exp(rng.uniform(np.log(0.002), np.log(0.03), len(j) - 1))
        return {"c": c, "x0": x0}, j
    if name == "rotor_inertia":
        j = _joints(rng)
        return {"inertia": _sized(rng, rms(d.qdd / gain), j, noise)}, j
    if name == "current_offset":
        j = _joints(rng)
        rated = np.asarray(load_robot(robot).params.max_torque) / gain
        offset = np.minimum(_sized(rng, np.ones(6), j, noise), 0.1 * rated)
        return {"offset": offset * rng.choice([-1.0, 1.0], 6)}, j
    if name == "drive_gain_error":
        strong = tuple(int(k) for k in np.flatnonzero(rms(probe.nominal) > 25 * noise))
        j = _joints(rng, pool=strong or (1,), most=2)
        factor = np.ones(6)
        factor[j] = rng.uniform(1.1, 1.3, len(j)) ** rng.choice([-1.0, 1.0], len(j))
        return {"gain": gain * factor}, j
    if name == "payload":
        rating = PAYLOAD_RATING.get(robot, 5.0)
        com = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.0, 0.1)])
        return {"mass": float(rng.uniform(0.15, 0.6) * rating), "com": com}, None
    if name == "time_delay":  # visible: delay x RMS of the current's rate of change
        rate = np.max(rms(np.gradient(probe.nominal, d.stamps * 1e-9, axis=0)))
        snr = np.exp(rng.uniform(np.log(5.0), np.log(40.0)))
        return {"delay_s": float(np.clip(snr * noise / max(rate, 1e-9), 0.004, 0.06))}, None
    if name == "gravity_tilt":
        phi = rng.uniform(0, 2 * np.pi)
        return {"angle_rad": float(rng.uniform(0.02, 0.15)),
                "axis": [float(np.cos(phi)), float(np.sin(phi)), 0.0]}, None
    raise ValueError(name)


def effect_rms(rec: Recording) -> np.ndarray:
    """Per-joint RMS [A] of what the hidden effects change in the noise-free currents."""
    return np.sqrt(np.mean((rec.clean - rec.nominal) ** 2, axis=0))
