"""Table 5 / Fig 10: computed-torque tracking on the UR5 under the disturbance, and the inference times.

Each controller model is trained on the UR5 random-disturbance runs of Figs 6-8 (without the current
sensor offset, see :func:`control_data`) and then tracks the
first training trajectory ("the same desired trajectory as the training data") in closed loop at
1 kHz (:func:`delan_ros.sim.closed_loop.run_closed_loop`, zero-order hold) under that trajectory's
disturbance, low PD gains (Kp 25, Kv 10). ``truth``: the plant's exact inverse dynamics (payload,
friction, rotor inertia) with the true force, the limit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from delan_ros.reproduce.experiments import (TEN, VARIANTS, Experiment, Results, fmt, goal)
from delan_ros.reproduce.experiments.forces import BASE, ur5
from delan_ros.reproduce.sizes import Sizes

CONTROLLERS = ("delan", "delan-ffnn", "delan-jf", "delan-kf", "delan-mjf", "delan-mkf")
PAPER = {"delan": [0.242, 0.753, 0.838, 0.794, 0.282, 1.576],
         "delan-ffnn": [0.100, 0.431, 0.377, 0.550, 0.096, 1.046],
         "delan-jf": [0.058, 0.216, 0.259, 0.580, 0.102, 1.374],
         "delan-kf": [0.039, 0.208, 0.157, 0.532, 0.143, 0.664]}
PAPER_MS = {"ffnn": 0.675478, "delan-mjf": 0.836198, "lnn": 0.938396, "smm-c": 1.02581,
            "delan-ffnn": 0.892828, "delan-mkf": 1.20693}


def control_data(sizes: Sizes) -> dict[str, Any]:
    """The UR5 random-disturbance runs without the preset's current-sensor offset.

    The offset only shifts measured currents; a model that learned it commands it as real current
    in closed loop, a constant torque on the plant (on the light wrists about 2 rad of steady error at
    Kp 25). PyBullet, the paper's plant, has no such offset, so neither has this one.
    """
    spec = ur5(BASE, 1.0, sizes)
    return {**spec, "effects": {**spec["effects"], "current_offset": {"offset": [0.0] * 6}}}


def tracking_cell(model: str, variant: str, seed: int, sizes: Sizes) -> dict[str, Any]:
    cell: dict[str, Any] = {"kind": "tracking", "model": model, "train_data": control_data(sizes),
                            "duration": sizes.tracking_s}
    if model != "truth":
        cell.update(variant=variant, hidden=sizes.hidden,
                    train={"seed": seed, "epochs": sizes.epochs, "batch_size": sizes.batch_size,
                           "patience": sizes.patience,
                           "max_minutes": sizes.max_minutes, "cap_clock": sizes.cap_clock})
    return cell


def table5_cells(sizes: Sizes) -> list[dict[str, Any]]:
    return [tracking_cell("truth", "", 0, sizes)] + [
        tracking_cell(m, v, s, sizes) for m in CONTROLLERS for v in VARIANTS for s in range(sizes.seeds)]


def _rmse(results: Results, model: str, variant: str, sizes: Sizes) -> tuple[list[float] | None, dict | None]:
    seeds = [0] if model == "truth" else range(sizes.seeds)
    res = [results(tracking_cell(model, variant, s, sizes)) for s in seeds]
    vals = [r["rmse"] for r in res if r and r.get("rmse") and None not in r["rmse"]]
    trace = next((r["trace"] for r in res if r and "trace" in r), None)
    return (np.mean(vals, 0).tolist() if vals else None), trace


def table5_summary(results: Results, sizes: Sizes) -> dict[str, Any]:
    limit, limit_trace = _rmse(results, "truth", "", sizes)
    rows = [{"model": "truth (exact plant model + true force)", "variant": "limit", "paper": None, "ours": limit}]
    traces = {"truth": limit_trace}
    for m in CONTROLLERS:
        for v in VARIANTS:
            rmse, trace = _rmse(results, m, v, sizes)
            rows.append({"model": m, "variant": v, "paper": PAPER.get(m), "ours": rmse,
                         "diverged": rmse is None})
            traces[f"{m}/{v}"] = trace
    get = {(r["model"], r["variant"]): r["ours"] for r in rows}
    kf, dl = get[("delan-kf", "ours")], get[("delan", "ours")]
    goals = []
    if kf is not None and limit is not None:
        ratio = max(a / max(b, 1e-12) for a, b in zip(kf, limit))
        goals.append(goal("delan-kf tracking RMSE within 1.5x the true-model-with-true-force limit",
                          ratio <= 1.5, f"worst joint {ratio:.2f}x the limit"))
    else:
        goals.append(goal("delan-kf tracking RMSE within 1.5x the limit", False if kf is None else None,
                          "delan-kf diverged" if kf is None else "limit not measured"))
    if kf is not None and dl is not None:
        worst = max(a / max(b, 1e-12) for a, b in zip(kf, dl))
        goals.append(goal("delan-kf RMSE <= half of delan's on every joint", worst <= 0.5,
                          f"worst joint {worst:.2f}x delan's"))
    else:
        goals.append(goal("delan-kf RMSE <= half of delan's on every joint", None, "a controller diverged"))
    notes = ["RMSE in rad (the paper prints no unit); the plants differ (PyBullet there, our RK4 plant with "
             "friction, rotor inertia and a payload here), so compare the ratios between controllers first",
             f"{sizes.tracking_s:g} s of the first training trajectory at 1 kHz, Kp 25, Kv 10"]
    lost = [f"{r['model']} ({r['variant']})" for r in rows if r.get("diverged")]
    if lost:
        notes.append("diverged or destabilised (no RMSE): " + ", ".join(lost))
    if kf is not None and dl is not None:
        notes.append("delan-kf / delan RMSE per joint as shipped: "
                     + " ".join(f"{a / max(b, 1e-12):.2f}" for a, b in zip(kf, dl))
                     + "; the plant's reflected rotor inertia (0.41 / 0.16 kg m^2 on the big / wrist drives, 10 to "
                     "1600x the wrist links' own) must be learned inside L L^T by the models without a motor "
                     "(armature) term (delan, delan-ffnn, delan-jf, delan-kf), which they do not at these sizes; "
                     "delan-motor / mjf / mkf have the armature parameter")
    mkf = get[("delan-mkf", "ours")]
    if mkf is not None and limit is not None:
        notes.append("delan-mkf as shipped / the limit per joint: "
                     + " ".join(f"{a / max(b, 1e-12):.1f}" for a, b in zip(mkf, limit)))
    return {"title": TABLE5.title, "rows": rows, "notes": notes, "goals": goals, "traces": traces}


def inference_cell(model: str, variant: str, sizes: Sizes) -> dict[str, Any]:
    return {"kind": "inference", "model": model, "variant": variant, "robot": "ur10e",
            "seconds": sizes.inference_seconds}


def inference_cells(sizes: Sizes) -> list[dict[str, Any]]:
    return [inference_cell(m, v, sizes) for m in TEN for v in VARIANTS]


def inference_summary(results: Results, sizes: Sizes) -> dict[str, Any]:
    rows = []
    for m in TEN:
        for v in VARIANTS:
            r = results(inference_cell(m, v, sizes)) or {}
            b1 = r.get("batch1_us")
            rows.append({"model": m, "variant": v, "paper": PAPER_MS.get(m),
                         "ours": None if b1 is None else b1 / 1000.0,
                         "batch1000_ms_per_sample": None if "batch1000_us" not in r else r["batch1000_us"] / 1000.0})
    get = {(r["model"], r["variant"]): r["ours"] for r in rows}
    notes = ["ms per sample at batch 1, one CPU thread of the 2-core VM, measured inside Ray workers that share "
             "the cores with other cells (the paper: an RTX 3060 GPU); `delan bench` gives the quiet figures",
             f"delan-mkf {fmt(get[('delan-mkf', 'ours')], '.3f')} ms as shipped (fused numpy path with the "
             f"Pinocchio prior) vs paper {PAPER_MS['delan-mkf']:.3f} ms"]
    return {"title": INFERENCE.title, "rows": rows, "notes": notes, "goals": []}


TABLE5 = Experiment("table5", "Table 5 / Fig 10: computed-torque tracking RMSE per joint (UR5, disturbance)",
                    table5_cells, table5_summary)
INFERENCE = Experiment("inference", "Inference time per sample (paper: RTX 3060, 0.68-1.21 ms)",
                       inference_cells, inference_summary)
