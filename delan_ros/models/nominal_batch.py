"""Vectorised nominal rigid-body terms of a serial revolute chain (numpy over the batch dimension).

The same quantities as :func:`delan_ros.models.inference.nominal_terms` (H, Hdot, c, g and the tool0
kinematics), computed for N samples at once instead of one Pinocchio call per sample. Spatial
algebra in the *base* frame (Featherstone's ground coordinates, Pinocchio's [linear, angular] order):
forward kinematics is a loop over the joints; everything after it is vectorised over the samples
*and* the bodies:

* S_i = [p_i x a_i, a_i] (joint axis a_i through p_i), V_k = sum_{j<=k} S_j qd_j,
  dS_i/dt = V_i x S_i, A_k = sum_{j<=k} dS_j/dt qd_j (acceleration with qdd = 0);
* body inertia as (m, h = m c, J_O = I_c - m [c]x^2) about the base origin, composites by
  reverse cumulative sums; F_j = I^c_j S_j;
* H_ij = S_i . F_j (i <= j), Hdot_ij = dS_i/dt . F_j + S_i . dF_j/dt (i <= j), both symmetric;
* c_i = S_i . sum_{k>=i} d(I_k V_k)/dt |_{qdd=0}, g_i = -S_i . sum_{k>=i} (m_k g, h_k x g).

Verified against Pinocchio (crba, computeCoriolisMatrix, gravity, frame Jacobian) in
test/models/test_fast_inference.py.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pinocchio as pin

from delan_ros.robot.model import RobotModel

def _skew(K: np.ndarray) -> np.ndarray:
    """[k]x (3, 3) of a 3-vector."""
    return np.array([[0.0, -K[2], K[1]], [K[2], 0.0, -K[0]], [-K[1], K[0], 0.0]])


class BatchNominal:
    """Nominal terms of a serial chain of revolute joints for (N, n) batches."""

    def __init__(self, robot_model: RobotModel) -> None:
        self.robot_model = robot_model
        model = robot_model.model
        self.n = model.nv
        if model.nq != model.nv or list(model.parents)[1:] != list(range(model.nq)):
            raise ValueError("BatchNominal needs a serial chain of 1-DOF joints")
        data = model.createData()
        q0 = np.zeros(model.nq)
        pin.computeJointJacobians(model, data, q0)
        R0, p0, K, K2, axis = [], [], [], [], []
        for i in range(1, model.njoints):
            if model.joints[i].nv != 1 or "Revolute" not in model.joints[i].shortname() \
                    and model.joints[i].shortname() not in ("JointModelRX", "JointModelRY", "JointModelRZ"):
                raise ValueError("BatchNominal supports revolute joints only, got "
                                 f"{model.joints[i].shortname()}")
            a = data.oMi[i].rotation.T @ data.J[3:, model.joints[i].idx_v]  # local axis
            a = a / np.linalg.norm(a)
            Ka = _skew(a)
            M = model.jointPlacements[i]
            R0.append(M.rotation.copy())
            p0.append(M.translation.copy())
            K.append(M.rotation @ Ka)
            K2.append(M.rotation @ Ka @ Ka)
            axis.append(M.rotation @ a)  # axis in the parent joint's frame
        self.R0, self.p0, self.K, self.K2 = np.array(R0), np.array(p0), np.array(K), np.array(K2)
        self.axis = np.array(axis)
        frame = model.frames[robot_model.tool0_id]
        if frame.parentJoint != model.njoints - 1:
            raise ValueError("tool0 must hang on the last joint")
        self.Rf, self.pf = frame.placement.rotation.copy(), frame.placement.translation.copy()
        self._upper = np.triu(np.ones((self.n, self.n), dtype=bool))
        self._signature: tuple[float, ...] | None = None
        self._refresh()

    def _refresh(self) -> None:
        """Re-read the body inertias and gravity when the Pinocchio model they come from changed."""
        model = self.robot_model.model
        last = model.inertias[self.n]
        sig = (last.mass, *last.lever, *last.inertia.ravel(), *model.gravity.linear)
        if sig == self._signature:
            return
        inert = [model.inertias[i] for i in range(1, self.n + 1)]
        self.mass = np.array([I.mass for I in inert])
        self.lever = np.array([I.lever for I in inert])  # com in the joint frame
        self.inertia = np.array([I.inertia for I in inert])  # about the com, joint axes
        self.gravity = np.array(model.gravity.linear)
        self.armature = np.array(model.armature)
        self._signature = sig
        self._by_dtype: dict[np.dtype, SimpleNamespace] = {}

    _CONSTANTS = ("R0", "p0", "K", "K2", "axis", "Rf", "pf", "mass", "lever", "inertia", "gravity", "armature")

    def _constants(self, dtype: Any) -> SimpleNamespace:
        """The model constants cast to the dtype of the computation (float64 or float32)."""
        dtype = np.dtype(dtype)
        if dtype not in self._by_dtype:
            self._by_dtype[dtype] = SimpleNamespace(**{k: getattr(self, k).astype(dtype)
                                                       for k in self._CONSTANTS})
        return self._by_dtype[dtype]

    def terms(self, q: np.ndarray, qd: np.ndarray, *, rigid: bool = True,
              kinematics: str = "none") -> dict[str, np.ndarray]:
        """H, Hdot, c, g (rigid) and p, R, J_base (kf) or J_local (jf) for (N, n) arrays.

        Computed in the dtype of q: float64, or float32 for speed (relative error ~1e-7).
        """
        if kinematics not in ("kf", "jf", "none"):
            raise ValueError(f"unknown kinematics '{kinematics}' (kf, jf, none)")
        self._refresh()
        dtype = np.float32 if q.dtype == np.float32 else np.float64
        k = self._constants(dtype)
        q, qd = q.astype(dtype, copy=False), qd.astype(dtype, copy=False)
        N, n = q.shape
        # structure of arrays, samples last: vectors (3, n, N), matrices (3, 3, n, N)
        s, co = np.sin(q.T), 1.0 - np.cos(q.T)
        oR = np.empty((3, 3, n, N), dtype)
        P = np.empty((3, n, N), dtype)
        W = np.empty((3, n, N), dtype)
        for i in range(n):
            # joint rotation in the parent frame: R0 (I + sin K + (1 - cos) K^2)
            Rl = k.R0[i][..., None] + s[i] * k.K[i][..., None] + co[i] * k.K2[i][..., None]
            if i == 0:
                oR[:, :, 0], P[:, 0], W[:, 0] = Rl, k.p0[0][:, None], k.axis[0][:, None]
                continue
            Rp = oR[:, :, i - 1]
            oR[:, :, i] = _mm(Rp, Rl)
            P[:, i] = P[:, i - 1] + _mv_const(Rp, k.p0[i])
            W[:, i] = _mv_const(Rp, k.axis[i])
        out: dict[str, np.ndarray] = {}
        if rigid:
            out.update(self._rigid(k, oR, P, W, qd.T))
        if kinematics != "none":
            Re = oR[:, :, -1]
            Rt = _mm(Re, k.Rf[..., None])
            pt = P[:, -1] + _mv_const(Re, k.pf)
            J = np.concatenate([_cross(W, pt[:, None] - P), W], 0)  # (6, n, N)
            if kinematics == "kf":
                out.update(p=np.ascontiguousarray(pt.T), R=np.ascontiguousarray(Rt.transpose(2, 0, 1)),
                           J_base=np.ascontiguousarray(J.transpose(2, 0, 1)))
            else:
                Rn = Rt[:, :, None]  # broadcast over the joints
                Jl = np.concatenate([_mtv(Rn, J[:3]), _mtv(Rn, J[3:])], 0)
                out["J_local"] = np.ascontiguousarray(Jl.transpose(2, 0, 1))
        return out

    def _rigid(self, k: SimpleNamespace, oR: np.ndarray, P: np.ndarray, W: np.ndarray, qd: np.ndarray
               ) -> dict[str, np.ndarray]:
        m = k.mass[:, None]  # (n, 1)
        Sl = _cross(P, W)  # linear part of S at the base origin, (3, n, N)
        Vl, Va = _cumsum(Sl * qd), _cumsum(W * qd)
        Sdl = _cross(Va, Sl) + _cross(Vl, W)  # dS/dt = V x S (V_i or V_parent: S x S = 0)
        Sda = _cross(Va, W)
        Al, Aa = _cumsum(Sdl * qd), _cumsum(Sda * qd)
        # body inertias about the base origin: h = m c, J_O = R I R^T - m [c]x^2
        c = P + _mv_const(oR, k.lever.T)
        h = m * c
        Iw = _mm(_mm(oR, k.inertia.transpose(1, 2, 0)[..., None]), oR.transpose(1, 0, 2, 3))
        c2 = (c * c).sum(0)
        cc = c[:, None] * c[None]
        JO = Iw - m * cc
        for a in range(3):
            JO[a, a] += m * c2
        # time derivatives along qd: cdot = v_O + w x c, Iw' = [w]x Iw - Iw [w]x
        cdot = Vl + _cross(Va, c)
        hd = m * cdot
        WI = _cross(Va[:, None], Iw)  # [w]x Iw: column k = w x Iw[:, k]
        ccd = cdot[:, None] * c[None]
        JOd = WI + WI.transpose(1, 0, 2, 3) - m * (ccd + ccd.transpose(1, 0, 2, 3))
        cd2 = 2.0 * m * (c * cdot).sum(0)
        for a in range(3):
            JOd[a, a] += cd2
        # composites (subtree sums)
        rc = rcm = _subtree
        Mc = np.cumsum(k.mass[::-1])[::-1][:, None]
        hc, Jc, hdc, Jdc = rc(h), rcm(JO), rc(hd), rcm(JOd)
        # F_j = I^c_j S_j and its time derivative
        Fl = Mc * Sl + _cross(W, hc)
        Fa = _cross(hc, Sl) + _mv(Jc, W)
        Fdl = Mc * Sdl + _cross(Sda, hc) + _cross(W, hdc)
        Fda = _cross(hdc, Sl) + _cross(hc, Sdl) + _mv(Jdc, W) + _mv(Jc, Sda)
        SS = np.concatenate([Sl, W, Sdl, Sda], 0)  # [S; dS/dt] (12, n, N)
        FF = np.concatenate([Fl, Fa, Fdl, Fda], 0)  # [F; dF/dt]
        upper = self._upper
        X = SS[:6].transpose(2, 1, 0) @ FF[:6].transpose(2, 0, 1)  # S_i . F_j, (N, n, n)
        H = np.where(upper, X, X.swapaxes(1, 2))
        if np.any(k.armature):
            H += np.diag(k.armature)
        # dS_i/dt . F_j + S_i . dF_j/dt as one product over the 12 stacked components
        X = np.concatenate([SS[6:], SS[:6]], 0).transpose(2, 1, 0) @ FF.transpose(2, 0, 1)
        Hd = np.where(upper, X, X.swapaxes(1, 2))
        # c: momentum rate of each body with qdd = 0, summed over the subtree
        fl = m * Al + _cross(Aa, h) + _cross(Va, hd)
        fa = _cross(h, Al) + _mv(JO, Aa) + _cross(hd, Vl) + _mv(JOd, Va)
        cterm = (Sl * rc(fl)).sum(0) + (W * rc(fa)).sum(0)  # (n, N)
        gv = k.gravity[:, None, None]
        g = -((Sl * gv).sum(0) * Mc + (W * _cross(hc, gv)).sum(0))
        return {"H": H, "Hdot": Hd, "c": np.ascontiguousarray(cterm.T), "g": np.ascontiguousarray(g.T)}


def _cumsum(x: np.ndarray) -> np.ndarray:
    """Cumulative sum over the joint axis (-2), root to tip (a loop: numpy's strided cumsum is slow)."""
    out = x.copy()
    for i in range(1, x.shape[-2]):
        out[..., i, :] += out[..., i - 1, :]
    return out


def _subtree(x: np.ndarray) -> np.ndarray:
    """Sum over each joint's subtree (the joint and every joint after it, axis -2)."""
    out = x.copy()
    for i in range(x.shape[-2] - 2, -1, -1):
        out[..., i, :] += out[..., i + 1, :]
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product along the first axis (components first, broadcasting)."""
    shape = np.broadcast_shapes(a.shape, b.shape)
    out = np.empty(shape, np.result_type(a, b))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        np.multiply(a[j], b[k], out=out[i])
        out[i] -= a[k] * b[j]
    return out


def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B for (3, 3, ...) matrices, components first."""
    return A[:, 0, None] * B[None, 0] + A[:, 1, None] * B[None, 1] + A[:, 2, None] * B[None, 2]


def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x for (3, 3, ...) matrices and (3, ...) vectors."""
    return A[:, 0] * x[0] + A[:, 1] * x[1] + A[:, 2] * x[2]


def _mtv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A^T x for (3, 3, ...) matrices and (3, ...) vectors."""
    return A[0] * x[0] + A[1] * x[1] + A[2] * x[2]


def _mv_const(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x for (3, 3, ...) matrices and a constant vector x (3,) or (3, n) (broadcast on the samples)."""
    x = np.asarray(x)
    if x.ndim == 2:
        x = x[..., None]
    return A[:, 0] * x[0] + A[:, 1] * x[1] + A[:, 2] * x[2]
