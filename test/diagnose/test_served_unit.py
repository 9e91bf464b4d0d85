"""Issue 20 point 10: the served unit of docs/own-arm.md (`delan rtde-serve --trajectory
excite.yaml --effect viscous_friction:b=0.9,1.2,0.6,0.25,0.25,0.2`: the realistic preset plus viscous
friction on all six joints, along a `delan excite` path) was diagnosed as viscous friction on the
base joints only beside asymmetric Coulomb everywhere. Viscous friction is on every joint; on the
wrists its term is 0.25-0.5 noise std RMS, under the size a new finding needs but clearly
significant once the effect is found on the big joints."""

from __future__ import annotations

import numpy as np

from delan_ros.data.datasets import dataset_from_recordings
from delan_ros.diagnose import diagnose
from delan_ros.diagnose.data import from_dataset
from delan_ros.excite.design import ExciteConfig, design
from delan_ros.robot import load_robot
from delan_ros.sim.effects import Effects
from delan_ros.sim.motor import preset
from delan_ros.sim.simulate import arm_recording

B = np.array([0.9, 1.2, 0.6, 0.25, 0.25, 0.2])


def test_viscous_friction_of_every_joint_is_found_beside_the_presets_friction():
    robot = load_robot("ur10e")
    excitation = design(robot, ExciteConfig(duration=120.0, seed=0)).excitation
    t, q, qd, qdd = excitation.sample(125.0)
    unit = preset("realistic", robot.params.gear_ratio)  # what StreamSource.from_trajectory serves
    effects = Effects.from_dict({**unit.effects, "viscous_friction": {"b": B}})
    rec = arm_recording(robot, t - t[0], q, qd, qdd, effects, unit.noise, np.random.default_rng(0))
    result = diagnose(robot, from_dataset(dataset_from_recordings([rec], robot="ur10e")))
    found = {f.effect: f for f in result.findings}
    assert "viscous_friction" in found, [(f.effect, f.joints) for f in result.findings]
    joints = found["viscous_friction"].joints
    # every joint where the term is at least half a noise std, and more of the wrists
    assert {0, 1, 2} <= set(joints) and len(joints) >= 4, joints
    np.testing.assert_allclose(found["viscous_friction"].parameters["b"][joints], B[joints], rtol=0.25)
    # the preset's power-flow dependent Coulomb friction is there on every joint
    assert found["asymmetric_coulomb"].joints == list(range(6))
