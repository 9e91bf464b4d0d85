"""The paper's claims, checked on a run's summaries: reproduced yes / no, ours and the paper-style variant.

Each claim reads the rows of the experiments it needs; a number that is missing (the experiment did not
run, the cell failed, or the model was "not trained: too small", :mod:`delan_ros.reproduce.learned`)
makes the claim "not measured" for that variant, never "no". Where a claim does not hold, ``why``
gives the numbers that break it.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from delan_ros.reproduce.experiments.forces import SCENARIOS

FORCE_AWARE = ("delan-jf", "delan-kf", "delan-mjf", "delan-mkf")
TABLE4_ORDER = ("delan-mkf", "delan-mjf", "delan-ffnn", "ffnn", "smm-c", "lnn")  # paper, best first
TRACKING_ORDER = ("delan-kf", "delan-jf", "delan-ffnn", "delan")  # paper Table 5, best (lowest RMSE) first
Verdict = tuple[bool | None, str]  # (holds, why / the numbers)
Get = Callable[..., Any]


def _rows(summaries: dict[str, dict[str, Any]], key: str) -> list[dict[str, Any]]:
    return summaries.get(key, {}).get("rows", [])


def _value(summaries: dict[str, dict[str, Any]], key: str, variant: str, **match: Any) -> Any:
    for r in _rows(summaries, key):
        if r.get("variant") == variant and all(r.get(k) == v for k, v in match.items()):
            return r.get("ours")
    return None


def _missing(names: list[str]) -> Verdict:
    return None, "not measured: " + ", ".join(names)


def _f(x: float) -> str:
    return f"{x:.3f}"


def _order(values: dict[str, float | None], order: tuple[str, ...], lower_is_better: bool = False) -> Verdict:
    """Whether the measured values keep the paper's order (models without a value left out, >= 2 needed)."""
    have = [(m, float(v)) for m in order if (v := values.get(m)) is not None]
    if len(have) < 2:
        return _missing([m for m in order if values.get(m) is None])
    sign = -1 if lower_is_better else 1
    bad = [f"{a} {_f(x)} vs {b} {_f(y)}" for (a, x), (b, y) in zip(have, have[1:]) if sign * (x - y) < 0]
    text = " > ".join(f"{m} {_f(v)}" for m, v in have) if not lower_is_better else \
        " < ".join(f"{m} {_f(v)}" for m, v in have)
    left = [m for m in order if values.get(m) is None]
    text += f" (not measured: {', '.join(left)})" if left else ""
    return (not bad, text if not bad else "out of order: " + "; ".join(bad))


def table2_order(s: dict[str, Any], variant: str, env: str) -> Verdict:
    motor, ffnn = (_value(s, "table2", variant, env=env, model=m) for m in ("delan-motor", "ffnn"))
    if motor is None or ffnn is None:
        return _missing([m for m, v in (("delan-motor", motor), ("ffnn", ffnn)) if v is None])
    return motor > ffnn, f"delan-motor {_f(motor)} vs ffnn {_f(ffnn)}"


def fig7_ranking(s: dict[str, Any], variant: str, scenario: str) -> Verdict:
    """In the scenario every force-aware model beats the force-blind DeLaN (and FFNN)."""
    blind = {m: _value(s, "fig7", variant, scenario=scenario, model=m) for m in ("delan", "ffnn")}
    aware = {m: _value(s, "fig7", variant, scenario=scenario, model=m) for m in FORCE_AWARE}
    have_blind = {m: v for m, v in blind.items() if v is not None}
    have_aware = {m: v for m, v in aware.items() if v is not None}
    if not have_blind or not have_aware:
        return _missing([m for m, v in {**blind, **aware}.items() if v is None])
    worst_aware = min(have_aware, key=have_aware.__getitem__)
    best_blind = max(have_blind, key=have_blind.__getitem__)
    ok = have_aware[worst_aware] > have_blind[best_blind]
    return ok, f"lowest force-aware {worst_aware} {_f(have_aware[worst_aware])} vs best force-blind " \
               f"{best_blind} {_f(have_blind[best_blind])}"


def fig7_kf_jf(s: dict[str, Any], variant: str) -> Verdict:
    vals = {(m, sc): _value(s, "fig7", variant, scenario=sc, model=m) for m in ("delan-kf", "delan-jf")
            for sc in SCENARIOS}
    have = {k: v for k, v in vals.items() if v is not None}
    if not have:
        return _missing(["delan-kf", "delan-jf"])
    (m, sc), low = min(have.items(), key=lambda kv: kv[1])
    return low > 0.85, f"lowest {m} {_f(low)} ({sc}); {len(have)} of {len(vals)} cells measured"


def fig7_delan(s: dict[str, Any], variant: str) -> Verdict:
    vals = {sc: _value(s, "fig7", variant, scenario=sc, model="delan") for sc in SCENARIOS}
    have = {k: v for k, v in vals.items() if v is not None}
    if not have:
        return _missing(["delan"])
    bad = [f"{sc} {_f(v)}" for sc, v in have.items() if sc not in ("vibration", "impact") and v >= 0.6]
    return not bad, ("every force scenario < 0.6" if not bad else ">= 0.6 in " + ", ".join(bad))


def fig8_kf(s: dict[str, Any], variant: str) -> Verdict:
    factors = sorted({r["factor"] for r in _rows(s, "fig8")})
    if not factors or factors[-1] < 20:
        return _missing(["fig8 at 20x"])
    kf = _value(s, "fig8", variant, factor=factors[-1], model="delan-kf")
    return (None, "not measured: delan-kf") if kf is None else (kf > 0.8, f"delan-kf {_f(kf)} at 20x")


