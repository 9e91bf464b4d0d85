"""Coulomb friction with memory (Dahl), a *stateful* additive term of the motor models.

    F = c z,   dz/dq = (sign(dq) - z) / x0   along the joint's path (CONTRACT section 6),

per joint, with c >= 0 [N m] (softplus) and x0 > 0 [rad] (x0 = X0_START exp(raw)) both learned. z keeps
its value while the joint stands still (the holding friction depends on the direction the joint
arrived from) and needs about x0 of travel to turn after a reversal. The path is that of q after the
motor model's play operator (``presliding_play``, :func:`delan_ros.models.motor.play_operator`), so
the one-quantum position flicker of the logs at standstill does not erase the memory. Per sample
the ODE is integrated exactly: z_k = s_k + (z_{k-1} - s_k) exp(-|dq_k| / x0), an affine recurrence
in z, so a whole sequence is a log2(N)-step parallel scan (:func:`presliding_state`,
:func:`memory_state` with the sensitivity dz/d(log x0) for training).

The state is carried causally (docs/models.md, "Friction with memory"):

* inference: :class:`~delan_ros.models.trained.TrainedModel` keeps the last played position and z
  between ``predict`` calls (streaming == one offline call); ``reset_state()`` (the estimator core
  calls it on every gap) starts again at z = 0;
* training: the state of every training sample is computed along its own trajectory by a causal
  pass over the whole ordered training set, with its sensitivity to x0
  (:meth:`FrictionMemoryTerm.sequence_state`), so the loss sees the history the state needs and the
  gradient reaches x0 through it; batches then pick their rows. (A differentiable torch scan per
  step cost 150 ms at 35k samples, 20 s per epoch; the cached pass costs a few per epoch.)

Why Dahl and not LuGre or Maxwell-slip: see docs/models.md (the real UR10e data shows one
direction memory per joint, no velocity dependence of it beyond the Stribeck term, and a bank of
Maxwell-slip elements of 0.3-100 mrad gained nothing held out over a single Dahl state).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from delan_ros.models.motor import play_operator, presliding_state
from delan_ros.models.networks import inverse_softplus, positive

X0_START = 2e-3  # initial Dahl length x0 [rad] (4x the fixed presliding length of the motor model)
STATE_KEY = "friction_memory_z"  # the state's key in the ``nominal`` / ``states`` dicts
X0_GRID = (5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2)  # least-squares start: candidate x0 [rad]
REFRESH = 0.02  # training: redo the exact causal pass once log x0 moved by this much


def path_increments(q: np.ndarray, play: float, trajectory: np.ndarray | None = None) -> np.ndarray:
    """Played-path increments dq (N, n) of whole trajectories, 0 at the first sample of each."""
    q = np.asarray(q, dtype=np.float64)
    qe = play_operator(q, play, trajectory=trajectory) if play > 0 else q
    dq = np.diff(qe, axis=0, prepend=qe[:1])
    if trajectory is not None:
        starts = np.flatnonzero(np.diff(np.asarray(trajectory)) != 0) + 1
        dq[starts] = 0.0
    return dq


def affine_scan(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """x (N, n) of x_k = A_k x_{k-1} + B_k from x_{-1} = 0: a log2(N)-step parallel scan (numpy)."""
    A, B = A.copy(), B.copy()
    step = 1
    while step < len(A):  # (a, b) o (a', b') = (a a', a b' + b); right-hand sides use the old values
        B[step:] = A[step:] * B[:-step] + B[step:]
        A[step:] = A[step:] * A[:-step]
        step *= 2
    return B


def memory_state(dq: np.ndarray, x0: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dahl state z (N, n) of consecutive played-path increments and its sensitivity dz/d(log x0).

    Args:
        dq: path increments (N, n) [rad]; x0: Dahl lengths (n,) [rad];
        start: (N,) bool, True where a trajectory starts (z restarts at 0 there).
    Returns:
        (z, w): z_k = a_k z_{k-1} + (1 - a_k) s_k with a_k = exp(-|dq_k| / x0), s_k = sign(dq_k), and
        w_k = dz_k / d(log x0) = a_k w_{k-1} + a_k (|dq_k| / x0) (z_{k-1} - s_k), both affine
        recurrences solved by :func:`affine_scan`.
    """
    u = np.minimum(np.abs(dq) / x0, 50.0)
    A = np.exp(-u)
    A[start] = 0.0  # a start forgets everything before it (dq = 0 there, so z = w = 0)
    s = np.sign(dq)
    z = affine_scan(A, (1.0 - A) * s)
    z_before = np.concatenate([np.zeros((1, dq.shape[1])), z[:-1]])
    w = affine_scan(A, A * u * (z_before - s))
    return z, w


