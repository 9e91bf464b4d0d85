"""estimator node on real DDS (localhost): every synchronised sample gives all four outputs with the
input stamp and the core's values; bad input is skipped with a warning; parameters change live."""

from __future__ import annotations

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from delan_ros import topics as T  # noqa: E402
from delan_ros.estimation.contacts import synthesize  # noqa: E402
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore  # noqa: E402
from delan_ros.models.inference import NominalModel  # noqa: E402
from delan_ros.nodes.estimator import EstimatorNode  # noqa: E402
from delan_ros.robot.model import load_robot  # noqa: E402

from .rosutil import Player, arrays, joint_state, play, spin_until, spinning, wrench  # noqa: E402

NAMES = list(load_robot("ur10e").joint_names)
RELIABLE = [Parameter("qos_reliability", value="reliable"), Parameter("qos_depth", value=2000),
            Parameter("collision_without_model", value=True)]  # simulated data: nominal is exact


@pytest.fixture
def setup(ros):
    est = EstimatorNode(parameter_overrides=RELIABLE)
    player = Player()
    pubs = [est.pub_current, est.pub_external, est.pub_residual, est.pub_collision]
    with spinning(est, player) as ex:
        assert spin_until(ex, lambda: all(p.get_subscription_count() >= 1
                                          for p in player.pub.values())
                          and all(p.get_subscription_count() >= 1 for p in pubs), 20.0)
        yield est, player, ex


def sample_messages(d, k: int, stamp: int | None = None, reorder: bool = True, with_wrench=True):
    s = int(d.stamps[k]) if stamp is None else stamp
    rev = NAMES[::-1]
    msgs = [(T.JOINT_STATES, joint_state(s, NAMES, d.q[k], d.qd[k])),
            (T.MOTOR_CURRENTS, joint_state(s, rev if reorder else NAMES, velocity=None,
                                           effort=d.current[k][::-1] if reorder else d.current[k]))]
    if with_wrench:
        msgs.append((T.WRENCH, wrench(s, d.wrench[k])))
    return msgs


def test_every_sample_gives_four_outputs_with_its_stamp(setup) -> None:
    est, player, ex = setup
    d = synthesize(load_robot("ur10e"), 0.5, n_contacts=1, force_n=150.0, contact_s=0.15, quiet_s=0.2,
                   seed=5)
    n = d.stamps.shape[0]
    msgs = [m for k in range(n) for m in sample_messages(d, k)]
    play(ex, player, msgs)
    assert spin_until(ex, lambda: all(len(v) >= n for v in player.got.values()), 30.0), \
        {k: len(v) for k, v in player.got.items()}
    ref = EstimatorCore(NominalModel(load_robot("ur10e")),
                        EstimatorConfig(collision_without_model=True)).process_batch(
        d.stamps, d.q, d.qd, d.current, d.wrench)
    for topic, field in ((T.PREDICTED_CURRENTS, "predicted_current"),
                         (T.EXTERNAL_TORQUE, "external_torque"),
                         (T.COLLISION_RESIDUAL, "residual")):
        stamps, values = arrays(player.got[topic])
        np.testing.assert_array_equal(stamps, d.stamps, err_msg=topic)
        np.testing.assert_allclose(values, getattr(ref, field), atol=1e-9, err_msg=topic)
        assert list(player.got[topic][0].name) == NAMES
    flags = np.array([m.data for m in player.got[T.COLLISION]])
    np.testing.assert_array_equal(flags, ref.collision)
    assert flags.any() and not flags[:50].any()  # the 150 N contact was flagged, free motion not
    assert est.online.sync.stats.dropped_total == 0 and est.online.sync.stats.without_wrench == 0
    lat = est.online.latency_stats()
    assert lat["p50"] < 0.05
    diags = []
    sub = player.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    assert spin_until(ex, lambda: sub.get_publisher_count() >= 1, 10.0)
    est.publish_diagnostics()
    assert spin_until(ex, lambda: bool(diags), 10.0)
    values = {kv.key: kv.value for kv in diags[-1].status[0].values}
    assert values["published"] == str(n) and values["dropped"] == "0"
    assert float(values["latency_p99_ms"]) > 0 and "rate_hz" in values


