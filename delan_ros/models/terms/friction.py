"""Friction terms beyond paper Eq. 7-9, per joint, as additive model terms of the motor models.

Both share the Coulomb transition of the motor friction, s = tanh(r qd / eps) (r and eps the
motor model's learned gear ratio and velocity scale, :mod:`delan_ros.models.motor`):

* :class:`StribeckTerm`: the breakaway excess at low speed, T_st exp(-(qd / v_st)^2) s, with
  T_st >= 0 (least squares) and v_st > 0 learned (started at :data:`STRIBECK_VELOCITY`);
* :class:`VelocityAsymmetryTerm`: a Coulomb level that differs between the two directions of
  motion, a |s| (a of either sign, least squares). The motor model's T_dir / T_rev split by the
  *power* direction and its current offset (present at standstill too) cannot form it.

Each is a few parameters per joint that hold in every configuration, so, unlike friction that
the DeLaN networks learn from one trajectory, they carry over to new motions.

**Held at standstill** (``ModelConfig.friction_hold``, default on; issue 19): a real joint that
stops keeps the friction it had, the breakaway level of the direction it arrived from, until it
moves again. The smooth sign s goes to 0 with the velocity, so both terms would drop their level
at every stop. With ``friction_hold`` they use the motor model's presliding state z instead
(:func:`direction`): z = sign of the motion while the joint moves (after 0.5 mrad of travel) and
keeps its value at rest, so T_st exp(-(qd / v_st)^2) z holds the breakaway excess and a |z| the
direction's level at a stop. The callers hand z over in the terms' ``nominal`` dict under
:data:`HOLD_KEY` (:func:`held_states`); model files from before keep s (``old_files``).
``delan train``'s least-squares start turns the hold off where the validation data show a
memoryless friction (:func:`delan_ros.training.trainer.select_friction_structure`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from delan_ros.models.networks import inverse_softplus, positive

STRIBECK_VELOCITY = 0.05  # initial Stribeck velocity [rad/s]
HOLD_KEY = "presliding_z"  # the presliding state's key in the terms' ``nominal`` dict (friction_hold)


def held_states(config: Any, states: dict[str, Any] | None, z: Any) -> dict[str, Any] | None:
    """The terms' ``nominal`` / ``states`` dict with the presliding z added when the model holds
    friction at standstill (``config.friction_hold`` and ``config.presliding``, z given)."""
    if z is None or not getattr(config, "friction_hold", False) or not getattr(config, "presliding", False):
        return states
    return {**(states or {}), HOLD_KEY: z}


def direction(xp: Any, P: dict[str, Any], qd: Any, nominal: dict[str, Any] | None) -> Any:
    """Direction of the friction (N, n): the held presliding z if given, else the smooth sign."""
    z = None if nominal is None else nominal.get(HOLD_KEY)
    return coulomb_sign(xp, P, qd) if z is None else z


def coulomb_gain(xp: Any, P: dict[str, Any]) -> Any:
    """r / eps (n,) of the motor friction's smooth sign tanh(r qd / eps) (cached at inference)."""
    cached = P.get("terms:coulomb_gain")
    if cached is not None:
        return cached
    return P["gear"] * xp.exp(P["log_r"]) / (positive(xp, P, "mf_eps_raw") * P["mf_eps_scale"])


def coulomb_sign(xp: Any, P: dict[str, Any], qd: Any) -> Any:
    """The motor friction's smooth sign tanh(r qd / eps) (N, n)."""
    return xp.tanh(coulomb_gain(xp, P) * qd)


class _MotorFrictionTerm:
    """Shared parts: motor models only, no per-sample training data, columns from P at the start."""

    flag = ""
    held = True  # least squares: pass the presliding z (``held=``) when the model holds friction

    def applies(self, spec: Any, config: Any) -> bool:
        return bool(getattr(config, self.flag, False)) and spec.rigid and spec.friction == "motor"

    def training_tensors(self, net: Any, robot: Any, q: np.ndarray, qd: np.ndarray,
                         qdd: np.ndarray) -> dict[str, np.ndarray]:
        return {}

    def cache(self, P: dict[str, np.ndarray]) -> None:
        """Add the parameter-only factors to the inference parameters (numpy, once per model)."""
        P["terms:coulomb_gain"] = coulomb_gain(np, P)

    @staticmethod
    def _diag(values: np.ndarray) -> np.ndarray:
        """(N, n) per-joint columns as (N, n, n): joint j's torque depends on parameter j only."""
        return values[:, :, None] * np.eye(values.shape[1])[None]


