"""Accuracy of predicted vs measured currents per joint (paper 4.1.3; the CONTRACT report fields).

One definition for evaluation, replay and diagnosis: NMSE = MSE / var(measured), R^2 = 1 - NMSE
(= 1 - SSE / SST), RMSE in the units of the inputs; joints are weighted equally in the means.
"""

from __future__ import annotations

import numpy as np

_MIN_VARIANCE = 1e-12  # a joint whose measured signal is constant gets a huge NMSE, not a NaN


def _pair(measured: np.ndarray, predicted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y, p = np.atleast_2d(np.asarray(measured, dtype=float)), np.atleast_2d(np.asarray(predicted, dtype=float))
    if y.shape != p.shape or y.shape[0] == 0:
        raise ValueError(f"metrics need equal non-empty (N, joints) shapes, got {y.shape} and {p.shape}")
    return y, p


def nmse(measured: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """Per-joint normalised MSE: mean((y - y_hat)^2) / var(y)."""
    y, p = _pair(measured, predicted)
    return nmse_from(np.mean((y - p) ** 2, axis=0), y.var(axis=0))


def nmse_from(mse: np.ndarray, variance: np.ndarray) -> np.ndarray:
    """NMSE from the per-joint MSE and var(measured) (accumulated over a stream, ``delan replay``)."""
    return np.asarray(mse) / np.maximum(variance, _MIN_VARIANCE)


def r2(measured: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """Per-joint coefficient of determination 1 - SS_res / SS_tot (= 1 - nmse)."""
    return 1.0 - nmse(measured, predicted)


def rmse(measured: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """Per-joint root-mean-square error (units of the inputs)."""
    y, p = _pair(measured, predicted)
    return np.sqrt(np.mean((y - p) ** 2, axis=0))
