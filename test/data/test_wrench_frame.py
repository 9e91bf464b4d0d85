"""The wrench's header.frame_id: tool0 as it is, tool0_controller (the TCP, moment about the TCP)
moved to the flange with the TCP offset, anything else refused. Checked against Pinocchio: a TCP
frame added to the model, and the joint torques J^T F the wrench causes (virtual work) must be the
same whether it is applied at the TCP or, transformed, at tool0."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from delan_ros.data.wrench_frame import (UnknownFrameError, WrenchFrames, tcp_offset_from_pose,
                                               wrench_tcp_to_tool0)
from delan_ros.robot.model import load_robot

OFFSET = np.array([0.02, -0.03, 0.18, 0.3, -0.5, 1.1])  # UR pose of the TCP in tool0 [m, rad]


def _with_tcp_frame(robot, offset):
    model = robot.model.copy()
    tool0 = model.frames[robot.tool0_id]
    placement = tool0.placement * pin.SE3(pin.exp3(offset[3:]), offset[:3])
    tcp = model.addFrame(pin.Frame("tcp", tool0.parentJoint, robot.tool0_id, placement,
                                   pin.FrameType.OP_FRAME))
    return model, model.createData(), tcp


def test_tcp_wrench_gives_the_same_joint_torques_at_tool0() -> None:
    robot = load_robot("ur10e")
    model, data, tcp = _with_tcp_frame(robot, OFFSET)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 6)
        w_tcp = rng.normal(0, 20, 6)
        j_tcp = pin.computeFrameJacobian(model, data, q, tcp, pin.ReferenceFrame.LOCAL)
        j_tool0 = pin.computeFrameJacobian(model, data, q, robot.tool0_id, pin.ReferenceFrame.LOCAL)
        w0 = wrench_tcp_to_tool0(w_tcp, OFFSET)
        np.testing.assert_allclose(j_tool0.T @ w0, j_tcp.T @ w_tcp, atol=1e-9)
        # and the project's own J^T F of a tool0 wrench agrees
        np.testing.assert_allclose(robot.wrench_torque(q, w0), j_tcp.T @ w_tcp, atol=1e-9)
    # batch form = row by row; Pinocchio's force action of the same placement
    batch = rng.normal(0, 5, (4, 6))
    rows = np.array([wrench_tcp_to_tool0(w, OFFSET) for w in batch])
    np.testing.assert_allclose(wrench_tcp_to_tool0(batch, OFFSET), rows, atol=1e-12)
    m = pin.SE3(pin.exp3(OFFSET[3:]), OFFSET[:3])
    np.testing.assert_allclose(rows[0], m.act(pin.Force(batch[0])).vector, atol=1e-12)


def test_tcp_offset_from_the_driver_pose_and_flange_fk() -> None:
    robot = load_robot("ur10e")
    model, data, tcp = _with_tcp_frame(robot, OFFSET)
    q = np.array([0.3, -1.2, 1.4, -0.6, 1.2, 0.4])
    pin.framesForwardKinematics(model, data, q)
    pose = data.oMf[tcp]
    quat = pin.Quaternion(pose.rotation).coeffs()  # x, y, z, w
    tool0 = robot.fk(q)
    p0, r0 = tool0.position, tool0.rotation
    np.testing.assert_allclose(tcp_offset_from_pose(p0, r0, pose.translation, quat), OFFSET,
                               atol=1e-9)


def test_frames_by_frame_id() -> None:
    w = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    frames = WrenchFrames(OFFSET, tf_prefix="ur_")
    np.testing.assert_array_equal(frames.to_tool0("tool0", w), w)
    np.testing.assert_array_equal(frames.to_tool0("ur_tool0", w), w)
    np.testing.assert_array_equal(frames.to_tool0("", w), w)
    np.testing.assert_allclose(frames.to_tool0("ur_tool0_controller", w),
                               wrench_tcp_to_tool0(w, OFFSET))
    with pytest.raises(UnknownFrameError, match="unknown frame 'base'"):
        frames.to_tool0("base", w)
    with pytest.raises(UnknownFrameError, match="no TCP offset"):
        WrenchFrames().to_tool0("tool0_controller", w)
    with pytest.raises(ValueError, match="6 finite"):
        WrenchFrames([0.0, 1.0])
