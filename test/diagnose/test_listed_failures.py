"""The failures issue 13 lists, on data of the independent generator (indgen.py): each fails on the
diagnosis before the fix (negligible joints, a spurious effect beside true ones, combined effects
misattributed, tilt + payload in a wrong basin, implausible values reported with confidence)."""

from __future__ import annotations

import numpy as np
import pytest

from delan_ros.diagnose import diagnose
from delan_ros.robot import load_robot

from . import indgen, randomsuite


def per_joint(values: dict[int, float]) -> np.ndarray:
    out = np.zeros(6)
    for j, v in values.items():
        out[j] = v
    return out


@pytest.fixture(scope="module")
def ur10e():
    return load_robot("ur10e")


@pytest.mark.case(20023)
def test_negligible_joints_are_not_reported(diagnosed_case):
    # offset 0.15 A on joint 4 + a 7 deg tilt: the offset first took joints 0 and 1 (+-0.002 A)
    case, result, row = diagnosed_case
    found = {f.effect: f for f in result.findings}
    assert set(found) == {"current_offset", "gravity_tilt"}, list(found)
    assert found["current_offset"].joints == case.joints["current_offset"] == [4]
    assert row["right"], row


@pytest.mark.case(20010)
def test_pair_members_keep_their_own_joints(diagnosed_case):
    # viscous on joints 3, 4 and Coulomb on joint 3 found as a pair: Coulomb was reported on 3 and 4
    case, result, row = diagnosed_case
    found = {f.effect: f for f in result.findings}
    assert found["coulomb_friction"].joints == case.joints["coulomb_friction"] == [3]
    assert found["viscous_friction"].joints == case.joints["viscous_friction"] == [3, 4]
    assert row["right"], row


@pytest.mark.case(20030)
def test_no_spurious_gain_beside_true_effects(diagnosed_case):
    # gain error + Stribeck on 0, 3, 5 + 39 ms delay: a -11 % gain on joint 5 (where only friction
    # acts) or no gain at all came back (the case's gain moved from joint 0 to joint 1 when the ptp
    # family gained dwells: the joints with a large enough current changed)
    case, result, row = diagnosed_case
    found = {f.effect: f for f in result.findings}
    assert found["drive_gain_error"].joints == case.joints["drive_gain_error"] == [1]
    gain = found["drive_gain_error"].parameters["gain"]
    others = [0, 2, 3, 4, 5]
    np.testing.assert_allclose(gain[others], load_robot("ur10e").drive_gain[others])
    assert row["right"], row


def test_tilt_and_payload_land_in_the_right_basin(ur10e):
    # 7 deg tilt + 3.6 kg: came back as a 10 deg tilt, a lighter payload and a current offset
    tilt = {"angle_rad": np.deg2rad(7.0), "axis": [0.6, 0.8, 0.0]}
    payload = {"mass": 3.6, "com": [0.01, -0.02, 0.05]}
    rec = indgen.record("ur10e", {"gravity_tilt": tilt, "payload": payload}, 13, rate=125.0)
    result = diagnose(ur10e, rec.data)
    found = {f.effect: f for f in result.findings}
    assert set(found) == {"gravity_tilt", "payload"}, [(f.effect, f.parameters) for f in result.findings]
    assert abs(found["payload"].parameters["mass"] - 3.6) < 0.1 * 3.6
    assert abs(found["gravity_tilt"].parameters["angle_rad"] - tilt["angle_rad"]) < 0.1 * tilt["angle_rad"]


def test_stribeck_and_offset_on_one_joint(ur10e):
    # Stribeck + offset on the same gravity-loaded joint: an asymmetric Coulomb stood in for the
    # offset (on this joint the power flow follows gravity, so t_dir = -t_rev mimics an offset)
    effects = {"stribeck": {"c": per_joint({1: 3.0}), "s": per_joint({1: 7.0}), "v_s": 0.1},
               "current_offset": {"offset": per_joint({1: 0.15, 2: -0.1})}}
    rec = indgen.record("ur10e", effects, 21, rate=125.0)
    result = diagnose(ur10e, rec.data)
    found = {f.effect: f for f in result.findings}
    assert set(found) == {"stribeck", "current_offset"}, [(f.effect, f.joints, f.parameters)
                                                          for f in result.findings]
    assert found["current_offset"].joints == [1, 2]
    np.testing.assert_allclose(found["current_offset"].parameters["offset"][[1, 2]], [0.15, -0.1],
                               rtol=0.25)
    np.testing.assert_allclose(found["stribeck"].parameters["s"][1], 7.0, rtol=0.25)


