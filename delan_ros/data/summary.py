"""A first look at a bag (``delan info``): every topic with its type, count and rate, the recording
it holds, and for the estimator's outputs (``delan replay``, a recorded live estimator) a short
summary: R² of the predicted currents, collision events and the wrench range."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from delan_ros import topics as T
from delan_ros.data import cdr
from delan_ros.data.recording import Recording, RecordingError
from delan_ros.robot.params import RobotParams


def summarize_recording(rec: Recording) -> str:
    """A few human-readable lines: samples, duration, rate, streams and value ranges."""
    n = len(rec)
    lines = [f"source: {rec.meta.get('source', '?')}",
             f"samples: {n}, duration: {rec.t[-1] if n else 0.0:.3f} s, rate: {rec.rate_hz:.1f} Hz"]
    streams = ["q", "qd", "current"] + [k for k in ("wrench", "tcp_pose", "tcp_twist")
                                       if getattr(rec, k) is not None]
    lines.append("streams: " + ", ".join(streams + [f"extra {k}" for k in rec.extras]))
    if rec.bag_metadata:
        pairs = ", ".join(f"{k}={v}" for k, v in sorted(rec.bag_metadata.items()))
        lines.append(f"bag metadata: {pairs}")
    if "current_source" in rec.meta:
        lines.append(f"current from: {rec.meta['current_source']}")
    for key in streams + list(rec.extras):
        value = getattr(rec, key) if key in streams else rec.extras[key]
        if n:
            lo = np.array2string(value.min(axis=0), precision=3, separator=", ")
            hi = np.array2string(value.max(axis=0), precision=3, separator=", ")
            lines.append(f"  {key:<15} min {lo}  max {hi}")
    for key in ("dropped", "trimmed"):
        if key in rec.meta:
            lines.append(f"{key}: {rec.meta[key]}")
    return "\n".join(lines)


@dataclass
class TopicStats:
    """One topic of a bag: message type, count, first / last bag (log) time [ns]."""

    msgtype: str
    count: int = 0
    first_ns: int = 0
    last_ns: int = 0

    @property
    def rate_hz(self) -> float:
        span = (self.last_ns - self.first_ns) * 1e-9
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


@dataclass
class _Series:
    """Stamps and values of one topic, decoded without rosbags (CONTRACT message types only)."""

    stamps: list[int] = field(default_factory=list)
    values: list[np.ndarray] = field(default_factory=list)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        order = np.argsort(np.asarray(self.stamps, dtype=np.int64), kind="stable")
        return (np.asarray(self.stamps, dtype=np.int64)[order],
                np.asarray(self.values, dtype=float)[order])


# what the output summary decodes: the estimator's outputs and the measured currents beside them
_SUMMARY_TOPICS = (T.PREDICTED_CURRENTS, T.MOTOR_CURRENTS, T.JOINT_STATES, T.COLLISION,
                   T.ESTIMATED_WRENCH)


def scan_bag(path: str | Path) -> tuple[dict[str, TopicStats], dict[str, _Series]]:
    """One pass over a bag: every topic's statistics and the series of :data:`_SUMMARY_TOPICS`
    (efforts of the JointStates, the Bool flag, the wrench)."""
    from delan_ros.data.bagreader import _messages, _open_reader

    path = Path(path)
    reader = _open_reader(path)
    stats: dict[str, TopicStats] = {}
    series: dict[str, _Series] = {}
    decoders: dict[str, cdr.JointStateDecoder] = {}
    try:
        conns = list(reader.connections)
        for conn in conns:
            stats.setdefault(conn.topic, TopicStats(conn.msgtype))
        for conn, log_ns, raw in _messages(reader, path, conns):
            st = stats[conn.topic]
            st.first_ns = log_ns if st.count == 0 else min(st.first_ns, log_ns)
            st.last_ns = max(st.last_ns, log_ns)
            st.count += 1
            if conn.topic not in _SUMMARY_TOPICS or conn.msgtype != T.MSG_TYPES[conn.topic]:
                continue
            raw = bytes(raw)
            if raw[:2] != cdr.ENCAPSULATION[:2]:  # another encoding: not summarised
                continue
            try:
                stamp, value = _decode(conn.topic, raw, decoders)
            except (ValueError, IndexError):
                continue
            if value is not None:
                s = series.setdefault(conn.topic, _Series())
                s.stamps.append(stamp if stamp is not None else log_ns)
                s.values.append(value)
    finally:
        reader.close()
    return stats, series


def _decode(topic: str, raw: bytes, decoders: dict[str, cdr.JointStateDecoder]
            ) -> tuple[int | None, np.ndarray | None]:
    msgtype = T.MSG_TYPES[topic]
    if msgtype == "sensor_msgs/msg/JointState":
        decoder = decoders.setdefault(topic, cdr.JointStateDecoder(topic))
        stamp, _, _, effort = decoder.decode(raw)
        return stamp, effort
    if msgtype == "std_msgs/msg/Bool":
        return None, np.array([float(raw[4] != 0)])
    stamp, values = cdr.decode_fixed(raw, cdr.FIXED_WIDTH[msgtype])
    return stamp, values


def topic_table(stats: dict[str, TopicStats]) -> list[str]:
    """One line per topic: name, type, count, mean rate (messages per second of its bag time span)."""
    width = max([len(t) for t in stats] + [5])
    lines = [f"topics ({len(stats)}):", f"  {'topic':<{width}}  {'type':<36} {'count':>8} {'mean rate':>12}"]
    for topic in sorted(stats):
        st = stats[topic]
        lines.append(f"  {topic:<{width}}  {st.msgtype:<36} {st.count:>8} {st.rate_hz:>9.1f} Hz")
    return lines


def outputs_summary(series: dict[str, _Series]) -> list[str]:
    """The estimator outputs in a bag: R² of the predicted currents (when measured currents are
    there too), collision events and flagged samples, the sensorless wrench range."""
    from delan_ros.metrics import r2

    lines: list[str] = []
    if T.PREDICTED_CURRENTS in series:
        measured_topic = next((t for t in (T.MOTOR_CURRENTS, T.JOINT_STATES) if t in series), None)
        if measured_topic is None:
            lines.append(f"{T.PREDICTED_CURRENTS}: no measured currents beside it (no R²)")
        else:
            ps, pv = series[T.PREDICTED_CURRENTS].arrays()
            ms, mv = series[measured_topic].arrays()
            common, ip, im = np.intersect1d(ps, ms, return_indices=True)
            if common.size >= 2 and pv.shape[1:] == mv.shape[1:]:
                score = r2(mv[im], pv[ip])
                lines.append(f"R² of {T.PREDICTED_CURRENTS} against {measured_topic} at "
                             f"{common.size} samples: mean {np.mean(score):.4f} (joints "
                             + " ".join(f"{v:.3f}" for v in score) + ")")
            else:
                lines.append(f"{T.PREDICTED_CURRENTS}: no stamps in common with {measured_topic} "
                             "(no R²)")
    if T.COLLISION in series:
        _, flag = series[T.COLLISION].arrays()
        on = flag[:, 0] > 0.5
        events = int(on[0]) + int(np.sum(on[1:] & ~on[:-1])) if on.size else 0
        lines.append(f"{T.COLLISION}: {events} collision event(s), {int(on.sum())} of {on.size} "
                     f"samples flagged ({100.0 * on.mean() if on.size else 0.0:.1f} %)")
    if T.ESTIMATED_WRENCH in series:
        _, w = series[T.ESTIMATED_WRENCH].arrays()
        lo, hi = w.min(axis=0), w.max(axis=0)
        axes = ("fx", "fy", "fz", "tx", "ty", "tz")
        lines.append(f"{T.ESTIMATED_WRENCH} range: " + ", ".join(
            f"{a} {lo[i]:.1f}..{hi[i]:.1f}" for i, a in enumerate(axes)) + " (N, N m)")
    return (["estimator outputs:"] + ["  " + line for line in lines]) if lines else []


def summarize_bag(path: str | Path, robot: RobotParams | str | Path | None = None) -> str:
    """``delan info``: the topic table, the recording's summary (when the bag has /joint_states)
    and the estimator-output summary (when it has any of the /delan/* outputs)."""
    from delan_ros.data.bagreader import read_bag, read_bag_metadata

    stats, series = scan_bag(path)
    lines = [f"bag: {path}"] + topic_table(stats)
    if T.JOINT_STATES in stats:
        try:
            lines.append(summarize_recording(read_bag(path, robot=robot, require_current=False)))
        except RecordingError as error:
            lines.append(f"recording: not readable as a CONTRACT recording ({error})")
    else:
        meta = read_bag_metadata(path)
        if meta:
            lines.append("bag metadata: " + ", ".join(f"{k}={v}" for k, v in sorted(meta.items())))
    lines += outputs_summary(series)
    return "\n".join(lines)
