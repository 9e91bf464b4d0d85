"""The estimator node's work without ROS: inputs (stamp, names, arrays) -> checks, joint order,
synchroniser, :class:`~delan_ros.estimation.core.EstimatorCore` -> :class:`Emission` values handed to
a ``publish`` callable; collision events, the wrench status, the TCP offset measured from the
driver's TCP pose, latency and /diagnostics values (:class:`Diagnostics`).

The node (nodes/estimator.py) only converts messages to these calls and emissions to messages.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence, cast

import numpy as np

from delan_ros.data.wrench_frame import UnknownFrameError, WrenchFrames, tcp_offset_from_pose
from delan_ros.estimation.core import EstimatorCore, EstimatorOutput
from delan_ros.estimation.gate import ModeGate
from delan_ros.estimation.guard import InputGuard
from delan_ros.estimation.health import CoreStatus, HealthMonitor, WarningLog
from delan_ros.estimation.sync import InputError, JointOrder, SyncedSample, Synchronizer
from delan_ros.estimation.wrench import status_text

WRENCH_AXES = ("fx", "fy", "fz", "mx", "my", "mz")  # a 6-D wrench, not a joint count


@dataclass(frozen=True)
class Report:
    """One diagnostic status: ``level`` ok / warn / error, a one-line message, key / values."""

    level: str
    message: str
    values: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Emission:
    """What to publish for one stamp: the outputs (None: only the flag goes false, the core
    restarted), an event on collision onset / release, the wrench status when it changed."""

    stamp_ns: int
    output: EstimatorOutput | None
    collision: bool
    event: Report | None = None
    wrench_status: Report | None = None


Publish = Callable[[Emission], None]


def fatal_report(health: HealthMonitor, model_name: str) -> Report:
    """/diagnostics of an estimator that cannot run (an unusable model: ``health.fatal``)."""
    verdict = health.report(CoreStatus())
    return Report(verdict.level, verdict.message, {"model": model_name, **verdict.values})


class OnlineEstimator:
    """One running estimator: feed it inputs, it calls ``publish`` with each :class:`Emission`."""

    def __init__(self, core: EstimatorCore, frames: WrenchFrames, publish: Publish,
                 log: WarningLog, tf_prefix: str = "", measure_tcp: bool = False) -> None:
        self.core = core
        self.frames = frames
        self.publish = publish
        self.log = log
        self.health = HealthMonitor()
        self.sync = Synchronizer(core.config.sync, warn=log.warn, notice=log.notice)
        self.guard = InputGuard(core.robot.params)
        self.gate = ModeGate()
        self.order = JointOrder(core.joint_names, tf_prefix=tf_prefix)
        self.fixed_prefix = bool(tf_prefix)
        self.prefix = self.order.tf_prefix
        self.names = [self.prefix + n for n in core.joint_names]  # as the inputs carry them
        self.bad_messages = 0
        self.published = 0
        self.event_open = False
        self.wrench_status: Report | None = None
        self.latency: deque[float] = deque(maxlen=5000)
        self.emit_times: deque[float] = deque(maxlen=5000)
        self.measure_tcp = measure_tcp  # tcp_offset from the TCP pose (not given as a parameter)
        self._last_q: tuple[int, np.ndarray] | None = None
        self._tcp_checked = -1e9
        self.last_input = time.monotonic()
        # end of a stream: at least 1 s of no input callbacks (a busy executor can hold queued
        # inputs back for a few hundred ms; releasing then would drop their partners)
        self.quiet_s = max(core.config.sync.stream_timeout_ns * 1e-9, 1.0)

    # -- inputs ---------------------------------------------------------------------------------
    def mode(self, **signal: Any) -> None:
        """Robot mode / safety mode / freedrive: gate collision detection."""
        if self.gate.update(**signal):
            self.core.set_gate(self.gate.open)
            self.log.notice("collision detection " + (
                "enabled: robot running normally" if self.gate.open else f"paused: {self.gate.reason}"))

    def joint_state(self, stamp: int, names: Sequence[str], position: Sequence[float],
                    velocity: Sequence[float], effort: Sequence[float]) -> None:
        """One /joint_states message (effort optional; what ``effort_is`` says)."""
        t_in = self._arrived()
        try:
            q = cast(np.ndarray, self.order.take(names, position, "joint_states position"))
            qd = cast(np.ndarray, self.order.take(names, velocity, "joint_states velocity"))
            eff = self.order.take(names, effort, "joint_states effort", required=False)
            restart = self.guard.check_joint_state(stamp, names, q, qd)
            if eff is not None and self.core.config.effort_is == "current":
                self.guard.check_current(eff, "joint_states effort (current)")
        except InputError as error:
            self.refuse("joint_states", stamp, error)
            return
        self._report_order_changes()
        if self.order.prefix != self.prefix:
            self._use_prefix()
        self._last_q = (stamp, q)
        if restart:
            self.log.notice(f"joint positions jumped at {stamp} ns and stayed there: estimator reset")
            self._emit(self.sync.flush(), t_in)
            self.sync.reset()
        self._emit(self.sync.add_joint_state(stamp, q, qd, eff), t_in)

    def currents(self, stamp: int, names: Sequence[str], effort: Sequence[float]) -> None:
        """One /motor_currents message."""
        t_in = self._arrived()
        try:
            current = cast(np.ndarray, self.order.take(names, effort, "motor_currents effort"))
            self.guard.check_current(current, names=names)
        except InputError as error:
            self.refuse("motor_currents", stamp, error)
            return
        self._report_order_changes()
        self._emit(self.sync.add_current(stamp, current), t_in)

    def wrench(self, stamp: int, frame_id: str, wrench: Sequence[float]) -> None:
        """One sensed wrench (force, torque) in ``frame_id``."""
        t_in = self._arrived()
        try:
            w = self.frames.to_tool0(frame_id, np.array(wrench, dtype=float))
        except UnknownFrameError as error:
            self.refuse("wrench", stamp, error)
            return
        self._emit(self.sync.add_wrench(stamp, w), t_in)

    def tcp_pose(self, stamp: int, position: Sequence[float], quaternion: Sequence[float]
                 ) -> np.ndarray | None:
        """The driver's TCP pose against the flange FK of the same stamp: the TCP offset of a
        wrench in tool0_controller (measured at most once a second); the offset when it changed."""
        now = time.monotonic()
        if not self.measure_tcp or self._last_q is None or now - self._tcp_checked < 1.0 or \
                abs(stamp - self._last_q[0]) > self.core.config.sync.tolerance_ns:
            return None
        self._tcp_checked = now
        try:
            flange = self.core.flange_placement(self._last_q[1])
            offset = tcp_offset_from_pose(flange.position, flange.rotation,
                                          np.array(position, dtype=float),
                                          np.array(quaternion, dtype=float))
        except ValueError as error:
            self.log.warn(f"TCP pose not usable: {error}")
            return None
        old = self.frames.tcp_offset
        self.frames.set_tcp_offset(offset)
        return offset if old is None or np.abs(offset - old).max() > 1e-3 else None

    def release_stale(self) -> None:
        """Release pending samples when every input has been quiet for ``quiet_s``, and the
        sample ``latency_samples`` holds back."""
        if time.monotonic() - self.last_input > self.quiet_s:
            self.flush()

    def flush(self) -> None:
        """End of a stream: the synchroniser's pending samples, then the one ``latency_samples``
        holds back (it needs no successor now)."""
        if self.sync.pending:
            self._emit(self.sync.flush(), time.perf_counter())
        held = self.core.flush()
        if held is not None:
            self._send(held, time.perf_counter())

    def refuse(self, topic: str, stamp: int, error: Exception) -> None:
        """One input message refused: counted by topic for /diagnostics, logged (throttled)."""
        self.bad_messages += 1
        self.health.refuse(topic, str(error))
        self.log.warn(f"skipped /{topic} message at {stamp} ns: {error}")

    def _use_prefix(self) -> None:
        """Outputs carry the joint names as the inputs do (the tf prefix found on them): a new
        ``names`` list."""
        self.prefix = self.order.prefix
        self.names = [self.prefix + n for n in self.core.joint_names]
        if not self.fixed_prefix:  # the wrench's frame_id carries it too (ur_tool0_controller)
            self.frames.tf_prefix = self.prefix

    def _arrived(self) -> float:
        self.last_input = time.monotonic()
        return time.perf_counter()

    def _report_order_changes(self) -> None:
        while self.guard.changed_order:
            self.log.notice(self.guard.changed_order.pop(0))

    # -- outputs --------------------------------------------------------------------------------
    def _emit(self, samples: list[SyncedSample], t_in: float) -> None:
        for sample in samples:
            try:
                out = self.core.process(sample)
            except ValueError as error:
                self.log.warn(f"estimator skipped sample {sample.stamp_ns} ns: {error}")
                continue
            if out is not None:
                self._send(out, t_in)
            elif self.event_open and not self.core.status().collision:
                self.event_open = False  # the core restarted (non-finite state): flag released
                self.publish(Emission(sample.stamp_ns, None, False, self._event(sample.stamp_ns)))

    def _send(self, out: EstimatorOutput, t_in: float) -> None:
        """Publish the outputs of one sample; an event on onset / release."""
        collision = bool(out.collision)
        wrench_status = self._wrench_status(out)
        event = None
        if collision != self.event_open:
            self.event_open = collision
            event = self._event(out.stamp_ns)
        self.publish(Emission(out.stamp_ns, out, collision, event, wrench_status))
        self.published += 1
        now = time.perf_counter()
        self.latency.append(now - t_in)
        self.emit_times.append(now)

    def _wrench_status(self, out: EstimatorOutput) -> Report | None:
        """Wrench observability (wrench.status_text), when it changed."""
        std = np.asarray(out.wrench_std)
        warn, message = status_text(bool(out.collision) or not self.core.wrench_gated,
                                    self.core.wrench_observable(std))
        if self.wrench_status is not None and self.wrench_status.message == message and \
                (self.wrench_status.level == "warn") == bool(warn):
            return None
        self.wrench_status = Report("warn" if warn else "ok", message, {
            f"std_{n}": f"{x:.3g}" for n, x in zip(WRENCH_AXES, std)})
        return self.wrench_status

    def _event(self, stamp_ns: int) -> Report:
        """Collision onset / release: its stamps, joints and peak."""
        event = self.core.status().last_event
        values = {"onset_ns": "", "release_ns": "", "joints": "", "peak_joint": "",
                  "peak_residual_nm": ""}
        if event is not None:
            values.update(onset_ns=str(event.start_ns),
                          release_ns="" if self.event_open else str(stamp_ns),
                          joints=",".join(self.names[j] for j in event.joints),
                          peak_joint=self.names[event.peak_joint],
                          peak_residual_nm=f"{event.peak_residual:.3f}")
        return Report("error" if self.event_open else "ok",
                      "onset" if self.event_open else "release", values)

    # -- diagnostics ----------------------------------------------------------------------------
    def latency_stats(self) -> dict[str, float]:
        """Callback-to-publish latency percentiles [s] over the last samples."""
        if not self.latency:
            return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
        lat = np.array(self.latency)
        return {"p50": float(np.percentile(lat, 50)), "p99": float(np.percentile(lat, 99)),
                "max": float(lat.max())}

    def diagnostics(self, model_name: str) -> Report:
        """Health (estimation/health.py), rate, latency, dropped samples and set-up."""
        status = self.core.status()
        stats = self.sync.stats
        health = self.health.report(status, stats.dropped, stats.messages)
        values = self._values(status, model_name)
        values.update(health.values)
        return Report(health.level, health.message, values)

    def _values(self, status: CoreStatus, model_name: str) -> dict[str, str]:
        times = np.array(self.emit_times)
        recent = times[times > time.perf_counter() - 5.0] if times.size else times
        rate = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 2 else 0.0
        lat = self.latency_stats()
        stats = self.sync.stats
        cfg = self.core.config
        return {"rate_hz": f"{rate:.1f}", "latency_p50_ms": f"{lat['p50'] * 1e3:.3f}",
                "latency_p99_ms": f"{lat['p99'] * 1e3:.3f}", "published": str(self.published),
                "dropped": str(stats.dropped_total + self.bad_messages),
                "dropped_by_reason": str(dict(stats.dropped, bad_message=self.bad_messages)),
                "without_wrench": str(stats.without_wrench), "resets": str(stats.resets),
                "model": model_name, "effort_is": cfg.effort_is,
                "payload_mass": f"{status.payload_mass:g}",
                "collision": str(status.collision),
                "collision_detection": status.collision_detection,
                "collision_gate": "open" if self.gate.open else f"closed: {self.gate.reason}",
                "latency_samples": str(cfg.latency_samples),
                "wrench_mode": cfg.wrench_mode,
                "wrench_jacobian": status.wrench_jacobian,
                "wrench_std": " ".join(f"{x:.3g}" for x in status.wrench_std),
                "wrench_std_source": status.wrench_std_source,
                "wrench_bias": " ".join(f"{x:.3g}" for x in status.wrench_bias),
                "wrench_status": self.wrench_status.message if self.wrench_status else "",
                "collision_thresholds": status.collision_thresholds}
