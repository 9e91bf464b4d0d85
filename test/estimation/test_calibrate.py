"""`delan calibrate`: the residual spread is fitted on contact-free recordings and stored in the
model file (.pt) or overlay (.yaml); the estimator then sets its thresholds from it; re-running
on the same data gives the same spread."""

from __future__ import annotations

import shutil

import numpy as np

from delan_ros.cli import main
from delan_ros.sim.overlay import write_overlay
from delan_ros.estimation.contact_test import spread_of
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore, make_model
from delan_ros.estimation.uncertainty import FEATURES, REGIMES
from delan_ros.resources import resource_dir

BAG = resource_dir("bags") / "ur10e_identification_slice.mcap"


def test_calibrate_a_model_file_in_place_and_again(tmp_path, capsys) -> None:
    model = tmp_path / "m.pt"
    shutil.copy(resource_dir("trained_models") / "ur10e_delan_motor.pt", model)
    assert main(["calibrate", str(model), str(BAG)]) == 0
    assert "residual spread of 1 recording(s) stored in" in capsys.readouterr().out
    first = spread_of(make_model(str(model), "ur10e"))
    assert first is not None and first.coef.shape == (6, len(FEATURES))
    assert np.all(first.coef >= 0) and np.all(first.floor > 0)
    for name in REGIMES:  # a lower false-alarm rate asks for a higher threshold
        assert first.z_threshold(0.01, "joint", name) > first.z_threshold(10.0, "joint", name)
    assert main(["calibrate", str(model), str(BAG)]) == 0  # re-runnable: the same spread
    np.testing.assert_allclose(spread_of(make_model(str(model), "ur10e")).coef, first.coef)
    core = EstimatorCore(make_model(str(model), "ur10e"), EstimatorConfig())
    assert core.contact is not None and core.detector is core.contact.detector


def test_calibrate_an_overlay_into_a_copy(tmp_path) -> None:
    overlay = write_overlay(tmp_path / "unit.yaml", "ur10e", {"viscous_friction": {"b": [1.0] * 6}})
    out = tmp_path / "calibrated.yaml"
    assert main(["calibrate", str(overlay), str(BAG), "--out", str(out)]) == 0
    assert spread_of(make_model(str(overlay), "ur10e")) is None  # the input is left as it was
    calibrated = make_model(str(out), "ur10e")
    assert spread_of(calibrated) is not None
    assert EstimatorCore(calibrated, EstimatorConfig()).contact is not None


def test_a_model_without_spread_keeps_the_static_thresholds() -> None:
    core = EstimatorCore(make_model("nominal", "ur10e"), EstimatorConfig())
    assert core.contact is None
