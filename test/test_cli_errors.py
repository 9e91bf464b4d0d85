"""Bad robot and params files give one ``ERROR:`` line naming the file and exit 1, never a traceback
(issue 23 point 10), for every verb that reads them."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from delan_ros.cli import main
from delan_ros.resources import params_path, resource_dir

BAG = resource_dir("bags") / "ur10e_test_same_slice.mcap"
UR10E = params_path("ur10e").read_text()

#: robot parameter files that are not: name -> content
ROBOT_FILES = {
    "broken_yaml": "robot: [unclosed\n  x: {",
    "binary": bytes(range(128, 256)) * 8,
    "links_a_number": "name: mine\nlinks: 5\n",
    "mass_a_word": re.sub(r"mass: *[0-9.]+", "mass: heavy", UR10E, count=1),
    "no_name": re.sub(r"(?m)^name: .*\n", "", UR10E),
}

#: verb -> argv with ROBOT (and OUT, a folder for outputs)
ROBOT_VERBS = {
    "import": ["import", "OUT/log.csv", "--robot", "ROBOT", "--out", "OUT/x.mcap"],
    "diagnose": ["diagnose", str(BAG), "--robot", "ROBOT", "--report", "OUT/d.json"],
    "replay": ["replay", str(BAG), "--model", "nominal", "--robot", "ROBOT", "--out", "OUT/r.mcap"],
    "simulate": ["simulate", "--robot", "ROBOT", "--duration", "0.5", "--out", "OUT/sim"],
    "info": ["info", str(BAG), "--robot", "ROBOT"],
    "excite": ["excite", "--robot", "ROBOT", "--duration", "20", "--out", "OUT/ex"],
    "train": ["train", str(BAG), "--model", "ffnn", "--robot", "ROBOT", "--out", "OUT/m.pt"],
}

#: estimator params files that are not
PARAMS_FILES = {
    "broken_yaml": "estimator: {ros__parameters: [",
    "binary": bytes(range(128, 256)) * 8,
    "a_list": "- estimator\n- ros__parameters\n",
    "gain_a_word": "estimator:\n  ros__parameters:\n    observer_gain: fast\n",
}

PARAMS_VERBS = {
    "replay": ["replay", str(BAG), "--model", "nominal", "--out", "OUT/r.mcap", "--params", "FILE"],
    "diagnose": ["diagnose", str(BAG), "--robot", "ur10e", "--report", "OUT/d.json",
                 "--params-file", "FILE"],
    "evaluate": ["evaluate", str(resource_dir("trained_models") / "ur10e_delan_motor.pt"), str(BAG),
                 "--report", "OUT/e.json", "--params-file", "FILE"],
}


def _write(path: Path, content: str | bytes) -> Path:
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def _one_error_line(code: int, err: str, bad: Path) -> None:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and lines[0].startswith("ERROR:"), err
    assert str(bad) in lines[0]  # the message names the file


@pytest.mark.parametrize("verb", list(ROBOT_VERBS))
@pytest.mark.parametrize("case", list(ROBOT_FILES))
def test_bad_robot_file(verb, case, tmp_path, capsys) -> None:
    bad = _write(tmp_path / f"{case}.yaml", ROBOT_FILES[case])
    (tmp_path / "log.csv").write_text("1,2,3\n")
    argv = [str(bad) if a == "ROBOT" else a.replace("OUT", str(tmp_path)) for a in ROBOT_VERBS[verb]]
    code = main(argv)
    _one_error_line(code, capsys.readouterr().err, bad)


#: (verb, case): diagnose and evaluate read only the topic names and frames of a params file
PARAMS_CASES = [(verb, case) for case in PARAMS_FILES for verb in PARAMS_VERBS
                if verb == "replay" or case != "gain_a_word"]


@pytest.mark.parametrize("verb,case", PARAMS_CASES, ids=[f"{c}-{v}" for v, c in PARAMS_CASES])
def test_bad_params_file(verb, case, tmp_path, capsys) -> None:
    bad = _write(tmp_path / f"{case}.yaml", PARAMS_FILES[case])
    argv = [str(bad) if a == "FILE" else a.replace("OUT", str(tmp_path)) for a in PARAMS_VERBS[verb]]
    code = main(argv)
    _one_error_line(code, capsys.readouterr().err, bad)
    assert not any(p.suffix in (".mcap", ".json") for p in tmp_path.iterdir())  # nothing written
