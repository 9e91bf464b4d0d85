"""The leaf types of every dynamics model: :class:`Prediction`, :class:`DynamicsModel`, :func:`as_batch`.

Conventions (CONTRACT sections 1-2): arrays are batch-first float64, joints in the CONTRACT order.
``tau`` is the total motor torque and equals the sum of its parts
``tau_inertial + tau_coriolis + tau_gravity + tau_friction + tau_external``; ``tau_external`` is the
part of the motor torque caused by the environment wrench F (on the flange, tool0 frame), i.e.
``-J(q)^T F_base`` (the motor works against the environment), so that the estimated external joint
torque is ``-tau_external``. ``current = tau / drive_gain``. Imports nothing of the project.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass
class Prediction:
    """Model outputs for N samples (all arrays batch-first, SI units, currents in A)."""

    current: np.ndarray  # (N, 6) predicted motor current [A]
    tau: np.ndarray  # (N, 6) total motor torque [N m]
    tau_inertial: np.ndarray  # (N, 6) H(q) qdd
    tau_coriolis: np.ndarray  # (N, 6) c(q, qd)
    tau_gravity: np.ndarray  # (N, 6) g(q)
    tau_friction: np.ndarray  # (N, 6) friction torque (0 for rigid-body-only models)
    tau_external: np.ndarray  # (N, 6) -J(q)^T F: motor torque caused by the environment wrench
    H: np.ndarray  # (N, 6, 6) mass matrix
    Hdot: np.ndarray  # (N, 6, 6) dH/dt along qd (C^T qd = Hdot qd - c)
    c: np.ndarray  # (N, 6) Coriolis / centrifugal torque
    g: np.ndarray  # (N, 6) gravity torque

    def __len__(self) -> int:
        return int(self.current.shape[0])

    def row(self, k: int) -> "Prediction":
        """The k-th sample as a batch of one."""
        return Prediction(**{name: value[k:k + 1] for name, value in self.__dict__.items()})


@runtime_checkable
class DynamicsModel(Protocol):
    """What the estimator, replay and diagnosis need from a model."""

    robot: str
    joint_names: tuple[str, ...]
    drive_gain: np.ndarray  # (6,) N m / A (learned r * k_t for motor models)

    def predict(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                wrench: np.ndarray | None = None) -> Prediction:
        """Predict currents and the torque split for (6,) or (N, 6) inputs (no autograd)."""
        ...


def as_batch(*arrays: np.ndarray | None, dof: int = 6) -> list[Any]:
    """Coerce (dof,) or (N, dof) inputs to float64 (N, dof) arrays; None stays None.

    Raises:
        ValueError: wrong shape, different lengths, NaN or inf.
    """
    out: list[np.ndarray | None] = []
    n = None
    for array in arrays:
        if array is None:
            out.append(None)
            continue
        x = np.asarray(array, dtype=np.float64)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != dof:
            raise ValueError(f"expected shape ({dof},) or (N, {dof}), got {np.shape(array)}")
        if n is None:
            n = x.shape[0]
        elif x.shape[0] != n:
            raise ValueError(f"inputs have different lengths: {n} and {x.shape[0]}")
        out.append(x)
    total = 0.0  # one finite check for all inputs (NaN and inf propagate through the sums)
    for given in out:
        if given is not None:
            total += float(np.add.reduce(given, axis=None))
    if not math.isfinite(total):
        raise ValueError("inputs contain NaN or inf")
    return out
