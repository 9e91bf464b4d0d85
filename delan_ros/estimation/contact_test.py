"""Collision detection against the model's own residual spread (uncertainty.py): per-joint
thresholds z* sigma_j(x) sample by sample from one target false-alarm rate, or a chi-square over
the joints; the rest baseline removes the offset of a standing arm. Used by the estimator core when
the model file carries a calibrated spread (``delan calibrate``), else the core keeps the static
thresholds of the params file."""

from __future__ import annotations

from typing import Any

import numpy as np

from delan_ros.estimation.observer import CollisionDetector
from delan_ros.estimation.uncertainty import (
    REGIMES,
    STATISTICS,
    ContactState,
    SpreadModel,
)


def spread_of(model: Any) -> SpreadModel | None:
    """The calibrated residual spread stored with a model (trained file or overlay), or None."""
    raw = (getattr(model, "meta", None) or {}).get("residual_spread")
    return SpreadModel.from_dict(raw) if raw else None


class ContactTest:
    """One sample at a time: deviation from the rest baseline, per-sample sigma, collision flag."""

    def __init__(self, spread: SpreadModel | None, false_alarms_per_hour: float,
                 statistic: str = "joint", release_ratio: float = 0.5, release_s: float = 0.05,
                 record: bool = False, merge_s: float = 0.3) -> None:
        """``spread`` None (calibration): no detection, the features are recorded. The flag stays
        up ``merge_s`` after the residual released, and an onset within it continues the event: a
        hand letting go makes the arm spring back, which is the same contact."""
        if statistic not in STATISTICS:
            raise ValueError(f"contact_statistic must be one of {STATISTICS}, got {statistic!r}")
        self.spread, self.statistic = spread, statistic
        self.levels = [np.inf if spread is None
                       else spread.z_threshold(false_alarms_per_hour, statistic, name)
                       for name in REGIMES]  # per regime: rest, moving, transient
        self.records: list[tuple] | None = [] if record or spread is None else None
        self.state = ContactState(spread, keep_features=self.records is not None)
        self.detector = CollisionDetector(np.ones(6), np.zeros(6), release_ratio, release_s)
        self.last_sigma = np.full(6, np.nan)
        self.merge_ns = int(merge_s * 1e9)
        self._released_ns: int | None = None

    def reset(self) -> None:
        self.state.reset()
        self.detector.reset()
        self._released_ns = None

    def step(self, r: np.ndarray, qd: np.ndarray, qdd: np.ndarray, H: np.ndarray, dt: float,
             stamp_ns: int, detect: bool, a_next: np.ndarray | None = None
             ) -> tuple[bool, np.ndarray, np.ndarray]:
        """(flag, r - baseline, sigma) for one sample; ``detect`` False: state only, flag False;
        ``a_next``: forward velocity step / dt (None when the next sample is not known)."""
        dev, sigma, f = self.state.update(r, qd, qdd, H, dt, a_next)
        self.last_sigma = sigma
        if self.records is not None:
            self.records.append((stamp_ns, f, dev, sigma))
        if not detect or self.spread is None:
            return False, dev, sigma
        level = self.levels[self.state.regime]
        if self.statistic == "joint":
            thr = level * sigma
        else:  # every joint at the same ratio sqrt(chi2 / level)
            z = dev / sigma
            norm = float(np.sqrt(z @ z))
            thr = sigma * np.sqrt(level) * np.maximum(np.abs(z), 1e-12) / max(norm, 1e-12)
        det = self.detector
        det.static = thr
        was, n_events = det.active, len(det.events)
        flag = det.update(dev, np.zeros(6), stamp_ns)
        lingering = self._released_ns is not None and stamp_ns - self._released_ns <= self.merge_ns
        if was and not flag:
            self._released_ns, lingering = stamp_ns, True
        if flag and not was and lingering and len(det.events) > n_events and n_events:
            new, prev = det.events.pop(), det.events[-1]  # the same contact: one event
            prev.joints += [j for j in new.joints if j not in prev.joints]
            if abs(new.peak_residual) > abs(prev.peak_residual):
                prev.peak_joint, prev.peak_residual = new.peak_joint, new.peak_residual
            det._event = prev  # the detector continues the merged event
        if det.events and (flag or lingering):
            det.events[-1].end_ns = stamp_ns
        if not flag and lingering:
            return True, dev, sigma
        if not flag:
            self._released_ns = None if not lingering else self._released_ns
        return flag, dev, sigma
