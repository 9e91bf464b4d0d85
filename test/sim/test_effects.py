"""Effect catalogue: each effect changes the currents exactly as CONTRACT section 6 defines.

Expected values are computed here independently: Pinocchio called directly, loops per element, a
payload merged into the link parameters, the wrench mapped with the base-frame Jacobian.
"""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from delan_ros.robot import load_robot
from delan_ros.robot.model import RobotModel
from delan_ros.robot.params import params_from_dict
from delan_ros.sim.catalogue import CATALOGUE
from delan_ros.sim.effects import EFFECTS, Effects, apply_effects, parse_effect_spec

SPECS = {comp.name: comp.params for comp in CATALOGUE}

N = 40
RATE = 500.0


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_robot("ur10e")


@pytest.fixture(scope="module")
def states() -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(7)
    q = rng.uniform(-2, 2, (N, 6))
    qd = rng.uniform(-1.5, 1.5, (N, 6))
    qd[::7] = rng.uniform(-0.02, 0.02, (len(qd[::7]), 6))  # near-zero speeds: smoothing matters
    qdd = rng.uniform(-3, 3, (N, 6))
    wrench = rng.normal(scale=[10, 10, 10, 1, 1, 1], size=(N, 6))
    stamps = 1_000_000_000 + np.arange(N, dtype=np.int64) * 2_000_000
    return q, qd, qdd, wrench, stamps


def _rnea(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    model = robot.model
    data = model.createData()
    return np.stack([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(len(q))])


def test_catalogue_names_match_contract():
    assert EFFECTS == ("viscous_friction", "coulomb_friction", "asymmetric_coulomb", "stribeck",
                       "rotor_inertia", "payload", "drive_gain_error", "current_offset",
                       "external_wrench", "time_delay", "gravity_tilt", "friction_memory")
    assert set(SPECS) == set(EFFECTS)
    reported = {name: [s.name for s in SPECS[name]] for name in EFFECTS}
    assert reported["stribeck"] == ["c", "s", "v_s"]
    assert reported["gravity_tilt"] == ["angle_rad", "axis"]
    assert reported["external_wrench"] == []
    assert reported["friction_memory"] == ["c", "x0"]


def test_ideal_is_rnea_over_drive_gain_exactly(robot, states):
    q, qd, qdd, _, _ = states
    got = apply_effects(robot, q, qd, qdd, {})
    np.testing.assert_array_equal(got, _rnea(robot, q, qd, qdd) / robot.params.drive_gain)
    single = apply_effects(robot, q[3], qd[3], qdd[3], {})
    np.testing.assert_array_equal(single, got[3])


def test_friction_terms(robot, states):
    q, qd, qdd, _, _ = states
    gain = robot.params.drive_gain
    tau_rb = _rnea(robot, q, qd, qdd)
    b = np.array([0.5, 1.0, 0.8, 0.2, 0.2, 0.1])
    c = np.array([3.0, 4.0, 2.5, 1.0, 0.8, 0.6])
    s = c * 1.6
    t_dir, t_rev = c, 1.5 * c
    v_s = 0.07
    exp_visc = np.zeros((N, 6))
    exp_coul = np.zeros((N, 6))
    exp_asym = np.zeros((N, 6))
    exp_strb = np.zeros((N, 6))
    for k in range(N):
        for j in range(6):
            v = qd[k, j]
            sgn = np.tanh(v / 0.01)
            exp_visc[k, j] = b[j] * v
            exp_coul[k, j] = c[j] * sgn
            level = t_dir[j] if v * tau_rb[k, j] >= 0 else t_rev[j]
            exp_asym[k, j] = level * sgn
            exp_strb[k, j] = (c[j] + (s[j] - c[j]) * np.exp(-(v / v_s) ** 2)) * sgn
    cases = {
        "viscous_friction": ({"b": b}, exp_visc),
        "coulomb_friction": ({"c": c}, exp_coul),
        "asymmetric_coulomb": ({"t_dir": t_dir, "t_rev": t_rev}, exp_asym),
        "stribeck": ({"c": c, "s": s, "v_s": v_s}, exp_strb),
        "rotor_inertia": ({"inertia": b}, qdd * b),
    }
    for name, (params, extra) in cases.items():
        got = apply_effects(robot, q, qd, qdd, {name: params})
        np.testing.assert_allclose(got, (tau_rb + extra) / gain, rtol=1e-12, atol=1e-12, err_msg=name)
    # both power-flow branches actually occur
    assert np.any(qd * tau_rb >= 0) and np.any(qd * tau_rb < 0)


def _params_with_point_payload(robot: RobotModel, mass: float, com: np.ndarray):
    raw = copy.deepcopy(robot.params.raw)
    link = raw["links"][-1]
    m6, c6 = float(link["mass"]), np.asarray(link["com"], dtype=float)
    ixx, iyy, izz, ixy, ixz, iyz = link["inertia"]
    i6 = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    total = m6 + mass
    com_new = (m6 * c6 + mass * com) / total  # tool0 = DH frame 6: both in the same frame

    def shift(m: float, d: np.ndarray) -> np.ndarray:
        return m * (d @ d * np.eye(3) - np.outer(d, d))
    inertia = i6 + shift(m6, c6 - com_new) + shift(mass, com - com_new)
    link.update(mass=total, com=com_new.tolist(),
                inertia=[inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2],
                         inertia[1, 2]])
    return params_from_dict(raw)


