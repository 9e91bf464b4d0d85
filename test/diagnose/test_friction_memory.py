"""Coulomb friction with memory (issue 19 point 1): the ``friction_memory`` catalogue effect (Dahl)
in the simulator, the closed loop, overlays and the diagnosis, against the independent generator's
own integration of the differential equation (indgen.dahl_along)."""

from __future__ import annotations

import numpy as np
import pytest

from delan_ros.diagnose import diagnose
from delan_ros.diagnose.fit import merge_effects
from delan_ros.sim.overlay import load_overlay, write_overlay
from delan_ros.robot import load_robot
from delan_ros.sim.catalogue.friction_memory import friction_memory
from delan_ros.sim.closed_loop import run_closed_loop
from delan_ros.sim.effects import Effects, apply_effects
from delan_ros.sim.trajectories import RestToRest

from . import indgen

C = np.array([0.0, 4.0, 0.0, 0.0, 1.5, 0.0])


def _there_and_back(t: np.ndarray):
    """Joint 1 and 4 go +0.05 rad, hold, come back 0.03 rad and hold (analytic, cosine ramps)."""
    q = np.zeros((t.size, 6))
    ramp = lambda a, b: np.clip((t - a) / (b - a), 0, 1)  # noqa: E731
    s = 0.5 - 0.5 * np.cos(np.pi * ramp(0.0, 1.0)) - 0.6 * (0.5 - 0.5 * np.cos(np.pi * ramp(2.0, 3.0)))
    q[:, 1] = q[:, 4] = 0.05 * s
    return q, np.zeros_like(q), np.zeros_like(q)


def test_dahl_torque_holds_at_rest_turns_over_x0_and_matches_the_ode():
    t = np.linspace(0.0, 4.0, 4001)
    q, _, _ = _there_and_back(t)
    x0 = 0.005
    f = friction_memory(q, C, np.full(6, x0))
    # the independent generator's backward-Euler integration of dF/dq on a 20x finer path
    ref = indgen.dahl_along(lambda tt: _there_and_back(tt), t, C, np.full(6, x0), sub=20)
    np.testing.assert_allclose(f, ref, atol=2e-3 * C.max())
    hold_out = (t > 1.2) & (t < 1.9)  # at rest after moving up: +c held (Coulomb would give 0)
    np.testing.assert_allclose(f[hold_out][:, [1, 4]], np.tile(C[[1, 4]], (hold_out.sum(), 1)),
                               rtol=1e-4)
    back = (t > 3.2)  # at rest after 0.03 rad back (6 x0): -c held
    np.testing.assert_allclose(f[back][:, 1], -C[1], rtol=1e-2)
    # right after the reversal the torque has not turned yet (needs about x0 of travel)
    turning = np.flatnonzero(np.diff(q[:, 1]) < 0)[0]
    assert f[turning + 5, 1] > 0.5 * C[1]
    assert np.all(f[:, [0, 2, 3, 5]] == 0.0)
    # through the catalogue: the currents gain exactly F / gain
    robot = load_robot("ur10e")
    zero = np.zeros_like(q)
    extra = (apply_effects(robot, q, zero, zero, {"friction_memory": {"c": C, "x0": x0}})
             - apply_effects(robot, q, zero, zero, {}))
    np.testing.assert_allclose(extra, f / robot.drive_gain, atol=1e-12)
    with pytest.raises(ValueError, match="x0 must be > 0"):
        Effects.from_dict({"friction_memory": {"c": C, "x0": 0.0}})


def test_closed_loop_carries_the_memory_state():
    # the plant's friction holds at rest, so the arm stopped after a move is pushed back: the state
    # is carried from step to step (a state rebuilt from one sample would be 0: no effect at all)
    robot = load_robot("ur10e")
    goals = np.tile([0.0, -1.4, 1.2, -1.3, -1.57, 0.0], (3, 1))
    goals[1:, 1] += 0.3
    traj = RestToRest(np.array([0.0, 1.0, 2.0]), goals)
    plain = run_closed_loop(robot, traj, 2.0)
    memory = {"friction_memory": {"c": [0, 20.0, 0, 0, 0, 0], "x0": 0.01}}
    loaded = run_closed_loop(robot, traj, 2.0, plant_effects=memory)
    assert plain.rmse.max() < 1e-6
    rest = plain.t > 1.5
    lag = loaded.q[rest, 1] - loaded.q_des[rest, 1]
    assert np.all(lag < -1e-3)  # held friction opposing the move just made, at standstill


