"""`estimator` node: predicted currents, external torque, momentum residual, collision flag and
events, sensorless tool wrench (``~/zero_wrench`` zeroes its bias).

Thin shell over :mod:`delan_ros.estimation` (parameters -> core, messages <-> arrays, health ->
/diagnostics). Parameters: params/estimator.yaml (``--ros-args --params-file``); payload, gravity,
thresholds, observer gains and ``effort_is`` can change at runtime (``ros2 param set /estimator
payload_mass 2.5``), inside the ranges of estimation/limits.py (a value outside is refused with
the reason).

Start-up: a parameter outside its range, an unknown robot or effort kind is one error line and exit
status 1. The robot is ``ur_type`` or ``robot`` when given, else the model file's (as ``delan
replay``). A model file that cannot be used (unreadable, NaN weights, trained for another robot than
the one given) is not replaced by another model: the node logs the error, publishes no estimate
and reports ERROR with the reason on /diagnostics until restarted with a usable model.
"""

from __future__ import annotations

import re
import sys
from array import array
import time
from collections import deque
from dataclasses import replace
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Int32
from std_srvs.srv import Trigger

from delan_ros import __version__
from delan_ros import topics as T
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore, make_model
from delan_ros.estimation.gate import ModeGate
from delan_ros.estimation.guard import InputGuard
from delan_ros.estimation.health import CoreStatus, HealthMonitor
from delan_ros.estimation.limits import RANGES, range_errors
from delan_ros.estimation.sync import InputError, JointOrder, SyncedSample, Synchronizer
from delan_ros.estimation.wrench import observable, status_text
from delan_ros.data.wrench_frame import (UnknownFrameError, frames_from_params,
                                               tcp_offset_from_pose)
from delan_ros.models.fast import keep_heap_memory
from delan_ros.nodes.spin import StartError, declare_parameters, events_executor, spin_node
from delan_ros.robot.params import load_robot_params

TOPIC_DEFAULTS: dict[str, str] = {key: T.relative(topic) for key, topic in {
    "joint_states_topic": T.JOINT_STATES, "motor_currents_topic": T.MOTOR_CURRENTS,
    "wrench_topic": T.WRENCH, "predicted_currents_topic": T.PREDICTED_CURRENTS,
    "external_torque_topic": T.EXTERNAL_TORQUE, "collision_residual_topic": T.COLLISION_RESIDUAL,
    "collision_topic": T.COLLISION, "estimated_wrench_topic": T.ESTIMATED_WRENCH,
    "collision_event_topic": T.COLLISION_EVENT, "robot_mode_topic": T.RTDE_ROBOT_MODE,
    "estimated_wrench_status_topic": T.ESTIMATED_WRENCH_STATUS,
    "safety_mode_topic": T.RTDE_SAFETY_MODE, "freedrive_topic": T.RTDE_FREEDRIVE,
    "tcp_pose_topic": T.TCP_POSE_BROADCASTER,
}.items()}  # relative names: --ros-args -r __ns:=/ur moves them all


def default_parameters() -> dict[str, Any]:
    """Every parameter with its default: topics from topics.py, the rest from EstimatorConfig."""
    cfg = EstimatorConfig()
    out: dict[str, Any] = {"model": "", "robot": "", "ur_type": "",  # ur_type: the driver's name
                           **TOPIC_DEFAULTS, "tf_prefix": "", "tcp_offset": [0.0] * 6,
                           "qos_depth": 100, "qos_reliability": "best_effort",
                           "diagnostics_period_s": 1.0}
    for name in EstimatorConfig.__dataclass_fields__:
        if name != "sync":
            value = getattr(cfg, name)
            out[name] = [float(x) for x in value] if isinstance(value, tuple) else value
    sync = cfg.sync
    out.update(sync_tolerance_s=sync.tolerance_ns * 1e-9, sync_max_wait_s=sync.max_wait_ns * 1e-9,
               stream_timeout_s=sync.stream_timeout_ns * 1e-9,
               reset_jump_s=sync.reset_jump_ns * 1e-9)
    return out


DEFAULTS = default_parameters()
RUNTIME = {"payload_mass", "payload_com", "gravity", "threshold_static", "threshold_velocity",
           "threshold_acceleration",
           "observer_gain", "effort_is", "release_ratio", "release_s"}


NODE_RANGED = ("qos_depth", "diagnostics_period_s", "tcp_offset")  # the node's own ranged parameters
QOS_RELIABILITY = ("best_effort", "reliable")
LEVEL = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}


