"""Robot parameter files (params/<robot>.yaml): a typed, validated view."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from delan_ros.resources import params_path

JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
    "wrist_1_joint", "wrist_2_joint", "wrist_3_joint",
)
KNOWN_ROBOTS: tuple[str, ...] = ("ur3", "ur5", "ur10", "ur3e", "ur5e", "ur10e", "ur16e", "ur20", "ur30")
"""Every UR type the UR ROS 2 driver supports (its `ur_type`), one params/<type>.yaml each."""


@dataclass(frozen=True)
class LinkParams:
    """Inertial parameters of one link in its DH frame."""

    mass: float
    com: np.ndarray  # (3,) [m] in DH frame i
    inertia: np.ndarray  # (6,) [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] about the com [kg m^2]


@dataclass(frozen=True)
class RobotParams:
    """Nominal parameters of a 6-axis UR arm (see params/ur10e.yaml for the conventions)."""

    name: str
    joint_names: tuple[str, ...]
    dh_d: np.ndarray
    dh_a: np.ndarray
    dh_alpha: np.ndarray
    links: tuple[LinkParams, ...]
    gear_ratio: np.ndarray
    drive_gain: np.ndarray
    max_torque: np.ndarray
    max_velocity: np.ndarray
    position_limit: np.ndarray
    rtde_rate_hz: float
    raw: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def torque_constant(self) -> np.ndarray:
        """Motor torque constant k_t = drive_gain / gear_ratio [N m / A]."""
        return self.drive_gain / self.gear_ratio


def _vec(raw: dict[str, Any], key: str, n: int) -> np.ndarray:
    if key not in raw:
        raise ValueError(f"robot parameters: missing '{key}'")
    value = np.asarray(raw[key], dtype=float).reshape(-1)
    if value.shape != (n,) or not np.all(np.isfinite(value)):
        raise ValueError(f"robot parameters: '{key}' must be {n} finite numbers, got {raw[key]!r}")
    return value


def params_from_dict(raw: dict[str, Any]) -> RobotParams:
    """Validate a parsed parameter file and return :class:`RobotParams`."""
    names = tuple(raw.get("joint_names", JOINT_NAMES))
    n = len(names)
    dh = raw.get("dh", {})
    links_raw = raw.get("links", [])
    if len(links_raw) != n:
        raise ValueError(f"robot parameters: {len(links_raw)} links for {n} joints")
    links = []
    for i, link in enumerate(links_raw):
        mass = float(link["mass"])
        if not mass > 0:
            raise ValueError(f"robot parameters: link {i} mass must be positive, got {mass}")
        links.append(LinkParams(mass, _vec(link, "com", 3), _vec(link, "inertia", 6)))
    gear = _vec(raw, "gear_ratio", n)
    gain = _vec(raw, "drive_gain", n)
    if np.any(gain <= 0) or np.any(gear <= 0):
        raise ValueError("robot parameters: gear_ratio and drive_gain must be positive")
    limit = (_vec(raw, "position_limit", n) if "position_limit" in raw
             else np.full(n, 2 * np.pi))
    return RobotParams(
        name=str(raw["name"]), joint_names=names,
        dh_d=_vec(dh, "d", n), dh_a=_vec(dh, "a", n), dh_alpha=_vec(dh, "alpha", n),
        links=tuple(links), gear_ratio=gear, drive_gain=gain,
        max_torque=_vec(raw, "max_torque", n), max_velocity=_vec(raw, "max_velocity", n),
        position_limit=limit, rtde_rate_hz=float(raw.get("rtde_rate_hz", 500)), raw=raw,
    )


def load_robot_params(robot: str | Path) -> RobotParams:
    """Load ``params/<robot>.yaml`` by robot type (one of ``KNOWN_ROBOTS``) or from a file path."""
    path = Path(robot)
    if not (path.suffix in (".yaml", ".yml") and path.exists()):
        if str(robot) not in KNOWN_ROBOTS:
            raise ValueError(f"unknown robot '{robot}': expected one of {', '.join(KNOWN_ROBOTS)} "
                             "or a path to a parameter YAML")
        path = params_path(str(robot))
    try:
        with open(path, encoding="utf-8") as stream:
            raw = yaml.safe_load(stream)
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: not a robot parameter YAML ({_one_line(error)})") from None
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: not a robot parameter mapping")
    try:
        return params_from_dict(raw)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    except (KeyError, TypeError, AttributeError, IndexError) as error:  # a field of the wrong shape
        raise ValueError(f"{path}: robot parameters: bad or missing field "
                         f"({type(error).__name__}: {error})") from None


def as_robot_params(robot: RobotParams | str | Path) -> RobotParams:
    """``robot`` as params: a value (resolved once at the edge, the CLI) passes through; a robot type
    or params YAML is loaded (:func:`load_robot_params`) for callers that still hand down a name."""
    return robot if isinstance(robot, RobotParams) else load_robot_params(robot)


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())