def test_bad_input_is_skipped_with_warnings_and_the_node_keeps_running(setup) -> None:
    est, player, ex = setup
    d = synthesize(load_robot("ur10e"), 0.7, seed=6)  # 350 samples = 0.7 s
    msgs = []
    expected = []
    for k in range(350):
        s = int(d.stamps[k])
        if k == 20:  # NaN position
            q = d.q[k].copy()
            q[2] = np.nan
            msgs += [(T.JOINT_STATES, joint_state(s, NAMES, q, d.qd[k]))]
        elif k == 21:  # a joint missing
            msgs += [(T.JOINT_STATES, joint_state(s, NAMES[:5], d.q[k][:5], d.qd[k][:5]))]
        elif k == 22:  # fewer values than names
            msgs += [(T.JOINT_STATES, joint_state(s, NAMES, d.q[k][:4], d.qd[k]))]
        else:
            msgs += sample_messages(d, k, with_wrench=k < 100)  # the wrench topic stops
            expected.append(s)
    play(ex, player, msgs)
    first = len(expected)
    assert spin_until(ex, lambda: len(player.got[T.COLLISION]) >= first, 30.0), \
        (len(player.got[T.COLLISION]), first, est.online.sync.stats)
    # the bag loops: stamps go back to the start (a sample of the old pass whose current arrives
    # after the first joint state of the new pass is dropped and counted; see docs/estimation.md)
    msgs = []
    for k in range(60):
        msgs += sample_messages(d, k, with_wrench=False)
        expected.append(int(d.stamps[k]))
    play(ex, player, msgs)
    n = len(expected)
    assert spin_until(ex, lambda: len(player.got[T.COLLISION]) >= n, 30.0), \
        (len(player.got[T.COLLISION]), n, est.online.sync.stats)
    stamps, values = arrays(player.got[T.COLLISION_RESIDUAL])
    np.testing.assert_array_equal(stamps, expected)
    assert np.all(np.isfinite(values))
    assert est.online.bad_messages == 3
    assert est.online.sync.stats.resets == 1
    text = "\n".join(est.warnings)
    for needle in ("NaN", "lacks joints", "4 values for 6 joint names", "wrench topic silent",
                   "went back"):
        assert needle in text, needle
    # residual restarted from zero at the loop
    assert np.all(values[n - 60] == 0.0)


def test_runtime_parameters(setup) -> None:
    est, _, _ = setup
    ok = est.set_parameters([Parameter("payload_mass", value=2.5),
                             Parameter("payload_com", value=[0.0, 0.0, 0.05])])
    assert all(r.successful for r in ok)
    assert est.core.adjust.payload_mass == 2.5
    np.testing.assert_array_equal(est.core.adjust.payload_com, [0.0, 0.0, 0.05])
    assert est.set_parameters([Parameter("gravity", value=[0.0, 9.81, 0.0])])[0].successful
    np.testing.assert_array_equal(est.core.adjust.gravity, [0.0, 9.81, 0.0])
    assert est.set_parameters([Parameter("effort_is", value="torque")])[0].successful
    assert est.core.config.effort_is == "torque"
    assert est.set_parameters([Parameter("threshold_static", value=[5.0] * 6)])[0].successful
    np.testing.assert_array_equal(est.core.detector.static, [5.0] * 6)
    bad = {"payload_mass": -1.0, "payload_com": [0.0, 1.0], "effort_is": "volts",
           "threshold_static": [0.0] * 6, "model": "other.pt"}
    for name, value in bad.items():
        result = est.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and result.reason, name
    assert est.core.adjust.payload_mass == 2.5


@pytest.fixture(scope="module")
def ur5_model(tmp_path_factory):
    """A (barely) trained ffnn for the UR5, written by the training code."""
    from delan_ros.data.bags import write_recording
    from delan_ros.data.recording import Recording
    from delan_ros.training.commands import train_from_files
    from delan_ros.training.config import TrainConfig

    folder = tmp_path_factory.mktemp("ur5")
    d = synthesize(load_robot("ur5"), 4.0, seed=30)
    bag = folder / "ur5.mcap"
    write_recording(bag, Recording(stamps=d.stamps, q=d.q, qd=d.qd, current=d.current))
    out = folder / "ur5_ffnn.pt"
    train_from_files([bag], load_robot("ur5").params, out, TrainConfig(model="ffnn", epochs=1, progress=False))
    return out


