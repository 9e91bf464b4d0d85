"""``delan replay``: the estimator core over a recorded bag, as fast as possible, no ROS.

Writes the output topics of CONTRACT section 2 (plus, by default, the inputs it used) into a new
bag (on bags without an F/T topic ``/delan/wrench`` is the sensorless estimate all the same) and
reports current accuracy (nmse, r2, r2_mean), external-torque statistics, collision
events and throughput. The bag is streamed (:func:`~delan_ros.data.bagreader.read_bag_chunks`):
read, estimated and written :data:`CHUNK` samples at a time, the report accumulated
(:class:`ReplayStats`), so the memory does not grow with the bag's length.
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
from delan_ros.data.wrench_frame import WrenchFrames
from delan_ros.metrics import nmse_from
from delan_ros.models.inference import DynamicsModel
from delan_ros.robot.params import RobotParams

logger = logging.getLogger(__name__)


@dataclass
class ReplayResult:
    """What a replay produced: the report dict, the outputs and where the bag went."""

    report: dict[str, Any]
    output: BatchOutput | None  # every output (None when the replay kept none: keep_output)
    out_path: Path


#: samples a replay holds at a time (65 s at 500 Hz): its memory is bounded by this, not by the
#: bag's length; a multiple of the core's batch of 4096
CHUNK = 32768


def output_streams(names: tuple[str, ...], out: BatchOutput, rec: Any = None) -> list[Any]:
    """The bag streams of the estimator outputs (and of the inputs of ``rec`` when given)."""
    from delan_ros.data.bags import bool_stream, joint_state_stream, wrench_stream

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
    return streams


def write_outputs(path: Path, names: tuple[str, ...], out: BatchOutput, rec: Any = None, *,
                  fast: bool = True, robot: str | None = None) -> int:
    """Write the estimator outputs (and the inputs of ``rec`` when given) into a bag; message count.

    ``fast=False`` serialises through rosbags (same bag, slower; for benchmarks). ``robot``: the
    type recorded as bag metadata (``robot``).
    """
    from delan_ros.data.bags import BagWriter

    with BagWriter(path, fast=fast, metadata={"robot": robot} if robot else None) as bag:
        bag.write_streams(out.stamps, output_streams(names, out, rec))
        count = bag.count
    return count


class Moments:
    """Per-column count, mean, variance, mean square and max |x| of an (N, k) array seen in pieces
    (Chan et al.'s pairwise update; one piece gives numpy's own values)."""

    def __init__(self) -> None:
        self.n = 0
        self.mean = self.var = self.meansq = self.max_abs = np.zeros(0)

    def add(self, x: np.ndarray | None) -> None:
        if x is None or x.shape[0] == 0:
            return
        m, v, ms, mx = x.mean(0), x.var(0), np.mean(x ** 2, 0), np.abs(x).max(0)
        if self.n == 0:
            self.n, self.mean, self.var, self.meansq, self.max_abs = x.shape[0], m, v, ms, mx
            return
        n1, n2 = self.n, x.shape[0]
        n = n1 + n2
        mean = (n1 * self.mean + n2 * m) / n
        self.var = (n1 * (self.var + (self.mean - mean) ** 2) + n2 * (v + (m - mean) ** 2)) / n
        self.meansq = (n1 * self.meansq + n2 * ms) / n
        self.max_abs = np.maximum(self.max_abs, mx)
        self.n, self.mean = n, mean

    def stats(self) -> dict[str, list[float]]:
        """mean, std, rms and max_abs per column (the report's statistics)."""
        return {"mean": self.mean.tolist(), "std": np.sqrt(self.var).tolist(),
                "rms": np.sqrt(self.meansq).tolist(), "max_abs": self.max_abs.tolist()}


class ReplayStats:
    """What the report says of the outputs, accumulated piece by piece (nothing kept per sample)."""

    def __init__(self, max_std: float = np.inf) -> None:
        self.max_std = max_std  # wrench axes with a larger std are unobservable (wrench_max_std)
        self.samples = 0
        self.calibrated = False  # thresholds from the model's residual spread (delan calibrate)
        self.first_ns = self.last_ns = 0
        self.flagged = 0
        self.measured, self.error = Moments(), Moments()
        self.external, self.residual = Moments(), Moments()
        self.wrench, self.wrench_std, self.wrench_error = Moments(), Moments(), Moments()
        self.observable = Moments()  # per axis: 1 where its std < max_std
        self.sensor, self.ext_vs_sensor, self.residual_vs_sensor = Moments(), Moments(), Moments()

    def add(self, out: BatchOutput, sensed_wrench: np.ndarray | None = None) -> None:
        n = int(out.stamps.shape[0])
        if n == 0:
            return
        if self.samples == 0:
            self.first_ns = int(out.stamps[0])
        self.last_ns = int(out.stamps[-1])
        self.samples += n
        self.flagged += int(out.collision.sum())
        self.measured.add(out.measured_current)
        self.error.add(out.measured_current - out.predicted_current)
        self.external.add(out.external_torque)
        self.residual.add(out.residual)
        self.calibrated = self.calibrated or out.residual_sigma is not None
        if out.wrench is not None:
            self.wrench.add(out.wrench)
            self.wrench_std.add(out.wrench_std)
            self.observable.add((out.wrench_std < self.max_std).astype(float))
            if sensed_wrench is not None:
                self.wrench_error.add(out.wrench - sensed_wrench)
        if out.sensor_torque is not None:
            self.sensor.add(out.sensor_torque)
            self.ext_vs_sensor.add(out.external_torque - out.sensor_torque)
            self.residual_vs_sensor.add(out.residual - out.sensor_torque)


def build_report(stats: ReplayStats | BatchOutput, *, bag: Path, model_name: str, robot: str,
                 config: EstimatorConfig, compute_s: float, total_s: float, accel_delay_s: float,
                 events: list[Any] | None = None) -> dict[str, Any]:
    """The replay report (CONTRACT fields nmse, r2, r2_mean plus estimator statistics) of the
    accumulated outputs (or of one :class:`BatchOutput`)."""
    if isinstance(stats, BatchOutput):
        events = stats.events if events is None else events
        one = ReplayStats(config.wrench_max_std)
        one.add(stats)
        stats = one
    n = stats.samples
    if n == 0:
        raise ValueError(f"{bag}: no samples left to replay")
    e = nmse_from(stats.error.meansq, stats.measured.var)
    r = 1.0 - e
    events = list(events or [])
    report: dict[str, Any] = {
        "bag": str(bag), "model": model_name, "robot": robot, "samples": n,
        "first_stamp_ns": stats.first_ns,
        "duration_s": float((stats.last_ns - stats.first_ns) * 1e-9),
        "nmse": e.tolist(), "r2": r.tolist(), "r2_mean": float(np.mean(r)),
        "rmse_current": np.sqrt(stats.error.meansq).tolist(),
        "acceleration": {"method": "causal: backward difference + 2nd-order Butterworth",
                         "cutoff_hz": config.accel_cutoff_hz, "delay_s": accel_delay_s},
        "external_torque": stats.external.stats(),
        "residual": stats.residual.stats(),
        "collision": {"events": [ev.as_dict() for ev in events], "count": len(events),
                      # for a contact-free recording: static thresholds just above what it showed
                      "suggested_threshold_static": (1.25 * stats.residual.max_abs).round(2).tolist(),
                      "samples_flagged": stats.flagged,
                      "threshold_static": list(config.threshold_static),
                      "threshold_velocity": list(config.threshold_velocity),
                      "threshold_acceleration": list(config.threshold_acceleration),
                      # calibrated model: thresholds z* sigma(x) from one false-alarm rate
                      "thresholds": ("calibrated residual spread, false_alarms_per_hour "
                                     f"{config.false_alarms_per_hour:g}, {config.contact_statistic}"
                                     if stats.calibrated else "static (params)"),
                      "observer_gain": list(config.observer_gain)},
        "throughput": {"samples_per_s": n / compute_s if compute_s > 0 else None,
                       "samples_per_s_with_io": n / total_s if total_s > 0 else None,
                       "compute_s": compute_s, "total_s": total_s},
    }
    if stats.wrench.n:
        report["wrench"] = {"frame_id": T.TOOL_FRAME, "mode": config.wrench_mode,
                            "source": config.wrench_source, **stats.wrench.stats(),
                            "std_mean": stats.wrench_std.mean.tolist(),
                            # share of the samples whose axis can be told (std < wrench_max_std)
                            "observable_share": stats.observable.mean.tolist(),
                            # calibrated model + wrench_gate: 0 outside detected contacts
                            "published_while": ("contact" if config.wrench_gate and stats.calibrated
                                                else "always")}
        if stats.wrench_error.n:  # sensorless estimate against the bag's F/T sensor
            report["wrench"]["rmse_vs_sensor"] = np.sqrt(stats.wrench_error.meansq).tolist()
    if stats.sensor.n:
        report["sensor_comparison"] = {
            "rmse_ext_vs_JtF": np.sqrt(stats.ext_vs_sensor.meansq).tolist(),
            "rmse_residual_vs_JtF": np.sqrt(stats.residual_vs_sensor.meansq).tolist(),
            "JtF": stats.sensor.stats()}
    return report


def replay(bag: str | Path, model: str | Path | DynamicsModel | None, out_path: str | Path, *,
           robot: RobotParams | str | None = None, config: EstimatorConfig | None = None,
           report_path: str | Path | None = None, plots: str | Path | None = None,
           with_inputs: bool = True, topics: dict[str, str] | None = None,
           frames: WrenchFrames | None = None, keep_output: bool = True,
           chunk: int = CHUNK) -> ReplayResult:
    """Replay ``bag`` through the estimator core, streaming: the bag is read, estimated and written
    ``chunk`` samples at a time (the core carries its state across), so the memory does not grow
    with the bag's length unless ``keep_output`` (or ``plots``) keeps every output.

    Args:
        bag: input bag (.mcap, rosbag2 directory).
        model: model file, ``"nominal"``/None for the nominal model, or a model object.
        out_path: output bag (.mcap or rosbag2 directory) with the four output topics.
        robot: the robot (its params, resolved once by the caller, or its name; default: the
            model's, else ur10e); a model for another robot is a ValueError.
        config: estimator settings (default: params/estimator.yaml).
        report_path: where to write the report JSON (optional).
        plots: folder for PNG plots (optional; they need every output in memory).
        with_inputs: also copy the input topics used into the output bag.
        topics: the bag's input topics ``{CONTRACT topic: bag topic}`` (namespaced driver).
        frames: ``tcp_offset`` / ``tf_prefix`` for the wrench's frame_id (``frames_from_params``
            of the estimator params; :func:`~delan_ros.data.bag_wrench.wrench_in_tool0`).
        keep_output: return every output in :attr:`ReplayResult.output` (False: None; ``delan
            replay`` keeps nothing).
        chunk: samples per piece (:data:`CHUNK`).
    Returns:
        A :class:`ReplayResult`.
    """
    from delan_ros.data.bagreader import read_bag_chunks
    from delan_ros.data.bags import BagWriter, preload
    from delan_ros.data.outputs import check_writable
    from delan_ros.estimation.core import load_estimator_params
    from delan_ros.data.datasets import check_recording_robot

    bag, out_path = Path(bag), Path(out_path)
    if out_path.resolve() == bag.resolve():
        raise ValueError(f"--out {out_path} would overwrite the input bag")
    check_writable(out_path, report_path)  # before the work: nothing half-written
    check_writable(plots, folder=True)
    dyn = make_model(model, robot)
    preload(dyn.robot)  # module imports and the robot YAML are start-up, like loading the model
    t_start = time.perf_counter()  # throughput with I/O: read + estimate + write (not model loading)
    name = robot.name if isinstance(robot, RobotParams) else robot
    if name is not None and dyn.robot != name:
        raise ValueError(f"model is for robot '{dyn.robot}', not '{name}'")
    config = config or EstimatorConfig.from_params(load_estimator_params())
    # the estimator uses neither /rtde/* nor the measured tool0 pose / twist
    pieces = read_bag_chunks(bag, robot=dyn.robot, topics=topics, chunk=chunk)
    rec = next(pieces)
    t_check = time.perf_counter()
    robot_warning = check_recording_robot(rec, dyn.robot, bag)  # raises on a recorded other robot
    check_s = time.perf_counter() - t_check  # not part of the estimator's throughput
    if len(rec) < 2:  # a first piece this short is the whole bag
        raise ValueError(f"{bag}: only {len(rec)} samples; nothing to replay")
    if not config.rate_hz:  # the acceleration filter is designed for the bag's rate
        rate = float(rec.rate_hz)
        config = replace(config, rate_hz=rate,
                         accel_cutoff_hz=min(config.accel_cutoff_hz, 0.4 * rate))
    core = EstimatorCore(dyn, config)
    source = str(rec.meta.get("current_source", T.MOTOR_CURRENTS))
    mc_topic = (topics or {}).get(T.MOTOR_CURRENTS, T.MOTOR_CURRENTS)
    effort_source = "motor_currents" if source == mc_topic else "joint_states"
    names = tuple(dyn.joint_names)
    jumps = _JumpRefusal(dyn)
    stats, kept, frame_warnings = ReplayStats(config.wrench_max_std), [], []
    first_event = len(core.detector.events)
    compute_s = 0.0
    keep = keep_output or plots is not None
    # the bag appears only with its report (on close)
    with BagWriter(out_path, metadata={"robot": dyn.robot}) as writer:
        for rec in _chain(rec, pieces):
            rec = jumps.apply(rec)
            if not config.use_wrench:
                rec = replace(rec, wrench=None)
            else:  # the inputs copied into the output bag carry the wrench as used (tool0)
                rec, frame_warning = wrench_in_tool0(rec, frames, topics=topics, robot=dyn.robot)
                if frame_warning and frame_warning not in frame_warnings:
                    frame_warnings.append(frame_warning)
            if len(rec) == 0:
                continue
            t0 = time.perf_counter()
            out = core.process_batch(rec.stamps, rec.q, rec.qd, rec.current, rec.wrench,
                                     effort_source)
            compute_s += time.perf_counter() - t0
            writer.write_streams(out.stamps, output_streams(names, out,
                                                            rec if with_inputs else None))
            stats.add(out, rec.wrench)
            if keep:
                kept.append(out)
        events = core.detector.events[first_event:]
        warnings = [w for w in (robot_warning, core.effort_warning, core.model_warning,
                                *frame_warnings, jumps.warning()) if w]
        output = _concatenate(kept, events) if keep else None
        return _finish(stats, output, events, core, config, dyn, model, bag, out_path,
                       t_start + check_s, compute_s, source, plots, report_path, warnings)


def _chain(first: Any, rest: Any) -> Any:
    yield first
    yield from rest


def _concatenate(outs: list[BatchOutput], events: list[Any]) -> BatchOutput | None:
    if not outs:
        return None
    if len(outs) == 1:
        outs[0].events = list(events)
        return outs[0]

    def cat(name: str) -> np.ndarray | None:
        parts = [getattr(o, name) for o in outs]
        return None if any(p is None for p in parts) else np.concatenate(parts)

    return BatchOutput(cat("stamps"), cat("predicted_current"), cat("external_torque"),
                       cat("residual"), cat("collision"), cat("measured_current"), cat("qdd"),
                       cat("sensor_torque"), list(events), cat("wrench"), cat("wrench_std"),
                       cat("residual_sigma"))


class _JumpRefusal:
    """Drop samples whose positions jump against the last plausible one (a joint-name permutation
    read by name, a glitch), piece by piece: each piece is checked after the last kept sample of
    the one before; the warning says how many and where."""

    def __init__(self, dyn: DynamicsModel) -> None:
        from delan_ros.robot.model import load_robot

        self.params = (getattr(dyn, "robot_model", None) or load_robot(dyn.robot)).params
        self.last: tuple[int, np.ndarray] | None = None  # stamp and q of the last kept sample
        self.refused = 0
        self.start_ns: int | None = None  # the first sample's stamp
        self.first_bad_ns: int | None = None

    def apply(self, rec: Any) -> Any:
        from delan_ros.estimation.guard import position_jumps

        if len(rec) == 0:
            return rec
        if self.start_ns is None:
            self.start_ns = int(rec.stamps[0])
        if self.last is None:
            bad = position_jumps(rec.stamps, rec.q, self.params)
        else:
            stamps = np.concatenate([[self.last[0]], rec.stamps])
            bad = position_jumps(stamps, np.vstack([self.last[1], rec.q]), self.params)[1:]
        if bad.any():
            if self.first_bad_ns is None:
                self.first_bad_ns = int(rec.stamps[np.flatnonzero(bad)[0]])
            self.refused += int(bad.sum())
            rec = _cut(rec, ~bad)
        if len(rec):
            self.last = (int(rec.stamps[-1]), rec.q[-1].copy())
        return rec

    def warning(self) -> str | None:
        if not self.refused:
            return None
        first = ((self.first_bad_ns or 0) - (self.start_ns or 0)) * 1e-9
        return (f"{self.refused} samples refused (first at {first:.3f} s): their joint positions "
                "jump further than the joints can move, e.g. joint names reordered without their "
                "values")


def _cut(rec: Any, keep: np.ndarray) -> Any:
    def cut(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else a[keep]

    return replace(rec, stamps=rec.stamps[keep], q=rec.q[keep], qd=rec.qd[keep],
                   current=rec.current[keep], wrench=cut(rec.wrench), tcp_pose=cut(rec.tcp_pose),
                   tcp_twist=cut(rec.tcp_twist), extras={k: v[keep] for k, v in rec.extras.items()})


def _finish(stats: ReplayStats, output: BatchOutput | None, events: list[Any], core: EstimatorCore,
            config: EstimatorConfig, dyn: DynamicsModel, model: Any, bag: Path, out_path: Path,
            t_start: float, compute_s: float, source: str, plots: str | Path | None,
            report_path: str | Path | None, warnings: list[str]) -> ReplayResult:
    from delan_ros.data.outputs import write_text_atomic

    total_s = time.perf_counter() - t_start
    model_name = "nominal" if model in (None, "nominal") else str(getattr(model, "name", model))
    report = build_report(stats, bag=bag, model_name=model_name, robot=dyn.robot, config=config,
                          compute_s=compute_s, total_s=total_s, accel_delay_s=core.accel.delay_s,
                          events=events)
    report["output_bag"] = str(out_path)
    report["current_source"] = source
    if warnings:
        report["warnings"] = warnings
    report["collision"]["detection"] = "on" if core.collision_enabled else "off"
    if plots is not None and output is not None:
        from delan_ros.estimation.plots import plot_replay

        title = f"replay of {bag.name}, {Path(model_name).name}"
        report["plots"] = [str(p) for p in plot_replay(output, Path(plots), dyn.joint_names, title)]
    if report_path is not None:
        write_text_atomic(report_path, json.dumps(report, indent=2) + "\n")
    return ReplayResult(report, output, out_path)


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
