"""Evaluation the paper's way (section 4.1.3): per-joint NMSE, RMSE, R^2, equal joint weighting."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from delan_ros.data.datasets import Dataset
from delan_ros.data.outputs import save_figure, write_text_atomic
from delan_ros.metrics import nmse, rmse
from delan_ros.models.motor import motor_acceleration

STANDSTILL = 0.01  # |qd| below this [rad/s] counts as standstill


@dataclass
class EvalResult:
    """Metrics of predicted vs measured currents (lists of one value per joint)."""

    nmse: list[float]
    rmse: list[float]
    r2: list[float]
    samples: int
    standstill_error_fraction: list[float] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def r2_mean(self) -> float:
        return float(np.mean(self.r2))

    @property
    def nmse_mean(self) -> float:
        return float(np.mean(self.nmse))

    def to_dict(self) -> dict[str, Any]:
        return {"nmse": self.nmse, "rmse": self.rmse, "r2": self.r2, "r2_mean": self.r2_mean,
                "nmse_mean": self.nmse_mean, "samples": self.samples,
                "standstill_error_fraction": self.standstill_error_fraction, **self.meta}


def current_metrics(measured: np.ndarray, predicted: np.ndarray, qd: np.ndarray | None = None
                    ) -> EvalResult:
    """NMSE = MSE / var(measured), RMSE [A], R^2 = 1 - SSE / SST per joint, for (N, 6) arrays."""
    y, p = np.asarray(measured, dtype=float), np.asarray(predicted, dtype=float)
    if y.shape != p.shape or y.ndim != 2 or y.shape[0] < 2:
        raise ValueError(f"need matching (N >= 2, n) arrays, got {y.shape} and {p.shape}")
    frac: list[float] = []
    if qd is not None:
        err = (y - p) ** 2
        still = np.abs(qd) < STANDSTILL
        frac = ((err * still).sum(0) / np.maximum(err.sum(0), 1e-12)).tolist()
    e = nmse(y, p)
    return EvalResult(nmse=e.tolist(), rmse=rmse(y, p).tolist(), r2=(1 - e).tolist(),
                      samples=int(y.shape[0]), standstill_error_fraction=frac)


def dataset_motor_acceleration(ds: Dataset) -> np.ndarray:
    """:func:`~delan_ros.models.motor.motor_acceleration` of a dataset (its times, else its rate)."""
    t = ds.t if ds.t.shape == (len(ds),) else np.arange(len(ds)) / ds.rate_hz
    return motor_acceleration(ds.qd, t, ds.trajectory)


def predict_dataset(model: Any, ds: Dataset) -> np.ndarray:
    """Predicted currents (N, 6) for a dataset, trajectory by trajectory (state reset between).

    Motor models with the rotor term also get the raw forward-difference accelerations of the data.
    """
    out = np.empty_like(ds.current)
    qdd_motor = None
    if getattr(model, "uses_rotor_acceleration", False):
        qdd_motor = dataset_motor_acceleration(ds)
    wrench = ds.wrench if ds.has_wrench else None
    for tid in np.unique(ds.trajectory):
        idx = np.flatnonzero(ds.trajectory == tid)
        if hasattr(model, "reset_state"):
            model.reset_state()
        w = None if wrench is None else wrench[idx]
        extra = {} if qdd_motor is None else {"qdd_motor": qdd_motor[idx]}
        out[idx] = model.predict(ds.q[idx], ds.qd[idx], ds.qdd[idx], w, **extra).current
    if hasattr(model, "reset_state"):
        model.reset_state()
    return out


def evaluate_dataset(model: Any, ds: Dataset) -> EvalResult:
    """:func:`current_metrics` of a model on a dataset."""
    return current_metrics(ds.current, predict_dataset(model, ds), ds.qd)


def markdown_table(rows: dict[str, EvalResult], joints: int = 6) -> str:
    """Markdown table: one row per name, mean R^2 then per-joint NMSE."""
    head = "| model | mean R² | " + " | ".join(f"NMSE j{j}" for j in range(joints)) + " |"
    sep = "|" + "---|" * (joints + 2)
    lines = [head, sep]
    for name, res in rows.items():
        lines.append(f"| {name} | {res.r2_mean:.4f} | " + " | ".join(f"{v:.4f}" for v in res.nmse) + " |")
    return "\n".join(lines)


def write_report(path: Path, result: EvalResult, extra: dict[str, Any] | None = None) -> None:
    """The evaluation JSON (CONTRACT section 4: nmse, r2, r2_mean, plus rmse and metadata)."""
    data = result.to_dict()
    data.update(extra or {})
    write_text_atomic(path, json.dumps(data, indent=2))


def currents_figure(t: np.ndarray, measured: np.ndarray, predicted: np.ndarray, *, title: str = "",
                    joint_names: Sequence[str] | None = None) -> Any:
    """Fig.-4-style figure: measured vs predicted current per joint, each panel labelled with its
    joint name and R², the title ending in the mean R² (``evaluate`` and ``replay`` alike)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from delan_ros.metrics import r2

    n = measured.shape[1]
    score = r2(measured, predicted)
    fig, axes = plt.subplots(n, 1, figsize=(10, 1.6 * n + 1), sharex=True)
    for j, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(t, measured[:, j], color="0.3", lw=1.0, label="measured")
        ax.plot(t, predicted[:, j], color="tab:red", lw=0.9, ls="--", label="predicted")
        ax.set_ylabel(f"{joint_names[j] if joint_names else f'joint {j}'}\n[A]", fontsize=7)
        ax.text(0.01, 0.95, f"R² {score[j]:.4f}", transform=ax.transAxes, ha="left", va="top",
                fontsize=7, bbox={"facecolor": "white", "alpha": 0.7, "lw": 0})
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(loc="upper right", fontsize=7, ncol=2)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle(f"{title}: mean R² {np.mean(score):.4f}" if title else f"mean R² {np.mean(score):.4f}",
                 fontsize=9)
    fig.tight_layout()
    return fig


def plot_currents(path: Path, t: np.ndarray, measured: np.ndarray, predicted: np.ndarray, *,
                  title: str = "", joint_names: Sequence[str] | None = None) -> Path:
    """:func:`currents_figure` as a PNG."""
    import matplotlib.pyplot as plt

    fig = currents_figure(t, measured, predicted, title=title, joint_names=joint_names)
    path = save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
