"""The estimator beside the UR driver (issue 11 parts 4 and 5), real nodes on real DDS (localhost):
a namespace and the driver's tf_prefix, the wrench's frame_id, no silent fallback to the nominal
model, the launch file's parameter order; recorder and rtde_bridge follow the namespace too."""

from __future__ import annotations

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402

from delan_ros.data.bags import read_bag  # noqa: E402
from delan_ros.estimation.contacts import synthesize  # noqa: E402
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore, make_model  # noqa: E402
from delan_ros.estimation.sync import SyncedSample  # noqa: E402
from delan_ros.data.wrench_frame import wrench_tcp_to_tool0  # noqa: E402
from delan_ros.nodes.estimator import EstimatorNode  # noqa: E402
from delan_ros.resources import resource_dir  # noqa: E402
from delan_ros.robot.model import load_robot  # noqa: E402

from .rosutil import QOS, joint_state, spin_until, stamp_of  # noqa: E402

NAMES = list(load_robot("ur10e").joint_names)
UR = ["ur_" + n for n in NAMES]
MODEL = resource_dir("trained_models") / "ur10e_delan_motor.pt"
BAG = resource_dir("bags") / "ur10e_test_same_slice.mcap"
OUTPUTS = ("delan/predicted_currents", "delan/external_torque", "delan/collision_residual")
RELIABLE = ["-p", "qos_reliability:=reliable", "-p", "qos_depth:=3000"]
TCP = [0.01, -0.02, 0.15, 0.2, -0.3, 0.9]


class DriverSide(Node):
    """Plays the UR driver's topics under ``ns`` and listens to the estimator's outputs there."""

    def __init__(self, ns: str) -> None:
        super().__init__("driver_side")
        self.pub = {"js": self.create_publisher(JointState, f"{ns}/joint_states", QOS),
                    "mc": self.create_publisher(JointState, f"{ns}/motor_currents", QOS),
                    "w": self.create_publisher(WrenchStamped,
                                               f"{ns}/force_torque_sensor_broadcaster/wrench", QOS)}
        self.got: dict[str, list] = {t: [] for t in OUTPUTS + ("delan/collision",)}
        for topic in OUTPUTS:
            self.create_subscription(JointState, f"{ns}/{topic}", self.got[topic].append, QOS)
        self.create_subscription(Bool, f"{ns}/delan/collision", self.got["delan/collision"].append,
                                 QOS)
        self.diags: list = []
        self.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 10)


def _start(ns: str, args: list[str]):
    est = EstimatorNode(cli_args=["--ros-args", *args, *RELIABLE])
    side = DriverSide(ns)
    ex = SingleThreadedExecutor()
    ex.add_node(est)
    ex.add_node(side)
    pubs = [est.pub_current, est.pub_external, est.pub_residual, est.pub_collision]
    assert spin_until(ex, lambda: all(p.get_subscription_count() >= 1 for p in side.pub.values())
                      and all(p.get_subscription_count() >= 1 for p in pubs), 20.0)
    return est, side, ex


def _stop(est, side, ex) -> None:
    ex.shutdown()
    est.destroy_node()
    side.destroy_node()


def _wrench(stamp: int, w, frame: str) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)
    msg.header.frame_id = frame
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, m.x, m.y, m.z = (float(x) for x in w)
    return msg


def _play(ex, side, samples, est) -> None:
    """Publish sample by sample, as a driver does in real time: the next sample goes out when the
    estimator has taken this one's current (a 2-core CI machine would otherwise queue them all)."""
    for k, messages in enumerate(samples):
        for key, msg in messages:
            side.pub[key].publish(msg)
        spin_until(ex, lambda: est.online.sync.stats.received["currents"] > k, 2.0)