def test_viscous_and_offset_are_both_found(ur10e):
    # viscous (2.4, 5.2 on joints 0, 2) + 0.14 A offset on joint 0 (the example)
    effects = {"viscous_friction": {"b": per_joint({0: 2.4, 2: 5.2})},
               "current_offset": {"offset": per_joint({0: 0.14})}}
    rec = indgen.record("ur10e", effects, 22, rate=125.0, family="ptp", coloured=True)
    result = diagnose(ur10e, rec.data)
    found = {f.effect: f for f in result.findings}
    assert set(found) == {"viscous_friction", "current_offset"}, [(f.effect, f.joints, f.parameters)
                                                                  for f in result.findings]
    assert found["viscous_friction"].joints == [0, 2] and found["current_offset"].joints == [0]
    np.testing.assert_allclose(found["viscous_friction"].parameters["b"][[0, 2]], [2.4, 5.2], rtol=0.25)


def test_permuted_joints_are_a_data_problem_not_a_confident_effect(ur10e):
    # joint names permuted against the values: a 5x drive gain was reported with confidence 1.00.
    # 30 s runs (the default is 60 s): the 5x gain still comes first and is refused, the swap is
    # found 3197x better (3795x at 60 s; joint_order.FACTOR is 3), in 3 s of CPU instead of 20
    rec = indgen.record("ur10e", {}, 16, rate=125.0, duration=30.0)
    data = rec.data
    data.current = data.current[:, [1, 0, 2, 3, 4, 5]].copy()
    result = diagnose(ur10e, data)
    problems = getattr(result, "data_problems", [])
    assert problems, [(f.effect, f.parameters, f.confidence) for f in result.findings]
    assert any("joint order" in cause for cause in problems[0]["likely_causes"]), problems
    for f in result.findings:  # nothing implausible, and nothing confident, is reported
        assert f.confidence <= 0.5, (f.effect, f.parameters, f.confidence)
        if f.effect == "drive_gain_error":
            ratio = np.asarray(f.parameters["gain"]) / ur10e.drive_gain
            assert np.all(np.abs(ratio - 1) <= 0.3), ratio


# -- combined effects the randomized benchmark missed before the fixes of docs/diagnose.md ----------
@pytest.mark.parametrize("seed,why", [
    # rotor inertia on joints 1, 3 beside Stribeck on 1, 2, 5 and a payload (UR5, 125 Hz): joint 1
    # was left out, because the rotor term was accepted while Stribeck still hid it there
    (20113, "a joint missed before a later effect was found is taken back"),
    # Coulomb + drive gain + payload: a 0.06 % gain change on joint 2 (0.1 noise std) was reported
    (20097, "a joint term below half a noise std is not reported"),
    # Stribeck (v_s 0.18 rad/s) + viscous (UR5, 500 Hz): the v_s grid's best node lay in another
    # basin, and Coulomb + viscous was reported instead
    (40001, "the Stribeck velocity search keeps the second basin"),
    # a 60 ms delay acting on the shoulder of a UR5 (Fourier, 125 Hz): its mirror image was
    # judged on the loss of all joints, so the delay did not beat it and viscous friction stood in
    (70018, "a delay beats its mirror image on the joints it acts on"),
])
def test_combined_effects_found_exactly(seed, why, diagnosed_case):
    case, result, row = diagnosed_case
    assert row["right"], (why, case.params, [(f.effect, f.joints, f.parameters) for f in result.findings])


@pytest.mark.case(20090)
def test_implausible_fit_before_the_right_effect_is_not_a_data_problem(diagnosed_case):
    # Stribeck on joints 2, 3 + viscous on 0, 2 (500 Hz): viscous + Coulomb came first with a
    # negative b on joints 2, 3 (it stood in for the Stribeck hump); the whole effect was excluded,
    # two false data problems were raised and only Coulomb was reported
    case, result, row = diagnosed_case
    assert not result.data_problems, result.data_problems
    assert row["right"], [(f.effect, f.joints, f.parameters) for f in result.findings]


def test_excluded_joint_comes_back_where_its_fit_is_plausible():
    # the same data with viscous friction excluded on joints 2 and 3 (as after an implausible
    # fit there): it is readmitted on joint 2, where it acts (b = 3.25), and not on joint 3
    from delan_ros.diagnose.data import block_split
    from delan_ros.diagnose.moves import select
    from delan_ros.diagnose.selection import DiagnoseConfig, Selector
    from delan_ros.diagnose.terms import Context

    case = randomsuite.make_case(20090)
    rec = randomsuite.record(case)
    ctx = Context(load_robot(case.robot), rec.data, None)
    excluded = np.array([False, False, True, True, False, False])
    order = select(Selector(ctx, block_split(rec.data), DiagnoseConfig(),
                            {"viscous_friction": excluded}))
    joints = {entry.effect: np.flatnonzero(entry.joints).tolist() for entry in order}
    assert joints.get("viscous_friction") == case.joints["viscous_friction"] == [0, 2], joints
    assert joints.get("stribeck") == case.joints["stribeck"] == [2, 3], joints


