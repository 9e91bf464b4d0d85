"""Figs 5-8: the UR5 external-force experiments (lambda, force magnitude, Table 3 scenarios, 1x -> 20x).

All on the simulated UR5 at 50 Hz (the paper: PyBullet), plant off the nominal model
(:data:`delan_ros.reproduce.data.PLANT_EFFECTS` + the realistic preset's friction, rotor inertia and
current offset), without sensor noise (as PyBullet; with the preset's 0.03 A the UR5's small wrist
currents would cap R^2 near 0.93-0.98 on joints 3-5). R^2 is of the motor
currents; per joint it equals the R^2 of the joint torque (a fixed drive gain per joint scales both).
Cells that share a configuration (Fig 6 at 10 N, Fig 7's random disturbance and Fig 8's 1x training)
are one cell.
"""

from __future__ import annotations

from typing import Any

from delan_ros.reproduce import data
from delan_ros.reproduce.experiments import (TEN, TEST_SEED, TRAIN_SEED, VARIANTS, Experiment, Results,
                                            compare, fmt, goal, mean_of, r2_of, train_cell)
from delan_ros.reproduce.sizes import Sizes

SCENARIOS = ("random_disturbance", "vibration", "push_pull", "load_unload", "cyclic", "impact", "ramp")
BASE = "random_disturbance"  # Fig 6's variable force and Fig 8's training force
FIG5_SCENARIO = "push_pull"  # a fixed (constant / slowly varying) force
PEAK_N = 10.0  # Table 3 scenarios peak at 10 N x magnitude (delan_ros.sim.forces)


def ur5(scenario: str, magnitude: float, sizes: Sizes, test: bool = False) -> dict[str, Any]:
    """UR5 data spec (training or test trajectories)."""
    return data.sim_spec("ur5", trajectories=sizes.test_trajectories if test else sizes.trajectories,
                         duration=sizes.duration, rate_hz=sizes.ur5_hz, seed=TEST_SEED if test else TRAIN_SEED,
                         scenario=scenario, magnitude=magnitude, noise=False)


def force_cell(model: str, variant: str, seed: int, scenario: str, magnitude: float, sizes: Sizes,
               **train: Any) -> dict[str, Any]:
    """Train at (scenario, magnitude), test there; the 1x base cell also tests at Fig 8's factors."""
    tests = {"test": ur5(scenario, magnitude, sizes, test=True)}
    if scenario == BASE and magnitude == 1.0:
        tests.update({f"x{f:g}": ur5(scenario, f, sizes, test=True) for f in sizes.factors if f != 1.0})
    return train_cell(model, variant, seed, ur5(scenario, magnitude, sizes), tests, sizes, **train)


def _r2(results: Results, sizes: Sizes, *args: Any, test: str = "test", **train: Any) -> float | None:
    return mean_of([r2_of(results(force_cell(*args[:2], s, *args[2:], sizes, **train)), test)
                    for s in range(sizes.seeds)])


# Fig 5 ----------------------------------------------------------------------------------------------
def _lam(lam: float) -> dict[str, float]:
    return {} if lam == 1.0 else {"lam": lam}  # lambda = 1 is the default: the Fig 7 cell


def fig5_cells(sizes: Sizes) -> list[dict[str, Any]]:
    return [force_cell("delan-kf", v, s, FIG5_SCENARIO, 1.0, sizes, **_lam(lam))
            for lam in sizes.lambdas for v in VARIANTS for s in range(sizes.seeds)]


