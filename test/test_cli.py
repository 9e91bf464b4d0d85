"""The ``delan`` command line: every verb has help, errors are one ERROR line."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from delan_ros.cli import build_parser, main

VERBS = ["import", "info", "simulate", "train", "evaluate", "replay", "diagnose", "bench",
         "rtde-record", "rtde-serve", "reproduce"]


def test_every_contract_verb_is_registered():
    sub = next(a for a in build_parser()._actions if a.dest == "verb")
    assert set(VERBS) <= set(sub.choices)


@pytest.mark.parametrize("verb", VERBS)
def test_help(verb, capsys):
    with pytest.raises(SystemExit) as done:
        main([verb, "--help"])
    assert done.value.code == 0
    assert "usage: delan " + verb in capsys.readouterr().out


def test_missing_file_fails_early(capsys):
    with pytest.raises(SystemExit) as done:
        main(["import", "/nonexistent.csv", "--robot", "ur10e", "--out", "x.mcap"])
    assert done.value.code == 2
    assert "no such file" in capsys.readouterr().err


def test_console_entry_point_runs():
    out = subprocess.run([sys.executable, "-m", "delan_ros.cli", "--help"], capture_output=True,
                         text=True, timeout=60, check=True)
    assert "rtde-record" in out.stdout


ALL_VERBS = sorted(next(a for a in build_parser()._actions if a.dest == "verb").choices)


@pytest.mark.parametrize("verb", ALL_VERBS)
def test_help_has_a_description_and_an_example(verb, capsys):
    """Issue 20.8: info, evaluate and bench had neither; a newcomer guessed the arguments."""
    with pytest.raises(SystemExit):
        main([verb, "--help"])
    out = capsys.readouterr().out
    usage, _, rest = out.partition("\n\n")
    description = rest.split("\noptions:")[0].split("\npositional arguments:")[0]
    assert len(description.split()) >= 8, out
    assert re.search(rf"^examples?:\s*\n?\s*delan {verb} ", description, re.M), out


def test_diagnose_and_train_take_the_robot_the_bag_records(tmp_path, capsys):
    """Issue 20.8: diagnose required --robot even when the bag records it (train too)."""
    sim = tmp_path / "sim"
    assert main(["simulate", "--robot", "ur5e", "--duration", "3", "--rate", "100", "--preset",
                 "realistic", "--out", str(sim), "--no-progress"]) == 0  # records robot: ur5e
    report = tmp_path / "d.json"
    assert main(["diagnose", str(next(sim.glob("*.mcap"))), "--report", str(report)]) == 0
    assert json.loads(report.read_text())["robot"] == "ur5e"
    capsys.readouterr()
    plain = tmp_path / "anonymous.csv"
    plain.write_text("t\n")
    assert main(["train", str(plain), "--model", "ffnn", "--out", str(tmp_path / "m.pt")]) == 1
    assert "does not record its robot: give --robot" in capsys.readouterr().err
