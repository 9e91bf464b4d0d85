"""Algorithms make new robot models and never change the caller's (Pinocchio model / data split)."""

from __future__ import annotations

import subprocess
import sys
import threading

import numpy as np

from delan_ros.robot.model import load_robot
from delan_ros.sim import effects as fx
from delan_ros.sim.catalogue.gravity_tilt import tilted_gravity
from delan_ros.sim.closed_loop import run_closed_loop
from delan_ros.sim.trajectories import Fourier


def _state(robot) -> tuple[np.ndarray, ...]:
    m = robot.model
    return (np.array([np.r_[i.mass, i.lever, i.inertia.reshape(-1)] for i in m.inertias]),
            np.array(m.gravity.linear), np.array(m.armature))


def test_modified_model_leaves_the_robot_alone() -> None:
    robot = load_robot("ur10e")
    before = _state(robot)
    effects = fx.Effects.from_dict({"payload": {"mass": 2.0, "com": [0.0, 0.0, 0.1]},
                                   "gravity_tilt": {"angle_rad": 0.05, "axis": [1.0, 0.0, 0.0]}})
    changed = fx.modified_model(robot, effects)
    assert changed is not robot and changed.model is not robot.model
    assert all(np.array_equal(a, b) for a, b in zip(_state(robot), before))
    expected = robot.with_payload(2.0, [0.0, 0.0, 0.1]).with_gravity(
        tilted_gravity(robot.gravity_vector, 0.05, np.array([1.0, 0.0, 0.0])))
    q = np.random.default_rng(0).normal(size=(5, 6))
    np.testing.assert_allclose(changed.gravity_batch(q), expected.gravity_batch(q), atol=1e-12)
    assert np.abs(changed.gravity_batch(q) - robot.gravity_batch(q)).max() > 1.0


def test_the_closed_loop_never_writes_the_plants_armature() -> None:
    plant = load_robot("ur5")
    traj = Fourier(q_center=np.array([0.0, -1.5, 1.2, -1.2, 0.0, 0.0]), a=np.full((2, 6), 0.05),
                   b=np.zeros((2, 6)), base_hz=0.5)
    effects = {"rotor_inertia": {"inertia": [0.05] * 6}}
    seen: list[float] = []
    done = threading.Event()

    def run() -> None:
        try:
            run_closed_loop(plant, traj, 0.3, plant_effects=effects)
        finally:
            done.set()

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)  # let this thread look often while the loop runs
    try:
        worker = threading.Thread(target=run)
        worker.start()
        while not done.is_set():  # another user of the same model while the loop runs
            seen.append(float(np.abs(plant.model.armature).max()))
            done.wait(0.0005)
        worker.join()
    finally:
        sys.setswitchinterval(interval)
    assert len(seen) > 10 and max(seen) == 0.0


def test_loading_a_model_does_not_tune_the_process_heap() -> None:
    code = ("from delan_ros.models import fast; from delan_ros.models.inference import load_model; "
            "from delan_ros.resources import resource_dir; "
            "m = load_model(resource_dir('trained_models') / 'ur10e_delan_motor.pt'); "
            "assert m.fast is not None; print(fast._MALLOC_TUNED)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
