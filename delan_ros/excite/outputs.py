"""What ``delan excite`` writes: a URScript program, a JointTrajectory YAML, a summary JSON, a plot.

The JointTrajectory YAML is a ``trajectory_msgs/JointTrajectory`` message (``joint_names``, ``points``
with ``positions``, ``velocities``, ``accelerations`` and ``time_from_start`` ``{sec, nanosec}``) for the
UR driver's ``scaled_joint_trajectory_controller``; :func:`read_joint_trajectory` and
:func:`interpolate` read it back the way that controller follows it (quintic splines through the
points), which is also how the RTDE fixture plays it (:meth:`StreamSource.from_trajectory`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import yaml

from delan_ros.data.outputs import save_figure, write_text_atomic

SCRIPT_FILE = "excite.script"
TRAJECTORY_FILE = "excite_trajectory.yaml"
SUMMARY_FILE = "excite_summary.json"
PLOT_FILE = "excite_joints.png"

SERVOJ_LOOKAHEAD_S = 0.1
SERVOJ_GAIN = 300
MOVEJ_START = (0.5, 0.2)  # a [rad/s^2], v [rad/s] of the move to the start pose


def _vec(values: np.ndarray, digits: int = 6) -> str:
    return "[" + ",".join(f"{v:.{digits}f}" for v in values) + "]"


def write_urscript(path: Path, q: np.ndarray, rate_hz: float, *, title: str) -> int:
    """A URScript program: ``movej`` (slow) to q[0], then one ``servoj`` per row of q at ``rate_hz``.

    Returns the file size [bytes]. Run it from the pendant or with ur_rtde's ``sendCustomScript``.
    """
    dt = 1.0 / rate_hz
    lines = ["def delan_excite():",
             f"  # {title}",
             "  textmsg(\"delan excite: moving to the start pose\")",
             f"  movej({_vec(q[0])}, a={MOVEJ_START[0]}, v={MOVEJ_START[1]})",
             "  def s(q):",
             f"    servoj(q, t={dt:g}, lookahead_time={SERVOJ_LOOKAHEAD_S:g}, gain={SERVOJ_GAIN})",
             "  end",
             "  textmsg(\"delan excite: excitation started\")"]
    lines += [f"  s({_vec(row)})" for row in q]
    lines += ["  stopj(2.0)", "  textmsg(\"delan excite: done\")", "end", "delan_excite()", ""]
    text = "\n".join(lines)
    write_text_atomic(path, text)
    return len(text.encode())


# -- trajectory_msgs/JointTrajectory -------------------------------------------------------------
def write_joint_trajectory(path: Path, joint_names: Sequence[str], t: np.ndarray, q: np.ndarray,
                           qd: np.ndarray, qdd: np.ndarray) -> None:
    """A ``trajectory_msgs/JointTrajectory`` YAML (one point per row)."""
    lines = ["# trajectory_msgs/JointTrajectory for the UR driver's scaled_joint_trajectory_controller",
             "# (delan excite); the arm must be at the first point before it is sent.",
             "joint_names: [" + ", ".join(joint_names) + "]", "points:"]
    ns = np.round(np.asarray(t) * 1e9).astype(np.int64)
    for k in range(len(t)):
        sec, nanosec = divmod(int(ns[k]), 1_000_000_000)
        lines += [f"- positions: {_vec(q[k], 7)}", f"  velocities: {_vec(qd[k], 7)}",
                  f"  accelerations: {_vec(qdd[k], 7)}",
                  f"  time_from_start: {{sec: {sec}, nanosec: {nanosec}}}"]
    write_text_atomic(path, "\n".join(lines) + "\n")


def read_joint_trajectory(path: str | Path) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
    """(joint names, t (N,), q, qd, qdd (N, 6)) of a JointTrajectory YAML; ValueError if unusable."""
    try:
        raw = yaml.load(Path(path).read_text(encoding="utf-8"), Loader=yaml.CSafeLoader)
    except AttributeError:  # PyYAML without libyaml
        raw = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    if not isinstance(raw, dict) or "points" not in raw or "joint_names" not in raw:
        raise ValueError(f"{path}: not a trajectory_msgs/JointTrajectory YAML (joint_names, points)")
    points = raw["points"] or []
    if len(points) < 2:
        raise ValueError(f"{path}: a trajectory needs at least 2 points")
    try:
        t = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9
                      for p in points])
        q, qd, qdd = (np.array([p.get(key) or [0.0] * len(raw["joint_names"]) for p in points],
                               dtype=float) for key in ("positions", "velocities", "accelerations"))
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: bad trajectory point ({error})") from None
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{path}: time_from_start must increase")
    return list(raw["joint_names"]), t, q, qd, qdd


def interpolate(t_points: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic spline through the points (position, velocity, acceleration at both ends of each
    interval, as the joint_trajectory_controller does); held at the last point after the end."""
    t = np.clip(np.asarray(t, dtype=float), t_points[0], t_points[-1])
    i = np.clip(np.searchsorted(t_points, t, side="right") - 1, 0, len(t_points) - 2)
    h = (t_points[i + 1] - t_points[i])[:, None]
    s = (t - t_points[i])[:, None]
    p0, v0, a0 = q[i], qd[i], qdd[i]
    p1, v1, a1 = q[i + 1], qd[i + 1], qdd[i + 1]
    c3 = (20 * (p1 - p0) - (8 * v1 + 12 * v0) * h - (3 * a0 - a1) * h**2) / (2 * h**3)
    c4 = (30 * (p0 - p1) + (14 * v1 + 16 * v0) * h + (3 * a0 - 2 * a1) * h**2) / (2 * h**4)
    c5 = (12 * (p1 - p0) - 6 * (v1 + v0) * h - (a0 - a1) * h**2) / (2 * h**5)
    pos = p0 + v0 * s + a0 / 2 * s**2 + c3 * s**3 + c4 * s**4 + c5 * s**5
    vel = v0 + a0 * s + 3 * c3 * s**2 + 4 * c4 * s**3 + 5 * c5 * s**4
    acc = a0 + 6 * c3 * s + 12 * c4 * s**2 + 20 * c5 * s**3
    return pos, vel, acc


def plot_joints(path: Path, t: np.ndarray, q: np.ndarray, qd: np.ndarray, ranges: np.ndarray,
                velocity: np.ndarray, joint_names: Sequence[str], title: str) -> None:
    """Joint paths (left) and speeds (right) with the limits in use (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(6, 2, figsize=(12, 11), sharex=True)
    for j in range(6):
        ax, av = axes[j]
        ax.plot(t, q[:, j], lw=0.7)
        ax.axhline(ranges[j, 0], ls="--", c="r", lw=0.7)
        ax.axhline(ranges[j, 1], ls="--", c="r", lw=0.7)
        ax.set_ylabel(f"{joint_names[j]}\n[rad]", fontsize=7)
        av.plot(t, qd[:, j], lw=0.7, c="C1")
        av.axhline(velocity[j], ls="--", c="r", lw=0.7)
        av.axhline(-velocity[j], ls="--", c="r", lw=0.7)
        av.set_ylabel("[rad/s]", fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    axes[0, 0].set_title("joint positions (limits dashed)")
    axes[0, 1].set_title("joint speeds (limits dashed)")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    plt.close(fig)
