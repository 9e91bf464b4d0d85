"""Nominal rigid-body model of a UR arm, built with Pinocchio from standard DH parameters.

One :class:`RobotModel` holds one Pinocchio model and one data (Pinocchio's model/data split: create
one RobotModel per thread). Algorithms never change a model: :meth:`RobotModel.with_payload`,
:meth:`~RobotModel.with_gravity` and :meth:`~RobotModel.with_armature` return new ones, and
:func:`payload_inertia` is the one place a payload is built and checked. Frames: ``base`` = DH frame 0
(the universe), ``tool0`` = DH frame 6.
Wrenches are those exerted by the environment on the flange, expressed in tool0 (CONTRACT section 2).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from delan_ros.robot.params import RobotParams, as_robot_params

GRAVITY = np.array([0.0, 0.0, -9.81])


def dh_placement(d: float, a: float, alpha: float) -> pin.SE3:
    """Tz(d) Tx(a) Rx(alpha): the part of a standard DH transform after the joint rotation."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    return pin.SE3(rot, np.array([a, 0.0, d]))


def inertia_matrix(six: np.ndarray) -> np.ndarray:
    """3x3 symmetric inertia tensor from [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]."""
    ixx, iyy, izz, ixy, ixz, iyz = six
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def payload_inertia(mass: float, com: np.ndarray | None = None,
                    inertia: np.ndarray | None = None) -> pin.Inertia:
    """A rigid payload in tool0: mass [kg] >= 0, com [m] in tool0, inertia [6] about its com.

    Raises:
        ValueError: a negative or non-finite mass, or com / inertia of the wrong size or not finite.
    """
    mass = float(mass)
    if not np.isfinite(mass) or mass < 0:
        raise ValueError(f"payload mass must be finite and >= 0, got {mass}")
    com = np.zeros(3) if com is None else np.asarray(com, dtype=float).reshape(-1)
    if com.shape != (3,) or not np.all(np.isfinite(com)):
        raise ValueError(f"payload com must be 3 finite numbers [m] in tool0, got {com}")
    six = np.zeros(6) if inertia is None else np.asarray(inertia, dtype=float).reshape(-1)
    if six.shape != (6,) or not np.all(np.isfinite(six)):
        raise ValueError(f"payload inertia must be 6 finite numbers [kg m^2], got {six}")
    return pin.Inertia(mass, com, inertia_matrix(six))


def rotation_to_zyx(rot: np.ndarray) -> np.ndarray:
    """ZYX Euler angles [roll, pitch, yaw] with R = Rz(yaw) Ry(pitch) Rx(roll) (the paper's x)."""
    pitch = np.arctan2(-rot[2, 0], np.hypot(rot[0, 0], rot[1, 0]))
    roll = np.arctan2(rot[2, 1], rot[2, 2])
    yaw = np.arctan2(rot[1, 0], rot[0, 0])
    return np.array([roll, pitch, yaw])


def build_pinocchio_model(params: RobotParams) -> tuple[pin.Model, int]:
    """Pinocchio model of the arm (6 revolute z joints) and the id of its ``tool0`` frame."""
    model = pin.Model()
    model.name = params.name
    parent = 0
    placement = pin.SE3.Identity()  # placement of joint i's frame (DH frame i-1) in its parent joint
    for i, link in enumerate(params.links):
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, params.joint_names[i])
        body_in_joint = dh_placement(params.dh_d[i], params.dh_a[i], params.dh_alpha[i])
        inertia = pin.Inertia(link.mass, link.com, inertia_matrix(link.inertia))
        model.appendBodyToJoint(joint, body_in_joint.act(inertia), pin.SE3.Identity())
        model.lowerPositionLimit[i] = -params.position_limit[i]
        model.upperPositionLimit[i] = params.position_limit[i]
        model.velocityLimit[i] = params.max_velocity[i]
        model.effortLimit[i] = params.max_torque[i]
        parent, placement = joint, body_in_joint
    tool0 = model.addFrame(pin.Frame("tool0", parent, 0, placement, pin.FrameType.OP_FRAME))
    model.gravity = pin.Motion(GRAVITY, np.zeros(3))
    return model, tool0


@dataclass(frozen=True)
class Placement:
    """A frame's placement in the base frame: ``position`` (3,) [m], ``rotation`` (3, 3); one per
    sample for a batch (:meth:`RobotModel.pose_batch`: (N, 3), (N, 3, 3))."""

    position: np.ndarray
    rotation: np.ndarray


