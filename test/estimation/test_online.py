"""The estimator node's work without ROS (estimation/online.py, settings.py, health.WarningLog) and
the core's public status / reconfigure API (issue 21 point 3)."""

from __future__ import annotations

import numpy as np
import pytest

from delan_ros.estimation.contacts import synthesize
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore
from delan_ros.estimation.health import WarningLog
from delan_ros.estimation.online import Emission, OnlineEstimator
from delan_ros.estimation.settings import DEFAULTS, check_start
from delan_ros.models.inference import NominalModel
from delan_ros.robot.model import load_robot


def _core(**cfg) -> EstimatorCore:
    return EstimatorCore(NominalModel(load_robot("ur10e")),
                         EstimatorConfig(collision_without_model=True, **cfg))


def test_warnings_are_throttled_by_kind_and_all_kept() -> None:
    now = [0.0]
    emitted: list[str] = []
    log = WarningLog(emitted.append, period_s=2.0, clock=lambda: now[0])
    log.warn("skipped sample at 100 ns")
    log.warn("skipped sample at 200 ns")  # the same kind within 2 s: kept, not emitted
    log.warn("TCP pose not usable")
    log.notice("estimator reset at 300 ns")
    log.notice("estimator reset at 300 ns")  # notices: every time
    now[0] = 2.5
    log.warn("skipped sample at 900 ns")
    assert emitted == ["skipped sample at 100 ns", "TCP pose not usable",
                       "estimator reset at 300 ns", "estimator reset at 300 ns",
                       "skipped sample at 900 ns"]
    assert len(list(log)) == 6


def test_reconfigure_applies_or_refuses_with_every_reason() -> None:
    core = _core()
    answer = core.reconfigure({"payload_mass": -1.0, "release_ratio": 2.0})
    assert not answer.accepted and "payload_mass" in answer.reason and "release_ratio" in answer.reason
    assert core.status().payload_mass == 0.0 and core.config.release_ratio == 0.5
    answer = core.reconfigure({"rate_hz": 125.0})
    assert not answer.accepted and "start-up" in answer.reason
    judged = core.reconfigure({"payload_mass": 2.0}, apply=False)
    assert judged.accepted and judged.config.payload_mass == 2.0
    assert core.status().payload_mass == 0.0  # only judged
    answer = core.reconfigure({"payload_mass": 2.0, "release_ratio": 0.25})
    assert answer.accepted and core.config is answer.config
    assert core.status().payload_mass == 2.0 and core.detector.release_ratio == 0.25


def test_online_estimator_emits_what_the_core_computes_with_events() -> None:
    d = synthesize(load_robot("ur10e"), 1.2, n_contacts=1, force_n=150.0, contact_s=0.3,
                   quiet_s=0.3, seed=5)
    got: list[Emission] = []
    emitted: list[str] = []
    online = OnlineEstimator(_core(use_wrench=False), check_start(DEFAULTS).frames, got.append,
                             WarningLog(emitted.append))
    names = list(online.names)
    for k, s in enumerate(d.stamps.tolist()):
        online.joint_state(s, names, d.q[k], d.qd[k], [])
        online.currents(s, names[::-1], d.current[k][::-1])
    online.flush()
    ref = _core(use_wrench=False).process_batch(d.stamps, d.q, d.qd, d.current)
    outputs = [e for e in got if e.output is not None]
    assert online.published == len(outputs) == len(d.stamps)
    np.testing.assert_allclose([e.output.predicted_current for e in outputs], ref.predicted_current,
                               atol=1e-9)
    events = [e.event for e in got if e.event is not None]
    assert [e.message for e in events] == ["onset", "release"] and len(ref.events) == 1
    assert events[0].values["onset_ns"] == str(ref.events[0].start_ns)
    assert events[0].values["peak_joint"] == names[ref.events[0].peak_joint]
    report = online.diagnostics("nominal")
    assert report.values["published"] == str(len(d.stamps)) and report.values["model"] == "nominal"


def test_start_settings_resolve_the_robot_once_or_name_every_bad_value() -> None:
    settings = check_start({**DEFAULTS, "ur_type": "ur5e"})
    assert settings.robot is not None and settings.robot.name == "ur5e"
    assert check_start(DEFAULTS).robot is None  # the model file's robot
    with pytest.raises(ValueError, match="estimator cannot start") as info:
        check_start({**DEFAULTS, "robot": "ur11", "qos_depth": -5, "effort_is": "amps"})
    for needle in ("ur11", "qos_depth", "effort_is"):
        assert needle in str(info.value)
