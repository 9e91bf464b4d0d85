"""``rotor_inertia``: tau += I_a * qdd (reflected motor inertia [kg m^2] per joint)."""

from __future__ import annotations

import numpy as np

from delan_ros.sim.catalogue.base import Effect, ParamSpec, TermInputs
from delan_ros.sim.catalogue.base import EffectParams


def rotor_inertia(qdd: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Reflected rotor inertia torque I_a * qdd [N m]; inertia (6,) [kg m^2]."""
    return np.asarray(qdd, dtype=float) * inertia


class RotorInertia(Effect):
    name = "rotor_inertia"
    every_joint = True
    nonnegative = True
    params = (ParamSpec("inertia", "joint", "kg m^2"),)
    lookalikes = ("drive_gain_error", "payload", "time_delay")

    def torque(self, x: TermInputs, p: EffectParams) -> np.ndarray:
        return rotor_inertia(x.qdd, p["inertia"])

    def armature(self, p: EffectParams) -> np.ndarray:
        return np.asarray(p["inertia"], dtype=float)

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        return rotor_inertia(ctx.data.qdd, np.ones(ctx.data.qdd.shape[1]))[:, :, None]

    def plausible(self, p, joints, robot) -> list[str]:
        bad = [j for j in joints if p["inertia"][j] < 0]
        return [f"rotor_inertia < 0 on joints {bad}: an inertia cannot be negative"] if bad else []
