"""``payload``: an unmodelled rigid mass on the flange (mass [kg], com [m] in tool0, inertia).

Diagnosis: the inertial-parameter regressor of the flange body (``computeJointTorqueRegressor``,
last 10 columns): mass and first moment linear, the point mass's rotational inertia as a correction.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from delan_ros.robot.model import inertia_matrix
from delan_ros.robot.plausibility import RATED_PAYLOAD
from delan_ros.sim.catalogue.base import Effect, ParamSpec
from delan_ros.sim.catalogue.base import EffectParams
from delan_ros.sim.catalogue.gravity_tilt import tilt_params, tilted_gravity

MAX_COM = 0.3  # [m] plausible payload centre of mass distance from the flange


def rated_payload(robot: Any) -> float:
    """The robot's rated payload [kg] (its parameters' ``payload_max`` when given; unknown types:
    12.5 kg)."""
    value = getattr(getattr(robot, "params", None), "payload_max", None)
    return float(value) if value else RATED_PAYLOAD.get(str(getattr(robot, "name", "")), 12.5)


def point_mass_inertia(first: np.ndarray) -> np.ndarray:
    """Rotational dynamic parameters [Ixx, Ixy, Iyy, Ixz, Iyz, Izz] about the frame origin of a point
    mass from [m, m cx, m cy, m cz] (Pinocchio's dynamic-parameter order)."""
    m, mc = float(first[0]), np.asarray(first[1:4], dtype=float)
    if abs(m) < 0.05:
        return np.zeros(6)
    outer = (np.dot(mc, mc) * np.eye(3) - np.outer(mc, mc)) / m
    return np.array([outer[0, 0], outer[0, 1], outer[1, 1], outer[0, 2], outer[1, 2], outer[2, 2]])


def payload_params(robot: Any, first: np.ndarray) -> dict[str, Any]:
    """Catalogue parameters (mass [kg], com [m] in tool0) of fitted [m, m c] in the flange joint frame."""
    m = float(first[0])
    com_joint = np.asarray(first[1:4], dtype=float) / m if abs(m) > 1e-9 else np.zeros(3)
    tool0_in_joint = robot.model.frames[robot.tool0_id].placement
    com = tool0_in_joint.rotation.T @ (com_joint - tool0_in_joint.translation)
    return {"mass": m, "com": com, "inertia": np.zeros(6)}


def regressor(ctx: Any) -> np.ndarray:
    """Flange-body columns (N, dof, 10) of the joint torque regressor [N m], Pinocchio order, of the
    context's base model (cached)."""
    def build() -> np.ndarray:
        d = ctx.data
        model = ctx.base_model().model
        out = np.empty((len(d), model.nv, 10))
        data = model.createData()
        for k in range(len(d)):
            out[k] = pin.computeJointTorqueRegressor(model, data, d.q[k], d.qd[k], d.qdd[k])[:, -10:]
        return out
    return ctx.cached(("payload_regressor",), build)


def gravity_regressor(ctx: Any) -> np.ndarray:
    """(N, dof, 4, 3): the flange body's gravity-load regressor columns (mass, first moment) [N m]
    per unit gravity along base x, y, z (the load is linear in the gravity vector), cached."""
    def build() -> np.ndarray:
        d = ctx.data
        model = pin.Model(ctx.base_model().model)  # a copy: its gravity is set below
        out = np.empty((len(d), model.nv, 4, 3))
        data = model.createData()
        zero = np.zeros(model.nv)
        for k, axis in enumerate(np.eye(3)):
            model.gravity = pin.Motion(axis, np.zeros(3))
            for n in range(len(d)):
                out[n, :, :, k] = pin.computeJointTorqueRegressor(model, data, d.q[n], zero,
                                                                  zero)[:, -10:-6]
        return out
    return ctx.cached(("payload_gravity_regressor",), build)


class Payload(Effect):
    name = "payload"
    acts_on = "model"
    params = (ParamSpec("mass", "scalar", "kg"), ParamSpec("com", "vec3", "m", (0.0, 0.0, 0.0)),
              ParamSpec("inertia", "vec6", "kg m^2", (0.0,) * 6))
    per_joint = False
    lookalikes = ("gravity_tilt", "drive_gain_error", "rotor_inertia")
    tell_apart = {"gravity_tilt": "record several wrist orientations",
                  "drive_gain_error": "record the same motion without the payload"}
    iterative = True  # the point mass's rotational inertia is a correction

    def check(self, p: EffectParams) -> None:
        if not p["mass"] >= 0:
            raise ValueError(f"effect 'payload': mass must be >= 0, got {p['mass']}")
        try:  # the rotational inertia of a rigid body (what Pinocchio accepts)
            pin.Inertia(1.0, np.zeros(3), inertia_matrix(p["inertia"]))
        except RuntimeError:
            raise ValueError(f"effect 'payload': inertia {np.round(p['inertia'], 6).tolist()} is not "
                             "that of a rigid body (its 3x3 matrix must be positive)") from None

    def modify(self, robot: Any, p: EffectParams) -> Any:
        return robot.with_payload(p["mass"], p["com"], p["inertia"], added=True)

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        return regressor(ctx)[:, :, :4]

    def correction(self, ctx, theta, others) -> np.ndarray:
        """The point mass's rotational inertia, and its gravity load under a fitted tilt."""
        n, dof = np.shape(ctx.data.q)
        cols = ctx.cached(("payload_inertia_columns",), lambda: np.ascontiguousarray(
            regressor(ctx)[:, :, 4:]).reshape(n * dof, 6))  # 6 inertia parameters per joint row
        out = (cols @ point_mass_inertia(theta)).reshape(n, dof)
        if others.get("gravity_tilt") is not None:
            tilt = tilt_params(others["gravity_tilt"])
            if tilt is not None:
                g = ctx.base_model().gravity_vector
                change = tilted_gravity(g, tilt["angle_rad"], tilt["axis"]) - g
                load = ctx.cached(("payload_gravity_rows",), lambda: np.ascontiguousarray(
                    gravity_regressor(ctx)).reshape(n * dof * 4, 3))
                out = out + ((load @ change).reshape(n * dof, 4) @ np.asarray(theta[:4])).reshape(n, dof)
        return out / ctx.g0

    def valid_change(self, base, delta) -> bool:
        """A change is accepted only with a total mass >= 0 (base + change)."""
        return float((delta or {}).get("mass", 0.0)) + float((base or {}).get("mass", 0.0)) >= 0.0

    def report(self, ctx, fit, mask):
        return payload_params(ctx.robot, fit.theta[self.name])

    def merge(self, base, delta):
        total = (pin.Inertia(base["mass"], np.asarray(base["com"]), inertia_matrix(base["inertia"]))
                 + pin.Inertia(delta["mass"], np.asarray(delta["com"]), inertia_matrix(delta["inertia"])))
        mat = total.inertia
        return {"mass": float(total.mass), "com": np.array(total.lever),
                "inertia": np.array([mat[0, 0], mat[1, 1], mat[2, 2], mat[0, 1], mat[0, 2], mat[1, 2]])}

    def plausible(self, p, joints, robot) -> list[str]:
        rating, out = rated_payload(robot), []
        if not 0.0 <= p["mass"] <= rating:
            out.append(f"payload mass {p['mass']:.3g} kg outside 0..{rating:g} kg (the rating of "
                       f"{getattr(robot, 'name', 'this robot')})")
        if np.linalg.norm(p["com"]) > MAX_COM:
            out.append(f"payload com {np.linalg.norm(p['com']):.2f} m from the flange (> {MAX_COM} m)")
        return out
