"""`delan train`'s summary says why training ended and at which epoch (issue 20.7: it stopped at
epoch 27 of 150 without a word, and said "1 trajectories")."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from delan_ros.cli import main
from delan_ros.models.zoo import ModelConfig
from delan_ros.robot.params import load_robot_params
from delan_ros.training.commands import train_from_files
from delan_ros.training.config import TrainConfig

SMALL = ModelConfig(hidden=(16, 16), kin_hidden=(16, 16), blackbox_hidden=(16, 16))


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "--robot", "ur5e", "--duration", "2", "--rate", "100", "--out", str(out),
                 "--no-progress"]) == 0
    return next(out.glob("*.mcap"))


def _train(bag: Path, tmp_path: Path, **config) -> tuple[dict, str]:
    cfg = TrainConfig(model="ffnn", batch_size=64, prior_steps=10, progress=False,
                      model_config=SMALL, **config)
    result, text = train_from_files([bag], load_robot_params("ur5e"), tmp_path / "m.pt", cfg)
    return result.metrics, text


def test_early_stopping_says_why_and_when(bag, tmp_path):
    # lr 0: the validation loss never improves after the first epoch, so patience 2 ends epoch 3
    metrics, text = _train(bag, tmp_path, epochs=50, patience=2, lr=0.0, lr_physics=0.0)
    assert metrics["epochs"] == 3
    assert ("stopped early at epoch 3 of 50: the validation loss had not improved for 2 epochs "
            "(early stopping); kept the weights of epoch 1") in text
    assert re.search(r"\(1 trajectory, \d+ held out", text), text


def test_time_cap_and_full_run_say_so(bag, tmp_path):
    _, text = _train(bag, tmp_path, epochs=50, max_minutes=1e-9)
    assert "stopped at epoch 1 of 50: the 1e-09 min cap (--max-minutes) was reached" in text
    metrics, text = _train(bag, tmp_path, epochs=2)
    assert metrics["epochs"] == 2 and "ran all 2 epochs (--epochs)" in text


def test_the_friction_structure_it_chose_is_said(bag, tmp_path, capsys):
    """The least-squares start's choice (docs/models.md, "Friction structure") is one line of the
    summary; ``--fixed-friction`` keeps the configured structure and says nothing of it."""
    out = tmp_path / "m.pt"
    argv = ["train", str(bag), "--model", "delan-motor", "--robot", "ur5e", "--out", str(out),
            "--epochs", "0", "--prior-steps", "10", "--no-progress"]
    assert main(argv) == 0
    line = re.search(r"friction structure: (held at standstill|memoryless \(not held at standstill\)), "
                     r"Coulomb velocity scale x (1|0\.25|0\.1|4) \((the configured one: no other start was \d+% "
                     r"better on validation|validation loss [\d.e-]+ against [\d.e-]+ for the configured "
                     r"one; --fixed-friction keeps that)\)",
                     capsys.readouterr().out)
    assert line, "no friction structure line"
    assert main([*argv, "--fixed-friction"]) == 0
    assert "friction structure" not in capsys.readouterr().out
