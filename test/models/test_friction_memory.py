"""Friction with memory (Dahl), the stateful term of the motor models (models/terms/friction_memory.py).

The data with memory friction comes from an independent integration of the Dahl ODE in this file
(explicit sub-stepped Euler on the raw joint path, no play operator, no model code).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from delan_ros.data.datasets import Dataset
from delan_ros.models.motor import presliding_state
from delan_ros.models.networks import inverse_softplus
from delan_ros.models.terms.friction_memory import STATE_KEY, memory_state, path_increments
from delan_ros.models.zoo import ModelConfig
from delan_ros.robot import load_robot
from delan_ros.training.config import TrainConfig
from delan_ros.training.trainer import train_model

sys.path.insert(0, str(Path(__file__).parent))
from nominal_data import VISCOUS, _quat  # noqa: E402

SMALL = dict(hidden=(32, 32), kin_hidden=(32, 32), blackbox_hidden=(32, 32))
DAHL_C = np.array([12.0, 10.0, 6.0, 2.0, 2.0, 1.5])  # [N m]
DAHL_X0 = np.array([0.02, 0.015, 0.02, 0.03, 0.02, 0.025])  # [rad]: 40-60x the presliding length


def dahl_friction(q: np.ndarray, c: np.ndarray, x0: np.ndarray, substeps: int = 20) -> np.ndarray:
    """F (N, n) of dF/dq = (c / x0) (1 - F sign(dq) / c) along q, F = 0 at the start (explicit Euler)."""
    F = np.zeros(q.shape[1])
    out = np.zeros_like(q)
    for k in range(1, len(q)):
        h = (q[k] - q[k - 1]) / substeps
        for _ in range(substeps):
            F = F + (c / x0) * (1.0 - F * np.sign(h) / c) * np.abs(h) * np.sign(h)
        out[k] = F
    return out


def _quintic(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5, 30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4, \
        60 * s - 180 * s ** 2 + 120 * s ** 3


def ptp_dataset(robot, n_traj: int, seed: int, seconds: float = 12.0, rate: float = 50.0) -> Dataset:
    """Rest-to-rest motion: per joint, quintic moves of 5 mrad-0.4 rad (both ways) between dwells of
    0.3-2 s, joints holding while others move; current = (RNEA + viscous + Dahl) / gain."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, 1 / rate)
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("q", "qd", "qdd", "i", "pose", "tw", "tr")}
    for k in range(n_traj):
        q = np.tile(np.array([0, -1.57, 1.2, -1.57, 0, 0]) + rng.uniform(-0.4, 0.4, 6), (len(t), 1))
        qd, qdd = np.zeros_like(q), np.zeros_like(q)
        for j in range(6):
            t0 = rng.uniform(0.3, 1.0)
            while t0 < seconds - 0.5:
                dur = rng.uniform(0.4, 1.2)
                amp = rng.choice([-1, 1]) * np.exp(rng.uniform(np.log(0.005), np.log(0.4)))
                s = np.clip((t - t0) / dur, 0, 1)
                p, v, a = _quintic(s)
                inside = (t > t0) & (t < t0 + dur)
                q[:, j] += amp * p
                qd[:, j] += amp * v / dur * inside
                qdd[:, j] += amp * a / dur ** 2 * inside
                t0 += dur + rng.uniform(0.3, 2.0)
        tau = robot.rnea_batch(q, qd, qdd) + VISCOUS * qd + dahl_friction(q, DAHL_C, DAHL_X0)
        tool0 = robot.pose_batch(q)
        pos, rot = tool0.position, tool0.rotation
        parts["q"].append(q); parts["qd"].append(qd); parts["qdd"].append(qdd)
        parts["i"].append(robot.current(tau))
        parts["pose"].append(np.concatenate([pos, np.array([_quat(r) for r in rot])], 1))
        parts["tw"].append(np.einsum("nij,nj->ni", robot.jacobian_batch(q), qd))
        parts["tr"].append(np.full(len(t), k))
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    return Dataset(q=cat["q"], qd=cat["qd"], qdd=cat["qdd"], current=cat["i"],
                   wrench=np.zeros((len(cat["q"]), 6)), has_wrench=False, tcp_pose=cat["pose"],
                   tcp_twist=cat["tw"], pose_zyx=None, trajectory=cat["tr"].astype(np.int64),
                   sources=[f"ptp{k}" for k in range(n_traj)], robot=robot.name, rate_hz=rate,
                   kinematics_source="measured", t=np.tile(t, n_traj),
                   wrench_valid=np.zeros(len(cat["q"]), dtype=bool))


