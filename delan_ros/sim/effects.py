"""The effect catalogue of CONTRACT section 6 applied to joint states (simulator and diagnosis).

Every effect is something the measured motor currents show that the nominal rigid-body model does
not; each is one component of :mod:`delan_ros.sim.catalogue` (its spec, validation and terms).
:func:`apply_effects` turns joint states into motor currents [A] by looping over the components,
stage by stage:

1. **Model changes** (rigid-body torque itself): ``payload`` adds a rigid mass on the flange (on top of
   whatever payload the model already holds) and ``gravity_tilt`` rotates the model's gravity vector.
   ``tau_rb = RNEA(q, qd, qdd)`` of the model so changed (without friction and external wrench).
2. **Torque terms** added to ``tau_rb`` (joint side, [N m]): ``viscous_friction`` ``b qd``;
   ``coulomb_friction`` ``c tanh(qd / 0.01)``; ``asymmetric_coulomb`` ``T tanh(qd / 0.01)`` with
   ``T = t_dir`` where ``qd * tau_rb >= 0`` (motor drives the load) else ``t_rev``, tau_rb here being
   the *nominal* rigid-body torque (the model before step 1, as CONTRACT section 6 says); ``stribeck``
   ``(c + (s - c) exp(-(qd / v_s)^2)) tanh(qd / 0.01)``; ``rotor_inertia`` ``I_a qdd``;
   ``external_wrench`` ``- J(q)^T F`` (F: environment wrench on the flange, tool0 frame).
3. **Current** = ``tau_motor / gain``, ``gain`` the true drive gain of ``drive_gain_error`` (else the
   nominal ``robot.drive_gain``).
4. **Current terms** [A]: ``current_offset`` ``i += o``.
5. **Timing**: ``time_delay`` ``i(t) = i_true(t - d)``, linear interpolation on the stamps (held at the
   first value before the first stamp).

The model changes of step 1 make a new model; the caller's robot model is never changed. Per-joint parameters are
6 numbers (a single number is broadcast to all joints); see :mod:`delan_ros.sim.catalogue`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from delan_ros.robot.model import RobotModel
from delan_ros.sim.catalogue import COMPONENTS, TermInputs, component
from delan_ros.sim.catalogue.base import EffectParams, ParamSpec, smooth_sign  # noqa: F401 (smooth_sign: API)
from delan_ros.sim.catalogue.drive_gain_error import drive_current
from delan_ros.sim.catalogue.time_delay import stamps_seconds  # noqa: F401 (API of diagnose)

LOG = logging.getLogger(__name__)

#: The CONTRACT section 6 effects (the built-in components; :data:`COMPONENTS` may hold more).
EFFECTS: tuple[str, ...] = tuple(COMPONENTS)
#: Where each built-in effect acts: "model" (changes tau_rb), "torque", "gain", "current", "timing".
ACTS_ON: dict[str, str] = {name: c.acts_on for name, c in COMPONENTS.items()}
#: Parameters of each built-in effect.
SPECS: dict[str, tuple[ParamSpec, ...]] = {name: c.params for name, c in COMPONENTS.items()}
# payload "inertia" is [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] about the payload's centre of mass, tool0 axes.


def acts_on(name: str) -> str:
    """The stage of a registered effect (see the module doc)."""
    return component(name).acts_on


# -- parameters -----------------------------------------------------------------------------------
def _param_value(effect: str, spec: ParamSpec, value: Any) -> float | np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if spec.kind == "joint" and arr.size == 1:
        arr = np.full(6, arr[0])
    if arr.size != spec.size:
        raise ValueError(f"effect '{effect}': parameter '{spec.name}' needs {spec.size} value(s) "
                         f"[{spec.unit}], got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"effect '{effect}': parameter '{spec.name}' must be finite, got {value!r}")
    return float(arr[0]) if spec.kind == "scalar" else arr


def validate_effects(effects: Mapping[str, Mapping[str, Any] | None], *, check: bool = True
                     ) -> dict[str, EffectParams]:
    """Check names and parameters; return them normalised (joint: (6,) arrays, scalar: float).
    ``check=False`` skips the components' domain checks (fitted values, judged by plausibility).

    Raises:
        ValueError: unknown effect or parameter, missing required parameter, wrong size, bad value.
    """
    out: dict[str, EffectParams] = {}
    for name, params in effects.items():
        comp = component(name)
        params = dict(params or {})
        specs = {s.name: s for s in comp.params}
        unknown = sorted(set(params) - set(specs))
        if unknown:
            raise ValueError(f"effect '{name}': unknown parameter(s) {', '.join(unknown)}; "
                             f"expected {', '.join(specs) or 'none'}")
        norm: EffectParams = {}
        for spec in comp.params:
            if spec.name not in params and spec.default is None:
                raise ValueError(f"effect '{name}': missing parameter '{spec.name}' [{spec.unit}]")
            norm[spec.name] = _param_value(name, spec, params.get(spec.name, spec.default))
        if check:
            comp.check(norm)
        out[name] = norm
    return out


def effects_to_jsonable(effects: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Normalised effects as plain JSON types (lists and floats)."""
    norm = validate_effects(effects)
    return {name: {k: (v.tolist() if isinstance(v, np.ndarray) else float(v)) for k, v in p.items()}
            for name, p in norm.items()}