def fig5_summary(results: Results, sizes: Sizes) -> dict[str, Any]:
    rows = [{"lambda": lam, "model": "delan-kf", "variant": v, "paper": None,
             "ours": _r2(results, sizes, "delan-kf", v, FIG5_SCENARIO, 1.0, **_lam(lam))}
            for lam in sizes.lambdas for v in VARIANTS]
    notes = []
    for v in VARIANTS:
        vals = [(r["ours"], r["lambda"]) for r in rows if r["variant"] == v and r["ours"] is not None]
        if vals:
            best, worst = max(vals), min(vals)
            notes.append(f"{v}: best lambda {best[1]:g} (R2 {best[0]:.4f}), spread {best[0] - worst[0]:.4f}"
                         + (" (the nominal kinematics prior makes delan-kf insensitive to lambda)" if v == "ours" else
                            " (the paper: an interior optimum; lambda matters when J is learned from scratch)"))
    return {"title": FIG5.title, "rows": rows, "notes": notes, "goals": []}


# Fig 6 ----------------------------------------------------------------------------------------------
def fig6_cells(sizes: Sizes) -> list[dict[str, Any]]:
    return [force_cell(m, v, s, BASE, n / PEAK_N, sizes) for n in sizes.magnitudes_n for m in TEN
            for v in VARIANTS for s in range(sizes.seeds)]


def _fig6_paper(model: str, newton: float) -> str | None:
    if model in ("delan", "lnn") and newton > 8:
        return "< 0 (outside [0, 1])"
    if model in ("delan-jf", "delan-kf"):
        return "stable, no significant decline" + (" (highest)" if model == "delan-kf" else "")
    return None


def fig6_summary(results: Results, sizes: Sizes) -> dict[str, Any]:
    rows = [{"force_n": n, "model": m, "variant": v, "paper": _fig6_paper(m, n),
             "ours": _r2(results, sizes, m, v, BASE, n / PEAK_N)}
            for n in sizes.magnitudes_n for m in TEN for v in VARIANTS]
    top = max(sizes.magnitudes_n)
    at = {(r["model"], r["variant"]): r["ours"] for r in rows if r["force_n"] == top}
    notes = [f"at {top:g} N: delan {fmt(at[('delan', 'ours')])}, delan-kf {fmt(at[('delan-kf', 'ours')])}, "
             f"delan-mkf {fmt(at[('delan-mkf', 'ours')])} as shipped; as the paper describes them "
             f"{fmt(at[('delan', 'paper')])} / {fmt(at[('delan-kf', 'paper')])} / {fmt(at[('delan-mkf', 'paper')])}"
             " (the force-blind models lose what the force explains, as in the paper)"]
    return {"title": FIG6.title, "rows": rows, "notes": notes, "goals": []}


# Fig 7 ----------------------------------------------------------------------------------------------
def scenarios(sizes: Sizes) -> tuple[str, ...]:
    """The Table 3 scenarios these sizes run (all seven unless ``sizes.scenarios`` picks fewer)."""
    return tuple(s for s in SCENARIOS if sizes.scenarios is None or s in sizes.scenarios)


def fig7_cells(sizes: Sizes) -> list[dict[str, Any]]:
    return [force_cell(m, v, s, sc, 1.0, sizes) for sc in scenarios(sizes) for m in TEN for v in VARIANTS
            for s in range(sizes.seeds)]


def _fig7_paper(model: str, scenario: str) -> str | None:
    if model in ("delan-jf", "delan-kf"):
        return "> 0.85"
    if model == "delan":
        return "high" if scenario in ("vibration", "impact") else "< 0.6"
    return None


