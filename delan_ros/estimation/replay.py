"""``delan replay``: the estimator core over a recorded bag, as fast as possible, no ROS.

Writes the output topics of CONTRACT section 2 (plus, by default, the inputs it used) into a new
bag (on bags without an F/T topic ``/delan/wrench`` is the sensorless estimate all the same) and
reports current accuracy (nmse, r2, r2_mean), external-torque statistics, collision
events and throughput.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from delan_ros import topics as T
from delan_ros.data.bag_wrench import wrench_in_tool0
from delan_ros.estimation.core import BatchOutput, EstimatorConfig, EstimatorCore, make_model
from delan_ros.estimation.wrench_frame import WrenchFrames
from delan_ros.metrics import nmse, r2, rmse
from delan_ros.models.inference import DynamicsModel

logger = logging.getLogger(__name__)


@dataclass
class ReplayResult:
    """What a replay produced: the report dict, the outputs and where the bag went."""

    report: dict[str, Any]
    output: BatchOutput
    out_path: Path


def write_outputs(path: Path, names: tuple[str, ...], out: BatchOutput, rec: Any = None, *,
                  fast: bool = True) -> int:
    """Write the estimator outputs (and the inputs of ``rec`` when given) into a bag; message count.

    ``fast=False`` serialises through rosbags (same bag, slower; for benchmarks).
    """
    from delan_ros.data.bags import (BagWriter, bool_stream, joint_state_stream,
                                     wrench_stream)

    names = tuple(names)
    streams = []
    if rec is not None:
        streams += [joint_state_stream(T.JOINT_STATES, names, rec.q, rec.qd),
                    joint_state_stream(T.MOTOR_CURRENTS, names, effort=out.measured_current)]
        if rec.wrench is not None:
            streams.append(wrench_stream(T.WRENCH, rec.wrench))
    streams += [joint_state_stream(T.PREDICTED_CURRENTS, names, effort=out.predicted_current),
                joint_state_stream(T.EXTERNAL_TORQUE, names, effort=out.external_torque),
                joint_state_stream(T.COLLISION_RESIDUAL, names, effort=out.residual),
                bool_stream(T.COLLISION, out.collision)]
    if out.wrench is not None:
        streams.append(wrench_stream(T.ESTIMATED_WRENCH, out.wrench))
    with BagWriter(path, fast=fast) as bag:
        bag.write_streams(out.stamps, streams)
        count = bag.count
    return count


def _stats(x: np.ndarray) -> dict[str, list[float]]:
    return {"mean": x.mean(0).tolist(), "std": x.std(0).tolist(),
            "rms": np.sqrt(np.mean(x ** 2, 0)).tolist(), "max_abs": np.abs(x).max(0).tolist()}


def build_report(out: BatchOutput, *, bag: Path, model_name: str, robot: str, config: EstimatorConfig,
                 compute_s: float, total_s: float, accel_delay_s: float) -> dict[str, Any]:
    """The replay report (CONTRACT fields nmse, r2, r2_mean plus estimator statistics)."""
    n = int(out.stamps.shape[0])
    e = nmse(out.measured_current, out.predicted_current)
    r = r2(out.measured_current, out.predicted_current)
    report: dict[str, Any] = {
        "bag": str(bag), "model": model_name, "robot": robot, "samples": n,
        "first_stamp_ns": int(out.stamps[0]) if n else 0,
        "duration_s": float((out.stamps[-1] - out.stamps[0]) * 1e-9) if n else 0.0,
        "nmse": e.tolist(), "r2": r.tolist(), "r2_mean": float(np.mean(r)),
        "rmse_current": rmse(out.measured_current, out.predicted_current).tolist(),
        "acceleration": {"method": "causal: backward difference + 2nd-order Butterworth",
                         "cutoff_hz": config.accel_cutoff_hz, "delay_s": accel_delay_s},
        "external_torque": _stats(out.external_torque),
        "residual": _stats(out.residual),
        "collision": {"events": [ev.as_dict() for ev in out.events], "count": len(out.events),
                      # for a contact-free recording: static thresholds just above what it showed
                      "suggested_threshold_static": (1.25 * np.abs(out.residual).max(0)).round(2)
                      .tolist() if n else [],
                      "samples_flagged": int(out.collision.sum()),
                      "threshold_static": list(config.threshold_static),
                      "threshold_velocity": list(config.threshold_velocity),
                      "threshold_acceleration": list(config.threshold_acceleration),
                      # calibrated model: thresholds z* sigma(x) from one false-alarm rate
                      "thresholds": ("calibrated residual spread, false_alarms_per_hour "
                                     f"{config.false_alarms_per_hour:g}, {config.contact_statistic}"
                                     if out.residual_sigma is not None else "static (params)"),
                      "observer_gain": list(config.observer_gain)},
        "throughput": {"samples_per_s": n / compute_s if compute_s > 0 else None,
                       "samples_per_s_with_io": n / total_s if total_s > 0 else None,
                       "compute_s": compute_s, "total_s": total_s},
    }
    if out.wrench is not None and n:
        report["wrench"] = {"frame_id": T.TOOL_FRAME, "mode": config.wrench_mode,
                            "source": config.wrench_source, **_stats(out.wrench),
                            "std_mean": out.wrench_std.mean(0).tolist(),
                            # share of the samples whose axis can be told (std < wrench_max_std)
                            "observable_share": (out.wrench_std < config.wrench_max_std)
                            .mean(0).tolist(),
                            # calibrated model + wrench_gate: 0 outside detected contacts
                            "published_while": ("contact" if config.wrench_gate
                                                and out.residual_sigma is not None else "always")}
    if out.sensor_torque is not None:
        diff = out.external_torque - out.sensor_torque
        report["sensor_comparison"] = {
            "rmse_ext_vs_JtF": np.sqrt(np.mean(diff ** 2, 0)).tolist(),
            "rmse_residual_vs_JtF": np.sqrt(np.mean((out.residual - out.sensor_torque) ** 2,
                                                    0)).tolist(),
            "JtF": _stats(out.sensor_torque)}
    return report


def replay(bag: str | Path, model: str | Path | DynamicsModel | None, out_path: str | Path, *,
           robot: str | None = None, config: EstimatorConfig | None = None,
           report_path: str | Path | None = None, plots: str | Path | None = None,
           with_inputs: bool = True, topics: dict[str, str] | None = None,
           frames: WrenchFrames | None = None) -> ReplayResult:
    """Replay ``bag`` through the estimator core.

    Args:
        bag: input bag (.mcap, rosbag2 directory).
        model: model file, ``"nominal"``/None for the nominal model, or a model object.
        out_path: output bag (.mcap or rosbag2 directory) with the four output topics.
        robot: robot name (default: the model's, else ur10e).
        config: estimator settings (default: params/estimator.yaml).
        report_path: where to write the report JSON (optional).
        plots: folder for PNG plots (optional).
        with_inputs: also copy the input topics used into the output bag.
        topics: the bag's input topics ``{CONTRACT topic: bag topic}`` (namespaced driver).
        frames: ``tcp_offset`` / ``tf_prefix`` for the wrench's frame_id (``frames_from_params``
            of the estimator params; :func:`~delan_ros.data.bag_wrench.wrench_in_tool0`).
    Returns:
        A :class:`ReplayResult`.
    """
    from delan_ros.data.bags import preload, read_bag
    from delan_ros.data.outputs import check_writable, staged
    from delan_ros.estimation.core import load_estimator_params
    from delan_ros.robot.plausibility import check_recording_robot

    bag, out_path = Path(bag), Path(out_path)
    if out_path.resolve() == bag.resolve():
        raise ValueError(f"--out {out_path} would overwrite the input bag")
    check_writable(out_path, report_path)  # before the work: nothing half-written
    check_writable(plots, folder=True)
    dyn = make_model(model, robot)
    preload(dyn.robot)  # module imports and the robot YAML are start-up, like loading the model
    t_start = time.perf_counter()  # throughput with I/O: read + estimate + write (not model loading)
    if robot is not None and dyn.robot != robot:
        raise ValueError(f"model is for robot '{dyn.robot}', not '{robot}'")
    config = config or EstimatorConfig.from_params(load_estimator_params())
    # the estimator uses neither /rtde/* nor the measured tool0 pose / twist
    rec = read_bag(bag, robot=dyn.robot, extras=False, kinematics=False, topics=topics)
    t_check = time.perf_counter()
    robot_warning = check_recording_robot(rec, dyn.robot, bag)  # raises on a recorded other robot
    check_s = time.perf_counter() - t_check  # not part of the estimator's throughput
    if len(rec) < 2:
        raise ValueError(f"{bag}: only {len(rec)} samples; nothing to replay")
    rec, refused = _refuse_jumps(rec, dyn)
    if not config.rate_hz:  # the acceleration filter is designed for the bag's rate
        rate = float(rec.rate_hz)
        config = replace(config, rate_hz=rate,
                         accel_cutoff_hz=min(config.accel_cutoff_hz, 0.4 * rate))
    core = EstimatorCore(dyn, config)
    source = str(rec.meta.get("current_source", T.MOTOR_CURRENTS))
    mc_topic = (topics or {}).get(T.MOTOR_CURRENTS, T.MOTOR_CURRENTS)
    effort_source = "motor_currents" if source == mc_topic else "joint_states"
    frame_warning = None
    if not config.use_wrench:
        rec = replace(rec, wrench=None)
    else:  # the inputs copied into the output bag carry the wrench as used (tool0)
        rec, frame_warning = wrench_in_tool0(rec, frames, topics=topics, robot=dyn.robot)
    t0 = time.perf_counter()
    out = core.process_batch(rec.stamps, rec.q, rec.qd, rec.current, rec.wrench, effort_source)
    compute_s = time.perf_counter() - t0
    warnings = [w for w in (robot_warning, core.effort_warning, core.model_warning, frame_warning,
                            refused) if w]
    with staged(out_path) as tmp_bag:  # the bag appears only with its report
        write_outputs(tmp_bag, tuple(dyn.joint_names), out, rec if with_inputs else None)
        return _finish(out, rec, core, config, dyn, model, bag, out_path, t_start + check_s,
                       compute_s, source, plots, report_path, warnings)


def _refuse_jumps(rec: Any, dyn: DynamicsModel) -> tuple[Any, str | None]:
    """Drop samples whose positions jump against the last plausible one (a joint-name permutation
    read by name, a glitch): the warning says how many and where."""
    from delan_ros.estimation.guard import position_jumps
    from delan_ros.robot.model import load_robot

    robot = getattr(dyn, "robot_model", None) or load_robot(dyn.robot)
    bad = position_jumps(rec.stamps, rec.q, robot.params)
    if not bad.any():
        return rec, None
    first = (int(rec.stamps[np.flatnonzero(bad)[0]]) - int(rec.stamps[0])) * 1e-9
    keep = ~bad

    def cut(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else a[keep]

    kept = replace(rec, stamps=rec.stamps[keep], q=rec.q[keep], qd=rec.qd[keep],
                   current=rec.current[keep], wrench=cut(rec.wrench), tcp_pose=cut(rec.tcp_pose),
                   tcp_twist=cut(rec.tcp_twist), extras={k: v[keep] for k, v in rec.extras.items()})
    return kept, (f"{int(bad.sum())} samples refused (first at {first:.3f} s): their joint "
                  "positions jump further than the joints can move, e.g. joint names reordered "
                  "without their values")


def _finish(out: BatchOutput, rec: Any, core: EstimatorCore, config: EstimatorConfig,
            dyn: DynamicsModel, model: Any, bag: Path, out_path: Path, t_start: float,
            compute_s: float, source: str, plots: str | Path | None,
            report_path: str | Path | None, warnings: list[str]) -> ReplayResult:
    from delan_ros.data.outputs import write_text_atomic

    if rec.wrench is not None and out.wrench is not None:
        err = out.wrench - rec.wrench  # sensorless estimate against the bag's F/T sensor
        out_rmse = np.sqrt(np.mean(err ** 2, 0)).tolist()
    else:
        out_rmse = None
    total_s = time.perf_counter() - t_start
    model_name = "nominal" if model in (None, "nominal") else str(getattr(model, "name", model))
    report = build_report(out, bag=bag, model_name=model_name, robot=dyn.robot, config=config,
                          compute_s=compute_s, total_s=total_s, accel_delay_s=core.accel.delay_s)
    report["output_bag"] = str(out_path)
    report["current_source"] = source
    if out_rmse is not None:
        report["wrench"]["rmse_vs_sensor"] = out_rmse
    if warnings:
        report["warnings"] = warnings
    report["collision"]["detection"] = "on" if core.collision_enabled else "off"
    if plots is not None:
        from delan_ros.estimation.plots import plot_replay

        report["plots"] = [str(p) for p in plot_replay(out, Path(plots))]
    if report_path is not None:
        write_text_atomic(report_path, json.dumps(report, indent=2) + "\n")
    return ReplayResult(report, out, out_path)


def format_summary(report: dict[str, Any]) -> str:
    """Human-readable lines for the CLI."""
    names = ("pan", "lift", "elbow", "wrist1", "wrist2", "wrist3")
    lines = [f"replayed {report['samples']} samples ({report['duration_s']:.1f} s) of {report['bag']}"
             f" with model {report['model']} ({report['robot']})",
             "current accuracy (predicted vs measured):",
             "  joint    " + " ".join(f"{n:>7}" for n in names),
             "  nmse     " + " ".join(f"{v:7.4f}" for v in report["nmse"]),
             "  r2       " + " ".join(f"{v:7.4f}" for v in report["r2"]),
             f"  r2_mean  {report['r2_mean']:.4f}",
             "external torque rms [N m] " + " ".join(f"{v:.2f}" for v in
                                                     report["external_torque"]["rms"])]
    if "sensor_comparison" in report:
        lines.append("external torque vs J^T F rmse [N m] " + " ".join(
            f"{v:.2f}" for v in report["sensor_comparison"]["rmse_ext_vs_JtF"]))
    col = report["collision"]
    lines.append(f"collisions: {col['count']} event(s), {col['samples_flagged']} samples flagged "
                 f"({100.0 * col['samples_flagged'] / max(report['samples'], 1):.1f} %)")
    t0 = report.get("first_stamp_ns", 0)
    for ev in col["events"][:5]:
        lines.append(f"  at {(ev['start_ns'] - t0) * 1e-9:.3f} s for {ev['duration_s']:.3f} s, "
                     f"peak {ev['peak_residual']:.1f} N m on joint {ev['peak_joint']}")
    if len(col["events"]) > 5:
        lines.append(f"  ... {len(col['events']) - 5} more in the report")
    lines.append(f"collision thresholds: {col.get('thresholds', 'static (params)')}")
    if "wrench" in report and "observable_share" in report["wrench"]:
        w = report["wrench"]
        lines.append(f"wrench (published while: {w['published_while']}): observable share "
                     "fx fy fz mx my mz " + " ".join(f"{v:.2f}" for v in w["observable_share"]))
    thr = report["throughput"]
    lines.append(f"throughput: {thr['samples_per_s']:.0f} samples/s (estimator), "
                 f"{thr['samples_per_s_with_io']:.0f} samples/s with bag I/O")
    for w in report.get("warnings", []):
        lines.append(f"WARNING: {w}")
    lines.append(f"output bag: {report['output_bag']}")
    if "plots" in report:
        lines.append("plots: " + ", ".join(report["plots"]))
    return "\n".join(lines)
