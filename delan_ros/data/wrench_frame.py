"""The wrench's ``header.frame_id``: bring a sensed wrench into the CONTRACT frame (tool0).

CONTRACT section 2 wants the environment's wrench on the flange in tool0 axes, moment about the tool0
origin. The UR driver's ``force_torque_sensor_broadcaster`` may publish it in ``tool0_controller``
(the TCP: TCP axes, moment about the TCP). With the TCP offset ``(p, R)`` (the TCP pose in tool0, UR
pose ``[x, y, z, rx, ry, rz]`` as the pendant / ``get_tcp_offset()`` give it, metres and rotation
vector) the same wrench in tool0 is ``f0 = R f``, ``m0 = R m + p x f0``. The offset comes from the
``tcp_offset`` parameter or from the driver's TCP pose against the flange forward kinematics
(:func:`tcp_offset_from_pose`). Any other frame is refused.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from delan_ros import topics as T
from delan_ros.data import frames

TCP_FRAME = "tool0_controller"
FLANGE_FRAMES = (T.TOOL_FRAME, "")  # "" : an unnamed frame is read as tool0, as CONTRACT says


class UnknownFrameError(ValueError):
    """A wrench in a frame this module cannot bring into tool0."""


def wrench_tcp_to_tool0(wrench: np.ndarray, tcp_offset: Sequence[float] | np.ndarray) -> np.ndarray:
    """Wrench(es) (6,) or (N, 6) in the TCP frame (moment about the TCP) -> tool0 (moment about it)."""
    off = np.asarray(tcp_offset, dtype=float).reshape(6)
    rot = frames.rotvec_to_matrix(off[3:])
    w = np.asarray(wrench, dtype=float)
    flat = w.reshape(-1, 6)
    force = flat[:, :3] @ rot.T
    moment = flat[:, 3:] @ rot.T + np.cross(off[:3], force)
    return np.hstack([force, moment]).reshape(w.shape)


def tcp_offset_from_pose(tool0_position: np.ndarray, tool0_rotation: np.ndarray,
                         tcp_position: np.ndarray, tcp_quaternion: np.ndarray) -> np.ndarray:
    """The TCP offset [x, y, z, rx, ry, rz] in tool0 from TCP poses (positions, quaternions
    [qx, qy, qz, qw], in base) and tool0 poses (forward kinematics) at the same instants: one
    sample ((3,), (3, 3), (3,), (4,)) or N (:func:`~delan_ros.data.frames.estimate_tcp_offset`)."""
    return frames.estimate_tcp_offset(tool0_position, tool0_rotation, tcp_position,
                                      frames.quaternion_to_matrix(tcp_quaternion))


def frames_from_params(params: Mapping[str, Any]) -> "WrenchFrames":
    """The estimator parameters ``tcp_offset`` (all zeros: not set) and ``tf_prefix``."""
    offset = [float(v) for v in params.get("tcp_offset", ())]
    return WrenchFrames(offset if any(offset) else None, tf_prefix=str(params.get("tf_prefix", "")))


class WrenchFrames:
    """Wrenches by ``header.frame_id`` -> tool0 (``tf_prefix`` stripped from the frame name)."""

    def __init__(self, tcp_offset: Sequence[float] | np.ndarray | None = None, tf_prefix: str = "") -> None:
        self.tf_prefix = tf_prefix
        self.tcp_offset: np.ndarray | None = None
        if tcp_offset is not None:
            self.set_tcp_offset(tcp_offset)

    def set_tcp_offset(self, tcp_offset: Sequence[float] | np.ndarray) -> None:
        """TCP pose in tool0 [x, y, z, rx, ry, rz] (metres, rotation vector)."""
        off = np.asarray(tcp_offset, dtype=float).reshape(-1)
        if off.shape != (6,) or not np.all(np.isfinite(off)):
            raise ValueError(f"tcp_offset needs 6 finite numbers [x, y, z, rx, ry, rz], got "
                             f"{list(tcp_offset)}")
        self.tcp_offset = off

    def frame(self, frame_id: str) -> str:
        """The frame name without the tf prefix (``ur_tool0_controller`` -> ``tool0_controller``)."""
        if self.tf_prefix and frame_id.startswith(self.tf_prefix):
            return frame_id[len(self.tf_prefix):]
        return frame_id

    def to_tool0(self, frame_id: str, wrench: np.ndarray) -> np.ndarray:
        """``wrench`` [fx, fy, fz, mx, my, mz] given in ``frame_id``, in tool0.

        Raises:
            UnknownFrameError: a frame other than tool0 / tool0_controller, or tool0_controller
                before a TCP offset is known.
        """
        name = self.frame(frame_id)
        if name in FLANGE_FRAMES:
            return np.asarray(wrench, dtype=float)
        if name == TCP_FRAME:
            if self.tcp_offset is None:
                raise UnknownFrameError(f"wrench in '{frame_id}' (the TCP) but no TCP offset yet: "
                                        "set tcp_offset [x, y, z, rx, ry, rz] or publish the TCP "
                                        "pose; message dropped")
            return wrench_tcp_to_tool0(wrench, self.tcp_offset)
        raise UnknownFrameError(f"wrench in unknown frame '{frame_id}' (accepted: "
                                f"{T.TOOL_FRAME}, {TCP_FRAME}); message dropped")
