"""A time-aligned recording of one robot: the arrays every other part of the project works on."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from delan_ros.robot.params import JOINT_NAMES


class RecordingError(ValueError):
    """A recording (bag, CSV, arrays) is unusable; the message says what and where."""


@dataclass
class Recording:
    """Time-aligned samples of one robot, joints in CONTRACT order (shoulder_pan ... wrist_3).

    Attributes:
        stamps: (N,) int64 header stamps [ns], strictly increasing.
        q, qd: (N, 6) joint positions [rad] and velocities [rad/s].
        current: (N, 6) measured motor currents [A].
        wrench: (N, 6) environment wrench on the flange in tool0 [N, N m], or None.
        tcp_pose: (N, 7) tool0 pose in base [x, y, z, qx, qy, qz, qw], or None.
        tcp_twist: (N, 6) tool0 linear and angular velocity in base, or None.
        extras: further (N, k) arrays by name (e.g. target_current), kept through bags when possible.
        meta: free-form provenance (source file, robot, dropped rows, ...).
        bag_metadata: string pairs stored in the bag (BagWriter ``metadata``; e.g. the robot type).
    """

    stamps: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    current: np.ndarray
    wrench: np.ndarray | None = None
    tcp_pose: np.ndarray | None = None
    tcp_twist: np.ndarray | None = None
    joint_names: tuple[str, ...] = JOINT_NAMES
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    bag_metadata: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate()

    def __len__(self) -> int:
        return int(self.stamps.shape[0])

    @property
    def t(self) -> np.ndarray:
        """Time [s] since the first sample."""
        return (self.stamps - self.stamps[0]) * 1e-9 if len(self) else np.zeros(0)

    def validate(self) -> None:
        """Raise :class:`RecordingError` on wrong shapes, non-finite values or bad stamps."""
        n = self.stamps.shape[0]
        dof = len(self.joint_names)
        if self.stamps.ndim != 1:
            raise RecordingError("stamps must be one-dimensional")
        for name in ("q", "qd", "current", "wrench", "tcp_pose", "tcp_twist"):
            value = getattr(self, name)
            if value is None:
                continue
            width = {"q": dof, "qd": dof, "current": dof, "tcp_pose": 7}.get(name, 6)
            if value.shape != (n, width):
                raise RecordingError(f"{name} has shape {value.shape}, expected ({n}, {width})")
            bad = ~np.isfinite(value)
            if bad.any():
                row = int(np.argwhere(bad)[0][0])
                raise RecordingError(f"{name} has non-finite values (first at sample {row})")
        for name, value in self.extras.items():
            if value.shape[0] != n:
                raise RecordingError(f"extra '{name}' has {value.shape[0]} rows, expected {n}")
        if n > 1:
            steps = np.diff(self.stamps)
            if np.any(steps <= 0):
                k = int(np.argwhere(steps <= 0)[0][0])
                kind = "duplicate" if steps[k] == 0 else "non-monotonic"
                raise RecordingError(f"{kind} stamps at sample {k + 1} "
                                     f"({self.stamps[k]} -> {self.stamps[k + 1]} ns)")

    def slice(self, start: int, stop: int) -> "Recording":
        """Samples [start, stop) as a new recording."""
        def cut(a: Any) -> Any:  # an array, or None for a signal not recorded
            return None if a is None else a[start:stop].copy()
        return replace(self, stamps=self.stamps[start:stop].copy(), q=cut(self.q), qd=cut(self.qd),
                       current=cut(self.current), wrench=cut(self.wrench),
                       tcp_pose=cut(self.tcp_pose), tcp_twist=cut(self.tcp_twist),
                       extras={k: v[start:stop].copy() for k, v in self.extras.items()},
                       meta=dict(self.meta), bag_metadata=dict(self.bag_metadata))

    @property
    def rate_hz(self) -> float:
        """Median sample rate [Hz]."""
        if len(self) < 2:
            return float("nan")
        return float(1e9 / np.median(np.diff(self.stamps)))
