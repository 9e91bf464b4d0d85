"""What every catalogue effect (CONTRACT section 6) is: a spec, validation, forward terms, fit columns.

One :class:`Effect` subclass per effect, one module each in this package (see ``docs/extending.md``).
The simulator (:func:`delan_ros.sim.effects.apply_effects`, the closed loop) and the diagnosis
(:mod:`delan_ros.diagnose`) only loop over the registered components.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, ClassVar, Mapping, Protocol

import numpy as np

SIGN_SMOOTHING = 0.01  # [rad/s]: sign(qd) ~ tanh(qd / 0.01) (CONTRACT section 6)

EffectParams = Mapping[str, Any]
#: Order of application (CONTRACT section 6 / :func:`delan_ros.sim.effects.apply_effects`).
STAGES = ("model", "torque", "gain", "current", "timing")
#: How the diagnosis fits an effect (see :class:`Effect`).
FITS = ("linear", "gain", "delay", "given", "none")


def _joints(p: EffectParams) -> int:
    """Joint count of an effect's per-joint parameters (each a (dof,) array); 1 when it has none."""
    return max((np.size(v) for v in p.values() if np.ndim(v) == 1), default=1)


def smooth_sign(qd: np.ndarray) -> np.ndarray:
    """sign(qd) smoothed as tanh(qd / 0.01) (CONTRACT section 6)."""
    return np.tanh(np.asarray(qd, dtype=float) / SIGN_SMOOTHING)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of an effect.

    Attributes:
        name: key in the effect's parameter dict (and in the diagnose report).
        kind: ``"joint"`` (one value per joint of the robot), ``"scalar"`` (one float), ``"vec3"``
            (3 values) or ``"vec6"`` (6 values, e.g. an inertia [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]).
        unit: SI unit as text.
        default: value used when the parameter is omitted; None = required.
    """

    name: str
    kind: str
    unit: str
    default: Any = None

    def size(self, dof: int) -> int:
        """Number of values for a robot of ``dof`` joints."""
        return {"joint": dof, "scalar": 1, "vec3": 3, "vec6": 6}[self.kind]


@dataclass
class TermInputs:
    """What torque terms may depend on (one trajectory or one closed-loop stage).

    Attributes:
        robot: nominal :class:`~delan_ros.robot.model.RobotModel`.
        q, qd, qdd: (N, dof) joint states.
        tau_flow: (N, dof) nominal rigid-body torque deciding the power flow (asymmetric Coulomb).
        wrench: (N, 6) environment wrench on the flange (tool0) or None.
        state: stateful effects' states (name -> (dof,) array held over one closed-loop step, or
            (N, dof), one per row, carried by a streaming model); None in open loop (the rows of q
            are then one trajectory in sample order).
    """

    robot: Any
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau_flow: np.ndarray | None = None
    wrench: np.ndarray | None = None
    state: dict[str, np.ndarray] | None = None


class SampleData(Protocol):
    """The measured samples a diagnosis fits (:class:`delan_ros.diagnose.data.DiagnoseData`)."""

    @property
    def q(self) -> np.ndarray: ...

    @property
    def qd(self) -> np.ndarray: ...

    @property
    def qdd(self) -> np.ndarray: ...

    @property
    def wrench(self) -> np.ndarray | None: ...

    def __len__(self) -> int: ...

    def segments(self) -> list[np.ndarray]: ...


class FitContext(Protocol):
    """What a component's diagnosis hooks read (:class:`delan_ros.diagnose.terms.Context`): the
    data, the robot, the base model's currents, torques and gains, and a cache."""

    @property
    def data(self) -> SampleData: ...

    @property
    def robot(self) -> Any: ...

    @property
    def i0(self) -> np.ndarray: ...

    @property
    def tau_rb0(self) -> np.ndarray: ...

    @property
    def g0(self) -> np.ndarray: ...

    def base_model(self) -> Any: ...

    def columns(self, name: str, v_s: Any = None) -> np.ndarray: ...

    def cached(self, key: tuple, build: Callable[[], np.ndarray], keep: int | None = None
               ) -> np.ndarray: ...


class FittedChange(Protocol):
    """A fitted change on top of the base model (:class:`delan_ros.diagnose.fit.Fit`)."""

    @property
    def theta(self) -> dict[str, np.ndarray]: ...

    @property
    def searched(self) -> dict[str, Any]: ...

    @property
    def kappa(self) -> np.ndarray: ...

    @property
    def delay(self) -> float: ...

    def replaced(self, **changes: Any) -> FittedChange: ...


@dataclass(frozen=True)
class Pair:
    """A candidate of two effects tried together by the diagnosis (each alone fits poorly).

    Attributes:
        partner: the other effect (the candidate is ``<declaring effect>+<partner>``).
        lookalikes: effects whose signature resembles the pair's.
    """

    partner: str
    lookalikes: tuple[str, ...] = ()