class RobotModel:
    """Kinematics and dynamics of the nominal arm: FK, Jacobian, M, C, g, RNEA, ABA, currents."""

    def __init__(self, params: RobotParams) -> None:
        self.params = params
        self.model, self.tool0_id = build_pinocchio_model(params)
        self._flange_inertia = self.model.inertias[self.model.nq].copy()
        self._payload = pin.Inertia.Zero()  # in tool0
        self.data = self.model.createData()

    # -- identity -----------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.params.name

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.params.joint_names

    @property
    def dof(self) -> int:
        return self.model.nq

    @property
    def drive_gain(self) -> np.ndarray:
        return self.params.drive_gain

    # -- derived models (this one is never changed) ----------------------------------------
    def _copy(self) -> "RobotModel":
        out = copy.copy(self)  # params, tool0 id, flange inertia shared (never written)
        out.model = self.model.copy()
        out.data = out.model.createData()
        return out

    def with_payload(self, mass: float, com: np.ndarray | None = None,
                     inertia: np.ndarray | None = None, *, added: bool = False) -> "RobotModel":
        """A new model with a rigid payload on the flange (:func:`payload_inertia` arguments).

        Args:
            added: put it on top of this model's payload (False: replace that payload).
        """
        payload = payload_inertia(mass, com, inertia)
        if added:
            payload = self._payload + payload
        out = self._copy()
        tool0_in_joint = self.model.frames[self.tool0_id].placement
        out.model.inertias[self.model.nq] = self._flange_inertia + tool0_in_joint.act(payload)
        out._payload = payload
        return out

    def with_gravity(self, gravity: np.ndarray) -> "RobotModel":
        """A new model with this gravity vector [m/s^2] in the base frame (default [0, 0, -9.81])."""
        gravity = np.asarray(gravity, dtype=float).reshape(-1)
        if gravity.shape != (3,) or not np.all(np.isfinite(gravity)):
            raise ValueError(f"gravity must be 3 finite numbers [m/s^2], got {gravity}")
        out = self._copy()
        out.model.gravity = pin.Motion(gravity, np.zeros(3))
        return out

    def with_armature(self, armature: np.ndarray) -> "RobotModel":
        """A new model whose joint armature (rotor inertia [kg m^2]) is this one's plus ``armature``."""
        extra = np.asarray(armature, dtype=float).reshape(-1)
        if extra.shape != (self.dof,) or not np.all(np.isfinite(extra)):
            raise ValueError(f"armature must be {self.dof} finite numbers, got {extra}")
        out = self._copy()
        out.model.armature = self.model.armature + extra
        return out

    @property
    def payload_mass(self) -> float:
        """Mass [kg] of the payload on the flange."""
        return float(self._payload.mass)

    @property
    def payload_com(self) -> np.ndarray:
        """Centre of mass [m] of the payload in tool0."""
        return np.array(self._payload.lever)

    @property
    def gravity_vector(self) -> np.ndarray:
        return np.array(self.model.gravity.linear)

    # -- kinematics -----------------------------------------------------------------------------
    def _q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (self.dof,):
            raise ValueError(f"expected {self.dof} joint values, got shape {q.shape}")
        return q

    def fk(self, q: np.ndarray) -> Placement:
        """tool0's :class:`Placement` in the base frame at ``q``: position (3,) [m], rotation (3, 3)."""
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        oMf = self.data.oMf[self.tool0_id]
        return Placement(oMf.translation.copy(), oMf.rotation.copy())

    def pose_zyx(self, q: np.ndarray) -> np.ndarray:
        """The paper's x = [p (3), ZYX Euler roll, pitch, yaw (3)]."""
        tool0 = self.fk(q)
        return np.concatenate([tool0.position, rotation_to_zyx(tool0.rotation)])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6, 6) of tool0 in the base frame: rows [v of tool0 origin, omega]."""
        return pin.computeFrameJacobian(self.model, self.data, self._q(q), self.tool0_id,
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).copy()

    def tool0_twist(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """tool0 origin linear velocity and angular velocity in base (6,)."""
        return self.jacobian(q) @ np.asarray(qd, dtype=float)

    # -- dynamics -------------------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) (symmetric)."""
        return pin.crba(self.model, self.data, self._q(q)).copy()

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, qd) with c = C qd and dM/dt - 2C skew-symmetric."""
        return pin.computeCoriolisMatrix(self.model, self.data, self._q(q), self._q(qd)).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalised gravity g(q) [N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._q(q)).copy()

    def wrench_torque(self, q: np.ndarray, wrench_tool0: np.ndarray) -> np.ndarray:
        """J(q)^T F_base: joint torque produced by an environment wrench given in tool0 [N, N m]."""
        wrench = np.asarray(wrench_tool0, dtype=float).reshape(6)
        rot = self.fk(q).rotation
        f_base = np.concatenate([rot @ wrench[:3], rot @ wrench[3:]])
        return self.jacobian(q).T @ f_base

    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
             wrench_tool0: np.ndarray | None = None) -> np.ndarray:
        """Motor torque tau = M qdd + c + g - J^T F (F: environment wrench on the flange, tool0)."""
        tau = pin.rnea(self.model, self.data, self._q(q), self._q(qd), self._q(qdd)).copy()
        if wrench_tool0 is not None:
            tau -= self.wrench_torque(q, wrench_tool0)
        return tau

    def aba(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray,
            wrench_tool0: np.ndarray | None = None) -> np.ndarray:
        """Forward dynamics: qdd from motor torque and an optional environment wrench (tool0)."""
        tau = self._q(tau)
        if wrench_tool0 is not None:
            tau = tau + self.wrench_torque(q, wrench_tool0)
        return pin.aba(self.model, self.data, self._q(q), self._q(qd), tau).copy()

    def current(self, tau: np.ndarray) -> np.ndarray:
        """Motor current [A] = torque / drive_gain (works on (6,) or (N, 6))."""
        return np.asarray(tau) / self.params.drive_gain

    def torque(self, current: np.ndarray) -> np.ndarray:
        """Motor torque [N m] = drive_gain * current (works on (6,) or (N, 6))."""
        return np.asarray(current) * self.params.drive_gain

    # -- batches -------------------------------------------------------------------------------
    def rnea_batch(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                   wrench_tool0: np.ndarray | None = None) -> np.ndarray:
        """RNEA over (N, 6) arrays; ``wrench_tool0`` (N, 6) optional. Returns (N, 6)."""
        q, qd, qdd = (np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd))
        out = np.empty_like(q)
        model, data = self.model, self.data
        for k in range(q.shape[0]):
            out[k] = pin.rnea(model, data, q[k], qd[k], qdd[k])
        if wrench_tool0 is not None:
            out -= self.wrench_torque_batch(q, wrench_tool0)
        return out

    def wrench_torque_batch(self, q: np.ndarray, wrench_tool0: np.ndarray) -> np.ndarray:
        """J(q)^T F_base over (N, 6) arrays."""
        out = np.empty_like(np.asarray(q, dtype=float))
        model, data, frame = self.model, self.data, self.tool0_id
        local = pin.ReferenceFrame.LOCAL
        wrench = np.asarray(wrench_tool0, dtype=float)
        for k in range(out.shape[0]):
            # The LOCAL Jacobian maps qd to the tool0 twist in tool0 axes, so J_local^T F_tool0
            # equals J_base^T F_base without rotating the wrench.
            jac = pin.computeFrameJacobian(model, data, np.asarray(q[k], dtype=float), frame, local)
            out[k] = jac.T @ wrench[k]
        return out

    def gravity_batch(self, q: np.ndarray) -> np.ndarray:
        """g(q) over (N, 6)."""
        q = np.ascontiguousarray(q, dtype=float)
        out = np.empty_like(q)
        for k in range(q.shape[0]):
            out[k] = pin.computeGeneralizedGravity(self.model, self.data, q[k])
        return out

    def mass_matrix_batch(self, q: np.ndarray) -> np.ndarray:
        """M(q) over (N, 6) -> (N, 6, 6)."""
        q = np.ascontiguousarray(q, dtype=float)
        out = np.empty((q.shape[0], self.dof, self.dof))
        for k in range(q.shape[0]):
            out[k] = pin.crba(self.model, self.data, q[k])
        return out

    def pose_batch(self, q: np.ndarray) -> Placement:
        """tool0's placements at ``q`` (N, dof): a :class:`Placement` of positions (N, 3) and
        rotations (N, 3, 3)."""
        q = np.ascontiguousarray(q, dtype=float)
        pos = np.empty((q.shape[0], 3))
        rot = np.empty((q.shape[0], 3, 3))
        for k in range(q.shape[0]):
            pin.framesForwardKinematics(self.model, self.data, q[k])
            oMf = self.data.oMf[self.tool0_id]
            pos[k], rot[k] = oMf.translation, oMf.rotation
        return Placement(pos, rot)

    def jacobian_batch(self, q: np.ndarray) -> np.ndarray:
        """Base-frame geometric Jacobians (N, 6, 6)."""
        q = np.ascontiguousarray(q, dtype=float)
        out = np.empty((q.shape[0], 6, self.dof))
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for k in range(q.shape[0]):
            out[k] = pin.computeFrameJacobian(self.model, self.data, q[k], self.tool0_id, world)
        return out


def load_robot(robot: str | Path | RobotParams) -> RobotModel:
    """A :class:`RobotModel` for a robot type (``KNOWN_ROBOTS``), a params YAML path or params."""
    return RobotModel(as_robot_params(robot))
