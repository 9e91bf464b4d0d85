"""Replay plots (matplotlib, Agg): currents, external torque, residual and the collision flag."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from delan_ros.data.outputs import save_figure
from delan_ros.estimation.core import BatchOutput
from delan_ros.training.evaluation import plot_currents


def plot_replay(out: BatchOutput, folder: Path, joint_names: Sequence[str] | None = None,
                title: str = "replay") -> list[Path]:
    """Write currents.png (:func:`~delan_ros.training.evaluation.plot_currents`, as ``evaluate``
    draws it) and external_torque.png into ``folder``; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    t = (out.stamps - out.stamps[0]) * 1e-9
    paths = [plot_currents(folder / "currents.png", t, out.measured_current, out.predicted_current,
                           title=title, joint_names=joint_names)]
    fig, axes = plt.subplots(6, 1, figsize=(10, 12), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t, out.external_torque[:, j], lw=0.8, label="sensorless tau_ext")
        ax.plot(t, out.residual[:, j], lw=0.8, label="observer residual")
        if out.sensor_torque is not None:
            ax.plot(t, out.sensor_torque[:, j], lw=0.8, label="J^T F (sensor)")
        lo, hi = ax.get_ylim()
        ax.fill_between(t, lo, hi, where=out.collision, color="red", alpha=0.15, step="mid")
        ax.set_ylabel(f"{joint_names[j] if joint_names else f'joint {j}'}\n[N m]", fontsize=7)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    paths.append(folder / "external_torque.png")
    save_figure(fig, paths[-1], dpi=90)
    plt.close(fig)
    return paths
