"""estimator node on real DDS (localhost), issue 12: no event from gaps, outliers, stamp resets or a
joint-name permutation; the stamped event topic; the mode gate; delan/wrench and ~/zero_wrench."""

from __future__ import annotations

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from delan_ros import topics as T  # noqa: E402
from delan_ros.estimation.contacts import synthesize  # noqa: E402
from delan_ros.nodes.estimator import EstimatorNode  # noqa: E402
from delan_ros.robot.model import load_robot  # noqa: E402

from .rosutil import QOS, Player, joint_state, play, spin_until, spinning, stamp_of  # noqa: E402

NAMES = list(load_robot("ur10e").joint_names)
PARAMS = [Parameter("qos_reliability", value="reliable"), Parameter("qos_depth", value=4000),
          Parameter("use_wrench", value=False),
          Parameter("collision_without_model", value=True)]  # simulated data: nominal is exact


@pytest.fixture
def setup(ros):
    est = EstimatorNode(parameter_overrides=PARAMS)
    player = Player()
    got: dict[str, list] = {T.ESTIMATED_WRENCH: [], T.COLLISION_EVENT: []}
    player.create_subscription(WrenchStamped, T.ESTIMATED_WRENCH, got[T.ESTIMATED_WRENCH].append,
                               QOS)
    player.create_subscription(DiagnosticArray, T.COLLISION_EVENT, got[T.COLLISION_EVENT].append, QOS)
    mode = {"robot": player.create_publisher(Int32, T.RTDE_ROBOT_MODE, 10),
            "safety": player.create_publisher(Int32, T.RTDE_SAFETY_MODE, 10)}
    pubs = [est.pub_collision, est.pub_wrench, est.pub_event]
    with spinning(est, player) as ex:
        assert spin_until(ex, lambda: all(p.get_subscription_count() >= 1
                                          for p in player.pub.values())
                          and all(p.get_subscription_count() >= 1 for p in pubs)
                          and all(p.get_subscription_count() >= 1 for p in mode.values()), 20.0)
        yield est, player, ex, got, mode


def messages(d, k: int, stamp: int | None = None, names=None, q=None):
    s = int(d.stamps[k]) if stamp is None else stamp
    names = NAMES if names is None else names
    q = d.q[k] if q is None else q
    return [(T.JOINT_STATES, joint_state(s, names, q, d.qd[k])),
            (T.MOTOR_CURRENTS, joint_state(s, NAMES, velocity=None, effort=d.current[k]))]


def test_gaps_outliers_resets_and_a_permutation_raise_no_event(setup) -> None:
    est, player, ex, got, _ = setup
    # model error the disturbances must not push over the threshold
    truth = load_robot("ur10e").with_payload(2.5, np.zeros(3))
    d = synthesize(truth, 1.6, seed=11, current_noise=0.3)
    n = d.stamps.shape[0]
    swapped = [NAMES[1], NAMES[0]] + NAMES[2:]
    msgs, bad = [], 0
    for k in range(n):
        if 300 <= k < 315 or 500 <= k < 503:  # 30 ms and 6 ms holes
            continue
        if k == 350:  # one absurd position
            q = d.q[k].copy()
            q[1] = 1e30
            msgs += messages(d, k, q=q)
            bad += 1
        elif k == 400:  # a stamp of 0 (unset header)
            msgs += messages(d, k, stamp=0)
        elif k == 450:  # one stamp 1000 s ahead
            msgs += messages(d, k, stamp=int(d.stamps[k]) + 1000 * 10**9)
        elif 600 <= k < 603:  # names reordered, values not
            msgs += messages(d, k, names=swapped)
            bad += 1
        else:
            msgs += messages(d, k)
    msgs += [m for k in range(200) for m in messages(d, k)]  # the bag loops
    play(ex, player, msgs)
    assert spin_until(ex, lambda: est.online.sync.stats.resets >= 1 and est.online.published >= n - 30, 60.0), \
        (est.online.published, est.online.sync.stats)
    assert spin_until(ex, lambda: len(player.got[T.COLLISION]) >= est.online.published, 20.0)
    flags = [m.data for m in player.got[T.COLLISION]]
    assert not any(flags) and not got[T.COLLISION_EVENT] and not est.core.detector.events
    text = "\n".join(est.warnings)
    for needle in ("joint position out of the robot's range", "header.stamp not set",
                   "jumped ahead", "permutation", "refused", "went back"):
        assert needle in text, needle
    assert est.online.bad_messages == bad
    assert est.online.sync.stats.dropped.get("zero_stamp") == 1
    assert est.online.sync.stats.dropped.get("stamp_jump") == 1
    assert est.online.sync.stats.resets == 1