class Effect:
    """One catalogue effect. Subclasses set the class attributes and the methods of their stage.

    Attributes:
        name: CONTRACT section 6 name.
        acts_on: ``model`` (changes tau_rb), ``torque`` (adds to the joint torque), ``gain``,
            ``current`` (adds to the current) or ``timing``; also the order of application.
        params: its parameters.
        per_joint: the diagnosis selects its joints one by one (else the parameters are shared).
        nonnegative: its per-joint levels (base + change) are >= 0; the diagnosis fits them so
            (a negative friction level would stand in for another, missing effect).
        friction: the closed loop's plant applies it as friction (opposing the motion).
        needs_flow: its torque depends on ``TermInputs.tau_flow``.
        fit: how the diagnosis fits it: ``linear`` (regressor columns, :meth:`columns`), ``gain``,
            ``delay``, ``given`` (no parameter: a known term) or ``none`` (not diagnosed).
        search: the nonlinear parameter searched by grid + golden section (``v_s``) or None;
            ``search_range`` the interval searched (log grid), ``search_default`` its start,
            ``search_quantum`` a relative step the values are rounded to (columns that are costly
            to build are then reused) or None.
        every_joint: present on every joint of a real arm (friction, rotor inertia): once found at
            full size on one joint, further joints need only a smaller term (the diagnosis's
            ``min_size_more``).
        stateful: its torque depends on the path so far (friction memory): the open-loop
            :meth:`torque` integrates along the rows of ``TermInputs.q`` (sample order), the closed
            loop carries :meth:`start_state` / :meth:`advance` per step and reads the held state.
        lookalikes: effects whose signature resembles this one's (for swaps and confidence).
        simpler: a special case this effect contains (chosen unless this one is significantly better).
        plainer: look-alikes with fewer parameters preferred to this one unless it is significantly
            better (parsimony across look-alikes the data may not separate).
        tell_apart: look-alike -> what recording tells the two apart (the diagnosis's notes).
        pair: a :class:`Pair` tried as one candidate with another effect, or None.
        iterative: nonlinear in its parameters (a :meth:`correction`): the fit iterates.
        wrench_term: its torque is the recorded environment wrench (no parameter): it needs the
            wrench, the simulator adds it where a force scenario acts.
        no_plant: why the closed loop refuses it as a plant effect (it only changes what is
            measured), or None.
    """

    name: ClassVar[str] = ""
    acts_on: ClassVar[str] = "torque"
    params: ClassVar[tuple[ParamSpec, ...]] = ()
    per_joint: ClassVar[bool] = True
    nonnegative: ClassVar[bool] = False
    friction: ClassVar[bool] = False
    needs_flow: ClassVar[bool] = False
    fit: ClassVar[str] = "linear"
    search: ClassVar[str | None] = None
    search_range: ClassVar[tuple[float, float]] = (1e-3, 1.0)
    search_default: ClassVar[float] = 0.1
    search_quantum: ClassVar[float | None] = None
    stateful: ClassVar[bool] = False
    every_joint: ClassVar[bool] = False
    lookalikes: ClassVar[tuple[str, ...]] = ()
    simpler: ClassVar[str | None] = None
    plainer: ClassVar[tuple[str, ...]] = ()
    tell_apart: ClassVar[Mapping[str, str]] = {}
    pair: ClassVar[Pair | None] = None
    iterative: ClassVar[bool] = False
    wrench_term: ClassVar[bool] = False
    no_plant: ClassVar[str | None] = None

    # -- validation --------------------------------------------------------------------------
    def check(self, p: EffectParams) -> None:
        """Raise ValueError for parameters outside their domain (normalised ``p``)."""

    def plausible(self, p: EffectParams, joints: list[int], robot: Any) -> list[str]:
        """Why fitted parameters (a change found by the diagnosis) are physically implausible on
        ``joints``; [] when plausible. Default: nothing to check."""
        return []

    # -- forward -----------------------------------------------------------------------------
    def modify(self, robot: Any, p: EffectParams) -> Any:
        """``model`` effects: a new robot model with the change (``robot`` unchanged)."""
        raise NotImplementedError

    def torque(self, x: TermInputs, p: EffectParams) -> np.ndarray:
        """``torque`` effects: the torque (N, dof) [N m] it adds."""
        raise NotImplementedError

    def slope(self, p: EffectParams) -> np.ndarray:
        """Friction effects: the largest d torque / d qd (dof,) [N m s/rad] (closed-loop stiffness
        check of explicit integration). Default 0."""
        return np.zeros(_joints(p))

    def start_state(self, p: EffectParams) -> np.ndarray:
        """Stateful effects: the state (dof,) at the start of a trajectory."""
        raise NotImplementedError

    def advance(self, state: np.ndarray, q_from: np.ndarray, q_to: np.ndarray,
                p: EffectParams) -> np.ndarray:
        """Stateful effects: the state (dof,) after the joints moved from ``q_from`` to ``q_to``."""
        raise NotImplementedError

    def path_state(self, state: np.ndarray | None, q_from: np.ndarray | None, q: np.ndarray,
                   p: EffectParams) -> np.ndarray:
        """Stateful effects: the states (N, dof) at the consecutive rows of ``q`` (N, dof), continuing
        from ``state`` at ``q_from`` (None: q[0] starts a trajectory at :meth:`start_state`).
        Default: :meth:`advance` row by row."""
        out = np.empty(np.shape(q))
        for k, q_k in enumerate(np.asarray(q, dtype=float)):
            if q_from is None or state is None:
                state = self.start_state(p)
            else:
                state = self.advance(state, q_from, q_k, p)
            out[k], q_from = state, q_k
        return out

    def armature(self, p: EffectParams) -> np.ndarray | None:
        """Its reflected inertia (dof,) [kg m^2] on the diagonal of the mass matrix (the closed loop's
        ABA armature, the overlay model's H), or None (default): not an inertia."""
        return None

    def gain(self, p: EffectParams) -> np.ndarray:
        """``gain`` effects: the true drive gains (dof,) [N m/A]."""
        raise NotImplementedError

    def current(self, p: EffectParams, n: int) -> np.ndarray:
        """``current`` effects: the current (n, dof) [A] it adds."""
        raise NotImplementedError

    def delay(self, current: np.ndarray, stamps: np.ndarray, p: EffectParams) -> np.ndarray:
        """``timing`` effects: the measured currents (N, dof) of the true ones."""
        raise NotImplementedError

    def lag(self, p: EffectParams) -> float:
        """``timing`` effects: the delay [s] the currents lag by (the diagnosis's base delay)."""
        raise NotImplementedError

    # -- diagnosis ---------------------------------------------------------------------------
    def columns(self, ctx: FitContext, nonlinear: float | None = None) -> np.ndarray:
        """``linear`` effects: regressor columns (N, dof, k) per unit parameter, *torque* units for
        torque / model effects (the context divides by the gain), current units otherwise.
        ``ctx``: a :class:`delan_ros.diagnose.terms.Context`."""
        raise NotImplementedError

    def correction(self, ctx: FitContext, theta: np.ndarray, others: dict[str, np.ndarray]
                   ) -> np.ndarray | None:
        """Exact minus linear current (N, dof) at ``theta`` (nonlinear effects, and interactions with
        the ``others`` fitted with it: effect -> its theta), or None."""
        return None

    def identifiable(self, ctx: FitContext, noise: np.ndarray) -> np.ndarray:
        """Joints (dof,) where the diagnosis may fit it at all (``noise``: (dof,) noise std [A]).
        Default: every joint."""
        return np.ones(np.shape(ctx.data.q)[1], dtype=bool)

    def shape_ok(self, theta: np.ndarray | None, dof: int) -> np.ndarray:
        """Joints (dof,) where fitted per-joint parameters ``theta`` (dof, k; None for effects
        without linear parameters) have the effect's shape (a Stribeck hump needs breakaway above
        the Coulomb level); default every joint."""
        return np.ones(dof, dtype=bool)

    def counterpart(self, fit: FittedChange) -> FittedChange | None:
        """A fit of the same form (a :class:`delan_ros.diagnose.fit.Fit` to refit from, its
        nonlinear parameters held) that the finding must beat significantly held out, because it
        shares everything with the finding but the physics (a delay's mirror image, an advance
        with the same interpolation between samples); None (default): no such test."""
        return None

    def report(self, ctx: FitContext, fit: FittedChange, mask: np.ndarray) -> EffectParams | None:
        """Catalogue parameters of a fitted change (:class:`delan_ros.diagnose.fit.Fit`) on the
        joints of ``mask``; None when nothing is left. Default: per-joint linear parameters named
        after :attr:`params`, 0 off the mask."""
        theta = fit.theta[self.name]
        return {spec.name: np.where(mask, theta[:, k], 0.0)
                for k, spec in enumerate(s for s in self.params if s.kind == "joint")}

    def valid_change(self, base: EffectParams | None, delta: EffectParams | None) -> bool:
        """Whether a fitted change (``delta``, as :meth:`report` gives it; None: nothing left) on
        top of the base model's parameters (None: not in it) can be accepted at all (a payload's
        total mass >= 0). Default: always."""
        return True

    def search_kept(self, base: EffectParams) -> np.ndarray:
        """Per-joint searched parameters (ParamSpec kind ``joint``): the joints (dof,) on which a
        base model holding this effect fixes the value (the diagnosis searches the others).
        Default: every joint."""
        return np.ones(_joints(base), dtype=bool)

    def merge(self, base: EffectParams, delta: EffectParams) -> EffectParams | None:
        """The base model's parameters extended by a fitted change (None: the effect cancels).
        Default: every parameter adds up."""
        return {k: base[k] + v for k, v in delta.items()}
