"""`rtde_bridge` node: a UR controller's RTDE stream (ur_rtde, read-only) -> CONTRACT input topics.

Publishes /joint_states (effort = motor current, like the UR driver with currents as efforts),
/motor_currents, the flange wrench, /tcp_pose, /tcp_twist, /rtde/joint_temperatures,
/rtde/ft_raw_wrench, /rtde/robot_mode and /rtde/safety_mode, a gap marker
(/rtde_bridge/lost_samples) and /diagnostics (rate, lost samples, gaps, reconnects). The reading runs
in a background thread (delan_ros.rtde.bridge); stamps are the controller timestamps mapped to ROS
time at the first sample. An unreachable controller is reported (log, /diagnostics ERROR) within
seconds and retried with back-off; a controller lacking a required output is reported once.
"""

from __future__ import annotations

import sys
import threading
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Int32

from delan_ros import __version__
from delan_ros import topics as T
from delan_ros.estimation.limits import range_errors
from delan_ros.nodes.spin import StartError, declare_parameters, spin_node
from delan_ros.robot.params import JOINT_NAMES
from delan_ros.rtde.bridge import BridgeSample, Gap, RtdeBridge
from delan_ros.rtde.probe import RtdeConnectionError, RtdeRecipeError
from delan_ros.rtde.record import FT_NAMES

DEFAULTS: dict[str, Any] = {
    "robot_ip": "", "frequency": 0.0, "tcp_offset": [0.0] * 6, "connect_timeout": 3.0,
    "robot": "ur10e", "rt_priority": 0,
    **{key: T.relative(topic) for key, topic in {  # relative names: -r __ns:=/ur moves them all
        "joint_states_topic": T.JOINT_STATES, "motor_currents_topic": T.MOTOR_CURRENTS,
        "wrench_topic": T.WRENCH, "tcp_pose_topic": T.TCP_POSE, "tcp_twist_topic": T.TCP_TWIST,
        "joint_temperatures_topic": T.RTDE_JOINT_TEMPERATURES,
        "ft_raw_wrench_topic": T.RTDE_FT_RAW_WRENCH, "robot_mode_topic": T.RTDE_ROBOT_MODE,
        "safety_mode_topic": T.RTDE_SAFETY_MODE, "lost_samples_topic": T.RTDE_LOST_SAMPLES,
    }.items()},
    "qos_depth": 1000, "diagnostics_period_s": 1.0,
}


def _time(stamp_ns: int) -> Time:
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


