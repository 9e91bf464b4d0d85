"""The physical model terms (inertial parameters, Stribeck, velocity asymmetry): training path ==
inference paths in float64, the folded prior, old model files."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from delan_ros.models.terms import active_terms
from delan_ros.models.terms.inertial import InertialTerm, regressor_batch
from delan_ros.models.trained import TrainedModel
from delan_ros.models.zoo import ModelConfig, Normalisation, ZooModel
from delan_ros.robot import load_robot

SMALL = dict(hidden=(16, 16), kin_hidden=(16, 16))


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur10e")


def _net(name: str, robot, **config) -> ZooModel:
    p = robot.params
    net = ZooModel(name, ModelConfig(**{**SMALL, **config}), gear_ratio=p.gear_ratio,
                   drive_gain=p.drive_gain, max_torque=p.max_torque, norm=Normalisation(), seed=1)
    with torch.no_grad():
        gen = torch.Generator().manual_seed(3)
        for par in net.parameters():
            par.add_(0.1 * torch.randn(par.shape, dtype=torch.float64, generator=gen))
        if hasattr(net, "inertial_dpi"):  # a payload of 3 kg at 5 cm and a heavier upper arm
            net.inertial_dpi[5, :4] = torch.tensor([3.0, 0.0, 0.0, 1.5], dtype=torch.float64)
            net.inertial_dpi[1, 0] = 1.0
    return net


def test_which_models_carry_the_term(robot) -> None:
    for name in ("delan-motor", "delan-mkf", "delan-mjf"):
        assert [t.name for t in active_terms(_net(name, robot).spec, ModelConfig())] == \
            ["inertial", "stribeck", "velocity_asymmetry", "friction_memory"]
    for name in ("delan", "delan-kf", "ffnn", "lnn"):
        assert not _net(name, robot).model_terms
    assert [t.name for t in _net("delan-mkf", robot, inertial=False, stribeck=False,
                                 friction_memory=False).model_terms] == ["velocity_asymmetry"]
    assert "inertial" not in [t.name for t in _net("delan-mkf", robot, prior="none").model_terms]


def test_regressor_is_the_rnea_of_the_inertial_parameters(robot) -> None:
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.normal(size=(5, 6)), rng.normal(size=(5, 6)), rng.normal(size=(5, 6))
    pi = np.concatenate([robot.model.inertias[i].toDynamicParameters() for i in range(1, 7)])
    np.testing.assert_allclose(regressor_batch(robot, q, qd, qdd) @ pi, robot.rnea_batch(q, qd, qdd),
                               rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", ["delan-mkf", "delan-mjf", "delan-motor"])
def test_training_path_equals_the_folded_inference_paths_in_float64(name: str, robot) -> None:
    """torch terms() with the regressor == numpy reference and fused path on the folded prior."""
    net = _net(name, robot)
    model = TrainedModel(net, robot="ur10e", joint_names=robot.joint_names, robot_model=robot)
    model.batch_float32 = False
    rng = np.random.default_rng(2)
    for n in (1, 7, 600):  # one sample, Pinocchio loop, vectorised prior
        q, qd, qdd = rng.normal(size=(n, 6)), rng.normal(size=(n, 6)), 3 * rng.normal(size=(n, 6))
        wrench, z = 20 * rng.normal(size=(n, 6)), np.tanh(rng.normal(size=(n, 6)))
        from delan_ros.models.nominal import nominal_terms

        nominal = {k: torch.as_tensor(v) for k, v in nominal_terms(
            robot, q, qd, kinematics=net.nominal_kinematics).items()}
        nominal["inertial_Y"] = torch.as_tensor(regressor_batch(robot, q, qd, qdd))
        t = lambda x: torch.as_tensor(x)  # noqa: E731
        with torch.no_grad():
            ref = net.terms(torch, net.torch_params(), t(q), t(qd), t(qdd), t(wrench), t(z), nominal)
        without = net.terms(np, model.P, q, qd, qdd, wrench, z,
                            {k: v.numpy() for k, v in nominal.items() if k != "inertial_Y"})
        assert np.abs(ref["current"].numpy() - without["current"]).max() > 0.1  # the inertial term matters
        for pred in (model.predict(q, qd, qdd, wrench, z=z), model.predict_reference(q, qd, qdd, wrench, z=z)):
            for key in ("current", "tau", "tau_friction", "tau_external"):
                np.testing.assert_allclose(getattr(pred, key), ref[key].numpy(), rtol=0, atol=1e-9,
                                           err_msg=key)
            total = pred.tau_inertial + pred.tau_coriolis + pred.tau_gravity
            np.testing.assert_allclose(total, (ref["tau_inertial"] + ref["c"] + ref["g"]).numpy(),
                                       rtol=0, atol=1e-9)


def test_folded_prior_splits_the_term_into_h_c_g(robot) -> None:
    """H, c, g of the folded prior each carry their part of Y d_pi (checked on Pinocchio's regressor)."""
    net = _net("delan-mkf", robot)
    P = net.numpy_params()
    folded = InertialTerm().fold_prior(robot, P)
    d = (P["inertial_dpi"] * P["inertial_scale"]).reshape(-1)
    rng = np.random.default_rng(4)
    q, qd = rng.normal(size=(3, 6)), rng.normal(size=(3, 6))
    zero = np.zeros((3, 6))
    dg = regressor_batch(robot, q, zero, zero) @ d
    np.testing.assert_allclose(folded.gravity_batch(q) - robot.gravity_batch(q), dg, atol=1e-10)
    for k in range(6):
        e = np.zeros((3, 6))
        e[:, k] = 1.0
        dh = regressor_batch(robot, q, zero, e) @ d - dg
        np.testing.assert_allclose(folded.mass_matrix_batch(q)[:, :, k] - robot.mass_matrix_batch(q)[:, :, k],
                                   dh, atol=1e-10)
    dc = regressor_batch(robot, q, qd, zero) @ d - dg
    c = lambda rm: rm.rnea_batch(q, qd, zero) - rm.gravity_batch(q)  # noqa: E731
    np.testing.assert_allclose(c(folded) - c(robot), dc, atol=1e-10)
    assert robot.model.inertias[6].mass == pytest.approx(robot.params.links[5].mass)  # original untouched
    bad = dict(P, inertial_dpi=P["inertial_dpi"] - 100.0)
    with pytest.raises(ValueError, match="mass"):
        InertialTerm().fold_prior(robot, bad)


def test_model_files_from_before_the_terms_load_without_them() -> None:
    for key in ("inertial", "stribeck", "velocity_asymmetry"):
        assert getattr(ModelConfig.from_dict({"hidden": [64, 64], "rotor_acceleration": True}), key) is False
        assert getattr(ModelConfig.from_dict({}), key) is True
        assert getattr(ModelConfig.from_dict(ModelConfig().to_dict()), key) is True


def test_bundled_model_predicts_as_before() -> None:
    """The bundled file has no inertial term: its prior is the nominal model, unchanged."""
    from delan_ros.models.inference import load_model
    from delan_ros.resources import resource_dir

    path = resource_dir("trained_models") / "ur10e_delan_motor.pt"
    if not path.is_file():
        pytest.skip("no bundled model")
    model = load_model(path)
    assert not model.net.model_terms and model.prior_model is model.robot_model
    assert not any(k.startswith(("inertial", "stribeck", "asym")) for k in model.P)


def test_friction_terms_are_the_documented_laws(robot) -> None:
    from delan_ros.models.terms.friction import StribeckTerm, VelocityAsymmetryTerm

    net = _net("delan-motor", robot)
    P = net.numpy_params()
    sp = lambda x: np.log1p(np.exp(x))  # noqa: E731
    qd = np.linspace(-0.5, 0.5, 41)[:, None] * np.ones(6)
    sign = np.tanh(P["gear"] * np.exp(P["log_r"]) * qd / (sp(P["mf_eps_raw"]) * P["mf_eps_scale"]))
    v = sp(P["stribeck_v_raw"]) * 0.05
    stribeck = StribeckTerm().torque(np, P, qd, qd, qd, None)
    np.testing.assert_allclose(stribeck, sp(P["stribeck_t_raw"]) * np.exp(-(qd / v) ** 2) * sign, atol=1e-12)
    assert np.all(np.abs(stribeck[[0, -1]]) < 1e-3 * np.abs(stribeck).max())  # fades with speed
    asym = VelocityAsymmetryTerm().torque(np, P, qd, qd, qd, None)
    np.testing.assert_allclose(asym, P["asym_a"] * np.abs(sign), atol=1e-12)
    np.testing.assert_allclose(asym, asym[::-1], atol=1e-12)  # same level in both directions: a
    assert np.abs(asym).max() > 0 and np.all(asym[20] == 0)  # ... and none at standstill
