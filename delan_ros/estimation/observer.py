"""Generalized-momentum observer and threshold/hysteresis collision detection.

Observer (De Luca et al.; Haddadin et al. 2017), on the model's H, C^T qd, g and friction:
  p = H(q) qd,  r = K (p - p(0) - integral(tau_m - tau_F + C^T qd - g + r) dt),  C^T qd = Hdot qd - c,
so that r' = K (tau_ext - r): a first-order low-pass (time constant 1/K per joint) of the torque the
environment exerts on the joints. No joint acceleration is needed. Discretised explicitly (stable for
K dt < 2). A step longer than ``0.5 / K`` (a gap: skipped or late messages) takes the exact
first-order response 1 - exp(-K dt) instead of K dt, so a gap never makes the residual overshoot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def all_true(mask: np.ndarray) -> bool:
    """``np.all`` of the few values of one sample without numpy's per-call overhead."""
    return False not in mask.ravel().tolist()


def all_finite(*arrays: np.ndarray) -> bool:
    """Every value of ``arrays`` finite (the few values of one sample as Python floats: cheaper
    than numpy's per-call overhead)."""
    for a in arrays:
        for value in np.asarray(a).ravel().tolist():
            if not math.isfinite(value):
                return False
    return True


class MomentumObserver:
    """Discrete generalized-momentum observer with per-joint gain ``gain`` [1/s]."""

    def __init__(self, gain: np.ndarray) -> None:
        gain = np.asarray(gain, dtype=float).reshape(-1)
        if not np.all(gain > 0):
            raise ValueError(f"observer gains must be positive, got {gain}")
        self.gain = gain
        self.reset()

    def reset(self) -> None:
        """Restart: the next sample becomes p(0) and the residual starts from zero."""
        self._p0: np.ndarray | None = None
        self._integral = np.zeros_like(self.gain)
        self._r = np.zeros_like(self.gain)

    @property
    def residual(self) -> np.ndarray:
        return self._r.copy()

    def update(self, p: np.ndarray, beta: np.ndarray, dt: float) -> np.ndarray:
        """Residual r (dof,) [N m] for momentum p = H qd and beta = tau_m - tau_F + C^T qd - g.
        A non-finite p, beta or dt restarts the observer and gives NaN for this sample only."""
        if not (all_finite(p, beta) and math.isfinite(dt)):
            self.reset()
            return np.full_like(self.gain, np.nan)
        if self._p0 is None:
            self._p0 = np.array(p, dtype=float)
            self._r = np.zeros_like(self.gain)
            return self._r.copy()
        kdt = self.gain * dt
        if all_true(kdt <= 0.5):
            self._integral += (beta + self._r) * dt
            self._r = self.gain * (p - self._p0 - self._integral)
            return self._r.copy()
        # r' = K (tau_ext - r) over the step, tau_ext ~ (p - p_prev) / dt - beta held constant
        p_prev = self._p0 + self._integral + self._r / self.gain
        alpha = np.where(kdt <= 0.5, kdt, -np.expm1(-kdt))
        self._r = self._r + alpha * ((p - p_prev) / dt - beta - self._r)
        self._integral = p - self._p0 - self._r / self.gain
        return self._r.copy()

    def run(self, p: np.ndarray, beta: np.ndarray, dt: np.ndarray) -> np.ndarray:
        """Residuals (N, dof) for batches p, beta (N, dof) and steps dt (N,) (same as ``update``)."""
        out = np.empty_like(np.asarray(p, dtype=float))
        dts = np.asarray(dt, dtype=float).tolist()
        for k in range(out.shape[0]):
            out[k] = self.update(p[k], beta[k], dts[k])
        return out


