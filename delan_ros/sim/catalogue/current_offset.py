"""``current_offset``: i += o (offset [A] per joint)."""

from __future__ import annotations

import numpy as np

from delan_ros.sim.catalogue.base import Effect, ParamSpec
from delan_ros.sim.catalogue.base import EffectParams

MAX_SHARE = 0.15  # plausible: |offset| up to 15 % of the joint's rated current (max torque / gain)


def current_offset(offset: np.ndarray, n: int) -> np.ndarray:
    """Current offset term (n, 6) [A]: i += offset."""
    return np.broadcast_to(offset, (n, len(offset))).copy()


class CurrentOffset(Effect):
    name = "current_offset"
    acts_on = "current"
    params = (ParamSpec("offset", "joint", "A"),)
    lookalikes = ("coulomb_friction", "asymmetric_coulomb", "gravity_tilt")
    tell_apart = {"asymmetric_coulomb": "record a standstill", "coulomb_friction": "record a standstill",
                  "stribeck": "record a standstill"}

    def current(self, p: EffectParams, n: int) -> np.ndarray:
        return current_offset(p["offset"], n)

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        return np.ones((len(ctx.data), np.shape(ctx.data.q)[1], 1))

    def plausible(self, p, joints, robot) -> list[str]:
        rated = np.asarray(robot.params.max_torque, dtype=float) / np.asarray(robot.drive_gain)
        bad = [j for j in joints if abs(p["offset"][j]) > MAX_SHARE * rated[j]]
        if not bad:
            return []
        values = ", ".join(f"{p['offset'][j]:+.2f} A" for j in bad)
        limits = ", ".join(f"{MAX_SHARE * rated[j]:.2f} A" for j in bad)
        return [f"current_offset {values} on joints {bad} (plausible: within {MAX_SHARE:.0%} of "
                f"the rated current, {limits})"]