@pytest.mark.case(40113)
def test_look_alike_judged_on_its_own_joint(diagnosed_case):
    # asymmetric Coulomb on joint 2 beside a 60 ms delay and viscous friction (500 Hz): Coulomb +
    # an offset (confidence 0.00) stood in for it, because the asymmetry's gain was measured
    # against the loss of all joints
    case, result, row = diagnosed_case
    assert row["right"], [(f.effect, f.joints, f.parameters, f.confidence) for f in result.findings]
    assert all(f.confidence >= 0.5 for f in result.findings)


# -- joint swaps (issue 23 point 6) ------------------------------------------------------------------
@pytest.mark.parametrize("joints,what", [((3, 4), "joints"), ((4, 5), "currents"), ((0, 3), "currents")])
def test_swapped_joints_or_currents_are_a_data_problem(ur10e, joints, what):
    # joints 3 <-> 4 swapped in every column gave confident findings (viscous b = 9.6 on J4,
    # confidence 1.00) and no data problem; currents 4 <-> 5 or 0 <-> 3 swapped no data problem
    effects = {"viscous_friction": {"b": per_joint({0: 3.0, 1: 3.0, 2: 2.0, 3: 1.0, 4: 1.0, 5: 1.0})},
               "coulomb_friction": {"c": per_joint({0: 5.0, 1: 5.0, 2: 3.0, 3: 1.0, 4: 1.0, 5: 1.0})}}
    rec = indgen.record("ur10e", effects, 3, rate=100.0, duration=30.0, family="ptp")
    data = rec.data
    perm = np.arange(6)
    perm[list(joints)] = joints[::-1]
    data.current = data.current[:, perm].copy()
    if what == "joints":
        data.q, data.qd, data.qdd = data.q[:, perm].copy(), data.qd[:, perm].copy(), data.qdd[:, perm].copy()
    result = diagnose(ur10e, data)
    problems = result.data_problems
    assert problems and problems[0]["effect"] == "joint_order", problems
    assert problems[0]["joints"] == sorted(joints) and problems[0]["parameters"]["swapped"] == what
    assert any(f"joints {min(joints)} and {max(joints)} look swapped" in cause
               for cause in problems[0]["likely_causes"]), problems[0]["likely_causes"]
    assert all(f.confidence <= 0.5 for f in result.findings), [(f.effect, f.confidence)
                                                               for f in result.findings]


def test_recorded_order_is_no_data_problem(ur10e):
    # the same data unswapped: no joint-order problem, the friction found
    effects = {"coulomb_friction": {"c": per_joint({0: 5.0, 3: 1.0})}}
    rec = indgen.record("ur10e", effects, 3, rate=100.0, duration=30.0, family="fourier")
    result = diagnose(ur10e, rec.data)
    assert not result.data_problems, result.data_problems
    assert [f.effect for f in result.findings] == ["coulomb_friction"]


def test_regrow_on_a_base_payload_takes_a_lighter_payload_change():
    # `delan diagnose --extends` with a 2 kg payload in the overlay and 1.7 kg on the arm: an excluded
    # joint coming back was judged on the merge of base and fitted changes with every change's domain
    # checked, and the -0.3 kg payload *change* raised "mass must be >= 0" (the whole command failed)
    from delan_ros.diagnose.data import block_split
    from delan_ros.diagnose.moves import regrow
    from delan_ros.diagnose.results import Accepted
    from delan_ros.diagnose.selection import DiagnoseConfig, Selector
    from delan_ros.diagnose.terms import Context

    from .simdata import simulate

    robot = load_robot("ur10e")
    true = {"payload": {"mass": 1.7, "com": [0.0, 0.0, 0.05]},
            "viscous_friction": {"b": [4.0, 5.0, 0.0, 0.0, 0.0, 0.0]}}
    data = simulate(robot, true, 3, n_traj=1, duration=20.0)
    ctx = Context(robot, data, {"payload": {"mass": 2.0, "com": [0.0, 0.0, 0.05]}})
    excluded = np.array([False, True, False, False, False, False])  # as after an implausible fit
    selector = Selector(ctx, block_split(data), DiagnoseConfig(), {"viscous_friction": excluded})
    order = [Accepted("viscous_friction", np.array([True] + [False] * 5), 1.0, [], 10.0),
             Accepted("payload", np.ones(6, dtype=bool), 1.0, [], 10.0)]
    order, changed = regrow(selector, order)
    joints = {entry.effect: np.flatnonzero(entry.joints).tolist() for entry in order}
    assert changed and joints["viscous_friction"] == [0, 1], joints  # b = 5 on joint 1: plausible
