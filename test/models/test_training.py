"""Training on data simulated from the nominal model: every physics model learns it; force models."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from delan_ros.models.registry import MODELS
from delan_ros.models.zoo import ModelConfig
from delan_ros.robot import load_robot
from delan_ros.training.config import TrainConfig
from delan_ros.training.evaluation import evaluate_dataset
from delan_ros.training.trainer import train_model

sys.path.insert(0, str(Path(__file__).parent))
from nominal_data import nominal_dataset  # noqa: E402

SMALL = dict(hidden=(32, 32), kin_hidden=(32, 32), blackbox_hidden=(32, 32))


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur10e")


@pytest.fixture(scope="module")
def data(robot):
    return nominal_dataset(robot, 6, seconds=5.0, seed=0), nominal_dataset(robot, 3, seconds=5.0, seed=1)


def _config(name: str, **model: object) -> TrainConfig:
    return TrainConfig(model=name, epochs=4, batch_size=128, lr=1e-3, prior_steps=300, progress=False,
                       threads=1, model_config=ModelConfig(**{**SMALL, **model}))  # type: ignore[arg-type]


PHYSICS = [n for n, s in MODELS.items() if s.rigid]


@pytest.mark.parametrize("name", PHYSICS)
def test_physics_model_learns_nominal_data(name, robot, data) -> None:
    train, test = data
    result = train_model(train, _config(name), robot)
    score = evaluate_dataset(result.model, test)
    print(f"{name}: held-out R2 {score.r2_mean:.4f} per joint {np.round(score.r2, 4).tolist()}")
    assert score.r2_mean > 0.99, (name, score.r2)
    assert result.history and result.metrics["validation"]["r2_mean"] > 0.99


@pytest.mark.parametrize("name", ["delan-motor", "delan-mkf"])
def test_motor_models_learn_asymmetric_friction(name, robot) -> None:
    train = nominal_dataset(robot, 6, seconds=5.0, seed=4, friction=True)
    test = nominal_dataset(robot, 3, seconds=5.0, seed=5, friction=True)
    score = evaluate_dataset(train_model(train, _config(name), robot).model, test)
    assert score.r2_mean > 0.99, (name, score.r2)


def test_external_force_models_beat_delan_and_mkf_learns_the_jacobian(robot) -> None:
    # many short runs: the learned kinematics must cover the configurations of the held-out runs
    train = nominal_dataset(robot, 24, seconds=1.5, seed=2, wrench_scale=40.0)
    test = nominal_dataset(robot, 6, seconds=1.5, seed=3, wrench_scale=40.0)
    scores, models = {}, {}
    for name in ("delan", "delan-mkf", "delan-mjf"):
        cfg = _config(name)
        cfg.epochs = 6
        models[name] = train_model(train, cfg, robot).model
        scores[name] = evaluate_dataset(models[name], test).r2_mean
    print("R2 with an external wrench:", scores)
    assert scores["delan-mkf"] > scores["delan"] + 0.05
    assert scores["delan-mjf"] > scores["delan"] + 0.05
    assert min(scores["delan-mkf"], scores["delan-mjf"]) > 0.97
    # the learned Jacobian of delan-mkf (kinematics learned from poses only, no Jacobian prior)
    J = models["delan-mkf"].kinematics(test.q)["J_base"]
    J_ref = robot.jacobian_batch(test.q)
    rel = np.linalg.norm(J - J_ref, axis=(1, 2)) / np.linalg.norm(J_ref, axis=(1, 2))
    print(f"delan-mkf Jacobian: median relative error {np.median(rel):.4f}, 95 % {np.quantile(rel, .95):.4f}")
    assert np.median(rel) < 0.1


def test_data_fraction_and_bad_settings(robot, data) -> None:
    train, _ = data
    cfg = _config("delan-motor")
    cfg.data_fraction, cfg.epochs, cfg.prior_steps = 0.2, 1, 10
    result = train_model(train, cfg, robot)
    assert result.data_summary["train_samples"] < 0.25 * len(train)
    for key, value in (("data_fraction", 1.5), ("val_fraction", 0.0), ("lam", -1.0)):
        bad = _config("delan")
        setattr(bad, key, value)
        with pytest.raises(ValueError):
            train_model(train, bad, robot)
    with pytest.raises(ValueError, match="unknown model"):
        train_model(train, _config("delan-xyz"), robot)
