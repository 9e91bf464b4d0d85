"""The effect catalogue of CONTRACT section 6 as components: one :class:`Effect` per module.

:class:`Catalogue` is an immutable, ordered set of components (the order is the order terms of one
stage are applied); :data:`CATALOGUE` is the default one, built from the modules of this package. A
test or an extension builds its own with :meth:`Catalogue.with_effect` (see ``docs/extending.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator

from delan_ros.sim.catalogue.asymmetric_coulomb import AsymmetricCoulomb
from delan_ros.sim.catalogue.base import (FITS, STAGES, Effect, EffectParams, FitContext, FittedChange,
                                          Pair, ParamSpec, TermInputs)
from delan_ros.sim.catalogue.coulomb_friction import CoulombFriction
from delan_ros.sim.catalogue.current_offset import CurrentOffset
from delan_ros.sim.catalogue.drive_gain_error import DriveGainError
from delan_ros.sim.catalogue.external_wrench import ExternalWrench
from delan_ros.sim.catalogue.friction_memory import FrictionMemory
from delan_ros.sim.catalogue.gravity_tilt import GravityTilt
from delan_ros.sim.catalogue.payload import Payload
from delan_ros.sim.catalogue.rotor_inertia import RotorInertia
from delan_ros.sim.catalogue.stribeck import Stribeck
from delan_ros.sim.catalogue.time_delay import TimeDelay
from delan_ros.sim.catalogue.viscous_friction import ViscousFriction

__all__ = ["CATALOGUE", "Catalogue", "Effect", "EffectParams", "FitContext", "FittedChange", "Pair",
           "ParamSpec", "TermInputs", "STAGES"]


@dataclass(frozen=True)
class Catalogue:
    """An ordered, immutable set of catalogue components (:class:`Effect` instances).

    Raises (on construction):
        ValueError: a component without a name, an unknown stage or fit, or a name twice.
    """

    components: tuple[Effect, ...]
    _by_name: dict[str, Effect] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        by_name: dict[str, Effect] = {}
        for effect in self.components:
            if not effect.name:
                raise ValueError("an effect needs a name")
            if effect.acts_on not in STAGES:
                raise ValueError(f"effect '{effect.name}': acts_on must be one of {STAGES}")
            if effect.fit not in FITS:
                raise ValueError(f"effect '{effect.name}': unknown fit '{effect.fit}'")
            if effect.name in by_name:
                raise ValueError(f"effect '{effect.name}' is already registered")
            by_name[effect.name] = effect
        object.__setattr__(self, "_by_name", by_name)

    def with_effect(self, effect: Effect, *, replace: bool = False) -> Catalogue:
        """A new catalogue with ``effect`` appended (``replace``: in place of one of its name)."""
        if replace and effect.name in self._by_name:
            return Catalogue(tuple(effect if c.name == effect.name else c for c in self.components))
        return Catalogue(self.components + (effect,))

    def __reduce__(self) -> tuple:
        # the default catalogue unpickles as itself (one set of built-in components per process)
        if self is CATALOGUE:
            return (_default, ())
        return (Catalogue, (self.components,))

    @property
    def names(self) -> tuple[str, ...]:
        """The effect names, in catalogue order."""
        return tuple(self._by_name)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __iter__(self) -> Iterator[Effect]:
        return iter(self.components)

    def __len__(self) -> int:
        return len(self.components)

    def component(self, name: str) -> Effect:
        """The component of effect ``name``.

        Raises:
            ValueError: unknown effect.
        """
        try:
            return self._by_name[name]
        except KeyError:
            raise ValueError(f"unknown effect '{name}': expected one of "
                             f"{', '.join(self._by_name)}") from None

    def in_stage(self, stage: str) -> tuple[Effect, ...]:
        """The components acting at ``stage``, in catalogue order."""
        return tuple(c for c in self.components if c.acts_on == stage)

    def wrench_terms(self) -> tuple[Effect, ...]:
        """The components whose torque is the recorded environment wrench (no parameter)."""
        return tuple(c for c in self.components if c.wrench_term)

    # -- candidates tried together (the diagnosis) -------------------------------------------
    def pairs(self) -> tuple[str, ...]:
        """Candidate names ``a+b`` of the pairs the components declare (both registered)."""
        return tuple(f"{c.name}+{c.pair.partner}" for c in self.components
                     if c.pair is not None and c.pair.partner in self._by_name)

    def lookalikes(self, name: str) -> tuple[str, ...]:
        """Look-alikes of a candidate (an effect or a declared pair ``a+b``): registered effects
        whose signature resembles its own.

        Raises:
            ValueError: ``name`` is neither a registered effect nor a declared pair.
        """
        first, plus, _ = name.partition("+")
        if plus and name in self.pairs():
            pair = self.component(first).pair
            if pair is not None:
                return tuple(alt for alt in pair.lookalikes if alt in self._by_name)
        return tuple(alt for alt in self.component(name).lookalikes if alt in self._by_name)

    def hint(self, a: str, b: str) -> str | None:
        """What recording tells effects ``a`` and ``b`` apart (declared by either), or None."""
        for one, other in ((a, b), (b, a)):
            if one in self._by_name:
                text = self._by_name[one].tell_apart.get(other)
                if text is not None:
                    return text
        return None


#: The default catalogue: the CONTRACT section 6 effects, in the order of application.
CATALOGUE = Catalogue((ViscousFriction(), CoulombFriction(), AsymmetricCoulomb(), Stribeck(),
                       RotorInertia(), Payload(), DriveGainError(), CurrentOffset(), ExternalWrench(),
                       TimeDelay(), GravityTilt(), FrictionMemory()))


def _default() -> Catalogue:
    """The default catalogue (what a pickled :data:`CATALOGUE` reads back as)."""
    return CATALOGUE
