"""``asymmetric_coulomb``: Coulomb level t_dir when qd * tau_rb >= 0 (motor drives the load), else
t_rev; tau_rb the *nominal* rigid-body torque (paper Eq. 9 on the joint side)."""

from __future__ import annotations

import numpy as np

from delan_ros.sim.catalogue.base import SIGN_SMOOTHING, Effect, ParamSpec, TermInputs, smooth_sign
from delan_ros.sim.catalogue.base import EffectParams
from delan_ros.sim.catalogue.friction import negative_levels


def asymmetric_coulomb(qd: np.ndarray, tau_rb: np.ndarray, t_dir: np.ndarray,
                       t_rev: np.ndarray) -> np.ndarray:
    """Power-flow dependent Coulomb torque (N, 6) [N m]: T * tanh(qd / 0.01), T = t_dir where
    qd * tau_rb >= 0 else t_rev."""
    level = np.where(np.asarray(qd) * np.asarray(tau_rb) >= 0, t_dir, t_rev)
    return level * smooth_sign(qd)


class AsymmetricCoulomb(Effect):
    name = "asymmetric_coulomb"
    every_joint = True
    nonnegative = True
    params = (ParamSpec("t_dir", "joint", "N m"), ParamSpec("t_rev", "joint", "N m"))
    friction = True
    needs_flow = True
    lookalikes = ("coulomb_friction", "stribeck", "viscous_friction", "current_offset")
    simpler = "coulomb_friction"
    tell_apart = {"coulomb_friction": "record motion with and against gravity"}
    plainer = ("current_offset",)  # on a gravity-loaded joint t_dir = -t_rev is an offset

    def torque(self, x: TermInputs, p: EffectParams) -> np.ndarray:
        return asymmetric_coulomb(x.qd, x.tau_flow, p["t_dir"], p["t_rev"])

    def slope(self, p: EffectParams) -> np.ndarray:
        return np.max([np.abs(p[k]) for k in ("t_dir", "t_rev")], axis=0) / SIGN_SMOOTHING

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        qd, flow = ctx.data.qd, ctx.tau_rb0
        one, zero = np.ones(qd.shape[1]), np.zeros(qd.shape[1])
        return np.stack([asymmetric_coulomb(qd, flow, one, zero),
                         asymmetric_coulomb(qd, flow, zero, one)], axis=2)

    def plausible(self, p, joints, robot) -> list[str]:
        return negative_levels(self.name, p, ("t_dir", "t_rev"), joints)
