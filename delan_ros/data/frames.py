"""Frame conversions of RTDE data: rotation vectors, quaternions and wrenches (batch; rotations by
scipy's ``Rotation``, vectorised), and the TCP-offset estimator.

UR's ``actual_TCP_force`` is the external wrench acting on the robot at the TCP (payload-compensated),
expressed in the base frame: force [N] and torque about the TCP [N m]. The CONTRACT wrench is the
wrench exerted by the environment on the flange in tool0. Both are the environment's wrench on the
robot (no sign change); the torque is moved from the TCP to the flange origin
(:func:`shift_wrench_point`) and both parts are rotated into tool0: ``F_tool0 = R^T F_base``, R the
tool0 orientation in base. ``actual_TCP_pose`` / ``actual_TCP_speed`` are the TCP's; with a TCP
offset (UR's ``set_tcp`` pose, in tool0) :func:`tcp_to_tool0` recovers the flange pose and
:func:`shift_twist_point` its velocity. ``sign`` is a parameter so that a check against the
currents can flip it in one place.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

WRENCH_SIGN_RTDE = 1.0  # actual_TCP_force is already "environment on robot": no sign flip


def _rows(a: np.ndarray, width: int, what: str) -> tuple[np.ndarray, bool]:
    arr = np.asarray(a, dtype=np.float64)
    single = arr.ndim == 1
    arr = arr.reshape(1, -1) if single else arr
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{what}: expected shape ({width},) or (N, {width}), got {np.shape(a)}")
    return arr, single


def _canonical(quat: np.ndarray) -> np.ndarray:
    """Quaternions [qx, qy, qz, qw] with qw >= 0 (the same rotation)."""
    return quat * np.where(quat[:, 3:] < 0, -1.0, 1.0)


def rotvec_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices from rotation vectors (axis * angle [rad]); (3,) -> (3,3), (N,3) -> (N,3,3)."""
    r, single = _rows(rotvec, 3, "rotvec")
    out = Rotation.from_rotvec(r).as_matrix()
    return out[0] if single else out


