"""Collision detection against the model's own residual spread (uncertainty.py): per-joint
thresholds z* sigma_j(x) sample by sample from one target false-alarm rate, a chi-square over
the joints, or a chi-square on the tool0 force (the low-passed whitened residual projected onto
what a force at tool0 can make); the rest baseline removes the offset of a standing arm. Used by the estimator core when
the model file carries a calibrated spread (``delan calibrate``), else the core keeps the static
thresholds of the params file."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from delan_ros.estimation.observer import CollisionDetector
from delan_ros.estimation.uncertainty import (
    REGIMES,
    STATISTICS,
    ContactState,
    SpreadModel,
    force_statistic,
)


def spread_of(model: Any) -> SpreadModel | None:
    """The calibrated residual spread stored with a model (trained file or overlay), or None."""
    raw = (getattr(model, "meta", None) or {}).get("residual_spread")
    return SpreadModel.from_dict(raw) if raw else None


class ContactTest:
    """One sample at a time: deviation from the rest baseline, per-sample sigma, collision flag."""

    def __init__(self, spread: SpreadModel | None, false_alarms_per_hour: float,
                 statistic: str = "joint", release_ratio: float = 0.5, release_s: float = 0.05,
                 record: bool = False, merge_s: float = 0.3, dof: int = 6,
                 resume_s: float = 0.1) -> None:
        """``spread`` None (calibration): no detection, the features are recorded; ``dof``: the
        robot's joint count (``robot.dof``; 6 for the UR arms). The flag stays
        up ``merge_s`` after the residual released. An onset within it continues the event when it
        points against the event's peak (whitened deviations: a hand letting go makes the arm
        spring back, the same contact) or comes within ``resume_s`` of the release (the push's own
        dip); along or across the push after that it is a new contact, and the flag drops for
        that one sample (the node reports a release and an onset)."""
        if statistic not in STATISTICS:
            raise ValueError(f"contact_statistic must be one of {STATISTICS}, got {statistic!r}")
        self.spread, self.statistic = spread, statistic
        self.levels = [np.inf if spread is None
                       else spread.z_threshold(false_alarms_per_hour, statistic, name)
                       for name in REGIMES]  # per regime: rest, moving, transient
        self.records: list[tuple] | None = [] if record or spread is None else None
        self.state = ContactState(spread, keep_features=self.records is not None)
        self.dof = int(dof)
        self.detector = CollisionDetector(np.ones(dof), np.zeros(dof), release_ratio, release_s)
        self.last_sigma = np.full(dof, np.nan)
        self.merge_ns, self.resume_ns = int(merge_s * 1e9), int(resume_s * 1e9)
        self._released_ns: int | None = None
        self._peak_norm, self._peak_dir = 0.0, np.zeros(dof)  # |z| and z / |z| at the event's peak
        self.jacobian: Callable[[np.ndarray], np.ndarray] | None = None
        self._zs = np.zeros(dof)  # low-passed z of the force statistic
        self._slow = np.zeros(dof)  # its slow part (the high-pass removes it)
        self._slow_frozen_s = 0.0  # how long that slow part has been frozen
        self.last_statistic = math.nan

    @property
    def needs_force(self) -> bool:
        """The force statistic is computed (it is the test, or calibration records it)."""
        return self.statistic == "force" or self.records is not None

    def use_jacobian(self, jacobian: Callable[[np.ndarray], np.ndarray]) -> None:
        """The tool0 Jacobian q (N, 6) -> (N, 6, 6) (rows [v, omega]) of the force statistic."""
        self.jacobian = jacobian

    def reset(self) -> None:
        self.state.reset()
        self.detector.reset()
        self._released_ns = None
        self._zs[:] = 0.0
        self._slow[:] = 0.0
        self._slow_frozen_s = 0.0
        self._peak_norm, self._peak_dir = 0.0, np.zeros(self.dof)

    def _force(self, dev: np.ndarray, sigma: np.ndarray, dt: np.ndarray,
               jv_t: np.ndarray | None, rest: np.ndarray) -> np.ndarray:
        """The force statistic per row (N,) (uncertainty.force_statistic) of z low-passed over
        ``smooth_s`` and, where the arm is not at settled rest (``rest`` False), high-passed over
        ``highpass_s`` (its slow part frozen while some |z_j| of the result exceeds ``freeze_z``,
        at most ``hold_s``, with ``highpass_freeze``); NaN without a Jacobian."""
        if jv_t is None:
            return np.full(dev.shape[0], np.nan)
        st = self.state.settings
        z = dev / sigma
        step = np.maximum(dt, 0.0)
        alpha = (1.0 - np.exp(-step / st.smooth_s)).tolist() if st.smooth_s > 0 else None
        beta = (1.0 - np.exp(-step / st.highpass_s)).tolist() if st.highpass_s > 0 else None
        freeze = st.freeze_z if st.highpass_freeze else math.inf
        if alpha is not None or beta is not None:
            zs, slow = self._zs, self._slow
            for k, still in enumerate(rest.tolist()):
                if alpha is None:
                    zs[:] = z[k]
                else:
                    zs += alpha[k] * (z[k] - zs)
                if beta is None:
                    z[k] = zs
                elif still:
                    slow[:] = 0.0
                    z[k] = zs
                    self._slow_frozen_s = 0.0
                else:
                    fast = zs - slow
                    # max |fast_j| <= freeze (the norm first: the common case, cheaper)
                    if fast @ fast <= freeze * freeze or float(np.abs(fast).max()) <= freeze:
                        self._slow_frozen_s = 0.0
                        slow += beta[k] * fast
                    elif self._slow_frozen_s < st.hold_s:  # a push: not absorbed
                        self._slow_frozen_s += step[k]
                    else:
                        slow += beta[k] * fast
                    z[k] = zs - slow
        return force_statistic(z, jv_t, sigma)

    def jv_t(self, q: np.ndarray) -> np.ndarray | None:
        """J_v^T (N, 6, 3) at q (N, 6) for the force statistic, None when not needed or unknown."""
        if self.jacobian is None or not self.needs_force:
            return None
        return np.swapaxes(self.jacobian(np.atleast_2d(q))[:, :3, :], -1, -2)

    def step(self, r: np.ndarray, qd: np.ndarray, qdd: np.ndarray, H: np.ndarray, dt: float,
             stamp_ns: int, detect: bool, a_next: np.ndarray | None = None,
             q: np.ndarray | None = None) -> tuple[bool, np.ndarray, np.ndarray]:
        """(flag, r - baseline, sigma) for one sample: :meth:`run` of one row."""
        flags, dev, sigma = self.run(r[None], None if q is None else q[None], qd[None], qdd[None],
                                     H[None], np.array([dt]), np.array([stamp_ns]), detect,
                                     None if a_next is None else a_next[None])
        return bool(flags[0]), dev[0], sigma[0]

    def run(self, r: np.ndarray, q: np.ndarray | None, qd: np.ndarray, qdd: np.ndarray,
            H: np.ndarray, dt: np.ndarray, stamps: np.ndarray, detect: bool,
            a_next: np.ndarray | None = None, flags: np.ndarray | None = None,
            dev: np.ndarray | None = None, sigma: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Flags (N,), r - baseline and sigma (N, 6) of consecutive samples (filled into
        ``flags``, ``dev``, ``sigma`` when given); ``detect`` False: state only, flags False;
        ``a_next``: forward velocity steps / dt (None when the next sample is not known); ``q``:
        the poses, for the force statistic. Features, sigma and the statistic are vectorised; the
        event state runs row by row only where a threshold is crossed or an event is open."""
        n = r.shape[0]
        dt = np.asarray(dt, dtype=float)
        d, sg, f, regimes = self.state.update_batch(r, qd, qdd, H, dt, a_next)
        if flags is None:
            flags = np.zeros(n, dtype=bool)
        else:
            flags[:] = False
        if dev is None:
            dev = d
        else:
            dev[:] = d
        if sigma is None:
            sigma = sg
        else:
            sigma[:] = sg
        if n:
            self.last_sigma = sigma[-1].copy()
        force = (self._force(dev, sigma, dt, None if q is None else self.jv_t(q), regimes == 0)
                 if self.needs_force else np.full(n, np.nan))
        if n:
            self.last_statistic = float(force[-1])
        if self.records is not None:
            stamp_list = np.asarray(stamps).tolist()
            self.records += [(stamp_list[k], None if f is None else f[k], dev[k].copy(),
                              sigma[k].copy(), float(force[k]), int(regimes[k]))
                             for k in range(n)]
        if detect and self.spread is not None and n:
            self._detect(dev, sigma, force, regimes, np.asarray(stamps), flags)
        return flags, dev, sigma

    def _thresholds(self, dev: np.ndarray, sigma: np.ndarray, force: np.ndarray,
                    regimes: np.ndarray) -> np.ndarray:
        """Per-joint thresholds (N, 6) for the detector: z* sigma (``joint``), else every joint
        at the same ratio |dev_j| / thr_j = sqrt(statistic / level), so the flag follows the
        statistic."""
        level = np.asarray(self.levels)[regimes]
        if self.statistic == "joint":
            return level[:, None] * sigma
        if self.statistic == "chi2":
            z = dev / sigma
            norm = np.sqrt(np.sum(z * z, axis=1))
        else:
            if np.count_nonzero(np.isfinite(force)) != force.size:
                raise ValueError("contact_statistic force needs the tool Jacobian (use_jacobian)")
            norm = np.sqrt(force)
        return np.maximum(np.abs(dev), 1e-12) * (np.sqrt(level) / np.maximum(norm, 1e-12))[:, None]

    def _detect(self, dev: np.ndarray, sigma: np.ndarray, force: np.ndarray,
                regimes: np.ndarray, stamps: np.ndarray, flags: np.ndarray) -> None:
        """The event state (detector with hysteresis, merged onsets), row by row where it can
        change: a row with no threshold crossed, no event open and no merge window open leaves
        the flag down and skips the detector."""
        thr = self._thresholds(dev, sigma, force, regimes)
        z = dev / sigma
        quiet = np.logical_and.reduce(np.abs(dev) <= thr, axis=1).tolist()  # NaN: not quiet (the detector resets)
        det = self.detector
        stamp_list = stamps.tolist()
        for k, stamp in enumerate(stamp_list):
            if quiet[k] and not det.active and self._released_ns is None:
                continue
            det.static = thr[k]
            flags[k] = self._event_step(dev[k], z[k], stamp)
        det._last_ns = stamp_list[-1]

    def _event_step(self, dev: np.ndarray, z: np.ndarray, stamp_ns: int) -> bool:
        """One row through the detector and the merge window; the flag. ``z``: the whitened
        deviation, whose direction at the event's peak tells a spring-back from a new push."""
        det = self.detector
        was, n_events = det.active, len(det.events)
        flag = det.update(dev, np.zeros(self.dof), stamp_ns)
        lingering = self._released_ns is not None and stamp_ns - self._released_ns <= self.merge_ns
        if was and not flag:
            self._released_ns, lingering = stamp_ns, True
        boundary = False
        if flag and not was and len(det.events) > n_events:
            resumed = self._released_ns is not None and stamp_ns - self._released_ns <= self.resume_ns
            if lingering and n_events and (resumed or self._springs_back(z)):
                new, prev = det.events.pop(), det.events[-1]  # the same contact: one event
                prev.joints += [j for j in new.joints if j not in prev.joints]
                if abs(new.peak_residual) > abs(prev.peak_residual):
                    prev.peak_joint, prev.peak_residual = new.peak_joint, new.peak_residual
                det._event = prev  # the detector continues the merged event
            else:  # a new contact; inside the merge window the flag drops for this sample
                boundary, self._peak_norm = lingering, 0.0
                self._released_ns, lingering = None, False
        if flag:
            norm = float(np.sqrt(z @ z))
            if norm > self._peak_norm:
                self._peak_norm, self._peak_dir = norm, z / norm
        if det.events and (flag or lingering):
            det.events[-1].end_ns = stamp_ns
        if boundary:
            return False
        if not flag and lingering:
            return True
        if not flag:
            self._released_ns = None if not lingering else self._released_ns
        return flag

    def _springs_back(self, z: np.ndarray) -> bool:
        """An onset against the direction of the event's peak (whitened deviations): the arm
        springing back after a hand let go (or the offset a push left), the same contact; along
        or across it, a new push."""
        return self._peak_norm > 0 and float(z @ self._peak_dir) < 0.0
