"""The paper's experiments, one module each: ``cells(sizes)`` (the grid) and ``summarise(results, sizes)``.

``summarise`` gets ``results(cell) -> dict | None`` (None: the cell failed or is missing) and returns
``{"title", "rows": [{..., "paper": x, "ours": y}], "notes": [...], "goals": [...], "figures": {...}}``.
Rows carry the paper's number (a float, a claim of its text as a string, or None where the paper gives
none) beside ours. ``variant`` ``paper`` is the model as the paper describes it, ``ours`` as delan_ros
ships it (:mod:`delan_ros.training.variants`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from delan_ros.reproduce.sizes import Sizes
from delan_ros.training.variants import VARIANTS

TEN = ("ffnn", "delan", "delan-ffnn", "lnn", "smm-c", "delan-motor", "delan-jf", "delan-kf",
       "delan-mjf", "delan-mkf")
SIX = ("ffnn", "lnn", "smm-c", "delan-ffnn", "delan-mjf", "delan-mkf")  # Table 4 / Fig 9
TRAIN_SEED, TEST_SEED = 1000, 2000  # data seeds (the model seeds are 0 .. sizes.seeds - 1)
Results = Callable[[dict[str, Any]], "dict[str, Any] | None"]


def train_cell(model: str, variant: str, seed: int, train_data: dict[str, Any],
               tests: dict[str, dict[str, Any]], sizes: Sizes, **train: Any) -> dict[str, Any]:
    """A ``train_eval`` cell with the sizes' training limits (``train``: more TrainConfig fields).

    ffnn has no prior, no friction and no skip path: its two variants are one model, so one cell.
    """
    variant = "paper" if model == "ffnn" else variant
    return {"kind": "train_eval", "model": model, "variant": variant, "hidden": sizes.hidden,
            "train_data": train_data, "tests": tests,
            "train": {"seed": seed, "epochs": sizes.epochs, "batch_size": sizes.batch_size,
                      "patience": sizes.patience,
                      "max_minutes": sizes.max_minutes, "cap_clock": sizes.cap_clock, **train}}


def r2_of(result: dict[str, Any] | None, test: str) -> float | None:
    """Mean R^2 of a cell result on one of its tests (None when the cell failed)."""
    if not result or "tests" not in result or test not in result["tests"]:
        return None
    return float(result["tests"][test]["r2_mean"])


def mean_of(values: list[float | None]) -> float | None:
    """Mean of the values that exist (None when none does)."""
    vals = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(vals)) if vals else None


def goal(text: str, met: bool | None, detail: str) -> dict[str, Any]:
    """One of the issue's goals: its text, whether this run meets it (None: not measured), by how much."""
    return {"goal": text, "met": met, "detail": detail}


def fmt(x: float | None, spec: str = ".4f") -> str:
    """A number for the report ("n/a" when missing)."""
    return "n/a" if x is None else format(x, spec)


def compare(ours: float | None, paper: float, higher_is_better: bool = True) -> str:
    """"better by x" / "worse by x" of ours against the paper's number."""
    if ours is None:
        return "no number: failed or not trained"
    better = ours > paper if higher_is_better else ours < paper
    return f"{'better' if better else 'worse'} by {abs(ours - paper):.4g}"


@dataclass(frozen=True)
class Experiment:
    """One table / figure: its results.json key, title, grid and summary."""

    key: str
    title: str
    cells: Callable[[Sizes], list[dict[str, Any]]]
    summarise: Callable[[Results, Sizes], dict[str, Any]]


__all__ = ["TEN", "SIX", "VARIANTS", "train_cell", "r2_of", "mean_of", "goal", "fmt", "compare",
           "Experiment", "Results"]
