"""Estimator core: online == batch, residual and external torque equal J^T F, payload / gravity at
runtime, effort kinds, acceleration delay, configuration files."""

from __future__ import annotations

import numpy as np
import pytest

from delan_ros.estimation.acceleration import CausalAcceleration
from delan_ros.estimation.contacts import synthesize
from delan_ros.estimation.core import (EstimatorConfig, EstimatorCore, load_estimator_params,
                                       make_model)
from delan_ros.estimation.sync import SyncedSample
from delan_ros.models.inference import NominalModel
from delan_ros.resources import params_path
from delan_ros.robot.model import load_robot


SIM = {"threshold_static": (1.5, 1.8, 1.3, 1.0, 1.0, 1.0), "threshold_velocity": (0.0,) * 6,
       "threshold_acceleration": (0.0,) * 6, "collision_without_model": True}  # exact nominal model


def core(**cfg) -> EstimatorCore:
    return EstimatorCore(NominalModel(load_robot("ur10e")), EstimatorConfig(**{**SIM, **cfg}))


@pytest.fixture(scope="module")
def run():
    return synthesize(load_robot("ur10e"), 4.0, n_contacts=2, force_n=20.0, current_noise=0.0,
                      velocity_noise=0.0, seed=3)


def test_online_equals_batch(run) -> None:
    batch = core().process_batch(run.stamps, run.q, run.qd, run.current, run.wrench)
    online = core()
    rows = [online.process(SyncedSample(int(s), q, qd, i, "motor_currents", w, k == 0))
            for k, (s, q, qd, i, w) in enumerate(zip(run.stamps, run.q, run.qd, run.current,
                                                     run.wrench))]
    assert rows[0] is None  # latency_samples 1: each sample comes out with the next one
    rows = rows[1:] + [online.flush()]
    assert [r.stamp_ns for r in rows] == run.stamps.tolist()
    for name in ("predicted_current", "external_torque", "residual", "qdd", "wrench",
                 "wrench_std"):
        np.testing.assert_allclose(np.array([getattr(r, name) for r in rows]), getattr(batch, name),
                                   atol=1e-9, err_msg=name)
    np.testing.assert_array_equal([r.collision for r in rows], batch.collision)
    np.testing.assert_allclose(np.array([r.sensor_torque for r in rows]), batch.sensor_torque,
                               atol=1e-9)


def test_residual_and_external_torque_track_jtf(run) -> None:
    out = core().process_batch(run.stamps, run.q, run.qd, run.current, run.wrench)
    robot = load_robot("ur10e")
    jtf = robot.wrench_torque_batch(run.q, run.wrench)
    np.testing.assert_allclose(out.sensor_torque, jtf, atol=1e-9)
    c = run.contacts[0]
    inside = (run.stamps > c.start_ns + 80_000_000) & (run.stamps < c.end_ns)
    assert np.abs(jtf[inside]).max() > 5.0
    # observer: first-order lag 1/K = 10 ms, settled after 80 ms; sensorless estimate: qdd lag
    np.testing.assert_allclose(out.residual[inside], jtf[inside], atol=0.05 * np.abs(jtf).max())
    np.testing.assert_allclose(out.external_torque[inside], jtf[inside], atol=0.15 * np.abs(jtf).max())
    free = run.stamps < run.contacts[0].start_ns
    assert np.abs(out.residual[free]).max() < 0.3
    assert out.collision[inside].all() and not out.collision[free].any()


def test_payload_and_gravity_change_at_runtime() -> None:
    tilt = np.array([0.0, -9.81 * np.sin(0.2), -9.81 * np.cos(0.2)])
    truth = load_robot("ur10e").with_payload(3.0, np.array([0.0, 0.02, 0.08])).with_gravity(tilt)
    d = synthesize(truth, 2.0, current_noise=0.0, velocity_noise=0.0, seed=4)
    est = core(threshold_static=(50.0,) * 6)
    before = est.process_batch(d.stamps, d.q, d.qd, d.current)
    assert np.abs(before.residual[100:]).max() > 5.0  # unmodelled payload + tilt
    est.set_payload(3.0, np.array([0.0, 0.02, 0.08]))
    est.set_gravity(tilt)
    est.reset()
    after = est.process_batch(d.stamps, d.q, d.qd, d.current)
    assert np.abs(after.residual).max() < 0.3
    tau_truth = truth.rnea_batch(d.q, d.qd, d.qdd)
    np.testing.assert_allclose(after.predicted_current[200:], truth.current(tau_truth)[200:],
                               atol=0.05)


