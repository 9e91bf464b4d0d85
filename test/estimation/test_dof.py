"""The estimator core takes its joint count from the robot (issue 21 point 4): a 4-joint chain (the
first four links of the UR10e, an own-arm parameter set) runs online and in batch, every joint-space
output sized by the robot, the 6-D tool wrench still 6-D."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from delan_ros.estimation.core import EstimatorConfig, EstimatorCore
from delan_ros.estimation.sync import SyncedSample
from delan_ros.models.inference import NominalModel
from delan_ros.robot.model import RobotModel
from delan_ros.robot.params import load_robot_params, params_from_dict

N_JOINTS = 4
UNIFORM = {"observer_gain": (100.0,), "threshold_static": (30.0,), "threshold_velocity": (10.0,),
           "threshold_acceleration": (40.0,), "collision_without_model": True}


def four_joint_arm() -> RobotModel:
    raw = copy.deepcopy(load_robot_params("ur10e").raw)
    raw["name"] = "arm4"
    raw["joint_names"] = list(load_robot_params("ur10e").joint_names)[:N_JOINTS]
    for key in ("gear_ratio", "drive_gain", "max_torque", "max_velocity", "position_limit"):
        if key in raw:
            raw[key] = raw[key][:N_JOINTS]
    raw["dh"] = {k: v[:N_JOINTS] for k, v in raw["dh"].items()}
    raw["links"] = raw["links"][:N_JOINTS]
    return RobotModel(params_from_dict(raw))


@pytest.mark.parametrize("step_ms", [2, 8])  # 8 ms: 125 Hz, the filter is redesigned mid-stream
def test_a_four_joint_chain_runs_online_and_in_batch(step_ms: int) -> None:
    robot = four_joint_arm()
    assert robot.dof == N_JOINTS
    n = 200
    t = np.arange(n)
    stamps = 10**18 + t * step_ms * 1_000_000
    q = np.array([0.1, -1.0, 1.0, -0.5]) + 0.2 * np.sin(0.02 * t)[:, None]
    qd = 0.2 * 0.02 / (step_ms * 1e-3) * np.cos(0.02 * t)[:, None] * np.ones(N_JOINTS)
    current = robot.current(np.array([robot.gravity(x) for x in q]))
    make = lambda: EstimatorCore(NominalModel(robot), EstimatorConfig(**UNIFORM), robot=robot)  # noqa: E731
    batch = make().process_batch(stamps, q, qd, current)
    for name in ("predicted_current", "external_torque", "residual", "qdd"):
        assert getattr(batch, name).shape == (n, N_JOINTS), name
        assert np.all(np.isfinite(getattr(batch, name))), name
    assert batch.wrench.shape == (n, 6)
    online = make()
    rows = [online.process(SyncedSample(int(s), q[k], qd[k], current[k], "motor_currents", None,
                                        k == 0)) for k, s in enumerate(stamps)]
    rows = [r for r in rows[1:] + [online.flush()] if r is not None]
    np.testing.assert_allclose([r.residual for r in rows], batch.residual, atol=1e-9)
    assert online.status().samples == n


def test_per_joint_settings_that_do_not_fit_the_joints_are_refused() -> None:
    robot = four_joint_arm()
    with pytest.raises(ValueError, match="threshold_static has 6 different values for the 4 joints"):
        EstimatorCore(NominalModel(robot), EstimatorConfig(**{**UNIFORM, "threshold_static":
                                                              (30.0, 30.0, 25.0, 8.0, 8.0, 8.0)}),
                      robot=robot)


def test_a_runtime_change_that_does_not_fit_the_joints_is_refused_before_it_applies() -> None:
    robot = four_joint_arm()
    core = EstimatorCore(NominalModel(robot), EstimatorConfig(**UNIFORM), robot=robot)
    answer = core.reconfigure({"threshold_static": [30.0, 30.0, 25.0, 8.0, 8.0, 8.0]}, apply=False)
    assert not answer.accepted and "for the 4 joints of arm4" in answer.reason
    assert core.reconfigure({"threshold_static": [12.0]}).accepted
    np.testing.assert_array_equal(core.detector.static, np.full(N_JOINTS, 12.0))
