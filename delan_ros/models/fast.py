"""Fused numpy inference of the DeLaN models (the speed path of :meth:`TrainedModel.predict`).

Computes exactly what :meth:`delan_ros.models.zoo.ZooModel.terms` computes (tested equal to
1e-10), with far fewer numpy calls and less work:

* the first layer's Jacobian uses the sparsity of d[cos q, sin q]/dq (no matmul), values and
  derivatives travel together as (N, 1 + n, width) so each layer is one matmul;
* no dH/dq tensor: with u = L^T qd, Ldot = sum_k dL/dq_k qd_k,
  Hdot = Ldot L^T + L Ldot^T and qd^T dH/dq_k qd = 2 sum_ij qd_i u_j dL/dq_k[i, j], a contraction
  of the raw network derivatives with a (N, 21) weight vector;
* the kinematic heads run only when a wrench is given (the Prediction holds only the torque they
  make), and the MKF torque J^T F is contracted directly from dR/dq (w_k . x = 1/2 <[x]x R, dR_k>);
* the nominal prior comes from :func:`nominal_terms_one` (Pinocchio, one sample), the Pinocchio
  loop (small batches) or the vectorised :class:`~delan_ros.models.nominal_batch.BatchNominal`
  (tool0 pose + Jacobian from ``BATCH_NOMINAL_MIN`` samples, rigid-body terms from ``BATCH_RIGID_MIN``);
* batches of ``FLOAT32_MIN_BATCH`` rows or more run the networks and the vectorised nominal prior in
  float32 (``batch_float32``, the default; 1.5x faster, current error ~1e-6 A), the assembly and
  the physics in float64; one sample always runs in float64;
* constant matrices (softplus of constrained parameters, split weights, gains) are cached;
  :func:`keep_heap_memory` (glibc ``mallopt``, process-wide) stops glibc from page-faulting the
  batch temporaries in on every call: an explicit opt-in of a program's ``main`` (the estimator
  node, ``delan bench``, ``delan replay``), never done by loading a model.

Friction calls the reference functions of :mod:`delan_ros.models.motor` (one source of truth).
Models with black-box residual / dissipation / input-matrix nets fall back to the reference path.
About 500 lines in one module on purpose: the kernels share the cached weights and the layout of
the (N, 1 + n, width) value / derivative stacks, one algorithm that reads best in one place.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import math
import sys
from typing import Any

import numpy as np

from delan_ros.models.nominal import nominal_terms
from delan_ros.models.terms.friction import held_states
from delan_ros.models.prediction import Prediction
from delan_ros.models.motor import motor_friction, motor_friction_constants, simple_friction
from delan_ros.models.networks import sigmoid, softplus
from delan_ros.models.lagrangian import n_cholesky

log = logging.getLogger(__name__)

BATCH_NOMINAL_MIN = 128  # from here on, the vectorised tool0 pose + Jacobian beat the Pinocchio loop
BATCH_RIGID_MIN = 512  # and the vectorised rigid-body terms (measured on one core, docs/models.md)
FLOAT32_MIN_BATCH = 64  # from here on the networks run in float32 (when FastPredictor.batch_float32)


_MALLOC_TUNED = False


def keep_heap_memory(mmap_threshold: int = 64 << 20, trim_threshold: int = 256 << 20) -> bool:
    """Let glibc keep freed heap memory instead of returning it to the OS after every call.

    The batch path allocates arrays of 0.1-1 MB; with glibc's defaults they are mmap-ed / trimmed
    and page-faulted in again on every call, which on this project's VM doubled the time of a
    batch of 1000. Process-wide and idempotent (real-time practice, like pre-faulting memory);
    arrays above ``mmap_threshold`` bytes still go straight to the OS. No-op off glibc.

    Returns:
        True when the setting is in effect.
    """
    global _MALLOC_TUNED
    if _MALLOC_TUNED or not sys.platform.startswith("linux"):
        return _MALLOC_TUNED
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
        _MALLOC_TUNED = bool(libc.mallopt(M_MMAP_THRESHOLD, mmap_threshold)) and \
            bool(libc.mallopt(M_TRIM_THRESHOLD, trim_threshold))
    except (OSError, AttributeError):  # not glibc
        _MALLOC_TUNED = False
    log.debug("glibc heap tuning for the fused inference: %s", _MALLOC_TUNED)
    return _MALLOC_TUNED


def supports(net: Any) -> bool:
    """True when :class:`FastPredictor` implements this zoo model (every head is ``fused``)."""
    return all(head.fused for head in net.heads) and net.config.activation in ("tanh", "softplus")


class _MLP:
    """Cached weights of one MLP head on the features [cos q, sin q] (forward and reverse mode)."""

    def __init__(self, P: dict[str, np.ndarray], prefix: str, n_layers: int, n: int, act: str) -> None:
        self.W = [np.ascontiguousarray(P[f"{prefix}.W{k}"]) for k in range(n_layers)]
        self.Wt = [np.ascontiguousarray(w.T) for w in self.W]
        self.b = [P[f"{prefix}.b{k}"] for k in range(n_layers)]
        self.tanh = act == "tanh"
        self.n = n
        # float32 copies for large batches (see FastPredictor.batch_float32)
        self._f32 = ([w.astype(np.float32) for w in self.W], [w.astype(np.float32) for w in self.Wt],
                     [b.astype(np.float32) for b in self.b])

    def _weights(self, dtype: np.dtype) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
        """(W, W^T, b) in the dtype of the input (float64 or float32)."""
        return self._f32 if dtype == np.float32 else (self.W, self.Wt, self.b)

    def _act_inplace(self, h: np.ndarray) -> np.ndarray:
        """Replace the pre-activation h by the activation; return its derivative."""
        if self.tanh:
            a = np.tanh(h, out=h)
            return 1.0 - a * a
        da = sigmoid(np, h)
        h[...] = softplus(np, h)
        return da

    def forward(self, X: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """Output rows (r, N, d_out) for input rows X (r, N, 2n): row 0 the features, rows 1.. tangents.

        Rows first, so that every row is contiguous (numpy's ufuncs are much slower on strided views).

        Returns:
            the output value (row 0) and its directional derivatives (rows 1..), and the activation
            derivatives of every hidden layer (for :meth:`vjp`).
        """
        r, N = X.shape[0], X.shape[1]
        das: list[np.ndarray] = []
        last = len(self.Wt) - 1
        Z = X
        _, Wts, bs = self._weights(X.dtype)
        for k, (Wt, b) in enumerate(zip(Wts, bs)):
            Y = (Z.reshape(r * N, Z.shape[2]) @ Wt).reshape(r, N, Wt.shape[1])  # one gemm for all rows
            Y[0] += b
            if k == last:
                return Y, das
            da = self._act_inplace(Y[0])
            if r > 1:
                Y[1:] *= da
            das.append(da)
            Z = Y
        raise ValueError("an MLP needs at least one layer")

    def vjp(self, G: np.ndarray, das: list[np.ndarray], c: np.ndarray, s: np.ndarray) -> np.ndarray:
        """sum_o G[j, :, o] dy_o/dq (r, N, n) for cotangents G (r, N, d_out) of the output (reverse mode)."""
        r, N = G.shape[0], G.shape[1]
        Ws = self._weights(G.dtype)[0]
        for k in range(len(self.W) - 1, -1, -1):
            W = Ws[k]
            G = (G.reshape(r * N, W.shape[0]) @ W).reshape(r, N, W.shape[1])
            if k > 0:
                G *= das[k - 1]
        n = self.n  # features [cos q, sin q]: d/dq_k = -sin q_k, cos q_k
        return c * G[:, :, n:] - s * G[:, :, :n]


class _Stack:
    """Several heads on the same features, evaluated together in forward mode (the one-sample path).

    The first layers are concatenated (one matmul), deeper layers are stacked (K, d_in, d_out) and
    run as one batched matmul; outputs are zero-padded to the widest head. Needs heads with the same
    activation and hidden widths; :meth:`forward` returns (K, r, d_max).
    """

    def __init__(self, heads: list[_MLP]) -> None:
        widths = {tuple(w.shape[0] for w in h.W[:-1]) for h in heads}
        if len(widths) != 1 or len({h.tanh for h in heads}) != 1:
            raise ValueError("heads of different shapes")
        self.heads, self.K, self.tanh = heads, len(heads), heads[0].tanh
        self.width = heads[0].W[0].shape[0]
        self.W0 = np.concatenate([h.Wt[0] for h in heads], 1)
        self.b0 = np.concatenate([h.b[0] for h in heads])
        self.Wk = [np.stack([h.Wt[k] for h in heads]) for k in range(1, len(heads[0].W) - 1)]
        self.bk = [np.stack([h.b[k] for h in heads])[:, None, :] for k in range(1, len(heads[0].W) - 1)]
        self.d_out = [h.W[-1].shape[0] for h in heads]
        d = max(self.d_out)
        self.Wl = np.zeros((self.K, self.width, d))
        self.bl = np.zeros((self.K, 1, d))
        for k, h in enumerate(heads):
            self.Wl[k, :, :self.d_out[k]] = h.Wt[-1]
            self.bl[k, 0, :self.d_out[k]] = h.b[-1]

    def forward(self, X: np.ndarray) -> np.ndarray:
        """Outputs (K, r, d_max) for input rows X (r, 2n): row 0 features, rows 1.. tangents."""
        r = X.shape[0]
        Y = X @ self.W0
        Y[0] += self.b0
        Y[1:] *= self.heads[0]._act_inplace(Y[0])
        Z = Y.reshape(r, self.K, self.width).swapaxes(0, 1)
        for W, b in zip(self.Wk, self.bk):
            Y = Z @ W
            Y[:, :1] += b
            Y[:, 1:] *= self.heads[0]._act_inplace(Y[:, 0])[:, None, :]
            Z = Y
        Y = Z @ self.Wl
        Y[:, :1] += self.bl
        return Y


def nominal_terms_one(robot_model: Any, q: np.ndarray, qd: np.ndarray, *, rigid: bool = True,
                      kinematics: str = "none") -> dict[str, np.ndarray]:
    """:func:`~delan_ros.models.nominal.nominal_terms` for one sample, (1, ...) arrays (kf: no p)."""
    import pinocchio as pin

    model, data = robot_model.model, robot_model.data
    q0, qd0 = q[0], qd[0]
    out: dict[str, np.ndarray] = {}
    if rigid:
        C = pin.computeCoriolisMatrix(model, data, q0, qd0)
        out["Hdot"] = (C + C.T)[None]
        out["c"] = (C @ qd0)[None]
        out["H"] = np.array(pin.crba(model, data, q0), ndmin=3)  # copies (Pinocchio reuses its buffers)
        out["g"] = np.array(pin.computeGeneralizedGravity(model, data, q0), ndmin=2)
    if kinematics == "kf":
        out["J_base"] = pin.computeFrameJacobian(model, data, q0, robot_model.tool0_id,
                                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[None]
        oMf = pin.updateFramePlacement(model, data, robot_model.tool0_id)
        out["R"] = np.array(oMf.rotation, ndmin=3)  # (the fast path needs no p)
    elif kinematics == "jf":
        out["J_local"] = pin.computeFrameJacobian(model, data, q0, robot_model.tool0_id,
                                                  pin.ReferenceFrame.LOCAL)[None]
    return out


class FastPredictor:
    """Fused inference of one supported zoo model (see :func:`supports`)."""

    def __init__(self, net: Any, P: dict[str, np.ndarray], drive_gain: np.ndarray,
                 robot_model: Any | None, *, batch_float32: bool = True) -> None:
        if not supports(net):
            raise ValueError(f"model '{net.spec.name}' has no fast inference path")
        self.net, self.P, self.spec, self.cfg = net, P, net.spec, net.config
        n = net.n
        self.n, self.m = n, n_cholesky(n)
        act = net.config.activation
        self.lv = _MLP(P, "lv", net.lv.n_layers, n, act)
        self.kin = None
        if self.spec.external == "kf":
            self.kin = _MLP(P, "knet", net.knet.n_layers, n, act)
        elif self.spec.external == "jf":
            self.kin = _MLP(P, "jnet", net.jnet.n_layers, n, act)
        # one sample: the heads together in forward mode (fewest numpy calls)
        self.stack = None
        try:
            self.stack = _Stack([self.lv] if self.kin is None else [self.lv, self.kin])
        except ValueError:  # heads of different shapes: one at a time
            pass
        rows, cols = np.tril_indices(n, -1)
        self.rows, self.cols = rows, cols
        self.diag_flat = np.arange(n) * (n + 1)
        self.off_flat = rows * n + cols
        self.offt_flat = cols * n + rows  # the same entries in L^T
        self.tri_flat = np.concatenate([self.diag_flat, self.off_flat])  # raw output order
        self.gain = drive_gain
        self.armature = None
        if self.spec.friction == "motor":
            self.armature = np.diag(P["armature_raw:sp"]) if "armature_raw:sp" in P else \
                np.diag(softplus(np, P["armature_raw"]))
            self.r = P["gear"] * np.exp(P["log_r"])
            self.offset = P["offset"] * drive_gain
            self.friction_constants = motor_friction_constants(np, P, "mf", self.r)
        self.robot_model = robot_model  # the prior, with the rigid-body model terms folded in
        self.additive_terms = [t for t in net.model_terms if not hasattr(t, "fold_prior")]  # models/terms
        self.nominal_rigid = net.nominal_rigid
        self.nominal_kin = net.nominal_kinematics
        self._batch_nominal = None
        self._k = np.arange(n)
        self._k1, self._kn = self._k + 1, self._k + n
        self.batch_float32 = batch_float32

    # -- nominal prior ---------------------------------------------------------------------------
    def nominal(self, q: np.ndarray, qd: np.ndarray, kinematics: str) -> dict[str, np.ndarray]:
        """Nominal terms for the rows of q (Pinocchio for small batches, vectorised for large)."""
        if q.shape[0] == 1:
            return nominal_terms_one(self.robot_model, q, qd, rigid=self.nominal_rigid,
                                     kinematics=kinematics)
        N = q.shape[0]
        vector_rigid = N >= BATCH_RIGID_MIN
        vector_kin = kinematics == "kf" and N >= BATCH_NOMINAL_MIN or kinematics != "none" and vector_rigid
        if not (vector_rigid or vector_kin):
            return nominal_terms(self.robot_model, q, qd, rigid=self.nominal_rigid, kinematics=kinematics)
        if self._batch_nominal is None:
            from delan_ros.models.nominal_batch import BatchNominal
            self._batch_nominal = BatchNominal(self.robot_model)
        rigid = self.nominal_rigid
        dtype = np.float32 if self.batch_float32 and N >= FLOAT32_MIN_BATCH else np.float64
        out = self._batch_nominal.terms(q.astype(dtype), qd.astype(dtype), rigid=rigid and vector_rigid,
                                        kinematics=kinematics if vector_kin else "none")
        if (rigid and not vector_rigid) or (kinematics != "none" and not vector_kin):
            out.update(nominal_terms(self.robot_model, q, qd, rigid=rigid and not vector_rigid,
                                     kinematics="none" if vector_kin else kinematics))
        return out

    # -- prediction ------------------------------------------------------------------------------
    def predict(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, wrench: np.ndarray | None,
                z: np.ndarray | None, states: dict[str, np.ndarray] | None = None) -> Prediction:
        """Prediction for validated (N, n) float64 inputs (z: presliding state or None; states: the
        stateful terms' states, see :mod:`delan_ros.models.terms`, or None)."""
        P, n, m = self.P, self.n, self.m
        N = q.shape[0]
        use_kin = wrench is not None and self.spec.external != "none"
        nom = None
        if self.nominal_rigid or (use_kin and self.nominal_kin != "none"):
            nom = self.nominal(q, qd, self.nominal_kin if use_kin else "none")
        if N == 1 and self.stack is not None:
            return self._predict_one(q, qd, qdd, wrench if use_kin else None, z, nom, states)
        # value and the rate along qd (forward mode), dV/dq and the quadratic term (reverse mode)
        dtype = np.float32 if self.batch_float32 and N >= FLOAT32_MIN_BATCH else np.float64
        X = np.empty((2, N, 2 * n), dtype=dtype)
        c, s = np.cos(q, out=X[0, :, :n]), np.sin(q, out=X[0, :, n:])  # in the networks' dtype
        np.multiply(s, qd, out=X[1, :, :n])
        X[1, :, :n] *= -1.0
        np.multiply(c, qd, out=X[1, :, n:])
        Y, das = self.lv.forward(X)
        y, rd = _f64(Y[0]), _f64(Y[1])
        # L and Ldot = sum_k dL/dq_k qd_k (flat row-major)
        ld = y[:, :n]
        sp = softplus(np, ld)
        sig = np.exp(ld - sp)  # sigmoid = d softplus / dx
        LL = np.zeros((3, N, n * n))  # L, Ldot and L^T, flat (a contiguous L^T: 4x faster products)
        LL[0][:, self.diag_flat] = sp + self.cfg.diag_shift
        LL[0][:, self.off_flat] = y[:, n:m]
        LL[2][:, self.diag_flat] = LL[0][:, self.diag_flat]
        LL[2][:, self.offt_flat] = y[:, n:m]
        LL[1][:, self.diag_flat] = sig * rd[:, :n]
        LL[1][:, self.off_flat] = rd[:, n:m]
        L, Ld, Lt = LL.reshape(3, N, n, n)
        H = L @ Lt
        A = Ld @ Lt
        Hdot = A + A.swapaxes(1, 2)
        # c = Hdot qd - 1/2 (qd^T dH/dq_k qd)_k with qd^T dH/dq_k qd = 2 sum_ij qd_i u_j dL/dq_k[i, j],
        # u = L^T qd: a contraction of the raw output derivatives with w; g = dV/dq
        u = (qd[:, None, :] @ L)[:, 0]
        G = np.zeros((2, N, m + 1), dtype=dtype)  # both as vector-Jacobian products
        G[0, :, :n] = qd * u * sig
        G[0, :, n:m] = qd[:, self.rows] * u[:, self.cols]
        G[1, :, m] = self.cfg.potential_scale
        back = self.lv.vjp(G, das, c, s)
        half_quad, g = _f64(back[0]), _f64(back[1])
        cor = (Hdot @ qd[:, :, None])[:, :, 0] - half_quad
        if self.armature is not None:
            H += self.armature
        if self.nominal_rigid:
            H += nom["H"]
            Hdot += nom["Hdot"]
            cor += nom["c"]
            g = g + nom["g"]
        inertial = (H @ qdd[:, :, None])[:, :, 0]
        tau_rb = inertial + cor + g
        if self.spec.friction == "motor":
            friction = motor_friction(np, P, "mf", qd, tau_rb, z if self.cfg.presliding else None, self.r,
                                      self.friction_constants)
            friction = friction + self.offset
        elif self.spec.friction == "simple":
            friction = simple_friction(np, P, "fr", qd)
        else:
            friction = np.zeros((N, n))
        states = held_states(self.cfg, states, z)
        for term in self.additive_terms:
            friction = friction + term.torque(np, P, q, qd, qdd, states)
        if use_kin:
            external = self._external(X[:1], c, s, wrench, nom, None)
        else:
            external = np.zeros((N, n))
        tau = tau_rb + friction + external
        return Prediction(current=tau / self.gain, tau=tau, tau_inertial=inertial, tau_coriolis=cor,
                          tau_gravity=g, tau_friction=friction, tau_external=external, H=H, Hdot=Hdot,
                          c=cor, g=g)

    def _predict_one(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, wrench: np.ndarray | None,
                     z: np.ndarray | None, nom: dict[str, np.ndarray] | None,
                     states: dict[str, np.ndarray] | None = None) -> Prediction:
        """:meth:`predict` for one sample (1, n): forward mode in all n directions, fewest numpy calls."""
        n, m = self.n, self.m
        v = qd[0]
        X = np.zeros((1 + n, 2 * n))  # row 0 the features [cos q, sin q], rows 1 + k their d/dq_k
        c, s = np.cos(q[0], out=X[0, :n]), np.sin(q[0], out=X[0, n:])
        X[self._k1, self._k] = -s
        X[self._k1, self._kn] = c
        Yall = self.stack.forward(X)  # (K, 1 + n, d)
        y, dY = Yall[0, 0], Yall[0, 1:, :m + 1]  # value, d/dq_k (n, m + 1)
        ld = y[:n]
        sp = np.logaddexp(0.0, ld)  # softplus
        sig = np.exp(ld - sp)  # its derivative
        LL = np.zeros((2, n * n))  # L and Ldot, flat
        LL[0, self.diag_flat] = sp + self.cfg.diag_shift
        LL[0, self.off_flat] = y[n:m]
        ldot = v @ dY[:, :m]  # sum_k dL/dq_k qd_k in the raw (lower-triangle) order
        ldot[:n] *= sig  # the diagonal through the softplus
        LL[1, self.tri_flat] = ldot
        L, Ld = LL.reshape(2, n, n)
        H = L @ L.T
        A = Ld @ L.T
        Hdot = A + A.T
        # c = Hdot qd - 1/2 (qd^T dH/dq_k qd)_k, qd^T dH/dq_k qd = 2 sum_ij qd_i u_j dL_ij/dq_k, u = L^T qd
        w = np.multiply.outer(v, v @ L).ravel()[self.tri_flat]
        w[:n] *= sig
        cor = Hdot @ v - dY[:, :m] @ w
        g = self.cfg.potential_scale * dY[:, m]
        if self.armature is not None:
            H += self.armature
        if self.nominal_rigid:
            H += nom["H"][0]
            Hdot += nom["Hdot"][0]
            cor += nom["c"][0]
            g += nom["g"][0]
        inertial = H @ qdd[0]
        tau_rb = (inertial + cor + g)[None]
        if self.spec.friction == "motor":
            friction = motor_friction(np, self.P, "mf", qd, tau_rb, z if self.cfg.presliding else None,
                                      self.r, self.friction_constants) + self.offset
        elif self.spec.friction == "simple":
            friction = simple_friction(np, self.P, "fr", qd)
        else:
            friction = np.zeros((1, n))
        states = held_states(self.cfg, states, z)
        for term in self.additive_terms:
            friction = friction + term.torque(np, self.P, q, qd, qdd, states)
        if wrench is None:
            external = np.zeros((1, n))
        else:
            external = self._external(X[None, None, 0], c[None], s[None], wrench, nom, Yall[1:])
        tau = tau_rb + friction + external
        return Prediction(current=tau / self.gain, tau=tau, tau_inertial=inertial[None], tau_coriolis=cor[None],
                          tau_gravity=g[None], tau_friction=friction, tau_external=external, H=H[None],
                          Hdot=Hdot[None], c=cor[None], g=g[None])

    def _external(self, x: np.ndarray, c: np.ndarray, s: np.ndarray, wrench: np.ndarray,
                  nom: dict[str, np.ndarray] | None, kin: np.ndarray | None) -> np.ndarray:
        """-J^T F [N m] (N, n) of the learned Jacobian for the tool0 wrench (N, 6).

        Args:
            x: (1, N, 2n) features; kin: the kinematic head's output and its q-derivatives
                (N, 1 + n, d) when already computed (forward mode), else None (reverse mode here).
        """
        residual = self.nominal_kin != "none"
        N = x.shape[1]
        if self.spec.external == "jf":
            jy = kin[:, 0] if kin is not None else _f64(self.kin.forward(x)[0][0])
            J = jy[:, :6 * self.n].reshape(N, 6, self.n)
            if residual:
                J = J + nom["J_local"]
            return -(wrench[:, None, :] @ J)[:, 0]
        # MKF: J^T F_base = (dp/dq)^T f_base + (w_k . R m)_k is the vector-Jacobian product of the
        # head's outputs [p, a1, a2] with the cotangent [f_base, G_a1, G_a2] (Gram-Schmidt R = [b1 b2 b3]:
        # G_a1 = (m3 b2 - (m2 + (a2.b1 / |u2|) m1) b3) / |a1|, G_a2 = m1 b3 / |u2|, m in tool0)
        if kin is not None:
            return self._external_kf_one(kin[0], wrench[0], nom)
        Y, das = self.kin.forward(x)
        ky = _f64(Y[0])
        a1, a2 = ky[:, 3:6], ky[:, 6:9]
        n1 = np.sqrt((a1 * a1).sum(1, keepdims=True))
        b1 = a1 / n1
        pr = (b1 * a2).sum(1, keepdims=True)
        u2 = a2 - pr * b1
        n2 = np.sqrt((u2 * u2).sum(1, keepdims=True))
        b2 = u2 / n2
        b3 = ((b1[:, :, None] * b2[:, None, :]).reshape(N, 9) @ _LEVI_CIVITA)  # b1 x b2
        R = np.empty((N, 3, 3))
        R[:, :, 0], R[:, :, 1], R[:, :, 2] = b1, b2, b3
        if residual:
            R = nom["R"] @ R  # R_nom R_d
        FM = R @ wrench.reshape(N, 2, 3).swapaxes(1, 2)  # (N, 3, 2): [f, m] in the base frame
        mo = wrench[:, 3:]
        G = np.empty((1, N, 9), dtype=x.dtype)
        G[0, :, :3] = FM[:, :, 0]
        G[0, :, 3:6] = (mo[:, 2:] * b2 - (mo[:, 1:2] + pr / n2 * mo[:, :1]) * b3) / n1
        np.multiply(mo[:, :1] / n2, b3, out=G[0, :, 6:])
        tau = _f64(self.kin.vjp(G, das, c, s)[0])
        if residual:
            tau += (FM.swapaxes(1, 2).reshape(N, 1, 6) @ nom["J_base"])[:, 0]
        return -tau

    def _external_kf_one(self, kin: np.ndarray, wrench: np.ndarray, nom: dict[str, np.ndarray] | None
                         ) -> np.ndarray:
        """The MKF torque of :meth:`_external` for one sample, the 3-vector algebra in Python floats.

        Args:
            kin: the head's output and its q-derivatives (1 + n, >= 9); wrench (6,) in tool0.
        """
        _, _, _, x1, y1, z1, x2, y2, z2 = kin[0, :9].tolist()
        f0, f1, f2, m0, m1, m2 = wrench.tolist()
        n1 = math.sqrt(x1 * x1 + y1 * y1 + z1 * z1)
        b10, b11, b12 = x1 / n1, y1 / n1, z1 / n1
        pr = b10 * x2 + b11 * y2 + b12 * z2
        u0, u1, u2 = x2 - pr * b10, y2 - pr * b11, z2 - pr * b12
        n2 = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        b20, b21, b22 = u0 / n2, u1 / n2, u2 / n2
        b30, b31, b32 = b11 * b22 - b12 * b21, b12 * b20 - b10 * b22, b10 * b21 - b11 * b20
        k, h = m1 + pr / n2 * m0, m0 / n2
        G = [(m2 * b20 - k * b30) / n1, (m2 * b21 - k * b31) / n1, (m2 * b22 - k * b32) / n1,
             h * b30, h * b31, h * b32]
        fd0 = b10 * f0 + b20 * f1 + b30 * f2  # R_d f
        fd1 = b11 * f0 + b21 * f1 + b31 * f2
        fd2 = b12 * f0 + b22 * f1 + b32 * f2
        if self.nominal_kin == "none":
            return -(kin[1:, :9] @ np.array([fd0, fd1, fd2, *G]))[None]
        md0 = b10 * m0 + b20 * m1 + b30 * m2  # R_d m
        md1 = b11 * m0 + b21 * m1 + b31 * m2
        md2 = b12 * m0 + b22 * m1 + b32 * m2
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = nom["R"][0].tolist()
        fb = [r00 * fd0 + r01 * fd1 + r02 * fd2, r10 * fd0 + r11 * fd1 + r12 * fd2,
              r20 * fd0 + r21 * fd1 + r22 * fd2]  # R_nom R_d f
        mb = [r00 * md0 + r01 * md1 + r02 * md2, r10 * md0 + r11 * md1 + r12 * md2,
              r20 * md0 + r21 * md1 + r22 * md2]
        # learned part: head derivatives . [f_base, G_a1, G_a2]; nominal part: J_nom^T [f_base, m_base]
        A = np.concatenate([kin[1:, :9], nom["J_base"][0].T], 1)
        return -(A @ np.array(fb + G + fb + mb))[None]


def _f64(x: np.ndarray) -> np.ndarray:
    """x as float64 (no copy when it already is)."""
    return np.asarray(x, dtype=np.float64)


_LEVI_CIVITA = np.zeros((9, 3))  # (a b^T).ravel() @ E = a x b
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[3 * _i + _j, _k], _LEVI_CIVITA[3 * _j + _i, _k] = 1.0, -1.0