def test_effort_as_torque_gives_the_same_result_and_wrong_kind_warns(run) -> None:
    robot = load_robot("ur10e")
    torque = robot.torque(run.current)
    a = core().process_batch(run.stamps, run.q, run.qd, run.current, None, "motor_currents")
    b = core(effort_is="torque").process_batch(run.stamps, run.q, run.qd, torque, None,
                                              "joint_states")
    np.testing.assert_allclose(a.residual, b.residual, atol=1e-9)
    assert a.measured_current.shape == b.measured_current.shape
    warnings: list[str] = []
    wrong = EstimatorCore(NominalModel(robot), EstimatorConfig(effort_is="current"),
                          warn=warnings.append)
    wrong.process_batch(run.stamps, run.q, run.qd, torque, None, "joint_states")
    assert wrong.effort_warning and "effort_is: torque" in wrong.effort_warning
    assert warnings == [wrong.effort_warning]
    right = EstimatorCore(NominalModel(robot), EstimatorConfig(effort_is="torque"),
                          warn=warnings.append)
    right.process_batch(run.stamps, run.q, run.qd, run.current, None, "joint_states")
    assert right.effort_warning and "effort_is: current" in right.effort_warning


def test_gap_restarts_the_observer(run) -> None:
    stamps = run.stamps.copy()
    stamps[1000:] += 2_000_000_000  # a 2 s hole
    est = core()
    out = est.process_batch(stamps, run.q, run.qd, run.current)
    assert est.resets == 1
    np.testing.assert_array_equal(out.residual[1000], np.zeros(6))


def test_causal_acceleration_delay_and_batch_equality() -> None:
    rate = 500.0
    acc = CausalAcceleration(rate, 25.0, 6)
    t = np.arange(2000) / rate
    w = 2 * np.pi * 1.0
    qd = np.tile(np.sin(w * t)[:, None], (1, 6))
    dt = np.full(t.shape, 1 / rate)
    batch = acc.run(qd, dt)
    acc2 = CausalAcceleration(rate, 25.0, 6)
    online = np.array([acc2.update(v, 1 / rate) for v in qd])
    np.testing.assert_allclose(batch, online, atol=1e-10)
    true = w * np.cos(w * t)
    delayed = w * np.cos(w * (t - acc.delay_s))
    tail = slice(500, None)
    assert np.abs(batch[tail, 0] - delayed[tail]).max() < 0.02 * w
    assert np.abs(batch[tail, 0] - true[tail]).max() > 0.04 * w  # the delay is real
    assert 0.009 < acc.delay_s < 0.011


def test_config_files_load_and_validate() -> None:
    params = load_estimator_params()
    assert EstimatorConfig.from_params(params) == EstimatorConfig()  # yaml == code defaults
    sim = EstimatorConfig.from_params(load_estimator_params(params_path("estimator_sim")))
    assert sim == EstimatorConfig(**SIM)
    for bad in ({"effort_is": "volts"}, {"observer_gain": [1, 2]}, {"current_source": "x"}):
        with pytest.raises(ValueError):
            EstimatorConfig.from_params(bad)


def test_model_for_another_joint_set_is_refused() -> None:
    model = make_model("nominal", "ur10e")
    model.joint_names = tuple(f"j{k}" for k in range(6))
    with pytest.raises(ValueError, match="differ"):
        EstimatorCore(model)


def test_rate_zero_adopts_the_measured_rate() -> None:
    robot = load_robot("ur10e")
    d = synthesize(robot, 2.0, rate_hz=125.0, current_noise=0.0, velocity_noise=0.0, seed=40)
    online = core(rate_hz=0.0)
    for k in range(60):
        online.process(SyncedSample(int(d.stamps[k]), d.q[k], d.qd[k], d.current[k],
                                    "motor_currents", None, k == 0))
    assert online.accel.rate_hz == pytest.approx(125.0)
    batch = core(rate_hz=0.0)
    out = batch.process_batch(d.stamps, d.q, d.qd, d.current)
    assert batch.accel.rate_hz == pytest.approx(125.0)
    assert batch.accel.cutoff_hz == pytest.approx(25.0)
    fixed = core(rate_hz=500.0)  # a filter designed for the wrong rate lags more
    wrong = fixed.process_batch(d.stamps, d.q, d.qd, d.current)
    err = np.abs(out.qdd[50:] - d.qdd[50:]).mean()
    assert err < np.abs(wrong.qdd[50:] - d.qdd[50:]).mean()


def test_acceleration_threshold_term_only_raises_the_threshold_while_accelerating() -> None:
    from delan_ros.estimation.observer import CollisionDetector

    det = CollisionDetector(np.full(6, 10.0), np.zeros(6), acceleration=np.full(6, 20.0))
    residual, qd = np.array([15.0, 0, 0, 0, 0, 0]), np.zeros(6)
    # 15 N m at |qdd| = 1 rad/s^2: threshold 10 + 20 = 30, no collision
    assert not det.update(residual, qd, 1, qdd=np.array([1.0, 0, 0, 0, 0, 0]))
    # the same residual on a standing arm (qdd = 0) is a collision
    assert det.update(residual, qd, 2, qdd=np.zeros(6))
    with pytest.raises(ValueError, match="acceleration"):
        CollisionDetector(np.ones(6), np.zeros(6), acceleration=-np.ones(6))
