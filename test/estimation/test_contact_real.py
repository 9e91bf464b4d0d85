"""Contact sensing on real UR10e data (bundled model with its calibrated residual spread,
params/estimator.yaml): pushes added to a held-out static pose, the end of a real run, the wrench
through a singular stretch. Skipped without ../shared. The full benchmark: bench/bench_contact_real.py."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from delan_ros.data.importers import import_csv
from delan_ros.estimation.contact_test import ContactTest, spread_of
from delan_ros.estimation.contacts import add_push, push_profile, push_schedule
from delan_ros.estimation.uncertainty import FEATURES, SpreadModel
from delan_ros.data.bagreader import read_bag
from delan_ros.estimation.core import (
    EstimatorConfig,
    EstimatorCore,
    load_estimator_params,
    make_model,
)
from delan_ros.resources import resource_dir


@pytest.fixture(scope="module")
def bundled():
    return make_model(str(resource_dir("trained_models") / "ur10e_delan_motor.pt"), "ur10e")


def _core(model) -> EstimatorCore:
    return EstimatorCore(model, EstimatorConfig.from_params(load_estimator_params()))


def _recorded_test(bundled, spread: SpreadModel, rec) -> ContactTest:
    """The core over a contact-free run with a recording force test (features, deviations, sigma)."""
    test = ContactTest(spread, 0.1, "force", record=True)
    bundled.reset_state()
    core = _core(bundled)
    test.use_jacobian(core.wrench.jacobian)
    core.contact, core.detector = test, test.detector
    core.process_batch(rec.stamps, rec.q, rec.qd, rec.current)
    return test


def test_bundled_model_carries_a_calibrated_spread(bundled) -> None:
    assert bundled.meta.get("residual_spread"), "run `delan calibrate` on the bundled model"
    assert _core(bundled).contact is not None


TEST_SAME = ("identification_data/ur-20_02_19_14harm50sec", "identification_data/ur-20_02_19_15harm50sec")


def _moving_pushes_found(bundled, ur10e_real, seeds: tuple[int, ...], force: float,
                         runs: tuple[str, ...] = TEST_SAME) -> tuple[int, int]:
    """(found, observable) pushes of ``force`` [N] on held-out runs (default: the two test_same
    runs, moving throughout; push_schedule per seed): observable when some joint is loaded
    >= 5 N m while the arm moves, found when flagged within the push (+ 0.3 s); asserts that no
    event starts outside a push."""
    found, observable = 0, 0
    for seed in seeds:
        for run in runs:
            rec, _ = import_csv(ur10e_real / f"{run}.csv", "ur10e")
            t = (rec.stamps - rec.stamps[0]) * 1e-9
            pushes = push_schedule(t, np.random.default_rng(seed), force)
            current, _, tau = add_push(bundled.robot_model, rec.q, rec.current,
                                       push_profile(t, pushes)[0])
            bundled.reset_state()
            out = _core(bundled).process_batch(rec.stamps, rec.q, rec.qd, current)
            for p in pushes:
                inside = (t >= p["start"]) & (t <= p["start"] + p["duration"])
                if np.abs(tau[inside]).max() >= 5.0 and np.abs(rec.qd[inside]).max() >= 0.01:
                    observable += 1
                    window = (t >= p["start"]) & (t <= p["start"] + p["duration"] + 0.3)
                    found += bool(out.collision[window].any())
            for e in out.events:
                start = (e.start_ns - rec.stamps[0]) * 1e-9
                assert any(p["start"] <= start <= p["start"] + p["duration"] + 0.3
                           for p in pushes), start
    return found, observable


@pytest.mark.parametrize("pose", ["p1", "p5"])
def test_20n_push_at_rest_on_a_real_static_pose_is_detected(bundled, ur10e_real, pose) -> None:
    """Held-out static poses (10 s at rest): a 20 N downward push (raised cosine, 0.6 s from 4 s)
    at tool0 is flagged within the push (+ 0.3 s), nothing else is (main: the static thresholds
    of 30 N m missed it)."""
    rec, _ = import_csv(ur10e_real / "validation_data" / f"ur-20_01_17-{pose}.csv", "ur10e")
    t = (rec.stamps - rec.stamps[0]) * 1e-9
    push = {"start": 4.0, "duration": 0.6, "force": np.array([0.0, 0.0, -20.0])}
    force, _ = push_profile(t, [push])
    current, _, tau = add_push(bundled.robot_model, rec.q, rec.current, force)
    assert np.abs(tau).max() >= 5.0  # observable
    out = _core(bundled).process_batch(rec.stamps, rec.q, rec.qd, current)
    starts = [(e.start_ns - rec.stamps[0]) * 1e-9 for e in out.events]
    assert len(starts) == 1 and 4.0 <= starts[0] <= 4.9, starts


def test_20n_pushes_on_a_moving_real_arm_are_detected(bundled, ur10e_real) -> None:
    """The two held-out test_same runs (56 s each, moving throughout) with seeded 20 N pushes
    (bench/bench_contact_real.py's schedule, seed 0): at least half of the observable pushes are
    flagged within the push (+ 0.3 s), and no event starts outside a push (main, per-joint
    thresholds: 1 of 21)."""
    found, observable = _moving_pushes_found(bundled, ur10e_real, (0,), 20.0)
    assert observable >= 15
    assert found >= 0.5 * observable, (found, observable)


def test_no_event_at_the_end_of_a_real_run(bundled, ur10e_real) -> None:
    """The last 12 s of the held-out test_same run ur-20_02_19_14harm50sec: the excitation program
    stops at ~52.2 s (velocities snap to 0, a glitch sample, the currents settle): no event (main
    raised one there)."""
    rec, _ = import_csv(ur10e_real / "identification_data" / "ur-20_02_19_14harm50sec.csv", "ur10e")
    t = (rec.stamps - rec.stamps[0]) * 1e-9
    k = t >= t[-1] - 12.0
    out = _core(bundled).process_batch(rec.stamps[k], rec.q[k], rec.qd[k], rec.current[k])
    assert out.events == []
    assert np.abs(rec.qd[k][-100:]).max() < 1e-2  # the run does end at rest


@pytest.mark.parametrize("gate", [True, False])
def test_wrench_stays_bounded_through_an_ill_conditioned_stretch(bundled, ur10e_real, gate) -> None:
    """Joint-wise run of joint 4, 20-30 s (no contact; J_v^T near singular: main published up to
    950 N there): the force stays bounded and the poorly observable direction is reported with a
    large std; with the shipped ``wrench_gate`` the wrench is 0 while no contact is detected."""
    rec, _ = import_csv(ur10e_real / "jointwise_motion" / "ur-20_01_22-joint_4.csv", "ur10e")
    t = (rec.stamps - rec.stamps[0]) * 1e-9
    k = (t >= 20.0) & (t <= 30.0)
    J = np.stack([bundled.robot_model.jacobian(q) for q in rec.q[k]])  # base axes
    smin = np.linalg.svd(J[:, :3, :], compute_uv=False)[:, -1]
    assert smin.min() < 0.1  # an ill-conditioned stretch
    config = EstimatorConfig.from_params({**load_estimator_params(), "wrench_gate": gate})
    out = EstimatorCore(bundled, config).process_batch(rec.stamps[k], rec.q[k], rec.qd[k],
                                                       rec.current[k])
    force = np.linalg.norm(out.wrench[:, :3], axis=1)
    assert force.max() < 100.0, force.max()
    assert np.max(out.wrench_std[:, :3]) >= 20.0  # the unobservable direction says so
    if gate:
        assert out.events == [] and force.max() == 0.0


@pytest.mark.parametrize("statistic", ["force", "joint", "chi2"])
def test_contact_test_per_sample_equals_vectorised(bundled, statistic) -> None:
    """The bundled real bag (moving, then a stop and rest) with an 81 N push, through the
    calibrated contact test: one sample at a time (the node) and in chunks (replay's vectorised
    path) give the same flags, deviations, sigma and events."""
    rec = read_bag(resource_dir("bags") / "ur10e_identification_slice.mcap", robot="ur10e",
                   extras=False, kinematics=False)
    t = (rec.stamps - rec.stamps[0]) * 1e-9
    push = {"start": 2.0, "duration": 0.6, "force": np.array([50.0, -40.0, -50.0])}
    current, _, _ = add_push(bundled.robot_model, rec.q, rec.current, push_profile(t, [push])[0])
    config = EstimatorConfig.from_params({**load_estimator_params(), "contact_statistic": statistic})
    bundled.reset_state()
    core = EstimatorCore(bundled, config)
    out = core.process_batch(rec.stamps, rec.q, rec.qd, current)
    H = bundled.robot_model.mass_matrix_batch(rec.q)
    dt = np.diff(t, prepend=t[0] - 0.002)
    a_next = np.vstack([np.diff(rec.qd, axis=0) / dt[1:, None], np.zeros((1, 6))])
    stamps = rec.stamps.tolist()

    def fresh():
        test = ContactTest(spread_of(bundled), config.false_alarms_per_hour, statistic)
        test.use_jacobian(core.wrench.jacobian)
        return test

    one = fresh()
    rows = [one.step(out.residual[k], rec.qd[k], out.qdd[k], H[k], dt[k], stamps[k], True,
                     a_next[k], q=rec.q[k]) for k in range(len(stamps))]
    chunked = fresh()
    parts = [chunked.run(out.residual[a:b], rec.q[a:b], rec.qd[a:b], out.qdd[a:b], H[a:b], dt[a:b],
                         rec.stamps[a:b], True, a_next[a:b])
             for a, b in zip(range(0, len(stamps), 700), range(700, len(stamps) + 700, 700))]
    assert one.detector.events, "the push makes an event"
    np.testing.assert_array_equal([r[0] for r in rows], np.concatenate([p[0] for p in parts]))
    for i in (1, 2):
        np.testing.assert_allclose(np.array([r[i] for r in rows]),
                                   np.concatenate([p[i] for p in parts]), rtol=0, atol=1e-9)
    assert [(e.start_ns, e.end_ns, e.peak_joint, e.joints) for e in one.detector.events] == \
        [(e.start_ns, e.end_ns, e.peak_joint, e.joints) for e in chunked.detector.events]


@pytest.mark.parametrize("statistic", ["shipped", "joint"])
@pytest.mark.parametrize("run, starts", [
    ("push_pose_1", (2.0, 4.9, 8.7, 12.0)),  # main's three and the ~22 N m base push it missed
    ("push_pose_2", (0.8, 2.8, 5.1, 8.5, 11.6, 14.4))])
def test_every_real_hand_push_is_one_event(bundled, ur10e_real, run, starts, statistic) -> None:
    """Real hand pushes on a standing arm (collision/, about 1 s each, 1.5-3 s apart): with the
    shipped params (the ``force`` statistic) and with the per-joint one each push is one event,
    starting within 0.6 s before its push. What must not keep the flag up into the next push: the
    offset a push leaves (stiction once the arm sprang back; the rest baseline re-takes it when
    the push is over), a light touch between two pushes; the arm springing back, against the
    push, stays the same event (before, with ``force``: push_pose_2 4 events, the light touch and
    a stiction offset carrying the flag into the next push; push_pose_1's last onset 1.6 s early)."""
    rec, _ = import_csv(ur10e_real / "collision" / f"ur-20_01_22-{run}.csv", "ur10e")
    params = load_estimator_params()
    if statistic != "shipped":
        params = {**params, "contact_statistic": statistic}
    config = EstimatorConfig.from_params(params)
    bundled.reset_state()
    out = EstimatorCore(bundled, config).process_batch(rec.stamps, rec.q, rec.qd, rec.current)
    onsets = [(e.start_ns - rec.stamps[0]) * 1e-9 for e in out.events]
    assert len(onsets) == len(starts), onsets
    for onset, push in zip(onsets, starts):
        assert push - 0.6 <= onset <= push + 0.3, (onsets, starts)
    flags = out.collision.astype(int)
    assert int(np.sum(np.diff(flags) == 1)) + flags[0] == len(starts)  # the flag as the node sees it


def test_the_force_statistic_drops_slow_moving_error_and_keeps_a_push(bundled) -> None:
    """Moving (not at settled rest), a deviation that stays for seconds (the slow part of the model
    error) fades from the force statistic (high-pass ``highpass_s``), a 0.5 s push on top keeps
    most of its statistic; without the high-pass (a file calibrated before it) the offset stays."""
    spread = spread_of(bundled)
    assert spread.settings.highpass_s > 0
    n, dt = 1500, 0.01
    t = np.arange(n) * dt
    q = np.tile([0.3, -1.2, 1.4, -1.6, -1.5, 0.2], (n, 1))
    jv_t = np.swapaxes(bundled.robot_model.jacobian_batch(q)[:, :3, :], -1, -2)
    sigma = np.full((n, 6), 2.0)
    offset = jv_t @ np.array([30.0, 0.0, 0.0])  # 30 N worth of torque from the start
    shape = np.where((t >= 12.0) & (t <= 12.5), 0.5 * (1 - np.cos(2 * np.pi * (t - 12.0) / 0.5)), 0.0)
    push = shape[:, None] * (jv_t @ np.array([0.0, 0.0, 30.0]))

    def statistic(highpass_s: float, dev: np.ndarray) -> np.ndarray:
        test = ContactTest(spread, 0.1, "force")
        test.state.settings = replace(spread.settings, highpass_s=highpass_s)
        return test._force(dev.copy(), sigma, np.full(n, dt), jv_t, np.zeros(n, dtype=bool))

    held = statistic(0.0, offset)
    faded = statistic(spread.settings.highpass_s, offset)
    assert held[1000] > 20 * faded[1000] and held[1000] > 50.0
    pushed = statistic(spread.settings.highpass_s, offset + push)
    alone = statistic(0.0, push)
    assert pushed.max() >= 0.7 * alone.max()


def test_a_spread_calibrated_before_the_high_pass_keeps_it_off(bundled) -> None:
    raw = spread_of(bundled).to_dict()
    del raw["settings"]["highpass_s"]
    assert SpreadModel.from_dict(raw).settings.highpass_s == 0.0


def test_10n_pushes_on_a_moving_real_arm_are_detected(bundled, ur10e_real) -> None:
    """The two held-out test_same runs (moving throughout) with seeded 10 N pushes (seeds 0, 1):
    at least 30 % of the observable pushes are flagged within the push (+ 0.3 s), no event
    starts outside a push. The moving threshold comes from training runs whose program starts
    (still, not yet settled) and stops no longer count as motion, with a joint held still while
    the arm moves given its own spread (a whitened force norm of 5.7 instead of 7.0: 13 of 28
    found; ba1d7c3 5, 7d2adcd 4)."""
    found, observable = _moving_pushes_found(bundled, ur10e_real, (0, 1), 10.0)
    assert observable >= 25
    assert found >= 0.3 * observable, (found, observable)


def test_a_joint_held_still_while_the_arm_moves_gets_its_own_spread(bundled, ur10e_real) -> None:
    """The held-out joint-wise run of the shoulder (the other joints held still by their
    controllers, whose currents ramp and slip against stiction): the base joint's sigma there
    includes the ``held`` feature (1 - exp(-t / held_s) once still, 0 for a moving joint or at
    rest), and the base joint's contact-free whitened deviation stays within 2 (rms) where it
    was 2.3 without it."""
    rec, _ = import_csv(ur10e_real / "jointwise_motion" / "ur-20_01_22-joint_2.csv", "ur10e")
    spread = spread_of(bundled)
    assert spread.settings.held_s > 0 and spread.coef[0, FEATURES.index("held")] > 0
    test = _recorded_test(bundled, spread, rec)
    f = np.array([r[1] for r in test.records])[:, :, FEATURES.index("held")]
    z = np.array([r[2] / r[3] for r in test.records])
    moving_arm = np.abs(rec.qd).max(axis=1) >= 0.01
    base_held = moving_arm & (np.abs(rec.qd[:, 0]) < 0.01)
    assert base_held.mean() > 0.5
    assert np.all(f[~moving_arm] == 0.0) and np.all(f[np.abs(rec.qd) >= 0.01] == 0.0)
    assert np.median(f[base_held, 0]) > 0.9
    assert np.sqrt(np.mean(z[base_held, 0] ** 2)) < 2.0


def test_a_joint_held_still_is_not_at_a_reversal(bundled, ur10e_real) -> None:
    """The held-out joint-wise run of wrist 3 (the five other joints held still): the reversal
    feature (exp(-(qd_j / 0.05)^2) while the arm moves, the friction of a joint passing zero
    velocity) is 0 on a held joint (``reversal_held``), where it read as a reversal throughout
    before and gave the held shoulder a sigma of about 3 N m against an error of about 1 N m.
    20 N pushes on the joint-wise runs of the elbow and wrist 1 (base and shoulder held; seeds
    0-2): 57 of 72 observable found, 50 with the spread calibrated before (cc02eea); no event
    outside a push."""
    spread = spread_of(bundled)
    assert spread.settings.reversal_held
    rec, _ = import_csv(ur10e_real / "jointwise_motion" / "ur-20_01_22-joint_6.csv", "ur10e")
    test = _recorded_test(bundled, spread, rec)
    f = np.array([r[1] for r in test.records])
    held, reversal = f[:, :, FEATURES.index("held")], f[:, :, FEATURES.index("reversal")]
    moving_arm = np.abs(rec.qd).max(axis=1) >= 0.01
    shoulder_held = moving_arm & (held[:, 1] > 0.99)
    assert shoulder_held.mean() > 0.5
    assert np.all(reversal[shoulder_held, 1] < 0.011)  # exp(-0^2) = 1 before
    moving_wrist = moving_arm & (np.abs(rec.qd[:, 5]) >= 0.01)
    assert np.all(reversal[moving_wrist, 5] == np.exp(-(rec.qd[moving_wrist, 5] / 0.05) ** 2))
    found, observable = _moving_pushes_found(bundled, ur10e_real, (0, 1, 2), 20.0,
                                             ("jointwise_motion/ur-20_01_22-joint_3",
                                              "jointwise_motion/ur-20_01_22-joint_4"))
    assert observable >= 60
    assert found >= 0.76 * observable, (found, observable)


def test_the_high_pass_does_not_absorb_a_strong_push(bundled) -> None:
    """Moving, a 40 N push of 0.7 s: the slow part of the high-pass is frozen while the push
    stands out (some |z_j| > freeze_z), so after the push the statistic is back at the noise
    level; absorbed, its end would read as a deviation of the opposite sign for a second (a
    second event after a strong push once the moving threshold is lower)."""
    spread = spread_of(bundled)
    assert spread.settings.highpass_freeze
    n, dt = 800, 0.01
    t = np.arange(n) * dt
    q = np.tile([0.3, -1.2, 1.4, -1.6, -1.5, 0.2], (n, 1))
    jv_t = np.swapaxes(bundled.robot_model.jacobian_batch(q)[:, :3, :], -1, -2)
    sigma = np.tile([2.0, 2.5, 1.0, 0.3, 0.4, 0.3], (n, 1))  # moving (the bundled model's scale)
    shape = np.where((t >= 3.0) & (t <= 3.7), 0.5 * (1 - np.cos(2 * np.pi * (t - 3.0) / 0.7)), 0.0)
    push = shape[:, None] * (jv_t @ np.array([0.0, 30.0, -30.0]))

    def statistic(freeze: bool) -> np.ndarray:
        test = ContactTest(spread, 0.1, "force")
        test.state.settings = replace(spread.settings, highpass_freeze=freeze)
        return test._force(push.copy(), sigma, np.full(n, dt), jv_t, np.zeros(n, dtype=bool))

    after = (t >= 3.8) & (t <= 5.0)
    frozen, absorbed = statistic(True), statistic(False)
    level = spread.z_threshold(0.1, "force", "moving")
    assert frozen.max() > 10 * level
    # absorbed: a quarter of the threshold left for a second, on top of the model error
    assert frozen[after].max() < 0.01 * level and absorbed[after].max() > 0.2 * level


def test_program_starts_and_stops_are_transient_not_motion(bundled) -> None:
    """The arm still but not yet settled (a stream start: no rest baseline yet) and the last
    moving sample before a stop (known one sample early with latency_samples 1) belong to the
    transient regime, not to motion (their deviations set the training runs' moving tail
    before: a threshold of 48 instead of 33); a spread calibrated before keeps the old regimes."""
    spread = spread_of(bundled)
    n, dt = 240, 0.01
    qd = np.zeros((n, 6))
    qd[60:130, 1] = 0.2  # still 0.6 s, moving 0.7 s, still again
    a_next = np.vstack([np.diff(qd, axis=0) / dt, np.zeros((1, 6))])
    H = np.tile(np.eye(6), (n, 1, 1))

    def regimes(settings) -> np.ndarray:
        from delan_ros.estimation.uncertainty import ContactState

        state = ContactState(spread, settings)
        return state.update_batch(np.zeros((n, 6)), qd, np.zeros((n, 6)), H, np.full(n, dt),
                                  a_next)[3]

    now, before = regimes(spread.settings), regimes(replace(spread.settings,
                                                            transient_unsettled=False))
    assert np.all(now[:49] == 2) and now[49] == 0  # settled after 0.5 s
    assert before[45] == 1 and now[45] == 2  # 0.45 s after the start: still, not settled
    assert now[110] == 1 == before[110]  # moving
    assert before[129] == 1 and now[129] == 2  # the last moving sample of the stop
    assert before[175] == 1 and now[175] == 2  # 0.45 s after the stop
    assert now[-1] == 0


def test_a_spread_calibrated_before_the_held_feature_keeps_its_behaviour(bundled) -> None:
    raw = spread_of(bundled).to_dict()
    raw["features"] = raw["features"][:-1]
    raw["coef"] = [row[:-1] for row in raw["coef"]]
    for key in ("held_s", "highpass_freeze", "transient_unsettled", "reversal_held"):
        del raw["settings"][key]
    old = SpreadModel.from_dict(raw)
    assert old.coef.shape == (6, len(FEATURES)) and np.all(old.coef[:, -1] == 0.0)
    assert old.settings.held_s == 0.0 and not old.settings.highpass_freeze
    assert not old.settings.transient_unsettled and not old.settings.reversal_held
