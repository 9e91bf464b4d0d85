"""The package's imports point one way: no cycle, and every import (function-local ones included)
points to a module of the same or a lower layer of :data:`LAYERS`."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "delan_ros"

# The layers of delan_ros, bottom to top: a folder (or top-level module) of the package imports only
# from its own layer and the ones below. "__init__" is the package itself (its version).
LAYERS = (
    "__init__",
    "resources",    # files of the package (params, bags, models) found installed or in the tree
    "topics",       # topic names, message types, frames (CONTRACT)
    "foxglove_layout",  # the Foxglove layout of those topics (docs/foxglove)
    "joint_names",
    "metrics",
    "robot",        # robot params and the Pinocchio model
    "data",         # bags, importers, recordings, frames, datasets
    "sim",          # the effect catalogue, overlays, the simulator
    "models",       # nominal and learned models, inference
    "training",
    "estimation",   # the estimator core, replay
    "diagnose",
    "excite",
    "rtde",
    "reproduce",
    "nodes",        # thin rclpy shells
    "cli_args",
    "cli_robot",
    "cli",          # the one CLI module
    "own_arm",      # the own-arm chain: drives the CLI
)


def import_graph(package: Path) -> dict[str, dict[str, int]]:
    """{module: {imported module of the package: line}} from every import statement (ast.walk)."""
    root = package.name
    files: dict[str, Path] = {}
    for f in package.rglob("*.py"):
        parts = list(f.relative_to(package.parent).with_suffix("").parts)
        files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f

    def owner(name: str) -> str | None:  # the module a dotted name lives in
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, dict[str, int]] = {m: {} for m in files}
    for module, f in files.items():
        here = module if f.name == "__init__.py" else module.rpartition(".")[0]
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            targets: list[str | None] = []
            if isinstance(node, ast.Import):
                targets = [owner(a.name) for a in node.names if a.name.split(".")[0] == root]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = here.split(".")[:len(here.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                if base.split(".")[0] == root:
                    targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else owner(base)
                               for a in node.names]
            for t in targets:
                if t is not None and t != module:
                    graph[module].setdefault(t, node.lineno)
    return graph


def cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(graph[start]))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(graph[w])))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _describe(graph: dict[str, dict[str, int]], comp: list[str]) -> str:
    return "; ".join(f"{a}:{line} -> {b}" for a in comp for b, line in graph[a].items() if b in comp)


def layer(module: str) -> str:
    """The layer of a module: the first name below the package (``delan_ros.data.cdr`` -> data)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def upward_imports(graph: dict[str, dict[str, int]], layers: tuple[str, ...] = LAYERS) -> list[str]:
    """``module:line -> imported (layer < layer)`` for every import of a higher layer."""
    rank = {name: k for k, name in enumerate(layers)}
    return [f"{a}:{line} -> {b} ({layer(a)} < {layer(b)})" for a, deps in sorted(graph.items())
            for b, line in deps.items() if rank[layer(b)] > rank[layer(a)]]


def test_every_module_is_in_a_layer() -> None:
    missing = sorted({layer(m) for m in import_graph(PACKAGE)} - set(LAYERS))
    assert not missing, f"place these in LAYERS (test/test_import_graph.py): {missing}"


def test_imports_point_to_the_same_or_a_lower_layer() -> None:
    up = upward_imports(import_graph(PACKAGE))
    assert not up, "upward imports:\n" + "\n".join(up)


def test_an_upward_function_local_import_is_found(tmp_path: Path) -> None:
    pkg = tmp_path / "toy"
    (pkg / "low").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "low" / "__init__.py").write_text("")
    (pkg / "low" / "a.py").write_text("def f():\n    from toy import high\n    return high\n")
    (pkg / "high.py").write_text("from toy.low import a\n")
    graph = import_graph(pkg)
    assert upward_imports(graph, ("__init__", "low", "high")) == ["toy.low.a:2 -> toy.high (low < high)"]
    assert upward_imports(graph, ("__init__", "high", "low")) == ["toy.high:1 -> toy.low.a (high < low)"]


def test_the_package_has_no_import_cycle() -> None:
    graph = import_graph(PACKAGE)
    assert len(graph) > 50 and sum(map(len, graph.values())) > 100  # the walk found the imports
    found = cycles(graph)
    assert not found, "import cycles: " + " | ".join(_describe(graph, c) for c in found)


def test_a_cycle_through_a_function_local_import_is_found(tmp_path: Path) -> None:
    pkg = tmp_path / "toy"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from toy.sub import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from ..c import g\n    return g\n")
    (pkg / "c.py").write_text("import os\n\n\ndef g():\n    import toy.a\n    return toy.a\n")
    (pkg / "d.py").write_text("from toy import a\n")  # imports into the cycle, not part of it
    graph = import_graph(pkg)
    assert graph["toy.sub.b"] == {"toy.c": 2} and graph["toy.d"] == {"toy.a": 1}
    assert cycles(graph) == [["toy.a", "toy.c", "toy.sub.b"]]
