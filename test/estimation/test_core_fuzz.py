"""Property-style fuzz of the estimator core (no ROS): seeded random streams with gaps, stamp
resets and jumps, non-finite and absurd inputs, model outputs that turn NaN / inf for a while, and
parameter changes in and out of range. Whatever happens: every output is finite (or absent), the
core's status tells the truth about it, the collision flag is released by a fault, an output
follows within a few clean samples, and a contact after the chaos is detected as on a clean run.
Data: the nominal RNEA with a 150 N contact (contacts.synthesize); the model is that same nominal
model, so the residual is the contact alone."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from delan_ros.estimation.contacts import synthesize
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore
from delan_ros.estimation.health import HealthMonitor
from delan_ros.estimation.sync import SyncedSample
from delan_ros.models.inference import NominalModel
from delan_ros.robot.model import load_robot

S = 1_000_000_000
POISON = (np.nan, np.inf, -np.inf)
FIELDS = ("current", "tau", "g", "H", "c", "tau_friction", "Hdot")


class FlakyModel(NominalModel):
    """The nominal model whose predictions turn non-finite while ``burst`` > 0 (one field)."""

    def __init__(self, robot, rng: np.random.Generator) -> None:
        super().__init__(robot)
        self.rng, self.burst, self.bad_calls, self.last_bad = rng, 0, 0, False

    def predict(self, *args, **kwargs):
        pred = super().predict(*args, **kwargs)
        self.last_bad = self.burst > 0
        if not self.last_bad:
            return pred
        self.burst -= 1
        self.bad_calls += 1
        name = FIELDS[int(self.rng.integers(len(FIELDS)))]
        value = getattr(pred, name).copy()
        value.reshape(-1)[int(self.rng.integers(value.size))] = POISON[int(self.rng.integers(3))]
        return replace(pred, **{name: value})


def change_parameter(core: EstimatorCore, rng: np.random.Generator) -> None:
    """A random runtime change: in range it applies, out of range it is refused and changes nothing."""
    before = (core.adjust.gravity.copy(), core.adjust.payload_mass, core.detector.static.copy(),
              core.observer.gain.copy())
    kind = int(rng.integers(4))
    wild = rng.random() < 0.5
    try:
        if kind == 0:
            core.set_gravity(np.array([0.0, 0.0, 1e308]) if wild else rng.uniform(-12, 12, 3))
        elif kind == 1:
            core.set_payload(1e300 if wild else float(rng.uniform(0, 5)), np.zeros(3))
        elif kind == 2:
            core.set_thresholds(np.full(6, np.nan if wild else rng.uniform(5, 50)), np.zeros(6))
        else:
            core.set_observer_gain(np.full(6, 0.0 if wild else rng.uniform(20, 300)))
    except ValueError:
        assert wild
        after = (core.adjust.gravity, core.adjust.payload_mass, core.detector.static,
                 core.observer.gain)
        for a, b in zip(before, after):
            np.testing.assert_array_equal(a, b)
        return
    assert not wild, "an out-of-range parameter was accepted"


def restore(core: EstimatorCore) -> None:
    core.set_gravity(np.array([0.0, 0.0, -9.81]))
    core.set_payload(0.0, np.zeros(3))
    core.set_thresholds(np.full(6, 30.0), np.zeros(6))
    core.set_observer_gain(np.full(6, 100.0))


def assert_finite(out) -> None:
    for name in ("predicted_current", "external_torque", "residual", "measured_current", "qdd",
                 "wrench", "wrench_std"):
        value = getattr(out, name)
        assert value is not None and np.all(np.isfinite(value)), (name, value)


@pytest.mark.parametrize("seed", range(4))
def test_outputs_stay_finite_status_tells_the_truth_and_detection_recovers(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    robot = load_robot("ur10e")
    d = synthesize(robot, 2.0, n_contacts=1, force_n=150.0, contact_s=0.15, quiet_s=1.6, seed=seed)
    model = FlakyModel(robot, rng)
    cfg = EstimatorConfig(collision_without_model=True, latency_samples=int(seed % 2),
                          threshold_velocity=(0.0,) * 6, threshold_acceleration=(0.0,) * 6)
    core = EstimatorCore(model, cfg, warn=lambda _: None)
    n = d.stamps.shape[0]
    chaos_end = int(1.3 * 500)  # then 0.3 s of clean stream before the contact
    offset, k, clean_run, absurd, refused, restored = 0, 0, 0, 0, 0, False
    index_of: dict[int, int] = {}
    monitor, faults_reported = HealthMonitor(), 0
    flags: dict[int, bool] = {}
    while k < n:
        q, qd, cur = d.q[k].copy(), d.qd[k].copy(), d.current[k].copy()
        trouble = False
        if 50 <= k < chaos_end:
            r = rng.random()
            if r < 0.02:  # a gap of 2 .. 80 samples
                k += int(rng.integers(2, 80))
                continue
            if r < 0.05:  # one non-finite or absurd input value
                arr = (q, qd, cur)[int(rng.integers(3))]
                absurd_value = rng.random() < 0.3
                arr[int(rng.integers(6))] = 1e308 if absurd_value else POISON[int(rng.integers(3))]
                absurd += absurd_value
                refused += not absurd_value
                trouble = True
            elif r < 0.06:  # stamps go back (a looping bag) or jump ahead (a clock jump)
                offset += int(rng.choice([-2 * S, 3 * S]))
            elif r < 0.07:  # the model's outputs turn non-finite for a while
                model.burst = int(rng.integers(1, 25))
            elif r < 0.10:
                change_parameter(core, rng)
        if k >= chaos_end and not restored:
            restore(core)
            model.burst, restored = 0, True
        stamp = int(d.stamps[k]) + offset
        index_of[stamp] = k
        faults_before = core.faults
        out = core.process(SyncedSample(stamp, q, qd, cur, "motor_currents", None))
        status = core.status()
        trouble = trouble or model.last_bad
        model.last_bad = False
        if out is not None:
            assert_finite(out)
            assert status.fault is None  # an output: no fault lasts
            flags[index_of[out.stamp_ns]] = bool(out.collision)
        if status.faults > faults_before:  # a fault: reported, the flag released, no output
            assert status.fault is not None and status.last_fault == status.fault
            assert not core.detector.active and out is None
        if k % 37 == 0:  # what /diagnostics would say now: ERROR exactly while a fault lasts
            health = monitor.report(status)
            assert (health.level == "error") == (status.fault is not None), health
            if status.fault is None and status.faults > faults_reported:
                assert "recovered from non-finite" in health.message
            faults_reported = status.faults
        clean_run = 0 if trouble else clean_run + 1
        if clean_run >= 3:  # bounded recovery: three clean samples give an output again
            assert status.fault is None, (k, status)
        k += 1
    # every fault is counted: each non-finite model output once, absurd inputs at most once each
    status = core.status()
    assert model.bad_calls <= status.faults <= model.bad_calls + absurd
    assert status.refused == refused
    assert status.fault is None
    # detection after the chaos behaves as on a clean stream: quiet, then the contact flagged fast
    contact = d.contacts[0]
    t = (d.stamps - d.stamps[0]) / S
    quiet = [flags[j] for j in range(chaos_end + 25, n) if j in flags
             and d.stamps[j] < contact.start_ns]
    assert quiet and not any(quiet), "false alarm after recovery"
    onset = [j for j in sorted(flags) if flags[j] and d.stamps[j] >= contact.start_ns]
    assert onset, "the contact after the chaos was not detected"
    assert t[onset[0]] - (contact.start_ns - d.stamps[0]) / S < 0.03
