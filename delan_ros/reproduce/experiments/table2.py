"""Table 2 (and Fig 4): FFNN vs DeLaN-motor, per-joint NMSE and R^2, ideal simulated and real UR10e.

"Ideal" (the paper: URsim) is the rigid body and the drive gain without friction or noise, plus the
0.5 kg payload off the flange axis of :data:`~delan_ros.reproduce.data.PLANT_EFFECTS` (without a
payload joint 5 carries ~1e-4 A and its NMSE is meaningless; with it the nominal prior is not exact).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from delan_ros.reproduce import data
from delan_ros.reproduce.experiments import (TEST_SEED, TRAIN_SEED, VARIANTS, Experiment, Results, compare,
                                            fmt, goal, mean_of, train_cell)
from delan_ros.reproduce.sizes import Sizes

KEY, TITLE = "table2", "Table 2: FFNN vs DeLaN-motor on the UR10e, ideal simulation and real robot"
MODELS = ("ffnn", "delan-motor")
PAPER = {("ideal", "ffnn"): (0.8790, [3.614e-1, 2.008e-2, 1.669e-2, 7.832e-2, 8.076e-2, 1.689e-1]),
         ("ideal", "delan-motor"): (0.9972, [4.839e-3, 2.077e-4, 3.706e-4, 6.979e-3, 2.831e-3, 1.280e-3]),
         ("real", "ffnn"): (0.9408, [2.886e-2, 2.485e-2, 2.116e-2, 1.335e-2, 1.605e-2, 2.509e-1]),
         ("real", "delan-motor"): (0.9857, [2.085e-2, 1.068e-2, 1.507e-2, 1.176e-2, 1.708e-2, 1.029e-2])}


def environments(sizes: Sizes) -> dict[str, tuple[dict[str, Any], dict[str, Any]]]:
    """(train, test) data specs per environment; ``real`` only when ../shared is present."""
    sim = dict(duration=sizes.duration, rate_hz=sizes.ur10e_hz, noise=False)
    envs = {"ideal": (data.sim_spec("ur10e", trajectories=sizes.trajectories, seed=TRAIN_SEED, **sim),
                      data.sim_spec("ur10e", trajectories=sizes.test_trajectories, seed=TEST_SEED, **sim))}
    if data.shared_root() is not None:
        envs["real"] = (data.real_spec("train", resample_hz=sizes.real_resample_hz, max_files=sizes.real_max_files),
                        data.real_spec(data.REAL_TEST_SPLIT, resample_hz=sizes.real_resample_hz, max_files=None))
    return envs


def _cell(env: str, model: str, variant: str, seed: int, sizes: Sizes) -> dict[str, Any]:
    train, test = environments(sizes)[env]
    cell = train_cell(model, variant, seed, train, {"test": test}, sizes)
    cell["trace"] = seed == 0
    return cell


def cells(sizes: Sizes) -> list[dict[str, Any]]:
    return [_cell(env, m, v, s, sizes) for env in environments(sizes) for m in MODELS
            for v in VARIANTS for s in range(sizes.seeds)]


def summarise(results: Results, sizes: Sizes) -> dict[str, Any]:
    rows, traces = [], {}
    envs = environments(sizes)
    for env in envs:
        for model in MODELS:
            for variant in VARIANTS:
                res = [results(_cell(env, model, variant, s, sizes)) for s in range(sizes.seeds)]
                ok = [r for r in res if r and "tests" in r]
                paper_r2, paper_nmse = PAPER[(env, model)]
                nmse = np.mean([r["tests"]["test"]["nmse"] for r in ok], 0).tolist() if ok else None
                rows.append({"env": env, "model": model, "variant": variant, "paper": paper_r2,
                             "ours": mean_of([r["tests"]["test"]["r2_mean"] for r in ok]),
                             "nmse_paper": paper_nmse, "nmse_ours": nmse,
                             "untrained": mean_of([r["untrained"]["r2_mean"] for r in ok]),
                             "seeds": len(ok)})
                if ok and "trace" in ok[0]:
                    traces[f"{env}/{model}/{variant}"] = ok[0]["trace"]
    get = {(r["env"], r["model"], r["variant"]): r["ours"] for r in rows}
    notes, goals = [], []
    for env, target in (("ideal", 0.999), ("real", 0.99)):
        if env not in envs:
            notes.append(f"{env}: skipped, ../shared/data/ur10e_real is not present")
            goals.append(goal(f"Table 2 {env} >= {target}", None, "not measured"))
            continue
        ours, as_paper = get[(env, "delan-motor", "ours")], get[(env, "delan-motor", "paper")]
        paper = PAPER[(env, "delan-motor")][0]
        why = ("the residual prior is the ideal simulator's rigid-body model but for the 0.5 kg payload"
               if env == "ideal" else "the nominal prior, least-squares friction, presliding and rotor terms")
        notes.append(f"{env}: DeLaN-motor as shipped {fmt(ours)} vs paper {paper:.4f} "
                     f"({compare(ours, paper)}; {why}); as the paper describes it {fmt(as_paper)} "
                     f"({compare(as_paper, paper)}, from scratch at these training sizes)")
        goals.append(goal(f"Table 2 {env} >= {target}", None if ours is None else ours >= target,
                          f"delan-motor {fmt(ours)} "
                          f"({fmt(None if ours is None else ours - target, '+.4f')} vs the goal)"))
    if sizes.real_max_files is not None and "real" in envs:
        notes.append(f"real: trained on the first {sizes.real_max_files} files of the standard train split "
                     f"at {sizes.real_resample_hz:g} Hz ({sizes.name} sizes), tested on {data.REAL_TEST_SPLIT}")
    return {"title": TITLE, "rows": rows, "notes": notes, "goals": goals, "traces": traces}



EXPERIMENT = Experiment(KEY, TITLE, cells, summarise)