class StribeckTerm(_MotorFrictionTerm):
    """T_st exp(-(qd / v_st)^2) tanh(r qd / eps) (held: ... z): parameters ``stribeck_t_raw``, ``stribeck_v_raw``."""

    name = "stribeck"
    flag = "stribeck"
    old_files = {"stribeck": False, "friction_hold": False}  # model files from before the term / the hold

    def register(self, net: Any) -> None:
        n = net.n
        net.register_buffer("stribeck_v_scale", torch.full((n,), STRIBECK_VELOCITY, dtype=torch.float64))
        net.register_parameter("stribeck_t_raw", torch.nn.Parameter(torch.as_tensor(
            inverse_softplus(np.full(n, 1e-3)))))
        net.register_parameter("stribeck_v_raw", torch.nn.Parameter(torch.as_tensor(
            inverse_softplus(np.ones(n)))))

    def cache(self, P: dict[str, np.ndarray]) -> None:
        super().cache(P)
        P["terms:stribeck_inv_v"] = 1.0 / (positive(np, P, "stribeck_v_raw") * P["stribeck_v_scale"])

    @staticmethod
    def _shape(xp: Any, P: dict[str, Any], qd: Any, nominal: Any) -> Any:
        inv_v = P.get("terms:stribeck_inv_v")
        if inv_v is None:
            inv_v = 1.0 / (positive(xp, P, "stribeck_v_raw") * P["stribeck_v_scale"])
        x = qd * inv_v
        return xp.exp(-x * x) * direction(xp, P, qd, nominal)

    def torque(self, xp: Any, P: dict[str, Any], q: Any, qd: Any, qdd: Any, nominal: Any) -> Any:
        return positive(xp, P, "stribeck_t_raw") * self._shape(xp, P, qd, nominal)

    def least_squares(self, net: Any, robot: Any, q: np.ndarray, qd: np.ndarray,
                      qdd: np.ndarray, held: np.ndarray | None = None) -> np.ndarray:
        nominal = None if held is None else {HOLD_KEY: held}
        return self._diag(self._shape(np, net.numpy_params(), qd, nominal))

    def least_squares_bounds(self, net: Any) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(net.n), np.full(net.n, np.inf)

    def set_least_squares(self, net: Any, x: np.ndarray) -> dict[str, list[float]]:
        with torch.no_grad():
            net.stribeck_t_raw.copy_(torch.as_tensor(inverse_softplus(np.maximum(x, 1e-4))))
        return {"stribeck": [float(v) for v in x]}


class VelocityAsymmetryTerm(_MotorFrictionTerm):
    """a |tanh(r qd / eps)| (held: a |z|): parameter ``asym_a`` (n,) [N m], either sign."""

    name = "velocity_asymmetry"
    flag = "velocity_asymmetry"
    old_files = {"velocity_asymmetry": False, "friction_hold": False}  # model files from before

    def register(self, net: Any) -> None:
        net.register_parameter("asym_a", torch.nn.Parameter(torch.zeros(net.n, dtype=torch.float64)))

    def torque(self, xp: Any, P: dict[str, Any], q: Any, qd: Any, qdd: Any, nominal: Any) -> Any:
        return P["asym_a"] * xp.abs(direction(xp, P, qd, nominal))

    def least_squares(self, net: Any, robot: Any, q: np.ndarray, qd: np.ndarray,
                      qdd: np.ndarray, held: np.ndarray | None = None) -> np.ndarray:
        nominal = None if held is None else {HOLD_KEY: held}
        return self._diag(np.abs(direction(np, net.numpy_params(), qd, nominal)))

    def set_least_squares(self, net: Any, x: np.ndarray) -> dict[str, list[float]]:
        with torch.no_grad():
            net.asym_a.copy_(torch.as_tensor(np.asarray(x, dtype=np.float64)))
        return {"velocity_asymmetry": [float(v) for v in x]}
