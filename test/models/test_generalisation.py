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

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from independent_generator import generate, make_plant  # noqa: E402

from delan_ros.data.datasets import dataset_from_recordings  # noqa: E402
from delan_ros.estimation.core import make_model  # noqa: E402
from delan_ros.models.modelfile import load_checkpoint_model, save_model  # noqa: E402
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


def test_least_squares_start_picks_the_friction_the_data_show(tmp_path: Path) -> None:
    """``friction_select``: the least-squares start tries the Coulomb transition's velocity scale
    and the friction held at standstill on or off, and keeps what the validation run shows.
    The generator's default friction is memoryless and sharp ((level + Stribeck) tanh(v / 2e-3),
    0 at rest): the held levels and the 0.026 rad/s transition of the configured start then miss
    every reversal (measured: another trajectory's mean R² 0.979, wrist 1 0.962, configured;
    0.995, every joint >= 0.99, selected). Its bristle friction holds at rest like the real UR10e's:
    the hold is kept there (with a 4x smoother transition, the bristles' presliding: R² 0.9926 ->
    0.9934). Fails on the base commit (no ``friction_select``, no ``structure`` in the fit's record)."""
    robot = load_robot("ur10e")
    for bristle in (None, 3e-4):
        plant = make_plant("ur10e", 0, bristle=bristle)
        train = dataset_from_recordings([generate(plant, 60.0, seed=1).recording], robot="ur10e")
        other = dataset_from_recordings([generate(plant, 30.0, seed=2).recording], robot="ur10e")
        fits = {select: train_model(train, TrainConfig(model="delan-mkf", epochs=0, progress=False,
                                                       friction_select=select), robot)
                for select in (True, False)}
        structure = fits[True].metrics["friction_init"]["structure"]
        assert len(structure["tried"]) == 8 and "structure" not in fits[False].metrics["friction_init"]
        r2 = {select: evaluate_dataset(fit.model, other) for select, fit in fits.items()}
        assert fits[True].model.net.config.friction_hold is structure["friction_hold"]
        if bristle is None:
            assert not structure["friction_hold"] and structure["coulomb_scale"] < 1, structure
            assert r2[True].r2_mean > r2[False].r2_mean + 0.01, (r2[True].r2, r2[False].r2)
            assert min(r2[True].r2) > 0.985, r2[True].r2
            assert fits[True].config.model_config.friction_hold is False  # the training record
            assert TrainConfig().model_config.friction_hold  # the caller's default untouched
            p = robot.params
            path = save_model(tmp_path / "m.pt", fits[True].model, gear_ratio=p.gear_ratio,
                              max_torque=p.max_torque, drive_gain=p.drive_gain)
            loaded = load_checkpoint_model(path, "ur10e")
            assert loaded.net.config.friction_hold is False
            assert np.allclose(evaluate_dataset(loaded, other).r2, r2[True].r2)  # the file predicts the same
        else:
            assert structure["friction_hold"], structure  # held at rest: the hold stays
            assert r2[True].r2_mean >= r2[False].r2_mean - 1e-3, (r2[True].r2, r2[False].r2)
