"""The effect catalogue of CONTRACT section 6 as components: one :class:`Effect` per module.

``COMPONENTS`` maps each name to its component, in catalogue order (also the order terms of one
stage are applied). :func:`register` adds an effect (see ``docs/extending.md``).
"""

from __future__ import annotations

from delan_ros.sim.catalogue.asymmetric_coulomb import AsymmetricCoulomb
from delan_ros.sim.catalogue.base import Effect, EffectParams, ParamSpec, TermInputs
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

__all__ = ["COMPONENTS", "Effect", "EffectParams", "ParamSpec", "TermInputs", "component",
           "register", "unregister", "STAGES"]

#: Order of application (CONTRACT section 6 / :func:`delan_ros.sim.effects.apply_effects`).
STAGES = ("model", "torque", "gain", "current", "timing")

COMPONENTS: dict[str, Effect] = {}


def register(effect: Effect, *, replace: bool = False) -> Effect:
    """Add a catalogue effect (an :class:`Effect` instance); returns it.

    Raises:
        ValueError: no name, an unknown stage or fit, a look-alike that is not registered (itself
            excepted), or a name already taken (unless ``replace``).
    """
    if not effect.name:
        raise ValueError("an effect needs a name")
    if effect.acts_on not in STAGES:
        raise ValueError(f"effect '{effect.name}': acts_on must be one of {STAGES}")
    if effect.fit not in ("linear", "gain", "delay", "given", "none"):
        raise ValueError(f"effect '{effect.name}': unknown fit '{effect.fit}'")
    if effect.name in COMPONENTS and not replace:
        raise ValueError(f"effect '{effect.name}' is already registered")
    COMPONENTS[effect.name] = effect
    return effect


def unregister(name: str) -> None:
    """Remove a registered effect (tests of toy effects)."""
    COMPONENTS.pop(name, None)


def component(name: str) -> Effect:
    """The component of effect ``name``.

    Raises:
        ValueError: unknown effect.
    """
    try:
        return COMPONENTS[name]
    except KeyError:
        raise ValueError(f"unknown effect '{name}': expected one of {', '.join(COMPONENTS)}") from None


for _cls in (ViscousFriction, CoulombFriction, AsymmetricCoulomb, Stribeck, RotorInertia, Payload,
             DriveGainError, CurrentOffset, ExternalWrench, TimeDelay, GravityTilt, FrictionMemory):
    register(_cls())