def test_overlay_round_trip_and_merge():
    robot = load_robot("ur10e")
    effects = {"friction_memory": {"c": C, "x0": 0.004}}
    q, _, _ = _there_and_back(np.linspace(0.0, 4.0, 400))
    zero = np.zeros_like(q)
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        path = write_overlay(Path(tmp) / "o.yaml", "ur10e", Effects.from_dict(effects))
        back = load_overlay(path, "ur10e")
    np.testing.assert_allclose(apply_effects(robot, q, zero, zero, back),
                               apply_effects(robot, q, zero, zero, effects), atol=1e-9)
    merged = merge_effects(effects, {"friction_memory": {"c": np.full(6, 0.5), "x0": np.full(6, 0.1)}})
    np.testing.assert_allclose(merged["friction_memory"]["c"], C + 0.5)
    # x0 per joint: the base's where it holds memory, the change's where the change adds it
    np.testing.assert_allclose(merged["friction_memory"]["x0"], np.where(C > 0, 0.004, 0.1))


def test_memory_found_on_its_joints_and_coulomb_stays_coulomb():
    robot = load_robot("ur10e")
    truth = {"friction_memory": {"c": C, "x0": np.full(6, 0.01)}}
    rec = indgen.record("ur10e", truth, 5, rate=100.0, duration=40.0, family="ptp")
    found = {f.effect: f for f in diagnose(robot, rec.data).findings}
    assert set(found) == {"friction_memory"}, [(f.effect, f.joints) for f in found.values()]
    assert found["friction_memory"].joints == [1, 4]
    np.testing.assert_allclose(found["friction_memory"].parameters["c"][[1, 4]], C[[1, 4]], rtol=0.25)
    # plain Coulomb on the same kind of motion is never reported as memory
    coulomb = {"coulomb_friction": {"c": np.array([3.0, 0.0, 0.0, 1.2, 0.0, 0.0])}}
    rec = indgen.record("ur10e", coulomb, 6, rate=100.0, duration=40.0, family="ptp")
    found = {f.effect: f for f in diagnose(robot, rec.data).findings}
    assert set(found) == {"coulomb_friction"}, [(f.effect, f.joints) for f in found.values()]
    assert found["coulomb_friction"].joints == [0, 3]


def test_x0_found_per_joint_and_carried_by_the_overlay(tmp_path):
    """CONTRACT section 6: x0 [rad] x6. Two joints with memory of different lengths (the
    independent generator): each joint's x0 found (one shared x0 gave 0.019 rad on both)."""
    robot = load_robot("ur10e")
    x0 = np.array([0.01, 0.003, 0.01, 0.01, 0.02, 0.01])
    truth = {"friction_memory": {"c": C, "x0": x0}}
    rec = indgen.record("ur10e", truth, 5, rate=100.0, duration=40.0, family="ptp")
    result = diagnose(robot, rec.data)
    found = {f.effect: f for f in result.findings}
    assert set(found) == {"friction_memory"}, [(f.effect, f.joints) for f in found.values()]
    memory = found["friction_memory"]
    print("x0 found [mrad]:", (np.asarray(memory.parameters["x0"]) * 1e3).round(2), "c:",
          np.asarray(memory.parameters["c"]).round(3))
    assert memory.joints == [1, 4]
    np.testing.assert_allclose(memory.parameters["x0"][[1, 4]], x0[[1, 4]], rtol=0.15)
    np.testing.assert_allclose(memory.parameters["c"][[1, 4]], C[[1, 4]], rtol=0.05)
    # carried by the overlay, joint by joint
    back = load_overlay(write_overlay(tmp_path / "unit.yaml", "ur10e", result.effects), "ur10e")
    np.testing.assert_allclose(back["friction_memory"]["x0"][[1, 4]], memory.parameters["x0"][[1, 4]],
                               rtol=1e-6)
    # extending an overlay that holds memory on joint 1 only: joint 4's x0 is searched, joint 1's kept
    base = {"friction_memory": {"c": np.where(np.arange(6) == 1, C, 0.0), "x0": np.full(6, 0.01)}}
    base["friction_memory"]["x0"][1] = 0.003
    result = diagnose(robot, rec.data, base=base)
    assert [(f.effect, f.joints) for f in result.findings] == [("friction_memory", [4])]
    merged = result.effects["friction_memory"]
    np.testing.assert_allclose(merged["c"][[1, 4]], C[[1, 4]], rtol=0.05)
    assert merged["x0"][1] == 0.003
    np.testing.assert_allclose(merged["x0"][4], x0[4], rtol=0.15)