def test_events_are_stamped_gated_and_the_wrench_is_published_and_zeroed(setup) -> None:
    est, player, ex, got, mode = setup
    d = synthesize(load_robot("ur10e"), 2.4, n_contacts=2, force_n=150.0, contact_s=0.2,
                   quiet_s=0.6, seed=5)
    n = d.stamps.shape[0]
    first = [m for k in range(n // 2) for m in messages(d, k)]
    play(ex, player, first)
    assert spin_until(ex, lambda: len(got[T.COLLISION_EVENT]) >= 2, 30.0), len(got[T.COLLISION_EVENT])
    onset, release = got[T.COLLISION_EVENT][:2]
    values = [{kv.key: kv.value for kv in m.status[0].values} for m in (onset, release)]
    c = d.contacts[0]
    assert onset.status[0].message == "onset" and release.status[0].message == "release"
    assert c.start_ns <= stamp_of(onset) < c.start_ns + 50_000_000
    assert values[0]["onset_ns"] == str(stamp_of(onset)) and values[1]["release_ns"] == \
        str(stamp_of(release)) and stamp_of(release) > c.end_ns
    assert values[1]["peak_joint"] in values[1]["joints"].split(",")
    assert abs(float(values[1]["peak_residual_nm"])) > 20.0
    # the wrench: tool0, the input stamps, the force of the contact
    assert spin_until(ex, lambda: len(got[T.ESTIMATED_WRENCH]) >= n // 2 - 1, 20.0)
    w = got[T.ESTIMATED_WRENCH]
    assert w[0].header.frame_id == "tool0"
    stamps = np.array([stamp_of(m) for m in w])
    np.testing.assert_array_equal(stamps, d.stamps[:len(w)])
    F = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in w])
    inside = (stamps > c.start_ns + 60_000_000) & (stamps < c.end_ns)
    np.testing.assert_allclose(F[inside].mean(0), d.wrench[:len(w)][inside, :3].mean(0), atol=3.0)
    # zero the bias over a service call
    client = player.create_client(Trigger, "/estimator/zero_wrench")
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    assert spin_until(ex, future.done, 10.0) and future.result().success
    assert np.any(est.core.wrench.bias != 0.0)
    # protective stop: the second contact raises no event; the gate state is on /diagnostics
    mode["robot"].publish(Int32(data=7))
    mode["safety"].publish(Int32(data=3))
    assert spin_until(ex, lambda: not est.online.gate.open, 10.0)
    play(ex, player, [m for k in range(n // 2, n) for m in messages(d, k)])
    assert spin_until(ex, lambda: est.online.published >= n - 1, 30.0)
    assert len(got[T.COLLISION_EVENT]) == 2
    diags = []
    sub = player.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    assert spin_until(ex, lambda: sub.get_publisher_count() >= 1, 10.0)
    est.publish_diagnostics()
    assert spin_until(ex, lambda: bool(diags), 10.0)
    kv = {v.key: v.value for v in diags[-1].status[0].values}
    assert kv["collision_gate"] == "closed: safety mode PROTECTIVE_STOP"
    assert "wrench_std" in kv and kv["wrench_jacobian"] == "nominal"
    assert "paused: safety mode PROTECTIVE_STOP" in "\n".join(est.warnings)
