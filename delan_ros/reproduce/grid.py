"""Runs a grid of cells as Ray tasks: cached cells are read, the others computed, one progress bar.

Ray is imported here only, when a grid runs (the estimator, the nodes and the core never import it).
A local Ray instance is started with ``workers`` CPUs unless one is already initialised in this
process or ``address`` names a cluster (``ray start --head`` / KubeRay); for a cluster the repository's
``delan_ros/`` and ``params/`` travel with the tasks (Ray ``working_dir``), its dependencies
(requirements.txt) must be installed on the nodes.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from typing import Any, Sequence

from delan_ros.reproduce.cache import PACKAGE, ResultCache

# what of the repository is not shipped to a cluster's workers (they need delan_ros/ and params/)
SHIP_EXCLUDES = [".git", ".venv", "out", "bags", "trained_models", "docs", "test", "bench", "build",
                 "install", "log", "*.mcap", "*.pt", "__pycache__"]
REAL_TRAIN_S = 380.0  # seconds of the real UR10e train split (its rows at about 100 Hz)
BLACKBOX_COST = 0.4  # an ffnn epoch against a DeLaN one (measured at the quick sizes: 0.7 s against 1.4-3 s)


@dataclass
class GridStats:
    """What a grid run did: cells in all, read from the cache, computed, failed; wall and cell seconds."""

    cells: int = 0
    cached: int = 0
    computed: int = 0
    failed: int = 0
    missing: int = 0  # not in the cache and not computed (``compute=False``)
    wall_s: float = 0.0
    cell_seconds: list[float] = field(default_factory=list)
    cell_cpu_seconds: list[float] = field(default_factory=list)
    workers: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        busy, cpu = sum(self.cell_seconds), sum(self.cell_cpu_seconds)
        return {"cells": self.cells, "cached": self.cached, "computed": self.computed,
                "failed": self.failed, "missing": self.missing, "wall_s": round(self.wall_s, 1),
                "workers": self.workers,
                "cell_seconds_total": round(busy, 1),
                "cell_seconds_mean": round(busy / len(self.cell_seconds), 2) if self.cell_seconds else None,
                "cell_cpu_seconds_total": round(cpu, 1),
                "cell_cpu_seconds_mean": round(cpu / len(self.cell_cpu_seconds), 2) if self.cell_cpu_seconds else None,
                "cells_per_hour": (round(3600 * self.computed / self.wall_s, 1)
                                   if self.wall_s > 0 and self.computed else None)}


def _cost(cell: dict[str, Any]) -> float:
    """Rough relative CPU cost (training samples x epochs), so the long cells start first and the tail is short."""
    data, train = cell.get("train_data"), cell.get("train")
    if not data or not train:  # inference, the tracking limit: no training
        return 0.0
    if data["source"] == "real":
        samples = REAL_TRAIN_S * (data.get("resample_hz") or 100.0)
    else:
        samples = data["trajectories"] * data["duration"] * data["rate_hz"]
    weight = BLACKBOX_COST if cell["model"] == "ffnn" else 1.0
    return samples * train.get("data_fraction", 1.0) * train["epochs"] * weight


def _execute(cell: dict[str, Any]) -> dict[str, Any]:
    """Ray task body: compute a cell, return its result or the error (a failing cell is not cached)."""
    from delan_ros.reproduce.cells import run_cell

    try:
        return {"ok": True, "result": run_cell(cell)}
    except Exception as error:  # noqa: BLE001 - reported per cell, the grid goes on
        return {"ok": False, "error": f"{type(error).__name__}: {error}",
                "traceback": traceback.format_exc(limit=5)}


def start_ray(address: str | None = None, workers: int = 2) -> bool:
    """Connect to ``address`` or start a local Ray with ``workers`` CPUs; True when this call started it."""
    try:
        import ray
    except ImportError:
        raise RuntimeError("delan reproduce needs Ray: pip install 'delan_ros[reproduce]' "
                           "(or pip install -r requirements.txt)") from None
    if ray.is_initialized():
        return False
    root = str(PACKAGE.parent)
    env = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)}
    if address:  # the repository (delan_ros/ and params/) travels to the cluster's workers
        ray.init(address=address, log_to_driver=False, runtime_env={
            "working_dir": root, "excludes": SHIP_EXCLUDES,
            "env_vars": {k: v for k, v in env.items() if k != "PYTHONPATH"}})
    else:
        # Ray starts its workers at nice 15 (its worker_niceness); on a shared machine that starves the
        # cells (measured: 7 % of a core each at load 15). Here they keep the caller's niceness
        # (`nice -n 5 delan reproduce ...`); RAY_worker_niceness set by the caller wins.
        os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False,
                 object_store_memory=150 * 1024 ** 2, runtime_env={"env_vars": env})
    return True


def run_grid(cells: Sequence[dict[str, Any]], cache: ResultCache, *, address: str | None = None,
             workers: int = 2, progress: bool = True, shutdown: bool = True, compute: bool = True
             ) -> tuple[dict[str, dict[str, Any]], GridStats]:
    """Results of ``cells`` by cache key (failed cells: ``{"error": ...}``) and the run's statistics.

    ``compute=False``: only what the cache holds (the others stay missing; no Ray is started).
    """
    t0 = time.perf_counter()
    unique: dict[str, dict[str, Any]] = {}
    for cell in cells:
        unique.setdefault(cache.key(cell), cell)
    results: dict[str, dict[str, Any]] = {}
    missing = []
    for key, cell in unique.items():
        hit = cache.get(cell)
        if hit is None:
            missing.append((key, cell))
        else:
            results[key] = hit
    stats = GridStats(cells=len(unique), cached=len(results))
    if missing and not compute:
        stats.missing = len(missing)
    elif missing:
        started = start_ray(address, workers)  # says how to install Ray when it is missing
        import ray

        stats.workers = float(ray.cluster_resources().get("CPU", workers))
        task = ray.remote(num_cpus=1, max_retries=1)(_execute)
        missing.sort(key=lambda kc: -_cost(kc[1]))
        pending = {task.remote(cell): (key, cell) for key, cell in missing}
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(unique), initial=len(results), unit="cell", desc="reproduce",
                       smoothing=0.1)
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                key, cell = pending.pop(done[0])
                out = ray.get(done[0])
                if out["ok"]:
                    cache.put(cell, out["result"])
                    results[key] = out["result"]
                    stats.computed += 1
                    stats.cell_seconds.append(float(out["result"].get("seconds", 0.0)))
                    stats.cell_cpu_seconds.append(float(out["result"].get("cpu_seconds", 0.0)))
                else:
                    results[key] = {"error": out["error"]}
                    stats.failed += 1
                    message = f"cell failed ({cell['kind']} {cell.get('model')}): {out['error']}"
                    if bar is not None:
                        bar.write(message)
                    else:
                        print(message, file=sys.stderr)
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            if started and shutdown:
                ray.shutdown()
    stats.wall_s = time.perf_counter() - t0
    return results, stats
