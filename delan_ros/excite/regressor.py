"""The identification regressor of a UR arm and the condition number of an excitation.

Per sample, ``tau = Y(q, qd, qdd) p``: the rigid-body columns are Pinocchio's joint torque regressor
(10 inertial parameters per link: m, m c, I about the joint frame), followed by one viscous (``qd_j``)
and one Coulomb (``tanh(qd_j / 0.01)``, the catalogue's smoothed sign) column per joint. Not every
column is identifiable (the base link's mass, for one): the *base* columns are the independent ones
found by a pivoted QR of the regressor at random states over the joint ranges (Gautier's numerical
base parameters). The condition number of an excitation is that of its stacked base regressor with
unit-norm columns, so that it does not depend on the units of the parameters.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg import qr

from delan_ros.robot.model import RobotModel
from delan_ros.sim.catalogue.base import smooth_sign

RIGID_PER_LINK = 10
FRICTION_TERMS = ("viscous", "coulomb")


def regressor_rows(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """Stacked regressor (6 N, 10 dof + 2 dof) of N samples: rigid-body, viscous, Coulomb columns."""
    q, qd, qdd = (np.ascontiguousarray(np.atleast_2d(x), dtype=float) for x in (q, qd, qdd))
    n, dof = q.shape
    rigid = np.empty((n, dof, RIGID_PER_LINK * dof))
    model, data = robot.model, robot.data
    for k in range(n):
        rigid[k] = pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k])
    eye = np.eye(dof)
    viscous = qd[:, :, None] * eye  # (N, dof, dof): diag(qd)
    coulomb = smooth_sign(qd)[:, :, None] * eye
    return np.concatenate([rigid, viscous, coulomb], axis=2).reshape(n * dof, -1)


def base_columns(robot: RobotModel, ranges: np.ndarray, *, samples: int = 400, seed: int = 0,
                 rtol: float = 1e-8) -> np.ndarray:
    """Indices of the identifiable (base) regressor columns: pivoted QR at random states.

    Args:
        robot: the nominal model (the structure, not the values, decides identifiability).
        ranges: (dof, 2) joint ranges [rad] the states are drawn from.
        rtol: a column is dependent when its |R_ii| is below rtol * |R_00|.
    """
    rng = np.random.default_rng(seed)
    dof = robot.dof
    q = rng.uniform(ranges[:, 0], ranges[:, 1], (samples, dof))
    qd = rng.uniform(-1.0, 1.0, (samples, dof))
    qdd = rng.uniform(-3.0, 3.0, (samples, dof))
    w = regressor_rows(robot, q, qd, qdd)
    norms = np.linalg.norm(w, axis=0)
    nonzero = np.flatnonzero(norms > rtol * norms.max())  # numerically zero columns are not base
    w = w[:, nonzero] / norms[nonzero]
    _, r, pivots = qr(w, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    rank = int(np.sum(diag > rtol * diag[0]))
    return np.sort(nonzero[pivots[:rank]])


class ConditionTracker:
    """Accumulates W_b^T W_b of an excitation block by block; condition numbers of the sum."""

    def __init__(self, columns: np.ndarray) -> None:
        self.columns = np.asarray(columns)
        size = len(self.columns)
        self.info = np.zeros((size, size))

    def block_information(self, robot: RobotModel, q: np.ndarray, qd: np.ndarray,
                          qdd: np.ndarray) -> np.ndarray:
        """W_b^T W_b of samples (N, dof)."""
        w = regressor_rows(robot, q, qd, qdd)[:, self.columns]
        return w.T @ w

    def add(self, info: np.ndarray) -> None:
        self.info = self.info + info

    @staticmethod
    def condition(info: np.ndarray) -> float:
        """Condition number of W with unit-norm columns, from its information matrix W^T W."""
        scale = 1.0 / np.sqrt(np.maximum(np.diag(info), 1e-300))
        eig = np.linalg.eigvalsh(info * scale[:, None] * scale[None, :])
        return float(np.sqrt(max(eig[-1], 0.0) / max(eig[0], 1e-300)))

    def condition_with(self, info: np.ndarray | None = None) -> float:
        """Condition number of the blocks so far plus ``info`` (None: the blocks so far)."""
        return self.condition(self.info if info is None else self.info + info)


def condition_number(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                     columns: np.ndarray) -> tuple[float, float]:
    """(column-scaled, raw) condition numbers of the base regressor of samples (N, dof)."""
    w = regressor_rows(robot, q, qd, qdd)[:, columns]
    raw = np.linalg.cond(w)
    scaled = np.linalg.cond(w / np.maximum(np.linalg.norm(w, axis=0), 1e-300))
    return float(scaled), float(raw)