def check_start(params: dict[str, Any]) -> tuple[EstimatorConfig, str | None]:
    """The config and robot name (None: the model's) of the start parameters, or StartError
    naming every bad one."""
    bad = range_errors({k: params[k] for k in NODE_RANGED})
    for name, default in DEFAULTS.items():  # the types of the flags and names (numbers: ranges)
        if isinstance(default, (bool, str)) and type(params[name]) is not type(default):
            kind = "true or false" if isinstance(default, bool) else "a string"
            bad.append(f"{name} must be {kind}, got {params[name]!r}")
    if params["qos_reliability"] not in QOS_RELIABILITY:
        bad.append(f"qos_reliability must be one of {', '.join(QOS_RELIABILITY)}, got "
                   f"{params['qos_reliability']!r}")
    config = None
    try:
        config = EstimatorConfig.from_params(params)
    except (TypeError, ValueError) as error:
        bad.append(str(error))
    robot = str(params["ur_type"] or params["robot"]) or None
    if robot is not None:
        try:
            load_robot_params(robot)
        except (ValueError, OSError) as error:
            bad.append(str(error))
    try:
        frames_from_params(params)
    except (TypeError, ValueError) as error:
        bad.append(str(error))
    if bad or config is None:
        raise StartError("estimator cannot start: " + "; ".join(bad))
    return config, robot


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


