"""delan-mkf trained on one run of an independent simulator predicts another trajectory (issue 15).

The data come from ``independent_generator.py`` (its own Pinocchio arm: link inertias and a 2.5 kg
payload off nominal; its own friction laws with asymmetric Coulomb and Stribeck; drive gains off by
up to 7 %; J^T F of 5-30 N contact wrenches at tool0; current noise), not from ``delan_ros.sim``.
Measured at this size (60 s training run at 100 Hz, 10 epochs, test on another 30 s trajectory,
2026-12-17, loaded 2-core VM): the model before the physical terms (``inertial``, ``stribeck``,
``velocity_asymmetry`` off, today's main) scored mean R² 0.892 (plant seed 0; 0.805 on seed 1:
wrist 1 at 0.10), the one with them 0.987 (0.987); the threshold sits between.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from independent_generator import generate, make_plant  # noqa: E402

from delan_ros.data.datasets import dataset_from_recordings  # noqa: E402
from delan_ros.estimation.core import make_model  # noqa: E402
from delan_ros.robot import load_robot  # noqa: E402
from delan_ros.training.commands import stop_text  # noqa: E402
from delan_ros.training.config import TrainConfig  # noqa: E402
from delan_ros.training.evaluation import evaluate_dataset  # noqa: E402
from delan_ros.training.trainer import train_model  # noqa: E402

THRESHOLD = 0.96


def test_mkf_carries_payload_and_friction_to_another_trajectory() -> None:
    plant = make_plant("ur10e", 0)
    train = dataset_from_recordings([generate(plant, 60.0, seed=1).recording], robot="ur10e")
    other = dataset_from_recordings([generate(plant, 30.0, seed=2).recording], robot="ur10e")
    result = train_model(train, TrainConfig(model="delan-mkf", epochs=10, progress=False), load_robot("ur10e"))
    r2 = evaluate_dataset(result.model, other)
    assert r2.r2_mean >= THRESHOLD, r2.r2
    assert min(r2.r2) > 0.9, r2.r2  # no joint lost (the old model: wrist 1 at 0.73)


def test_epochs_0_keeps_the_least_squares_identification() -> None:
    """``epochs=0`` (``delan train --epochs 0``): no gradient phase, the model is the least-squares
    start (link parameters, friction, motor terms), a usable model of the other trajectory that
    docs/estimation.md measures against the gradient phase ("Which part of the training loses the
    generalisation")."""
    plant = make_plant("ur10e", 0)
    train = dataset_from_recordings([generate(plant, 60.0, seed=1).recording], robot="ur10e")
    other = dataset_from_recordings([generate(plant, 30.0, seed=2).recording], robot="ur10e")
    robot = load_robot("ur10e")
    result = train_model(train, TrainConfig(model="delan-mkf", epochs=0, progress=False), robot)
    assert result.metrics["stop"]["reason"] == "least_squares" and result.history == []
    assert "--epochs 0" in stop_text(result.metrics["stop"])  # what delan train prints
    assert 0 < result.metrics["best_val_loss"] < 1.0
    r2 = evaluate_dataset(result.model, other)
    assert r2.r2_mean >= THRESHOLD and min(r2.r2) > 0.9, r2.r2
    nominal = evaluate_dataset(make_model(None, "ur10e"), other)  # what the start improves on
    assert nominal.r2_mean < 0.5, nominal.r2
    with pytest.raises(ValueError, match="least-squares start"):
        TrainConfig(epochs=0, friction_init=False)
    with pytest.raises(ValueError, match="no least-squares start"):  # nothing to identify
        train_model(train, TrainConfig(model="ffnn", epochs=0, progress=False), robot)
