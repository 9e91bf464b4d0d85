"""Params overlays: the extended model (nominal + effects of the catalogue) as a YAML file.

An overlay names its robot and holds catalogue effects with their parameters, so the simulator
(:func:`delan_ros.sim.effects.apply_effects`) and the learned models (as a prior) can use it::

    robot: ur10e
    effects:
      viscous_friction: {b: [12.1, 11.4, 6.2, 1.9, 1.8, 1.7]}
      payload: {mass: 2.7, com: [0.0, 0.0, 0.05], inertia: [0, 0, 0, 0, 0, 0]}
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import yaml

from delan_ros.data.outputs import write_text_atomic
from delan_ros.sim.catalogue import Catalogue
from delan_ros.sim.effects import EFFECTS, Effects, EffectsLike, as_effects

HEADER = ("# delan_ros params overlay: nominal model of params/{robot}.yaml + the effects below\n"
          "# (CONTRACT section 6 catalogue; usable with delan_ros.sim.effects.apply_effects).\n")


@dataclass(frozen=True)
class Overlay:
    """An overlay file read: the robot it names (None: a bare effects mapping) and its effects."""

    robot: str | None
    effects: Effects
    residual_spread: dict[str, Any] | None = None  # `delan calibrate`'s section (estimation/calibrate.py)


def read_overlay(path: str | Path, robot: str | None = None, catalogue: Catalogue | None = None
                 ) -> Overlay:
    """The overlay file, effects validated (against ``catalogue``, default the built-in one);
    ``robot`` (if given) must match the overlay's robot.

    A bare mapping effect name -> parameters (the ``delan simulate --effects`` file) is accepted too.

    Raises:
        ValueError: not an overlay, another robot, unknown effect or bad parameters.
    """
    path = Path(path)
    try:
        with open(path, encoding="utf-8") as stream:
            raw = yaml.safe_load(stream)
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: not valid YAML ({error})") from error
    names = set(EFFECTS if catalogue is None else catalogue.names)
    if isinstance(raw, dict) and raw and "effects" not in raw and set(raw) <= names:
        raw = {"effects": raw}  # a bare effects mapping, as `delan simulate --effects` reads
    if not isinstance(raw, dict) or not isinstance(raw.get("effects", {}), dict):
        raise ValueError(f"{path}: not a params overlay (expected a mapping with 'effects')")
    name = raw.get("robot")
    if robot is not None and name is not None and str(name) != str(robot) \
            and Path(str(robot)).stem != str(name):
        raise ValueError(f"{path}: overlay is for robot '{name}', not '{robot}'")
    try:
        effects = Effects.from_dict(raw.get("effects") or {}, catalogue)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error
    spread = raw.get("residual_spread")
    return Overlay(None if name is None else str(name), effects,
                   spread if isinstance(spread, dict) else None)


def load_overlay(path: str | Path, robot: str | None = None, catalogue: Catalogue | None = None
                 ) -> Effects:
    """The effects of an overlay file (:func:`read_overlay`)."""
    return read_overlay(path, robot, catalogue).effects


def _rounded(x: Any, digits: int = 7) -> Any:
    """Floats to ``digits`` significant digits (readable files, far below any fitting error)."""
    if isinstance(x, dict):
        return {k: _rounded(v, digits) for k, v in x.items()}
    if isinstance(x, list):
        return [_rounded(v, digits) for v in x]
    if isinstance(x, float):
        return float(f"{x:.{digits}g}")
    return x


def write_overlay(path: str | Path, robot: str, effects: EffectsLike,
                  provenance: Mapping[str, Any] | None = None) -> Path:
    """Write ``effects`` (catalogue form) as an overlay for ``robot``; returns the path."""
    path = Path(path)
    doc: dict[str, Any] = {"robot": robot, "effects": _rounded(as_effects(effects).to_dict())}
    if provenance:
        doc["diagnose"] = dict(provenance)
    text = HEADER.format(robot=robot) + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None,
                                                       width=110)
    return write_text_atomic(path, text)
