"""Plots of a diagnosis: residual vs velocity (friction shape), vs time, vs state, NMSE before/after."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from delan_ros.data.outputs import save_figure
from delan_ros.diagnose.residuals import binned
from delan_ros.diagnose.results import Diagnosis
from delan_ros.metrics import nmse

JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
MAX_POINTS = 4000


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _subsample(n: int, seed: int = 0) -> np.ndarray:
    if n <= MAX_POINTS:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, MAX_POINTS, replace=False))


def write_plots(dg: Diagnosis, folder: str | Path, dpi: int = 80) -> list[Path]:
    """Write the diagnosis plots as PNG into ``folder``; returns their paths."""
    plt = _pyplot()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    d = dg.data
    res_sim = d.current - dg.pred_simulation
    res_ext = d.current - dg.pred_extended
    test = dg.split.test
    paths = []
    label = "extended (" + (", ".join(f.effect for f in dg.findings) or "no finding") + ")"
    dof = d.q.shape[1]  # the robot's joints

    # 1. residual vs velocity: the friction shape
    fig, axes = plt.subplots(2, (dof + 1) // 2, figsize=(12, 6.5))
    pick = _subsample(len(d))
    for j, ax in zip(range(dof), axes.flat):
        qd = d.qd[:, j]
        ax.scatter(qd[pick], res_sim[pick, j], s=2, c="0.6", alpha=0.4, lw=0)
        for res, color, name in ((res_sim, "tab:red", "simulation"), (res_ext, "tab:blue", label)):
            c, m, _ = binned(qd, res[:, j], 24)
            ax.plot(c, m, color=color, lw=2, label=name if j == 0 else None)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(f"J{j} {JOINTS[j]}", fontsize=9)
        ax.set_xlabel("qd [rad/s]", fontsize=8)
        ax.set_ylabel("measured - model [A]", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle("Residual vs joint velocity (binned mean; grey: simulation residual)", y=0.99,
                 fontsize=10)
    fig.legend(loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=2, fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    paths.append(_save(fig, folder / "residual_vs_velocity.png", dpi, plt))

    # 2. residual vs time (first trajectory, held-out blocks shaded)
    idx = d.segments()[0]
    t = (d.stamps[idx] - d.stamps[idx[0]]) * 1e-9
    fig, axes = plt.subplots(dof, 1, figsize=(12, 10), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for j, ax in enumerate(axes):
        ax.plot(t, res_sim[idx, j], color="tab:red", lw=0.7, label="simulation")
        ax.plot(t, res_ext[idx, j], color="tab:blue", lw=0.7, label=label)
        held = test[idx]
        ax.fill_between(t, 0, 1, where=held, color="0.9", transform=ax.get_xaxis_transform(),
                        zorder=0)
        ax.set_ylabel(f"J{j} [A]", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].legend(loc="upper right", fontsize=7, ncol=2)
    axes[-1].set_xlabel(f"time [s] ({Path(d.sources[0]).name if d.sources else 'trajectory 0'}; "
                        "grey: held-out blocks)", fontsize=8)
    fig.suptitle("Residual (measured - model current) vs time", fontsize=10)
    fig.tight_layout()
    paths.append(_save(fig, folder / "residual_vs_time.png", dpi, plt))

    # 3. residual vs acceleration and configuration (inertial / gravity signatures)
    fig, axes = plt.subplots(2, dof, figsize=(2.5 * dof, 5), squeeze=False)
    for j in range(dof):
        for row, (x, name) in enumerate(((d.qdd[:, j], "qdd [rad/s^2]"), (d.q[:, j], "q [rad]"))):
            ax = axes[row, j]
            ax.scatter(x[pick], res_sim[pick, j], s=2, c="0.6", alpha=0.4, lw=0)
            for res, color in ((res_sim, "tab:red"), (res_ext, "tab:blue")):
                c, m, _ = binned(x, res[:, j], 16)
                ax.plot(c, m, color=color, lw=1.5)
            ax.set_xlabel(name, fontsize=7)
            ax.tick_params(labelsize=6)
            if row == 0:
                ax.set_title(f"J{j}", fontsize=8)
    fig.suptitle("Residual vs acceleration (top) and position (bottom); red: simulation, "
                 "blue: extended", fontsize=10)
    fig.tight_layout()
    paths.append(_save(fig, folder / "residual_vs_state.png", dpi, plt))

    # 4. held-out NMSE before / after
    meas = d.current[test]
    bars = [("simulation", nmse(meas, dg.pred_simulation[test]), "tab:red"),
            ("extended", nmse(meas, dg.pred_extended[test]), "tab:blue")]
    if dg.pred_learned is not None:
        bars.append(("learned model", nmse(meas, dg.pred_learned[test]), "tab:green"))
    fig, ax = plt.subplots(figsize=(8, 3.5))
    width = 0.8 / len(bars)
    for k, (name, values, color) in enumerate(bars):
        ax.bar(np.arange(dof) + (k - (len(bars) - 1) / 2) * width, values, width, color=color,
               label=name)
    floor = dg.noise_var / np.maximum(np.var(meas, axis=0), 1e-12)
    ax.plot(np.arange(dof), floor, "k_", ms=20, mew=2, label="noise floor")
    ax.set_yscale("log")
    ax.set_xticks(range(dof), [f"J{j}" for j in range(dof)])
    ax.set_ylabel("held-out NMSE")
    ax.legend(fontsize=8)
    ax.set_title("Held-out NMSE per joint, before / after the findings", fontsize=10)
    fig.tight_layout()
    paths.append(_save(fig, folder / "nmse_before_after.png", dpi, plt))
    return paths


def _save(fig, path: Path, dpi: int, plt) -> Path:
    save_figure(fig, path, dpi=dpi)
    plt.close(fig)
    return path
