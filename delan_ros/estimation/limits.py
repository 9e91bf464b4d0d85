"""Physical ranges of the estimator's numeric parameters: the one table the config, the node's start
and its runtime ``ros2 param set`` checks read (params/estimator.yaml documents the same names).

A value outside its range is refused with a reason that names the parameter, its value and the range,
e.g. ``gravity must be 3 numbers in [-30, 30] m/s^2, got [0, 0, 1e+308]``. The bounds are generous
(any mounting, any UR payload, any sensible tuning) but keep every product the estimator forms finite.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np


@dataclass(frozen=True)
class Range:
    """Closed range [low, high] (``low_open``: (low, high]) of a scalar or of each of ``size`` values
    (``per_joint``: one value also stands for all 6 joints); ``integer``: whole numbers only."""

    low: float
    high: float
    unit: str = ""
    size: int = 0  # 0: a scalar
    low_open: bool = False
    integer: bool = False
    per_joint: bool = False

    def describe(self) -> str:
        lo = "(" if self.low_open else "["
        what = ("one or 6 numbers " if self.per_joint else
                f"{self.size} numbers " if self.size else "")
        kind = "a whole number " if self.integer else ""
        return f"{what}{kind}in {lo}{self.low:g}, {self.high:g}]" + (f" {self.unit}" if self.unit else "")

    def values(self, value: Any) -> np.ndarray | None:
        """The value as a float array of the right size, or None when it has not that shape."""
        if isinstance(value, (bool, str, bytes)) or value is None:
            return None
        try:
            arr = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            return None
        if any(isinstance(v, (bool, np.bool_, str)) for v in np.asarray(value, dtype=object).reshape(-1)):
            return None
        want = self.size or 1
        if arr.shape == (1,) and self.per_joint:
            arr = np.repeat(arr, 6)
        return arr if arr.shape == (want,) else None

    def error(self, name: str, value: Any) -> str | None:
        """None when ``value`` is in range, else the one-line reason."""
        arr = self.values(value)
        ok = arr is not None and bool(np.all(np.isfinite(arr)))
        if ok and arr is not None:
            low_ok = arr > self.low if self.low_open else arr >= self.low
            ok = bool(np.all(low_ok) and np.all(arr <= self.high))
            if self.integer:
                ok = ok and bool(np.all(arr == np.round(arr)))
        if ok:
            return None
        return f"{name} must be {self.describe()}, got {_show(value)}"


def _show(value: Any) -> str:
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    return repr(value)


_BIG = 1e4  # [N m], [N m s/rad], [N m s^2/rad]: far above any UR joint's torque (UR30: ~ 700 N m)

RANGES: dict[str, Range] = {
    # robot set-up (runtime)
    "gravity": Range(-30.0, 30.0, "m/s^2", size=3),
    "payload_mass": Range(0.0, 60.0, "kg"),  # twice the largest UR payload (UR30: 30 kg)
    "payload_com": Range(-2.0, 2.0, "m", size=3),
    # observer and detection (runtime)
    "observer_gain": Range(0.1, 5000.0, "1/s", size=6, per_joint=True),
    "threshold_static": Range(0.0, _BIG, "N m", size=6, low_open=True, per_joint=True),
    "threshold_velocity": Range(0.0, _BIG, "N m s/rad", size=6, per_joint=True),
    "threshold_acceleration": Range(0.0, _BIG, "N m s^2/rad", size=6, per_joint=True),
    "release_ratio": Range(0.0, 1.0, low_open=True),
    "release_s": Range(0.0, 60.0, "s"),
    "false_alarms_per_hour": Range(0.0, 3600.0, "1/h", low_open=True),  # calibrated thresholds
    # sensorless wrench (start-up; estimation/wrench.py checks the rest)
    "wrench_damping": Range(0.0, 10.0),  # x the largest singular value
    "wrench_moment_test": Range(0.0, 1000.0),  # chi-square(3) level; 0: off
    "wrench_max_std": Range(0.0, _BIG, "N, N m", low_open=True),  # worse directions: unobservable
    "wrench_lever_arm": Range(0.0, 10.0, "m"),  # contact point within about this of tool0; 0: point force
    # filters and matching (start-up)
    "max_gap_s": Range(0.0, 60.0, "s", low_open=True),
    "rate_hz": Range(0.0, 10000.0, "Hz"),  # 0: the measured input rate
    "accel_cutoff_hz": Range(0.0, 5000.0, "Hz", low_open=True),
    "effort_check_samples": Range(0, 10_000_000, "samples", integer=True),
    "sync_tolerance_s": Range(0.0, 1.0, "s"),
    "sync_max_wait_s": Range(0.0, 10.0, "s"),
    "stream_timeout_s": Range(0.0, 60.0, "s"),
    "reset_jump_s": Range(0.0, 3600.0, "s"),
    # node (start-up)
    "tcp_offset": Range(-7.0, 7.0, "m, rad", size=6),  # [x, y, z, rx, ry, rz] in tool0
    "qos_depth": Range(1, 100_000, "messages", integer=True),
    "diagnostics_period_s": Range(0.05, 3600.0, "s"),  # 0 or less would spin a timer flat out
}


def range_errors(params: Mapping[str, Any]) -> list[str]:
    """The reason for every parameter of ``params`` outside its range (names without a range pass)."""
    return [reason for name, value in params.items() if name in RANGES
            for reason in [RANGES[name].error(name, value)] if reason]


def six(value: Any, name: str) -> tuple[float, ...]:
    """One or 6 values in ``name``'s range as a 6-tuple; ValueError (the range's reason) if not."""
    reason = RANGES[name].error(name, value)
    if reason:
        raise ValueError(reason)
    values = RANGES[name].values(value)
    if values is None:
        raise ValueError(f"{name}: no value")
    return tuple(float(x) for x in values)

