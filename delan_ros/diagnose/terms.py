"""Candidate effects as model terms: the regressor columns of each catalogue component.

Every column is the current [A] one unit of a parameter adds, from the component's
:meth:`~delan_ros.sim.catalogue.base.Effect.columns` (its own forward terms at unit parameters, so
the fit and the simulator share one definition) divided by the base drive gain for torque-side
effects. Payload uses the inertial-parameter regressor of the flange body, gravity tilt the
derivative of the tilted-gravity torque about the base x and y axes (see their modules).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from delan_ros.diagnose.data import DiagnoseData
from delan_ros.robot.model import RobotModel
from delan_ros.sim import effects as fx
from delan_ros.sim.catalogue import Catalogue, Effect
from delan_ros.sim.catalogue.time_delay import stamps_seconds
from delan_ros.sim.effects import Effects, EffectsLike, as_effects


def _key(value: Any) -> Any:
    """Cache key of a searched parameter (None, a float or per-joint values)."""
    if value is None:
        return None
    return tuple(np.round(np.atleast_1d(np.asarray(value, dtype=float)), 12).tolist())


class Shifter:
    """Linear interpolation of signals at t - d on each trajectory's stamps (hold before the start).

    Same rule as :func:`delan_ros.sim.effects.time_delay`, vectorised over many columns.
    """

    def __init__(self, data: DiagnoseData) -> None:
        self.segments = data.segments()
        self.times = [stamps_seconds(data.stamps[idx]) for idx in self.segments]
        self.n = len(data)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def weights(self, delay: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lo, hi, w) so that x(t - delay) = x[lo] (1 - w) + x[hi] w for every sample."""
        key = round(float(delay), 12)
        if key in self._cache:
            return self._cache[key]
        lo = np.arange(self.n)
        hi = lo.copy()
        w = np.zeros(self.n)
        if delay != 0.0:
            for idx, t in zip(self.segments, self.times):
                ts = t - delay
                k = np.clip(np.searchsorted(t, ts, side="right") - 1, 0, t.size - 2)
                frac = np.clip((ts - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0)
                lo[idx], hi[idx], w[idx] = idx[0] + k, idx[0] + k + 1, frac
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[key] = (lo, hi, w)
        return lo, hi, w

    def apply(self, x: np.ndarray, delay: float, rows: np.ndarray | None = None) -> np.ndarray:
        """x (N, ...) delayed by ``delay`` [s]; only the given rows (indices) when ``rows`` is set."""
        lo, hi, w = self.weights(delay)
        if rows is not None:
            lo, hi, w = lo[rows], hi[rows], w[rows]
        if delay == 0.0:
            return x[lo] if rows is not None else x
        shape = (-1,) + (1,) * (x.ndim - 1)
        return x[lo] * (1.0 - w).reshape(shape) + x[hi] * w.reshape(shape)


class Context:
    """Everything fitted terms need, computed once for one data set and one base model.

    Args:
        robot: nominal robot model (left unchanged).
        data: measured samples.
        base: effects already in the model (an ``--extends`` overlay); None = nominal.
        catalogue: the effects the diagnosis knows (default: that of ``base``, else the built-in one).
    """

    def __init__(self, robot: RobotModel, data: DiagnoseData, base: EffectsLike | None = None,
                 catalogue: Catalogue | None = None) -> None:
        self.robot, self.data = robot, data
        self.base: Effects = as_effects(base, catalogue, dof=robot.dof)
        self.catalogue: Catalogue = self.base.catalogue
        self.shifter = Shifter(data)
        gains = [comp.gain(p) for comp, p in self.base.in_stage("gain")]
        self.g0 = np.asarray(gains[-1] if gains else robot.drive_gain, dtype=float)
        self.d0 = float(sum(comp.lag(p) for comp, p in self.base.in_stage("timing")))
        self.o0 = sum((comp.current(p, 1)[0] for comp, p in self.base.in_stage("current")),
                      np.zeros(robot.dof))
        torque_side = self.base.where(lambda c: c.acts_on not in ("current", "timing"))
        for name in torque_side:
            if self.component(name).wrench_term and data.wrench is None:
                raise ValueError(f"the base model uses {name} but the data has no wrench")
        self.i0 = fx.apply_effects(robot, data.q, data.qd, data.qdd, torque_side, wrench=data.wrench)
        self.tau_rb0 = fx.rigid_body_torque(robot, data.q, data.qd, data.qdd, self.base)
        self.weight = 1.0 / np.maximum(np.std(data.current, axis=0), 1e-9)
        self._cache: dict[Any, np.ndarray] = {}
        self._base_model: RobotModel | None = None

    def component(self, name: str) -> Effect:
        """The component of effect ``name`` in the diagnosis's catalogue."""
        return self.catalogue.component(name)

    def per_joint(self, name: str) -> bool:
        """Whether the diagnosis selects effect ``name``'s joints one by one (else shared)."""
        return self.catalogue.component(name).per_joint

    # -- columns (current [A] per unit parameter, undelayed, nominal/base gain) ----------------
    def columns(self, name: str, v_s: Any = None) -> np.ndarray:
        """Regressor columns (N, 6, k) of a linear effect; per-joint effects act on their own joint
        (``v_s``: the component's searched parameter, a float or per joint)."""
        if np.ndim(v_s):  # one value per joint: many combinations, so only the latest are kept
            return self.cached(((name, "per joint"), _key(v_s)), lambda: self._build(name, v_s),
                               keep=16)
        key = (name, _key(v_s))
        if key not in self._cache:
            self._cache[key] = self._build(name, v_s)
        return self._cache[key]

    def _build(self, name: str, v_s: Any) -> np.ndarray:
        comp = self.component(name)
        if comp.fit not in ("linear", "given"):
            raise ValueError(f"no linear columns for effect '{name}'")
        cols = comp.columns(self, v_s)
        if comp.acts_on in ("model", "torque"):
            cols = cols / self.g0[None, :, None]
        return cols

    def base_model(self) -> RobotModel:
        """The robot with the base model's model effects (payload, tilt): a new model, cached."""
        if self._base_model is None:
            self._base_model = fx.modified_model(self.robot,
                                                 self.base.where(lambda c: c.acts_on == "model"))
        return self._base_model

    def cached(self, key: tuple, build: Callable[[], np.ndarray], keep: int | None = None
               ) -> np.ndarray:
        """``build()`` cached under ``key`` (at most ``keep`` entries with the same key[0])."""
        if key not in self._cache:
            if keep is not None:
                same = [k for k in self._cache if k[0] == key[0]]
                if len(same) >= keep:
                    for k in same:
                        del self._cache[k]
            self._cache[key] = build()
        return self._cache[key]

    def shifted_columns(self, name: str, v_s: Any, delay: float,
                        rows: np.ndarray) -> np.ndarray:
        """:meth:`columns` delayed by ``delay`` [s] on the given rows (cached: the fit rows repeat)."""
        key = ("shifted", name, _key(v_s),
               round(float(delay), 12), rows.size, int(rows[0]) if rows.size else -1)
        if key not in self._cache:
            stale = [k for k in self._cache if k[0] == "shifted"]
            if len(stale) > 48:
                for k in stale:
                    del self._cache[k]
            self._cache[key] = self.shifter.apply(self.columns(name, v_s), delay, rows)
        return self._cache[key]
