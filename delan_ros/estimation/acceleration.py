"""Causal joint-acceleration estimate for the online path: backward difference + 2nd-order low-pass.

qdd_k = LP(d_k), d_k = (qd_k - qd_{k-1}) / dt_k, LP a 2nd-order Butterworth low-pass designed for the
nominal rate. Delay (group delay at low frequency): dt/2 from the difference plus
sqrt(2) / (2 pi f_c) from the filter, e.g. 1 ms + 9.0 ms at 500 Hz and f_c = 25 Hz (see ``delay_s``).
``update`` (one sample) and ``run`` (a batch) give identical results.
"""

from __future__ import annotations

import numpy as np
from scipy import signal


class CausalAcceleration:
    """qdd from qd, causally (see the module docstring)."""

    def __init__(self, rate_hz: float, cutoff_hz: float, dof: int) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        if not 0 < cutoff_hz < rate_hz / 2:
            raise ValueError(f"accel cutoff must be in (0, {rate_hz / 2}) Hz, got {cutoff_hz}")
        self.rate_hz, self.cutoff_hz, self.dof = float(rate_hz), float(cutoff_hz), dof
        b, a = signal.butter(2, cutoff_hz, fs=rate_hz)
        self.b, self.a = b, a
        self._bf, self._af = b.tolist(), a.tolist()  # Python floats: cheaper per sample, same products
        self.reset()

    @property
    def delay_s(self) -> float:
        """Low-frequency delay of the estimate [s] (difference + filter group delay)."""
        _, gd = signal.group_delay((self.b, self.a), w=[1e-3], fs=self.rate_hz)
        return float(gd[0]) / self.rate_hz + 0.5 / self.rate_hz

    def reset(self) -> None:
        """Forget the history; the next sample returns qdd = 0."""
        self._qd_prev: np.ndarray | None = None
        self._z = np.zeros((2, self.dof))

    def continue_from(self, other: "CausalAcceleration") -> None:
        """Take over the last velocity of another filter (a redesign mid-stream), state at rest."""
        self._qd_prev = None if other._qd_prev is None else other._qd_prev.copy()

    def update(self, qd: np.ndarray, dt: float) -> np.ndarray:
        """qdd (dof,) [rad/s^2] for the new velocity ``qd`` taken ``dt`` s after the previous one."""
        if self._qd_prev is None or not dt > 0:
            d = np.zeros(self.dof)
        else:
            d = (qd - self._qd_prev) / dt
        self._qd_prev = np.array(qd, dtype=float)
        b, a, z = self._bf, self._af, self._z
        y = b[0] * d + z[0]
        z[0] = b[1] * d - a[1] * y + z[1]
        z[1] = b[2] * d - a[2] * y
        return y

    def run(self, qd: np.ndarray, dt: np.ndarray) -> np.ndarray:
        """qdd (N, dof) for a batch qd (N, dof) with steps dt (N,) (dt[0] ignored at a fresh start)."""
        qd = np.asarray(qd, dtype=float)
        d = np.zeros_like(qd)
        if qd.shape[0] == 0:
            return d
        prev = np.vstack([qd[:1] if self._qd_prev is None else self._qd_prev[None], qd[:-1]])
        with np.errstate(divide="ignore", invalid="ignore"):
            d = (qd - prev) / np.asarray(dt, dtype=float)[:, None]
        d[~np.isfinite(d)] = 0.0
        if self._qd_prev is None:
            d[0] = 0.0
        zi = np.stack([self._z[0], self._z[1]])
        y, zf = signal.lfilter(self.b, self.a, d, axis=0, zi=zi)
        self._z = zf
        self._qd_prev = qd[-1].copy()
        return y
