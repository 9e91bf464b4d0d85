"""Frames: rotation vectors, quaternions and the base -> tool0 wrench against Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from delan_ros.data.frames import (estimate_tcp_offset, matrix_to_quaternion, matrix_to_rotvec,
                                   quaternion_to_matrix, quaternion_to_rotvec, rotvec_to_matrix,
                                   rotvec_to_quaternion,
                                   rtde_pose_to_pose7, wrench_base_to_tool0, wrench_tool0_to_base)
from delan_ros.robot import load_robot


def test_rotvec_matches_pinocchio_exp() -> None:
    rng = np.random.default_rng(0)
    vecs = np.vstack([rng.normal(size=(20, 3)), np.zeros((1, 3)), [[np.pi, 0, 0]], [[1e-10, 0, 0]]])
    mats = rotvec_to_matrix(vecs)
    quats = rotvec_to_quaternion(vecs)
    for v, m, q in zip(vecs, mats, quats):
        assert np.allclose(m, pin.exp3(v), atol=1e-12)
        assert np.allclose(quaternion_to_matrix(q), m, atol=1e-12)
        assert q[3] >= 0 and np.isclose(np.linalg.norm(q), 1.0)
    np.testing.assert_allclose(rotvec_to_matrix(quaternion_to_rotvec(quats)), mats, atol=1e-12)
    assert rotvec_to_matrix(vecs[0]).shape == (3, 3)
    assert rtde_pose_to_pose7(np.r_[1, 2, 3, vecs[0]]).shape == (7,)


def test_matrix_conversions_match_pinocchio_log3_and_quaternion() -> None:
    rng = np.random.default_rng(2)
    vecs = np.vstack([rng.normal(size=(20, 3)), np.zeros((1, 3)), [[1e-10, 0, 0]], [[0, 3.1, 0]]])
    mats = np.stack([pin.exp3(v) for v in vecs])
    rotvecs, quats = matrix_to_rotvec(mats), matrix_to_quaternion(mats)
    assert rotvecs.shape == (len(vecs), 3) and matrix_to_rotvec(mats[0]).shape == (3,)
    for m, v, q in zip(mats, rotvecs, quats):
        np.testing.assert_allclose(v, pin.log3(m), atol=1e-12)
        coeffs = pin.Quaternion(m).coeffs()
        np.testing.assert_allclose(q, coeffs * np.sign(coeffs[3]), atol=1e-12)
        assert q[3] >= 0
    np.testing.assert_allclose(matrix_to_quaternion(mats[3]), quats[3])


def test_tcp_offset_estimate_averages_rotations_across_the_half_turn() -> None:
    """A TCP turned half a turn about z: the samples' rotation vectors come out as +pi z and -pi z; their
    mean rotation is the offset (a median of the vector components would be no rotation at all)."""
    robot = load_robot("ur10e")
    rng = np.random.default_rng(3)
    offset = np.array([0.01, -0.02, 0.17, 0.0, 0.0, np.pi])
    q = rng.uniform(-2, 2, (40, 6))
    tool0 = robot.pose_batch(q)
    p0, r0 = tool0.position, tool0.rotation
    wobble = rotvec_to_matrix(rng.normal(scale=1e-3, size=(40, 3)))  # sensor noise on the TCP pose
    r_tcp = r0 @ rotvec_to_matrix(offset[3:]) @ wobble
    p_tcp = p0 + r0 @ offset[:3] + rng.normal(scale=1e-4, size=(40, 3))
    p_tcp[0] += 0.5  # one stray sample: the median position ignores it
    assert np.ptp(np.sign(matrix_to_rotvec(r_tcp)[:, 2])) == 2  # both signs occur
    est = estimate_tcp_offset(p0, r0, p_tcp, r_tcp)
    np.testing.assert_allclose(est[:3], offset[:3], atol=1e-4)
    np.testing.assert_allclose(rotvec_to_matrix(est[3:]), rotvec_to_matrix(offset[3:]), atol=1e-3)
    one = estimate_tcp_offset(p0[1], r0[1], p_tcp[1], r_tcp[1])  # one sample: that sample's offset
    np.testing.assert_allclose(rotvec_to_matrix(one[3:]), r0[1].T @ r_tcp[1], atol=1e-12)


def test_wrench_frames_are_inverse_and_torque_invariant() -> None:
    """J_base^T F_base equals the model's J^T F for the tool0 wrench (the CONTRACT convention)."""
    robot = load_robot("ur10e")
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-2, 2, 6)
        rot = robot.fk(q).rotation
        f_base = rng.normal(size=6) * 20
        f_tool = wrench_base_to_tool0(f_base, rot)
        assert np.allclose(wrench_tool0_to_base(f_tool, rot), f_base)
        assert np.allclose(robot.jacobian(q).T @ f_base, robot.wrench_torque(q, f_tool), atol=1e-9)
    assert np.allclose(wrench_base_to_tool0(f_base, rot, sign=-1.0), -f_tool)


def test_shape_errors() -> None:
    with pytest.raises(ValueError, match="expected shape"):
        rotvec_to_matrix(np.zeros(4))
    with pytest.raises(ValueError, match="2 rotations for 3 wrenches"):
        wrench_base_to_tool0(np.zeros((3, 6)), np.stack([np.eye(3)] * 2))
    with pytest.raises(ValueError, match="zero length"):
        quaternion_to_matrix(np.zeros(4))
