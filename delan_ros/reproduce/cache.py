"""On-disk result cache: one JSON file per cell, named by the hash of its configuration and code version.

The code version is the hash of every ``delan_ros`` source file a cell's result can depend on (the
core, ``params/``, and the cell code of this package; not the experiment, report and plot modules,
whose effect on a cell is its configuration), so a rerun after a code change recomputes everything
and a rerun without one computes only cells whose configuration changed or that never finished.
"""

from __future__ import annotations

import hashlib
import json
from functools import lru_cache
from pathlib import Path
from typing import Any

from delan_ros.data.outputs import write_text_atomic

PACKAGE = Path(__file__).resolve().parents[1]
# what a cell computes is its configuration (the cell dict) run by cells.py / data.py and the core;
# the rest of the reproduce package only builds the cells and writes the report
CELL_CODE = ("reproduce/cells.py", "reproduce/data.py")
NOT_CODE = ("cli.py", "cli_args.py", "cli_robot.py")  # the command line: options only


def _counts(rel: str) -> bool:
    if "__pycache__" in rel or rel in NOT_CODE:
        return False
    return not rel.startswith("reproduce/") or rel in CELL_CODE


@lru_cache(maxsize=1)
def code_version() -> str:
    """sha256 (16 hex digits) of the delan_ros sources and params a cell's result depends on."""
    h = hashlib.sha256()
    files = sorted(PACKAGE.rglob("*.py")) + sorted((PACKAGE.parent / "params").glob("*.yaml"))
    for path in files:
        rel = path.relative_to(PACKAGE).as_posix() if path.is_relative_to(PACKAGE) else "params/" + path.name
        if _counts(rel):
            h.update(rel.encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cell_key(cell: dict[str, Any], version: str | None = None) -> str:
    """Cache key of a cell: sha256 of its canonical JSON and the code version."""
    text = json.dumps(cell, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(f"{version or code_version()}|{text}".encode()).hexdigest()[:24]


class ResultCache:
    """Results of cells as ``<dir>/<key>.json`` (``{"cell": ..., "result": ...}``), written atomically."""

    def __init__(self, directory: str | Path, version: str | None = None) -> None:
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.version = version or code_version()

    def key(self, cell: dict[str, Any]) -> str:
        return cell_key(cell, self.version)

    def get(self, cell: dict[str, Any]) -> dict[str, Any] | None:
        """The cached result of a cell, None when absent or unreadable (it is then recomputed)."""
        path = self.dir / f"{self.key(cell)}.json"
        try:
            return json.loads(path.read_text(encoding="utf-8"))["result"]
        except (OSError, ValueError, KeyError):
            return None

    def put(self, cell: dict[str, Any], result: dict[str, Any]) -> None:
        path = self.dir / f"{self.key(cell)}.json"
        write_text_atomic(path, json.dumps({"cell": cell, "version": self.version,
                                            "result": result}))
