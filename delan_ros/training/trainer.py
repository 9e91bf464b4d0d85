"""Training loop: nominal prior fit, Adam on ||i_hat - i||^2_W + lambda kin, early stopping.

One module (about 540 lines) on purpose: the initialisation stages (nominal prior, kinematic
pre-training, the least-squares starts of friction and black-box skip) and the loop share the
private tensor helpers (``_tensors``, ``_terms``, ``_rows``) and run in the order ``train_model``
gives them; the least-squares starts are the seam to split along when the module grows.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import torch

from delan_ros.data.datasets import Dataset, split_by_trajectory
from delan_ros.data.frames import quaternion_to_matrix
from delan_ros.models.heads import FitData
from delan_ros.models.inference import nominal_terms
from delan_ros.models.motor import presliding_from_path
from delan_ros.models.terms.friction import HOLD_KEY, held_states
from delan_ros.models.registry import MODEL_VERSION, get_spec
from delan_ros.models.trained import TrainedModel
from delan_ros.models.zoo import Normalisation, ZooModel
from delan_ros.robot.model import RobotModel
from delan_ros.training.config import TrainConfig
from delan_ros.training.evaluation import dataset_motor_acceleration
from delan_ros.training.losses import total_loss

log = logging.getLogger(__name__)


@dataclass
class TrainResult:
    """A trained model with its history and the metadata written into the model file."""

    model: TrainedModel
    config: TrainConfig
    history: list[dict[str, float]] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    data_summary: dict[str, Any] = field(default_factory=dict)


def _tensors(ds: Dataset, net: ZooModel, delta: float, robot: RobotModel) -> dict[str, torch.Tensor]:
    """Training tensors of a dataset: q, qd, qdd, current, wrench, z, kinematic targets."""
    t = lambda x: torch.as_tensor(np.ascontiguousarray(x, dtype=np.float64))  # noqa: E731
    out = {"q": t(ds.q), "qd": t(ds.qd), "qdd": t(ds.qdd), "current": t(ds.current)}
    spec = net.spec
    if spec.uses_wrench:
        out["wrench"] = t(ds.wrench)
    if net.uses_presliding:
        out["z"] = t(presliding_from_path(ds.q, np.full(6, delta), net.config.presliding_play,
                                          trajectory=ds.trajectory))
    if net.uses_rotor_acceleration:
        out["qdd_motor"] = t(dataset_motor_acceleration(ds))
    if net.uses_nominal:
        for key, value in nominal_terms(robot, ds.q, ds.qd, rigid=net.nominal_rigid,
                                        kinematics=net.nominal_kinematics).items():
            out["nom_" + key] = t(value)
    for term in net.model_terms:
        for key, value in term.training_tensors(net, robot, ds.q, ds.qd, ds.qdd).items():
            out["nom_" + key] = t(value)
    if spec.external != "none":
        if ds.tcp_pose is None or ds.tcp_twist is None:
            raise ValueError(f"model '{spec.name}' needs tool0 poses and twists in the data")
        rot = quaternion_to_matrix(ds.tcp_pose[:, 3:])
        out["p"], out["R"] = t(ds.tcp_pose[:, :3]), t(rot)
        v, w = ds.tcp_twist[:, :3], ds.tcp_twist[:, 3:]
        local = np.concatenate([np.einsum("nji,nj->ni", rot, v), np.einsum("nji,nj->ni", rot, w)], 1)
        out["twist_local"] = t(local)
    return out


def _terms(net: ZooModel, P: dict[str, torch.Tensor], b: dict[str, torch.Tensor]
           ) -> dict[str, torch.Tensor]:
    nominal = {k[4:]: v for k, v in b.items() if k.startswith("nom_")} or None
    return net.terms(torch, P, b["q"], b["qd"], b["qdd"], b.get("wrench"), b.get("z"), nominal,
                     b.get("qdd_motor"))


def _rows(data: dict[str, torch.Tensor], idx: torch.Tensor) -> dict[str, torch.Tensor]:
    return {k: v[idx] for k, v in data.items()}


def _memory_terms(net: ZooModel) -> list[Any]:
    return [term for term in net.model_terms if getattr(term, "stateful", False)]


def _sequences(ds: Dataset, net: ZooModel) -> list[dict[str, Any]]:
    """Per stateful term, its per-sample data along the ordered trajectories of ``ds`` (torch)."""
    out = []
    for term in _memory_terms(net):
        data = term.sequence_data(net, ds.q, ds.trajectory)
        out.append({k: torch.as_tensor(np.ascontiguousarray(v)) if k != "x0_scale" else v
                    for k, v in data.items()})
    return out


def _with_states(net: ZooModel, P: dict[str, torch.Tensor], sequences: list[dict[str, Any]],
                 b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The batch with the stateful terms' states of its rows (``b["row"]``): each state is scanned
    along the whole ordered set first (causal, differentiable), so every row sees its full history."""
    from delan_ros.models.terms.friction_memory import STATE_KEY

    if not sequences:
        return b
    b = dict(b)
    for term, seq in zip(_memory_terms(net), sequences):
        b["nom_" + STATE_KEY] = term.sequence_state(P, seq, b["row"])
    return b