def test_memory_state_is_the_exact_dahl_step_with_its_sensitivity() -> None:
    rng = np.random.default_rng(0)
    q = np.cumsum(rng.normal(0, 1e-3, (600, 6)), 0)
    traj = np.repeat([0, 1, 2], [100, 300, 200])
    x0 = np.array([1e-3, 2e-3, 5e-3, 1e-2, 3e-3, 2e-3])
    dq = path_increments(q, 0.0, traj)
    start = np.r_[True, np.diff(traj) != 0]
    z, w = memory_state(dq, x0, start)
    loop = np.zeros_like(q)
    for k in range(len(q)):  # the step of the docstring, restarting at 0 on each trajectory
        prev = np.zeros(6) if start[k] else loop[k - 1]
        s = np.sign(dq[k])
        loop[k] = s + (prev - s) * np.exp(-np.abs(dq[k]) / x0)
    np.testing.assert_allclose(z, loop, atol=1e-12)
    np.testing.assert_allclose(z, presliding_state(q, x0, trajectory=traj), atol=1e-12)
    h = 1e-6
    zp, _ = memory_state(dq, x0 * np.exp(h), start)
    zm, _ = memory_state(dq, x0 * np.exp(-h), start)
    np.testing.assert_allclose(w, (zp - zm) / (2 * h), atol=1e-7)
    assert np.abs(w).max() > 0.1


@pytest.fixture(scope="module")
def trained():
    """delan-motor with and without the term, trained on rest-to-rest data with Dahl friction."""
    robot = load_robot("ur10e")
    train, test = ptp_dataset(robot, 6, 0), ptp_dataset(robot, 2, 1)
    models = {}
    for on in (True, False):
        config = TrainConfig(model="delan-motor", epochs=4, batch_size=128, progress=False, threads=1,
                             model_config=ModelConfig(**SMALL, friction_memory=on))  # type: ignore[arg-type]
        models[on] = train_model(train, config, robot).model
    return robot, test, models


def _standstill_rmse(model, ds: Dataset) -> np.ndarray:
    from delan_ros.training.evaluation import predict_dataset

    err = ds.current - predict_dataset(model, ds)
    still = np.abs(ds.qd) < 1e-3
    return np.sqrt((err ** 2 * still).sum(0) / still.sum(0))


def test_trained_term_reduces_the_standstill_error_of_independent_dahl_friction(trained) -> None:
    robot, test, models = trained
    with_term, without = _standstill_rmse(models[True], test), _standstill_rmse(models[False], test)
    x0 = models[True].net.model_terms[-1].x0(np, models[True].P)
    print("standstill RMSE [A] with / without the term:", with_term.round(4), without.round(4),
          "learned x0 [mrad]:", (x0 * 1e3).round(1))
    assert with_term.mean() < 0.5 * without.mean(), (with_term, without)
    np.testing.assert_allclose(x0[:3], DAHL_X0[:3], rtol=0.6)  # the shoulder joints, well excited


