"""Residual analysis: measured minus model current per joint, against time and the robot state."""

from __future__ import annotations

from typing import Any

import numpy as np

from delan_ros.diagnose.data import DiagnoseData
from delan_ros.sim.catalogue.base import smooth_sign

N_BINS = 12


def binned(x: np.ndarray, y: np.ndarray, n_bins: int = N_BINS) -> tuple[np.ndarray, np.ndarray,
                                                                       np.ndarray]:
    """Bin centres, mean and std of y in equal-count bins of x (empty bins dropped)."""
    edges = np.unique(np.quantile(x, np.linspace(0, 1, n_bins + 1)))
    if edges.size < 2:
        return np.array([float(np.mean(x))]), np.array([float(np.mean(y))]), np.array([0.0])
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
    centres, means, stds = [], [], []
    for b in range(edges.size - 1):
        sel = idx == b
        if sel.any():
            centres.append(float(np.mean(x[sel])))
            means.append(float(np.mean(y[sel])))
            stds.append(float(np.std(y[sel])))
    return np.array(centres), np.array(means), np.array(stds)


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    sa, sb = float(np.std(a)), float(np.std(b))
    if sa < 1e-12 or sb < 1e-12:
        return 0.0
    return float(np.mean((a - a.mean()) * (b - b.mean())) / (sa * sb))


def residual_summary(data: DiagnoseData, pred: np.ndarray, tau_rb: np.ndarray,
                     wrench_torque: np.ndarray | None = None) -> list[dict[str, Any]]:
    """Per joint: RMS / mean of the residual, its correlation with state signals, friction shape.

    Args:
        data: measured samples.
        pred: (N, 6) model currents [A].
        tau_rb: (N, 6) rigid-body torque [N m] (sign of the power flow qd * tau_rb).
        wrench_torque: (N, 6) J^T F [N m] when a wrench was recorded.
    Returns:
        One dict per joint (JSON-ready).
    """
    res = data.current - pred
    t = data.stamps * 1e-9
    out = []
    for j in range(res.shape[1]):
        r, qd = res[:, j], data.qd[:, j]
        corr = {"velocity": _corr(r, qd), "sign_velocity": _corr(r, smooth_sign(qd)),
                "acceleration": _corr(r, data.qdd[:, j]), "time": _corr(r, t),
                "rigid_body_torque": _corr(r, tau_rb[:, j])}
        for k, name in enumerate(("cos_q", "sin_q")):
            corr[name] = _corr(r, np.cos(data.q[:, j]) if k == 0 else np.sin(data.q[:, j]))
        if wrench_torque is not None:
            corr["wrench_torque"] = _corr(r, wrench_torque[:, j])
        driving = qd * tau_rb[:, j] >= 0
        moving = np.abs(qd) > 0.02
        power = {}
        for key, sel in (("driving", driving & moving), ("braking", ~driving & moving)):
            power[key] = float(np.mean(r[sel] * np.sign(qd[sel]))) if sel.any() else 0.0
        centres, means, _ = binned(qd, r)
        out.append({"joint": j, "rms": float(np.sqrt(np.mean(r ** 2))), "mean": float(np.mean(r)),
                    "correlation": {k: round(v, 4) for k, v in corr.items()},
                    "friction_shape": {"velocity": np.round(centres, 4).tolist(),
                                       "mean_residual": np.round(means, 5).tolist()},
                    "power_flow_signed_mean": power})
    return out
