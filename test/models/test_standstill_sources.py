"""The standstill-source analysis (bench/bench_standstill_sources.py) on generated data with known answers:
its structured (regressor) gravity reproduces the Pinocchio gravity of an arm it was not told about, and
its timing check finds a known lag of the current."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from delan_ros.robot import load_robot

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_standstill_sources.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_standstill_sources", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _excitation(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Five sines per joint about random centres: q, qd, qdd (analytic) at 100 Hz."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    q, qd, qdd = (np.zeros((n, 6)) for _ in range(3))
    for j in range(6):
        centre = rng.uniform(-1.5, 1.5)
        q[:, j] = centre
        for _ in range(5):
            a, w, ph = rng.uniform(0.05, 0.3), rng.uniform(0.5, 4.0), rng.uniform(0, 2 * np.pi)
            q[:, j] += a * np.sin(w * t + ph)
            qd[:, j] += a * w * np.cos(w * t + ph)
            qdd[:, j] -= a * w * w * np.sin(w * t + ph)
    return q, qd, qdd


def test_regressor_gravity_reproduces_an_unknown_payload_at_new_poses():
    bench, robot = _bench(), load_robot("ur10e")
    truth = robot.with_payload(3.0, np.array([0.02, -0.03, 0.06]))  # what the data comes from
    q, qd, qdd = _excitation(1500, seed=3)
    viscous, coulomb = np.array([8.0, 8.0, 6.0, 2.0, 2.0, 2.0]), np.array([9.0, 8.0, 6.0, 2.0, 1.5, 1.5])
    tau = truth.rnea_batch(q, qd, qdd) + viscous * qd + coulomb * np.tanh(qd / 0.01)
    train = SimpleNamespace(q=q, qd=qd, qdd=qdd, current=tau / robot.drive_gain)
    x = bench.fit_regressor_model(robot, train, ridge=1e-6)
    poses = np.random.default_rng(7).uniform(-2.0, 2.0, (40, 6))  # held-out poses at rest
    rest = SimpleNamespace(q=poses, qd=np.zeros_like(poses), qdd=np.zeros_like(poses))
    predicted = bench.regressor_columns(robot, rest)[:, :, :60] @ x[:60]
    true_g, nominal_g = truth.gravity_batch(poses), robot.gravity_batch(poses)
    err = np.sqrt(((predicted - true_g) ** 2).mean(0))[1:4]  # the joints gravity loads
    miss = np.sqrt(((nominal_g - true_g) ** 2).mean(0))[1:4]
    assert np.all(miss > 1.0), miss  # the payload matters there (N m)
    print("regressor gravity error", err, "nominal", miss)
    assert np.all(err < 1e-4 * miss), (err, miss)


def test_timing_check_finds_a_known_lag():
    bench = _bench()
    t = np.arange(3000) * 0.01
    pred = np.stack([np.sin(1.3 * t + k) + 0.3 * np.sin(7.1 * t) for k in range(6)], 1)
    lagged = np.roll(pred, 2, axis=0)  # the current lags the prediction by two samples
    ds = SimpleNamespace(current=lagged[10:], trajectory=np.zeros(2990, dtype=int))
    out = bench.timing_hypothesis(ds, pred[10:])
    assert out["best_shift_samples"] == 2
    assert out["r2_by_shift"][2] > 0.999 > out["r2_by_shift"][0]
