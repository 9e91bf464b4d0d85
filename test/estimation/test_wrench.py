"""Sensorless tool wrench (issue 12 part 1): accuracy on simulated contacts while the arm moves
(currents from the nominal RNEA with the wrench, contacts.synthesize), point-force mode, learned
Jacobians, damping at a singularity, bias zeroing, uncertainty from the model file."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from delan_ros.estimation.contacts import synthesize
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore, load_estimator_params
from delan_ros.estimation.wrench import WrenchConfig, solve_wrench, tool_jacobian
from delan_ros.models.inference import NominalModel
from delan_ros.models.trained import TrainedModel
from delan_ros.models.zoo import ModelConfig, Normalisation, ZooModel
from delan_ros.robot.model import load_robot


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur10e")


def config(**kw) -> EstimatorConfig:
    return replace(EstimatorConfig.from_params(load_estimator_params()), **kw)


@pytest.mark.parametrize("force_n", [5.0, 30.0])
@pytest.mark.parametrize("mode", ["wrench", "force"])
def test_wrench_within_2n_per_axis_on_contacts_while_moving(robot, force_n, mode) -> None:
    d = synthesize(robot, 6.0, n_contacts=5, force_n=force_n, contact_s=0.4, seed=20 + int(force_n))
    out = EstimatorCore(NominalModel(robot), config(wrench_mode=mode)).process_batch(
        d.stamps, d.q, d.qd, d.current)
    moving = np.abs(d.qd).max(1) > 0.05
    moving[:250] = False
    err = out.wrench[moving] - d.wrench[moving]
    rmse = np.sqrt(np.mean(err[:, :3] ** 2, 0))
    assert np.all(rmse <= 2.0), rmse
    for c in d.contacts:  # settled inside each contact: the force itself, not just a small RMSE
        inside = (d.stamps > c.start_ns + 60_000_000) & (d.stamps < c.end_ns)
        np.testing.assert_allclose(out.wrench[inside, :3].mean(0), d.wrench[inside, :3].mean(0),
                                   atol=0.1 * force_n)
    if mode == "force":
        assert np.all(out.wrench[:, 3:] == 0.0)
    else:
        assert np.sqrt(np.mean(err[:, 3:] ** 2, 0)).max() < 0.5


def untrained(name: str, robot) -> TrainedModel:
    p = robot.params
    net = ZooModel(name, ModelConfig(hidden=(16, 16), kin_hidden=(16, 16)), gear_ratio=p.gear_ratio,
                   drive_gain=p.drive_gain, max_torque=p.max_torque, norm=Normalisation())
    return TrainedModel(net, robot="ur10e", joint_names=p.joint_names, robot_model=robot)


@pytest.mark.parametrize("name", ["delan-mkf", "delan-mjf"])
def test_learned_jacobian_is_the_one_the_model_maps_the_wrench_with(robot, name) -> None:
    model = untrained(name, robot)
    rng = np.random.default_rng(0)
    for key in model.P:  # a kinematics head that is not the nominal one
        if key.startswith(("knet", "jnet")):
            model.P[key] = model.P[key] + rng.normal(scale=0.3, size=np.shape(model.P[key]))
    jac, source = tool_jacobian(model, robot)
    assert source == f"learned ({name[-2:]})"
    q, F = rng.uniform(-1, 1, (5, 6)), rng.normal(size=(5, 6)) * 10
    tau = -model.predict_reference(q, q * 0, q * 0, F).tau_external
    J = jac(q)
    np.testing.assert_allclose(np.einsum("nij,ni->nj", J, F), tau, atol=1e-9)
    assert np.abs(J - tool_jacobian(None, robot)[0](q)).max() > 1e-3  # not the nominal one
    # every direction kept (max_std inf): the random learned J has weakly observable directions;
    # the 6-D solve (moment_test 0): these moments (lever arms ~1 m) are no contact point's
    F_back, _ = solve_wrench(J, tau, np.ones(6), WrenchConfig(damping=0.0, max_std=np.inf,
                                                               moment_test=0.0))
    np.testing.assert_allclose(F_back, F, atol=1e-6)


def test_nominal_jacobian_maps_like_the_robot(robot) -> None:
    rng = np.random.default_rng(1)
    q, F = rng.uniform(-1, 1, (4, 6)), rng.normal(size=(4, 6))
    J = tool_jacobian(None, robot)[0](q)
    np.testing.assert_allclose(np.einsum("nij,ni->nj", J, F), robot.wrench_torque_batch(q, F),
                               atol=1e-12)


def test_damped_at_the_wrist_singularity(robot) -> None:
    q = np.array([[0.3, -1.2, 1.4, -1.0, 1.2, 0.0]])
    q_sing = q.copy()
    q_sing[0, 4] = 0.0  # wrist 2 at zero: wrist 1 and 3 axes align
    J = tool_jacobian(None, robot)[0]
    F = np.array([[5.0, -3.0, 8.0, 0.2, 0.1, -0.3]])
    A = J(q)[0].T
    tau = A @ F[0] + 0.05  # a little model error on every joint
    six = WrenchConfig(moment_test=0.0)  # the 6-D solve itself, no point-force fall-back
    est, std = solve_wrench(J(q), tau[None], np.ones(6), six)
    np.testing.assert_allclose(est[0], np.linalg.solve(A, tau), atol=1e-9)  # regular: exact
    A = J(q_sing)[0].T
    assert np.linalg.cond(A) > 1e10
    tau = A @ F[0] + 0.05
    est, std = solve_wrench(J(q_sing), tau[None], np.ones(6), six)
    assert np.all(np.isfinite(est)) and np.all(np.isfinite(std)) and np.abs(est).max() < 20.0
    null = np.linalg.svd(A)[2][-1]  # the wrench direction the joints cannot feel here
    err = est[0] - F[0]
    assert np.abs(err - (err @ null) * null).max() < 0.5  # the rest is recovered


def test_uneven_joint_weights_alone_do_not_damp(robot) -> None:
    """Per-joint stds as a trained model stores them (wrist 20x better than the base) spread the
    weighted spectrum; away from a singularity that must not trigger damping: the solve stays the
    exact weighted least squares (damping there cost 3-7 N of force in the simulated check)."""
    q = np.array([[0.3, -0.8, 1.0, -1.5, 0.9, 0.5]])
    J = tool_jacobian(None, robot)[0](q)
    A = J[0].T
    assert np.linalg.cond(A) < 20  # regular pose
    sigma = np.array([0.3, 0.2, 0.1, 0.04, 0.01, 0.01])
    assert np.linalg.cond(A / sigma[:, None]) > 1 / WrenchConfig().singular_epsilon
    tau = A @ np.array([5.0, -3.0, 8.0, 0.2, 0.1, -0.3]) + 0.05
    est, _ = solve_wrench(J, tau[None], sigma, WrenchConfig(moment_test=0.0))
    np.testing.assert_allclose(est[0], np.linalg.solve(A, tau), atol=1e-9)


def test_moment_kept_only_where_significant(robot) -> None:
    """A pure force seen through a Jacobian whose moment rows are off (as a learned one's are)
    leaks into the 6-D force; with ``lever_arm`` 0 the moment test gives those samples the
    point-force solution. A moment well above its uncertainty (and above what a contact point
    within the default lever arm makes: 5 N m at ~26 N) is kept."""
    rng = np.random.default_rng(3)
    n = 200
    q = rng.uniform(-2.0, 2.0, (n, 6))
    q[:, 4] = rng.uniform(0.5, 2.0, n)  # away from the wrist singularity
    J = tool_jacobian(None, robot)[0](q)
    F = np.zeros((n, 6))
    F[:, :3] = rng.normal(0.0, 15.0, (n, 3))
    sigma = np.full(6, 0.3)
    tau = (np.swapaxes(J, -1, -2) @ F[..., None])[..., 0] + rng.normal(0.0, 0.3, (n, 6))
    J_model = J.copy()
    J_model[:, 3:] *= 1.0 + rng.normal(0.0, 0.1, (n, 3, 6))  # moment rows 10 % off
    six, _ = solve_wrench(J_model, tau, sigma, WrenchConfig(moment_test=0.0))
    tested, _ = solve_wrench(J_model, tau, sigma, WrenchConfig(lever_arm=0.0))
    rmse = lambda est: np.sqrt(np.mean((est[:, :3] - F[:, :3]) ** 2, 0))  # noqa: E731
    assert np.all(rmse(tested) < 0.7 * rmse(six)), (rmse(tested), rmse(six))
    assert np.mean(tested[:, 3:] == 0.0) > 0.8
    F[:, 3:] = rng.normal(0.0, 5.0, (n, 3))  # a real moment: 5 N m, sigma / lever ~ 0.3 N m
    tau = (np.swapaxes(J, -1, -2) @ F[..., None])[..., 0] + rng.normal(0.0, 0.3, (n, 6))
    est, _ = solve_wrench(J, tau, sigma, WrenchConfig(lever_arm=0.0))
    kept = np.all(est[:, 3:] != 0.0, axis=1)
    assert np.mean(kept) > 0.95
    six, _ = solve_wrench(J, tau, sigma, WrenchConfig(moment_test=0.0))
    np.testing.assert_allclose(est[kept], six[kept])
    for cfg in (WrenchConfig(lever_arm=0.0), WrenchConfig(lever_arm=0.05)):  # also with the contact-point prior
        est, _ = solve_wrench(J, tau, sigma, cfg)
        assert np.sqrt(np.mean((est[:, 3:] - F[:, 3:]) ** 2, 0)).max() < 1.0  # of 5 N m


def test_contact_point_moment_does_not_leak_into_the_force(robot) -> None:
    """Issue 18 (simulated case): pushes of 5-30 N at a point up to ~10 cm from tool0 carry a
    small moment r x F. With a trained model's spread (the base joints known ~7x worse than the
    wrist), the moment test cannot tell it from zero; the point force then makes the wrist joints
    explain it with force (|M| / ~0.1 m of error) and the 6-D solve lets the noise in. The
    contact-point prior (``lever_arm``) beats both, and its std is what the error is."""
    rng = np.random.default_rng(7)
    n = 2000
    centre = np.array([0.0, -1.6, 1.4, -1.4, -1.57, 0.0])
    q = centre + rng.uniform(-1, 1, (n, 6)) * np.array([1.5, 0.7, 0.9, 1.2, 1.0, 1.5])
    J = tool_jacobian(None, robot)[0](q)
    d = rng.normal(size=(n, 3))
    force = d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(5.0, 30.0, (n, 1))
    r = np.c_[rng.uniform(-0.08, 0.08, (n, 2)), rng.uniform(0.0, 0.1, (n, 1))]
    sigma = np.array([1.0, 1.0, 0.4, 0.15, 0.15, 0.15])  # N m, as a trained delan-mkf's
    tau = np.einsum("nji,nj->ni", J, np.c_[force, np.cross(r, force)]) + rng.normal(size=(n, 6)) * sigma
    rmse = lambda cfg: np.sqrt(np.mean((solve_wrench(J, tau, sigma, cfg)[0][:, :3] - force) ** 2, 0))  # noqa: E731
    prior = rmse(WrenchConfig(lever_arm=0.05))
    assert np.all(prior < 0.85 * rmse(WrenchConfig(lever_arm=0.0))), prior  # the switch of before
    assert np.all(prior < rmse(WrenchConfig(moment_test=0.0))), prior  # 6-D
    assert np.all(prior < rmse(WrenchConfig(mode="force"))), prior  # point force
    std = solve_wrench(J, tau, sigma, WrenchConfig(lever_arm=0.05))[1][:, :3]
    assert np.all(prior < 1.1 * np.sqrt(np.mean(std ** 2, 0))), (prior, std)  # honest std


def test_zero_wrench_removes_the_bias(robot) -> None:
    d = synthesize(robot, 2.0, n_contacts=1, force_n=20.0, contact_s=0.3, quiet_s=1.2, seed=30)
    # an unmodelled tool: a bias on the wrench
    truth = load_robot("ur10e").with_payload(0.8, np.array([0.0, 0.0, 0.05]))
    biased = d.current + truth.current(truth.gravity_batch(d.q) - robot.gravity_batch(d.q))
    core = EstimatorCore(NominalModel(robot), config(wrench_mode="force"))
    first = core.process_batch(d.stamps[:500], d.q[:500], d.qd[:500], biased[:500])
    assert np.abs(first.wrench[-50:, :3].mean(0)).max() > 3.0  # ~7.8 N of tool weight
    bias = core.wrench.zero()
    rest = core.process_batch(d.stamps[500:], d.q[500:], d.qd[500:], biased[500:])
    c = d.contacts[0]
    inside = (d.stamps[500:] > c.start_ns + 60_000_000) & (d.stamps[500:] < c.end_ns)
    err = rest.wrench[inside, :3] - d.wrench[500:][inside, :3]
    unzeroed = err + bias[:3]
    # the tool weight turns with the tool between zeroing and contact: most of it, not all, goes
    assert np.abs(err.mean(0)).max() < 1.5 < 3.0 < np.abs(unzeroed.mean(0)).max()


def test_uncertainty_comes_from_the_model_file_and_old_files_fall_back(robot) -> None:
    model = untrained("delan-mjf", robot)
    cfg = config()
    old = EstimatorCore(model, cfg)
    assert "threshold_static" in old.wrench_sigma_source
    np.testing.assert_allclose(old.wrench_sigma, np.array(cfg.threshold_static) / 3)
    model.meta = {"metrics": {"free_motion_torque_rmse": [2.0, 3.0, 1.5, 0.4, 0.3, 0.2]}}
    core = EstimatorCore(model, cfg)
    assert core.wrench_sigma_source.startswith("model file")
    q = np.array([[0.3, -1.2, 1.4, -1.0, 1.2, 0.5]])
    J = core.wrench.jacobian(q)
    six = WrenchConfig(moment_test=0.0)  # the 6-D solve's covariance
    _, std = solve_wrench(J, np.zeros((1, 6)), core.wrench_sigma, six)
    A = J[0].T  # no damping here: the covariance of the weighted least squares is (A^T W A)^-1
    cov = np.linalg.inv(A.T @ np.diag(1 / core.wrench_sigma ** 2) @ A)
    np.testing.assert_allclose(std[0], np.sqrt(np.diag(cov)), rtol=1e-9)
    _, std_old = solve_wrench(J, np.zeros((1, 6)), old.wrench_sigma, six)
    assert np.all(std[0] < std_old[0])


def test_lever_arm_is_a_checked_parameter(robot) -> None:
    """``wrench_lever_arm`` reaches the solve (0: the point force of before) and is range-checked."""
    assert EstimatorCore(NominalModel(robot), config()).wrench.config.lever_arm == 0.0  # params file
    assert EstimatorCore(NominalModel(robot), config(wrench_lever_arm=0.05)).wrench.config.lever_arm == 0.05
    with pytest.raises(ValueError, match="wrench_lever_arm"):
        config(wrench_lever_arm=-0.1)
