"""Core of ``delan excite``: design the excitation, check it, write its four files."""

from __future__ import annotations

import json
import logging
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from delan_ros.data.outputs import write_text_atomic
from delan_ros.excite import outputs as O
from delan_ros.excite.design import (ExciteConfig, base_top, check_path, design,
                                     report_condition)
from delan_ros.robot.model import load_robot

log = logging.getLogger(__name__)

DEFAULT_TRAJECTORY_RATE_HZ = 10.0


def joint_ranges(robot: str, specs: list[tuple[str, float, float]]) -> tuple[tuple[float, float] | None, ...]:
    """Per-joint ranges from (joint name or 1-based number, lo, hi) specs; None where not given."""
    names = list(load_robot(robot).joint_names)
    ranges: list[tuple[float, float] | None] = [None] * len(names)
    for joint, lo, hi in specs:
        index = int(joint) - 1 if joint.isdigit() else (names.index(joint) if joint in names else -1)
        if not 0 <= index < len(names):
            raise ValueError(f"--joint-range: unknown joint '{joint}' (1-{len(names)} or "
                             f"{', '.join(names)})")
        ranges[index] = (lo, hi)
    return tuple(ranges)


def run_excite(robot: str, out: str | Path, config: ExciteConfig, *,
               script_rate_hz: float | None = None,
               trajectory_rate_hz: float = DEFAULT_TRAJECTORY_RATE_HZ,
               progress: bool = False) -> dict[str, Any]:
    """Design an excitation for ``robot`` and write it into ``out``; returns the summary.

    Args:
        robot: robot name or params YAML.
        out: output folder (created).
        config: what the excitation must respect.
        script_rate_hz: servoj rate of the URScript (default: the robot's controller rate).
        trajectory_rate_hz: points per second of the JointTrajectory YAML.
    Raises:
        ValueError: impossible settings, or a path that fails the final checks (nothing written).
    """
    model = load_robot(robot)
    rate = float(script_rate_hz or model.params.rtde_rate_hz)
    if not rate > 0 or not trajectory_rate_hz > 0:
        raise ValueError("script and trajectory rates must be positive")
    dsg = design(model, config, progress=progress)
    t, q, qd, qdd = dsg.excitation.sample(rate)
    margins = check_path(model, dsg, q, qd, qdd)
    if not margins["ok"]:  # the design refuses such draws; this is the last line of defence
        raise ValueError(f"designed path violates a limit: {margins}")
    tt, tq, tqd, tqdd = dsg.excitation.sample(trajectory_rate_hz)
    played = O.interpolate(tt, tq, tqd, tqdd, t)
    spline_error = float(np.abs(played[0] - q).max())
    cond = report_condition(model, dsg)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    title = (f"delan excite: {model.name}, seed {config.seed}, {dsg.excitation.duration:.1f} s, "
             f"condition number {cond['condition_number']:.2f}")
    size = O.write_urscript(out / O.SCRIPT_FILE, q, rate, title=title)
    O.write_joint_trajectory(out / O.TRAJECTORY_FILE, model.joint_names, tt, tq, tqd, tqdd)
    O.plot_joints(out / O.PLOT_FILE, t, q, qd, dsg.limits.ranges, dsg.limits.velocity,
                  model.joint_names, title)
    pieces = [{"kind": p.kind, "t0_s": round(p.t0, 6), "duration_s": round(p.duration, 6)}
              for p in dsg.excitation.pieces]
    summary = {
        "robot": model.name, "seed": config.seed, "duration_s": dsg.excitation.duration,
        "start_pose_rad": dsg.start.tolist(), "joint_names": list(model.joint_names),
        **cond, "limits": dsg.limits.to_dict(),
        "keepout": {"table_z_m": config.table_z, "clearance_m": config.clearance,
                    "base_radius_m": config.base_radius, "base_top_m": base_top(model, config),
                    "tcp_offset_m": list(config.tcp_offset),
                    "checked_points": ["elbow", "wrist_1", "wrist_2", "wrist_3", "tool0", "tcp"]},
        "margins": {k: v for k, v in margins.items() if k != "ok"},
        "peaks": {"velocity_rad_s": np.abs(qd).max(0).tolist(),
                  "acceleration_rad_s2": np.abs(qdd).max(0).tolist()},
        "urscript": {"file": O.SCRIPT_FILE, "servoj_rate_hz": rate, "targets": len(q),
                     "bytes": size},
        "joint_trajectory": {"file": O.TRAJECTORY_FILE, "points": len(tt),
                             "rate_hz": trajectory_rate_hz,
                             "spline_max_error_rad": spline_error},
        "plot": O.PLOT_FILE, "segments": pieces,
        "config": {k: v for k, v in asdict(config).items()},
    }
    write_text_atomic(out / O.SUMMARY_FILE, json.dumps(summary, indent=1) + "\n")
    return summary


def summary_text(summary: dict[str, Any], out: Path) -> str:
    """What ``delan excite`` prints."""
    m = summary["margins"]
    kinds = [s["kind"] for s in summary["segments"]]
    return (f"excitation for {summary['robot']}: {summary['duration_s']:.1f} s "
            f"({kinds.count('fourier')} Fourier blocks, {kinds.count('ptp')} Eq. 23 moves, slow start "
            f"and stop), condition number {summary['condition_number']:.2f} "
            f"({summary['base_parameters']} base parameters)\n"
            f"margins: position {min(m['position_rad']):.3f} rad, velocity "
            f"{min(m['velocity_rad_s']):.3f} rad/s, acceleration {min(m['acceleration_rad_s2']):.3f} "
            f"rad/s2, table {m['keepout_m']['table_m']:.3f} m, base "
            f"{min(m['keepout_m']['base_cylinder_m'], 99):.3f} m\n"
            f"wrote {out / O.SCRIPT_FILE} ({summary['urscript']['targets']} servoj targets at "
            f"{summary['urscript']['servoj_rate_hz']:g} Hz, {summary['urscript']['bytes'] / 1e6:.1f} "
            f"MB), {out / O.TRAJECTORY_FILE} ({summary['joint_trajectory']['points']} points), "
            f"{out / O.SUMMARY_FILE}, {out / O.PLOT_FILE}")
