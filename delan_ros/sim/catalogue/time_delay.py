"""``time_delay``: currents lag the joint states, i(t) = i_true(t - d), linear in the stamps."""

from __future__ import annotations

import numpy as np

from delan_ros.sim.catalogue.base import Effect, ParamSpec
from delan_ros.sim.catalogue.base import EffectParams

MAX_DELAY = 0.1  # [s] plausible (and searched) delay


def stamps_seconds(stamps: np.ndarray) -> np.ndarray:
    """Stamps [ns] -> seconds since the first stamp (exact integer difference first)."""
    stamps = np.asarray(stamps)
    if stamps.ndim != 1 or stamps.size == 0:
        raise ValueError("stamps must be a non-empty 1-D array of nanoseconds")
    rel = (stamps - stamps[0]).astype(np.float64) * 1e-9
    if stamps.size > 1 and np.any(np.diff(rel) <= 0):
        raise ValueError("stamps must be strictly increasing")
    return rel


def time_delay(current: np.ndarray, stamps: np.ndarray, delay_s: float) -> np.ndarray:
    """Currents lagging the joint states: i(t) = i_true(t - delay_s), linear in the stamps.

    Args:
        current: (N, 6) undelayed currents [A].
        stamps: (N,) stamps [ns] (int64), strictly increasing.
        delay_s: delay [s] >= 0. Before the first stamp the first value is held.
    """
    t = stamps_seconds(stamps)
    current = np.asarray(current, dtype=float)
    shifted = t - delay_s
    return np.stack([np.interp(shifted, t, current[:, j]) for j in range(current.shape[1])], axis=1)


class TimeDelay(Effect):
    name = "time_delay"
    acts_on = "timing"
    params = (ParamSpec("delay_s", "scalar", "s"),)
    per_joint = False
    fit = "delay"
    lookalikes = ("rotor_inertia", "viscous_friction")
    tell_apart = {"rotor_inertia": "record faster accelerations"}
    no_plant = "time_delay only delays measured currents; it has no closed-loop plant effect"

    def check(self, p: EffectParams) -> None:
        if not p["delay_s"] >= 0:
            raise ValueError(f"effect 'time_delay': delay_s must be >= 0, got {p['delay_s']}")

    def delay(self, current, stamps, p):
        return time_delay(current, stamps, p["delay_s"])

    def counterpart(self, fit):
        # Interpolating the columns between samples averages their noise (noisy velocities through
        # a Coulomb tanh at standstill), and the friction edges at starts and stops favour a shift
        # of either sign: a delay only counts when it beats the advance of the same size.
        return fit.replaced(delay=-fit.delay) if fit.delay > 0 else None

    def lag(self, p) -> float:
        return float(p["delay_s"])

    def report(self, ctx, fit, mask):
        return {"delay_s": float(fit.delay)}

    def plausible(self, p, joints, robot) -> list[str]:
        if not 0.0 <= p["delay_s"] < MAX_DELAY:
            return [f"time_delay {p['delay_s'] * 1e3:.0f} ms (plausible: 0 to {MAX_DELAY * 1e3:.0f} ms)"]
        return []