@dataclass
class CollisionEvent:
    """One detected collision: first and last stamp [ns], the joint and value of the peak residual,
    the joints that crossed their threshold."""

    start_ns: int
    end_ns: int
    peak_joint: int
    peak_residual: float
    joints: list[int] = field(default_factory=list)

    def as_dict(self) -> dict[str, float | int | list[int]]:
        return {"start_ns": self.start_ns, "end_ns": self.end_ns,
                "duration_s": (self.end_ns - self.start_ns) * 1e-9,
                "peak_joint": self.peak_joint, "peak_residual": self.peak_residual,
                "joints": list(self.joints)}


class CollisionDetector:
    """Collision flag from the residual: thresholds static + velocity- and acceleration-dependent,
    with hysteresis.

    On when any |r_j| > static_j + velocity_j |qd_j| + acceleration_j |qdd_j|; off when every |r_j|
    stays below ``release_ratio`` times its threshold for ``release_s``. The acceleration term covers
    the model error that grows with |qdd| (inertia, friction at velocity reversals) without raising
    the threshold for contacts on a slow or standing arm.
    """

    def __init__(self, static: np.ndarray, velocity: np.ndarray, release_ratio: float = 0.5,
                 release_s: float = 0.05, acceleration: np.ndarray | None = None) -> None:
        self.static = np.asarray(static, dtype=float).reshape(-1)
        self.velocity = np.asarray(velocity, dtype=float).reshape(-1)
        self.acceleration = (np.zeros_like(self.static) if acceleration is None
                             else np.asarray(acceleration, dtype=float).reshape(-1))
        if not np.all(self.static > 0) or np.any(self.velocity < 0) or np.any(self.acceleration < 0):
            raise ValueError("collision thresholds: static must be > 0, velocity and acceleration "
                             ">= 0 per joint")
        if not 0 < release_ratio <= 1:
            raise ValueError(f"release_ratio must be in (0, 1], got {release_ratio}")
        if release_s < 0:
            raise ValueError(f"release_s must be >= 0, got {release_s}")
        self.release_ratio, self.release_ns = float(release_ratio), int(release_s * 1e9)
        self.events: list[CollisionEvent] = []
        self.reset()

    def reset(self) -> None:
        """Clear the flag (an ongoing event is closed at its last stamp)."""
        self.active = False
        self._below_since: int | None = None
        self._event: CollisionEvent | None = None
        self._last_ns = 0

    def threshold(self, qd: np.ndarray, qdd: np.ndarray | None = None) -> np.ndarray:
        """Per-joint trigger threshold [N m] at velocity qd and acceleration qdd."""
        thr = self.static + self.velocity * np.abs(qd)
        return thr if qdd is None else thr + self.acceleration * np.abs(qdd)

    def update(self, residual: np.ndarray, qd: np.ndarray, stamp_ns: int,
               qdd: np.ndarray | None = None) -> bool:
        """New flag for one sample; a non-finite residual releases it (the event ends)."""
        if not all_finite(residual):
            self.reset()
            return False
        thr = self.threshold(qd, qdd)
        ratio = np.abs(residual) / thr
        ratios = ratio.ravel().tolist()  # the joints' few values as Python floats (cheap)
        over = [k for k, x in enumerate(ratios) if x > 1.0]
        self._last_ns = stamp_ns
        if not self.active:
            if over:
                self.active, self._below_since = True, None
                j = int(ratio.argmax())
                self._event = CollisionEvent(stamp_ns, stamp_ns, j, float(residual[j]), over)
                self.events.append(self._event)
            return self.active
        event = self._event
        if event is not None:
            event.end_ns = stamp_ns
            j = int(np.abs(residual).argmax())
            if abs(residual[j]) > abs(event.peak_residual):
                event.peak_joint, event.peak_residual = j, float(residual[j])
            for k in over:
                if k not in event.joints:
                    event.joints.append(k)
        release = self.release_ratio
        if all(x < release for x in ratios):
            if self._below_since is None:
                self._below_since = stamp_ns
            if stamp_ns - self._below_since >= self.release_ns:
                self.active, self._event = False, None
        else:
            self._below_since = None
        return self.active
