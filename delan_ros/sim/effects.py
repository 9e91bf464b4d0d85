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
one number per joint of the robot (``robot.dof``; a single number is broadcast to all joints); see
:mod:`delan_ros.sim.catalogue`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, Iterator, Mapping, Union

import numpy as np

from delan_ros.robot.model import RobotModel
from delan_ros.sim.catalogue import CATALOGUE, Catalogue, Effect, TermInputs
from delan_ros.sim.catalogue.base import EffectParams, ParamSpec
from delan_ros.sim.catalogue.drive_gain_error import drive_current

LOG = logging.getLogger(__name__)

#: The CONTRACT section 6 effects (the default catalogue's).
EFFECTS: tuple[str, ...] = CATALOGUE.names


# -- parameters -----------------------------------------------------------------------------------
#: Joint count of effects built without a robot (the 6-axis UR arms of ``params/``).
DEFAULT_DOF = 6


def _param_value(effect: str, spec: ParamSpec, value: Any, dof: int) -> float | np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    size = spec.size(dof)
    if spec.kind in ("joint", "vec6") and arr.size == 1:  # one value stands for all
        arr = np.full(size, arr[0])
    if arr.size != size:
        per = f" (one per joint of a {dof}-joint robot)" if spec.kind == "joint" else ""
        raise ValueError(f"effect '{effect}': parameter '{spec.name}' needs {size} value(s){per} "
                         f"[{spec.unit}], got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"effect '{effect}': parameter '{spec.name}' must be finite, got {value!r}")
    if spec.kind == "scalar":
        return float(arr[0])
    arr.setflags(write=False)
    return arr


def _normalised(comp: Effect, params: Mapping[str, Any] | None, check: bool, dof: int
                ) -> EffectParams:
    params = dict(params or {})
    specs = {s.name: s for s in comp.params}
    unknown = sorted(set(params) - set(specs))
    if unknown:
        raise ValueError(f"effect '{comp.name}': unknown parameter(s) {', '.join(unknown)}; "
                         f"expected {', '.join(specs) or 'none'}")
    norm: dict[str, Any] = {}
    for spec in comp.params:
        if spec.name not in params and spec.default is None:
            raise ValueError(f"effect '{comp.name}': missing parameter '{spec.name}' [{spec.unit}]")
        norm[spec.name] = _param_value(comp.name, spec, params.get(spec.name, spec.default), dof)
    if check:
        comp.check(norm)
    return MappingProxyType(norm)


def _plain(value: Any) -> Any:
    return value.tolist() if isinstance(value, np.ndarray) else float(value)


class Effects(Mapping[str, EffectParams]):
    """A validated, immutable set of catalogue effects: effect name -> its parameters.

    Built once at an edge (:meth:`from_dict`: the CLI, an overlay file, a preset, a fit) and passed
    down as it is: nothing downstream validates it again. Parameters are normalised (joint: a
    read-only (dof,) array for a robot of :attr:`dof` joints, scalar: a float), the effects in the
    order given (the stages apply them in catalogue order); two sets are equal (and hash alike)
    when they hold the same catalogue, joint count, effects and values, in any order.
    """

    __slots__ = ("_params", "_catalogue", "_dof", "_key")

    def __init__(self, params: Mapping[str, EffectParams], catalogue: Catalogue, _token: object,
                 dof: int = DEFAULT_DOF) -> None:
        if _token is not _PRIVATE:
            raise TypeError("build Effects with Effects.from_dict (validated) or Effects.none()")
        object.__setattr__(self, "_params", MappingProxyType(dict(params)))
        object.__setattr__(self, "_catalogue", catalogue)
        object.__setattr__(self, "_dof", int(dof))
        object.__setattr__(self, "_key", None)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("Effects is immutable")

    # -- construction (the edges) --------------------------------------------------------------
    @classmethod
    def from_dict(cls, effects: Mapping[str, Mapping[str, Any] | None] | None,
                  catalogue: Catalogue | None = None, *, check: bool = True,
                  dof: int | None = None) -> Effects:
        """Check names and parameters and normalise them (joint: (dof,), scalar: float).
        ``check=False`` skips the components' domain checks (fitted values, judged by plausibility).
        ``catalogue``: default :data:`~delan_ros.sim.catalogue.CATALOGUE` (or that of ``effects``
        when it is an :class:`Effects`). ``dof``: the robot's joint count (``robot.dof``) the
        per-joint parameters are checked against; default that of ``effects`` when it is an
        :class:`Effects` (checked by :meth:`for_joints` when given), else :data:`DEFAULT_DOF`.

        Raises:
            ValueError: unknown effect or parameter, missing required parameter, wrong size, bad value.
        """
        if isinstance(effects, Effects):
            if catalogue is None or catalogue is effects.catalogue:
                return effects if dof is None else effects.for_joints(dof)
            dof = effects.dof if dof is None else dof
        n = DEFAULT_DOF if dof is None else int(dof)
        cat = catalogue if catalogue is not None else CATALOGUE
        out = {name: _normalised(cat.component(name), params, check, n)
               for name, params in (effects or {}).items()}
        return cls(out, cat, _PRIVATE, n)

    @classmethod
    def none(cls, catalogue: Catalogue | None = None, dof: int = DEFAULT_DOF) -> Effects:
        """No effect (the nominal model)."""
        return cls({}, catalogue if catalogue is not None else CATALOGUE, _PRIVATE, dof)

    def for_joints(self, dof: int) -> Effects:
        """These effects on a robot of ``dof`` joints: themselves when built for ``dof`` joints or
        when none has per-joint parameters (re-labelled), else a ValueError naming the mismatch."""
        if dof == self._dof:
            return self
        sized = self._sized()
        if sized:
            raise ValueError(f"effects built for {self._dof} joints ({', '.join(sized)}) do not fit "
                             f"a robot of {dof} joints: give one or {dof} values per joint parameter")
        return Effects(self._params, self._catalogue, _PRIVATE, dof)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain JSON / YAML types (lists and floats); :meth:`from_dict` reads it back."""
        return {name: {k: _plain(v) for k, v in p.items()} for name, p in self._params.items()}

    # -- derived sets (already valid: no validation) -------------------------------------------
    def _sized(self) -> list[str]:
        """``effect.parameter`` of every per-joint parameter (sized by :attr:`dof`)."""
        return [f"{name}.{spec.name}" for name in self._params
                for spec in self._catalogue.component(name).params if spec.kind == "joint"]

    def where(self, keep: Callable[[Effect], bool]) -> Effects:
        """The effects whose component satisfies ``keep``."""
        return Effects({name: p for name, p in self._params.items()
                        if keep(self._catalogue.component(name))}, self._catalogue, _PRIVATE,
                       self._dof)

    def without(self, *names: str) -> Effects:
        """The effects but ``names``."""
        return Effects({n: p for n, p in self._params.items() if n not in names}, self._catalogue,
                       _PRIVATE, self._dof)

    def union(self, other: Effects) -> Effects:
        """These effects with ``other``'s added (``other``'s parameters win), same catalogue."""
        if other.catalogue is not self._catalogue:
            raise ValueError("cannot join effects of two catalogues")
        dof = other.dof if other._sized() or not self._sized() else self._dof
        mine, theirs = self.for_joints(dof), other.for_joints(dof)  # ValueError: counts differ
        return Effects({**mine._params, **theirs._params}, self._catalogue, _PRIVATE, dof)

    def in_domain(self) -> bool:
        """Whether every parameter is inside its effect's domain (the components' ``check``):
        fitted values built with ``check=False`` may not be."""
        try:
            for name, p in self._params.items():
                self._catalogue.component(name).check(p)
        except ValueError:
            return False
        return True

    # -- reading ---------------------------------------------------------------------------------
    @property
    def catalogue(self) -> Catalogue:
        """The catalogue the effects were validated against."""
        return self._catalogue

    @property
    def dof(self) -> int:
        """The joint count the per-joint parameters were validated for."""
        return self._dof

    def component(self, name: str) -> Effect:
        """The component of effect ``name`` (in :attr:`catalogue`)."""
        return self._catalogue.component(name)

    def in_stage(self, stage: str) -> list[tuple[Effect, EffectParams]]:
        """(component, parameters) of the effects of one stage, in catalogue order."""
        return [(comp, self._params[comp.name]) for comp in self._catalogue.in_stage(stage)
                if comp.name in self._params]

    def __getitem__(self, name: str) -> EffectParams:
        return self._params[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._params)

    def __len__(self) -> int:
        return len(self._params)

    def _identity(self) -> tuple:
        if self._key is None:
            key = tuple(sorted((name, tuple((k, np.asarray(v).tobytes()) for k, v in p.items()))
                               for name, p in self._params.items()))
            object.__setattr__(self, "_key", (self._catalogue.names, self._dof, key))
        return self._key

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Effects):
            return NotImplemented
        return self._catalogue == other._catalogue and self._identity() == other._identity()

    def __hash__(self) -> int:
        return hash(self._identity())

    def __repr__(self) -> str:
        return f"Effects({self.to_dict()!r})"

    def __copy__(self) -> Effects:
        return self

    def __deepcopy__(self, memo: dict) -> Effects:
        return self

    def __reduce__(self) -> tuple:
        return (_rebuilt, ({name: dict(p) for name, p in self._params.items()}, self._catalogue,
                           self._dof))


def _rebuilt(params: dict[str, dict[str, Any]], catalogue: Catalogue, dof: int = DEFAULT_DOF
             ) -> Effects:
    """An unpickled :class:`Effects` (its values were validated before pickling)."""
    for p in params.values():
        for value in p.values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
    return Effects({name: MappingProxyType(p) for name, p in params.items()}, catalogue, _PRIVATE,
                   dof)


_PRIVATE = object()
#: What the simulator's entry points accept: an :class:`Effects` (passed on as it is) or a plain
#: mapping (a caller's edge: validated there, once).
EffectsLike = Union[Effects, Mapping[str, Mapping[str, Any] | None]]


def as_effects(effects: EffectsLike | None, catalogue: Catalogue | None = None,
               dof: int | None = None) -> Effects:
    """``effects`` itself when it is an :class:`Effects` (checked to fit ``dof`` joints when
    given), else :meth:`Effects.from_dict` of it for a robot of ``dof`` joints."""
    return Effects.from_dict(effects, catalogue, dof=dof)


def parse_effect_spec(text: str) -> tuple[str, dict[str, Any]]:
    """Parse ``name`` or ``name:key=v1,v2,...;key2=v`` (the ``--effect`` syntax) into (name, params)
    (raw values: validated where the effects are built).

    Keys may also be separated by ``:`` when values contain no colon, e.g.
    ``stribeck:c=1;s=2;v_s=0.05`` or ``payload:mass=1.2;com=0,0,0.05``.
    """
    name, _, rest = text.strip().partition(":")
    params: dict[str, Any] = {}
    for item in filter(None, (part.strip() for part in rest.replace(":", ";").split(";"))):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"effect '{name}': expected key=value, got '{item}'")
        try:
            params[key.strip()] = [float(v) for v in value.split(",")]
        except ValueError as error:
            raise ValueError(f"effect '{name}': bad number in '{item}'") from error
    return name, params


# -- model changes ---------------------------------------------------------------------------------
def modified_model(robot: RobotModel, effects: EffectsLike) -> RobotModel:
    """A new model with the ``model`` effects applied; ``robot`` unchanged."""
    out = robot
    for comp, params in as_effects(effects, dof=robot.dof).in_stage("model"):
        out = comp.modify(out, params)
    return out


def rigid_body_torque(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                      effects: EffectsLike | None = None) -> np.ndarray:
    """tau_rb (N, 6) [N m]: RNEA of the model with the model effects of ``effects``."""
    return modified_model(robot, as_effects(effects, dof=robot.dof)).rnea_batch(q, qd, qdd)


def torque_terms(effects: EffectsLike, x: TermInputs, *, friction_only: bool = False) -> np.ndarray:
    """Sum (N, 6) [N m] of the torque terms of ``effects``, in catalogue order; with
    ``friction_only`` only the friction components (the closed loop's plant friction)."""
    tau = np.zeros(np.shape(x.qd))
    for comp, params in as_effects(effects, dof=np.shape(x.qd)[-1]).in_stage("torque"):
        if comp.friction or not friction_only:
            tau = tau + comp.torque(x, params)
    return tau


# -- everything at once ----------------------------------------------------------------------------
def _rows(x: np.ndarray | None, name: str, width: int, n: int | None = None) -> np.ndarray:
    arr = np.atleast_2d(np.asarray(x, dtype=float))
    if arr.ndim != 2 or arr.shape[1] != width or (n is not None and arr.shape[0] != n):
        raise ValueError(f"{name} must have shape (N, {width}){'' if n is None else f' with N={n}'}, "
                         f"got {np.shape(x)}")
    return arr


@dataclass(frozen=True)
class MotorResponse:
    """What the motors do under the effects: currents (N, 6) [A] and the motor torque (N, 6) [N m]
    before the current step (the shape of ``q``: (6,) for one sample)."""

    current: np.ndarray
    tau: np.ndarray


def apply_effects(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                  effects: EffectsLike, *, wrench: np.ndarray | None = None,
                  stamps: np.ndarray | None = None) -> np.ndarray:
    """Motor currents [A] of joint states under the active effects (:func:`motor_response`)."""
    return motor_response(robot, q, qd, qdd, effects, wrench=wrench, stamps=stamps).current


def motor_response(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                   effects: EffectsLike, *, wrench: np.ndarray | None = None,
                   stamps: np.ndarray | None = None,
                   state: Mapping[str, np.ndarray] | None = None) -> MotorResponse:
    """Motor currents [A] and torques of joint states under the active effects, in the order of the
    module doc.

    Args:
        robot: nominal model (left unchanged on return).
        q, qd, qdd: (N, dof) or (dof,) joint positions [rad], velocities [rad/s], accelerations [rad/s^2].
        effects: the :class:`Effects` (a plain mapping is validated here); none gives RNEA / drive_gain.
        wrench: (N, 6) environment wrench on the flange, tool0 [N, N m]; required by and used only
            with a wrench term (the component's ``wrench_term``).
        stamps: (N,) int64 stamps [ns]; required by the ``timing`` effects.
        state: the stateful effects' states per row (name -> (N, dof), :meth:`Effect.path_state`)
            of a caller that carries them (the overlay model); None: integrated along the rows.
    """
    single = np.ndim(q) == 1
    q = _rows(q, "q", robot.dof)
    n = q.shape[0]
    qd, qdd = _rows(qd, "qd", robot.dof, n), _rows(qdd, "qdd", robot.dof, n)
    norm = as_effects(effects, dof=robot.dof)
    for name in norm:
        if norm.component(name).wrench_term and wrench is None:
            raise ValueError(f"effect '{name}' needs the wrench (N, 6)")
    timing = norm.in_stage("timing")
    if timing and stamps is None:
        raise ValueError(f"effect '{timing[0][0].name}' needs the stamps (N,)")

    tau_rb = modified_model(robot, norm).rnea_batch(q, qd, qdd)
    torque = norm.in_stage("torque")
    changed = bool(norm.in_stage("model"))
    flow = changed and any(comp.needs_flow for comp, _ in torque)
    x = TermInputs(robot, q, qd, qdd, tau_flow=robot.rnea_batch(q, qd, qdd) if flow else tau_rb,
                   wrench=None if wrench is None else _rows(wrench, "wrench", 6, n), state=state)
    tau = tau_rb + torque_terms(norm, x)

    gains = norm.in_stage("gain")
    current = drive_current(tau, gains[-1][0].gain(gains[-1][1]) if gains else robot.drive_gain)
    for comp, params in norm.in_stage("current"):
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
