"""Table 4 and Fig 9: the material-transport task on the simulated UR10e (paper 4.1.4, at 50 Hz).

Impacts 5-16 N, payload steps 0-1.5 kg, push/pull 3-11 N, lifting 5-36 N, combined 3-27 N
(:func:`delan_ros.sim.forces.make_scenario` ``transport``), the six models of Table 4. Fig 9 trains
them on 10 ... 100 % of the training samples, repeated; its 100 % cells are Table 4's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from delan_ros.reproduce import data
from delan_ros.reproduce.experiments import (SIX, TEST_SEED, TRAIN_SEED, VARIANTS, Experiment, Results,
                                            compare, fmt, goal, mean_of, r2_of, train_cell)
from delan_ros.reproduce.sizes import Sizes

PAPER = {"ffnn": (0.9002, [9.660e-2, 1.042e-1, 3.603e-2, 1.188e-1, 8.947e-2, 1.537e-1]),
         "lnn": (0.7269, [2.572e-1, 2.127e-1, 4.128e-1, 1.768e-1, 3.019e-1, 2.770e-1]),
         "smm-c": (0.8683, [4.397e-2, 3.898e-1, 7.540e-2, 7.337e-2, 3.922e-2, 1.685e-1]),
         "delan-ffnn": (0.9172, [1.084e-1, 1.209e-1, 3.449e-2, 5.199e-2, 2.558e-2, 1.557e-1]),
         "delan-mjf": (0.9752, [2.398e-2, 2.814e-2, 4.810e-2, 1.530e-2, 2.294e-2, 1.045e-2]),
         "delan-mkf": (0.9815, [2.212e-2, 2.340e-2, 2.315e-2, 1.329e-2, 1.746e-2, 1.132e-2])}
FIG9_PAPER = {"ffnn": "stable from 90 %", "lnn": "stable from 50-70 %", "smm-c": "stable from 50-70 %",
              "delan-ffnn": "stable from 50-70 %", "delan-mjf": "stable from 40-50 %",
              "delan-mkf": "stable from 40-50 %"}


def transport(sizes: Sizes, test: bool = False) -> dict[str, Any]:
    train = sizes.transport_trajectories or sizes.trajectories
    return data.sim_spec("ur10e", trajectories=sizes.test_trajectories if test else train,
                         duration=sizes.duration, rate_hz=sizes.transport_hz,
                         seed=TEST_SEED if test else TRAIN_SEED, scenario="transport")


def cell(model: str, variant: str, seed: int, sizes: Sizes, fraction: float = 1.0) -> dict[str, Any]:
    extra = {} if fraction == 1.0 else {"data_fraction": fraction}
    return train_cell(model, variant, seed, transport(sizes), {"test": transport(sizes, True)}, sizes, **extra)


def table4_cells(sizes: Sizes) -> list[dict[str, Any]]:
    return [cell(m, v, s, sizes) for m in SIX for v in VARIANTS for s in range(sizes.seeds)]


def table4_summary(results: Results, sizes: Sizes) -> dict[str, Any]:
    rows = []
    for m in SIX:
        for v in VARIANTS:
            ok = [r for r in (results(cell(m, v, s, sizes)) for s in range(sizes.seeds)) if r and "tests" in r]
            rows.append({"model": m, "variant": v, "paper": PAPER[m][0],
                         "ours": mean_of([r["tests"]["test"]["r2_mean"] for r in ok]),
                         "nmse_paper": PAPER[m][1],
                         "nmse_ours": np.mean([r["tests"]["test"]["nmse"] for r in ok], 0).tolist() if ok else None,
                         "untrained": mean_of([r["untrained"]["r2_mean"] for r in ok]), "seeds": len(ok)})
    get = {(r["model"], r["variant"]): r["ours"] for r in rows}
    notes = [f"{m}: as shipped {fmt(get[(m, 'ours')])}, as the paper describes it {fmt(get[(m, 'paper')])} "
             f"vs paper {PAPER[m][0]:.4f} ({compare(get[(m, 'ours')], PAPER[m][0])} as shipped)"
             for m in ("delan-mkf", "delan-mjf", "ffnn")]
    notes.append("simulated transport task (the paper: the real UR10e with an ATI F/T sensor); our plant "
                 "has the realistic preset's friction and noise and a 0.5 kg payload the nominal prior lacks")
    return {"title": TABLE4.title, "rows": rows, "notes": notes, "goals": []}


def fig9_cells(sizes: Sizes) -> list[dict[str, Any]]:
    return [cell(m, v, r, sizes, f) for f in sizes.fractions for m in SIX for v in VARIANTS
            for r in range(sizes.fig9_repeats)]


def fig9_summary(results: Results, sizes: Sizes) -> dict[str, Any]:
    rows = []
    for f in sizes.fractions:
        for m in SIX:
            for v in VARIANTS:
                vals = [r2_of(results(cell(m, v, r, sizes, f)), "test") for r in range(sizes.fig9_repeats)]
                vals = [x for x in vals if x is not None]
                rows.append({"fraction": f, "model": m, "variant": v, "paper": FIG9_PAPER[m],
                             "ours": mean_of(vals), "std": float(np.std(vals)) if vals else None,
                             "min": min(vals) if vals else None, "max": max(vals) if vals else None,
                             "repeats": len(vals)})
    get = {(r["fraction"], r["model"], r["variant"]): r["ours"] for r in rows}
    goals = []
    small = [f for f in sizes.fractions if f <= 0.3]
    for m in ("delan-mkf", "delan-mjf"):
        full = get.get((1.0, m, "ours"))
        at = get.get((max(small), m, "ours")) if small else None
        met = None if full is None or at is None else at >= full - 0.01
        goals.append(goal(f"{m} within 0.01 of its 100 % R2 at <= 30 % of the data", met,
                          f"{fmt(at)} at {max(small) * 100:.0f} % vs {fmt(full)} at 100 %" if small
                          else "no fraction <= 30 %"))
    notes = [f"{len(sizes.fractions)} fractions x {sizes.fig9_repeats} repeats (paper: 10 x 10)"]
    for v in VARIANTS:
        stable = []
        for m in SIX:
            full = get.get((1.0, m, v))
            first = next((f for f in sizes.fractions if full is not None and get.get((f, m, v)) is not None
                          and get[(f, m, v)] >= full - 0.01), None)
            stable.append(f"{m} {'n/a' if first is None else f'{first * 100:.0f} %'}")
        notes.append(f"{v}: smallest fraction within 0.01 of the 100 % R2: " + ", ".join(stable)
                     + " (paper: FFNN 90 %, LNN / SMM-C / DeLaN-FFNN 50-70 %, DeLaN-MJF / MKF 40-50 %)")
    return {"title": FIG9.title, "rows": rows, "notes": notes, "goals": goals}


TABLE4 = Experiment("table4", "Table 4: the material-transport task (simulated UR10e), per-joint NMSE and R2",
                    table4_cells, table4_summary)
FIG9 = Experiment("fig9", "Fig 9: R2 against the training-data fraction (transport task, mean and band)",
                  fig9_cells, fig9_summary)