def test_namespaced_driver_with_tf_prefix_is_answered_under_the_namespace(ros) -> None:
    """Done-when of issue 11: -r __ns:=/ur -p tf_prefix:=ur_ -p model:=... -p robot:=ur10e answers
    /ur/joint_states with ur_-prefixed names on /ur/delan/* for >= 95 % of the samples, with the
    input stamps (real UR10e data, the bundled trained model)."""
    rec = read_bag(BAG, "ur10e")
    n = 400
    est, side, ex = _start("/ur", ["-r", "__ns:=/ur", "-p", "tf_prefix:=ur_", "-p",
                                   f"model:={MODEL}", "-p", "robot:=ur10e"])
    try:
        assert est.pub_current.topic_name == "/ur/delan/predicted_currents"
        msgs = [[("js", joint_state(int(s), UR[::-1], rec.q[k][::-1], rec.qd[k][::-1])),
                 ("mc", joint_state(int(s), UR, effort=rec.current[k]))]
                for k, s in enumerate(rec.stamps[:n])]
        _play(ex, side, msgs, est)
        spin_until(ex, lambda: all(len(v) >= n for v in side.got.values()), 30.0)
        core = EstimatorCore(make_model(str(MODEL), "ur10e"), EstimatorConfig())  # online, as the node
        outs = [core.process(SyncedSample(int(rec.stamps[k]), rec.q[k], rec.qd[k], rec.current[k],
                                          "motor_currents", None)) for k in range(n)]
        ref = {o.stamp_ns: o.predicted_current for o in outs + [core.flush()] if o is not None}
        index = {int(s): k for k, s in enumerate(rec.stamps[:n])}
        for topic in OUTPUTS:
            got = side.got[topic]
            assert len(got) >= 0.95 * n, (topic, len(got))
            stamps = [stamp_of(m) for m in got]
            assert all(s in index for s in stamps) and stamps == sorted(stamps), topic
            assert list(got[0].name) == UR, topic
        got = side.got["delan/predicted_currents"]
        values = np.array([list(m.effort) for m in got])
        np.testing.assert_allclose(values, [ref[stamp_of(m)] for m in got], atol=1e-9)
        assert len(side.got["delan/collision"]) >= 0.95 * n
        assert est.online.bad_messages == 0 and est.core.collision_enabled
    finally:
        _stop(est, side, ex)


def test_wrench_frame_id_is_honoured(ros) -> None:
    """tool0_controller (the TCP) with tcp_offset gives the predictions of the same wrench sent in
    tool0; an unknown frame is dropped with a (throttled) warning and the samples go on."""
    d = synthesize(load_robot("ur10e"), 0.3, n_contacts=1, force_n=80.0, contact_s=0.1,
                   quiet_s=0.05, seed=9)
    n = d.stamps.shape[0]
    # the wrench as the driver gives it in the TCP frame: inverse of the tool0 -> TCP change
    rng = np.random.default_rng(1)
    w_tcp = rng.normal(0, 30, (n, 6))
    w_tool0 = wrench_tcp_to_tool0(w_tcp, TCP)
    est, side, ex = _start("/ur", ["-r", "__ns:=/ur", "-p", "tf_prefix:=ur_", "-p",
                                   f"tcp_offset:={TCP}"])
    try:
        msgs = [[("js", joint_state(int(s), UR, d.q[k], d.qd[k])),
                 ("mc", joint_state(int(s), UR, effort=d.current[k])),
                 ("w", _wrench(s, w_tcp[k], "ur_tool0_controller" if k < n - 20 else "camera_link"))]
                for k, s in enumerate(d.stamps)]
        _play(ex, side, msgs, est)
        assert spin_until(ex, lambda: len(side.got["delan/predicted_currents"]) >= n, 30.0)
        ref = EstimatorCore(make_model(None, "ur10e"), EstimatorConfig()).process_batch(
            d.stamps, d.q, d.qd, d.current, w_tool0)
        values = np.array([list(m.effort) for m in side.got["delan/predicted_currents"]])
        np.testing.assert_allclose(values[:n - 20], ref.predicted_current[:n - 20], atol=1e-9)
        without = make_model(None, "ur10e").predict(d.q[-20:], d.qd[-20:], ref.qdd[-20:]).current
        np.testing.assert_allclose(values[n - 20:], without, atol=1e-9)  # no wrench: dropped
        assert est.online.bad_messages == 20
        assert any("unknown frame 'camera_link'" in w for w in est.warnings)
    finally:
        _stop(est, side, ex)


