"""Corrupt or useless inputs are said, not swallowed (issue 23 point 11): train / evaluate / diagnose
given a corrupt CSV say how many rows they dropped (as ``delan import`` does), and ``train`` refuses
the data of an arm that stands still."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from delan_ros.cli import main
from delan_ros.data.bags import write_recording
from delan_ros.data.recording import Recording
from delan_ros.resources import resource_dir

MODEL = resource_dir("trained_models") / "ur10e_delan_motor.pt"
HOME = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])


def _log(path: Path, n: int = 600, amplitude: float = 0.4, seed: int = 0) -> Path:
    """An identification log (19 columns: t, q, qd, current) with rows 11 and 21 corrupt."""
    rng = np.random.default_rng(seed)
    t = 10.0 + np.arange(n) * 0.01
    w = 2 * np.pi * 0.4
    q = HOME + amplitude * np.sin(w * t[:, None] + np.arange(6))
    qd = amplitude * w * np.cos(w * t[:, None] + np.arange(6))
    current = np.sin(q) + 0.05 * rng.normal(size=(n, 6))
    rows = [",".join(f"{v:.6f}" for v in row) for row in np.hstack([t[:, None], q, qd, current])]
    rows[10] = ",".join(rows[10].split(",")[:7])  # line 11: wrong column count
    rows[20] = rows[20].replace(rows[20].split(",")[3], "nan", 1)  # line 21: not a number
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("verb", ["train", "evaluate", "diagnose"])
def test_a_corrupt_csv_given_directly_says_how_many_rows_were_dropped(verb, tmp_path, capsys,
                                                                    caplog) -> None:
    csv = _log(tmp_path / "run.csv")
    argv = {"train": ["train", str(csv), "--model", "ffnn", "--robot", "ur10e", "--out",
                      str(tmp_path / "m.pt"), "--epochs", "1", "--prior-steps", "0",
                      "--no-progress"],
            "evaluate": ["evaluate", str(MODEL), str(csv), "--report", str(tmp_path / "e.json")],
            "diagnose": ["diagnose", str(csv), "--robot", "ur10e", "--report",
                         str(tmp_path / "d.json")]}[verb]
    assert main(argv) == 0
    # a warning (the CLI prints it on stderr) with the summary `delan import` prints
    err = capsys.readouterr().err + caplog.text
    assert "600 rows, kept 598, dropped 2" in err
    assert "wrong column count: lines 11" in err and "not a number: lines 21" in err


def _still_bag(path: Path, seconds: float = 4.0, rate: float = 500.0) -> Path:
    """The arm standing at HOME: sensor noise on the positions, velocities and currents only."""
    rng = np.random.default_rng(1)
    n = int(seconds * rate)
    stamps = (1_000_000_000 + np.arange(n) * 1e9 / rate).astype(np.int64)
    q = HOME + 1e-5 * rng.normal(size=(n, 6))
    qd = 2e-4 * rng.normal(size=(n, 6))
    current = np.array([0.0, 4.0, 2.0, 0.3, 0.1, 0.0]) + 0.02 * rng.normal(size=(n, 6))
    write_recording(path, Recording(stamps=stamps, q=q, qd=qd, current=current))
    return path


def test_train_refuses_an_arm_that_stands_still(tmp_path, capsys) -> None:
    bag = _still_bag(tmp_path / "still.mcap")
    out = tmp_path / "m.pt"
    code = main(["train", str(bag), "--model", "delan-motor", "--robot", "ur10e", "--out", str(out),
                 "--epochs", "2", "--prior-steps", "10", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and err[0].startswith("ERROR: the arm barely moves")
    assert not out.exists()


def test_joints_that_do_not_move_are_named() -> None:
    from delan_ros.training.excitation import check_excitation

    t = np.arange(2000) * 0.002
    q = np.tile(HOME, (t.size, 1))
    qd = np.zeros_like(q)
    q[:, :4] += 0.5 * np.sin(2 * t)[:, None]  # the wrists 2 and 3 stay
    qd[:, :4] = np.cos(2 * t)[:, None]
    names = [f"j{k}" for k in range(6)]
    warning = check_excitation(q, qd, names)
    assert warning is not None and warning.startswith("2 joint(s) barely move") and "(j4, j5)" in warning
    qd[:, 4:] = 1.0  # fast but going nowhere is not motion either: the range counts too
    assert "(j4, j5)" in check_excitation(q, qd, names)
    q[:, 4:] += 0.5 * np.sin(2 * t)[:, None]
    assert check_excitation(q, qd, names) is None
