"""Sensorless tool wrench: the environment wrench on the flange (tool0 axes) from the external joint
torque, tau_ext = J_tool0(q)^T F, with the model's own kinematics (no ROS).

* Jacobian: the learned one of delan-mkf (J_base rotated into tool0 with the learned R) and
  delan-mjf (J_local), the nominal Pinocchio one otherwise (:func:`tool_jacobian`).
* Solve: weighted damped least squares, F = argmin |W^(1/2) (A F - tau)|^2 + damping, A = J^T (6 x 6) or,
  in ``force`` mode (a point force at tool0, moments taken as zero), A = J_v^T (6 x 3); W = diag(1 /
  sigma_j^2) from the per-joint free-motion torque residual of the model (stored in the model file
  at training time), so joints the model explains well weigh more. Damped only in the directions
  that get singular (selective damping on the SVD W^(1/2) A = U S V^T): a singular value s_i with
  rho_i = s_i / s_max < eps gets 1 / s_i -> s_i / (s_i^2 + lam_i^2), lam_i^2 = (damping s_max)^2
  (1 - (rho_i / eps)^2) (Nakamura / Maciejewski, relative so it does not depend on the units of
  sigma); the other directions stay the exact weighted least squares. eps = singular_epsilon x
  min(w) / max(w): the weights alone spread the spectrum by up to max(w) / min(w) (a trained
  model's wrist joints are ~20x better known than its base), and that is no singularity.
* Contact-point prior (``wrench`` mode, ``lever_arm`` > 0): a contact is a force at a point r
  near tool0, so its moment is M = r x F: perpendicular to F and of size ~ |r| |F|. The solve
  takes that as a prior M ~ N(0, C) (std ``lever_arm`` max(|F|, 1 N) across F, a tenth of it
  along F, F from the point-force solve) and marginalises it: a 3-unknown solve of tau = A_v F + e
  with Cov(e) = diag(sigma^2) + A_m C A_m^T, M its posterior mean. Zeroing a small moment (the
  point force) makes the wrist joints explain it with force, about |M| / 0.1 m of error; leaving
  it free (6-D) lets the torque noise into the force; the prior keeps the moment a contact point
  can make and sheds the rest. Where the moment's uncertainty would leave a force direction
  unobservable that the point force keeps, the point force stays. ``lever_arm`` = 0: point force.
* Moment test (``wrench`` mode): the free moment is kept only where the constraint does not
  explain it. The residual the constrained solve leaves, (A_v F - tau)^T Cov(e)^-1 (A_v F - tau),
  minus that of the 6-D solve is chi-square with 3 dof when the moment is what the constraint
  allows: M^T (Cov(M) + C)^-1 M of the 6-D solve's M (C = 0 for the point force); below
  ``moment_test`` the sample gets the constrained solution (less noise in the force), above it (a
  longer lever arm, a torsion) the 6-D one. ``moment_test`` = 0: always 6-D.
* Uncertainty: per-axis standard deviation sqrt(diag(P diag(sigma^2) P^T)), P the solve's map;
  sigma per sample from the calibrated residual spread when the model has one (core).
* Observability: a direction of the weighted map whose std 1 / s_i exceeds ``max_std`` cannot be
  told from these torques: it is left out (the estimate is projected onto the observable
  subspace) and its variance counts as max_std^2 in the std, so an axis along it reports
  std >= max_std (:func:`observable`: False) instead of hundreds of newtons with full confidence.
* Bias: :meth:`WrenchEstimator.zero` subtracts the mean of the recent raw estimates from then on,
  as users zero an F/T sensor before a task.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

WRENCH_MODES = ("wrench", "force")
WRENCH_SOURCES = ("residual", "external_torque")
Jacobian = Callable[[np.ndarray], np.ndarray]


def tool_jacobian(model: Any, robot: Any) -> tuple[Jacobian, str]:
    """q (N, 6) -> J_tool0 (N, 6, 6) (rows [v, omega] of tool0 in tool0 axes) and its source name:
    ``learned (kf)`` / ``learned (jf)`` for models with an external-force head, else ``nominal``."""
    net = getattr(model, "net", None)
    external = getattr(getattr(net, "spec", None), "external", None)
    if external in ("kf", "jf") and hasattr(net, "kinematic_terms"):
        from delan_ros.models.inference import nominal_terms

        prior = net.nominal_kinematics != "none"

        def learned(q: np.ndarray) -> np.ndarray:
            nominal = None
            if prior:
                nominal = nominal_terms(model.robot_model, q, q, rigid=False, kinematics=external)
            kin = net.kinematic_terms(np, model.P, q, nominal=nominal)
            if external == "jf":
                return kin["J_local"]
            Rt = np.swapaxes(kin["R"], -1, -2)
            J = kin["J_base"]
            return np.concatenate([Rt @ J[:, :3], Rt @ J[:, 3:]], axis=1)

        return learned, f"learned ({external})"

    import pinocchio as pin

    local = pin.ReferenceFrame.LOCAL  # rows [v, omega] of tool0 in tool0 axes

    def nominal(q: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(q, dtype=float)
        J = [pin.computeFrameJacobian(robot.model, robot.data, qk, robot.tool0_id, local) for qk in q]
        return np.array(J[0], order="C")[None] if len(J) == 1 else np.stack(J)  # one row: no stack

    return nominal, "nominal"


def cached_jacobian(jacobian: Jacobian) -> Jacobian:
    """``jacobian`` remembering its last call: the contact test's force statistic and the wrench
    ask for the same rows one after the other, so they are computed once."""
    last: list[Any] = []  # (shape, dtype, bytes) of the last q, its Jacobian

    def cached(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q)
        key = (q.shape, q.dtype, q.tobytes())  # cheaper than array_equal at batch 1
        if last and last[0] == key:
            return last[1]
        J = jacobian(q)
        last[:] = [key, J]
        return J

    return cached


@dataclass(frozen=True)
class WrenchConfig:
    """Settings of the wrench estimate (ROS parameters ``wrench_*`` of params/estimator.yaml)."""

    mode: str = "wrench"  # "wrench": force and moment; "force": point force at tool0, moments 0
    source: str = "residual"  # joint torque used: momentum-observer residual or external_torque
    damping: float = 0.05  # lam_max / s_max of the damped least squares
    singular_epsilon: float = 0.02  # no damping while s_min / s_max of J^T stays above it
    zero_samples: int = 50  # raw estimates averaged by zero()
    moment_test: float = 11.34  # chi-square(3) 99 %: a moment below it is a contact point's; 0: always 6-D
    max_std: float = 25.0  # a direction known worse than this [N, N m] is unobservable: left out
    lever_arm: float = 0.0  # [m] contacts act within about this of tool0 (moment prior); 0: point force

    def __post_init__(self) -> None:
        if self.mode not in WRENCH_MODES:
            raise ValueError(f"wrench_mode must be one of {WRENCH_MODES}, got {self.mode!r}")
        if self.source not in WRENCH_SOURCES:
            raise ValueError(f"wrench_source must be one of {WRENCH_SOURCES}, got {self.source!r}")
        if (not self.damping >= 0 or not self.singular_epsilon > 0 or self.zero_samples < 1
                or not 0 <= self.moment_test < np.inf or not self.max_std > 0
                or not 0 <= self.lever_arm < np.inf):
            raise ValueError("wrench_damping >= 0, wrench_singular_epsilon > 0, "
                             "wrench_zero_samples >= 1, finite wrench_moment_test >= 0, "
                             "wrench_max_std > 0 and finite wrench_lever_arm >= 0 required")


def _damped_solve(A: np.ndarray, tau: np.ndarray, sigma: np.ndarray, config: WrenchConfig,
                  whiten: np.ndarray | None = None, spread: np.ndarray | None = None
                  ) -> tuple[np.ndarray, ...]:
    """Weighted selectively damped least squares of tau = A x (A (N, 6, k)): x (N, k), its std
    (N, k), the weighted squared residual |W^(1/2) (A x - tau)|^2 (N,), the number of directions
    left out as unobservable (N,) and the weighted residual vector (N, 6). ``whiten`` (N, 6, 6):
    W^(1/2) of a full noise covariance (its inverse square root) instead of diag(1 / sigma); sigma
    (N, 6) still sets the damping threshold. ``spread``: min(w) / max(w) per row (N, 1) when the
    caller has it (:func:`_weight_spread` of the same sigma). Written for batch 1 too (the node's
    per-sample path): reductions as ufunc ``reduce`` / ``count_nonzero``, no boolean-mask writes."""
    w = 1.0 / sigma
    if whiten is None:
        Aw, tau_w = A * w[:, :, None], tau * w
    else:
        Aw, tau_w = whiten @ A, (whiten @ tau[..., None])[..., 0]
    U, s, Vt = np.linalg.svd(Aw, full_matrices=False)  # (N, 6, k), (N, k), (N, k, k)
    s_max = s[:, :1]
    # the weights alone spread the spectrum by up to max(w) / min(w): scaled so, no damping while
    # s_min / s_max of A itself stays above singular_epsilon
    if spread is None:
        spread = _weight_spread(w)
    rho, eps = s / s_max, config.singular_epsilon * spread
    damped = rho < eps
    if np.count_nonzero(damped):
        lam2 = np.where(damped, (config.damping * s_max) ** 2 * (1.0 - (rho / eps) ** 2), 0.0)
        inv = s / (s * s + lam2)
    else:
        inv = 1.0 / s
    # honest output: a direction whose std (1 / s_i of the weighted map) exceeds max_std is not
    # observable from these torques: projected out (0) instead of published with full confidence
    hidden = s * config.max_std < 1.0
    any_hidden = np.count_nonzero(hidden)
    if any_hidden:
        inv = np.where(hidden, 0.0, inv)
        n_hidden = np.count_nonzero(hidden, axis=1)
    else:
        n_hidden = np.zeros(s.shape[0], dtype=np.intp)
    # x = V diag(inv) U^T tau_w: Pw (N, k, 6) on the whitened torques (unit covariance)
    Pw = (Vt.transpose(0, 2, 1) * inv[:, None, :]) @ U.transpose(0, 2, 1)
    x = (Pw @ tau_w[..., None])[..., 0]
    var = np.add.reduce(Pw * Pw, axis=2)
    if any_hidden:  # the left-out directions: unknown beyond max_std
        var = var + np.einsum("nki,nk->ni", Vt ** 2, np.where(hidden, config.max_std ** 2, 0.0))
    res_w = (Aw @ x[..., None])[..., 0] - tau_w
    return x, np.sqrt(var), np.add.reduce(res_w * res_w, axis=1), n_hidden, res_w


def _weight_spread(w: np.ndarray) -> np.ndarray:
    """min(w) / max(w) per row (N, 1) of the weights w = 1 / sigma (N, 6)."""
    return np.minimum.reduce(w, axis=1, keepdims=True) / np.maximum.reduce(w, axis=1, keepdims=True)


def solve_wrench(J: np.ndarray, tau: np.ndarray, sigma: np.ndarray, config: WrenchConfig
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Wrench (N, 6) [N, N m] in tool0 and its per-axis std (N, 6) from J_tool0 (N, 6, 6) and the
    external joint torques tau (N, 6) [N m]; sigma (6,) or (N, 6) per-joint torque std [N m]."""
    J = np.asarray(J, dtype=float)
    tau = np.asarray(tau, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    if sigma.shape != tau.shape:
        sigma = np.broadcast_to(sigma, tau.shape)
    A = np.swapaxes(J, -1, -2)  # (N, 6 joints, 6): tau = A F
    spread = _weight_spread(1.0 / sigma)  # the same weights in every solve below
    Fv, std_v, chi2_v, hidden_v, _ = _damped_solve(A[:, :, :3], tau, sigma, config, spread=spread)
    if config.mode == "force":
        zero = np.zeros_like(Fv)
        return np.concatenate([Fv, zero], axis=1), np.concatenate([std_v, zero], axis=1)
    if config.moment_test <= 0:
        return _damped_solve(A, tau, sigma, config, spread=spread)[:2]
    if config.lever_arm <= 0:  # a point force at tool0 (moments 0) unless the moment is significant
        F, std, chi2 = _damped_solve(A, tau, sigma, config, spread=spread)[:3]
        point = (chi2_v - chi2) < config.moment_test
        n_point = np.count_nonzero(point)
        if n_point == point.shape[0]:  # every row (batch 1: the usual case): slices, no masks
            F[:, :3], F[:, 3:], std[:, :3] = Fv, 0.0, std_v
        elif n_point:
            F[point, :3], F[point, 3:] = Fv[point], 0.0
            std[point, :3] = std_v[point]
        return F, std
    # the moment a contact point near tool0 makes (the point force where that moment's
    # uncertainty leaves a force direction unobservable that the point force's does not)
    F, std, chi2_c, hidden_c = _contact_point_solve(A, tau, sigma, config, Fv)
    lost = hidden_c > hidden_v
    if lost.any():
        F[lost, :3], F[lost, 3:], std[lost, :3] = Fv[lost], 0.0, std_v[lost]
        chi2_c[lost] = chi2_v[lost]
    # the 6-D solve where the moment may be significant (its residual is >= 0: below the test
    # level the constrained solution stands without it)
    test = chi2_c >= config.moment_test
    if test.any():
        F6, std6, chi2 = _damped_solve(A[test], tau[test], sigma[test], config,
                                       spread=spread[test])[:3]
        free = (chi2_c[test] - chi2) >= config.moment_test
        rows = np.flatnonzero(test)[free]
        F[rows], std[rows] = F6[free], std6[free]
    return F, std


def _contact_point_solve(A: np.ndarray, tau: np.ndarray, sigma: np.ndarray, config: WrenchConfig,
                         force: np.ndarray) -> tuple[np.ndarray, ...]:
    """Force and moment (N, 6), std (N, 6), chi-square (N,) and the force directions left out
    (N,) of a contact at a point r, |r| ~ ``lever_arm``, from tool0. Its moment M = r x F is
    perpendicular to F: prior M ~ N(0, C), std lever_arm max(|F|, 1 N) across F and a tenth of it
    (at least lever_arm x 1 N) along F (the torsion a contact patch can add, and room for the
    error of the direction of ``force`` (N, 3), the point-force estimate). M is marginalised:
    tau = A_v F + e with Cov(e) = diag(sigma^2) + A_m C A_m^T (a 3-unknown solve like the point
    force's, which is C = 0), then M is its posterior mean C A_m^T Cov(e)^-1 (tau - A_v F)."""
    Av, Am = A[:, :, :3], A[:, :, 3:]
    size = np.sqrt(np.sum(force * force, axis=1))
    f = force / np.maximum(size, 1e-12)[:, None]
    across = (config.lever_arm * np.maximum(size, 1.0)) ** 2  # 1 N: the smallest force that counts
    along = np.maximum(0.01 * across, config.lever_arm ** 2)
    ff = f[:, :, None] * f[:, None, :]
    C = across[:, None, None] * (np.eye(3) - ff) + along[:, None, None] * ff  # (N, 3, 3)
    AmC = Am @ C  # (N, 6, 3)
    cov = AmC @ np.swapaxes(Am, -1, -2)
    idx = np.arange(cov.shape[1])
    cov[:, idx, idx] += sigma * sigma
    vals, vecs = np.linalg.eigh(cov)
    whiten = np.swapaxes(vecs, -1, -2) / np.sqrt(vals)[:, :, None]  # whiten^T whiten = cov^-1
    Fv, std_v, chi2, hidden, res_w = _damped_solve(Av, tau, sigma, config, whiten)
    B = whiten @ AmC  # (N, 6, 3): C A_m^T cov^-1 = B^T whiten
    M = -(np.swapaxes(B, -1, -2) @ res_w[..., None])[..., 0]
    var_m = np.einsum("nii->ni", C) - np.sum(B * B, axis=1)
    std_m = np.sqrt(np.maximum(var_m, 0.0))
    return np.concatenate([Fv, M], axis=1), np.concatenate([std_v, std_m], axis=1), chi2, hidden


def observable(std: np.ndarray, config: WrenchConfig) -> np.ndarray:
    """Per axis: True where the std stays below ``max_std`` (the axis can be told)."""
    return np.asarray(std) < config.max_std


def status_text(contact: bool, axes_ok: np.ndarray) -> tuple[int, str]:
    """(level 0 OK / 1 WARN, message) of the wrench output for /delan/wrench_status."""
    names = ("fx", "fy", "fz", "mx", "my", "mz")
    if not contact:
        return 0, "no contact: wrench 0"
    hidden = [n for n, ok in zip(names, axes_ok) if not ok]
    return (1, "unobservable: " + " ".join(hidden)) if hidden else (0, "observable")


class WrenchEstimator:
    """Stateful wrench estimate: ``update`` per sample / ``run`` per batch, ``zero`` the bias."""

    def __init__(self, jacobian: Jacobian, sigma: np.ndarray, config: WrenchConfig | None = None,
                 source_name: str = "") -> None:
        self.jacobian = jacobian
        self.source_name = source_name
        self.config = config or WrenchConfig()
        sigma = np.asarray(sigma, dtype=float).reshape(-1)  # per joint
        if not np.all(np.isfinite(sigma) & (sigma > 0)):
            raise ValueError(f"per-joint torque std must be positive, got {sigma}")
        self.sigma = sigma
        self.bias = np.zeros(6)
        self._recent: deque[np.ndarray] = deque(maxlen=self.config.zero_samples)
        self.last_std = np.full(6, np.nan)

    def run(self, q: np.ndarray, tau: np.ndarray, sigma: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
        """Bias-corrected wrenches (N, 6) and per-axis std (N, 6) for rows q, tau (N, 6); sigma
        (N, 6): per-sample joint torque std (the calibrated residual spread), else the model's."""
        q, tau = np.atleast_2d(q), np.atleast_2d(tau)
        return self._run(q, tau, self.sigma if sigma is None else np.atleast_2d(sigma))

    def _run(self, q: np.ndarray, tau: np.ndarray, sig: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`run` of rows already 2-D (q, tau (N, 6), sig (6,) or (N, 6))."""
        raw, std = solve_wrench(self.jacobian(q), tau, sig, self.config)
        self._recent.extend(raw[-self._recent.maxlen:])
        if len(std):
            self.last_std = std[-1].copy()
        return raw - self.bias, std

    def update(self, q: np.ndarray, tau: np.ndarray, sigma: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """One sample: wrench (6,) and std (6,)."""
        F, std = self._run(q[None], tau[None], self.sigma if sigma is None else sigma[None])
        return F[0], std[0]

    def zero(self) -> np.ndarray:
        """Take the mean of the last ``zero_samples`` raw estimates as the bias; returns it."""
        if not self._recent:
            raise ValueError("no wrench estimate yet: nothing to zero")
        self.bias = np.mean(np.array(self._recent), axis=0)
        return self.bias.copy()
