"""Joint names are the truth (issue 23 point 3): values are mapped by name on /joint_states and
/motor_currents alike, and a name order whose values were not reordered with the names is refused
or flagged: mid-stream by the jump it makes (in position, velocity or current), from the first
message on by the model (the currents fit other joints' predictions). Data: the nominal RNEA."""

from __future__ import annotations

import numpy as np
import pytest

from delan_ros.estimation.contacts import synthesize
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore
from delan_ros.estimation.guard import InputGuard
from delan_ros.estimation.sync import InputError, JointOrder, SyncedSample
from delan_ros.models.inference import NominalModel
from delan_ros.robot.model import load_robot


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur10e")


@pytest.fixture(scope="module")
def run(robot):
    return synthesize(robot, 4.0, seed=21, current_noise=0.1)


def test_a_swap_at_a_moment_two_positions_coincide_is_refused(robot, run) -> None:
    """shoulder_pan and wrist_3 both move around 0 rad: where their positions cross, swapping their
    names (values not) makes no position jump, but their velocities differ."""
    d = run
    gap = np.abs(d.q[:, 0] - d.q[:, 5])
    dv = np.abs(d.qd[:, 0] - d.qd[:, 5])
    k0 = int(np.flatnonzero((gap < 0.005) & (dv > 0.3))[0])
    names = list(robot.joint_names)
    swapped = [names[5]] + names[1:5] + [names[0]]  # the publisher's labels; values stay in place
    guard, order = InputGuard(robot.params), JointOrder(names)
    for k in range(k0):
        guard.check_joint_state(int(d.stamps[k]), names, order.take(names, d.q[k], "q"),
                                order.take(names, d.qd[k], "qd"))
    refused = 0
    for k in range(k0, k0 + 200):
        q, qd = order.take(swapped, d.q[k], "q"), order.take(swapped, d.qd[k], "qd")
        try:
            guard.check_joint_state(int(d.stamps[k]), swapped, q, qd)
        except InputError as error:
            refused += 1
            assert "permutation" in str(error) or "refused" in str(error)
    assert refused == 200  # the swapped order never becomes trusted
    k = k0 + 200  # the publisher's right order goes on
    guard.check_joint_state(int(d.stamps[k]), names, d.q[k], d.qd[k])


def test_motor_current_names_reordered_without_the_values_are_refused(robot, run) -> None:
    d = run
    names = list(robot.joint_names)
    reverse = names[::-1]
    guard, order = InputGuard(robot.params), JointOrder(names)
    for k in range(100):
        guard.check_current(order.take(names, d.current[k], "i"), names=names)
    with pytest.raises(InputError, match="permutation"):  # names reversed, values not
        guard.check_current(order.take(reverse, d.current[100], "i"), names=reverse)
    with pytest.raises(InputError, match="refused"):  # that order stays refused
        guard.check_current(order.take(reverse, d.current[101][::-1], "i"), names=reverse)
    guard.check_current(order.take(names, d.current[102], "i"), names=names)
    # another order whose values follow their names is accepted, and said once
    rotated = names[1:] + names[:1]
    guard.check_current(order.take(rotated, np.roll(d.current[103], -1), "i"), names=rotated)
    assert len(guard.changed_order) == 1 and "follow the names" in guard.changed_order[0]


def test_repeated_or_missing_names_are_refused(robot) -> None:
    names = list(robot.joint_names)
    order = JointOrder(names)
    with pytest.raises(InputError, match="repeat"):
        order.take(names + [names[2]], np.zeros(7), "q")
    with pytest.raises(InputError, match="lacks"):
        order.take(names[:5] + ["gripper_joint"], np.zeros(6), "q")


@pytest.mark.parametrize("perm", [None, [5, 4, 3, 2, 1, 0], [1, 0, 2, 3, 4, 5]])
def test_currents_mislabelled_from_the_first_message_are_flagged(robot, run, perm) -> None:
    """No jump to see: by name the currents fit other joints' predictions; the core says so
    (status warning), streaming and in a batch alike."""
    d = run
    current = d.current if perm is None else d.current[:, perm]
    warned: list[str] = []
    cfg = EstimatorConfig(collision_without_model=True)  # the nominal model is exact here
    core = EstimatorCore(NominalModel(robot), cfg, warn=warned.append)
    flags = []
    for k in range(600):
        out = core.process(SyncedSample(int(d.stamps[k]), d.q[k], d.qd[k], current[k],
                                        "motor_currents", None))
        flags.append(out is not None and out.collision)
    batch = EstimatorCore(NominalModel(robot), EstimatorConfig(), warn=lambda _: None)
    batch.process_batch(d.stamps, d.q, d.qd, current)
    for status in (core.status(), batch.status()):
        flagged = [w for w in status.warnings if "mislabelled" in w]
        assert bool(flagged) == (perm is not None), status.warnings
    if perm is not None:
        assert sum("mislabelled" in w for w in warned) == 1  # logged once, kept in the status
        assert f"{robot.joint_names[perm[1]]} -> {robot.joint_names[1]}" in core.status().warnings[0]
        # the residual of another joint's current is no collision: flagged until the check
        # decides (one window), then detection pauses
        assert any(flags[:250]) and not any(flags[260:]) and not core.detector.active
    else:
        assert not any(flags)
