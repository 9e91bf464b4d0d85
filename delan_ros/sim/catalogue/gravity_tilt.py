"""``gravity_tilt``: the base is mounted tilted, gravity rotated by ``angle_rad`` about ``axis``.

Diagnosis: the derivative of the tilted-gravity torque about base x and y (a rotation vector),
then the exact torque as a correction (Gauss-Newton fixed point). The gravity torque is linear in
the gravity vector, so both come from three gravity passes over the samples (:func:`gravity_basis`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from delan_ros.sim.catalogue.base import Effect, ParamSpec
from delan_ros.sim.catalogue.base import EffectParams

MAX_TILT = np.deg2rad(20.0)  # [rad] plausible tilt of a mounted base


def rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation matrix of angle_rad about axis (Rodrigues; axis need not be unit)."""
    axis = np.asarray(axis, dtype=float).reshape(3)
    return pin.AngleAxis(float(angle_rad), axis / np.linalg.norm(axis)).matrix()


def tilted_gravity(gravity: np.ndarray, angle_rad: float, axis: np.ndarray) -> np.ndarray:
    """Gravity vector in the base frame of a base mounted tilted: R(axis, angle) @ gravity."""
    return rotation_about(axis, angle_rad) @ np.asarray(gravity, dtype=float).reshape(3)


def tilt_params(rotvec_xy: np.ndarray) -> dict[str, Any] | None:
    """Catalogue parameters of a small tilt given as a rotation vector (x, y) [rad]; None if zero."""
    vec = np.array([rotvec_xy[0], rotvec_xy[1], 0.0])
    angle = float(np.linalg.norm(vec))
    if angle < 1e-12:
        return None
    return {"angle_rad": angle, "axis": vec / angle}


def gravity_basis(robot: Any, q: np.ndarray) -> np.ndarray:
    """(N, 6, 3) gravity torque [N m] of ``robot`` per unit gravity along base x, y, z: the
    torque under any gravity vector g is ``gravity_basis @ g`` (it is linear in g)."""
    return np.stack([robot.with_gravity(e).gravity_batch(q) for e in np.eye(3)], axis=2)


def tilt_torque(robot: Any, q: np.ndarray, angle_rad: float, axis: np.ndarray,
                basis: np.ndarray | None = None) -> np.ndarray:
    """Change of the gravity torque (N, 6) [N m] of ``robot`` under a tilt (``basis``: the
    :func:`gravity_basis` of these samples, if already computed)."""
    g = np.asarray(robot.gravity_vector, dtype=float)
    basis = gravity_basis(robot, q) if basis is None else basis
    return basis @ (tilted_gravity(g, angle_rad, axis) - g)


class GravityTilt(Effect):
    name = "gravity_tilt"
    acts_on = "model"
    params = (ParamSpec("angle_rad", "scalar", "rad"), ParamSpec("axis", "vec3", "1"))
    per_joint = False
    lookalikes = ("payload", "drive_gain_error", "current_offset")
    iterative = True  # the exact tilted gravity is a correction

    def check(self, p: EffectParams) -> None:
        if not np.linalg.norm(p["axis"]) > 0:
            raise ValueError("effect 'gravity_tilt': axis must be a non-zero vector")

    def modify(self, robot: Any, p: EffectParams) -> Any:
        return robot.with_gravity(tilted_gravity(robot.gravity_vector, p["angle_rad"], p["axis"]))

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        """d torque / d rotation vector (x, y) at zero tilt: basis @ (axis x g)."""
        g = np.asarray(ctx.base_model().gravity_vector, dtype=float)
        basis = self._basis(ctx)
        return np.stack([basis @ np.cross(axis, g) for axis in np.eye(3)[:2]], axis=2)

    @staticmethod
    def _basis(ctx) -> np.ndarray:
        return ctx.cached(("gravity_basis",),
                          lambda: gravity_basis(ctx.base_model(), np.atleast_2d(ctx.data.q)))

    def correction(self, ctx, theta, others) -> np.ndarray:
        """Cached on a 1e-4 rad grid: the correction is second order in the angle."""
        theta = np.asarray(theta, dtype=float)

        def build() -> np.ndarray:
            linear = ctx.columns(self.name) @ theta
            tilt = tilt_params(theta)
            exact = np.zeros_like(linear)
            if tilt is not None:
                exact = tilt_torque(ctx.base_model(), ctx.data.q, tilt["angle_rad"],
                                    tilt["axis"], self._basis(ctx)) / ctx.g0
            return exact - linear
        return ctx.cached(("tilt_correction", tuple(np.round(theta, 4))), build, keep=8)

    def report(self, ctx, fit, mask):
        return tilt_params(fit.theta[self.name])

    def merge(self, base, delta):
        rot = rotation_about(delta["axis"], delta["angle_rad"]) @ rotation_about(base["axis"],
                                                                                 base["angle_rad"])
        vec = pin.log3(rot)
        angle = float(np.linalg.norm(vec))
        return {"angle_rad": angle, "axis": vec / angle} if angle > 1e-12 else None

    def plausible(self, p, joints, robot) -> list[str]:
        if abs(p["angle_rad"]) > MAX_TILT:
            return [f"gravity_tilt {np.rad2deg(abs(p['angle_rad'])):.1f} deg (plausible: under "
                    f"{np.rad2deg(MAX_TILT):.0f} deg)"]
        return []
