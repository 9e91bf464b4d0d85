"""Force models trained on multi-sine motion predict rest-to-rest motion of the same robot (issue 19).

The data come from ``independent_generator.py`` (its own Pinocchio arm off nominal, contact wrenches,
current noise) with its stiff LuGre-like bristle friction (``bristle=3e-4``): a joint that stops
keeps the friction it had, the breakaway level of the direction it arrived from. delan-mkf is trained
on a 60 s multi-sine run and scored on 30 s of rest-to-rest motion (quintic moves between random
poses, dwells of 0.3-2 s, some joints holding while others move). On today's main before the fix the
Stribeck and asymmetry levels dropped to 0 at every stop and the presliding play (made for the
position flicker of real logs) delayed the turn after a reversal, so the least-squares start put
part of the Coulomb level into terms that vanish at rest: measured at this size (2 epochs, 32-unit
nets, loaded 2-core VM) main (06358b5) 0.918 on rest-to-rest (per joint 0.82-0.98; the standstill
samples hold 88-99 % of each joint's error), this branch 0.990 (0.983-0.996); the threshold sits
between. docs/models.md, "Rest-to-rest motion".
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from independent_generator import generate, make_plant  # noqa: E402

from delan_ros.data.datasets import dataset_from_recordings  # noqa: E402
from delan_ros.models.zoo import ModelConfig  # noqa: E402
from delan_ros.robot import load_robot  # noqa: E402
from delan_ros.training.config import TrainConfig  # noqa: E402
from delan_ros.training.evaluation import evaluate_dataset  # noqa: E402
from delan_ros.training.trainer import position_flicker, train_model  # noqa: E402

THRESHOLD = 0.98


def test_multi_sine_training_predicts_the_holding_friction_of_rest_to_rest_motion() -> None:
    plant = make_plant("ur10e", 0, bristle=3e-4)
    train = dataset_from_recordings([generate(plant, 60.0, seed=1).recording], robot="ur10e")
    ptp_run = generate(plant, 30.0, seed=3, trajectory="ptp")
    ptp = dataset_from_recordings([ptp_run.recording], robot="ur10e")
    assert (np.abs(ptp.qd) < 0.01).mean() > 0.4  # the run is mostly standstill (dwells + held joints)
    small = ModelConfig(hidden=(32, 32), kin_hidden=(32, 32))
    config = TrainConfig(model="delan-mkf", epochs=2, progress=False, model_config=small)
    result = train_model(train, config, load_robot("ur10e"))
    r2 = evaluate_dataset(result.model, ptp)
    print("rest-to-rest R²", np.round(r2.r2, 4),
          "standstill share of the error", np.round(r2.standstill_error_fraction, 2))
    assert r2.r2_mean >= THRESHOLD, r2.r2
    assert min(r2.r2) > 0.97, r2.r2


def test_position_flicker_tells_logged_positions_from_smooth_ones() -> None:
    t = np.arange(0, 10, 0.01)
    smooth = np.sin(t)[:, None] * np.ones((1, 6))
    assert position_flicker(smooth) == 0.0  # reversals turn once
    rest = 0.3 + np.random.default_rng(0).normal(0, 5e-5, smooth.shape)
    assert position_flicker(np.round(rest, 4)) > 0.05  # a pose at rest, logged in 1e-4 rad quanta


def test_model_files_from_before_the_hold_keep_the_smooth_sign() -> None:
    assert ModelConfig().friction_hold  # new models hold the Stribeck / asymmetry levels at rest
    assert not ModelConfig.from_dict({"stribeck": True, "velocity_asymmetry": True}).friction_hold
