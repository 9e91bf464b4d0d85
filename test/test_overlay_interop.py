"""An overlay written by `delan diagnose --write-overlay` drives `delan simulate --effects`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from delan_ros.cli import main
from delan_ros.sim.overlay import load_overlay

OVERLAY = Path(__file__).resolve().parents[1] / "docs" / "diagnose" / "ur10e_real_overlay.yaml"


def test_simulate_takes_a_diagnose_overlay(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    assert main(["simulate", "--robot", "ur10e", "--out", str(out), "--trajectories", "1",
                 "--duration", "1", "--effects", str(OVERLAY), "--no-progress"]) == 0
    truth = json.loads((out / "truth.json").read_text())["effects"]
    expected = load_overlay(OVERLAY, "ur10e")
    assert set(truth) == set(expected) and expected
    for name, params in expected.items():
        for key, value in params.items():
            np.testing.assert_allclose(truth[name][key], value)


def test_simulate_refuses_an_overlay_for_another_robot(tmp_path: Path, capsys) -> None:
    assert main(["simulate", "--robot", "ur5", "--out", str(tmp_path / "sim"), "--trajectories", "1",
                 "--duration", "1", "--effects", str(OVERLAY), "--no-progress"]) == 1
    assert "not 'ur5'" in capsys.readouterr().err
