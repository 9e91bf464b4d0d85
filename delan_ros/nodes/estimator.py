"""`estimator` node: predicted currents, external torque, momentum residual, collision flag and
events, sensorless tool wrench (``~/zero_wrench`` zeroes its bias).

A thin shell: parameters -> estimation/settings.py, messages <-> estimation/online.py, its reports ->
/diagnostics and the event / wrench-status topics. Parameters: params/estimator.yaml; payload,
gravity, thresholds, observer gains and ``effort_is`` change at runtime (``ros2 param set /estimator
payload_mass 2.5``) inside the ranges of estimation/limits.py (outside: refused with the reason).

Start-up: a bad parameter, an unknown robot or effort kind is one error line and exit status 1. The
robot is ``ur_type`` or ``robot`` when given, else the model file's (as ``delan replay``). An unusable
model file (unreadable, NaN weights, another robot's) is not replaced: no estimate, ERROR with the
reason on /diagnostics until restarted with a usable model.
"""

from __future__ import annotations

import sys
from array import array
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
from delan_ros.estimation.core import EstimatorCore, make_model
from delan_ros.estimation.health import HealthMonitor, WarningLog
from delan_ros.estimation.limits import RANGES
from delan_ros.estimation.online import Emission, OnlineEstimator, Report, fatal_report
from delan_ros.estimation.settings import DEFAULTS, check_start
from delan_ros.models.fast import keep_heap_memory
from delan_ros.nodes.spin import StartError, declare_parameters, events_executor, spin_node

LEVEL = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _diagnostic(name: str, robot: str, report: Report, stamp_ns: int | None = None) -> Any:
    """A one-status DiagnosticArray of a report (header stamp: ``stamp_ns`` when given)."""
    status = DiagnosticStatus(name=name, hardware_id=robot, level=LEVEL[report.level],
                              message=report.message)
    status.values = [KeyValue(key=k, value=v) for k, v in report.values.items()]
    msg = DiagnosticArray(status=[status])
    if stamp_ns is not None:
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


