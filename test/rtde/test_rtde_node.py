"""rtde_bridge node on real rclpy / DDS (localhost): topics carry exactly the streamed values."""

from __future__ import annotations

import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("rtde_receive")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402

from delan_ros import topics as T  # noqa: E402
from delan_ros.nodes.rtde_bridge import RtdeBridgeNode  # noqa: E402
from test_rtde_bridge import expected  # noqa: E402

TOPICS = {T.JOINT_STATES: JointState, T.MOTOR_CURRENTS: JointState, T.WRENCH: WrenchStamped,
          T.TCP_POSE: PoseStamped, T.TCP_TWIST: TwistStamped,
          T.RTDE_JOINT_TEMPERATURES: JointState, T.RTDE_ROBOT_MODE: Int32,
          T.RTDE_SAFETY_MODE: Int32, T.RTDE_LOST_SAMPLES: Int32, "/diagnostics": DiagnosticArray}


class Listener(Node):
    def __init__(self) -> None:
        super().__init__("rtde_test_listener")
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        self.got: dict[str, list] = {t: [] for t in TOPICS}
        self.subs = [self.create_subscription(m, t, lambda msg, t=t: self.got[t].append(msg), qos)
                     for t, m in TOPICS.items()]

    @property
    def received(self) -> int:
        return sum(map(len, self.got.values()))


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_node_publishes_streamed_values_at_stream_rate(server, source) -> None:
    rclpy.init()
    try:
        listener = Listener()
        node = RtdeBridgeNode(parameter_overrides=[Parameter("robot_ip", value=server.host),
                                                   Parameter("frequency", value=500)])  # int
        # The listener's messages wait in its reader queues (depth 5000) and are taken after the
        # run: executing 5,000 Python callbacks/s in this process would take the GIL from the
        # bridge thread under test, which then misses controller cycles on a slow machine (a real
        # subscriber runs in its own process). The node's executor runs throughout (diagnostics).
        ex_node, ex_listener = SingleThreadedExecutor(), SingleThreadedExecutor()
        ex_node.add_node(node)
        ex_listener.add_node(listener)
        try:
            t_end = time.monotonic() + 2.5
            while time.monotonic() < t_end:
                ex_node.spin_once(timeout_sec=0.05)
            node.close()
            for _ in range(25):  # what is in flight, and one more diagnostics message
                ex_node.spin_once(timeout_sec=0.05)
            idle_since = time.monotonic()
            while time.monotonic() - idle_since < 0.5:  # take everything that arrived
                before = listener.received
                ex_listener.spin_once(timeout_sec=0.05)
                if listener.received > before:
                    idle_since = time.monotonic()
            offset = node.bridge.stamp_offset_ns
            stats = node.bridge.stats
        finally:
            ex_node.shutdown()
            ex_listener.shutdown()
            node.destroy_node()
            listener.destroy_node()
    finally:
        rclpy.shutdown()
    js = listener.got[T.JOINT_STATES]
    assert len(js) > 500
    stamps = np.array([stamp_ns(m) for m in js])
    ct = (stamps - offset) * 1e-9
    exp = expected(source, ct)
    np.testing.assert_array_equal([m.position for m in js], exp["q"])
    np.testing.assert_array_equal([m.velocity for m in js], exp["qd"])
    np.testing.assert_array_equal([m.effort for m in js], exp["current"])  # effort = current
    assert list(js[0].name) == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    by_stamp = {T: {stamp_ns(m): m for m in listener.got[T]} for T in
                (T.MOTOR_CURRENTS, T.WRENCH, T.TCP_POSE, T.TCP_TWIST, T.RTDE_JOINT_TEMPERATURES)}
    for i, s in enumerate(stamps):
        np.testing.assert_array_equal(by_stamp[T.MOTOR_CURRENTS][s].effort, exp["current"][i])
        w = by_stamp[T.WRENCH][s]
        assert w.header.frame_id == "tool0"
        f, tq = w.wrench.force, w.wrench.torque
        np.testing.assert_array_equal([f.x, f.y, f.z, tq.x, tq.y, tq.z], exp["wrench"][i])
        p = by_stamp[T.TCP_POSE][s].pose
        np.testing.assert_array_equal([p.position.x, p.position.y, p.position.z, p.orientation.x,
                                       p.orientation.y, p.orientation.z, p.orientation.w],
                                      exp["tcp_pose"][i])
        v = by_stamp[T.TCP_TWIST][s].twist
        np.testing.assert_array_equal([v.linear.x, v.linear.y, v.linear.z, v.angular.x,
                                       v.angular.y, v.angular.z], exp["tcp_twist"][i])
        np.testing.assert_array_equal(by_stamp[T.RTDE_JOINT_TEMPERATURES][s].effort,
                                      exp["joint_temperatures"][i])
    ticks = np.round(np.diff(ct) * 500).astype(int)
    assert np.median(ticks) == 1  # the streamed rate, 500 Hz
    lost_published = sum(m.data for m in listener.got[T.RTDE_LOST_SAMPLES])
    assert lost_published == stats.lost  # every gap marked
    assert len(js) == stats.samples  # nothing lost between the node and a subscriber
    assert len(js) + stats.lost == ticks.sum() + 1  # received + counted losses = every tick
    assert {m.data for m in listener.got[T.RTDE_ROBOT_MODE]} == {7}
    assert {m.data for m in listener.got[T.RTDE_SAFETY_MODE]} == {1}
    diag = [kv for m in listener.got["/diagnostics"] for st in m.status for kv in st.values]
    assert {"rate_hz", "lost_samples", "gaps", "reconnects"} <= {kv.key for kv in diag}