def parse_effect_spec(text: str) -> tuple[str, EffectParams]:
    """Parse ``name`` or ``name:key=v1,v2,...;key2=v`` (the ``--effect`` syntax) into (name, params).

    Keys may also be separated by ``:`` when values contain no colon, e.g.
    ``stribeck:c=1;s=2;v_s=0.05`` or ``payload:mass=1.2;com=0,0,0.05``.
    """
    name, _, rest = text.strip().partition(":")
    params: EffectParams = {}
    for item in filter(None, (part.strip() for part in rest.replace(":", ";").split(";"))):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"effect '{name}': expected key=value, got '{item}'")
        try:
            params[key.strip()] = [float(v) for v in value.split(",")]
        except ValueError as error:
            raise ValueError(f"effect '{name}': bad number in '{item}'") from error
    validate_effects({name: params})
    return name, params


def in_stage(effects: Mapping[str, EffectParams], stage: str) -> list[tuple[Any, EffectParams]]:
    """(component, parameters) of the effects of one stage, in catalogue order."""
    return [(comp, effects[name]) for name, comp in COMPONENTS.items()
            if name in effects and comp.acts_on == stage]


# -- model changes ---------------------------------------------------------------------------------
def modified_model(robot: RobotModel, effects: Mapping[str, EffectParams]) -> RobotModel:
    """A new model with the ``model`` effects (normalised params) applied; ``robot`` unchanged."""
    out = robot
    for comp, params in in_stage(effects, "model"):
        out = comp.modify(out, params)
    return out


def rigid_body_torque(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                      effects: Mapping[str, Mapping[str, Any]] | None = None) -> np.ndarray:
    """tau_rb (N, 6) [N m]: RNEA of the model with the model effects of ``effects``."""
    norm = validate_effects({k: v for k, v in (effects or {}).items() if acts_on(k) == "model"})
    return modified_model(robot, norm).rnea_batch(q, qd, qdd)


def torque_terms(effects: Mapping[str, EffectParams], x: TermInputs, *,
                 friction_only: bool = False) -> np.ndarray:
    """Sum (N, 6) [N m] of the torque terms of ``effects`` (normalised), in catalogue order; with
    ``friction_only`` only the friction components (the closed loop's plant friction)."""
    tau = np.zeros(np.shape(x.qd))
    for comp, params in in_stage(effects, "torque"):
        if comp.friction or not friction_only:
            tau = tau + comp.torque(x, params)
    return tau


# -- everything at once ----------------------------------------------------------------------------
def _rows(x: np.ndarray | None, name: str, n: int | None = None) -> np.ndarray:
    arr = np.atleast_2d(np.asarray(x, dtype=float))
    if arr.ndim != 2 or arr.shape[1] != 6 or (n is not None and arr.shape[0] != n):
        raise ValueError(f"{name} must have shape (N, 6){'' if n is None else f' with N={n}'}, "
                         f"got {np.shape(x)}")
    return arr


@dataclass(frozen=True)
class MotorResponse:
    """What the motors do under the effects: currents (N, 6) [A] and the motor torque (N, 6) [N m]
    before the current step (the shape of ``q``: (6,) for one sample)."""

    current: np.ndarray
    tau: np.ndarray


def apply_effects(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                  effects: Mapping[str, Mapping[str, Any] | None], *, wrench: np.ndarray | None = None,
                  stamps: np.ndarray | None = None) -> np.ndarray:
    """Motor currents [A] of joint states under the active effects (:func:`motor_response`)."""
    return motor_response(robot, q, qd, qdd, effects, wrench=wrench, stamps=stamps).current


def motor_response(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                   effects: Mapping[str, Mapping[str, Any] | None], *, wrench: np.ndarray | None = None,
                   stamps: np.ndarray | None = None) -> MotorResponse:
    """Motor currents [A] and torques of joint states under the active effects, in the order of the
    module doc.

    Args:
        robot: nominal model (left unchanged on return).
        q, qd, qdd: (N, 6) or (6,) joint positions [rad], velocities [rad/s], accelerations [rad/s^2].
        effects: {effect name: parameters} (see :mod:`delan_ros.sim.catalogue`); {} gives RNEA / drive_gain.
        wrench: (N, 6) environment wrench on the flange, tool0 [N, N m]; required by and used only
            with ``external_wrench``.
        stamps: (N,) int64 stamps [ns]; required by ``time_delay``.
    """
    single = np.ndim(q) == 1
    q = _rows(q, "q")
    n = q.shape[0]
    qd, qdd = _rows(qd, "qd", n), _rows(qdd, "qdd", n)
    norm = validate_effects(effects)
    if "external_wrench" in norm and wrench is None:
        raise ValueError("effect 'external_wrench' needs the wrench (N, 6)")
    timing = in_stage(norm, "timing")
    if timing and stamps is None:
        raise ValueError("effect 'time_delay' needs the stamps (N,)")

    tau_rb = modified_model(robot, norm).rnea_batch(q, qd, qdd)
    torque = in_stage(norm, "torque")
    changed = bool(in_stage(norm, "model"))
    flow = changed and any(comp.needs_flow for comp, _ in torque)
    x = TermInputs(robot, q, qd, qdd, tau_flow=robot.rnea_batch(q, qd, qdd) if flow else tau_rb,
                   wrench=None if wrench is None else _rows(wrench, "wrench", n))
    tau = tau_rb + torque_terms(norm, x)

    gains = in_stage(norm, "gain")
    current = drive_current(tau, gains[-1][0].gain(gains[-1][1]) if gains else robot.drive_gain)
    for comp, params in in_stage(norm, "current"):
        current = current + comp.current(params, n)
    if timing:
        stamps = np.asarray(stamps)
        if stamps.shape != (n,):
            raise ValueError(f"stamps must have shape ({n},), got {stamps.shape}")
        for comp, params in timing:
            current = comp.delay(current, stamps, params)
    if single:
        current, tau = current[0], tau[0]
    return MotorResponse(current, tau)
