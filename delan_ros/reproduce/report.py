"""results.json (one key per experiment, rows with ``paper`` and ``ours``) and results.md."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from delan_ros.data.outputs import write_text_atomic
from delan_ros.reproduce.claims import claims
from delan_ros.reproduce.claims import markdown as claims_markdown

RESULT_KEYS = ("table2", "fig5", "fig6", "fig7", "fig8", "table4", "fig9", "table5", "inference")


def _cell(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 1e-3 or abs(v) >= 1e4 else f"{v:.4f}"
    if isinstance(v, list):
        return " ".join(_cell(x) for x in v)
    return str(v)


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """A markdown table of summary rows (every key as a column, ``paper`` and ``ours`` last)."""
    if not rows:
        return "(no rows)\n"
    seen = dict.fromkeys(k for r in rows for k in r)  # every row's keys, in order of appearance
    keys = [k for k in seen if k not in ("paper", "ours")] + ["paper", "ours"]
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_cell(r.get(k)) for k in keys) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def public(summary: dict[str, Any]) -> dict[str, Any]:
    """A summary without its traces (those only feed the figures)."""
    return {k: v for k, v in summary.items() if k != "traces"}


def write_json(path: Path, summaries: dict[str, dict[str, Any]], meta: dict[str, Any]) -> None:
    doc: dict[str, Any] = {k: public(summaries[k]) for k in RESULT_KEYS if k in summaries}
    doc["claims"] = claims(summaries)
    doc["meta"] = meta
    write_text_atomic(path, json.dumps(doc, indent=1) + "\n")


def write_markdown(path: Path, summaries: dict[str, dict[str, Any]], meta: dict[str, Any],
                   figures: list[Path]) -> None:
    """results.md: per experiment its goals, honest lines and the table (paper beside ours)."""
    missing = meta["grid"].get("missing")
    out = [f"# delan reproduce: {meta['sizes']['name']} run", "",
           f"Command: `{meta['command']}`  ", f"Machine: {meta['machine']}  ",
           f"Wall time: {meta['wall_s']:.0f} s; cells: {meta['grid']['cells']} "
           f"({meta['grid']['cached']} cached, {meta['grid']['computed']} computed, {meta['grid']['failed']} failed"
           + (f", {missing} MISSING: not computed, reported as n/a" if missing else "")
           + "); "
           f"code version {meta['code_version']}", "",
           "`variant`: `paper` = the model as the paper describes it (no nominal prior, networks from scratch, "
           "the paper's losses), `ours` = as delan_ros ships it (residual nominal prior, least-squares start, "
           "presliding, rotor term). `paper` column: the paper's number, or the claim of its text where it "
           "prints no number (— : none). `ours`: this run (mean over seeds). R² is the mean over the six joints. "
           "`trained`: whether the model learned at these sizes (docs/reproduce.md); a model that did not is "
           "\"not trained: too small\", with no number and no part in the claims.", ""]
    goals = [g | {"experiment": k} for k in RESULT_KEYS if k in summaries for g in summaries[k].get("goals", [])]
    if goals:
        out += ["## Goals of issue 15", "", "| experiment | goal | met | detail |", "|---|---|---|---|"]
        out += [f"| {g['experiment']} | {g['goal']} | {'n/a' if g['met'] is None else ('yes' if g['met'] else 'NO')} "
                f"| {g['detail']} |" for g in goals]
        out.append("")
    out += claims_markdown(claims(summaries), meta["sizes"]["name"])
    for key in RESULT_KEYS:
        if key not in summaries:
            continue
        s = summaries[key]
        out += [f"## {key}: {s['title']}", ""]
        out += [f"- {n}" for n in s.get("notes", [])]
        figs = [p.name for p in figures if p.stem.startswith(key) or p.stem.endswith(key)
                or (key == "table5" and p.stem.startswith("fig10"))]
        out += [""] + [f"![{f}]({f})" for f in figs] + ["", markdown_table(s["rows"])]
    write_text_atomic(path, "\n".join(out) + "\n")
