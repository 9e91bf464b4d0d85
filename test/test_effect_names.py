"""Effects are known by name in one place: their catalogue module (issue 21).

Every decision about an effect (fit kind, search, look-alikes, plant and overlay-model hooks) is a
hook on its component in ``delan_ros/sim/catalogue/<effect>.py``; the model-term side lives in
``delan_ros/models/terms/``. Outside them no code names an effect: the test reads every module's
string literals (docstrings and comments are documentation and may name them) and fails on one that
contains a name of the catalogue. What may still name effects are effect *sets as data* (presets,
experiment definitions), listed below with the reason, and words that only look alike.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from delan_ros.sim.catalogue import CATALOGUE

PACKAGE = Path(__file__).resolve().parents[1] / "delan_ros"
#: Where effects are defined: their components and their model terms.
HOMES = ("sim/catalogue/", "models/terms/")
#: Modules (or folders) that hold effect sets as data (an edge: validated where they are read) or
#: name them in user-facing text, with the reason.
DATA = {
    "own_arm.py": "the simulated own arm's effects (a preset)",
    "sim/motor.py": "the paper's motor-side friction and the 'realistic' preset",
    "reproduce/": "the paper reproduction: its experiments' plant effects and their notes",
    "cli.py": "help texts: --effect examples",
    "cli_robot.py": "help texts: --effect examples",
}
#: Same words, other meanings: (module, word) -> what it is there.
HOMONYMS = {
    ("rtde/protocol.py", "payload"): "an RTDE output field",
    ("data/datasets.py", "payload"): "the name of a data split",
    ("sim/forces.py", "payload"): "a phase of the transport force scenario",
    ("models/heads.py", "rotor_inertia"): "a least-squares coefficient of the motor friction head",
    ("robot/model.py", "payload"): "the robot model's own payload (RobotModel.with_payload)",
}


def _docstrings(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = getattr(node, "body", [])
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def effect_literals(package: Path, names: tuple[str, ...]) -> list[str]:
    """``module:line name`` for each string literal outside the homes that names an effect."""
    pattern = re.compile(r"(?<![A-Za-z0-9_])(" + "|".join(map(re.escape, names)) + r")(?![A-Za-z0-9_])")
    hits = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package).as_posix()
        if rel.startswith(HOMES + tuple(DATA)):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
                for name in pattern.findall(node.value):
                    if (rel, name) not in HOMONYMS:
                        hits.append(f"{rel}:{node.lineno} {name}")
    return hits


def test_no_module_outside_the_catalogue_names_an_effect():
    assert effect_literals(PACKAGE, CATALOGUE.names) == []


def test_the_scan_finds_a_named_effect(tmp_path: Path):
    (tmp_path / "decide.py").write_text('"""Names stribeck in its docstring only."""\n\n'
                                        'def f(e):\n    return "time_delay" in e  # stribeck\n')
    assert effect_literals(tmp_path, CATALOGUE.names) == ["decide.py:4 time_delay"]


def test_the_allowed_lists_are_current():
    for rel in list(DATA) + [rel for rel, _ in HOMONYMS]:
        assert (PACKAGE / rel).exists(), rel
