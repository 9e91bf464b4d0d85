"""``delan reproduce``: build the grids of the chosen experiments, run them, write the report."""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from delan_ros.reproduce.cache import ResultCache, code_version
from delan_ros.reproduce.experiments import Experiment
from delan_ros.reproduce.experiments.control import INFERENCE, TABLE5
from delan_ros.reproduce.experiments.forces import FIG5, FIG6, FIG7, FIG8
from delan_ros.reproduce.experiments.table2 import EXPERIMENT as TABLE2
from delan_ros.reproduce.experiments.transport import FIG9, TABLE4
from delan_ros.reproduce.learned import judge, learned_goal, mark, reference_cells
from delan_ros.reproduce.report import RESULT_KEYS, write_json, write_markdown
from delan_ros.reproduce.sizes import SIZES, Sizes

EXPERIMENTS: dict[str, Experiment] = {e.key: e for e in (TABLE2, FIG5, FIG6, FIG7, FIG8, TABLE4, FIG9,
                                                         TABLE5, INFERENCE)}
if tuple(EXPERIMENTS) != RESULT_KEYS:  # the report's sections follow the experiments one to one
    raise RuntimeError(f"experiments {tuple(EXPERIMENTS)} differ from the report's sections {RESULT_KEYS}")


def select(only: str | Sequence[str] | None, sizes: Sizes | None = None) -> list[str]:
    """Experiment keys of ``--only`` (comma separated or a list; None: the sizes' preset, else all nine)."""
    if not only:
        return list(sizes.experiments) if sizes is not None and sizes.experiments else list(EXPERIMENTS)
    keys = [k.strip() for k in (only.split(",") if isinstance(only, str) else only) if k.strip()]
    unknown = [k for k in keys if k not in EXPERIMENTS]
    if unknown:
        raise ValueError(f"unknown experiment(s) {', '.join(unknown)}: expected {', '.join(EXPERIMENTS)}")
    return keys


def grid_cells(keys: Sequence[str], size: Sizes) -> list[dict[str, Any]]:
    """The cells of the experiments ``keys`` at ``size`` (its model selection) and their reference cells."""
    cells = []
    for key in keys:
        own = [c for c in EXPERIMENTS[key].cells(size) if c["model"] == "truth" or size.runs(key, c["model"])]
        models = tuple(dict.fromkeys(c["model"] for c in own if c["kind"] != "inference" and c["model"] != "truth"))
        cells += own + reference_cells(key, size, models)
    return cells


def summarise(key: str, size: Sizes, lookup: Any) -> dict[str, Any]:
    """Experiment ``key``'s summary: rows of the models it ran; those that did not learn have no numbers."""
    failed, judged, hidden = judge(key, [c for c in grid_cells([key], size) if "variant" in c], size, lookup)
    summary = EXPERIMENTS[key].summarise(hidden, size)
    summary["rows"] = [r for r in summary["rows"] if not isinstance(r.get("model"), str)
                       or r["model"].startswith("truth") or size.runs(key, r["model"])]
    mark(key, summary, size, failed, judged)
    if any("trained" in r for r in summary["rows"]):
        summary.setdefault("goals", []).append(learned_goal(key, failed, judged))
    return summary


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores visible, {platform.system()} Python {platform.python_version()}"


def reproduce(out: str | Path, *, sizes: str | Sizes = "quick", only: str | Sequence[str] | None = None,
              address: str | None = None, workers: int = 2, cache_dir: str | Path | None = None,
              progress: bool = True, command: str | None = None, compute: bool = True) -> dict[str, Any]:
    """Run the experiments and write ``out/results.json``, ``out/results.md`` and the figures.

    Args:
        out: output folder. sizes: ``quick``, ``full``, ``ci`` or a :class:`Sizes`.
        only: experiment keys (default all nine). address: a Ray cluster to join (default: a local
            Ray with ``workers`` CPUs). cache_dir: the result cache (default ``out/cache``).
        compute: False writes the report from the cached cells only (the others reported as missing).
    Returns:
        ``{"results": {key: summary}, "figures": [paths], "grid": stats, "wall_s": s}``.
    """
    from delan_ros.reproduce.grid import run_grid
    from delan_ros.reproduce.plots import write_figures

    t0 = time.perf_counter()
    size = SIZES[sizes] if isinstance(sizes, str) else sizes
    keys = select(only, size)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cache = ResultCache(cache_dir or out / "cache")
    cells = grid_cells(keys, size)
    results, stats = run_grid(cells, cache, address=address, workers=workers, progress=progress, compute=compute)

    def lookup(cell: dict[str, Any]) -> dict[str, Any] | None:
        r = results.get(cache.key(cell))
        return None if r is None or "error" in r else r

    summaries = {k: summarise(k, size, lookup) for k in keys}
    figures = write_figures(summaries, out)
    wall = time.perf_counter() - t0
    meta = {"sizes": size.to_dict(), "experiments": keys, "grid": stats.to_dict(), "wall_s": round(wall, 1),
            "code_version": code_version(), "machine": machine(), "address": address or f"local Ray, {workers} CPUs",
            "command": command or " ".join(["delan", "reproduce", *sys.argv[2:]])}
    write_json(out / "results.json", summaries, meta)
    write_markdown(out / "results.md", summaries, meta, figures)
    return {"results": summaries, "figures": figures, "grid": stats.to_dict(), "wall_s": wall}
