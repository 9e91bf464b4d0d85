"""``stribeck``: tau += (c + (s - c) exp(-(qd / v_s)^2)) tanh(qd / 0.01)."""

from __future__ import annotations

import numpy as np

from delan_ros.sim.catalogue.base import SIGN_SMOOTHING, Effect, ParamSpec, TermInputs
from delan_ros.sim.catalogue.base import EffectParams
from delan_ros.sim.catalogue.base import smooth_sign
from delan_ros.sim.catalogue.friction import negative_levels

V_S_RANGE = (0.002, 1.0)  # [rad/s] plausible (and searched) Stribeck velocities


def stribeck(qd: np.ndarray, c: np.ndarray, s: np.ndarray, v_s: float) -> np.ndarray:
    """Stribeck friction (c + (s - c) exp(-(qd / v_s)^2)) tanh(qd / 0.01) [N m]."""
    qd = np.asarray(qd, dtype=float)
    return (c + (s - c) * np.exp(-(qd / v_s) ** 2)) * smooth_sign(qd)


class Stribeck(Effect):
    name = "stribeck"
    nonnegative = True
    params = (ParamSpec("c", "joint", "N m"), ParamSpec("s", "joint", "N m"),
              ParamSpec("v_s", "scalar", "rad/s"))
    friction = True
    search = "v_s"
    search_range = V_S_RANGE
    search_default = 0.1
    lookalikes = ("coulomb_friction", "asymmetric_coulomb", "viscous_friction", "current_offset")
    simpler = "coulomb_friction"
    tell_apart = {"coulomb_friction": "record slow motion (below 0.1 rad/s)"}
    plainer = ("current_offset",)  # on a gravity-loaded joint t_dir = -t_rev is an offset

    def check(self, p: EffectParams) -> None:
        if not p["v_s"] > 0:
            raise ValueError(f"effect 'stribeck': v_s must be > 0, got {p['v_s']}")

    def torque(self, x: TermInputs, p: EffectParams) -> np.ndarray:
        return stribeck(x.qd, p["c"], p["s"], p["v_s"])

    def slope(self, p: EffectParams) -> np.ndarray:
        return np.max([np.abs(p[k]) for k in ("c", "s")], axis=0) / SIGN_SMOOTHING

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        if nonlinear is None:
            raise ValueError("stribeck columns need v_s")
        qd = ctx.data.qd
        one, zero = np.ones(qd.shape[1]), np.zeros(qd.shape[1])
        return np.stack([stribeck(qd, one, zero, nonlinear), stribeck(qd, zero, one, nonlinear)],
                        axis=2)

    def shape_ok(self, theta: np.ndarray | None, dof: int) -> np.ndarray:
        if theta is None:
            return np.ones(dof, dtype=bool)
        return np.asarray(theta)[:, 1] > np.asarray(theta)[:, 0]  # a hump: breakaway s above c

    def report(self, ctx, fit, mask):
        th = fit.theta[self.name]
        return {"c": np.where(mask, th[:, 0], 0.0), "s": np.where(mask, th[:, 1], 0.0),
                "v_s": float(fit.searched[self.name])}

    def merge(self, base, delta):
        return {"c": base["c"] + delta["c"], "s": base["s"] + delta["s"], "v_s": base["v_s"]}

    def plausible(self, p, joints, robot) -> list[str]:
        out = negative_levels(self.name, p, ("c", "s"), joints)
        if not V_S_RANGE[0] <= p["v_s"] <= V_S_RANGE[1]:
            out.append(f"stribeck.v_s = {p['v_s']:.3g} rad/s outside {V_S_RANGE}")
        return out
