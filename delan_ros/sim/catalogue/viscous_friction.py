"""``viscous_friction``: tau += b * qd (b [N m s/rad] per joint)."""

from __future__ import annotations

import numpy as np

from delan_ros.sim.catalogue.base import Effect, Pair, ParamSpec, TermInputs
from delan_ros.sim.catalogue.base import EffectParams
from delan_ros.sim.catalogue.friction import negative_levels


def viscous_friction(qd: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Viscous friction torque b * qd [N m]; qd (N, 6) [rad/s], b (6,) [N m s/rad]."""
    return np.asarray(qd, dtype=float) * b


class ViscousFriction(Effect):
    name = "viscous_friction"
    every_joint = True
    nonnegative = True
    params = (ParamSpec("b", "joint", "N m s/rad"),)
    friction = True
    lookalikes = ("coulomb_friction", "stribeck", "asymmetric_coulomb")
    # Coulomb + viscous, the usual joint friction, is tried together (each alone fits it poorly)
    pair = Pair("coulomb_friction", ("stribeck", "viscous_friction", "coulomb_friction",
                                     "asymmetric_coulomb"))

    def torque(self, x: TermInputs, p: EffectParams) -> np.ndarray:
        return viscous_friction(x.qd, p["b"])

    def slope(self, p: EffectParams) -> np.ndarray:
        return np.abs(p["b"])

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        return viscous_friction(ctx.data.qd, np.ones(ctx.data.qd.shape[1]))[:, :, None]

    def plausible(self, p, joints, robot) -> list[str]:
        return negative_levels(self.name, p, ("b",), joints)