class EstimatorNode(Node):
    """Subscribes the CONTRACT inputs, runs the estimator, publishes its outputs."""

    ROS_NAME = "estimator"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.ROS_NAME, **kwargs)
        p = declare_parameters(self, DEFAULTS, descriptions={name: RANGES[name].describe()
                                                             for name in RANGES if name in DEFAULTS})
        self.params = p
        self.warnings = WarningLog(self.get_logger().warning)
        try:
            start = check_start(p)
        except ValueError as error:
            raise StartError(str(error)) from None
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(float(p["diagnostics_period_s"]), self.publish_diagnostics)
        self.core: EstimatorCore | None = None
        self.model_name = str(p["model"]) or "nominal"
        self.robot = str(p["ur_type"] or p["robot"])  # the model's once it is loaded
        try:
            model = make_model(str(p["model"]), start.robot)
        except (ValueError, OSError) as error:
            fatal = (f"cannot use model '{p['model']}': {error}; NOT estimating (no outputs) "
                     "until restarted with a usable model")
            self.health = HealthMonitor(fatal=fatal)
            self.warnings.keep(fatal)
            self.get_logger().error(fatal)
            self.add_on_set_parameters_callback(lambda _: SetParametersResult(
                successful=False, reason="not estimating (the model is unusable): restart the node"))
            return
        try:  # settings that do not fit this robot / model (accel_cutoff_hz above half its rate)
            self.core = EstimatorCore(model, start.config, warn=self.warnings.warn)
        except ValueError as error:
            raise StartError(f"estimator cannot start: {error}") from None
        self.robot = model.robot
        self.online = OnlineEstimator(self.core, start.frames, self._publish, self.warnings,
                                      tf_prefix=str(p["tf_prefix"]), measure_tcp=not any(p["tcp_offset"]))
        self.health = self.online.health
        self._names = self.online.names
        self._out_msgs = [JointState(name=self._names) for _ in range(3)]  # reused: names on change
        self._bool = Bool()
        self._wrench_msg = WrenchStamped()
        self._wrench_msg.header.frame_id = T.TOOL_FRAME
        depth, keep, reliable = int(p["qos_depth"]), HistoryPolicy.KEEP_LAST, ReliabilityPolicy.RELIABLE
        sub_qos = QoSProfile(depth=depth, history=keep, reliability=reliable if p["qos_reliability"]
                             == "reliable" else ReliabilityPolicy.BEST_EFFORT)
        pub_qos = QoSProfile(depth=depth, history=keep, reliability=reliable)
        self.pub_current = self.create_publisher(JointState, p["predicted_currents_topic"], pub_qos)
        self.pub_external = self.create_publisher(JointState, p["external_torque_topic"], pub_qos)
        self.pub_residual = self.create_publisher(JointState, p["collision_residual_topic"], pub_qos)
        self.pub_collision = self.create_publisher(Bool, p["collision_topic"], pub_qos)
        self.pub_wrench = self.create_publisher(WrenchStamped, p["estimated_wrench_topic"], pub_qos)
        self.pub_event = self.create_publisher(DiagnosticArray, p["collision_event_topic"], pub_qos)
        self.pub_wrench_status = self.create_publisher(
            DiagnosticArray, p["estimated_wrench_status_topic"], pub_qos)
        self.create_service(Trigger, "~/zero_wrench", self.on_zero_wrench)
        for key, signal in (("robot_mode_topic", "robot_mode"), ("safety_mode_topic", "safety_mode")):
            self.create_subscription(Int32, p[key], lambda m, s=signal: self.online.mode(**{s: m.data}), 10)
        self.create_subscription(Bool, p["freedrive_topic"],
                                 lambda m: self.online.mode(freedrive=m.data), 10)
        self.create_subscription(JointState, p["joint_states_topic"], self.on_joint_state, sub_qos)
        self.create_subscription(JointState, p["motor_currents_topic"], self.on_currents, sub_qos)
        self.create_subscription(WrenchStamped, p["wrench_topic"], self.on_wrench, sub_qos)
        if self.online.measure_tcp:  # the TCP offset measured from the driver's TCP pose
            self.create_subscription(PoseStamped, p["tcp_pose_topic"], self.on_tcp_pose, sub_qos)
        self.create_timer(self.online.quiet_s / 2, self.release_stale)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.add_post_set_parameters_callback(self.on_parameters_set)
        self.get_logger().info(
            f"delan_ros estimator {__version__} started: model {self.model_name} ({self.robot}), "
            f"effort_is {start.config.effort_is}, qdd delay {self.core.qdd_delay_s * 1e3:.1f} ms, "
            f"listening on {p['joint_states_topic']}, {p['motor_currents_topic']}, {p['wrench_topic']}")
        if self.core.model_warning:
            self.get_logger().warning(self.core.model_warning)

    # -- inputs ---------------------------------------------------------------------------------
    def on_joint_state(self, msg: JointState) -> None:
        if self.context.ok():  # else a backlog after shutdown: nothing to publish to
            self.online.joint_state(_stamp_ns(msg.header), msg.name, msg.position, msg.velocity,
                                    msg.effort)

    def on_currents(self, msg: JointState) -> None:
        if self.context.ok():
            self.online.currents(_stamp_ns(msg.header), msg.name, msg.effort)

    def on_wrench(self, msg: WrenchStamped) -> None:
        if self.context.ok():
            f, m = msg.wrench.force, msg.wrench.torque
            self.online.wrench(_stamp_ns(msg.header), msg.header.frame_id,
                               [f.x, f.y, f.z, m.x, m.y, m.z])

    def on_tcp_pose(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        offset = self.online.tcp_pose(_stamp_ns(msg.header), [p.x, p.y, p.z], [o.x, o.y, o.z, o.w])
        if offset is not None:
            self.get_logger().info(f"TCP offset from {self.params['tcp_pose_topic']}: "
                                   f"{np.round(offset, 4).tolist()} [m, rad] in tool0")

    def release_stale(self) -> None:
        if self.context.ok():
            self.online.release_stale()

    def on_zero_wrench(self, request: Any, response: Any) -> Any:
        """~/zero_wrench (std_srvs/Trigger): the recent estimate becomes the wrench bias."""
        try:
            bias = self.core.zero_wrench()
        except ValueError as error:
            response.success, response.message = False, str(error)
            return response
        response.success = True
        response.message = "wrench zeroed, bias " + " ".join(f"{x:.2f}" for x in bias)
        self.get_logger().info(response.message)
        return response

    # -- outputs --------------------------------------------------------------------------------
    def _publish(self, e: Emission) -> None:
        """One emission: outputs with the input stamp, flag, wrench, status and event on change."""
        out = e.output
        if out is not None:
            if self.online.names is not self._names:  # the tf prefix found on the inputs
                self._names = self.online.names
                for msg in self._out_msgs:
                    msg.name = self._names
            sec, nanosec = divmod(e.stamp_ns, 1_000_000_000)
            for pub, msg, values in ((self.pub_current, self._out_msgs[0], out.predicted_current),
                                     (self.pub_external, self._out_msgs[1], out.external_torque),
                                     (self.pub_residual, self._out_msgs[2], out.residual)):
                msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
                effort = array("d")
                effort.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
                msg.effort = effort
                pub.publish(msg)
        self._bool.data = e.collision
        self.pub_collision.publish(self._bool)
        if out is not None:
            w = self._wrench_msg
            w.header.stamp.sec, w.header.stamp.nanosec = sec, nanosec
            f, m = w.wrench.force, w.wrench.torque
            f.x, f.y, f.z, m.x, m.y, m.z = (float(x) for x in out.wrench)
            self.pub_wrench.publish(w)
        if e.wrench_status is not None:
            self.pub_wrench_status.publish(_diagnostic("delan_ros: wrench", self.robot,
                                                       e.wrench_status, e.stamp_ns))
        if e.event is not None:
            self.pub_event.publish(_diagnostic("delan_ros: collision", self.robot, e.event,
                                               e.stamp_ns))

    def publish_diagnostics(self) -> None:
        """The estimator's report (estimation/online.py, health.py) on /diagnostics."""
        if not self.context.ok():
            return
        report = (self.online.diagnostics(self.model_name) if self.core is not None
                  else fatal_report(self.health, self.model_name))
        msg = _diagnostic("delan_ros: estimator", self.robot, report)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    # -- runtime parameters ---------------------------------------------------------------------
    def on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Accept runtime-changeable parameters whose new config is valid (core.reconfigure)."""
        answer = self.core.reconfigure({p.name: p.value for p in params}, apply=False)
        return SetParametersResult(successful=answer.accepted, reason=answer.reason)

    def on_parameters_set(self, params: list[Parameter]) -> None:
        """Apply accepted changes to the running core (no restart)."""
        changes = {p.name: p.value for p in params}
        self.params.update(changes)
        self.core.reconfigure(changes)
        self.get_logger().info("parameters changed at runtime: " + ", ".join(
            f"{p.name}={p.value}" for p in params))


def main(args: list[str] | None = None) -> int:
    keep_heap_memory()  # this process does only the estimator: glibc may keep its batch memory
    return spin_node(EstimatorNode, args, executor=events_executor)


if __name__ == "__main__":
    sys.exit(main())
