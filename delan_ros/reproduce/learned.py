"""Whether a model has learned at a run's sizes; rows of models that have not are no results.

A (model, variant) is judged on one *reference* cell per group of experiments, a condition where the
paper itself expects the model to fit: for the UR5 force experiments (Figs 5-8, Table 5) the
vibration scenario of Fig 7 (the paper: even the force-blind DeLaN scores high there), for the
transport experiments (Table 4, Fig 9) the Table 4 cell, for Table 2 the cell itself. Below
:data:`FLOOR` (ffnn: :data:`FFNN_FLOOR`) on its reference the model is "not trained: too small" in
every row of that group: its number is dropped (``ours`` None) and it is kept out of the claims.
The force-blind models' low R² under a force is a result (the paper's claim), not a failure to
learn, which is why the test is on the reference and not on every cell.
"""

from __future__ import annotations

import json
from typing import Any, Callable

from delan_ros.reproduce.sizes import Sizes

Results = Callable[[dict[str, Any]], "dict[str, Any] | None"]
Judgement = tuple[dict[str, str], set[str], Results]

FLOOR, FFNN_FLOOR = 0.8, 0.5
UR5_KEYS = ("fig5", "fig6", "fig7", "fig8", "table5")
TRANSPORT_KEYS = ("table4", "fig9")
REFERENCE_SCENARIO = "vibration"
NOT_TRAINED = "not trained: too small"


def floor(model: str) -> float:
    return FFNN_FLOOR if model == "ffnn" else FLOOR


def reference_cell(key: str, row: dict[str, Any], sizes: Sizes) -> dict[str, Any] | None:
    """The cell that says whether ``row``'s model has learned (None: no such judgement for ``key``)."""
    from delan_ros.reproduce.experiments import VARIANTS, forces, table2, transport

    model, variant = row.get("model"), row.get("variant")
    if variant not in VARIANTS or not isinstance(model, str):
        return None
    if key in UR5_KEYS:
        return forces.force_cell(model, variant, 0, REFERENCE_SCENARIO, 1.0, sizes)
    if key in TRANSPORT_KEYS:
        return transport.cell(model, variant, 0, sizes)
    if key == "table2" and row.get("env") in table2.environments(sizes):
        return table2._cell(row["env"], model, variant, 0, sizes)
    return None


def reference_cells(key: str, sizes: Sizes, models: tuple[str, ...]) -> list[dict[str, Any]]:
    """The reference cells of experiment ``key``'s models (added to the grid so every run can judge)."""
    from delan_ros.reproduce.experiments import VARIANTS

    cells = [reference_cell(key, {"model": m, "variant": v, "env": "ideal"}, sizes)
             for m in models for v in VARIANTS]
    return [c for c in cells if c is not None and c["kind"] == "train_eval"]


def reference_r2(result: dict[str, Any] | None) -> float | None:
    if not result or "tests" not in result:
        return None
    return float(result["tests"]["test"]["r2_mean"])


def _ident(key: str, item: dict[str, Any], sizes: Sizes) -> str | None:
    """The reference of a row or a cell, as canonical JSON (None: not judged)."""
    if "train_data" in item:  # a cell: its environment from its data
        item = {"model": item["model"], "variant": item.get("variant"),
                "env": "real" if item["train_data"].get("source") == "real" else "ideal"}
    ref = reference_cell(key, item, sizes)
    return None if ref is None else json.dumps(ref, sort_keys=True)


def judge(key: str, cells: list[dict[str, Any]], sizes: Sizes, results: Results) -> Judgement:
    """Which cells of experiment ``key`` belong to a model that did not learn, and the hidden lookup.

    Returns ``(failed, judged, lookup)``: ``failed`` maps a reference to "model (variant) R2",
    ``judged`` holds the references that were computed, ``lookup`` is ``results`` with every cell of a
    failed model, or of one whose reference is missing, answered None (so no note or figure shows it).
    """
    failed: dict[str, str] = {}
    judged: set[str] = set()
    for cell in cells:
        ident = _ident(key, cell, sizes)
        if ident is None or ident in judged:
            continue
        r2 = reference_r2(results(json.loads(ident)))
        if r2 is None:
            continue
        judged.add(ident)
        if r2 is not None and r2 < floor(cell["model"]):
            env = f" {'real' if cell['train_data'].get('source') == 'real' else 'ideal'}" if key == "table2" else ""
            failed[ident] = f"{cell['model']} ({cell['variant']}){env} {r2:.3f}"

    def hidden(cell: dict[str, Any]) -> dict[str, Any] | None:
        ident = _ident(key, cell, sizes)  # a model not judged (reference not computed) shows nothing either
        return None if ident is not None and (ident in failed or ident not in judged) else results(cell)

    return failed, judged, hidden


def mark(key: str, summary: dict[str, Any], sizes: Sizes, failed: dict[str, str], judged: set[str]) -> None:
    """The ``trained`` column: "yes", :data:`NOT_TRAINED` or "n/a" (reference not computed)."""
    for row in summary["rows"]:
        ident = _ident(key, row, sizes)
        if ident is not None:
            row["trained"] = (NOT_TRAINED if ident in failed
                              else "yes" if ident in judged else "n/a: reference not computed")


def learned_goal(key: str, failed: dict[str, str], judged: set[str]) -> dict[str, Any]:
    """The run's check that every model it reports has learned."""
    where = {"table2": "its own cell", **{k: f"Fig 7 {REFERENCE_SCENARIO}" for k in UR5_KEYS},
             **{k: "Table 4" for k in TRANSPORT_KEYS}}.get(key, "")
    return {"goal": f"every model has learned at these sizes (R2 >= {FLOOR} on {where}, ffnn >= {FFNN_FLOOR})",
            "met": (not failed) if judged else None,
            "detail": ("not measured" if not judged else f"all {len(judged)} did" if not failed
                       else NOT_TRAINED + " (kept out of the claims): " + ", ".join(failed.values()))}
