"""RTDE units and frames <-> CONTRACT section 2.

RTDE (UR e-Series): ``actual_TCP_pose`` = TCP position [m] + rotation vector [rad] in the base frame;
``actual_TCP_speed`` = TCP linear [m/s] and angular [rad/s] velocity in base; ``actual_TCP_force`` =
payload-compensated wrench in base axes with the moment about the TCP, exerted BY the environment ON
the robot (sign checked on ../shared/data/ur5e_ft_real: docs/rtde.md,
test/rtde/test_rtde_wrench_sign.py).
CONTRACT: tool0 pose as [x, y, z, qx, qy, qz, qw] in ``base``, tool0-origin twist in base, and the
environment's wrench on the flange in tool0 axes with the moment about the tool0 origin. The TCP is
tool0 unless the controller has a TCP offset (``tcp_offset``: the UR pose [x, y, z, rx, ry, rz] of the
TCP in tool0, as set by ``set_tcp``).
"""

from __future__ import annotations

import numpy as np

from delan_ros.data import frames


def _offset(tcp_offset: np.ndarray | None) -> tuple[np.ndarray, np.ndarray] | None:
    """(position, rotation) of the TCP in tool0, or None when the TCP is tool0."""
    if tcp_offset is None:
        return None
    off = np.asarray(tcp_offset, dtype=float).reshape(6)
    if not np.any(off):
        return None
    return off[:3], frames.rotvec_to_matrix(off[3:])


def _tool0(tcp_pose: np.ndarray, tcp_offset: np.ndarray | None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """tool0 positions (N, 3), rotations (N, 3, 3) and the tool0 -> TCP levers in base (N, 3)."""
    tcp_pose = np.atleast_2d(np.asarray(tcp_pose, dtype=float))
    rot_tcp = frames.rotvec_to_matrix(tcp_pose[:, 3:]).reshape(-1, 3, 3)
    off = _offset(tcp_offset)
    if off is None:
        return tcp_pose[:, :3], rot_tcp, np.zeros((tcp_pose.shape[0], 3))
    p_off, r_off = off
    rot_tool = rot_tcp @ r_off.T
    lever = np.einsum("nij,j->ni", rot_tool, p_off)
    return tcp_pose[:, :3] - lever, rot_tool, lever


def tool0_pose(tcp_pose: np.ndarray, tcp_offset: np.ndarray | None = None) -> np.ndarray:
    """CONTRACT tool0 poses (N, 7) [x, y, z, qx, qy, qz, qw] from RTDE TCP poses (N, 6)."""
    tcp_pose = np.atleast_2d(np.asarray(tcp_pose, dtype=float))
    if _offset(tcp_offset) is None:
        return frames.rtde_pose_to_pose7(tcp_pose)
    pos, rot, _ = _tool0(tcp_pose, tcp_offset)
    return np.hstack([pos, frames.matrix_to_quaternion(rot)])


def tool0_twist(tcp_speed: np.ndarray, tcp_pose: np.ndarray,
                tcp_offset: np.ndarray | None = None) -> np.ndarray:
    """tool0-origin twists (N, 6) [v, omega] in base from RTDE TCP speeds and poses (N, 6)."""
    tcp_speed = np.atleast_2d(np.asarray(tcp_speed, dtype=float))
    if _offset(tcp_offset) is None:
        return tcp_speed.copy()
    _, _, lever = _tool0(tcp_pose, tcp_offset)
    return np.hstack([tcp_speed[:, :3] - np.cross(tcp_speed[:, 3:], lever), tcp_speed[:, 3:]])


def tool0_wrench(tcp_force: np.ndarray, tcp_pose: np.ndarray,
                 tcp_offset: np.ndarray | None = None) -> np.ndarray:
    """CONTRACT wrenches (N, 6): environment on the flange, tool0 axes, moment about tool0.

    Args:
        tcp_force: RTDE ``actual_TCP_force`` (N, 6) [N, N m], base axes, moment about the TCP.
        tcp_pose: RTDE ``actual_TCP_pose`` (N, 6) of the same samples.
        tcp_offset: TCP in tool0 as a UR pose (None or zeros: the TCP is tool0).
    """
    tcp_force = np.atleast_2d(np.asarray(tcp_force, dtype=float))
    _, rot, lever = _tool0(tcp_pose, tcp_offset)
    if _offset(tcp_offset) is not None:  # moment about the tool0 origin
        tcp_force = np.hstack([tcp_force[:, :3], tcp_force[:, 3:] + np.cross(lever, tcp_force[:, :3])])
    return frames.wrench_base_to_tool0(tcp_force, rot)


def rtde_tcp_pose(pose7: np.ndarray) -> np.ndarray:
    """RTDE ``actual_TCP_pose`` (N, 6) of tool0 poses (N, 7) (TCP = tool0)."""
    pose7 = np.atleast_2d(np.asarray(pose7, dtype=float))
    return np.hstack([pose7[:, :3], frames.quaternion_to_rotvec(pose7[:, 3:])])


def rtde_tcp_force(wrench_tool0: np.ndarray, pose7: np.ndarray) -> np.ndarray:
    """RTDE ``actual_TCP_force`` (N, 6) of CONTRACT wrenches (TCP = tool0)."""
    pose7 = np.atleast_2d(np.asarray(pose7, dtype=float))
    return frames.wrench_tool0_to_base(np.atleast_2d(np.asarray(wrench_tool0, dtype=float)),
                                       frames.quaternion_to_matrix(pose7[:, 3:]))
