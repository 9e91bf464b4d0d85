"""Lagrangian algebra of DeLaN (Lutter et al. 2019; paper Eqs. 2-4), for numpy or torch.

H(q) = L L^T (+ a non-negative diagonal armature), L lower-triangular with diagonal
softplus(l_d) + shift; g = dV/dq; c = Hdot qd - 1/2 (qd^T dH/dq qd)^T with Hdot = sum_k dH/dq_k qd_k.
All derivatives come in analytically from the networks (forward mode).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from delan_ros.models.networks import Array, sigmoid, softplus


def n_cholesky(n: int) -> int:
    """Entries of an n x n lower-triangular matrix."""
    return n * (n + 1) // 2


def cholesky_selectors(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Constant maps from (diag (n), strictly-lower (n(n-1)/2)) entries to row-major L (n*n)."""
    sd = np.zeros((n, n * n))
    for i in range(n):
        sd[i, i * n + i] = 1.0
    rows, cols = np.tril_indices(n, -1)
    so = np.zeros((len(rows), n * n))
    for k, (r, c) in enumerate(zip(rows, cols)):
        so[k, r * n + c] = 1.0
    return sd, so


def assemble_cholesky(xp: Any, raw: Array, draw: Array, sd: Array, so: Array, shift: float
                      ) -> tuple[Array, Array]:
    """L (N, n, n) and dL/dq (N, n_q, n, n) from the raw network outputs.

    Args:
        raw: (N, n + n(n-1)/2) network outputs, the first n feed the diagonal.
        draw: (N, n_q, n + n(n-1)/2) their derivatives w.r.t. q (derivative-major).
        sd, so: :func:`cholesky_selectors` in the back-end's type.
        shift: positive constant added to the softplus diagonal.
    """
    n = sd.shape[0]
    ld, lo = raw[:, :n], raw[:, n:]
    diag = softplus(xp, ld) + shift
    ddiag = sigmoid(xp, ld)[:, None, :] * draw[:, :, :n]
    flat = diag @ sd + lo @ so
    dflat = ddiag @ sd + draw[:, :, n:] @ so
    N, nq = raw.shape[0], draw.shape[1]
    return flat.reshape(N, n, n), dflat.reshape(N, nq, n, n)


@dataclass
class RigidBody:
    """Rigid-body terms of a batch (back-end arrays)."""

    H: Array  # (N, n, n)
    dH: Array  # (N, n_q, n, n) dH/dq_k
    Hdot: Array  # (N, n, n)
    c: Array  # (N, n)
    g: Array  # (N, n)
    inertial: Array  # (N, n) H qdd


def rigid_body(xp: Any, L: Array, dL: Array, g: Array, qd: Array, qdd: Array,
               armature: Array | None = None) -> RigidBody:
    """H, dH/dq, Hdot, c and g from L, dL/dq and g = dV/dq (paper Eq. 2).

    Args:
        L: (N, n, n), dL: (N, n_q, n, n) with dL[:, k] = dL/dq_k, g: (N, n) [N m].
        qd, qdd: (N, n) [rad/s, rad/s^2]; armature: (n,) non-negative diagonal inertia or None.
    """
    Lt = L.swapaxes(-1, -2)
    H = L @ Lt
    if armature is not None:
        H = H + armature * xp.eye(H.shape[-1], dtype=H.dtype)
    A = dL @ Lt[:, None]
    dH = A + A.swapaxes(-1, -2)
    dHqd = (dH @ qd[:, None, :, None])[..., 0]  # (N, k, i): (dH/dq_k qd)_i
    Hdot = (dH * qd[:, :, None, None]).sum(1)
    quad = (dHqd * qd[:, None, :]).sum(-1)  # qd^T dH/dq_k qd
    c = (dHqd * qd[:, :, None]).sum(1) - 0.5 * quad
    inertial = (H @ qdd[..., None])[..., 0]
    return RigidBody(H=H, dH=dH, Hdot=Hdot, c=c, g=g, inertial=inertial)
