"""The nodes are thin shells (issue 21 point 3): a node calls the public methods and reads the status
values of its core objects (what it builds from delan_ros classes), it does not reach through them
(``self.core.detector.events``), write their attributes (``core.config = cfg``) or touch a
``_private`` name of theirs; and a node module stays short."""

from __future__ import annotations

import ast
from pathlib import Path

NODES = Path(__file__).resolve().parents[1] / "delan_ros" / "nodes"
MAX_LINES = 250


def _delan_names(tree: ast.Module) -> set[str]:
    """Names a module imports from delan_ros (except the nodes' own helpers)."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("delan_ros") \
                and not (node.module or "").startswith("delan_ros.nodes"):
            names.update(alias.asname or alias.name for alias in node.names)
    return names


def _mentions(expr: ast.AST | None, names: set[str]) -> bool:
    return expr is not None and any(isinstance(n, ast.Name) and n.id in names for n in ast.walk(expr))


def _core_attributes(tree: ast.Module) -> set[str]:
    """``self.<x>`` holding a delan_ros object: built by a call of an imported delan_ros name, or
    annotated with one."""
    imported = _delan_names(tree)
    found = set()
    for node in ast.walk(tree):
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call) \
                and _mentions(node.value.func, imported):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign) and _mentions(node.annotation, imported):
            targets = [node.target]
        for t in targets:
            if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) and t.value.id == "self":
                found.add(t.attr)
    return found


def _is_core(expr: ast.expr, attrs: set[str], aliases: set[str]) -> bool:
    if isinstance(expr, ast.Name):
        return expr.id in aliases
    return (isinstance(expr, ast.Attribute) and isinstance(expr.value, ast.Name)
            and expr.value.id == "self" and expr.attr in attrs)


def violations(source: str) -> list[str]:
    """Every reach into a core object in a node module's source, as 'line: text'."""
    tree = ast.parse(source)
    attrs = _core_attributes(tree) | {"core"}
    aliases = {"core"}  # core = self.core, and the like
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and _is_core(node.value, attrs, set()):
            aliases.update(t.id for t in node.targets if isinstance(t, ast.Name))
    bad = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        inner = node.value
        if isinstance(inner, ast.Attribute) and _is_core(inner.value, attrs, aliases):
            bad.append(f"{node.lineno}: {ast.unparse(node)} (through a core object)")
        elif _is_core(inner, attrs, aliases) and node.attr.startswith("_"):
            bad.append(f"{node.lineno}: {ast.unparse(node)} (a private core name)")
        elif _is_core(inner, attrs, aliases) and isinstance(node.ctx, ast.Store):
            bad.append(f"{node.lineno}: {ast.unparse(node)} (writes a core attribute)")
    return sorted(set(bad))


def test_the_checker_sees_each_kind_of_reach() -> None:
    source = ("from delan_ros.estimation.core import EstimatorCore\n"
              "class N:\n"
              "    def __init__(self):\n"
              "        self.core = EstimatorCore()\n"
              "        self.thing = EstimatorCore()\n"
              "    def f(self, cfg):\n"
              "        core = self.core\n"
              "        core.config = cfg\n"
              "        self.thing._held = None\n"
              "        return self.thing.detector.events, self.core.status().fault, core.flush()\n")
    found = violations(source)
    assert len(found) == 3, found
    assert [f.split(":")[0] for f in found] == ["10", "8", "9"]


def test_no_node_reaches_into_its_core() -> None:
    bad = {path.name: violations(path.read_text()) for path in sorted(NODES.glob("*.py"))}
    assert not any(bad.values()), {k: v for k, v in bad.items() if v}


def test_node_modules_are_short() -> None:
    long = {p.name: n for p in NODES.glob("*.py") if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long
