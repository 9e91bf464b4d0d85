"""Contact sensing on real UR10e data (bundled model with its calibrated residual spread,
params/estimator.yaml): pushes added to a held-out static pose, the end of a real run, the wrench
through a singular stretch. Skipped without ../shared. The full benchmark: bench/bench_contact_real.py."""

from __future__ import annotations

import numpy as np
import pytest

from delan_ros.data.importers import import_csv
from delan_ros.estimation.contacts import add_push, push_profile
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


def test_bundled_model_carries_a_calibrated_spread(bundled) -> None:
    assert bundled.meta.get("residual_spread"), "run `delan calibrate` on the bundled model"
    assert _core(bundled).contact is not None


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
