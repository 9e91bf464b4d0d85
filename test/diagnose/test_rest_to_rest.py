"""Rest-to-rest motion with dwells (issue 19 point 2): `delan simulate --trajectory ptp` holds
between moves, and the delay search does not take the friction edges at starts and stops, or the
averaging of noisy columns between samples, for a delay."""

from __future__ import annotations

import numpy as np

from delan_ros.data.datasets import dataset_from_recordings
from delan_ros.diagnose import diagnose
from delan_ros.diagnose.data import from_dataset
from delan_ros.robot import load_robot, load_robot_params
from delan_ros.sim.effects import Effects
from delan_ros.sim.motor import preset
from delan_ros.sim.simulate import arm_recording
from delan_ros.sim.trajectories import random_trajectory, sample_times

from . import indgen


def _runs(mask: np.ndarray) -> list[int]:
    """Lengths of the runs of True in a boolean sequence."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return (np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).tolist()


def test_ptp_has_dwells_and_joints_holding_while_others_move():
    params = load_robot_params("ur10e")
    rate = 100.0
    t = sample_times(60.0, rate)
    q, qd, _ = random_trajectory("ptp", params, 60.0, np.random.default_rng(3)).evaluate(t)
    still = np.all(np.abs(qd) < 1e-9, axis=1)
    dwells = [n / rate for n in _runs(still)][1:-1]  # the start and the end are cut
    assert len(dwells) >= 8, dwells
    assert min(dwells) >= 0.29 and max(dwells) <= 2.01, dwells
    # some joints hold while others move
    moving = np.abs(qd) > 1e-9
    assert np.any(moving.any(axis=1) & ~moving.all(axis=1))
    assert np.all(np.abs(qd) <= 0.5 * params.max_velocity + 1e-9)
    assert np.all(np.abs(q) <= 0.5 * params.position_limit + 1e-9)


def _realistic_ptp(effects: dict, seed: int, rate: float = 125.0) -> tuple:
    """Two 40 s rest-to-rest runs (indgen's moves with dwells) through the simulator's currents
    with the realistic preset (friction, rotor inertia, offsets) and its sensor noise (current,
    position and velocity), accelerations from the data layer."""
    robot = load_robot("ur10e")
    arm = preset("realistic", robot.params.gear_ratio)
    rng = np.random.default_rng(seed)
    t = np.arange(int(40.0 * rate)) / rate
    recs = []
    for k in range(2):
        q, qd, qdd = indgen.point_to_point(rng, 40.0)(t)
        recs.append(arm_recording(robot, t, q, qd, qdd, Effects.from_dict({**arm.effects, **effects}),
                                  arm.noise, rng))
    return robot, from_dataset(dataset_from_recordings(recs, robot="ur10e"))


def test_no_spurious_delay_on_plain_friction_ptp():
    # realistic preset + Coulomb on rest-to-rest motion: a 20 ms time_delay came back beside the
    # friction (the shift by a fractional sample averages the noisy Coulomb column at standstill)
    robot, data = _realistic_ptp({"coulomb_friction": {"c": [6, 5, 3, 1.5, 1.2, 1.0]}}, 2)
    result = diagnose(robot, data)
    found = {f.effect for f in result.findings}
    assert "time_delay" not in found, [(f.effect, f.parameters) for f in result.findings]
    assert found & {"coulomb_friction", "asymmetric_coulomb"}


def test_no_spurious_delay_beside_stribeck_and_offset_at_500_hz():
    # one of the two misses of issue 19's held-out cases: Stribeck + offset at 500 Hz with noisy
    # velocities got a 1 ms time_delay (half a sample: the interpolation averages the noisy
    # Stribeck columns) beside the right findings
    robot = load_robot("ur10e")
    c, s, o = np.zeros(6), np.zeros(6), np.zeros(6)
    c[[1, 3]], s[[1, 3]], o[[1, 2]] = [3.0, 1.5], [7.0, 3.0], [0.15, -0.1]
    effects = Effects.from_dict({"stribeck": {"c": c, "s": s, "v_s": 0.1},
                                "current_offset": {"offset": o}})
    noise = preset("realistic", robot.params.gear_ratio).noise
    rng, rate = np.random.default_rng(2), 500.0
    t = np.arange(int(20.0 * rate)) / rate
    recs = []
    for _ in range(2):
        q, qd, qdd = indgen.fourier(rng, 15.0)(t)
        recs.append(arm_recording(robot, t, q, qd, qdd, effects, noise, rng))
    result = diagnose(robot, from_dataset(dataset_from_recordings(recs, robot="ur10e")))
    found = {f.effect: f for f in result.findings}
    assert set(found) == {"stribeck", "current_offset"}, [(f.effect, f.parameters)
                                                          for f in result.findings]
    assert found["stribeck"].joints == [1, 3] and found["current_offset"].joints == [1, 2]