def _held(qd: np.ndarray, samples: int) -> np.ndarray:
    """(N, 6) True where a joint has stood still (qd == 0) for at least ``samples`` samples."""
    still = (qd == 0.0).astype(int)
    run = np.zeros_like(still)
    for k in range(still.shape[0]):
        run[k] = (run[k - 1] + 1) * still[k] if k else still[k]
    return run >= samples


def test_overlay_with_memory_carries_the_dahl_state_in_the_estimator_core(tmp_path):
    """An overlay with friction_memory as the estimator's model (issue 19 point 3, overlays): the
    Dahl state is carried causally sample by sample, streaming == batch (replay), reset on gaps.
    Data from the independent generator (its own backward-Euler Dahl, per-joint x0)."""
    from delan_ros.estimation.core import EstimatorConfig, EstimatorCore
    from delan_ros.estimation.sync import SyncedSample
    from delan_ros.models.inference import load_model

    x0 = np.array([0.01, 0.004, 0.01, 0.01, 0.012, 0.01])
    truth = {"friction_memory": {"c": C, "x0": x0}}
    rec = indgen.record("ur10e", truth, 7, rate=100.0, duration=16.0, n_traj=1, family="ptp")
    d = rec.data
    path = write_overlay(tmp_path / "unit.yaml", "ur10e", Effects.from_dict(truth))
    model = load_model(path, robot="ur10e")
    cfg = EstimatorConfig(latency_samples=0, rate_hz=100.0)
    core = EstimatorCore(model, cfg)
    streamed = np.array([core.process(SyncedSample(int(d.stamps[k]), d.q[k], d.qd[k], d.current[k],
                                                   "motor_currents", None)).predicted_current
                         for k in range(len(d.stamps))])
    # at rest (0.2 s after a stop: the causal acceleration has settled) the held friction is
    # predicted: the error is the noise (0.02 A), not the held level c / gain (0.3 / 0.1 A)
    held = _held(d.qd, 20)
    err = np.sqrt((((streamed - d.current) ** 2) * held).sum(0) / np.maximum(held.sum(0), 1))
    level = C / model.drive_gain
    print("standstill current RMSE [A]:", err.round(4), "held levels [A]:", level.round(3))
    assert held[:, [1, 4]].sum(0).min() > 200
    assert np.all(err[[1, 4]] < 2.0 * rec.noise), err
    # replay (the batch path) == streaming; with a gap the state restarts, as on each part offline
    batch = EstimatorCore(model, cfg).process_batch(d.stamps, d.q, d.qd, d.current, chunk=333)
    np.testing.assert_allclose(batch.predicted_current, streamed, atol=1e-9)
    stamps = d.stamps.copy()
    stamps[800:] += 500_000_000  # a 0.5 s gap: the estimator restarts there
    gapped = EstimatorCore(model, cfg).process_batch(stamps, d.q, d.qd, d.current)
    offline = []
    for a, b in ((0, 800), (800, len(stamps))):
        model.reset_state()
        offline.append(model.predict(d.q[a:b], d.qd[a:b], gapped.qdd[a:b]).current)
    np.testing.assert_allclose(gapped.predicted_current, np.concatenate(offline), atol=1e-9)
    model.reset_state()
    carried = model.predict(d.q, d.qd, gapped.qdd).current  # the state carried across the gap
    assert np.abs(carried[800:805, [1, 4]] - gapped.predicted_current[800:805, [1, 4]]).max() > 0.05