class FrictionMemoryTerm:
    """c z with the Dahl state z: parameters ``fmem_c_raw``, ``fmem_x0_raw`` (n,), buffer ``fmem_x0_scale``."""

    name = "friction_memory"
    flag = "friction_memory"
    stateful = True
    old_files = {"friction_memory": False}  # model files from before the term

    def applies(self, spec: Any, config: Any) -> bool:
        return bool(getattr(config, self.flag, False)) and spec.rigid and spec.friction == "motor"

    def register(self, net: Any) -> None:
        n = net.n
        net.register_buffer("fmem_x0_scale", torch.full((n,), X0_START, dtype=torch.float64))
        net.register_parameter("fmem_c_raw", torch.nn.Parameter(torch.as_tensor(
            inverse_softplus(np.full(n, 1e-3)))))
        net.register_parameter("fmem_x0_raw", torch.nn.Parameter(torch.zeros(n, dtype=torch.float64)))

    @staticmethod
    def x0(xp: Any, P: dict[str, Any]) -> Any:
        """Dahl lengths x0 (n,) [rad]."""
        return P["fmem_x0_scale"] * xp.exp(P["fmem_x0_raw"])

    # -- state ----------------------------------------------------------------------------------
    def training_tensors(self, net: Any, robot: Any, q: np.ndarray, qd: np.ndarray,
                         qdd: np.ndarray) -> dict[str, np.ndarray]:
        """No per-row data: the state needs the ordered trajectories (:meth:`sequence_data`)."""
        return {}

    def sequence_data(self, net: Any, q: np.ndarray, trajectory: np.ndarray) -> dict[str, np.ndarray]:
        """Per-sample data of whole ordered trajectories for :meth:`sequence_state`."""
        starts = np.r_[True, np.diff(np.asarray(trajectory)) != 0]
        return {"dq": path_increments(q, net.config.presliding_play, trajectory), "start": starts,
                "x0_scale": net.fmem_x0_scale.detach().numpy()}

    def sequence_state(self, P: dict[str, torch.Tensor], data: dict[str, Any],
                       rows: torch.Tensor | None = None) -> torch.Tensor:
        """z of the ordered training set (its ``rows``), torch, with the gradient to x0.

        The exact causal pass (:func:`memory_state`, numpy) runs at a reference x0 and is cached in
        ``data``; between passes z is its first-order expansion z_ref + w (log x0 - log x0_ref),
        and the pass is redone once log x0 has moved by more than :data:`REFRESH` (the expansion's
        error stays below ~REFRESH^2 |d2z|).
        """
        theta = P["fmem_x0_raw"]
        ref = data.get("ref")
        if ref is None or float((theta.detach() - ref[0]).abs().max()) > REFRESH:
            t0 = theta.detach().clone()
            z_np, w_np = memory_state(data["dq"].numpy(),
                                      self.x0(np, {"fmem_x0_scale": data["x0_scale"],
                                                   "fmem_x0_raw": t0.numpy()}),
                                      data["start"].numpy())
            ref = data["ref"] = (t0, torch.as_tensor(z_np), torch.as_tensor(w_np))
            data["passes"] = data.get("passes", 0) + 1
        t0, z, w = ref
        if rows is not None:
            z, w = z[rows], w[rows]
        return torch.clamp(z + w * (theta - t0), -1.0, 1.0)

    def state(self, P: dict[str, np.ndarray], q_played: np.ndarray, q_prev: np.ndarray | None,
              z_prev: np.ndarray | None) -> np.ndarray:
        """z (N, n) of consecutive played positions continuing from (q_prev, z_prev) (numpy)."""
        return presliding_state(q_played, self.x0(np, P), q_prev=q_prev, z_prev=z_prev)

    # -- torque ---------------------------------------------------------------------------------
    def torque(self, xp: Any, P: dict[str, Any], q: Any, qd: Any, qdd: Any, nominal: Any) -> Any:
        """c z (N, n) [N m]; z from ``nominal[STATE_KEY]`` (absent: z = 0, no memory)."""
        z = None if nominal is None else nominal.get(STATE_KEY)
        if z is None:
            return qd * 0.0
        return positive(xp, P, "fmem_c_raw") * z

    def least_squares(self, net: Any, robot: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                      state: np.ndarray | None = None) -> np.ndarray:
        """Columns (N, n, n) of c: z at the starting x0 (``state``, computed along the trajectories)."""
        z = np.zeros_like(qd) if state is None else state
        return z[:, :, None] * np.eye(z.shape[1])[None]

    def least_squares_bounds(self, net: Any) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(net.n), np.full(net.n, np.inf)

    def refine_least_squares(self, net: Any, data: dict[str, Any], idx: np.ndarray,
                             residual: np.ndarray) -> dict[str, list[float]]:
        """Pick x0 per joint from :data:`X0_GRID` on the least-squares start's residual, and its c.

        Args:
            data: :meth:`sequence_data` of the fitted trajectories; idx: the fitted rows;
            residual: (len(idx), n) torque the start leaves *with* this term's column removed [N m].
        """
        best = [(np.inf, 0.0, 0.0)] * net.n
        for x0 in X0_GRID:
            z, _ = memory_state(data["dq"], np.full(net.n, x0), data["start"])
            z = z[idx]
            c = np.maximum((z * residual).sum(0) / np.maximum((z * z).sum(0), 1e-12), 0.0)
            sse = ((residual - c * z) ** 2).sum(0)
            best = [b if b[0] <= sse[j] else (sse[j], x0, c[j]) for j, b in enumerate(best)]
        x0s = np.array([b[1] for b in best])
        with torch.no_grad():
            net.fmem_x0_raw.copy_(torch.as_tensor(np.log(x0s / net.fmem_x0_scale.numpy())))
        logs = self.set_least_squares(net, np.array([b[2] for b in best]))
        logs["friction_memory_x0"] = x0s.tolist()
        return logs

    def set_least_squares(self, net: Any, x: np.ndarray) -> dict[str, list[float]]:
        with torch.no_grad():
            net.fmem_c_raw.copy_(torch.as_tensor(inverse_softplus(np.maximum(x, 1e-4))))
        return {"friction_memory_c": [float(v) for v in x]}