def fig7_summary(results: Results, sizes: Sizes) -> dict[str, Any]:
    rows = [{"scenario": sc, "model": m, "variant": v, "paper": _fig7_paper(m, sc),
             "ours": _r2(results, sizes, m, v, sc, 1.0)}
            for sc in scenarios(sizes) for m in TEN for v in VARIANTS]
    goals, notes = [], []
    for m in ("delan-mkf", "delan-mjf"):
        vals = [r["ours"] for r in rows if r["model"] == m and r["variant"] == "ours"]
        low = min((v for v in vals if v is not None), default=None)
        goals.append(goal(f"{m} R2 >= 0.99 in every Table 3 scenario", None if low is None else low >= 0.99,
                          f"lowest {fmt(low)} ({fmt(None if low is None else low - 0.99, '+.4f')})"))
    def low(model: str, variant: str, scenarios: tuple[str, ...] = SCENARIOS) -> float | None:
        vals = [r["ours"] for r in rows if r["model"] == model and r["variant"] == variant
                and r["scenario"] in scenarios and r["ours"] is not None]
        return min(vals, default=None)

    for m in ("delan-kf", "delan-jf"):
        notes.append(f"{m}: lowest R2 over the scenarios {fmt(low(m, 'ours'))} as shipped "
                     f"({compare(low(m, 'ours'), 0.85)} than the paper's > 0.85), {fmt(low(m, 'paper'))} as the "
                     "paper describes it")
    rest = tuple(s for s in SCENARIOS if s not in ("vibration", "impact"))
    best_rest = max((r["ours"] for r in rows if r["model"] == "delan" and r["variant"] == "ours"
                     and r["scenario"] in rest and r["ours"] is not None), default=None)
    notes.append(f"delan (force-blind) as shipped: {fmt(low('delan', 'ours', ('vibration', 'impact')))} or more "
                 f"in vibration / impact, at most {fmt(best_rest)} elsewhere (paper: high there, < 0.6 elsewhere)")
    return {"title": FIG7.title, "rows": rows, "notes": notes, "goals": goals}


# Fig 8 ----------------------------------------------------------------------------------------------
def fig8_cells(sizes: Sizes) -> list[dict[str, Any]]:
    return [force_cell(m, v, s, BASE, 1.0, sizes) for m in TEN for v in VARIANTS for s in range(sizes.seeds)]


def _fig8_paper(model: str, factor: float) -> str | None:
    if factor == 20 and model == "delan-kf":
        return "> 0.8"
    if factor == 20 and model == "delan":
        return "< 0.5"
    return None


def fig8_summary(results: Results, sizes: Sizes) -> dict[str, Any]:
    rows = [{"factor": f, "model": m, "variant": v, "paper": _fig8_paper(m, f),
             "ours": _r2(results, sizes, m, v, BASE, 1.0, test="test" if f == 1.0 else f"x{f:g}")}
            for f in sizes.factors for m in TEN for v in VARIANTS]
    top = max(sizes.factors)
    at = {(r["model"], r["variant"]): r["ours"] for r in rows if r["factor"] == top}
    goals = [goal(f"{m} R2 >= 0.95 at {top:g}x force when trained at 1x",
                  None if at[(m, "ours")] is None else at[(m, "ours")] >= 0.95,
                  f"{fmt(at[(m, 'ours')])} (paper delan-kf > 0.8)") for m in ("delan-kf", "delan-mkf", "delan-mjf")]
    notes = [f"at {top:g}x: delan-kf {fmt(at[('delan-kf', 'ours')])} as shipped, "
             f"{fmt(at[('delan-kf', 'paper')])} as the paper describes it (paper > 0.8); "
             f"delan {fmt(at[('delan', 'ours')])} / {fmt(at[('delan', 'paper')])} (paper < 0.5)"]
    return {"title": FIG8.title, "rows": rows, "notes": notes, "goals": goals}


FIG5 = Experiment("fig5", "Fig 5: DeLaN-KF R2 against the kinematic loss weight lambda (UR5, fixed force)",
                  fig5_cells, fig5_summary)
FIG6 = Experiment("fig6", "Fig 6: R2 of the joint torque against the external force magnitude (UR5)",
                  fig6_cells, fig6_summary)
FIG7 = Experiment("fig7", "Fig 7: R2 in the seven force scenarios of Table 3 (UR5)", fig7_cells, fig7_summary)
FIG8 = Experiment("fig8", "Fig 8: trained at 1x force, tested at 1x ... 20x on the same test trajectories (UR5)",
                  fig8_cells, fig8_summary)
