"""PNG figures in the paper's layout (Figs 4-10) from the experiment summaries."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from delan_ros.data.outputs import save_figure

VARIANT_LABEL = {"ours": "as delan_ros ships it", "paper": "as the paper describes it"}
MODELS = ("ffnn", "delan", "delan-ffnn", "lnn", "smm-c", "delan-motor", "delan-jf", "delan-kf",
          "delan-mjf", "delan-mkf")
COLOR = {m: f"C{i}" for i, m in enumerate(MODELS)}  # one colour per model in every panel


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _panels(plt, n: int = 2, width: float = 12.0, height: float = 4.2):
    fig, axes = plt.subplots(1, n, figsize=(width, height), squeeze=False)
    return fig, axes[0]


def _save(plt, fig, title: str, path: Path) -> Path:
    """Title, lay out, write the PNG and free the figure."""
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def _valid(v: float | None) -> float:
    """The paper omits points outside [0, 1]; so do we (NaN)."""
    return np.nan if v is None or not 0 <= v <= 1 else v


def empty_panel_note(rows: list[dict[str, Any]], variant: str) -> str | None:
    """What to write on a panel with nothing to show (None when it shows something): the variant
    did not run, or every R² of it lies outside [0, 1] (omitted, as in the paper)."""
    values = [r.get("ours") for r in rows if r.get("variant") == variant]
    if not values:
        return f"{VARIANT_LABEL[variant]}: not run here\n(see the other panel and results.md)"
    if np.all(np.isnan([_valid(v) for v in values])):
        finite = [v for v in values if v is not None and np.isfinite(v)]
        worst = f" (from {min(finite):.3g} to {max(finite):.3g})" if finite else ""
        return (f"no point to show: all {len(values)} R² values{worst}\nlie outside [0, 1] and are "
                "omitted, as in the paper\n(the numbers are in results.md)")
    return None


def _note_if_empty(ax, rows: list[dict[str, Any]], variant: str) -> None:
    note = empty_panel_note(rows, variant)
    if note:
        ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center", fontsize=9,
                color="0.35", wrap=True)


def lines_figure(summary: dict[str, Any], x: str, xlabel: str, *, logx: bool = False,
                 models: list[str] | None = None) -> Any:
    """The two-panel R² line figure (paper variant left, ours right) of one sweep; a panel with
    nothing to show says why (:func:`empty_panel_note`)."""
    plt = _plt()
    fig, axes = _panels(plt)
    rows = summary["rows"]
    names = models or list(dict.fromkeys(r["model"] for r in rows))
    for ax, variant in zip(axes, ("paper", "ours")):
        _note_if_empty(ax, rows, variant)
        for m in names:
            pts = sorted((r[x], _valid(r["ours"])) for r in rows if r["model"] == m and r["variant"] == variant)
            if pts and not np.all(np.isnan([p[1] for p in pts])):
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=m, color=COLOR.get(m))
        ax.set_title(VARIANT_LABEL[variant] + " (R² outside [0, 1] omitted, as in the paper)", fontsize=9)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("R²")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        if logx:
            ax.set_xscale("log")
    if axes[-1].get_lines():
        axes[-1].legend(fontsize=7, ncol=2, loc="lower left")
    fig.suptitle(summary["title"], fontsize=11)
    return fig


def _lines(summary: dict[str, Any], x: str, path: Path, xlabel: str, *, logx: bool = False,
           models: list[str] | None = None) -> Path:
    fig = lines_figure(summary, x, xlabel, logx=logx, models=models)
    return _save(_plt(), fig, summary["title"], path)


def fig4(summary: dict[str, Any], path: Path) -> Path | None:
    traces = summary.get("traces") or {}
    envs = sorted({k.split("/")[0] for k in traces})
    if not envs:
        return None
    plt = _plt()
    joints = (1, 5)
    fig, axes = plt.subplots(len(envs), len(joints), figsize=(12, 3.2 * len(envs)), squeeze=False)
    for i, env in enumerate(envs):
        for j, joint in enumerate(joints):
            ax = axes[i, j]
            ref = traces.get(f"{env}/delan-motor/ours") or traces.get(f"{env}/ffnn/ours")
            if ref:
                ax.plot(np.asarray(ref["measured"])[:, joint], "k", lw=1.2, label="measured")
            for key, color in ((f"{env}/delan-motor/ours", "r"), (f"{env}/ffnn/ours", "b")):
                if key in traces:
                    ax.plot(np.asarray(traces[key]["predicted"])[:, joint], color, lw=0.9,
                            label=key.split("/")[1])
            ax.set_title(f"{env}: joint {joint}", fontsize=10)
            ax.set_xlabel("sample")
            ax.set_ylabel("current [A]")
    axes[0, -1].legend(fontsize=8)
    return _save(plt, fig, "Fig 4 / Table 2: UR10e currents, first test trajectory", path)


def fig7(summary: dict[str, Any], path: Path) -> Path:
    plt = _plt()
    fig, axes = _panels(plt, 2, 14, 4.6)
    rows = summary["rows"]
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    models = list(dict.fromkeys(r["model"] for r in rows))
    width = 0.8 / len(models)
    for ax, variant in zip(axes, ("paper", "ours")):
        _note_if_empty(ax, rows, variant)
        for k, m in enumerate(models):
            vals = [_valid(next((r["ours"] for r in rows if r["model"] == m and r["scenario"] == s
                                 and r["variant"] == variant), None)) for s in scenarios]
            ax.bar(np.arange(len(scenarios)) + k * width, vals, width, label=m, color=COLOR.get(m))
        ax.set_xticks(np.arange(len(scenarios)) + 0.4 - width / 2)
        ax.set_xticklabels([s.replace("_", "\n") for s in scenarios], fontsize=7)
        ax.set_ylim(0, 1.02)
        ax.set_ylabel("R²")
        ax.set_title(VARIANT_LABEL[variant] + " (missing bars: R² outside [0, 1], as in the paper)", fontsize=9)
    axes[-1].legend(fontsize=6, ncol=2, loc="lower left")
    return _save(plt, fig, summary["title"], path)


def fig9(summary: dict[str, Any], path: Path) -> Path:
    plt = _plt()
    fig, axes = _panels(plt)
    rows = summary["rows"]
    for ax, variant in zip(axes, ("paper", "ours")):
        for m in dict.fromkeys(r["model"] for r in rows):
            pts = sorted((r["fraction"], r["ours"], r["min"], r["max"]) for r in rows
                         if r["model"] == m and r["variant"] == variant and r["ours"] is not None)
            if not pts:
                continue
            x, y, lo, hi = (np.asarray(c, dtype=float) for c in zip(*pts))
            line = ax.plot(100 * x, np.clip(y, 0, 1), marker="o", label=m, color=COLOR.get(m))[0]
            ax.fill_between(100 * x, np.clip(lo, 0, 1), np.clip(hi, 0, 1), color=line.get_color(), alpha=0.2)
        ax.set_xlabel("training data [%]")
        ax.set_ylabel("R²")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.set_title(VARIANT_LABEL[variant], fontsize=10)
    axes[-1].legend(fontsize=7, loc="lower right")
    return _save(plt, fig, summary["title"], path)


def fig10(summary: dict[str, Any], path: Path) -> Path | None:
    traces = {k: v for k, v in (summary.get("traces") or {}).items() if v}
    if not traces:
        return None
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(14, 6.5))
    ref = traces.get("truth") or next(iter(traces.values()))
    t = np.asarray(ref["t"])
    for j, ax in enumerate(axes.flat):
        ax.plot(t, np.asarray(ref["q_des"])[:, j], "k--", lw=1.2, label="desired")
        for key in ("truth", "delan/ours", "delan-ffnn/ours", "delan-jf/ours", "delan-kf/ours", "delan-mkf/ours"):
            if key in traces:
                ax.plot(np.asarray(traces[key]["t"]), np.asarray(traces[key]["q"])[:, j], lw=0.9, label=key)
        ax.set_title(f"joint {j}", fontsize=10)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("q [rad]")
    axes[0, 0].legend(fontsize=7)
    return _save(plt, fig, "Fig 10: tracking under the disturbance (UR5, computed-torque control)", path)


def write_figures(summaries: dict[str, dict[str, Any]], out: Path) -> list[Path]:
    """Every figure whose experiment ran; returns the PNG paths."""
    made: list[Path | None] = []
    s = summaries
    if "table2" in s:
        made.append(fig4(s["table2"], out / "fig4_table2.png"))
    if "fig5" in s:
        made.append(_lines(s["fig5"], "lambda", out / "fig5_lambda.png", "λ", logx=True))
    if "fig6" in s:
        made.append(_lines(s["fig6"], "force_n", out / "fig6_force.png", "external force [N]"))
    if "fig7" in s:
        made.append(fig7(s["fig7"], out / "fig7_scenarios.png"))
    if "fig8" in s:
        made.append(_lines(s["fig8"], "factor", out / "fig8_generalisation.png", "force factor", logx=True))
    if "fig9" in s:
        made.append(fig9(s["fig9"], out / "fig9_data_fraction.png"))
    if "table5" in s:
        made.append(fig10(s["table5"], out / "fig10_tracking.png"))
    return [p for p in made if p is not None]