def fit_nominal_prior(net: ZooModel, robot: RobotModel, q_data: np.ndarray, steps: int, *,
                      seed: int = 0, rigid: bool = True, kinematics: bool = True,
                      batch: int = 256) -> dict[str, float]:
    """Initialise the DeLaN heads (``rigid``) and / or the J / kinematics heads to the nominal model.

    Fits H(q) to the nominal mass matrix and g(q) to the nominal gravity (prior ``init``) and the
    learned kinematics / Jacobian to the nominal ones, on configurations of the training data
    (with noise), so that training starts from the physics and only learns corrections.
    """
    spec = net.spec
    if not spec.rigid or steps <= 0 or not (rigid or kinematics):
        return {}
    rng = np.random.default_rng(seed)
    n_data = min(len(q_data), 3000)
    q0 = q_data[rng.choice(len(q_data), n_data, replace=False)]
    qs = np.concatenate([q0, q0 + rng.normal(0, 0.3, q0.shape), q0 + rng.normal(0, 1.0, q0.shape)])
    H = robot.mass_matrix_batch(qs)
    g = robot.gravity_batch(qs)
    # errors weighted by what they do to the predicted torque: dH_ij * qdd_j and dg_i, relative to
    # the torque scale of joint i (so the tiny wrist entries do not dominate the fit)
    tau_scale = torch.as_tensor(np.asarray(net.norm.current_std) * robot.params.drive_gain)
    h_scale = tau_scale[:, None] / torch.as_tensor(np.asarray(net.norm.qdd_std))[None, :]
    g_scale = tau_scale
    target = {"q": torch.as_tensor(qs), "H": torch.as_tensor(H), "g": torch.as_tensor(g)}
    kin = kinematics and spec.external != "none"
    if kin:
        tool0 = robot.pose_batch(qs)
        pos, rot = tool0.position, tool0.rotation
        jac = robot.jacobian_batch(qs)
        local = np.concatenate([rot.swapaxes(1, 2) @ jac[:, :3], rot.swapaxes(1, 2) @ jac[:, 3:]], 1)
        target.update(p=torch.as_tensor(pos), R=torch.as_tensor(rot), J=torch.as_tensor(local))
    prefixes = (["lv."] if rigid else []) + (["knet.", "jnet."] if kin else [])
    params = [p for name, p in net.named_parameters() if name.startswith(tuple(prefixes))]
    opt = torch.optim.Adam(params, lr=3e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    gen = torch.Generator().manual_seed(seed)
    logs: dict[str, float] = {}
    zeros = torch.zeros(batch, 6, dtype=torch.float64)
    kin_nominal = {k: torch.as_tensor(v) for k, v in nominal_terms(
        robot, qs, qs * 0, rigid=False, kinematics=net.nominal_kinematics).items()}
    for step in range(steps):
        idx = torch.randint(0, len(qs), (batch,), generator=gen)
        P = net.torch_params()
        out = net.terms(torch, P, target["q"][idx], zeros, zeros, None, None,
                        {k: v[idx] for k, v in kin_nominal.items()} or None)
        lh = (((out["H"] - target["H"][idx]) / h_scale) ** 2).mean()
        lg = (((out["g"] - target["g"][idx]) / g_scale) ** 2).mean()
        loss = lh + lg if rigid else 0.0 * lh
        if kin and "p" in out:
            loss = loss + ((out["p"] - target["p"][idx]) ** 2).sum(-1).mean() \
                + ((out["R"] - target["R"][idx]) ** 2).sum((-1, -2)).mean()
        if kin and "J_local" in out:
            loss = loss + ((out["J_local"] - target["J"][idx]) ** 2).sum((-1, -2)).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step == steps - 1:
            logs = {"prior_H": float(lh.detach()), "prior_g": float(lg.detach()), "prior_loss": float(loss.detach())}
    log.info("nominal prior fit: %s", logs)
    return logs


def pretrain_kinematics(net: ZooModel, data: dict[str, torch.Tensor], steps: int, *, seed: int = 0,
                        batch: int = 256) -> dict[str, float]:
    """Fit the kinematics (kf: pose loss) or Jacobian (jf: velocity loss) head alone first.

    Uses the data's own tool0 poses / twists (paper Eq. 20-21, kinematic term only), so the
    joint training starts from a sensible J instead of letting a random one corrupt the
    external torque term.
    """
    from delan_ros.training.losses import kinematic_loss

    params = [p for name, p in net.named_parameters() if name.startswith(("knet.", "jnet."))]
    if not params or steps <= 0:
        return {}
    opt = torch.optim.Adam(params, lr=3e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    gen = torch.Generator().manual_seed(seed)
    n = data["q"].shape[0]
    loss = torch.zeros(())
    for _ in range(steps):
        b = _rows(data, torch.randint(0, n, (batch,), generator=gen))
        loss, _ = kinematic_loss(net.kinematic_terms(torch, net.torch_params(), b["q"], jacobian=False), b)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    log.info("kinematic pre-training: loss %.3g", float(loss.detach()))
    return {"kinematic_pretrain_loss": float(loss.detach())}


def init_friction_least_squares(net: ZooModel, robot: RobotModel, ds: Dataset,
                                z: np.ndarray | None) -> dict[str, list[float]]:
    """Initialise the friction / motor parameters by non-negative least squares on the nominal residual.

    The classic identification step: with the nominal rigid-body torque tau_rb, fit per joint
    gain * i - tau_rb = I_a qdd + b qd + T_dir tanh(.) [dir] + T_rev tanh(.) [rev] + T_s tanh(qd/eps_s)
    + T_p z + offset [+ I_r (a - qdd), a the raw forward-difference acceleration] (all but the
    offset >= 0, scipy nnls), then start training from there. A model with physical terms
    (:mod:`delan_ros.models.terms`, e.g. the inertial parameters) fits all joints at once with the
    terms' regressor columns (:func:`_joint_least_squares`), and, when it uses the wrench, on the
    residual of the measured contact torque J^T F as well.
    """
    from scipy.optimize import nnls

    spec = net.spec
    if net.blackbox_key is not None:
        return init_blackbox_skip_least_squares(net, robot, ds)
    heads = [head for head in net.heads if hasattr(head, "least_squares_columns")]
    if not heads:
        return {}
    head = heads[0]  # the model's friction head (one per registry spec)
    P = net.numpy_params()
    rng = np.random.default_rng(0)
    idx = rng.choice(len(ds), min(len(ds), 20000), replace=False)
    q, qd, qdd = ds.q[idx], ds.qd[idx], ds.qdd[idx]
    tau_rb = robot.rnea_batch(q, qd, qdd)
    target = ds.current[idx] * P["gain0"] - tau_rb
    if net.model_terms and spec.uses_wrench and ds.has_wrench:  # the measured contact torque J^T F
        target = target + robot.wrench_torque_batch(q, ds.wrench[idx])
    a_hf = dataset_motor_acceleration(ds)[idx] - qdd if net.uses_rotor_acceleration else None
    data = FitData(qd, qdd, tau_rb, z[idx] if z is not None else None, a_hf)
    columns = [np.stack(head.least_squares_columns(net, P, j, data), 1) for j in range(net.n)]
    fitted = [term for term in net.model_terms if hasattr(term, "least_squares")]
    seqs = dict(zip((id(t) for t in _memory_terms(net)), _sequences(ds, net)))
    with torch.no_grad():  # the stateful terms' states at their starting parameters, along the trajectories
        states = {key: term.sequence_state(net.torch_params(), seqs[key]).numpy()[idx]
                  for term in _memory_terms(net) for key in [id(term)]}
    held = held_states(net.config, {}, data.z)  # the presliding z, for the terms that hold at rest
    term_columns = [term.least_squares(net, robot, q, qd, qdd, state=states[id(term)])
                    if id(term) in states else
                    term.least_squares(net, robot, q, qd, qdd, held=held[HOLD_KEY])
                    if getattr(term, "held", False) and held else term.least_squares(net, robot, q, qd, qdd)
                    for term in fitted]
    term_bounds = [term.least_squares_bounds(net) if hasattr(term, "least_squares_bounds") else
                   (np.full(c.shape[2], -np.inf), np.full(c.shape[2], np.inf))
                   for term, c in zip(fitted, term_columns)]
    if term_columns:
        solution, term_solution = _joint_least_squares(columns, term_columns, target, term_bounds)
    else:
        solution = []
        for j, A in enumerate(columns):
            scale = np.maximum(np.abs(A).max(0), 1e-9)
            x, _ = nnls(A / scale, target[:, j], maxiter=2000)
            solution.append(x / scale)
    coefs: dict[str, list[float]] = {}
    for j, x in enumerate(solution):
        coefs.setdefault("joint", []).append(j)
        with torch.no_grad():
            head.set_least_squares(net, P, j, x, coefs)
    for term, x in zip(fitted, term_solution if term_columns else []):
        coefs.update(term.set_least_squares(net, x))
    for term, x, A in zip(fitted, term_solution if term_columns else [], term_columns):
        if id(term) in seqs and hasattr(term, "refine_least_squares"):  # its length from a grid
            fit = np.stack([columns[j] @ solution[j] for j in range(net.n)], 1)
            fit = fit + sum(c @ t for c, t in zip(term_columns, term_solution)) - A @ x
            seq = {k: v.numpy() if torch.is_tensor(v) else v for k, v in seqs[id(term)].items()}
            coefs.update(term.refine_least_squares(net, seq, idx, target - fit))
    log.info("friction least-squares initialisation: %s", coefs)
    return coefs


COULOMB_SCALES = (1.0, 0.25, 0.1, 4.0)  # candidate factors on the Coulomb velocity scale eps (friction_select)
SELECT_MARGIN = 0.05  # another friction structure than the configured one must lower the validation loss by this share


def select_friction_structure(net: ZooModel, robot: RobotModel, ds: Dataset, z: np.ndarray | None,
                              val: dict[str, torch.Tensor], weight: torch.Tensor, lam: float,
                              sequences: list[dict[str, Any]]) -> dict[str, Any]:
    """The least-squares start (:func:`init_friction_least_squares`) of each candidate friction
    structure; the best on the validation loss is kept (``TrainConfig.friction_select``).

    Candidates: the Coulomb transition tanh(r qd / eps) with eps times each of
    :data:`COULOMB_SCALES`, and the held friction (``ModelConfig.friction_hold``: the Stribeck and
    direction levels follow the presliding state and hold at standstill) on as configured or off.
    A real joint holds its friction at rest and its transition is set by its gear; a simulated
    or other arm may have a sharper, memoryless one: which one the data show is measured, on the
    validation trajectories, not assumed (docs/models.md, "Friction structure"). The configured
    structure (the first candidate) is kept unless another lowers the validation loss by
    :data:`SELECT_MARGIN`. Models without the motor friction head get the plain least-squares start.
    """
    if not hasattr(net, "mf_eps_raw"):
        return init_friction_least_squares(net, robot, ds, z)
    holds = [net.config.friction_hold]
    if net.config.friction_hold and net.config.presliding and any(getattr(t, "held", False) for t in net.model_terms):
        holds.append(False)
    start = {k: v.detach().clone() for k, v in net.state_dict().items()}
    eps0 = torch.nn.functional.softplus(start["mf_eps_raw"])
    tried = []
    for hold in holds:
        for factor in COULOMB_SCALES:
            net.load_state_dict(start)
            net.config.friction_hold = hold
            with torch.no_grad():
                net.mf_eps_raw.copy_(torch.log(torch.expm1(factor * eps0)))
            coefs = init_friction_least_squares(net, robot, ds, z)
            loss = evaluate_loss(net, val, weight, lam, sequences=sequences)["loss"]
            tried.append((loss, hold, factor, coefs, {k: v.detach().clone() for k, v in net.state_dict().items()}))
    best = min(tried, key=lambda c: c[0])
    if best[0] >= tried[0][0] * (1 - SELECT_MARGIN):  # not clearly better: the configured structure
        best = tried[0]
    _, hold, factor, coefs, state = best
    net.load_state_dict(state)
    net.config.friction_hold = hold
    summary = [{"friction_hold": h, "coulomb_scale": f, "val_loss": loss} for loss, h, f, _, _ in tried]
    log.info("friction structure: held %s, Coulomb velocity scale x %g (of %s)", hold, factor, summary)
    return {**coefs, "structure": {"friction_hold": hold, "coulomb_scale": factor, "tried": summary}}


RIDGE = 1e-4  # least-squares start of the model terms: ridge on their (column-scaled) parameters


def _joint_least_squares(columns: list[np.ndarray], term_columns: list[np.ndarray], target: np.ndarray,
                         term_bounds: list[tuple[np.ndarray, np.ndarray]]
                         ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """One bounded least-squares fit of all joints: per-joint friction columns (>= 0) + shared term columns.

    Rows are the samples of every joint, each joint weighted by 1 / std of its target (the torque
    the nominal model leaves), so that the wrists count as much as the shoulder; the term
    parameters have their own bounds, and a small ridge (:data:`RIDGE` times the rows, on unit-RMS
    columns) keeps the directions the data does not excite at 0.

    Args:
        columns: per joint j, (N, k_j) columns of its own non-negative coefficients.
        term_columns: per term, (N, n, m_t) columns of its parameters (shared by all joints).
        term_bounds: per term, (lower, upper) (m_t,) bounds of its parameters.
        target: (N, n) torques to explain [N m].
    Returns:
        per-joint coefficient vectors and per-term parameter vectors.
    """
    from scipy.optimize import lsq_linear

    N, n = target.shape
    w = 1.0 / np.maximum(target.std(0), 1e-9)
    sizes = [A.shape[1] for A in columns]
    shared = np.concatenate(term_columns, axis=2)  # (N, n, m)
    m = shared.shape[2]
    f, k = sum(sizes), sum(sizes) + m
    starts = np.cumsum([0, *sizes])
    # joint j's rows: its own columns and the shared ones (the other joints' columns are 0 there)
    blocks = [np.column_stack([columns[j], shared[:, j, :], target[:, j]]) * w[j] for j in range(n)]
    square = np.zeros(k)  # column sums of squares over all n N rows, for the unit-RMS scale
    for j, block in enumerate(blocks):
        sq = (block[:, :-1] ** 2).sum(0)
        square[starts[j]:starts[j + 1]] += sq[:sizes[j]]
        square[f:] += sq[sizes[j]:]
    scale = np.sqrt(square / (n * N))
    scale = np.maximum(scale, 1e-6 * scale.max())  # columns that are numerically 0 stay at 0
    lower = np.concatenate([np.zeros(f), *[lo for lo, _ in term_bounds]])
    upper = np.concatenate([np.full(f, np.inf), *[hi for _, hi in term_bounds]])
    # the bounded problem on its triangular factor, ||M x - rhs|| = ||R11 x - r12|| + const: each
    # joint's block first, then the stacked factors with the ridge rows
    ridge = np.zeros((m, k + 1))
    ridge[:, f:k] = np.sqrt(RIDGE * n * N) * np.eye(m)
    factors = [ridge]
    for j, block in enumerate(blocks):
        keep = np.r_[starts[j]:starts[j + 1], f:k]
        block[:, :-1] /= scale[keep]
        R_j = np.linalg.qr(block, mode="r")
        full = np.zeros((R_j.shape[0], k + 1))
        full[:, np.r_[keep, k]] = R_j
        factors.append(full)
    R = np.linalg.qr(np.concatenate(factors), mode="r")
    fit = lsq_linear(R[:k, :k], R[:k, k], bounds=(lower * scale, upper * scale), method="bvls")
    x = fit.x / scale
    out, col = [], 0
    for size in sizes:
        out.append(x[col:col + size])
        col += size
    terms, col = [], sum(sizes)
    for block in term_columns:
        terms.append(x[col:col + block.shape[2]])
        col += block.shape[2]
    return out, terms


def init_blackbox_skip_least_squares(net: ZooModel, robot: RobotModel, ds: Dataset
                                     ) -> dict[str, list[float]]:
    """Start the linear skip path of a black-box torque net (delan-ffnn, smm-c) from least squares.

    Per joint, gain * i - tau_rb,nominal = I_a qdd [residual net only] + b qd [+ f_c tanh(qd / 0.01)]
    + offset (all but the offset >= 0, scipy nnls) on the net's own inputs: the classic viscous,
    reflected-armature and Coulomb identification. Only the diagonal skip entries and the net's
    output bias (offset) are set; the MLP itself stays at zero and learns the rest.
    """
    from scipy.optimize import nnls

    from delan_ros.models.zoo import COULOMB_VELOCITY

    cfg, key, n = net.config, net.blackbox_key, net.n
    if cfg.blackbox_skip == "none":
        return {}
    P = net.numpy_params()
    rng = np.random.default_rng(0)
    idx = rng.choice(len(ds), min(len(ds), 20000), replace=False)
    q, qd, qdd = ds.q[idx], ds.qd[idx], ds.qdd[idx]
    target = ds.current[idx] * P["gain0"] - robot.rnea_batch(q, qd, qdd)
    ones = np.ones(len(idx))
    coulomb = cfg.blackbox_skip == "coulomb"
    acc = net.spec.residual  # the residual net sees qdd (input columns 3n..4n)
    W = torch.zeros(n, net.get_parameter(f"{key}_lin").shape[1], dtype=torch.float64)
    bias = torch.zeros(n, dtype=torch.float64)
    coefs: dict[str, list[float]] = {"joint": list(range(n))}
    for j in range(n):
        cols = ([qdd[:, j]] if acc else []) + [qd[:, j]] + \
            ([np.tanh(qd[:, j] / COULOMB_VELOCITY)] if coulomb else []) + [ones, -ones]
        A = np.stack(cols, 1)
        scale = np.maximum(np.abs(A).max(0), 1e-9)
        x, _ = nnls(A / scale, target[:, j], maxiter=2000)
        x = list(x / scale)
        ts = P["tau_scale"][j]
        if acc:
            armature = x.pop(0)
            W[j, 3 * n + j] = armature * P["qdd_std"][j] / ts
            coefs.setdefault("armature", []).append(float(armature))
        W[j, 2 * n + j] = x[0] * P["qd_std"][j] / ts
        coefs.setdefault("viscous", []).append(float(x[0]))
        if coulomb:
            W[j, (4 if acc else 3) * n + j] = x[1] / ts
            coefs.setdefault("coulomb", []).append(float(x[1]))
        bias[j] = (x[-2] - x[-1]) / ts
        coefs.setdefault("offset", []).append(float(x[-2] - x[-1]))
    mlp = getattr(net, key)
    with torch.no_grad():
        net.get_parameter(f"{key}_lin").copy_(W)
        mlp.get_parameter(f"b{mlp.n_layers - 1}").copy_(bias)
    log.info("black-box skip least-squares initialisation: %s", coefs)
    return coefs


def _split(ds: Dataset, fraction: float, seed: int) -> tuple[Dataset, Dataset]:
    """Training / validation split by trajectory (by time inside one trajectory if only one)."""
    if ds.n_trajectories >= 3:
        train, val = split_by_trajectory(ds, [1 - fraction, fraction], seed)
        return train, val
    cut = np.zeros(len(ds), dtype=bool)
    for tid in np.unique(ds.trajectory):
        idx = np.flatnonzero(ds.trajectory == tid)
        cut[idx[int(len(idx) * (1 - fraction)):]] = True
    return ds.subset(~cut), ds.subset(cut)


def _presliding_np(ds: Dataset, net: ZooModel, delta: float) -> np.ndarray | None:
    if not net.uses_presliding:
        return None
    return presliding_from_path(ds.q, np.full(6, delta), net.config.presliding_play,
                                trajectory=ds.trajectory)


def position_flicker(q: np.ndarray, trajectory: np.ndarray | None = None) -> float:
    """Fraction of samples where a joint's position steps back and forth (up, down, up or the
    reverse in three consecutive steps): the sub-quantum flicker of logged positions at rest.

    A smooth motion turns once at a reversal and never flickers (0); the real UR10e train split: 10 %.
    """
    d = np.diff(np.asarray(q, dtype=np.float64), axis=0)
    if trajectory is not None:  # no steps across a change of trajectory
        d[np.diff(np.asarray(trajectory)) != 0] = 0.0
    s = np.sign(d)
    alternating = (s[2:] * s[1:-1] < 0) & (s[1:-1] * s[:-2] < 0)
    return float(alternating.any(1).mean()) if len(alternating) else 0.0


FLICKER_MIN = 1e-3  # below this position flicker (fraction of samples) the presliding play is 0


def train_model(ds: Dataset, config: TrainConfig, robot: RobotModel) -> TrainResult:
    """Train ``config.model`` on a dataset (validation split by trajectory, early stopping).

    Args:
        ds: training data (all trajectories; a validation part is held out inside).
        config: :class:`TrainConfig`.
        robot: nominal model of the robot the data is from (prior, joint names, drive gains).
    Returns:
        :class:`TrainResult` with the best-validation model.
    """
    config.validate()
    if config.model_config.presliding_play > 0 and position_flicker(ds.q, ds.trajectory) < FLICKER_MIN:
        # the play only hides position flicker at rest; on smooth positions it would only delay the
        # presliding state's turn after a reversal (docs/models.md, "Rest-to-rest motion")
        config = replace(config, model_config=replace(config.model_config, presliding_play=0.0))
        log.info("positions do not flicker: presliding play 0")
    spec = get_spec(config.model)
    if ds.robot != robot.name:
        raise ValueError(f"data is from robot '{ds.robot}', the model is for '{robot.name}'")
    if spec.uses_wrench and not ds.has_wrench:
        log.warning("model '%s' learns an external force term but the data has no wrench: it "
                    "will behave like its force-free counterpart", spec.name)
    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    train_ds, val_ds = _split(ds, config.val_fraction, config.seed)
    norm = Normalisation.from_data(train_ds.qd, train_ds.qdd, train_ds.current)
    params = robot.params
    net = ZooModel(spec.name, replace(config.model_config), gear_ratio=params.gear_ratio,
                   drive_gain=params.drive_gain, max_torque=params.max_torque, norm=norm,
                   seed=config.seed)
    delta = config.model_config.presliding_delta
    tr = _tensors(train_ds, net, delta, robot)
    va = _tensors(val_ds, net, delta, robot)
    seq_tr, seq_va = _sequences(train_ds, net), _sequences(val_ds, net)  # stateful terms
    tr["row"], va["row"] = torch.arange(len(train_ds)), torch.arange(len(val_ds))
    n_all = len(train_ds)
    if config.data_fraction < 1:
        keep = np.random.default_rng(config.seed).permutation(n_all)[:max(1, int(config.data_fraction * n_all))]
        tr = _rows(tr, torch.as_tensor(np.sort(keep)))
    n_train = tr["q"].shape[0]
    weight = 1.0 / torch.as_tensor(np.maximum(np.var(train_ds.current, axis=0), 1e-6))
    t0 = time.perf_counter()
    prior_logs = {}
    if config.model_config.prior == "init":
        prior_logs = fit_nominal_prior(net, robot, train_ds.q, config.prior_steps, seed=config.seed,
                                       rigid=True, kinematics=False)
    if spec.external != "none" and config.model_config.kin_prior == "pretrain":
        prior_logs.update(pretrain_kinematics(net, tr, config.prior_steps, seed=config.seed))
    friction_init: dict[str, Any] = {}
    if config.friction_init:
        z = _presliding_np(train_ds, net, delta)
        if config.friction_select:
            friction_init = select_friction_structure(net, robot, train_ds, z, va, weight, config.lam, seq_va)
            config = replace(config, model_config=replace(config.model_config,
                                                          friction_hold=net.config.friction_hold))
        else:
            friction_init = init_friction_least_squares(net, robot, train_ds, z)
    if config.epochs == 0 and not friction_init:
        raise ValueError(f"model '{spec.name}' has no least-squares start: epochs 0 would leave it "
                         "untrained")
    t_prior = time.perf_counter() - t0
    network, physical = net.parameter_groups()
    groups = [{"params": network, "lr": config.lr}, {"params": physical, "lr": config.lr_physics}]
    opt = torch.optim.Adam([g for g in groups if g["params"]])
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.5, patience=4)
    gen = torch.Generator().manual_seed(config.seed)
    best, best_state, bad, history = float("inf"), None, 0, []
    best_epoch, stop = -1, "epochs"  # why the loop ended: epochs, patience or time
    if config.epochs == 0:  # the least-squares start is the model
        best, stop = evaluate_loss(net, va, weight, config.lam, sequences=seq_va)["loss"], "least_squares"
    t1 = time.perf_counter()
    clock = time.process_time if config.cap_clock == "cpu" else time.perf_counter
    c1 = clock()
    seen = 0
    bar = range(config.epochs)
    if config.progress:
        from tqdm import tqdm

        bar = tqdm(bar, desc=f"train {spec.name}", unit="epoch", leave=False)
    for epoch in bar:
        net.train()
        perm = torch.randperm(n_train, generator=gen)
        logs_sum: dict[str, float] = {}
        n_batches = 0
        for start in range(0, n_train, config.batch_size):
            P = net.torch_params()
            b = _with_states(net, P, seq_tr, _rows(tr, perm[start:start + config.batch_size]))
            loss, logs = total_loss(_terms(net, P, b), b, weight, config.lam)
            opt.zero_grad()
            loss.backward()
            opt.step()
            seen += b["q"].shape[0]
            n_batches += 1
            for k, v in logs.items():
                logs_sum[k] = logs_sum.get(k, 0.0) + v
        val = evaluate_loss(net, va, weight, config.lam, sequences=seq_va)
        sched.step(val["loss"])
        row = {"epoch": epoch, "train_loss": logs_sum["loss"] / n_batches, "val_loss": val["loss"],
               "val_current": val["current"]}
        history.append(row)
        if config.progress:
            bar.set_postfix(train=f"{row['train_loss']:.4f}", val=f"{val['loss']:.4f}")  # type: ignore[union-attr]
        if val["loss"] < best - 1e-6:
            best, bad, best_epoch = val["loss"], 0, epoch
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
        else:
            bad += 1
        if bad >= config.patience:
            log.info("early stop after epoch %d (best val %.5f)", epoch, best)
            stop = "patience"
            break
        if clock() - c1 > 60 * config.max_minutes:
            log.warning("stopped at the %.1f min (%s) cap after epoch %d", config.max_minutes, config.cap_clock, epoch)
            stop = "time"
            break
    t_train = time.perf_counter() - t1
    if best_state is not None:
        net.load_state_dict(best_state)
    model = TrainedModel(net, robot=robot.name, joint_names=tuple(params.joint_names), robot_model=robot)
    from delan_ros.training.evaluation import evaluate_dataset

    val_metrics = evaluate_dataset(model, val_ds).to_dict()
    # per-joint torque std the model leaves on held-out data (the wrench estimate's uncertainty)
    free_motion = (np.asarray(val_metrics["rmse"]) * model.drive_gain).tolist()
    metrics = {"validation": val_metrics, "free_motion_torque_rmse": free_motion,
               "best_val_loss": best, "epochs": len(history),
               "stop": {"reason": stop, "epoch": len(history), "max_epochs": config.epochs,
                        "best_epoch": best_epoch + 1, "patience": config.patience,
                        "max_minutes": config.max_minutes, "cap_clock": config.cap_clock},
               "prior": prior_logs, "friction_init": friction_init, "prior_seconds": t_prior, "train_seconds": t_train,
               "samples_per_second": seen / max(t_train, 1e-9), "model_version": MODEL_VERSION}
    summary = {"sources": list(ds.sources), "samples": len(ds), "train_samples": n_train,
               "val_samples": len(val_ds), "trajectories": ds.n_trajectories,
               "val_trajectories": [ds.sources[i] for i in np.unique(val_ds.trajectory)
                                    if i < len(ds.sources)],
               "rate_hz": ds.rate_hz, "has_wrench": bool(ds.has_wrench),
               "kinematics_source": ds.kinematics_source, "data_fraction": config.data_fraction}
    model.meta = {"metrics": metrics, "data": summary, "train_config": config.to_dict()}
    return TrainResult(model=model, config=config, history=history, metrics=metrics,
                       data_summary=summary)


@torch.no_grad()
def evaluate_loss(net: ZooModel, data: dict[str, torch.Tensor], weight: torch.Tensor, lam: float,
                  chunk: int = 4096, sequences: list[dict[str, Any]] | None = None) -> dict[str, float]:
    """Loss terms over a whole tensor set (no gradients), sample-weighted mean of the chunks
    (``sequences``: the stateful terms' data of the same ordered set, see :func:`_sequences`)."""
    net.eval()
    n = data["q"].shape[0]
    P = net.torch_params()
    if sequences:
        data = _with_states(net, P, sequences, {**data, "row": torch.arange(n)})
    acc: dict[str, float] = {}
    for start in range(0, n, chunk):
        b = {k: v[start:start + chunk] for k, v in data.items()}
        _, logs = total_loss(_terms(net, P, b), b, weight, lam)
        w = b["q"].shape[0] / n
        for k, v in logs.items():
            acc[k] = acc.get(k, 0.0) + w * v
    return acc