def rotvec_to_quaternion(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternions [qx, qy, qz, qw] (qw >= 0) from rotation vectors; (3,) or (N,3)."""
    r, single = _rows(rotvec, 3, "rotvec")
    q = _canonical(Rotation.from_rotvec(r).as_quat())
    return q[0] if single else q


def quaternion_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices from quaternions [qx, qy, qz, qw] (normalised here); (4,) or (N,4)."""
    q, single = _rows(quat, 4, "quaternion")
    if np.any(np.linalg.norm(q, axis=1) < 1e-12):
        raise ValueError("quaternion of zero length")
    out = Rotation.from_quat(q).as_matrix()
    return out[0] if single else out


def quaternion_to_rotvec(quat: np.ndarray) -> np.ndarray:
    """Rotation vectors (angle in [0, pi]) from quaternions [qx, qy, qz, qw]; (4,) or (N,4)."""
    q, single = _rows(quat, 4, "quaternion")
    out = Rotation.from_quat(q).as_rotvec()
    return out[0] if single else out


def rtde_pose_to_pose7(pose6: np.ndarray) -> np.ndarray:
    """RTDE pose [x, y, z, rx, ry, rz] (rotation vector) -> [x, y, z, qx, qy, qz, qw]."""
    p, single = _rows(pose6, 6, "pose")
    out = np.concatenate([p[:, :3], rotvec_to_quaternion(p[:, 3:])], axis=1)
    return out[0] if single else out


def wrench_base_to_tool0(wrench_base: np.ndarray, rot_base_tool0: np.ndarray,
                         sign: float = WRENCH_SIGN_RTDE) -> np.ndarray:
    """Express base-frame wrenches in tool0: ``sign * [R^T f, R^T tau]`` (torque point unchanged).

    Args:
        wrench_base: (6,) or (N, 6) [fx, fy, fz, tx, ty, tz] in base [N, N m].
        rot_base_tool0: (3, 3) or (N, 3, 3) orientation of tool0 in base.
        sign: +1 when the input is already the wrench of the environment on the robot.
    Returns:
        (6,) or (N, 6) wrench in tool0.
    """
    w, single = _rows(wrench_base, 6, "wrench")
    rot = np.asarray(rot_base_tool0, dtype=np.float64).reshape(-1, 3, 3)
    if rot.shape[0] not in (1, w.shape[0]):
        raise ValueError(f"{rot.shape[0]} rotations for {w.shape[0]} wrenches")
    rt = np.swapaxes(rot, 1, 2)
    out = sign * np.concatenate([np.einsum("nij,nj->ni", rt, w[:, :3]),
                                 np.einsum("nij,nj->ni", rt, w[:, 3:])], axis=1)
    return out[0] if single else out


def wrench_tool0_to_base(wrench_tool0: np.ndarray, rot_base_tool0: np.ndarray) -> np.ndarray:
    """Inverse of :func:`wrench_base_to_tool0` with sign +1: ``[R f, R tau]``."""
    w, single = _rows(wrench_tool0, 6, "wrench")
    rot = np.asarray(rot_base_tool0, dtype=np.float64).reshape(-1, 3, 3)
    out = np.concatenate([np.einsum("nij,nj->ni", rot, w[:, :3]),
                          np.einsum("nij,nj->ni", rot, w[:, 3:])], axis=1)
    return out[0] if single else out


def shift_wrench_point(wrench: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Same wrench about another point: ``tau' = tau + r x f``, r = old point - new point (same frame)."""
    w, single = _rows(wrench, 6, "wrench")
    r = np.broadcast_to(np.asarray(r, dtype=np.float64).reshape(-1, 3), (w.shape[0], 3))
    out = np.concatenate([w[:, :3], w[:, 3:] + np.cross(r, w[:, :3])], axis=1)
    return out[0] if single else out


def shift_twist_point(twist: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Velocity of another point of the same body: ``v' = v + w x r``, r = new point - old point."""
    v, single = _rows(twist, 6, "twist")
    r = np.broadcast_to(np.asarray(r, dtype=np.float64).reshape(-1, 3), (v.shape[0], 3))
    out = np.concatenate([v[:, :3] + np.cross(v[:, 3:], r), v[:, 3:]], axis=1)
    return out[0] if single else out


def tcp_to_tool0(p_tcp: np.ndarray, rot_tcp: np.ndarray, tcp_offset: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """tool0 positions (N, 3) and rotations (N, 3, 3) in base from TCP poses and the TCP offset.

    Args:
        p_tcp: (N, 3) TCP positions in base [m]; rot_tcp: (N, 3, 3) TCP orientations.
        tcp_offset: UR TCP pose in tool0 [x, y, z, rx, ry, rz] ([m], rotation vector).
    """
    off = np.asarray(tcp_offset, dtype=np.float64).reshape(6)
    rot_off = rotvec_to_matrix(off[3:])
    rot = np.asarray(rot_tcp, dtype=np.float64).reshape(-1, 3, 3) @ rot_off.T
    pos = np.asarray(p_tcp, dtype=np.float64).reshape(-1, 3) - rot @ off[:3]
    return pos, rot


def matrix_to_rotvec(rot: np.ndarray) -> np.ndarray:
    """Rotation vectors (angle in [0, pi]) of rotation matrices; (3,3) -> (3,), (N,3,3) -> (N,3)."""
    r = np.asarray(rot, dtype=np.float64)
    out = Rotation.from_matrix(r.reshape(-1, 3, 3)).as_rotvec()
    return out[0] if r.ndim == 2 else out


def matrix_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions [qx, qy, qz, qw] (qw >= 0) of rotation matrices; (3,3) or (N,3,3)."""
    r = np.asarray(rot, dtype=np.float64)
    out = _canonical(Rotation.from_matrix(r.reshape(-1, 3, 3)).as_quat())
    return out[0] if r.ndim == 2 else out


def estimate_tcp_offset(tool0_positions: np.ndarray, tool0_rotations: np.ndarray,
                        tcp_positions: np.ndarray, tcp_rotations: np.ndarray) -> np.ndarray:
    """The TCP offset (UR pose of the TCP in tool0) from TCP poses against tool0 poses (forward
    kinematics) of the same instants: the one estimator of the driver, the bridge and the importers.

    Args:
        tool0_positions, tool0_rotations: (N, 3), (N, 3, 3) tool0 in base (one sample: (3,), (3, 3)).
        tcp_positions, tcp_rotations: (N, 3), (N, 3, 3) the TCP in base at the same instants.
    Returns:
        (6,) [x, y, z, rx, ry, rz]: the median position (robust to a stray sample) and the mean
        rotation (scipy's ``Rotation.mean``, the chordal L2 mean: a median of rotation-vector
        components is no rotation average).
    """
    rot0 = np.asarray(tool0_rotations, dtype=np.float64).reshape(-1, 3, 3)
    lever = np.asarray(tcp_positions, dtype=np.float64).reshape(-1, 3) \
        - np.asarray(tool0_positions, dtype=np.float64).reshape(-1, 3)
    pos = np.einsum("nji,nj->ni", rot0, lever)
    rel = np.swapaxes(rot0, 1, 2) @ np.asarray(tcp_rotations, dtype=np.float64).reshape(-1, 3, 3)
    return np.concatenate([np.median(pos, axis=0), Rotation.from_matrix(rel).mean().as_rotvec()])
