"""Configs validate themselves once, in __post_init__, and name every bad field."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from delan_ros.estimation.core import EstimatorConfig, EstimatorCore
from delan_ros.models.inference import NominalModel
from delan_ros.robot.model import load_robot
from delan_ros.sim.simulate import SimConfig
from delan_ros.training.config import TrainConfig


def test_estimator_config_names_every_bad_field() -> None:
    with pytest.raises(ValueError) as info:
        EstimatorConfig(release_ratio=2.0, release_s=-1, payload_mass=-3)
    for name in ("release_ratio", "release_s", "payload_mass"):
        assert name in str(info.value)
    cases = {"release_ratio": 0.0, "release_s": float("nan"), "payload_mass": float("inf"),
             "max_gap_s": 0.0, "rate_hz": -1.0, "accel_cutoff_hz": 0.0, "effort_check_samples": -1,
             "observer_gain": (0.0,) * 6, "threshold_static": (1.0,) * 5,
             "threshold_velocity": (-1.0,) * 6, "gravity": (0.0, 0.0), "payload_com": (0, 0, "x"),
             "effort_is": "volts"}
    for name, value in cases.items():
        with pytest.raises(ValueError, match=name):
            EstimatorConfig(**{name: value})
    cfg = EstimatorConfig(threshold_static=[5.0], gravity=np.array([0, 0, -9.8]))
    assert cfg.threshold_static == (5.0,) * 6 and cfg.gravity == (0.0, 0.0, -9.8)
    with pytest.raises(ValueError, match="release_s"):
        replace(cfg, release_s=-0.5)


def test_core_setters_go_through_the_config() -> None:
    core = EstimatorCore(NominalModel(load_robot("ur10e")))
    with pytest.raises(ValueError, match="release_ratio"):
        core.set_release(2.0, 0.1)
    assert core.detector.release_ratio == 0.5 and core.config.release_ratio == 0.5
    core.set_release(0.3, 0.2)
    assert core.detector.release_ratio == 0.3 and core.config.release_s == 0.2


def test_train_and_sim_configs_refuse_bad_values_when_built() -> None:
    with pytest.raises(ValueError, match="epochs"):
        TrainConfig(epochs=-1)  # 0 is the least-squares start only
    with pytest.raises(ValueError, match="data fraction"):
        TrainConfig(data_fraction=1.5)
    with pytest.raises(ValueError, match="duration"):
        SimConfig(duration=0.0)
    with pytest.raises(ValueError, match="unknown force scenario"):
        SimConfig(scenario="earthquake")