def test_tcp_offset_from_the_drivers_tcp_pose(ros) -> None:
    """No tcp_offset set: the driver's /tcp_pose_broadcaster/pose against the flange FK of the same
    stamp gives it (the TCP pose from a Pinocchio model with a TCP frame); before any pose, a
    tool0_controller wrench is refused."""
    import pinocchio as pin
    from geometry_msgs.msg import PoseStamped

    robot = load_robot("ur10e")
    model = robot.model.copy()
    tool0 = model.frames[robot.tool0_id]
    tcp = model.addFrame(pin.Frame("tcp", tool0.parentJoint, robot.tool0_id, tool0.placement
                                   * pin.SE3(pin.exp3(np.array(TCP[3:])), np.array(TCP[:3])),
                                   pin.FrameType.OP_FRAME))
    data = model.createData()
    q = np.array([0.4, -1.1, 1.3, -0.7, 1.1, 0.2])
    pin.framesForwardKinematics(model, data, q)
    est = EstimatorNode(cli_args=["--ros-args", "-p", "tf_prefix:=ur_"])
    try:
        assert est.online.frames.tcp_offset is None
        est.on_wrench(_wrench(1_000_000_000, np.ones(6), "ur_tool0_controller"))
        assert est.online.bad_messages == 1 and any("no TCP offset" in w for w in est.warnings)
        est.on_joint_state(joint_state(1_000_000_000, UR, q, np.zeros(6)))
        pose = PoseStamped()
        pose.header.stamp.sec = 1
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = data.oMf[tcp].translation
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = pin.Quaternion(data.oMf[tcp].rotation).coeffs()
        est.on_tcp_pose(pose)
        np.testing.assert_allclose(est.online.frames.tcp_offset, TCP, atol=1e-9)
    finally:
        est.destroy_node()


def test_wrench_frame_takes_the_prefix_found_on_the_joint_names(ros) -> None:
    """tf_prefix not set: the prefix detected on the joint names (ur_) reads the wrench's frame_id
    too (ur_tool0), as the bag commands do; before, that frame was unknown and dropped."""
    est = EstimatorNode(cli_args=["--ros-args"])
    try:
        est.on_joint_state(joint_state(1_000_000_000, UR, np.array([0.4, -1.1, 1.3, -0.7, 1.1, 0.2]),
                                       np.zeros(6)))
        est.on_wrench(_wrench(1_000_000_000, np.ones(6), "ur_tool0"))
        assert est.online.bad_messages == 0, est.warnings
        est.on_wrench(_wrench(1_001_000_000, np.ones(6), "camera_ur_tool0"))
        assert est.online.bad_messages == 1
    finally:
        est.destroy_node()


def test_no_model_warns_and_keeps_collision_detection_off_on_real_data(ros, capfd) -> None:
    """Without model:= on contact-free real UR10e data: a WARN naming consequence and fix,
    /diagnostics WARN, no collision flagged (44 % of the samples were, with diagnostics OK)."""
    rec = read_bag(BAG, "ur10e")
    n = 800
    flags = {}
    for forced in (False, True):
        args = ["-p", "collision_without_model:=true"] if forced else []
        est, side, ex = _start("", args)
        try:
            msgs = [[("js", joint_state(int(s), NAMES, rec.q[k], rec.qd[k])),
                     ("mc", joint_state(int(s), NAMES, effort=rec.current[k]))]
                    for k, s in enumerate(rec.stamps[:n])]
            _play(ex, side, msgs, est)
            spin_until(ex, lambda: len(side.got["delan/collision"]) >= n, 10.0)
            assert len(side.got["delan/collision"]) >= 0.95 * n
            flags[forced] = np.array([m.data for m in side.got["delan/collision"]])
            est.publish_diagnostics()
            assert spin_until(ex, lambda: bool(side.diags), 10.0)
            status = side.diags[-1].status[0]
            values = {kv.key: kv.value for kv in status.values}
            assert status.level == DiagnosticStatus.WARN
            assert "no trained model" in status.message and "model:=" in status.message
            assert values["collision_detection"] == ("on" if forced else "off")
        finally:
            _stop(est, side, ex)
    assert not flags[False].any()
    assert flags[True].mean() > 0.3  # the nominal model flags half of this contact-free stretch
    log = capfd.readouterr().err
    assert "no trained model" in log and "false collisions" in log and "--write-overlay" in log


