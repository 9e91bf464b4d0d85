"""``coulomb_friction``: tau += c * tanh(qd / 0.01) (c [N m] per joint)."""

from __future__ import annotations

import numpy as np

from delan_ros.sim.catalogue.base import SIGN_SMOOTHING, Effect, ParamSpec, TermInputs, smooth_sign
from delan_ros.sim.catalogue.base import EffectParams
from delan_ros.sim.catalogue.friction import negative_levels


def coulomb_friction(qd: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Symmetric Coulomb friction torque c * tanh(qd / 0.01) [N m]; c (6,) [N m]."""
    return c * smooth_sign(qd)


class CoulombFriction(Effect):
    name = "coulomb_friction"
    every_joint = True
    nonnegative = True
    params = (ParamSpec("c", "joint", "N m"),)
    friction = True
    lookalikes = ("viscous_friction", "stribeck", "asymmetric_coulomb", "current_offset")

    def torque(self, x: TermInputs, p: EffectParams) -> np.ndarray:
        return coulomb_friction(x.qd, p["c"])

    def slope(self, p: EffectParams) -> np.ndarray:
        return np.max([np.abs(p[k]) for k in ("c",)], axis=0) / SIGN_SMOOTHING

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        return coulomb_friction(ctx.data.qd, np.ones(ctx.data.qd.shape[1]))[:, :, None]

    def plausible(self, p, joints, robot) -> list[str]:
        return negative_levels(self.name, p, ("c",), joints)