def fig8_delan(s: dict[str, Any], variant: str) -> Verdict:
    factors = sorted({r["factor"] for r in _rows(s, "fig8")})
    if not factors or factors[-1] < 20:
        return _missing(["fig8 at 20x"])
    d, kf = (_value(s, "fig8", variant, factor=factors[-1], model=m) for m in ("delan", "delan-kf"))
    if d is None:
        return _missing(["delan"])
    ok = d < 0.5 and (kf is None or kf > d)
    return ok, f"delan {_f(d)} at 20x" + ("" if kf is None else f", delan-kf {_f(kf)}")


def table4_ranking(s: dict[str, Any], variant: str) -> Verdict:
    return _order({m: _value(s, "table4", variant, model=m) for m in TABLE4_ORDER}, TABLE4_ORDER)


def fig9_efficiency(s: dict[str, Any], variant: str) -> Verdict:
    """DeLaN-MKF / MJF stable (within 0.01 of their 100 % R²) from a smaller fraction than FFNN."""
    rows = [r for r in _rows(s, "fig9") if r.get("variant") == variant]
    fractions = sorted({r["fraction"] for r in rows})
    if not fractions or fractions[-1] != 1.0 or len(fractions) < 2:
        return _missing(["fig9 fractions"])
    get = {(r["fraction"], r["model"]): r["ours"] for r in rows}

    def first(model: str) -> float | None:
        full = get.get((1.0, model))
        if full is None or any(get.get((f, model)) is None for f in fractions):
            return None
        return next(f for f in fractions if get[(f, model)] >= full - 0.01)

    stable = {m: first(m) for m in ("delan-mkf", "delan-mjf", "ffnn")}
    if stable["ffnn"] is None or (stable["delan-mkf"] is None and stable["delan-mjf"] is None):
        return _missing([m for m, f in stable.items() if f is None])
    text = ", ".join(f"{m} from {f * 100:.0f} %" for m, f in stable.items() if f is not None)
    ok = all(f <= 0.5 and f < stable["ffnn"] for m, f in stable.items() if m != "ffnn" and f is not None)
    return ok, text + " (paper: MKF / MJF 40-50 %, FFNN 90 %)"


def table5_order(s: dict[str, Any], variant: str) -> Verdict:
    vals = {}
    for m in TRACKING_ORDER:
        v = _value(s, "table5", variant, model=m)
        vals[m] = None if v is None else float(np.mean(v))
    return _order(vals, TRACKING_ORDER, lower_is_better=True)


CLAIMS: list[tuple[str, str, Callable[[dict[str, Any], str], Verdict]]] = [
    ("table2", "Table 2 ideal: DeLaN-motor beats FFNN", lambda s, v: table2_order(s, v, "ideal")),
    ("table2", "Table 2 real: DeLaN-motor beats FFNN", lambda s, v: table2_order(s, v, "real")),
    *[("fig7", f"Fig 7 {sc}: every force-aware DeLaN beats DeLaN and FFNN",
       (lambda scenario: lambda s, v: fig7_ranking(s, v, scenario))(sc)) for sc in SCENARIOS],
    ("fig7", "Fig 7: DeLaN-KF / JF > 0.85 in every scenario", fig7_kf_jf),
    ("fig7", "Fig 7: force-blind DeLaN < 0.6 outside vibration / impact", fig7_delan),
    ("fig8", "Fig 8: DeLaN-KF > 0.8 at 20x force (trained at 1x)", fig8_kf),
    ("fig8", "Fig 8: DeLaN < 0.5 at 20x force, below DeLaN-KF", fig8_delan),
    ("table4", "Table 4: ranking MKF > MJF > DeLaN-FFNN > FFNN > SMM-C > LNN", table4_ranking),
    ("fig9", "Fig 9: MKF / MJF stable from <= 50 % of the data, before FFNN", fig9_efficiency),
    ("table5", "Table 5: tracking order KF < JF < DeLaN-FFNN < DeLaN (mean RMSE)", table5_order),
]


def claims(summaries: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per claim whose experiment ran: ``{"experiment", "claim", "ours", "paper_style"}``,
    each variant ``{"holds": bool | None, "why": str}``."""
    out = []
    for key, text, check in CLAIMS:
        if key not in summaries:
            continue
        row: dict[str, Any] = {"experiment": key, "claim": text}
        for variant, name in (("ours", "ours"), ("paper", "paper_style")):
            holds, why = check(summaries, variant)
            row[name] = {"holds": holds, "why": why}
        out.append(row)
    return out


def markdown(rows: list[dict[str, Any]], size: str) -> list[str]:
    """The claims table of results.md."""
    word = {True: "yes", False: "NO", None: "not measured"}
    lines = [f"## Claims of the paper at the {size} sizes", "",
             "Reproduced yes / NO per variant (`ours` as shipped, `paper-style` as the paper describes it), "
             "with the numbers; \"not measured\" where a model was not trained at these sizes or its "
             "experiment did not run.", "",
             "| experiment | claim | ours | paper-style | ours: numbers | paper-style: numbers |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['experiment']} | {r['claim']} | {word[r['ours']['holds']]} | {word[r['paper_style']['holds']]} "
              f"| {r['ours']['why']} | {r['paper_style']['why']} |" for r in rows]
    return lines + [""]
