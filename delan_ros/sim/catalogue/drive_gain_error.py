"""``drive_gain_error``: the true drive gain differs from the nominal one (current = tau / gain)."""

from __future__ import annotations

import numpy as np

from delan_ros.sim.catalogue.base import Effect, ParamSpec
from delan_ros.sim.catalogue.base import EffectParams

GAIN_TOLERANCE = 0.3  # plausible: within +-30 % of the nominal gain
MIN_CURRENT = 1.0  # [noise std] RMS of the base model current a joint gain is fitted on


def drive_current(tau_motor: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """Motor current [A] = tau_motor / gain (the true drive gain, N m/A per joint)."""
    return np.asarray(tau_motor, dtype=float) / gain


class DriveGainError(Effect):
    name = "drive_gain_error"
    acts_on = "gain"
    params = (ParamSpec("gain", "joint", "N m/A"),)
    fit = "gain"
    lookalikes = ("payload", "gravity_tilt", "rotor_inertia")

    def check(self, p: EffectParams) -> None:
        if np.any(p["gain"] <= 0):
            raise ValueError(f"effect 'drive_gain_error': gains must be > 0, got {p['gain']}")

    def gain(self, p: EffectParams) -> np.ndarray:
        return p["gain"]

    def identifiable(self, ctx, noise) -> np.ndarray:
        """A gain change shows only as a share of the rigid-body current: joints whose base
        current is below MIN_CURRENT noise std (a 30 % change of it could not be seen; a wrist
        moved by friction alone) are left out, where friction levels would absorb any gain."""
        return np.sqrt(np.mean(ctx.i0 ** 2, axis=0)) > MIN_CURRENT * noise

    def report(self, ctx, fit, mask):
        return {"gain": ctx.g0 / fit.kappa}

    def merge(self, base, delta):
        return dict(delta)  # the reported gains are the true ones

    def plausible(self, p, joints, robot) -> list[str]:
        nominal = np.asarray(robot.drive_gain, dtype=float)
        ratio = np.asarray(p["gain"]) / nominal
        bad = [j for j in joints if abs(ratio[j] - 1.0) > GAIN_TOLERANCE]
        if not bad:
            return []
        return [f"drive_gain_error: gain {', '.join(f'{ratio[j]:.2f}x' for j in bad)} of nominal on "
                f"joints {bad} (plausible: within +-{GAIN_TOLERANCE:.0%})"]
