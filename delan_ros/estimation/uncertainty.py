"""The contact-free residual's spread as a function of the state, and the contact test built on it
(no ROS).

Per sample and joint the observer residual r_j is compared with what contact-free motion gives in
that state: z_j = (r_j - b_j) / sigma_j(x), with

* b_j, the **rest baseline**: once the whole arm has been still (max |qd| < ``rest_speed``) for
  ``settle_s``, the residual's offset there (stiction holds whatever the controller last needed; a
  static pose of the UR10e sits at up to 17 N m with 0.4 N m of noise) is taken as the zero and
  tracked slowly (time constant ``baseline_s``), frozen while any |z_j| > ``freeze_z`` (a push is not
  absorbed), re-taken when the freeze lasts longer than ``hold_s``, or once max |z| has stayed
  below ``back_ratio`` of its peak for ``back_s`` (the push is over; the offset it left, stiction
  after the arm sprang back, a hand still resting on the arm, is the new zero: taken from the last
  50 ms, then followed with ``baseline_s`` until the deviation is calm again or rises above
  ``back_ratio`` of the peak, a new push). 0 while the arm moves or settles.
* sigma_j(x) = sum_k c_jk f_jk(x), non-negative coefficients fitted to |r_j - b_j| on contact-free
  training data (:func:`fit_spread`), features (all causal):
  ``settled`` (1 at settled rest), ``active`` (1 otherwise), |qd_j|, |qdd_j|, mean_k |qdd_k| (the
  other joints' coupling), ``reversal`` exp(-(qd_j / reversal_speed)^2) while the arm moves (friction
  switching), ``transition`` exp(-t / transition_s) after the arm starts or stops (a program start
  or stop: the controller settles, the last samples of a log), and ``glitch`` |H (a_raw - qdd)|_j,
  the inertial torque of the unfiltered velocity steps before and (one-sample latency) after the
  sample (a single-sample velocity glitch of the log, an abrupt program stop: r = K (H qd - ...)
  follows them at once, and the logged current steps with them); ``after_stop``
  exp(-t / after_stop_s) at rest after a stop (the controller re-settles its holding torque for
  seconds).
* the one user number, a target false-alarm rate per hour, sets the z threshold through the tail of
  the training data's statistic (peaks over threshold, exponential tail on 1-s block maxima:
  :meth:`SpreadModel.z_threshold`); per-joint thresholds z* sigma_j(x) follow sample by sample.

``held`` 1 - exp(-t / held_s) while the arm moves and joint j has been still for t (its controller
holds it against stiction: the current ramps and slips, 2 x the spread of a moving joint on the
training runs' few such samples); the ``reversal`` feature is multiplied by 1 - held
(``reversal_held``): a held joint is not passing a reversal.

Three statistics: ``joint`` (max_j |z_j|), ``chi2`` (sum_j z_j^2, a joint-space test) and
``force`` (default): z low-passed over ``smooth_s`` (and, while the arm is not at settled rest,
high-passed over ``highpass_s``: the slow part of the moving model error) and projected onto the
directions a force at tool0 can make (the column space of diag(1 / sigma) J_v^T), ||P z||^2, a
chi-square test on the force (:func:`force_statistic`). A push is a smooth transient of 0.3-0.8
s, the largest contact-free excursions are single samples, and the projection ignores the 3
residual directions no tool0 force makes; bench/bench_contact_real.py measures all three.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

FEATURES = ("settled", "active", "speed", "acceleration", "coupling", "reversal", "transition",
            "after_stop", "glitch", "held")
STATISTICS = ("joint", "chi2", "force")
SECONDS_PER_HOUR = 3600.0


@dataclass(frozen=True)
class StateSettings:
    """How the causal state signals are formed (stored with the fitted spread)."""

    rest_speed: float = 0.01  # [rad/s] max |qd| below it: the arm is still
    settle_s: float = 0.5  # still this long: settled rest (baseline taken)
    transition_s: float = 0.4  # decay of the start / stop feature [s]
    after_stop_s: float = 3.0  # decay of the slow after-stop feature (the controller re-settles) [s]
    reversal_speed: float = 0.05  # [rad/s] width of the reversal feature
    baseline_s: float = 0.3  # time constant of the rest baseline [s]
    freeze_z: float = 5.0  # baseline frozen while any |z| exceeds it
    hold_s: float = 3.0  # a freeze longer than this re-takes the baseline
    back_ratio: float = 1 / 3  # frozen, max |z| below this share of its peak (the push ended) ...
    back_s: float = 0.3  # ... for this long: the offset left is the new zero (then followed)
    smooth_s: float = 0.05  # time constant of the low-pass on z of the force statistic [s]
    # high-pass on that low-passed z while the arm is not at settled rest: the slow part of the
    # moving model error (correlated over seconds) goes, a push of 0.3-0.8 s stays; 0: off [s]
    highpass_s: float = 3.0
    # ... whose slow part is frozen while some |z_j| of it exceeds freeze_z (at most hold_s): a
    # strong push is not absorbed (its end would read as a deviation of the opposite sign)
    highpass_freeze: bool = True
    # a joint held still (|qd_j| < rest_speed) while the arm moves: feature 1 - exp(-t / held_s)
    # (the controller holds it against stiction, its current ramps and slips); 0: off [s]
    held_s: float = 0.3
    # the arm still but not yet settled, and the last moving sample before a stop (known with
    # latency_samples 1), belong to the transient regime (a start or stop, not motion)
    transient_unsettled: bool = True
    # the reversal feature is 0 where the held feature is 1: a joint held still while others move
    # is not passing a reversal (before, it read as one throughout: the reversal's wide spread
    # on every held joint of a joint-wise motion)
    reversal_held: bool = True


@dataclass
class SpreadModel:
    """Fitted spread: coefficients (6, len(FEATURES)) [N m per feature unit] and the tail of the
    test statistics on the training data."""

    coef: np.ndarray
    settings: StateSettings = field(default_factory=StateSettings)
    tail: dict[str, dict[str, float]] = field(default_factory=dict)  # per statistic: u, beta, rate_u
    floor: np.ndarray | None = None  # (6,) smallest sigma [N m]
    source: str = ""

    def sigma(self, features: np.ndarray) -> np.ndarray:
        """sigma (N, 6) [N m] for features (N, 6, K)."""
        s = np.einsum("njk,jk->nj", features, self.coef)
        return np.maximum(s, self.floor if self.floor is not None else 1e-3)

    def z_threshold(self, false_alarms_per_hour: float, statistic: str = "joint",
                    regime: str = "moving") -> float:
        """Threshold on the statistic for a target false-alarm rate [1/h] (exponential tail above
        the level u crossed ``rate_u`` times per hour in training, scale beta) in one of
        :data:`REGIMES` (:func:`regime`); each regime gets a third of the rate."""
        key = f"{statistic}_{regime}"
        if key not in self.tail:
            raise ValueError(f"the residual spread has no tail for statistic {key!r} (calibrated "
                             f"by an older version): re-run `delan calibrate`")
        t = self.tail[key]
        false_alarms_per_hour = false_alarms_per_hour / len(REGIMES)
        rate = max(float(false_alarms_per_hour), 1e-9)
        return float(t["u"] + t["beta"] * max(0.0, math.log(t["rate_u"] / rate)))

    def to_dict(self) -> dict[str, Any]:
        tail = {k: {a: float(b) for a, b in v.items()} for k, v in self.tail.items()}
        return {"features": list(FEATURES), "coef": self.coef.tolist(),
                "settings": asdict(self.settings), "tail": tail,
                "floor": None if self.floor is None else self.floor.tolist(), "source": self.source}

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> SpreadModel:
        names = list(raw.get("features", []))
        if names not in (list(FEATURES), list(_FEATURES_BEFORE_HELD)):
            raise ValueError(f"residual spread has features {raw.get('features')}, this code "
                             f"expects {list(FEATURES)}: re-run `delan calibrate`")
        coef = np.asarray(raw["coef"], dtype=float)
        if coef.shape != (6, len(names)) or not np.all(np.isfinite(coef)) or np.any(coef < 0):
            raise ValueError("residual spread: coef must be (6, K) finite and >= 0")
        if len(names) < len(FEATURES):  # calibrated before "held": its coefficient is 0
            coef = np.concatenate([coef, np.zeros((6, len(FEATURES) - len(names)))], axis=1)
        floor = raw.get("floor")
        settings = dict(raw.get("settings", {}))
        # calibrated before these existed: its tails are without them
        for key, off in (("highpass_s", 0.0), ("highpass_freeze", False), ("held_s", 0.0),
                         ("transient_unsettled", False), ("reversal_held", False)):
            settings.setdefault(key, off)
        return cls(coef, StateSettings(**settings),
                   {k: {a: float(b) for a, b in v.items()} for k, v in raw.get("tail", {}).items()},
                   None if floor is None else np.asarray(floor, dtype=float), raw.get("source", ""))


_FEATURES_BEFORE_HELD = FEATURES[:-1]


def _stops(qd: np.ndarray, a_next: np.ndarray, dt: float, rest_speed: float) -> bool:
    """One sample: the next one (qd + a_next dt) is still."""
    return max(abs(v + a * dt) for v, a in zip(qd.tolist(), a_next.tolist())) < rest_speed


class ContactState:
    """Causal state for the contact test: features, rest baseline; one call per sample.

    ``keep_features``: :meth:`update` also returns the feature matrix (6, K) (calibration); else
    sigma is computed from the same signals without building it (the per-sample path) and the
    third return value is None. ``regime`` holds the last sample's regime (:data:`REGIMES` index).
    """

    def __init__(self, spread: SpreadModel | None, settings: StateSettings | None = None,
                 keep_features: bool = False) -> None:
        self.spread = spread
        self.settings = settings or (spread.settings if spread is not None else StateSettings())
        self.keep_features = keep_features or spread is None
        if spread is not None:
            c = spread.coef.T.copy()  # (K, 6): one row per feature
            self._c = c
            self._floor = spread.floor if spread.floor is not None else np.full(6, 1e-3)
        self.reset()

    def reset(self) -> None:
        """A new stream: the next sample counts as a start."""
        self._still_s = 0.0
        self._since_change = 0.0
        self._since_stop = math.inf  # a stream start is no program stop
        self._moving: bool | None = None
        self._prev_qd: np.ndarray | None = None
        self._clock = 0.0  # stream time [s] and, per joint, that of its last moving sample
        self._last_moved = np.zeros(6)
        self.baseline = np.zeros(6)
        self._fast = np.zeros(6)
        self._settled = False
        self._frozen_s = 0.0
        self._peak_z = 0.0  # largest max |z| of the current freeze
        self._back_s = 0.0  # time max |z| has stayed below back_ratio x that peak
        self._calm_s = 0.0  # time since the last freeze
        self._over = False  # the push is over: the baseline follows what it left
        self.regime = 2

    def _signals(self, qd: np.ndarray, dt: np.ndarray, a_next: np.ndarray | None = None
                 ) -> tuple[np.ndarray, ...]:
        """Per row of a batch: moving, settled (bool), the start / stop feature, the after-stop
        feature and the regime; a scalar recursion over the rows (the rest is vectorised).
        ``a_next`` (forward velocity steps / dt): a sample whose next one is still is a stop."""
        st = self.settings
        moving = (np.abs(qd).max(axis=1) >= st.rest_speed).tolist()
        n = len(moving)
        settled, since_change, since_stop = np.empty(n, dtype=bool), np.empty(n), np.empty(n)
        regimes = [1] * n
        unsettled = st.transient_unsettled
        looks_ahead = unsettled and a_next is not None
        stops = None  # per row: the next sample is still (batch: vectorised; one row: below)
        if looks_ahead and n > 1:
            ahead = qd + a_next * np.asarray(dt, dtype=float)[:, None]
            stops = (np.abs(ahead).max(axis=1) < st.rest_speed).tolist()
        for k, (mv, step) in enumerate(zip(moving, np.asarray(dt, dtype=float).tolist())):
            if self._moving is None or mv != self._moving:
                self._since_change = 0.0
            else:
                self._since_change += step
            if self._moving and not mv:
                self._since_stop = 0.0
            else:
                self._since_stop += step
            self._moving = mv
            self._still_s = 0.0 if mv else self._still_s + step
            settled[k] = rest = self._still_s >= st.settle_s
            since_change[k], since_stop[k] = self._since_change, self._since_stop
            # transient: within transition_s of a start or stop (the transition feature above
            # exp(-1)); with transient_unsettled also still but not settled, or the last moving
            # sample of a stop
            if self._since_change < st.transition_s:
                regimes[k] = 2
            elif rest:
                regimes[k] = 0
            elif unsettled and (not mv or (looks_ahead and a_next is not None and (
                    stops[k] if stops is not None else _stops(qd[k], a_next[k], step,
                                                              st.rest_speed)))):
                regimes[k] = 2
        mv = np.array(moving, dtype=bool)
        transition = np.exp(-since_change / st.transition_s)
        after = np.where(mv, 0.0, np.exp(-since_stop / st.after_stop_s))
        if n:
            self.regime = regimes[-1]
        return mv, settled, transition, after, np.array(regimes)

    def update(self, r: np.ndarray, qd: np.ndarray, qdd: np.ndarray, H: np.ndarray, dt: float,
               a_next: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """One sample (6,): :meth:`update_batch` of one row."""
        dev, sigma, f, _ = self.update_batch(r[None], qd[None], qdd[None], H[None],
                                             np.array([dt]), None if a_next is None else a_next[None])
        return dev[0], sigma[0], None if f is None else f[0]

    def update_batch(self, r: np.ndarray, qd: np.ndarray, qdd: np.ndarray, H: np.ndarray,
                     dt: np.ndarray, a_next: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
        """Deviations r - b (N, 6), sigma (N, 6) (ones without a spread model), the features
        (N, 6, K) (None unless ``keep_features``) and the regimes (N,) of consecutive samples;
        ``a_next``: the forward velocity step / dt of each when the next sample is known
        (``latency_samples: 1``: an abrupt stop shows one sample early in the currents). The
        features and sigma are vectorised; the rest baseline runs row by row where settled."""
        st = self.settings
        n = r.shape[0]
        dt = np.asarray(dt, dtype=float)
        prev = np.empty_like(qd)
        prev[1:] = qd[:-1]
        keep = dt > 0
        if self._prev_qd is None:
            prev[:1], keep[:1] = qd[:1], False
        else:
            prev[:1] = self._prev_qd
        a_raw = np.where(keep[:, None], (qd - prev) / np.where(keep, dt, 1.0)[:, None], qdd)
        if n:
            self._prev_qd = qd[-1].copy()
        inertial = np.abs((H @ (a_raw - qdd)[:, :, None])[:, :, 0])
        if a_next is not None:
            inertial += np.abs((H @ (a_next - qdd)[:, :, None])[:, :, 0])
        moving, settled, transition, after, regimes = self._signals(qd, dt, a_next)
        aqd, aqdd = np.abs(qd), np.abs(qdd)
        held = self._held(aqd, dt, moving)
        coupling = np.add.reduce(aqdd, axis=1) / aqdd.shape[1]  # mean |qdd| (cheaper than .mean)
        reversal = np.where(moving[:, None], np.exp(-(qd / st.reversal_speed) ** 2), 0.0)
        if st.reversal_held and held is not None:
            reversal *= 1.0 - held
        f = None
        if self.keep_features:
            f = np.empty((n, 6, len(FEATURES)))
            f[:, :, 0], f[:, :, 1] = settled[:, None], ~settled[:, None]
            f[:, :, 2], f[:, :, 3], f[:, :, 4] = aqd, aqdd, coupling[:, None]
            f[:, :, 5], f[:, :, 6] = reversal, transition[:, None]
            f[:, :, 7], f[:, :, 8] = after[:, None], inertial
            f[:, :, 9] = 0.0 if held is None else held
        if self.spread is None:
            sigma = np.ones((n, 6))
        else:
            c = self._c
            sigma = np.where(settled[:, None], c[0], c[1]) + c[2] * aqd + c[3] * aqdd \
                + c[4] * coupling[:, None] + c[5] * reversal + c[6] * transition[:, None] \
                + c[7] * after[:, None] + c[8] * inertial
            if held is not None:
                sigma += c[9] * held
            np.maximum(sigma, self._floor, out=sigma)
        dev = r.copy()
        self._baseline_rows(r, sigma, dt, settled, dev)
        return dev, sigma, f, regimes

    def _held(self, aqd: np.ndarray, dt: np.ndarray, moving: np.ndarray) -> np.ndarray | None:
        """The ``held`` feature (N, 6) from |qd| (N, 6): 1 - exp(-t_j / held_s) while the arm
        moves, t_j the time joint j has been still (|qd_j| < rest_speed); 0 at rest; None where
        it is 0 throughout (``held_s`` 0, or one sample with the arm still or every joint moving)."""
        st = self.settings
        if st.held_s <= 0:
            return None
        if aqd.shape[0] == 1:  # the per-sample path
            self._clock += max(float(dt[0]), 0.0)
            if not moving[0]:  # no joint moves: nothing to track
                return None
            joint_moves = aqd[0] >= st.rest_speed
            self._last_moved[joint_moves] = self._clock
            if joint_moves.all():
                return None
            return (1.0 - np.exp((self._last_moved - self._clock) / st.held_s))[None]
        joint_moves = aqd >= st.rest_speed
        clock = self._clock + np.cumsum(np.maximum(dt, 0.0))
        last = np.maximum.accumulate(np.where(joint_moves, clock[:, None], -np.inf), axis=0)
        np.maximum(last, self._last_moved, out=last)
        if clock.size:
            self._clock, self._last_moved = float(clock[-1]), last[-1].copy()
        held = 1.0 - np.exp((last - clock[:, None]) / st.held_s)  # 0 where the joint moves
        return np.where(moving[:, None], held, 0.0)

    def _baseline_rows(self, r: np.ndarray, sigma: np.ndarray, dt: np.ndarray,
                       settled: np.ndarray, dev: np.ndarray) -> None:
        """The rest baseline, row by row: dev -= baseline where settled (in place)."""
        st = self.settings
        check = self.spread is not None
        for k, (ok, step) in enumerate(zip(settled.tolist(), dt.tolist())):
            self._fast += min(1.0, step / 0.05) * (r[k] - self._fast)  # the last ~50 ms
            if not ok:
                self._settled = False
                continue
            if not self._settled:  # just settled: the offset of the last ~50 ms is the zero
                self._settled, self.baseline[:], self._frozen_s = True, self._fast, 0.0
            d = r[k] - self.baseline
            dev[k] = d
            zmax = float(np.max(np.abs(d) / sigma[k])) if check else 0.0
            if zmax > st.freeze_z:
                self._frozen_s += step
                self._calm_s = 0.0
                self._peak_z = max(self._peak_z, zmax)
                # the push has ended: max |z| stays below back_ratio x its peak (a dip of a few
                # samples, a sigma spike, does not count)
                self._back_s = self._back_s + step if zmax < st.back_ratio * self._peak_z else 0.0
                # a new offset (stiction after a push, the arm sprung back): re-take it
                if self._frozen_s > st.hold_s:
                    self.baseline[:], self._frozen_s = self._fast, 0.0
                    self._peak_z, self._back_s, self._over = 0.0, 0.0, False
                elif self._back_s >= st.back_s:  # what the push left is the new zero, tracked
                    if self._over:
                        self.baseline += min(1.0, step / st.baseline_s) * d
                    else:
                        self.baseline[:], self._over = self._fast, True
                elif self._back_s == 0.0:
                    self._over = False
            else:
                self._frozen_s = 0.0
                self._calm_s += step
                self._back_s += step if self._peak_z else 0.0
                if self._calm_s > st.back_s:  # a dip below freeze_z keeps the push's peak
                    self._peak_z, self._back_s, self._over = 0.0, 0.0, False
                self.baseline += min(1.0, step / st.baseline_s) * d
        if settled.size and not settled[-1]:
            self.baseline[:] = 0.0


_EYE3 = np.eye(3)


def statistic(dev: np.ndarray, sigma: np.ndarray, kind: str) -> np.ndarray:
    """Test statistic ``joint`` or ``chi2`` per sample (N,) from deviations and sigmas (N, 6)
    (``force``: :func:`force_statistic`)."""
    z = dev / sigma
    return np.max(np.abs(z), axis=-1) if kind == "joint" else np.sum(z * z, axis=-1)


def force_statistic(z: np.ndarray, jv_t: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """||P z||^2 per sample (N,): the whitened (low-passed) deviations z (N, 6) projected onto the
    torques a tool0 force can make, the columns of A = diag(1 / sigma) J_v^T (J_v^T (N, 6, 3): the
    tool0 linear rows of the Jacobian, transposed; sigma (N, 6)): w^T (A^T A)^-1 w with w = A^T z,
    chi-square with 3 degrees of freedom for white unit z. A ridge of 1e-9 trace(A^T A) keeps it
    finite where J_v^T loses rank (w has no part along a lost direction)."""
    A = jv_t / sigma[..., :, None]
    At = np.swapaxes(A, -1, -2)
    G = At @ A
    G += (1e-9 * G.trace(axis1=-2, axis2=-1) + 1e-300)[..., None, None] * _EYE3
    w = At @ z[..., :, None]
    return (np.swapaxes(w, -1, -2) @ np.linalg.solve(G, w))[..., 0, 0]


def fit_spread(features: np.ndarray, dev: np.ndarray, settings: StateSettings | None = None,
               source: str = "") -> SpreadModel:
    """Non-negative least squares of |dev_j| (N, 6) on features (N, 6, K) per joint; sigma =
    sqrt(pi / 2) x that (a Gaussian's std from its mean absolute value)."""
    from scipy.optimize import nnls

    coef = np.zeros((6, len(FEATURES)))
    for j in range(6):
        X, y = features[:, j], np.abs(dev[:, j])
        scale = np.maximum(np.abs(X).max(0), 1e-12)
        c, _ = nnls(X / scale, y, maxiter=100 * X.shape[1])
        coef[j] = c / scale * math.sqrt(math.pi / 2)
    model = SpreadModel(coef, settings or StateSettings(), source=source)
    # floor: the white noise at settled rest (sample-to-sample differences / sqrt 2)
    rest = dev[features[:, 0, 0] > 0.5]
    noise = (np.std(np.diff(rest, axis=0), axis=0) / math.sqrt(2) if rest.shape[0] > 10
             else np.full(6, 1e-3))
    model.floor = np.maximum(noise, 1e-3)
    return model


# Regimes, each with its own tail (ContactState: the regime of every sample): 0 settled rest, 2
# within ``transition_s`` of a start or stop of the arm (with ``transient_unsettled`` also the arm
# still but not settled, and the last moving sample before a stop), 1 the other (moving) samples.
REGIMES = ("rest", "moving", "transient")


def fit_tail(stats: Iterable[tuple[np.ndarray, np.ndarray]], block_s: float = 1.0,
             quantile: float = 0.9) -> dict[str, float]:
    """Exponential tail of the 1-s block maxima of a statistic: pairs (times [s], values) per run
    (0 where the sample belongs to another regime). u = the ``quantile`` of the block maxima,
    beta = their mean excess over u, rate_u = blocks above u per hour of all the data."""
    maxima: list[float] = []
    hours = 0.0
    for t, v in stats:
        if t.size == 0:
            continue
        hours += (t[-1] - t[0] + np.median(np.diff(t)) if t.size > 1 else 0.0) / SECONDS_PER_HOUR
        block = np.floor((t - t[0]) / block_s).astype(int)
        maxima += [float(v[block == b].max()) for b in np.unique(block)]
    m = np.asarray(maxima)
    m = m[m > 0] if np.any(m > 0) else np.ones(1)  # blocks of this regime only
    u = float(np.quantile(m, quantile))
    excess = m[m > u] - u
    beta = float(excess.mean()) if excess.size else 1.0
    return {"u": u, "beta": beta, "rate_u": float(max(excess.size, 1) / max(hours, 1e-9)),
            "blocks": float(m.size), "hours": float(hours), "max": float(m.max())}