def test_payload_equals_merged_link_parameters(robot, states):
    q, qd, qdd, _, _ = states
    mass, com = 1.4, np.array([0.01, -0.02, 0.06])
    heavy = RobotModel(_params_with_point_payload(robot, mass, com))
    got = apply_effects(robot, q, qd, qdd, {"payload": {"mass": mass, "com": com}})
    np.testing.assert_allclose(got, _rnea(heavy, q, qd, qdd) / robot.params.drive_gain,
                               rtol=1e-10, atol=1e-10)
    # the robot is left unchanged
    np.testing.assert_array_equal(apply_effects(robot, q, qd, qdd, {}),
                                  _rnea(robot, q, qd, qdd) / robot.params.drive_gain)


def test_payload_static_weight_through_point_jacobian(robot, states):
    q = states[0]
    mass, com = 2.0, np.array([0.0, 0.03, 0.08])
    zero = np.zeros_like(q)
    got = apply_effects(robot, q, zero, zero, {"payload": {"mass": mass, "com": com}})
    base = apply_effects(robot, q, zero, zero, {})
    model, data = robot.model, robot.model.createData()
    for k in range(N):
        pin.framesForwardKinematics(model, data, q[k])
        oMf = data.oMf[robot.tool0_id]
        jac = pin.computeFrameJacobian(model, data, q[k], robot.tool0_id,
                                       pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        r = oMf.rotation @ com
        skew = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        j_point = jac[:3] - skew @ jac[3:]
        extra = j_point.T @ np.array([0.0, 0.0, mass * 9.81])
        np.testing.assert_allclose((got[k] - base[k]) * robot.params.drive_gain, extra, atol=1e-9)


def test_asymmetric_coulomb_power_flow_uses_nominal_torque(robot, states):
    q, qd, qdd, _, _ = states
    t_dir, t_rev = np.full(6, 1.0), np.full(6, 3.0)
    payload = {"mass": 5.0, "com": [0.0, 0.0, 0.1]}
    nominal = _rnea(robot, q, qd, qdd)
    heavy = RobotModel(_params_with_point_payload(robot, 5.0, np.array([0.0, 0.0, 0.1])))
    tau_heavy = _rnea(heavy, q, qd, qdd)
    level = np.where(qd * nominal >= 0, t_dir, t_rev)
    expected = (tau_heavy + level * np.tanh(qd / 0.01)) / robot.params.drive_gain
    got = apply_effects(robot, q, qd, qdd, {"payload": payload,
                                            "asymmetric_coulomb": {"t_dir": t_dir, "t_rev": t_rev}})
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10)
    assert np.any((qd * nominal >= 0) != (qd * tau_heavy >= 0))  # the choice matters here


