"""Motor dynamics (paper section 3.1, Eqs. 7-9) and the presliding state, for numpy or torch.

Friction (joint side), with every coefficient constrained non-negative through softplus:

    tau_F = r (r k_v qd + tanh(r qd / eps) T_c) + r T_s tanh(qd / eps_s) + r T_p z,
    T_c = T_dir where qd * tau_rb >= 0 (the motor drives the load), T_rev otherwise (Eq. 8-9),

r the gear ratio, eps a learnable per-joint velocity scale (motor side; eps / r rad/s on the joint
side, initialised larger than the paper's fixed small value so that the model can learn a soft
Coulomb transition). Two standstill terms are *not in the paper*: ``T_s tanh(qd / eps_s)`` with
eps_s = 1e-4 rad/s (the velocity resolution of the logs) is a stiction level carried by the sign of
the micro-motion the controller measures while the joint "stands" (on the real UR10e 6-31 % of the
|qd| < 0.01 rad/s samples have a non-zero velocity reading), and ``T_p z``: z in [-1, 1] is a
Dahl-type state that remembers the last direction of motion. It evolves with the joint *path*,
dz/dq = (sign(dq) - z) / delta, exactly integrated per sample as
``z_k = s_k + (z_{k-1} - s_k) exp(-|q_k - q_{k-1}| / delta)``; at standstill z keeps its value, so
the model can predict the holding (stiction) current after a stop, which a memoryless friction model
cannot. The path is that of q after a play (backlash) operator of width w (:func:`play_operator`),
so that sub-quantum position flicker at standstill does not erase the memory. Current:
i = tau / (r k_t) with r, k_t learnable and initialised from params/*.yaml.

Rotor acceleration (also not in the paper, :func:`rotor_torque`): the rotor inertia is driven by
the motor current directly, so the current of sample k also pays for the *raw* velocity step that
follows it, a_k = (qd_{k+1} - qd_k) / dt (:func:`motor_acceleration`), not only for the 10 Hz
low-passed qdd that the rigid body and the armature see: tau_rot = I_r (a - qdd), I_r >= 0 per
joint. The term needs the next sample, so it exists only where the caller passes a (offline:
training, evaluation); the streaming estimator passes none and gets the term-free model.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from delan_ros.models.networks import Array, Params, positive


def presliding_state(q: np.ndarray, delta: np.ndarray, *, q_prev: np.ndarray | None = None,
                     z_prev: np.ndarray | None = None,
                     trajectory: np.ndarray | None = None) -> np.ndarray:
    """Presliding (direction memory) state z (N, n) of consecutive samples, vectorised.

    Args:
        q: joint positions (N, n) [rad], consecutive samples in time.
        delta: presliding length (n,) [rad] (path after which z has moved 63 % towards sign(dq)).
        q_prev, z_prev: the sample before q[0] and its state (streaming); None starts at z = 0.
        trajectory: (N,) ids; the state restarts at 0 where the id changes.
    Returns:
        z (N, n), each in [-1, 1].
    """
    q = np.asarray(q, dtype=np.float64)
    delta = np.broadcast_to(np.asarray(delta, dtype=np.float64), q.shape[1:])
    if np.any(delta <= 0):
        raise ValueError(f"presliding length must be positive, got {delta}")
    if trajectory is not None:
        trajectory = np.asarray(trajectory)
        cuts = np.flatnonzero(np.diff(trajectory) != 0) + 1
        if len(cuts):
            parts = np.split(np.arange(len(q)), cuts)
            out = [presliding_state(q[p], delta, q_prev=q_prev if k == 0 else None,
                                    z_prev=z_prev if k == 0 else None) for k, p in enumerate(parts)]
            return np.concatenate(out)
    z0 = np.zeros(q.shape[1]) if z_prev is None else np.asarray(z_prev, dtype=np.float64)
    first = q[:1] if q_prev is None else np.asarray(q_prev, dtype=np.float64).reshape(1, -1)
    dq = np.diff(np.concatenate([first, q]), axis=0)
    if len(q) == 1:  # the streaming case, one sample per call
        a = np.exp(-np.abs(dq[0]) / delta)
        s = np.sign(dq[0])
        return (s + (z0 - s) * a)[None]
    # z_k = a_k z_{k-1} + b_k with a_k = exp(-|dq_k| / delta), b_k = (1 - a_k) s_k: an affine
    # recurrence, solved for all joints at once by a log2(N)-step parallel scan of the compositions
    # (a, b) o (a', b') = (a a', a b' + b) (all a in (0, 1]: no overflow, whatever delta)
    A = np.exp(-np.minimum(np.abs(dq) / delta, 50.0))  # e^-50: fully saturated
    B = (1.0 - A) * np.sign(dq)
    step = 1
    while step < len(q):
        B[step:] = A[step:] * B[:-step] + B[step:]  # right-hand sides use the previous values
        A[step:] = A[step:] * A[:-step]
        step *= 2
    return np.clip(A * z0 + B, -1.0, 1.0)


def play_operator(q: np.ndarray, width: float | np.ndarray, *, q_prev: np.ndarray | None = None,
                  trajectory: np.ndarray | None = None) -> np.ndarray:
    """Backlash (play) operator e_k = clip(e_{k-1}, q_k - w, q_k + w) of consecutive samples, vectorised.

    Positions that flicker by less than the play width around a resting point leave the output
    unchanged, so the presliding state fed with it keeps its memory at standstill. (The real UR10e
    logs quantise q to 1e-4 rad and flicker by one quantum at 10-30 % of the standstill samples;
    fed raw, this flicker walks z towards 0 within seconds.) During motion the output lags q by w.

    Args:
        q: joint positions (N, n) [rad]; width: play half-width w >= 0 (scalar or (n,)) [rad].
        q_prev: the output for the sample before q[0] (streaming); None starts at e_0 = q_0.
        trajectory: (N,) ids; the operator restarts where the id changes.
    Returns:
        filtered positions (N, n) [rad].
    """
    q = np.asarray(q, dtype=np.float64)
    w = np.broadcast_to(np.asarray(width, dtype=np.float64), q.shape[1:])
    if np.any(w < 0):
        raise ValueError(f"play width must be >= 0, got {width}")
    if len(q) == 0:
        return q.copy()
    if trajectory is not None:
        trajectory = np.asarray(trajectory)
        cuts = np.flatnonzero(np.diff(trajectory) != 0) + 1
        if len(cuts):
            parts = np.split(np.arange(len(q)), cuts)
            return np.concatenate([play_operator(q[p], w, q_prev=q_prev if k == 0 else None)
                                   for k, p in enumerate(parts)])
    # each step is a clamp to [lo_k, hi_k]; clamps compose into clamps, so the prefix compositions
    # come from a log2(N)-step parallel scan: (outer o inner) = [clip(lo_in, lo_out, hi_out),
    # clip(hi_in, lo_out, hi_out)]
    lo, hi = q - w, q + w
    step = 1
    while step < len(q):
        lo_in, hi_in = lo[:-step], hi[:-step]
        lo_out, hi_out = lo[step:], hi[step:]
        lo_new = np.minimum(np.maximum(lo_in, lo_out), hi_out)
        hi_new = np.minimum(np.maximum(hi_in, lo_out), hi_out)
        lo = np.concatenate([lo[:step], lo_new])
        hi = np.concatenate([hi[:step], hi_new])
        step *= 2
    e0 = q[0] if q_prev is None else np.asarray(q_prev, dtype=np.float64).reshape(-1)
    return np.minimum(np.maximum(e0, lo), hi)


def presliding_from_path(q: np.ndarray, delta: np.ndarray, play: float, *,
                         trajectory: np.ndarray | None = None) -> np.ndarray:
    """Presliding state z (N, n) of whole trajectories: :func:`presliding_state` of the played q."""
    if play > 0:
        q = play_operator(q, play, trajectory=trajectory)
    return presliding_state(q, delta, trajectory=trajectory)


def motor_acceleration(qd: np.ndarray, t: np.ndarray, trajectory: np.ndarray | None = None
                       ) -> np.ndarray:
    """Raw forward-difference acceleration a_k = (qd_{k+1} - qd_k) / (t_{k+1} - t_k) (N, n) [rad/s^2].

    The last sample of each trajectory repeats the previous step (backward difference).

    Args:
        qd: joint velocities (N, n) [rad/s], consecutive samples; t: their times (N,) [s].
        trajectory: (N,) ids; differences never cross a change of id.
    Returns:
        accelerations (N, n) [rad/s^2].
    """
    qd = np.asarray(qd, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    if t.shape[0] != qd.shape[0]:
        raise ValueError(f"{t.shape[0]} times for {qd.shape[0]} velocity samples")
    ids = np.zeros(len(t), dtype=np.int64) if trajectory is None else np.asarray(trajectory)
    out = np.empty_like(qd)
    cuts = np.flatnonzero(np.diff(ids) != 0) + 1
    for idx in np.split(np.arange(len(t)), cuts):
        if len(idx) < 2:
            raise ValueError("a trajectory needs at least 2 samples for the motor acceleration")
        dt = np.diff(t[idx])
        if np.any(dt <= 0):
            raise ValueError("times must increase strictly inside a trajectory")
        step = np.diff(qd[idx], axis=0) / dt[:, None]
        out[idx] = np.concatenate([step, step[-1:]])
    return out


def rotor_torque(xp: Any, P: Params, prefix: str, qdd: Array, qdd_motor: Array) -> Array:
    """Torque [N m] (N, n) of the rotor inertia on the raw acceleration: I_r (qdd_motor - qdd), I_r >= 0.

    Args:
        P: raw parameter ``{prefix}_ir_raw`` (n,) (I_r = softplus(raw) [kg m^2], joint side).
        qdd: the (low-passed) accelerations of the rigid-body terms (N, n) [rad/s^2].
        qdd_motor: :func:`motor_acceleration` of the same samples (N, n) [rad/s^2].
    """
    return positive(xp, P, f"{prefix}_ir_raw") * (qdd_motor - qdd)


def motor_friction_constants(xp: Any, P: Params, prefix: str, r: Array) -> tuple[Array, ...]:
    """The parameter-only factors of :func:`motor_friction` (cached by the fast inference path)."""
    t_scale = P[f"{prefix}_t_scale"]
    k_v = positive(xp, P, f"{prefix}_kv_raw") * P[f"{prefix}_kv_scale"]
    t_dir = positive(xp, P, f"{prefix}_tdir_raw") * t_scale
    t_rev = positive(xp, P, f"{prefix}_trev_raw") * t_scale
    eps = positive(xp, P, f"{prefix}_eps_raw") * P[f"{prefix}_eps_scale"]
    r_t_s = r * (positive(xp, P, f"{prefix}_ts_raw") * t_scale)
    r_t_p = r * (positive(xp, P, f"{prefix}_tp_raw") * t_scale)
    return r * k_v, t_dir, t_rev, eps, r_t_s, P[f"{prefix}_eps_s"], r_t_p


def motor_friction(xp: Any, P: Params, prefix: str, qd: Array, tau_rb: Array, z: Array | None,
                   r: Array, constants: tuple[Array, ...] | None = None) -> Array:
    """Friction torque [N m] (N, n) of paper Eq. 7-9 (+ presliding ``T_p z`` when z is given).

    Args:
        P: raw parameters ``{prefix}_kv_raw``, ``_tdir_raw``, ``_trev_raw``, ``_eps_raw``, ``_tp_raw``
           ``_ts_raw`` (n,) and buffers ``_kv_scale``, ``_t_scale``, ``_eps_scale``, ``_eps_s`` (n,)
           (positive scales).
        qd: joint velocities (N, n); tau_rb: rigid-body torque (N, n) selecting T_dir / T_rev.
        z: presliding state (N, n) or None; r: gear ratio (n,).
        constants: :func:`motor_friction_constants` of the same P and r, or None (computed here).
    """
    r_k_v, t_dir, t_rev, eps, r_t_s, eps_s, r_t_p = (
        motor_friction_constants(xp, P, prefix, r) if constants is None else constants)
    t_c = xp.where(qd * tau_rb >= 0, t_dir, t_rev)
    tau = r * (r_k_v * qd + xp.tanh(r * qd / eps) * t_c)
    tau = tau + r_t_s * xp.tanh(qd / eps_s)
    if z is not None:
        tau = tau + r_t_p * z
    return tau


def simple_friction(xp: Any, P: Params, prefix: str, qd: Array) -> Array:
    """Viscous + symmetric Coulomb friction b qd + f_c tanh(qd / 0.01) [N m] (Lutter & Peters 2023)."""
    b = positive(xp, P, f"{prefix}_b_raw") * P[f"{prefix}_scale"]
    fc = positive(xp, P, f"{prefix}_fc_raw") * P[f"{prefix}_scale"]
    return b * qd + fc * xp.tanh(qd / 0.01)