def test_the_robot_comes_from_the_model_and_a_mismatch_is_refused(setup, ur5_model) -> None:
    """Issue 20 point 2: no robot parameter: the model's robot (as delan replay); another robot
    given: no estimate, ERROR with the reason (test/models/test_bad_model_files.py)."""
    est, player, ex = setup
    for extra in ([], [Parameter("robot", value="ur5")], [Parameter("ur_type", value="ur5")]):
        node = EstimatorNode(parameter_overrides=[Parameter("model", value=str(ur5_model))] + extra)
        try:
            assert node.core.model.robot == "ur5" and node.model_name == str(ur5_model)
        finally:
            node.destroy_node()
    node = EstimatorNode(parameter_overrides=[Parameter("model", value=str(ur5_model)),
                                              Parameter("robot", value="ur10e")])
    try:
        assert node.core is None and not list(node.subscriptions)
        assert "trained for robot 'ur5', not 'ur10e'" in node.health.fatal
        assert any("NOT estimating" in w for w in node.warnings)
    finally:
        node.destroy_node()
    right = EstimatorNode(parameter_overrides=[Parameter("model", value=str(ur5_model)),
                                               Parameter("use_wrench", value=False)])
    try:
        assert right.model_name == str(ur5_model) and right.core.model.robot == "ur5"
        # a black-box model: the observer runs on the nominal rigid body, outputs stay finite
        d = synthesize(load_robot("ur5"), 0.1, seed=31)
        for k in range(d.stamps.shape[0]):
            s = int(d.stamps[k])
            right.on_joint_state(joint_state(s, NAMES, d.q[k], d.qd[k]))
            right.on_currents(joint_state(s, NAMES, effort=d.current[k]))
        # latency_samples 1: the last sample waits for a successor (or the end of the stream)
        assert right.online.published == d.stamps.shape[0] - right.core.config.latency_samples
        assert np.all(np.isfinite(right.core.observer.residual))
    finally:
        right.destroy_node()


def test_params_files_load_through_ros_args(ros) -> None:
    from delan_ros.resources import params_path

    for name, static in (("estimator", [30.0, 30.0, 25.0, 8.0, 8.0, 8.0]),
                         ("estimator_sim", [1.5, 1.8, 1.3, 1.0, 1.0, 1.0])):
        node = EstimatorNode(cli_args=["--ros-args", "--params-file", str(params_path(name)),
                                       "-p", "payload_mass:=1.5"])
        try:
            np.testing.assert_array_equal(node.core.detector.static, static)
            assert node.core.adjust.payload_mass == 1.5
            assert node.params["effort_is"] == "current"
        finally:
            node.destroy_node()


def test_executable_takes_parameter_changes_over_services(ros) -> None:
    """`ros2 param set` path: the running executable (EventsExecutor) accepts a payload change and
    refuses a start-up parameter."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from rclpy.node import Node
    from rclpy.parameter_client import AsyncParameterClient

    repo = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(repo), os.environ.get("PYTHONPATH", "")]))
    # a node name of its own: the services of an in-process "estimator" an earlier test destroyed
    # may still be in the graph, and a request sent to them is never answered
    proc = subprocess.Popen([sys.executable, "-m", "delan_ros.nodes.estimator", "--ros-args", "-r",
                             "__node:=estimator_param_services"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        with spinning(Node("test_param_client")) as ex:
            client = AsyncParameterClient(ex.get_nodes()[0], "estimator_param_services")
            assert spin_until(ex, client.services_are_ready, 60.0)
            future = client.set_parameters([Parameter("payload_mass", value=2.5),
                                            Parameter("model", value="x.pt")])
            assert spin_until(ex, future.done, 20.0)
            results = future.result().results
            assert results[0].successful and not results[1].successful
            future = client.get_parameters(["payload_mass"])
            assert spin_until(ex, future.done, 20.0)
            assert future.result().values[0].double_value == 2.5
    finally:
        proc.terminate()
        proc.communicate(timeout=30)