def test_drive_gain_offset_and_order(robot, states):
    q, qd, qdd, _, _ = states
    true_gain = robot.params.drive_gain * np.array([1.1, 0.9, 1.05, 1.0, 0.95, 1.2])
    offset = np.array([0.1, -0.2, 0.05, 0.0, 0.3, -0.1])
    b = np.full(6, 0.4)
    tau_rb = _rnea(robot, q, qd, qdd)
    got = apply_effects(robot, q, qd, qdd, {"drive_gain_error": {"gain": true_gain}})
    np.testing.assert_allclose(got, tau_rb / true_gain, rtol=1e-13)
    got = apply_effects(robot, q, qd, qdd, {"current_offset": {"offset": offset}})
    np.testing.assert_allclose(got, tau_rb / robot.params.drive_gain + offset, rtol=1e-13, atol=1e-14)
    got = apply_effects(robot, q, qd, qdd, {"current_offset": {"offset": offset},
                                            "drive_gain_error": {"gain": true_gain},
                                            "viscous_friction": {"b": b}})
    np.testing.assert_allclose(got, (tau_rb + b * qd) / true_gain + offset, rtol=1e-12, atol=1e-13)


def test_external_wrench_base_frame_jacobian(robot, states):
    q, qd, qdd, wrench, _ = states
    model, data = robot.model, robot.model.createData()
    expected = _rnea(robot, q, qd, qdd)
    for k in range(N):
        pin.framesForwardKinematics(model, data, q[k])
        rot = data.oMf[robot.tool0_id].rotation
        jac = pin.computeFrameJacobian(model, data, q[k], robot.tool0_id,
                                       pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        f_base = np.concatenate([rot @ wrench[k, :3], rot @ wrench[k, 3:]])
        expected[k] -= jac.T @ f_base
    got = apply_effects(robot, q, qd, qdd, {"external_wrench": {}}, wrench=wrench)
    np.testing.assert_allclose(got, expected / robot.params.drive_gain, rtol=1e-10, atol=1e-10)
    # the wrench is used only with the effect
    np.testing.assert_array_equal(apply_effects(robot, q, qd, qdd, {}, wrench=wrench),
                                  apply_effects(robot, q, qd, qdd, {}))
    with pytest.raises(ValueError, match="wrench"):
        apply_effects(robot, q, qd, qdd, {"external_wrench": {}})


def test_time_delay_lags_currents(robot, states):
    q, qd, qdd, _, stamps = states
    ideal = _rnea(robot, q, qd, qdd) / robot.params.drive_gain
    got = apply_effects(robot, q, qd, qdd, {"time_delay": {"delay_s": 3 / RATE}}, stamps=stamps)
    np.testing.assert_allclose(got[3:], ideal[:-3], rtol=1e-12)
    np.testing.assert_allclose(got[:3], np.repeat(ideal[:1], 3, axis=0), rtol=1e-12)
    got = apply_effects(robot, q, qd, qdd, {"time_delay": {"delay_s": 2.5 / RATE}}, stamps=stamps)
    for k in range(3, N):
        np.testing.assert_allclose(got[k], 0.5 * (ideal[k - 2] + ideal[k - 3]), rtol=1e-9)
    with pytest.raises(ValueError, match="stamps"):
        apply_effects(robot, q, qd, qdd, {"time_delay": {"delay_s": 0.01}})


def test_gravity_tilt(robot, states):
    q, qd, qdd, _, _ = states
    angle, axis = 0.03, np.array([1.0, 2.0, 0.0])
    rot = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
    tilted = load_robot("ur10e").with_gravity(rot @ np.array([0.0, 0.0, -9.81]))
    got = apply_effects(robot, q, qd, qdd, {"gravity_tilt": {"angle_rad": angle, "axis": axis}})
    np.testing.assert_allclose(got, _rnea(tilted, q, qd, qdd) / robot.params.drive_gain,
                               rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(robot.gravity_vector, [0.0, 0.0, -9.81])


def test_tilt_torque_is_the_tilted_models_gravity_change(robot, states):
    """The diagnosis' tilt torque (linear in gravity, three passes) against Pinocchio's gravity
    of the tilted model, and its derivative against a central difference of that."""
    from delan_ros.sim.catalogue.gravity_tilt import gravity_basis, tilt_torque

    q = states[0]

    def change(rotvec: np.ndarray) -> np.ndarray:
        rot = Rotation.from_rotvec(rotvec).as_matrix()
        tilted = load_robot("ur10e").with_gravity(rot @ np.array([0.0, 0.0, -9.81]))
        return np.array([pin.computeGeneralizedGravity(tilted.model, tilted.data, qk)
                         - pin.computeGeneralizedGravity(robot.model, robot.data, qk) for qk in q])

    axis = np.array([0.6, -0.8, 0.0])
    np.testing.assert_allclose(tilt_torque(robot, q, 0.2, axis), change(0.2 * axis),
                               rtol=1e-10, atol=1e-10)
    basis, g = gravity_basis(robot, q), np.array([0.0, 0.0, -9.81])
    for e in np.eye(3)[:2]:
        numeric = (change(1e-5 * e) - change(-1e-5 * e)) / 2e-5
        np.testing.assert_allclose(basis @ np.cross(e, g), numeric, rtol=1e-5, atol=1e-6)


def test_all_effects_together(robot, states):
    q, qd, qdd, wrench, stamps = states
    effects = {name: {s.name: (0.3 if s.kind != "vec3" else [0.0, 0.0, 1.0]) for s in SPECS[name]}
               for name in EFFECTS}
    current = apply_effects(robot, q, qd, qdd, effects, wrench=wrench, stamps=stamps)
    assert current.shape == (N, 6) and np.all(np.isfinite(current))
    np.testing.assert_array_equal(apply_effects(robot, q, qd, qdd, {}),
                                  _rnea(robot, q, qd, qdd) / robot.params.drive_gain)


@pytest.mark.parametrize("effects, message", [
    ({"friction": {}}, "unknown effect"),
    ({"viscous_friction": {}}, "missing parameter 'b'"),
    ({"viscous_friction": {"b": [1, 2]}}, "needs 6"),
    ({"viscous_friction": {"b": 1, "c": 2}}, "unknown parameter"),
    ({"stribeck": {"c": 1, "s": 2, "v_s": 0}}, "v_s"),
    ({"drive_gain_error": {"gain": [10, 10, 10, 10, 10, -1]}}, "gains"),
    ({"gravity_tilt": {"angle_rad": 0.1, "axis": [0, 0, 0]}}, "axis"),
    ({"current_offset": {"offset": [np.nan] * 6}}, "finite"),
    ({"payload": {"mass": 1.0, "inertia": [-0.01, 0.01, 0.01, 0, 0, 0]}}, "rigid body"),
])
def test_invalid_effects(effects, message):
    with pytest.raises(ValueError, match=message):
        Effects.from_dict(effects)


def test_parse_effect_spec():
    assert parse_effect_spec("viscous_friction:b=0.5,1,1,1,1,1") == (
        "viscous_friction", {"b": [0.5, 1.0, 1.0, 1.0, 1.0, 1.0]})
    name, params = parse_effect_spec("stribeck:c=1;s=2;v_s=0.05")
    assert name == "stribeck" and params == {"c": [1.0], "s": [2.0], "v_s": [0.05]}
    assert parse_effect_spec("external_wrench") == ("external_wrench", {})
    assert Effects.from_dict({"viscous_friction": {"b": 0.5}})["viscous_friction"]["b"].shape == (6,)
    with pytest.raises(ValueError):
        parse_effect_spec("viscous_friction:b=x")
    with pytest.raises(ValueError):
        parse_effect_spec("payload:mass")