class RtdeBridgeNode(Node):
    """Publishes a controller's RTDE stream on the CONTRACT topics."""

    ROS_NAME = "rtde_bridge"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.ROS_NAME, **kwargs)
        p = declare_parameters(self, DEFAULTS, loose_floats_only=True)  # frequency:=500 too
        bad = range_errors({k: p[k] for k in ("qos_depth", "diagnostics_period_s")})
        if bad:
            raise StartError("rtde_bridge cannot start: " + "; ".join(bad))
        qos = QoSProfile(depth=int(p["qos_depth"]), reliability=ReliabilityPolicy.RELIABLE)
        self.names = list(JOINT_NAMES)
        self.pub_js = self.create_publisher(JointState, p["joint_states_topic"], qos)
        self.pub_mc = self.create_publisher(JointState, p["motor_currents_topic"], qos)
        self.pub_wrench = self.create_publisher(WrenchStamped, p["wrench_topic"], qos)
        self.pub_pose = self.create_publisher(PoseStamped, p["tcp_pose_topic"], qos)
        self.pub_twist = self.create_publisher(TwistStamped, p["tcp_twist_topic"], qos)
        self.pub_extra = {
            "joint_temperatures": self.create_publisher(JointState, p["joint_temperatures_topic"], qos),
            "ft_raw_wrench": self.create_publisher(JointState, p["ft_raw_wrench_topic"], qos)}
        self.pub_robot_mode = self.create_publisher(Int32, p["robot_mode_topic"], qos)
        self.pub_safety_mode = self.create_publisher(Int32, p["safety_mode_topic"], qos)
        self.pub_lost = self.create_publisher(Int32, p["lost_samples_topic"], qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        offset = [float(v) for v in p["tcp_offset"]]
        try:
            self.bridge = RtdeBridge(
                p["robot_ip"], float(p["frequency"]) or None, tcp_offset=offset,
                clock_ns=lambda: self.get_clock().now().nanoseconds,
                connect_timeout=float(p["connect_timeout"]), robot=p["robot"] or None,
                rt_priority=int(p["rt_priority"]))
        except (TypeError, ValueError, OSError) as error:
            raise StartError(f"rtde_bridge cannot start: {error}") from None
        self._stop = threading.Event()
        self._last_samples = 0
        self._last_lost = 0
        self._error: str | None = None
        self._period = float(p["diagnostics_period_s"])
        self.create_timer(self._period, self._diagnostics)
        self._thread = threading.Thread(target=self._run, name="rtde-bridge", daemon=True)
        self._thread.start()
        self.get_logger().info(f"delan_ros rtde_bridge {__version__} started "
                               f"(controller {p['robot_ip'] or 'not set'})")

    def _run(self) -> None:
        """Connect (retrying with back-off while the controller is unreachable), then stream."""
        log = self.get_logger()
        if not self.bridge.host:
            self._error = "no controller address: --ros-args -p robot_ip:=<ip>"
            log.error(self._error)
            return
        delay = 0.5
        while not self._stop.is_set():
            try:
                self.bridge.connect()
                break
            except RtdeRecipeError as error:  # permanent: this controller cannot serve the topics
                self._error = str(error)
                log.error(self._error)
                return
            except RtdeConnectionError as error:
                self._error = str(error)
                log.error(f"{error} (retrying in {delay:.1f} s)")
                self._stop.wait(delay)
                delay = min(2 * delay, 5.0)
        if self._stop.is_set():
            return
        self._error = None
        log.info(f"streaming {self.bridge.host} at {self.bridge.frequency:g} Hz")
        try:
            self.bridge.run(self, stop=self._stop)
        except Exception as error:  # noqa: BLE001 - reported on /diagnostics and the log
            self._error = str(error)
            log.error(f"RTDE bridge stopped: {error}")

    # -- sink -----------------------------------------------------------------------------------
    def write_sample(self, s: BridgeSample) -> None:
        """Publish one controller cycle (called from the bridge thread)."""
        stamp = _time(s.stamp_ns)
        js = JointState()
        js.header.stamp = stamp
        js.name = self.names
        js.position, js.velocity, js.effort = s.q.tolist(), s.qd.tolist(), s.current.tolist()
        self.pub_js.publish(js)
        mc = JointState()
        mc.header.stamp = stamp
        mc.name = self.names
        mc.effort = js.effort
        self.pub_mc.publish(mc)
        w = WrenchStamped()
        w.header.stamp, w.header.frame_id = stamp, T.TOOL_FRAME
        f = s.wrench.tolist()
        (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z,
         w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z) = f
        self.pub_wrench.publish(w)
        ps = PoseStamped()
        ps.header.stamp, ps.header.frame_id = stamp, T.BASE_FRAME
        x = s.tcp_pose.tolist()
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = x[:3]
        (ps.pose.orientation.x, ps.pose.orientation.y, ps.pose.orientation.z,
         ps.pose.orientation.w) = x[3:]
        self.pub_pose.publish(ps)
        tw = TwistStamped()
        tw.header.stamp, tw.header.frame_id = stamp, T.BASE_FRAME
        v = s.tcp_twist.tolist()
        tw.twist.linear.x, tw.twist.linear.y, tw.twist.linear.z = v[:3]
        tw.twist.angular.x, tw.twist.angular.y, tw.twist.angular.z = v[3:]
        self.pub_twist.publish(tw)
        for name, value in s.extras.items():
            ex = JointState()
            ex.header.stamp = stamp
            ex.name = self.names if name == "joint_temperatures" else list(FT_NAMES)
            ex.effort = value.tolist()
            self.pub_extra[name].publish(ex)
        if s.robot_mode is not None:
            self.pub_robot_mode.publish(Int32(data=s.robot_mode))
        if s.safety_mode is not None:
            self.pub_safety_mode.publish(Int32(data=s.safety_mode))

    def write_gap(self, gap: Gap) -> None:
        """Publish the gap marker and log it (never silent)."""
        self.pub_lost.publish(Int32(data=int(gap.lost)))
        st = self.bridge.stats  # the bridge's counters (a status value)
        self.get_logger().warning(f"RTDE gap: {gap.lost} controller cycle(s) lost ({gap.reason}); "
                                  f"{st.lost} in all", throttle_duration_sec=1.0)

    # -- diagnostics ----------------------------------------------------------------------------
    def _diagnostics(self) -> None:
        st = self.bridge.stats
        rate = (st.samples - self._last_samples) / self._period
        lost = st.lost - self._last_lost
        self._last_samples, self._last_lost = st.samples, st.lost
        status = DiagnosticStatus(name="rtde_bridge: RTDE stream", hardware_id=self.bridge.host)
        if self._error:
            status.level, status.message = DiagnosticStatus.ERROR, self._error
        elif rate < 0.9 * self.bridge.frequency:
            status.level, status.message = DiagnosticStatus.WARN, f"rate {rate:.0f} Hz"
        elif lost:
            status.level, status.message = DiagnosticStatus.WARN, f"{lost} samples lost"
        else:
            status.level, status.message = DiagnosticStatus.OK, "streaming"
        status.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ("rate_hz", f"{rate:.1f}"), ("frequency_hz", self.bridge.frequency),
            ("samples", st.samples), ("lost_samples", st.lost), ("gaps", st.gaps),
            ("reconnects", st.reconnects), ("loss_percent", f"{100 * st.loss_fraction:.3f}"))]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    def close(self) -> None:
        """Stop the bridge thread and disconnect (spin_node calls this on shutdown)."""
        self._stop.set()
        self._thread.join(timeout=3.0)
        self.bridge.close()


def main(args: list[str] | None = None) -> int:
    return spin_node(RtdeBridgeNode, args)


if __name__ == "__main__":
    sys.exit(main())