class EstimatorNode(Node):
    """Subscribes the CONTRACT inputs, runs the estimator core, publishes the four outputs."""

    ROS_NAME = "estimator"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.ROS_NAME, **kwargs)
        p = declare_parameters(self, DEFAULTS, descriptions={name: RANGES[name].describe()
                                                             for name in RANGES if name in DEFAULTS})
        self.params = p
        self.warnings: deque[str] = deque(maxlen=200)
        self._warned_at: dict[str, float] = {}
        self.health = HealthMonitor()
        self.bad_messages = 0
        self.published = 0
        self.config, robot = check_start(p)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(float(p["diagnostics_period_s"]), self.publish_diagnostics)
        self.core: EstimatorCore | None = None
        self.model_name = str(p["model"]) or "nominal"
        try:
            self.model_name, model = self._load_model(str(p["model"]), robot)
        except (ValueError, OSError) as error:
            self.health.fatal = (f"cannot use model '{p['model']}': {error}; NOT estimating (no "
                                 "outputs) until restarted with a usable model")
            self.warnings.append(self.health.fatal)
            self.get_logger().error(self.health.fatal)
            self.add_on_set_parameters_callback(lambda _: SetParametersResult(
                successful=False, reason="not estimating (the model is unusable): restart the node"))
            return
        try:  # settings that do not fit this robot / model (accel_cutoff_hz above half its rate)
            self.core = EstimatorCore(model, self.config, warn=self._warn)
        except ValueError as error:
            raise StartError(f"estimator cannot start: {error}") from None
        self.sync = Synchronizer(self.config.sync, warn=self._warn, notice=self._notice)
        self.guard = InputGuard(self.core.robot.params)
        self.gate = ModeGate()
        self.order = JointOrder(self.core.joint_names, tf_prefix=str(p["tf_prefix"]))
        self.frames = frames_from_params(p)
        self._prefix = self.order.tf_prefix
        self.names = [self._prefix + n for n in self.core.joint_names]  # as the inputs carry them
        self._out_msgs = [JointState(name=self.names) for _ in range(3)]  # reused: names set once
        self._bool = Bool()
        self._latency: deque[float] = deque(maxlen=5000)
        self._emit_times: deque[float] = deque(maxlen=5000)

        reliability = (ReliabilityPolicy.RELIABLE if p["qos_reliability"] == "reliable"
                       else ReliabilityPolicy.BEST_EFFORT)
        sub_qos = QoSProfile(depth=int(p["qos_depth"]), history=HistoryPolicy.KEEP_LAST,
                             reliability=reliability)
        pub_qos = QoSProfile(depth=int(p["qos_depth"]), history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.pub_current = self.create_publisher(JointState, p["predicted_currents_topic"], pub_qos)
        self.pub_external = self.create_publisher(JointState, p["external_torque_topic"], pub_qos)
        self.pub_residual = self.create_publisher(JointState, p["collision_residual_topic"], pub_qos)
        self.pub_collision = self.create_publisher(Bool, p["collision_topic"], pub_qos)
        self.pub_wrench = self.create_publisher(WrenchStamped, p["estimated_wrench_topic"], pub_qos)
        self.pub_event = self.create_publisher(DiagnosticArray, p["collision_event_topic"], pub_qos)
        self.pub_wrench_status = self.create_publisher(
            DiagnosticArray, p["estimated_wrench_status_topic"], pub_qos)
        self._wrench_status: tuple[int, str] | None = None
        self._wrench_msg = WrenchStamped()
        self._wrench_msg.header.frame_id = T.TOOL_FRAME
        self._event_open = False
        self.create_service(Trigger, "~/zero_wrench", self.on_zero_wrench)
        self.create_subscription(Int32, p["robot_mode_topic"],
                                 lambda m: self.on_mode(robot_mode=m.data), 10)
        self.create_subscription(Int32, p["safety_mode_topic"],
                                 lambda m: self.on_mode(safety_mode=m.data), 10)
        self.create_subscription(Bool, p["freedrive_topic"],
                                 lambda m: self.on_mode(freedrive=m.data), 10)
        self.create_subscription(JointState, p["joint_states_topic"], self.on_joint_state, sub_qos)
        self.create_subscription(JointState, p["motor_currents_topic"], self.on_currents, sub_qos)
        self.create_subscription(WrenchStamped, p["wrench_topic"], self.on_wrench, sub_qos)
        self._last_q: tuple[int, np.ndarray] | None = None  # for the TCP offset from the TCP pose
        if not any(p["tcp_offset"]):  # measured from the driver's TCP pose instead
            self._tcp_checked = -1e9
            self.create_subscription(PoseStamped, p["tcp_pose_topic"], self.on_tcp_pose, sub_qos)
        self._last_input = time.monotonic()
        # end of a stream: at least 1 s of no input callbacks (a busy executor can hold queued
        # inputs back for a few hundred ms; releasing then would drop their partners)
        self._quiet_s = max(self.config.sync.stream_timeout_ns * 1e-9, 1.0)
        self.create_timer(self._quiet_s / 2, self.release_stale)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)
        self.get_logger().info(
            f"delan_ros estimator {__version__} started: model {self.model_name} ({self.core.model.robot}), "
            f"effort_is {self.config.effort_is}, qdd delay {self.core.accel.delay_s * 1e3:.1f} ms, "
            f"listening on {p['joint_states_topic']}, {p['motor_currents_topic']}, {p['wrench_topic']}")
        if self.core.model_warning:
            self.get_logger().warning(self.core.model_warning)

    # -- set-up ---------------------------------------------------------------------------------
    def _load_model(self, path: str, robot: str | None) -> tuple[str, Any]:
        """The model (its robot when ``robot`` is None); ValueError / OSError when unusable."""
        if path in ("", "nominal"):
            return "nominal", make_model(None, robot)
        return path, make_model(path, robot)

    def _use_prefix(self) -> None:
        """Outputs carry the joint names as the inputs do (the tf prefix found on them)."""
        self._prefix = self.order.prefix
        self.names = [self._prefix + n for n in self.core.joint_names]
        if not self.params["tf_prefix"]:  # the wrench's frame_id carries it too (ur_tool0_controller)
            self.frames.tf_prefix = self._prefix
        for msg in self._out_msgs:
            msg.name = self.names

    def _notice(self, message: str) -> None:
        """Log a warning every time (stamp resets and jumps: each once, with its reason)."""
        self.warnings.append(message)
        self.get_logger().warning(message)

    def on_mode(self, **signal: Any) -> None:
        """Robot mode / safety mode / freedrive: gate collision detection."""
        if self.gate.update(**signal):
            self.core.set_gate(self.gate.open)
            self._notice("collision detection " + ("enabled: robot running normally" if self.gate.open
                                                   else f"paused: {self.gate.reason}"))

    def on_zero_wrench(self, request: Any, response: Any) -> Any:
        """~/zero_wrench (std_srvs/Trigger): the recent estimate becomes the wrench bias."""
        try:
            bias = self.core.wrench.zero()
        except ValueError as error:
            response.success, response.message = False, str(error)
            return response
        response.success = True
        response.message = "wrench zeroed, bias " + " ".join(f"{x:.2f}" for x in bias)
        self.get_logger().info(response.message)
        return response

    def _warn(self, message: str) -> None:
        """Log a warning, at most once per 2 s for each kind of message (numbers ignored)."""
        self.warnings.append(message)
        key = re.sub(r"[-0-9.e]+", "#", message)
        now = time.monotonic()
        if now - self._warned_at.get(key, -1e9) >= 2.0:
            self._warned_at[key] = now
            self.get_logger().warning(message)

    # -- inputs ---------------------------------------------------------------------------------
    def release_stale(self) -> None:
        """Release pending samples when every input has been quiet for ``stream_timeout_s`` (at
        least 1 s), and the sample ``latency_samples`` holds back."""
        if not self.context.ok():
            return
        if time.monotonic() - self._last_input > self._quiet_s:
            if self.sync.pending:
                self._emit(self.sync.flush(), time.perf_counter())
            held = self.core.flush()  # latency_samples 1: the last sample needs no successor now
            if held is not None:
                self._publish(held, time.perf_counter())

    def _refuse(self, topic: str, stamp: int, error: Exception) -> None:
        """One input message refused: counted by topic for /diagnostics, logged (throttled)."""
        self.bad_messages += 1
        self.health.refuse(topic, str(error))
        self._warn(f"skipped /{topic} message at {stamp} ns: {error}")

    def _report_order_changes(self) -> None:
        while self.guard.changed_order:
            self._notice(self.guard.changed_order.pop(0))

    def on_joint_state(self, msg: JointState) -> None:
        if not self.context.ok():  # a backlog after shutdown: nothing to publish to
            return
        t_in = time.perf_counter()
        self._last_input = time.monotonic()
        stamp = _stamp_ns(msg.header)
        try:
            q = self.order.take(msg.name, msg.position, "joint_states position")
            qd = self.order.take(msg.name, msg.velocity, "joint_states velocity")
            effort = self.order.take(msg.name, msg.effort, "joint_states effort", required=False)
            restart = self.guard.check_joint_state(stamp, msg.name, q, qd)
            if effort is not None and self.config.effort_is == "current":
                self.guard.check_current(effort, "joint_states effort (current)")
        except InputError as error:
            self._refuse("joint_states", stamp, error)
            return
        self._report_order_changes()
        if self.order.prefix != self._prefix:
            self._use_prefix()
        self._last_q = (stamp, q)
        if restart:
            self._notice(f"joint positions jumped at {stamp} ns and stayed there: estimator reset")
            self._emit(self.sync.flush(), t_in)
            self.sync.reset()
        self._emit(self.sync.add_joint_state(stamp, q, qd, effort), t_in)

    def on_currents(self, msg: JointState) -> None:
        if not self.context.ok():
            return
        t_in = time.perf_counter()
        self._last_input = time.monotonic()
        stamp = _stamp_ns(msg.header)
        try:
            current = self.order.take(msg.name, msg.effort, "motor_currents effort")
            self.guard.check_current(current, names=msg.name)
        except InputError as error:
            self._refuse("motor_currents", stamp, error)
            return
        self._report_order_changes()
        self._emit(self.sync.add_current(stamp, current), t_in)

    def on_wrench(self, msg: WrenchStamped) -> None:
        if not self.context.ok():
            return
        t_in = time.perf_counter()
        self._last_input = time.monotonic()
        f, m = msg.wrench.force, msg.wrench.torque
        try:
            w = self.frames.to_tool0(msg.header.frame_id, np.array([f.x, f.y, f.z, m.x, m.y, m.z]))
        except UnknownFrameError as error:
            self._refuse("wrench", _stamp_ns(msg.header), error)
            return
        self._emit(self.sync.add_wrench(_stamp_ns(msg.header), w), t_in)

    def on_tcp_pose(self, msg: PoseStamped) -> None:
        """The driver's TCP pose against the flange FK of the same stamp: the TCP offset of a
        wrench in tool0_controller (when tcp_offset is not set; measured at most once a second)."""
        now = time.monotonic()
        if self._last_q is None or abs(_stamp_ns(msg.header) - self._last_q[0]) > \
                self.config.sync.tolerance_ns or now - self._tcp_checked < 1.0:
            return
        self._tcp_checked = now
        p, o = msg.pose.position, msg.pose.orientation
        try:
            offset = tcp_offset_from_pose(*self.core.robot.fk(self._last_q[1]), [p.x, p.y, p.z],
                                          [o.x, o.y, o.z, o.w])
        except ValueError as error:
            self._warn(f"TCP pose not usable: {error}")
            return
        old = self.frames.tcp_offset
        self.frames.set_tcp_offset(offset)
        if old is None or np.abs(offset - old).max() > 1e-3:
            self.get_logger().info(f"TCP offset from {self.params['tcp_pose_topic']}: "
                                   f"{np.round(offset, 4).tolist()} [m, rad] in tool0")

    # -- outputs --------------------------------------------------------------------------------
    def _emit(self, samples: list[SyncedSample], t_in: float) -> None:
        for sample in samples:
            try:
                out = self.core.process(sample)
            except ValueError as error:
                self._warn(f"estimator skipped sample {sample.stamp_ns} ns: {error}")
                continue
            if out is not None:
                self._publish(out, t_in)
            elif self._event_open and not self.core.detector.active:
                self._release(sample.stamp_ns)  # the core restarted (non-finite state)

    def _release(self, stamp_ns: int) -> None:
        """The collision flag goes false without an output (the core reset its detector)."""
        self._bool.data = False
        self.pub_collision.publish(self._bool)
        self._event_open = False
        self._publish_event(stamp_ns)

    def _publish(self, out: Any, t_in: float) -> None:
        """The outputs of one sample, each with its input stamp; an event on onset / release."""
        sec, nanosec = divmod(out.stamp_ns, 1_000_000_000)
        for pub, msg, values in ((self.pub_current, self._out_msgs[0], out.predicted_current),
                                 (self.pub_external, self._out_msgs[1], out.external_torque),
                                 (self.pub_residual, self._out_msgs[2], out.residual)):
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            effort = array("d")
            effort.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
            msg.effort = effort
            pub.publish(msg)
        self._bool.data = bool(out.collision)
        self.pub_collision.publish(self._bool)
        w = self._wrench_msg
        w.header.stamp.sec, w.header.stamp.nanosec = sec, nanosec
        f, m = w.wrench.force, w.wrench.torque
        f.x, f.y, f.z, m.x, m.y, m.z = (float(x) for x in out.wrench)
        self.pub_wrench.publish(w)
        self._publish_wrench_status(out)
        if bool(out.collision) != self._event_open:
            self._event_open = bool(out.collision)
            self._publish_event(out.stamp_ns)
        self.published += 1
        now = time.perf_counter()
        self._latency.append(now - t_in)
        self._emit_times.append(now)

    def _publish_wrench_status(self, out: Any) -> None:
        """Wrench observability on the status topic, on each change (wrench.status_text)."""
        gated = self.core.contact is not None and self.config.wrench_gate
        state = status_text(bool(out.collision) or not gated,
                            observable(out.wrench_std, self.core.wrench.config))
        if state == self._wrench_status:
            return
        self._wrench_status = state
        status = DiagnosticStatus(name="delan_ros: wrench", hardware_id=self.core.model.robot,
                                  level=DiagnosticStatus.WARN if state[0] else DiagnosticStatus.OK,
                                  message=state[1])
        status.values = [KeyValue(key=f"std_{n}", value=f"{x:.3g}") for n, x in
                         zip(("fx", "fy", "fz", "mx", "my", "mz"), out.wrench_std)]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(out.stamp_ns, 1_000_000_000)
        self.pub_wrench_status.publish(msg)

    def _publish_event(self, stamp_ns: int) -> None:
        """Collision onset / release on the event topic (DiagnosticArray, header = that stamp)."""
        events = self.core.detector.events
        event = events[-1] if events else None
        status = DiagnosticStatus(name="delan_ros: collision", hardware_id=self.core.model.robot)
        status.level = DiagnosticStatus.ERROR if self._event_open else DiagnosticStatus.OK
        status.message = "onset" if self._event_open else "release"
        values = {"onset_ns": "", "release_ns": "", "joints": "", "peak_joint": "",
                  "peak_residual_nm": ""}
        if event is not None:
            values.update(onset_ns=str(event.start_ns),
                          release_ns="" if self._event_open else str(stamp_ns),
                          joints=",".join(self.names[j] for j in event.joints),
                          peak_joint=self.names[event.peak_joint],
                          peak_residual_nm=f"{event.peak_residual:.3f}")
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        self.pub_event.publish(msg)

    def latency_stats(self) -> dict[str, float]:
        """Callback-to-publish latency percentiles [s] over the last samples."""
        if not self._latency:
            return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
        lat = np.array(self._latency)
        return {"p50": float(np.percentile(lat, 50)), "p99": float(np.percentile(lat, 99)),
                "max": float(lat.max())}

    def publish_diagnostics(self) -> None:
        """Health (estimation/health.py: level, message with counts and reasons), rate, latency,
        dropped samples and set-up on /diagnostics."""
        if not self.context.ok():
            return
        core = self.core
        robot = core.model.robot if core is not None else str(self.params["ur_type"]
                                                               or self.params["robot"])
        status = DiagnosticStatus(name="delan_ros: estimator", hardware_id=robot)
        if core is None:
            health = self.health.report(CoreStatus())
            values = {"model": self.model_name}
        else:
            stats = self.sync.stats
            health = self.health.report(core.status(), stats.dropped, stats.messages)
            values = self._values()
        status.level, status.message = LEVEL[health.level], health.message
        values.update(health.values)
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    def _values(self) -> dict[str, str]:
        """The key / value pairs of a running estimator's diagnostics."""
        times = np.array(self._emit_times)
        recent = times[times > time.perf_counter() - 5.0] if times.size else times
        rate = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 2 else 0.0
        lat = self.latency_stats()
        stats = self.sync.stats
        core = self.core
        return {"rate_hz": f"{rate:.1f}", "latency_p50_ms": f"{lat['p50'] * 1e3:.3f}",
                "latency_p99_ms": f"{lat['p99'] * 1e3:.3f}", "published": str(self.published),
                "dropped": str(stats.dropped_total + self.bad_messages),
                "dropped_by_reason": str(dict(stats.dropped, bad_message=self.bad_messages)),
                "without_wrench": str(stats.without_wrench), "resets": str(stats.resets),
                "model": self.model_name, "effort_is": self.config.effort_is,
                "payload_mass": f"{core.adjust.payload_mass:g}",
                "collision": str(core.detector.active),
                "collision_detection": ("off" if not core.collision_enabled else "on" if
                                        core.labels.warning is None else
                                        "paused: currents look mislabelled"),
                "collision_gate": "open" if self.gate.open else f"closed: {self.gate.reason}",
                "latency_samples": str(self.config.latency_samples),
                "wrench_mode": self.config.wrench_mode,
                "wrench_jacobian": core.wrench.source_name,
                "wrench_std": " ".join(f"{x:.3g}" for x in core.wrench.last_std),
                "wrench_std_source": core.wrench_sigma_source,
                "wrench_bias": " ".join(f"{x:.3g}" for x in core.wrench.bias),
                "wrench_status": self._wrench_status[1] if self._wrench_status else "",
                "collision_thresholds": (
                    f"calibrated (false_alarms_per_hour {self.config.false_alarms_per_hour:g}, "
                    f"{self.config.contact_statistic})" if core.contact is not None
                    else "static (params)")}

    # -- runtime parameters ---------------------------------------------------------------------
    def on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Accept runtime-changeable parameters whose new config is valid (EstimatorConfig checks)."""
        changes: dict[str, Any] = {}
        for param in params:
            if param.name not in RUNTIME:
                return SetParametersResult(successful=False, reason=f"'{param.name}' is read at "
                                                                    "start-up; restart the node")
            changes[param.name] = param.value
        try:
            replace(self.config, **changes)
        except (TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def on_parameters_set(self, params: list[Parameter]) -> None:
        """Apply accepted changes to the running core (no restart)."""
        changes = {p.name: p.value for p in params}
        self.params.update(changes)
        cfg = replace(self.config, **changes)
        core = self.core
        if changes.keys() & {"payload_mass", "payload_com"}:
            core.set_payload(cfg.payload_mass, np.array(cfg.payload_com))
        if "gravity" in changes:
            core.set_gravity(np.array(cfg.gravity))
        if changes.keys() & {"threshold_static", "threshold_velocity", "threshold_acceleration"}:
            core.set_thresholds(np.array(cfg.threshold_static), np.array(cfg.threshold_velocity),
                                np.array(cfg.threshold_acceleration))
        if "observer_gain" in changes:
            core.set_observer_gain(np.array(cfg.observer_gain))
        if changes.keys() & {"release_ratio", "release_s"}:
            core.set_release(cfg.release_ratio, cfg.release_s)
        if "effort_is" in changes:
            core.set_effort_is(cfg.effort_is)
        self.config = core.config = cfg
        self.get_logger().info("parameters changed at runtime: " + ", ".join(
            f"{p.name}={p.value}" for p in params))


def main(args: list[str] | None = None) -> int:
    keep_heap_memory()  # this process does only the estimator: glibc may keep its batch memory
    return spin_node(EstimatorNode, args, executor=events_executor)


if __name__ == "__main__":
    sys.exit(main())
