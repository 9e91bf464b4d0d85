"""estimator node with the bundled (calibrated) model on real DDS: a 40 N push added to a held-out
static pose of the real UR10e. The node flags it, publishes the wrench only while flagged, says
so on delan/wrench_status (one message per change) and shows the calibrated thresholds on
/diagnostics. Skipped without ../shared."""

from __future__ import annotations

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from delan_ros import topics as T  # noqa: E402
from delan_ros.data.importers import import_csv  # noqa: E402
from delan_ros.estimation.contacts import add_push, push_profile  # noqa: E402
from delan_ros.estimation.core import make_model  # noqa: E402
from delan_ros.nodes.estimator import EstimatorNode  # noqa: E402
from delan_ros.resources import resource_dir  # noqa: E402

from .rosutil import QOS, Player, joint_state, spin_until, spinning, stamp_of  # noqa: E402

MODEL = str(resource_dir("trained_models") / "ur10e_delan_motor.pt")


def test_wrench_and_its_status_follow_the_detected_push(ros, ur10e_real) -> None:
    rec, _ = import_csv(ur10e_real / "validation_data" / "ur-20_01_17-p5.csv", "ur10e")
    k = slice(0, 500)  # 5 s at 100 Hz
    t = (rec.stamps[k] - rec.stamps[0]) * 1e-9
    push = {"start": 3.0, "duration": 0.6, "force": np.array([0.0, 0.0, -40.0])}
    force, _ = push_profile(t, [push])
    robot = make_model(MODEL, "ur10e").robot_model
    current, _, _ = add_push(robot, rec.q[k], rec.current[k], force)
    names = list(rec.joint_names)
    est = EstimatorNode(parameter_overrides=[
        Parameter("model", value=MODEL), Parameter("qos_reliability", value="reliable"),
        Parameter("qos_depth", value=2000)])
    player = Player()
    wrenches, status = [], []
    player.create_subscription(WrenchStamped, T.ESTIMATED_WRENCH, wrenches.append, QOS)
    player.create_subscription(DiagnosticArray, T.ESTIMATED_WRENCH_STATUS, status.append, QOS)
    diags: list = []
    player.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    with spinning(est, player) as ex:
        assert spin_until(ex, lambda: all(p.get_subscription_count() >= 1
                                          for p in player.pub.values())
                          and est.pub_wrench_status.get_subscription_count() >= 1, 20.0)
        received = est.online.sync.stats.received
        for j, s in enumerate(rec.stamps[k].tolist()):  # paced as a driver is (real time): on a
            # loaded machine a burst queues the joint states ahead of their currents, which drops them
            player.pub[T.JOINT_STATES].publish(joint_state(s, names, rec.q[k][j], rec.qd[k][j]))
            player.pub[T.MOTOR_CURRENTS].publish(joint_state(s, names, velocity=None,
                                                             effort=current[j]))
            spin_until(ex, lambda: received["currents"] > j, 2.0)
        n = len(rec.stamps[k])
        assert spin_until(ex, lambda: len(wrenches) >= n - 1, 30.0), len(wrenches)
        est.publish_diagnostics()
        assert spin_until(ex, lambda: bool(diags), 10.0)
    f = np.array([[w.wrench.force.x, w.wrench.force.y, w.wrench.force.z] for w in wrenches])
    ws = np.array([stamp_of(w) for w in wrenches])
    ts = (ws - rec.stamps[0]) * 1e-9
    pushing = (ts >= 3.0) & (ts <= 3.6)
    assert np.all(f[ts < 2.9] == 0.0)  # nothing pushes: nothing published
    assert np.linalg.norm(f[pushing], axis=1).max() > 20.0  # the push is seen
    messages = [s.status[0].message for s in status]
    assert messages[0] == "no contact: wrench 0"
    assert any(m == "observable" or m.startswith("unobservable") for m in messages[1:])
    assert messages[-1] == "no contact: wrench 0" and len(messages) <= 8  # on change only
    on = [(stamp_of(s) - rec.stamps[0]) * 1e-9 for s in status
          if s.status[0].message != messages[0]]
    assert 3.0 <= on[0] <= 3.6
    values = {kv.key: kv.value for kv in diags[-1].status[0].values}
    assert values["collision_thresholds"].startswith("calibrated")
    assert values["wrench_status"] == "no contact: wrench 0"