def test_overlay_model_turns_collision_detection_on(ros, tmp_path) -> None:
    from delan_ros.sim.overlay import write_overlay

    overlay = write_overlay(tmp_path / "unit.yaml", "ur10e", {"viscous_friction": {"b": [5.0] * 6}})
    est = EstimatorNode(cli_args=["--ros-args", "-p", f"model:={overlay}"])
    try:
        assert est.core.model_kind == "overlay" and est.core.collision_enabled
        assert est.core.model_warning is None and est.model_name == str(overlay)
    finally:
        est.destroy_node()


def test_users_params_file_wins_over_the_launch_defaults(ros, tmp_path) -> None:
    """launch/estimator.launch.py passes [params_file, launch_overrides(...)]: the arguments not
    given on the command line must not override the user's file (model, effort_is)."""
    import yaml

    from delan_ros.nodes.launch_args import launch_overrides

    user = tmp_path / "mine.yaml"
    user.write_text(yaml.safe_dump({"estimator": {"ros__parameters": {
        "model": str(MODEL), "effort_is": "torque", "tf_prefix": "ur_"}}}))
    defaults = launch_overrides({"model": "", "robot": "", "ur_type": "", "effort_is": "",
                                 "tf_prefix": ""})
    assert defaults == {}
    given = launch_overrides({"model": "", "robot": "ur10e", "effort_is": "current",
                              "tf_prefix": ""})
    assert given == {"robot": "ur10e", "effort_is": "current"}
    for overrides, effort in ((defaults, "torque"), (given, "current")):
        second = tmp_path / "launch.yaml"  # what launch_ros writes for the dict entry
        second.write_text(yaml.safe_dump({"/**": {"ros__parameters": overrides or {"robot": "ur10e"}}}))
        node = EstimatorNode(cli_args=["--ros-args", "--params-file", str(user), "--params-file",
                                       str(second)])
        try:
            assert node.model_name == str(MODEL) and node.params["effort_is"] == effort
            assert node.online.order.tf_prefix == "ur_"
        finally:
            node.destroy_node()


def test_recorder_and_rtde_bridge_follow_the_namespace(ros, tmp_path) -> None:
    from delan_ros.nodes.recorder import RecorderNode
    from delan_ros.nodes.rtde_bridge import RtdeBridgeNode

    bridge = RtdeBridgeNode(cli_args=["--ros-args", "-r", "__ns:=/ur"])
    try:
        assert bridge.pub_js.topic_name == "/ur/joint_states"
        assert bridge.pub_wrench.topic_name == "/ur/force_torque_sensor_broadcaster/wrench"
    finally:
        bridge._stop.set()
        bridge.destroy_node()
    recorder = RecorderNode(cli_args=["--ros-args", "-r", "__ns:=/ur", "-p",
                                      f"output_dir:={tmp_path}", "-p", "prefix:=run"])
    side = DriverSide("/ur")
    ex = SingleThreadedExecutor()
    ex.add_node(recorder)
    ex.add_node(side)
    d = synthesize(load_robot("ur10e"), 0.2, seed=10)
    n = d.stamps.shape[0]
    try:
        assert spin_until(ex, lambda: side.pub["js"].get_subscription_count() >= 1
                          and side.pub["mc"].get_subscription_count() >= 1, 20.0)
        for k in range(n):
            side.pub["js"].publish(joint_state(int(d.stamps[k]), UR, d.q[k], d.qd[k]))
            side.pub["mc"].publish(joint_state(int(d.stamps[k]), UR, effort=d.current[k]))
            ex.spin_once(timeout_sec=0.0)
        assert spin_until(ex, lambda: recorder.total >= 2 * n, 30.0), recorder.total
        recorder.close()
    finally:
        ex.shutdown()
        recorder.destroy_node()
        side.destroy_node()
    back = read_bag(recorder.summary["files"][0]["bag"], robot="ur10e")  # CONTRACT topic names
    np.testing.assert_array_equal(back.q, d.q)
    np.testing.assert_array_equal(back.current, d.current)
