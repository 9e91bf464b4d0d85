"""The robot is resolved once, at the edge (issue 21 point 2): the CLI turns ``--robot`` into its params,
and the layers below (bag reading, datasets, training and evaluation, the trained model, the bench)
take that value and never load a robot by name themselves."""

from __future__ import annotations

import ast
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import delan_ros
import delan_ros.robot.params as robot_params_module
from delan_ros.data.bags import read_bag
from delan_ros.data.datasets import dataset_from_recordings, load_dataset
from delan_ros.resources import resource_dir
from delan_ros.robot.params import load_robot_params

PACKAGE = Path(delan_ros.__file__).parent
BAG = resource_dir("bags") / "ur10e_test_same_slice.mcap"
UR10E = load_robot_params("ur10e")  # loaded here, before a test refuses loading

#: modules below the CLI that get the robot as a value
TAKE_A_VALUE = ["data/bagreader.py", "data/datasets.py", "training/commands.py", "models/trained.py",
                "models/bench.py", "diagnose/command.py", "diagnose/data.py"]
RESOLVERS = {"load_robot", "load_robot_params"}


def _called_names(path: Path) -> list[tuple[str, int]]:
    calls = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else ""
            if name in RESOLVERS:
                calls.append((name, node.lineno))
    return calls


@pytest.mark.parametrize("module", TAKE_A_VALUE)
def test_lower_layers_do_not_resolve_the_robot_name(module: str) -> None:
    assert _called_names(PACKAGE / module) == [], f"{module} loads a robot by name: take the params value"


def test_the_cli_resolves_the_robot_of_every_verb_that_takes_one() -> None:
    source = (PACKAGE / "cli.py").read_text(encoding="utf-8")
    tree = ast.parse(source)
    handlers = {node.name: node for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}
    for verb in ("train", "evaluate", "import", "info", "simulate", "calibrate", "replay", "diagnose"):
        body = ast.unparse(handlers[f"_run_{verb}"])
        assert "robot_params(" in body, f"delan {verb} hands the robot name down"


@pytest.fixture
def no_loading(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any robot loaded by name from here on fails the test."""
    def refuse(robot: object) -> None:
        raise AssertionError(f"robot {robot!r} loaded below the edge")

    monkeypatch.setattr(robot_params_module, "load_robot_params", refuse)


def test_a_params_value_is_read_without_loading_a_robot(no_loading: None) -> None:
    params = replace(UR10E, name="my_arm")  # an own params file: known only as a value
    rec = read_bag(BAG, params)
    assert rec.joint_names == params.joint_names
    ds = load_dataset([BAG], params)
    assert ds.robot == "my_arm" and len(ds) == len(rec)
    unmeasured = replace(rec, tcp_pose=None, tcp_twist=None)  # kinematics from the params' FK
    fk = dataset_from_recordings([unmeasured], robot=params)
    assert fk.robot == "my_arm"
    np.testing.assert_allclose(fk.tcp_pose[:, :3], ds.tcp_pose[:, :3], atol=2e-3)  # FK = measured flange
