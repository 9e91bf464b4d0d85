"""Paper friction (Eq. 8-9), presets, sensor noise and decimation."""

from __future__ import annotations

import numpy as np
import pytest

from delan_ros.data.recording import Recording
from delan_ros.robot import load_robot
from delan_ros.sim.effects import apply_effects
from delan_ros.sim.motor import PAPER_EPS, NoiseModel, downsample, paper_friction_effects, preset


def paper_friction(qd: np.ndarray, tau: np.ndarray, gear_ratio: np.ndarray, k_v: np.ndarray,
                   t_dir: np.ndarray, t_rev: np.ndarray, eps: float = PAPER_EPS) -> np.ndarray:
    """Joint friction torque of paper Eq. 8-9 [N m].

    Args:
        qd: (N, 6) joint velocities [rad/s].
        tau: (N, 6) joint torque deciding the power flow (Eq. 9) [N m].
        gear_ratio: (6,) r; k_v: (6,) motor-side viscous coefficient [N m s/rad].
        t_dir, t_rev: (6,) motor-side Coulomb levels [N m] (motor drives load / reversed flow).
        eps: smoothing of tanh on the motor velocity [rad/s].
    """
    qd = np.asarray(qd, dtype=float)
    level = np.where(qd * np.asarray(tau) >= 0, t_dir, t_rev)
    return gear_ratio * (gear_ratio * k_v * qd + np.tanh(gear_ratio * qd / eps) * level)


def test_paper_friction_eq8_eq9():
    rng = np.random.default_rng(0)
    qd = rng.uniform(-1, 1, (50, 6)) * np.where(rng.random((50, 6)) < 0.2, 1e-5, 1.0)
    tau = rng.normal(scale=20, size=(50, 6))
    r = np.full(6, 101.0)
    k_v, t_dir, t_rev = np.full(6, 2e-5), np.full(6, 0.02), np.full(6, 0.035)
    got = paper_friction(qd, tau, r, k_v, t_dir, t_rev)
    for k in range(50):
        for j in range(6):
            tc = t_dir[j] if qd[k, j] * tau[k, j] >= 0 else t_rev[j]
            expected = r[j] * (r[j] * k_v[j] * qd[k, j] + np.tanh(r[j] * qd[k, j] / 1e-3) * tc)
            assert got[k, j] == pytest.approx(expected, rel=1e-12, abs=1e-15)


def test_paper_friction_as_catalogue_effects():
    robot = load_robot("ur10e")
    r = robot.params.gear_ratio
    k_v, t_dir, t_rev = np.full(6, 2e-5), np.full(6, 0.02), np.full(6, 0.03)
    rng = np.random.default_rng(1)
    q = rng.uniform(-2, 2, (30, 6))
    qd = rng.uniform(0.2, 1.0, (30, 6)) * rng.choice([-1, 1], (30, 6))  # tanh saturated in both
    qdd = rng.uniform(-2, 2, (30, 6))
    tau_rb = robot.rnea_batch(q, qd, qdd)
    expected = (tau_rb + paper_friction(qd, tau_rb, r, k_v, t_dir, t_rev)) / robot.drive_gain
    got = apply_effects(robot, q, qd, qdd, paper_friction_effects(r, k_v, t_dir, t_rev))
    np.testing.assert_allclose(got, expected, rtol=1e-9)


def _rec(n: int = 1000, rate: float = 500.0) -> Recording:
    rng = np.random.default_rng(2)
    stamps = 10**9 + (np.arange(n) * (1e9 / rate)).astype(np.int64)
    return Recording(stamps=stamps, q=rng.normal(size=(n, 6)), qd=rng.normal(size=(n, 6)),
                     current=rng.normal(size=(n, 6)), wrench=rng.normal(size=(n, 6)),
                     extras={"x": np.arange(n, dtype=float)[:, None]})


def test_presets():
    r = np.full(6, 101.0)
    ideal = preset("ideal", r)
    assert ideal.effects == {} and ideal.noise.is_zero
    real = preset("realistic", r)
    assert {"viscous_friction", "asymmetric_coulomb", "rotor_inertia", "current_offset"} <= set(real.effects)
    assert not real.noise.is_zero
    with pytest.raises(ValueError, match="unknown preset"):
        preset("perfect", r)


def test_noise_levels():
    rec = _rec(20000)
    noise = NoiseModel(current=0.05, position=1e-4, velocity=2e-3, force=0.2, torque=0.01)
    noisy = noise.apply(rec, np.random.default_rng(5))
    for name, std in (("current", 0.05), ("q", 1e-4), ("qd", 2e-3)):
        diff = getattr(noisy, name) - getattr(rec, name)
        np.testing.assert_allclose(diff.std(0), std, rtol=0.05)
    diff = noisy.wrench - rec.wrench
    np.testing.assert_allclose(diff.std(0), [0.2] * 3 + [0.01] * 3, rtol=0.05)
    same = NoiseModel().apply(rec, np.random.default_rng(5))
    np.testing.assert_array_equal(same.current, rec.current)


def test_downsample_500_to_50_and_125():
    rec = _rec(1000, 500.0)
    low = downsample(rec, 50.0)
    assert len(low) == 100 and low.rate_hz == pytest.approx(50.0)
    np.testing.assert_array_equal(low.q, rec.q[::10])
    np.testing.assert_array_equal(low.extras["x"][:, 0], np.arange(0, 1000, 10))
    assert len(downsample(rec, 125.0)) == 250
    assert downsample(rec, 500.0) is rec
    with pytest.raises(ValueError, match="integer factor"):
        downsample(rec, 300.0)
