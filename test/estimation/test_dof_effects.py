"""The effect catalogue takes its joint count from the robot (issue 21 point 4): on a 4-joint chain
(the first four links of the UR10e, as in ``test/estimation/test_dof.py``) per-joint effect
parameters are 4 values, currents and torques (N, 4); 6 values are refused with a clear error; the
diagnosis finds an effect on such a chain."""

from __future__ import annotations

import numpy as np
import pytest

from delan_ros.diagnose import diagnose
from delan_ros.diagnose.data import DiagnoseData
from delan_ros.diagnose.report import markdown_summary, report_dict
from delan_ros.models.overlay_model import OverlayModel
from delan_ros.sim.closed_loop import run_closed_loop
from delan_ros.sim.effects import Effects, apply_effects, motor_response
from delan_ros.sim.trajectories import random_fourier
from .test_dof import N_JOINTS, four_joint_arm

PER_JOINT = {"viscous_friction": {"b": [1.0, 2.0, 3.0, 4.0]},
             "stribeck": {"c": 1.0, "s": [2.0, 2.5, 3.0, 3.5], "v_s": 0.05},
             "asymmetric_coulomb": {"t_dir": 0.5, "t_rev": 0.2},
             "rotor_inertia": {"inertia": 0.1}, "current_offset": {"offset": [0.1, 0.0, -0.1, 0.2]},
             "drive_gain_error": {"gain": [8.0, 8.0, 6.0, 5.0]},
             "payload": {"mass": 2.0, "com": [0.0, 0.0, 0.05]}}


def test_per_joint_effects_on_a_four_joint_chain() -> None:
    robot = four_joint_arm()
    effects = Effects.from_dict(PER_JOINT, dof=robot.dof)
    assert effects.dof == N_JOINTS
    assert effects["viscous_friction"]["b"].shape == (N_JOINTS,)
    assert effects["rotor_inertia"]["inertia"].shape == (N_JOINTS,)  # one value for every joint
    assert effects["payload"]["inertia"].shape == (6,)  # an inertia: 6 numbers whatever the arm
    rng = np.random.default_rng(0)
    traj = random_fourier(robot.params, 2.0, rng)
    t = np.arange(0.0, 2.0, 0.002)
    q, qd, qdd = traj.evaluate(t)
    assert q.shape == (t.size, N_JOINTS)
    out = motor_response(robot, q, qd, qdd, PER_JOINT)  # a plain mapping: sized by the robot here
    assert out.current.shape == out.tau.shape == (t.size, N_JOINTS)
    bare = motor_response(robot, q, qd, qdd, Effects.none())
    viscous = motor_response(robot, q, qd, qdd, {"viscous_friction": {"b": [1.0, 2.0, 3.0, 4.0]}})
    np.testing.assert_allclose(viscous.tau - bare.tau, qd * [1.0, 2.0, 3.0, 4.0], atol=1e-9)
    overlay = OverlayModel(robot, effects).predict(q, qd, qdd)  # the same effects as a model
    np.testing.assert_allclose(overlay.current, out.current, atol=1e-9)
    plant = Effects.from_dict({"viscous_friction": {"b": [1.0, 2.0, 3.0, 4.0]},
                               "rotor_inertia": {"inertia": [0.5, 0.5, 0.2, 0.2]}}, dof=robot.dof)
    log = run_closed_loop(robot, traj, 0.05, plant_effects=plant)
    assert log.q.shape == (50, N_JOINTS) and np.all(np.isfinite(log.q))


def test_six_values_on_a_four_joint_chain_are_refused() -> None:
    robot = four_joint_arm()
    six = {"viscous_friction": {"b": [1.0] * 6}}
    with pytest.raises(ValueError, match=r"'b' needs 4 value\(s\) \(one per joint of a 4-joint robot\)"):
        Effects.from_dict(six, dof=robot.dof)
    q = np.zeros((3, N_JOINTS))
    with pytest.raises(ValueError, match="needs 4 value"):
        motor_response(robot, q, q, q, six)
    with pytest.raises(ValueError, match="built for 6 joints .*viscous_friction.b.* robot of 4 joints"):
        motor_response(robot, q, q, q, Effects.from_dict(six))  # validated for the UR arms
    assert motor_response(robot, q, q, q, Effects.none()).current.shape == (3, N_JOINTS)


def test_the_diagnosis_finds_an_effect_on_a_four_joint_chain() -> None:
    robot = four_joint_arm()
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 20.0, 0.01)
    true = {"viscous_friction": {"b": [0.0, 5.0, 0.0, 0.0]}}
    parts = []
    for k in range(2):
        q, qd, qdd = random_fourier(robot.params, 20.0, rng).evaluate(t)
        current = apply_effects(robot, q, qd, qdd, true) + rng.normal(0.0, 0.01, q.shape)
        parts.append((q, qd, qdd, current, np.full(t.size, k)))
    q, qd, qdd, current, trajectory = (np.concatenate([p[m] for p in parts]) for m in range(5))
    stamps = np.round(np.concatenate([t, t]) * 1e9).astype(np.int64)
    data = DiagnoseData(q=q, qd=qd, qdd=qdd, current=current, stamps=stamps, trajectory=trajectory,
                        rate_hz=100.0)
    result = diagnose(robot, data)
    assert [f.effect for f in result.findings] == ["viscous_friction"]
    found = result.findings[0]
    assert list(found.joints) == [1]
    assert np.shape(found.parameters["b"]) == (N_JOINTS,)
    assert abs(found.parameters["b"][1] - 5.0) < 0.1
    summary = markdown_summary(report_dict(result))
    assert "| | J0 | J1 | J2 | J3 | mean |" in summary
