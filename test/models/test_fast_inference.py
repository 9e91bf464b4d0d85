"""The fused inference path equals the reference path; the vectorised nominal terms equal Pinocchio."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from delan_ros.models import fast
from delan_ros.models.inference import Prediction, nominal_terms
from delan_ros.models.nominal_batch import BatchNominal
from delan_ros.models.registry import MODELS
from delan_ros.models.trained import TrainedModel
from delan_ros.models.zoo import ModelConfig, Normalisation, ZooModel
from delan_ros.robot import load_robot

TOL = 1e-10
# float32 batches (networks and nominal prior), relative to the largest entry: trained models give
# ~2e-7; these random heads can make a near-degenerate 6-D rotation (small |u2|) that amplifies the
# float32 rounding up to ~5e-5. An algebra error gives O(1).
F32_TOL = 1e-4
CONFIGS = {
    "residual": ModelConfig(hidden=(16, 16), kin_hidden=(16, 16), blackbox_hidden=(8,)),
    "none-softplus": ModelConfig(hidden=(16, 16), kin_hidden=(16, 16), blackbox_hidden=(8,), prior="none",
                                 kin_prior="none", activation="softplus"),
    "init-uneven": ModelConfig(hidden=(16, 16), kin_hidden=(8,), blackbox_hidden=(8,), prior="init",
                               kin_prior="pretrain"),  # heads of different depth: no stacked path
}


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur10e")


def _trained(name: str, config: ModelConfig, robot) -> TrainedModel:
    p = robot.params
    net = ZooModel(name, config, gear_ratio=p.gear_ratio, drive_gain=p.drive_gain, max_torque=p.max_torque,
                   norm=Normalisation(), seed=2)
    with torch.no_grad():  # non-trivial outputs everywhere (zero-initialised layers too)
        gen = torch.Generator().manual_seed(4)
        for par in net.parameters():
            par.add_(0.3 * torch.randn(par.shape, dtype=torch.float64, generator=gen))
    return TrainedModel(net, robot="ur10e", joint_names=robot.joint_names, robot_model=robot)


def _assert_same(a: Prediction, b: Prediction, tol: float = TOL) -> None:
    for key, ref in b.__dict__.items():
        value = getattr(a, key)
        assert value.shape == ref.shape and value.dtype == np.float64, key
        scale = 1.0 + np.abs(ref).max()
        np.testing.assert_allclose(value, ref, rtol=0, atol=tol * scale, err_msg=key)


@pytest.mark.parametrize("robot_name", ["ur10e", "ur5"])
def test_batch_nominal_equals_pinocchio(robot_name: str) -> None:
    rm = load_robot(robot_name)
    rng = np.random.default_rng(0)
    q, qd = rng.uniform(-np.pi, np.pi, (30, 6)), rng.uniform(-2, 2, (30, 6))
    batch = BatchNominal(rm)
    for kinematics in ("kf", "jf"):
        ref, out = nominal_terms(rm, q, qd, kinematics=kinematics), batch.terms(q, qd, kinematics=kinematics)
        assert set(out) == set(ref)
        for key in ref:
            np.testing.assert_allclose(out[key], ref[key], rtol=0, atol=1e-10, err_msg=key)
    loaded = rm.with_payload(5.0, np.array([0.01, 0.02, 0.1]))
    batch = BatchNominal(loaded)
    ref, out = nominal_terms(loaded, q, qd), batch.terms(q, qd)
    for key in ref:
        np.testing.assert_allclose(out[key], ref[key], rtol=0, atol=1e-10, err_msg=key)
    assert np.abs(out["g"] - batch.terms(q, qd * 0)["g"]).max() == 0.0


@pytest.mark.parametrize("config", list(CONFIGS))
@pytest.mark.parametrize("name", list(MODELS))
def test_fast_path_equals_reference(name: str, config: str, robot) -> None:
    model = _trained(name, CONFIGS[config], robot)
    assert (model.fast is not None) == fast.supports(model.net)
    if not fast.supports(model.net):
        assert MODELS[name].residual or MODELS[name].dissipation != "none" or not MODELS[name].rigid
        pytest.skip(f"{name} has no fused path (black-box / dissipation term): its reference path is "
                    "tested by test_models_without_a_fused_path_predict_consistently")
    rng = np.random.default_rng(1)
    # one sample, Pinocchio loop, vectorised kinematics, vectorised rigid-body terms
    for n in (1, 5, fast.BATCH_NOMINAL_MIN + 3, fast.BATCH_RIGID_MIN + 1):
        q, qd, qdd = rng.normal(size=(n, 6)) * 1.5, rng.normal(size=(n, 6)), rng.normal(size=(n, 6)) * 3
        wrench = rng.normal(size=(n, 6)) * 20
        z = np.tanh(rng.normal(size=(n, 6)))
        mem = np.tanh(rng.normal(size=(n, 6)))  # the friction-memory state (motor models)
        for w in (None, wrench):
            ref = model.predict_reference(q, qd, qdd, w, z=z, memory=mem)
            model.batch_float32 = False
            _assert_same(model.predict(q, qd, qdd, w, z=z, memory=mem), ref)
            model.batch_float32 = True  # the default: large batches in float32
            _assert_same(model.predict(q, qd, qdd, w, z=z, memory=mem), ref,
                         TOL if n < fast.FLOAT32_MIN_BATCH else F32_TOL)
            if w is not None and MODELS[name].uses_wrench:
                assert np.abs(ref.tau_external).min() > 0
            if model.memory_terms:  # the state enters the torque
                other = model.predict_reference(q, qd, qdd, w, z=z, memory=-mem)
                assert np.abs(other.tau_friction - ref.tau_friction).min() > 0
        one = model.predict(q[0], qd[0], qdd[0], wrench[0], z=z[:1], memory=mem[:1])  # (6,) inputs
        _assert_same(one, model.predict_reference(q[:1], qd[:1], qdd[:1], wrench[:1], z=z[:1],
                                                  memory=mem[:1]))


def test_models_without_a_fused_path_predict_consistently(robot) -> None:
    """The models predict() sends to the reference path: parts sum to tau, batch = one by one."""
    rng = np.random.default_rng(5)
    n = 7
    q, qd, qdd = rng.normal(size=(n, 6)), rng.normal(size=(n, 6)), rng.normal(size=(n, 6)) * 3
    wrench, z = rng.normal(size=(n, 6)) * 20, np.tanh(rng.normal(size=(n, 6)))
    slow = []
    for name in MODELS:
        model = _trained(name, CONFIGS["residual"], robot)
        if model.fast is not None:
            continue
        slow.append(name)
        batch = model.predict(q, qd, qdd, wrench, z=z)
        parts = (batch.tau_inertial + batch.tau_coriolis + batch.tau_gravity + batch.tau_friction
                 + batch.tau_external)
        if MODELS[name].rigid:
            np.testing.assert_allclose(parts, batch.tau, rtol=0, atol=1e-9, err_msg=name)
        else:  # a black box has no split: NaN parts (the estimator then uses the nominal model)
            assert np.isnan(batch.H).all() and np.isfinite(batch.tau).all(), name
        assert np.abs(batch.current).min() > 0 and np.isfinite(batch.current).all(), name
        for k in (0, n - 1):
            one = model.predict(q[k], qd[k], qdd[k], wrench[k], z=z[k:k + 1])
            np.testing.assert_allclose(one.current, batch.current[k:k + 1], rtol=0, atol=1e-10,
                                       err_msg=name)
    assert len(slow) == 4, slow  # 4 of the 11 models; the other 7 are compared above


def test_streaming_state_is_the_same_on_both_paths(robot) -> None:
    a = _trained("delan-mkf", CONFIGS["residual"], robot)
    b = _trained("delan-mkf", CONFIGS["residual"], robot)
    t = np.linspace(0, 1, 20)[:, None]
    q, qd = np.sin(t * np.arange(1, 7)), np.cos(t * np.arange(1, 7))
    for k in range(len(t)):
        w = qd[k] * 10
        _assert_same(a.predict(q[k], qd[k], qd[k], w), b.predict_reference(q[k], qd[k], qd[k], w))


def test_fast_path_rejects_bad_input(robot) -> None:
    model = _trained("delan-mjf", CONFIGS["residual"], robot)
    q = np.zeros(6)
    with pytest.raises(ValueError):
        model.predict(q * np.nan, q, q)
    with pytest.raises(ValueError):
        model.predict(np.zeros(5), q, q)


def test_float32_batches_of_the_bundled_model_stay_within_microamps() -> None:
    from delan_ros.models.inference import load_model
    from delan_ros.resources import resource_dir

    model = load_model(resource_dir("trained_models") / "ur10e_delan_motor.pt")
    rng = np.random.default_rng(3)
    n = 1000
    q = np.cumsum(rng.normal(0, 2e-3, (n, 6)), 0) + np.array([0, -1.57, 1.2, -1.57, 0, 0])
    qd, qdd = rng.normal(0, 0.5, (n, 6)), rng.normal(0, 2, (n, 6))
    out = {}
    for f32 in (False, True):
        model.batch_float32 = f32
        model.reset_state()
        out[f32] = model.predict(q, qd, qdd)
    diff = np.abs(out[True].current - out[False].current).max()
    assert 0 < diff < 1e-5, diff  # float32 is used, and costs microamps (measurement noise ~50 mA)
    assert np.abs(out[True].H - out[False].H).max() < 1e-4
