"""RTDE <-> CONTRACT frame conversions: round trips and the TCP offset against the robot model."""

from __future__ import annotations

import numpy as np

from delan_ros.robot import load_robot
from delan_ros.rtde import convert


def _tool0_states(n: int = 20, seed: int = 1):
    robot = load_robot("ur10e")
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2, 2, (n, 6))
    qd = rng.uniform(-1, 1, (n, 6))
    tool0 = robot.pose_batch(q)
    pos, rot = tool0.position, tool0.rotation
    from scipy.spatial.transform import Rotation

    pose7 = np.hstack([pos, Rotation.from_matrix(rot).as_quat()])
    twist = np.einsum("nij,nj->ni", robot.jacobian_batch(q), qd)
    return robot, q, qd, pose7, rot, twist


def _same_rotation(qa: np.ndarray, qb: np.ndarray) -> None:
    np.testing.assert_allclose(np.abs(np.sum(qa * qb, axis=1)), 1.0, atol=1e-12)


def test_round_trip_without_offset() -> None:
    _, _, _, pose7, _, _ = _tool0_states()
    wrench = np.random.default_rng(2).normal(size=(len(pose7), 6))
    pose6 = convert.rtde_tcp_pose(pose7)
    back = convert.tool0_pose(pose6)
    np.testing.assert_allclose(back[:, :3], pose7[:, :3])
    _same_rotation(back[:, 3:], pose7[:, 3:])
    np.testing.assert_allclose(convert.tool0_wrench(convert.rtde_tcp_force(wrench, pose7), pose6),
                               wrench, atol=1e-12)


def test_tcp_offset_recovers_tool0_pose_twist_and_wrench() -> None:
    robot, q, qd, pose7, rot, twist = _tool0_states()
    offset = np.array([0.01, -0.02, 0.17, 0.1, -0.2, 0.3])  # a tool: TCP in tool0
    from scipy.spatial.transform import Rotation

    r_off = Rotation.from_rotvec(offset[3:]).as_matrix()
    lever = np.einsum("nij,j->ni", rot, offset[:3])  # tool0 -> TCP in base
    tcp_pose = np.hstack([pose7[:, :3] + lever, Rotation.from_matrix(rot @ r_off).as_rotvec()])
    tcp_speed = np.hstack([twist[:, :3] + np.cross(twist[:, 3:], lever), twist[:, 3:]])
    back = convert.tool0_pose(tcp_pose, offset)
    np.testing.assert_allclose(back[:, :3], pose7[:, :3], atol=1e-12)
    _same_rotation(back[:, 3:], pose7[:, 3:])
    np.testing.assert_allclose(convert.tool0_twist(tcp_speed, tcp_pose, offset), twist, atol=1e-12)
    # a force at the TCP: the same joint torques whether expressed at the TCP or at tool0
    f_base = np.random.default_rng(3).normal(size=(len(q), 3)) * 10
    tcp_force = np.hstack([f_base, np.zeros_like(f_base)])  # pure force at the TCP point
    w_tool0 = convert.tool0_wrench(tcp_force, tcp_pose, offset)
    jac = robot.jacobian_batch(q)
    tau_tcp = np.einsum("nji,nj->ni", jac[:, :3], f_base) + np.einsum(
        "nji,nj->ni", jac[:, 3:], np.cross(lever, f_base))
    np.testing.assert_allclose(robot.wrench_torque_batch(q, w_tool0), tau_tcp, atol=1e-9)