def test_state_streams_exactly_resets_and_fast_path_equals_reference(trained) -> None:
    robot, test, models = trained
    model = models[True]
    model.batch_float32 = False
    n = 400
    q, qd, qdd = test.q[:n], test.qd[:n], test.qdd[:n]
    model.reset_state()
    offline = model.predict(q, qd, qdd).current
    model.reset_state()
    chunks = np.concatenate([model.predict(q[a:b], qd[a:b], qdd[a:b]).current
                             for a, b in ((0, 1), (1, 2), (2, 150), (150, 151), (151, 400))])
    np.testing.assert_allclose(chunks, offline, atol=1e-10)
    model.reset_state()
    one = np.concatenate([model.predict(q[k], qd[k], qdd[k]).current for k in range(n)])
    np.testing.assert_allclose(one, offline, atol=1e-10)
    # the state matters (memory at standstill) and reset_state() forgets it
    term = model.net.model_terms[-1]
    assert float(np.abs(model._memory_prev[0]).max()) > 0.5
    model.reset_state()
    fresh = model.predict(q[200:], qd[200:], qdd[200:]).current
    assert np.abs(fresh[:5] - offline[200:205]).max() > 1e-3
    # fused fast path == generic reference path in float64, at batch 1 and a batch
    for rows in ((0, 1), (0, 400)):
        a, b = rows
        model.reset_state()
        fast = model.predict(q[a:b], qd[a:b], qdd[a:b])
        model.reset_state()
        ref = model.predict_reference(q[a:b], qd[a:b], qdd[a:b])
        np.testing.assert_allclose(fast.current, ref.current, atol=1e-10)
        np.testing.assert_allclose(fast.tau_friction, ref.tau_friction, atol=1e-9)
    # the torque is c z of the streamed state
    P = model.P
    z, _ = memory_state(path_increments(q, model.play), term.x0(np, P), np.r_[True, np.zeros(n - 1, bool)])
    model.reset_state()
    with_z = model.predict_reference(q, qd, qdd).tau_friction
    P_off = dict(P)
    P_off["fmem_c_raw"] = np.full(6, -50.0)  # c ~ 0
    c = term.torque(np, P, q, qd, qdd, {STATE_KEY: z})
    np.testing.assert_allclose(c, np.log1p(np.exp(P["fmem_c_raw"])) * z, rtol=1e-12)
    assert np.abs(c).max() > 0.1 and np.isfinite(with_z).all()


def test_sequence_state_gradient_reaches_x0() -> None:
    from delan_ros.models.terms.friction_memory import FrictionMemoryTerm

    rng = np.random.default_rng(1)
    q = np.cumsum(rng.normal(0, 2e-3, (300, 6)), 0)
    traj = np.repeat([0, 1], 150)
    term = FrictionMemoryTerm()
    data = {"dq": torch.as_tensor(path_increments(q, 0.0, traj)),
            "start": torch.as_tensor(np.r_[True, np.diff(traj) != 0]), "x0_scale": np.full(6, 2e-3)}
    raw = torch.zeros(6, dtype=torch.float64, requires_grad=True)
    P = {"fmem_x0_raw": raw, "fmem_x0_scale": torch.full((6,), 2e-3, dtype=torch.float64)}
    z = term.sequence_state(P, data)
    z.sum().backward()
    exact, w = memory_state(data["dq"].numpy(), np.full(6, 2e-3), data["start"].numpy())
    np.testing.assert_allclose(z.detach().numpy(), exact, atol=1e-12)
    np.testing.assert_allclose(raw.grad.numpy(), w.sum(0), rtol=1e-10)
    assert inverse_softplus(1.0) > 0


def test_estimator_core_carries_the_state_streaming_equals_batch_and_resets_on_gaps(trained) -> None:
    from delan_ros.estimation.core import EstimatorConfig, EstimatorCore
    from delan_ros.estimation.sync import SyncedSample

    robot, test, models = trained
    model = models[True]
    model.batch_float32 = False
    n = 500
    q, qd, cur = test.q[:n], test.qd[:n], test.current[:n]
    stamps = (np.arange(n) * 10_000_000).astype(np.int64)  # 100 Hz (the data is 50 Hz: same for both)
    stamps[300:] += 500_000_000  # a 0.5 s gap: the estimator restarts there
    cfg = EstimatorConfig(latency_samples=0, rate_hz=100.0)
    batch = EstimatorCore(model, cfg).process_batch(stamps, q, qd, cur)
    core = EstimatorCore(model, cfg)
    streamed = np.array([core.process(SyncedSample(int(stamps[k]), q[k], qd[k], cur[k], "motor_currents",
                                                   None)).predicted_current for k in range(n)])
    np.testing.assert_allclose(streamed, batch.predicted_current, atol=1e-9)
    # offline: the model on each part from a fresh state, with the estimator's accelerations
    offline = []
    for a, b in ((0, 300), (300, n)):
        model.reset_state()
        offline.append(model.predict(q[a:b], qd[a:b], batch.qdd[a:b]).current)
    np.testing.assert_allclose(batch.predicted_current, np.concatenate(offline), atol=1e-9)
    model.reset_state()
    no_reset = model.predict(q, qd, batch.qdd).current  # the state carried across the gap
    assert np.abs(no_reset[300:310] - batch.predicted_current[300:310]).max() > 1e-3
