"""estimator node, failing loud (issue 23 points 2, 3, 7, 8, 10): every bad parameter refused at
start (one error line, exit 1) and at runtime (SetParametersResult with the reason), /diagnostics
WARN / ERROR with counts and reasons while inputs are refused, a clean stop on SIGINT with a
backlog. Real nodes and messages on DDS (localhost)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from delan_ros.estimation.contacts import synthesize  # noqa: E402
from delan_ros.nodes.estimator import EstimatorNode  # noqa: E402
from delan_ros.nodes.spin import StartError  # noqa: E402
from delan_ros.robot.model import load_robot  # noqa: E402

from .rosutil import joint_state, spin_until, spinning  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
MODEL = REPO / "trained_models" / "ur10e_delan_motor.pt"
NAMES = list(load_robot("ur10e").joint_names)
QUIET = [Parameter("diagnostics_period_s", value=3600.0)]  # reports only when the test asks

# One table of bad parameters: (name, value, what the reason must say). Runtime parameters are
# refused by `ros2 param set` with that reason, the others as start-up parameters.
BAD = [
    ("gravity", [0.0, 0.0, 1e308], "gravity must be 3 numbers in [-30, 30]"),
    ("gravity", [0.0, float("nan"), -9.81], "gravity"),
    ("gravity", [0.0, -9.81], "gravity"),
    ("payload_mass", 1e300, "payload_mass must be in [0, 60] kg"),
    ("payload_mass", -1.0, "payload_mass"),
    ("payload_com", [0.0, 0.0, 1e3], "payload_com"),
    ("observer_gain", 0, "observer_gain must be one or 6 numbers in [0.1, 5000]"),
    ("observer_gain", [1e9] * 6, "observer_gain"),
    ("threshold_static", [0.0] * 6, "threshold_static"),
    ("threshold_velocity", [float("inf")] * 6, "threshold_velocity"),
    ("threshold_acceleration", [1e12] * 6, "threshold_acceleration"),
    ("release_ratio", 2.0, "release_ratio"),
    ("release_s", -1.0, "release_s"),
    ("effort_is", "amps", "effort_is must be 'current' or 'torque'"),
    ("diagnostics_period_s", 0.0, "diagnostics_period_s must be in [0.05, 3600] s"),
    ("diagnostics_period_s", -1.0, "diagnostics_period_s"),
    ("qos_depth", -5, "qos_depth must be a whole number in [1, 100000]"),
    ("qos_reliability", "sometimes", "qos_reliability"),
    ("robot", "ur11", "unknown robot 'ur11'"),
    ("max_gap_s", 0.0, "max_gap_s"),
    ("sync_max_wait_s", -0.1, "sync_max_wait_s"),
    ("accel_cutoff_hz", 1e9, "accel_cutoff_hz"),
    ("accel_cutoff_hz", 300.0, "accel cutoff must be in (0, 250"),  # in range, not for a UR10e
    ("wrench_damping", float("inf"), "wrench_damping must be in [0, 10]"),
    ("use_wrench", "x", "use_wrench must be true or false"),
    ("joint_states_topic", 5, "joint_states_topic must be a string"),
    ("tcp_offset", [0.0, 0.0, 1e300, 0.0, 0.0, 0.0], "tcp_offset must be 6 numbers in [-7, 7]"),
]


@pytest.fixture(scope="module")
def running(ros):
    node = EstimatorNode(parameter_overrides=QUIET)
    yield node
    node.destroy_node()


@pytest.mark.parametrize("name, value, reason", BAD, ids=[f"{n}={v}" for n, v, _ in BAD])
def test_bad_parameter_is_refused_at_start_and_at_runtime(running, name, value, reason) -> None:
    with pytest.raises(StartError, match="estimator cannot start") as info:
        EstimatorNode(parameter_overrides=[Parameter(name, value=value)])
    assert reason in str(info.value), str(info.value)
    before = running.get_parameter(name).value
    result = running.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful
    assert reason in result.reason or "start-up" in result.reason, result.reason
    assert running.get_parameter(name).value == before
    assert running.core.status().fault is None


def test_a_refused_runtime_value_leaves_the_estimate_running(running) -> None:
    core = running.core
    assert not running.set_parameters([Parameter("gravity", value=[0.0, 0.0, 1e308])])[0].successful
    np.testing.assert_array_equal(core.adjust.gravity, [0.0, 0.0, -9.81])
    assert running.set_parameters([Parameter("gravity", value=[0.0, 0.0, -9.80])])[0].successful
    assert running.set_parameters([Parameter("gravity", value=[0.0, 0.0, -9.81])])[0].successful


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONUNBUFFERED="1",
                PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))


def test_executable_with_bad_parameters_exits_1_with_one_error_line() -> None:
    proc = subprocess.run([sys.executable, "-m", "delan_ros.nodes.estimator", "--ros-args",
                           "-p", "robot:=ur11", "-p", "qos_depth:=-5", "-p", "effort_is:=amps"],
                          env=_env(), capture_output=True, text=True, timeout=120)
    lines = (proc.stdout + proc.stderr).strip().splitlines()
    assert proc.returncode == 1, lines
    assert len(lines) == 1 and lines[0].startswith("[ERROR]"), lines
    for needle in ("ur11", "qos_depth", "effort_is"):
        assert needle in lines[0]


def test_sigint_with_a_backlog_stops_cleanly(ros) -> None:
    """4000 joint states + currents queued, SIGINT at once: exit 0, no exception in a callback
    (its own namespace: the in-process estimators of this module do not answer for it)."""
    proc = subprocess.Popen([sys.executable, "-m", "delan_ros.nodes.estimator", "--ros-args",
                             "-r", "__ns:=/flood", "-p", "qos_reliability:=reliable",
                             "-p", "qos_depth:=5000"],
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    node = Node("test_flood")
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    pub_js = node.create_publisher(JointState, "/flood/joint_states", qos)
    pub_mc = node.create_publisher(JointState, "/flood/motor_currents", qos)
    try:
        deadline = time.monotonic() + 60
        while pub_js.get_subscription_count() < 1 or pub_mc.get_subscription_count() < 1:
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.05)
        time.sleep(0.5)  # the node is spinning
        q = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
        for k in range(4000):
            stamp = 10**18 + k * 2_000_000
            pub_js.publish(joint_state(stamp, NAMES, q + 1e-4 * k, [0.05] * 6))
            pub_mc.publish(joint_state(stamp, NAMES, effort=[0.0, 5.0, 2.0, 0.1, 0.1, 0.0]))
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert proc.returncode == 0, out
    assert "shutting down" in out
    for needle in ("Traceback", "FATAL", "Exception", "context is invalid"):
        assert needle not in out, out


# -- /diagnostics tells the truth --------------------------------------------------------------
@pytest.fixture
def watched(ros):
    """A fresh estimator with the bundled model and what it says on /diagnostics when asked
    (``report()``)."""
    est = EstimatorNode(parameter_overrides=QUIET + [Parameter("model", value=str(MODEL))])
    listener = Node("test_diagnostics")
    got: list[DiagnosticStatus] = []
    listener.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: got.extend(s for s in m.status if s.name == "delan_ros: estimator"), 10)
    try:
        with spinning(listener) as ex:  # the estimator is fed by hand (feed), not spun
            assert spin_until(ex, lambda: est.pub_diag.get_subscription_count() >= 1, 20.0)

            def report() -> DiagnosticStatus:
                n = len(got)
                est.publish_diagnostics()
                assert spin_until(ex, lambda: len(got) > n, 10.0)
                return got[-1]

            yield est, report
    finally:
        est.destroy_node()


def feed(est, d, ks, js_names=NAMES, mc_names=NAMES, js_perm=None, mc_perm=None,
         currents=True) -> None:
    for k in ks:
        s = int(d.stamps[k])
        q, qd, i = d.q[k], d.qd[k], d.current[k]
        if js_perm is not None:
            q, qd = q[js_perm], qd[js_perm]
        est.on_joint_state(joint_state(s, js_names, q, qd))
        if currents:
            est.on_currents(joint_state(s, mc_names, effort=i if mc_perm is None else i[mc_perm]))


def test_diagnostics_error_while_every_joint_state_is_refused(watched) -> None:
    """1500 joint states with reversed names, values not: refused, and ERROR says so with the count."""
    est, report = watched
    d = synthesize(load_robot("ur10e"), 3.5, seed=41)
    feed(est, d, range(100))
    assert report().level == DiagnosticStatus.OK
    feed(est, d, range(100, 1600), js_names=NAMES[::-1])
    status = report()
    assert status.level == DiagnosticStatus.ERROR, status.message
    assert "every input refused" in status.message and "1500 refused" in status.message
    assert "permutation" in status.message or "order" in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values["refused_in_period"] == "1500"
    feed(est, d, range(1600, 1700))  # the right names again: running, then OK
    assert report().level == DiagnosticStatus.WARN  # this period still had refusals
    feed(est, d, range(1700, 1750))
    assert report().level == DiagnosticStatus.OK


def test_diagnostics_error_while_samples_have_no_current(watched) -> None:
    est, report = watched
    d = synthesize(load_robot("ur10e"), 1.5, seed=42)
    feed(est, d, range(600), currents=False)  # joint states without effort, no /motor_currents
    est.online.flush()  # the last ones (end of the stream)
    status = report()
    assert status.level == DiagnosticStatus.ERROR, status.message
    assert "600 refused (missing_current" in status.message, status.message
    assert est.online.published == 0


def test_diagnostics_warn_on_currents_mislabelled_from_the_start(watched) -> None:
    """/motor_currents with reversed names and values in the model order: flagged (WARN, reason)."""
    est, report = watched
    d = synthesize(load_robot("ur10e"), 1.5, seed=43)
    feed(est, d, range(600), mc_names=NAMES[::-1])
    status = report()
    assert status.level == DiagnosticStatus.WARN, status.message
    assert "mislabelled" in status.message and "shoulder_lift_joint" in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values["collision_detection"] == "paused: currents look mislabelled"
    assert any("mislabelled" in w for w in est.warnings)


class _PoisonedPredictions:
    """Wraps the node's model: while ``on``, every prediction's gravity torque is NaN (a model
    output gone non-finite; the node and its core are the real ones)."""

    def __init__(self, model) -> None:
        self.model, self.on = model, False

    def __getattr__(self, name):
        return getattr(self.model, name)

    def predict(self, *args, **kwargs):
        from dataclasses import replace

        pred = self.model.predict(*args, **kwargs)
        return replace(pred, g=pred.g * np.nan) if self.on else pred


def test_non_finite_model_output_releases_the_flag_reports_error_and_recovers(ros) -> None:
    """Issue 23 point 2: a contact is flagged on /delan/collision; the model's output turns NaN:
    no NaN is published, the flag is released (with its event), /diagnostics says ERROR with the
    reason; finite again, the residual is finite at once and the state WARN (recovered), then OK."""
    from std_msgs.msg import Bool

    from delan_ros import topics as T

    est = EstimatorNode(parameter_overrides=QUIET + [Parameter("collision_without_model", value=True),
                                                     Parameter("use_wrench", value=False)])
    poisoned = _PoisonedPredictions(est.core.model)
    est.core.model = poisoned
    listener = Node("test_recovery")
    flags: list[bool] = []
    residuals: list[np.ndarray] = []
    diags: list[DiagnosticStatus] = []
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    listener.create_subscription(Bool, T.COLLISION, lambda m: flags.append(m.data), qos)
    listener.create_subscription(JointState, T.COLLISION_RESIDUAL,
                                 lambda m: residuals.append(np.array(m.effort)), qos)
    listener.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: diags.extend(s for s in m.status if s.name == "delan_ros: estimator"), 10)
    ex = SingleThreadedExecutor()
    ex.add_node(listener)
    try:
        assert spin_until(ex, lambda: est.pub_collision.get_subscription_count() >= 1
                          and est.pub_diag.get_subscription_count() >= 1, 20.0)

        def report() -> DiagnosticStatus:
            n = len(diags)
            est.publish_diagnostics()
            assert spin_until(ex, lambda: len(diags) > n, 10.0)
            return diags[-1]

        d = synthesize(load_robot("ur10e"), 1.6, n_contacts=1, force_n=150.0, contact_s=0.4,
                       quiet_s=0.5, seed=44)
        onset = int(np.searchsorted(d.stamps, d.contacts[0].start_ns))
        feed(est, d, range(onset + 50))  # into the contact
        assert spin_until(ex, lambda: len(flags) >= onset + 40, 10.0)
        assert flags[-1] is True and est.online.event_open
        poisoned.on = True
        feed(est, d, range(onset + 50, onset + 100))
        assert spin_until(ex, lambda: not flags[-1], 10.0)  # released, no output for 50 samples
        n_out = len(residuals)
        assert not est.online.event_open and not est.core.detector.active
        status = report()
        assert status.level == DiagnosticStatus.ERROR, status.message
        assert "non-finite estimator state (observer terms" in status.message
        poisoned.on = False
        feed(est, d, range(onset + 100, len(d.stamps)))  # the contact ended at onset + 200
        assert spin_until(ex, lambda: len(residuals) >= n_out + len(d.stamps) - onset - 102, 10.0)
        assert all(np.all(np.isfinite(r)) for r in residuals)
        status = report()
        assert status.level == DiagnosticStatus.WARN and "recovered from" in status.message
        status = report()  # a period without faults: only the standing no-model warning is left
        assert "non-finite" not in status.message and "recovered" not in status.message
        assert status.message.startswith("no trained model")
        assert flags[-1] is False
    finally:
        ex.shutdown()
        listener.destroy_node()
        est.destroy_node()