def test_node_reports_unreachable_controller_within_seconds() -> None:
    import socket

    closed = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    closed.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        closed.bind(("127.0.0.1", 30004))  # bound, never listening: connections are refused
    except OSError:
        closed.close()
        pytest.skip("127.0.0.1:30004 is in use by another RTDE server")
    rclpy.init()
    try:
        listener = Listener()
        node = RtdeBridgeNode(parameter_overrides=[Parameter("robot_ip", value="127.0.0.1"),
                                                   Parameter("diagnostics_period_s", value=0.2)])
        ex = SingleThreadedExecutor()
        ex.add_node(listener)
        ex.add_node(node)
        t0 = time.monotonic()
        errors: list[str] = []
        try:
            while not errors and time.monotonic() - t0 < 5.0:
                ex.spin_once(timeout_sec=0.05)
                errors = [st.message for m in listener.got["/diagnostics"] for st in m.status
                          if st.level == st.ERROR]
        finally:
            node.close()
            ex.shutdown()
            node.destroy_node()
            listener.destroy_node()
    finally:
        rclpy.shutdown()
        closed.close()
    assert errors and "127.0.0.1:30004 refused" in errors[0]
    assert not listener.got[T.JOINT_STATES]


def test_executable_stops_on_sigint_without_an_error(server) -> None:
    """Issue 20 point 6: SIGINT while streaming stops the bridge thread before the context goes:
    exit 0, no '[ERROR] RTDE bridge stopped: Failed to publish: publisher's context is invalid'."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join([str(repo), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "delan_ros.nodes.rtde_bridge", "--ros-args",
                             "-r", "__ns:=/sigint", "-p", f"robot_ip:={server.host}"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if "streaming" in line or not line:
                break
        assert any("streaming" in line for line in lines), lines
        time.sleep(1.0)  # publishing from the bridge thread
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = "".join(lines) + out
    assert proc.returncode == 0, text
    assert "shutting down" in text, text  # the context was still valid when the node closed
    assert "[ERROR]" not in text and "Traceback" not in text and "context is invalid" not in text, text


@pytest.mark.parametrize("name, value, reason", [
    ("qos_depth", -5, "qos_depth must be a whole number"),
    ("diagnostics_period_s", 0.0, "diagnostics_period_s must be in"),
    ("robot", "ur11", "unknown robot 'ur11'"),
    ("frequency", -3.0, "RTDE frequency must be in (0, 500] Hz"),
])
def test_bad_start_parameters_are_one_error(name, value, reason) -> None:
    """A bad parameter stops the start with one reason (spin_node: one error line, exit 1)."""
    from delan_ros.nodes.spin import StartError

    rclpy.init()
    try:
        with pytest.raises(StartError, match="rtde_bridge cannot start") as info:
            RtdeBridgeNode(parameter_overrides=[Parameter(name, value=value)])
        assert reason in str(info.value)
    finally:
        rclpy.shutdown()
