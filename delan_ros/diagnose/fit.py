"""Fit a set of catalogue effects (on top of a base model) to measured currents.

Model (the order of :func:`delan_ros.sim.effects.apply_effects`)::

    i(t) = D_d[ kappa * (i0 + sum_e X_e theta_e + Y_inertia pi_I(payload)) ](t) + o0 + o

``i0``: base model current (nominal + overlay), ``X_e``: regressor columns of the effects
(:mod:`delan_ros.diagnose.terms`), ``kappa = g_base / g_true`` per joint (drive-gain error),
``o``: current offset, ``D_d``: delay by ``d`` on the stamps. Linear parameters by weighted least
squares (each joint weighted by 1 / std of its measured current, i.e. the loss is the summed NMSE),
the gain and the payload's point-mass inertia by Gauss-Newton iterations, the delay and the Stribeck
velocity by a grid plus golden-section search.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping

import numpy as np

from delan_ros.diagnose.data import Split
from delan_ros.diagnose.terms import Context
from delan_ros.sim import effects as fx
from delan_ros.sim.effects import Effects, EffectsLike, as_effects

LOG = logging.getLogger(__name__)

DELAY_RANGE = (0.0, 0.1)  # [s] total delay searched


@dataclass
class Fit:
    """Fitted effects (deltas on top of the context's base model).

    Attributes:
        joints: effect -> (dof,) bool mask of the joints it acts on (all True for shared effects).
        theta: effect -> per-joint (dof, k) parameters (0 off the mask) or shared (k,) parameters.
        kappa: (dof,) g_base / g_true (1 without a gain effect: the component's ``fit = "gain"``).
        delay: added delay [s] (total = base delay + delay).
        searched: effect -> its searched nonlinear parameter (the component's ``search``: the
            Stribeck velocity, the Dahl length), a float, or the base model's value.
        pred: (N, dof) predicted current [A] of the fitted model (all samples).
        train_loss: weighted sum of squared errors on the fit part.
    """

    joints: dict[str, np.ndarray]
    kappa: np.ndarray  # (dof,): sized by the robot, no default
    theta: dict[str, np.ndarray] = field(default_factory=dict)
    delay: float = 0.0
    searched: dict[str, Any] = field(default_factory=dict)
    pred: np.ndarray | None = None
    train_loss: float = float("inf")

    def replaced(self, **changes: Any) -> Fit:
        """A copy with ``changes`` (fields)."""
        return replace(self, **changes)


def _linear(ctx: Context, torque_side: bool) -> list[str]:
    """Registered linear effects of the torque side (model / torque stage) or of the current side."""
    return [c.name for c in ctx.catalogue if c.fit == "linear"
            and (c.acts_on in ("model", "torque")) == torque_side]


def _of_fit(ctx: Context, joints: Mapping[str, Any], kind: str) -> str | None:
    """The effect in ``joints`` the diagnosis fits as ``kind`` (``gain``, ``delay``), or None."""
    return next((name for name in joints if ctx.component(name).fit == kind), None)


def _linear_blocks(ctx: Context, joints: Mapping[str, np.ndarray], searched: Mapping[str, Any],
                   torque_side: bool = True) -> list[tuple[str, np.ndarray, np.ndarray | None]]:
    """(name, columns (N, 6, k), joint mask or None for shared) of the linear effects fitted."""
    blocks = []
    for name in _linear(ctx, torque_side):
        if name in joints:
            cols = ctx.columns(name, searched.get(name) if ctx.component(name).search else None)
            blocks.append((name, cols, joints[name] if ctx.per_joint(name) else None))
    return blocks


def _block_sum(blocks: list, theta: Mapping[str, np.ndarray], total: np.ndarray) -> np.ndarray:
    for name, cols, mask in blocks:
        th = theta.get(name)
        if th is None:
            continue
        total = total + (cols @ th if mask is None else np.einsum("njk,jk->nj", cols, th))
    return total


def _torque_sum(ctx: Context, blocks: list, theta: Mapping[str, np.ndarray],
                joints: Mapping[str, np.ndarray], base: np.ndarray | None = None) -> np.ndarray:
    """Torque-side current (N, 6): i0 + given terms + linear terms + nonlinear corrections
    (undelayed, base gain)."""
    total = ctx.i0.copy() if base is None else base.copy()
    if base is None:
        for name in joints:
            if ctx.component(name).fit == "given":
                total += ctx.columns(name)[:, :, 0]
    total = _block_sum(blocks, theta, total)
    return total + _corrections(ctx, joints, theta)


def _corrections(ctx: Context, joints: Mapping[str, np.ndarray], theta: Mapping[str, np.ndarray]
                 ) -> np.ndarray | float:
    """Exact minus linear currents of the nonlinear effects (payload inertia, exact tilt)."""
    out: np.ndarray | float = 0.0
    for name in joints:
        if name in theta and ctx.component(name).acts_on in ("model", "torque"):
            corr = ctx.component(name).correction(ctx, theta[name], theta)
            if corr is not None:
                out = out + corr
    return out


@dataclass(frozen=True)
class Step:
    """The result of one Gauss-Newton step of :class:`_Solver`."""

    theta: dict[str, np.ndarray]  # linear parameters per effect
    kappa: np.ndarray  # (6,) drive-gain factor
    pred: np.ndarray | None  # (N, 6) predicted currents on all samples (only when asked for)
    loss: float  # weighted training loss
    joint_loss: np.ndarray | None = None  # (6,) its share per joint (the per-joint searches)


class _Solver:
    """One weighted least-squares step of the linearised model for fixed delay and searched
    parameters."""

    def __init__(self, ctx: Context, split: Split, joints: Mapping[str, np.ndarray]) -> None:
        self.ctx, self.joints = ctx, joints
        self.rows = np.flatnonzero(split.train)
        self.meas = ctx.data.current[self.rows]
        self.w = ctx.weight
        self.fixed = _torque_sum(ctx, [], {}, joints)  # i0 + wrench (constant for these effects)
        self._last: tuple[tuple, np.ndarray] | None = None  # corrections at the last theta

    def _corrections_at(self, theta: Mapping[str, np.ndarray]) -> np.ndarray:
        """:func:`_corrections` at ``theta`` (N, 6), kept for the next step at the same theta (a
        line search over the delay or v_s steps from one theta)."""
        key = tuple((name, np.asarray(value).tobytes()) for name, value in sorted(theta.items()))
        if self._last is None or self._last[0] != key:
            self._last = (key, _corrections(self.ctx, self.joints, theta) + np.zeros_like(self.fixed))
        return self._last[1]

    def step(self, delay: float, searched: Mapping[str, Any], kappa: np.ndarray,
             theta: Mapping[str, np.ndarray], full: bool = False, linearised: bool = False
             ) -> Step:
        """One Gauss-Newton step from ``theta`` / ``kappa`` (predictions on all samples if ``full``;
        ``linearised``: only the loss, of the linearised model at the solution, which is exact for
        linear effects; what a line search over the delay or v_s needs)."""
        ctx, joints, rows = self.ctx, self.joints, self.rows
        d_total = ctx.d0 + delay
        shift = ctx.shifter.apply
        blocks = _linear_blocks(ctx, joints, searched)
        bar_theta = {name: theta.get(name, _zeros(name, cols, mask)) for name, cols, mask in blocks}
        fixed = self.fixed
        inertia_fixed = self._corrections_at(theta)
        gain_name = _of_fit(ctx, joints, "gain")
        t_bar = _torque_sum(ctx, blocks, bar_theta, joints) if gain_name is not None else None
        target = self.meas - ctx.o0 - shift(kappa * (fixed + inertia_fixed), d_total, rows)

        # Columns: shared ones act on every joint, per-joint ones on a single joint, so the normal
        # equations are assembled joint by joint (A^T A = sum_j G_j^T G_j).
        shared: list[np.ndarray] = []  # (n_rows, 6) each
        layout: list[tuple[str, int, int]] = []  # (effect, joint or -1, parameter index)
        own: list[list[np.ndarray]] = [[] for _ in range(ctx.robot.dof)]  # per joint: (n_rows,) columns
        own_index: list[list[int]] = [[] for _ in range(ctx.robot.dof)]
        own_layout: list[tuple[str, int, int]] = []
        for name, cols, mask in blocks:
            shifted = ctx.shifted_columns(name, searched.get(name) if ctx.component(name).search else None,
                                          d_total,
                                          rows) * kappa[None, :, None]
            for p in range(cols.shape[2]):
                if mask is None:
                    shared.append(shifted[:, :, p])
                    layout.append((name, -1, p))
                else:
                    for j in np.flatnonzero(mask):
                        own[j].append(shifted[:, j, p])
                        own_index[j].append(len(own_layout))
                        own_layout.append((name, int(j), p))
        if t_bar is not None and gain_name is not None:
            shifted = shift(t_bar, d_total, rows)
            for j in np.flatnonzero(joints[gain_name]):
                own[j].append(shifted[:, j])
                own_index[j].append(len(own_layout))
                own_layout.append((gain_name, int(j), 0))
        current_blocks = _linear_blocks(ctx, joints, searched, torque_side=False)
        for name, cols, mask in current_blocks:
            shifted = ctx.shifted_columns(name, None, d_total, rows)
            for p in range(cols.shape[2]):
                for j in np.flatnonzero(mask):
                    own[j].append(shifted[:, j, p])
                    own_index[j].append(len(own_layout))
                    own_layout.append((name, int(j), p))
        n_shared = len(shared)
        layout += own_layout
        n_par = len(layout)

        new_theta: dict[str, np.ndarray] = {}
        new_kappa = kappa.copy()
        x = np.zeros(0)
        if n_par:
            # Gauss-Newton in kappa: i ~ kappa_bar (fixed + X theta) + dkappa t_bar + o.
            ata = np.zeros((n_par, n_par))
            atb = np.zeros(n_par)
            per_joint = []  # (joint, its parameters, G_j^T G_j, G_j^T b_j)
            for j in range(ctx.robot.dof):
                cols_j = own[j] + [col[:, j] for col in shared]
                if not cols_j:
                    continue
                idx = np.array([n_shared + k for k in own_index[j]] + list(range(n_shared)), dtype=int)
                g = np.column_stack(cols_j) * self.w[j]
                gtg, gtb = g.T @ g, g.T @ (target[:, j] * self.w[j])
                ata[np.ix_(idx, idx)] += gtg
                atb[idx] += gtb
                per_joint.append((j, idx, gtg, gtb))
            ridge = 1e-10 * np.trace(ata) / n_par + 1e-12
            x = _bounded_solve(ata + ridge * np.eye(n_par), atb, _lower_bounds(ctx, layout))
            if linearised:
                joint_loss = np.sum((target * self.w) ** 2, axis=0)
                for j, idx, gtg, gtb in per_joint:
                    xj = x[idx]
                    joint_loss[j] += float(xj @ gtg @ xj) - 2.0 * float(xj @ gtb)
                b2 = float(np.sum((target * self.w) ** 2))
                return Step(theta={}, kappa=kappa, pred=None,
                            loss=max(b2 - 2.0 * float(x @ atb) + float(x @ ata @ x), 0.0),
                            joint_loss=np.maximum(joint_loss, 0.0))
        for name, cols, mask in blocks + current_blocks:
            new_theta[name] = _zeros(name, cols, mask)
        for value, (name, j, p) in zip(x, layout):
            if name == gain_name:
                new_kappa[j] = kappa[j] + value
            elif j < 0:
                new_theta[name][p] = value
            else:
                new_theta[name][j, p] = value
        new_kappa = np.clip(new_kappa, 0.2, 5.0)
        total = new_kappa * _torque_sum(ctx, blocks, new_theta, joints, base=self.fixed)
        total = _block_sum(current_blocks, new_theta, total)
        pred_rows = shift(total, d_total, rows) + ctx.o0
        weighted = ((pred_rows - self.meas) * self.w) ** 2
        pred = shift(total, d_total) + ctx.o0 if full else None
        return Step(theta=new_theta, kappa=new_kappa, pred=pred, loss=float(np.sum(weighted)),
                    joint_loss=weighted.sum(axis=0))


def _lower_bounds(ctx: Context, layout: list[tuple[str, int, int]]) -> np.ndarray:
    """Lower bound of each parameter: -base level for the per-joint levels of nonnegative effects
    (base + change >= 0), else -inf."""
    lower = np.full(len(layout), -np.inf)
    for k, (name, j, p) in enumerate(layout):
        comp = ctx.component(name) if name in ctx.catalogue else None
        if j >= 0 and comp is not None and comp.nonnegative:
            base = ctx.base.get(name)
            lower[k] = -float(np.asarray(base[comp.params[p].name])[j]) if base else 0.0
    return lower


def _bounded_solve(ata: np.ndarray, atb: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """argmin x' ata x / 2 - atb' x subject to x >= lower (bounded least squares on the Cholesky
    factor; the plain solution when it is already feasible)."""
    x = np.linalg.solve(ata, atb)
    if np.all(x >= lower):
        return x
    from scipy.optimize import lsq_linear

    r = np.linalg.cholesky(ata).T  # ata = r' r
    y = np.linalg.solve(r.T, atb)
    return lsq_linear(r, y, bounds=(lower, np.full(lower.size, np.inf)), method="bvls").x


def _zeros(name: str, cols: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    return np.zeros(cols.shape[2]) if mask is None else np.zeros(cols.shape[1:])


def _line_search(loss: Callable[[float], float], lo: float, hi: float, n_grid: int,
                 log: bool = False) -> float:
    """Minimise a 1-D loss on [lo, hi]: grid, then golden-section refinement around the two best
    local minima of the grid (a coarse grid can put the best node in the wrong basin); the
    one-joint case of :func:`_line_search_joints`."""
    one = np.ones(1, dtype=bool)
    found = _line_search_joints(lambda v: np.array([loss(float(v[0]))]), np.array([lo], dtype=float),
                                one, np.array([lo], dtype=float), np.array([hi], dtype=float), n_grid,
                                log=log)
    return float(found[0])


def _quantized(value: Any, quantum: float | None) -> Any:
    """``value`` rounded to a log grid of ``quantum`` (relative step; None: unchanged), so that a
    search revisits the same values and their cached columns."""
    if quantum is None:
        return value if np.ndim(value) else float(value)
    step = np.log1p(quantum)
    out = np.exp(np.round(np.log(value) / step) * step)
    return out if np.ndim(value) else float(out)


def _per_joint_search(ctx: Context, name: str) -> bool:
    """Whether effect ``name``'s searched parameter has one value per joint (its ParamSpec kind)."""
    comp = ctx.component(name)
    return any(p.name == comp.search and p.kind == "joint" for p in comp.params)


def _search_joints(ctx: Context, solver: _Solver, name: str, mask: np.ndarray,
                   searched: Mapping[str, Any], delay: float, kappa: np.ndarray,
                   theta: Mapping[str, np.ndarray], init: Fit | None) -> np.ndarray:
    """The per-joint searched parameter of ``name`` (dof,): each joint of ``mask`` (but those the
    base model fixes, :meth:`Effect.search_kept`) minimises its own share of the linearised loss,
    all of them in one search (:func:`_line_search_joints`); a global log grid for a joint new to
    the effect, a local bracket around an accepted joint's value."""
    comp = ctx.component(name)
    start = np.asarray(searched[name], dtype=float)
    free = mask.copy()
    if name in ctx.base:
        free &= ~comp.search_kept(ctx.base[name])
    lo, hi = (np.full(start.size, v, dtype=float) for v in comp.search_range)
    accepted = np.zeros(start.size, dtype=bool)
    if init is not None and name in init.joints and init.searched.get(name) is not None:
        accepted = free & np.asarray(init.joints[name], dtype=bool)
    lo[accepted] = np.maximum(lo[accepted], start[accepted] / 1.5)
    hi[accepted] = np.minimum(hi[accepted], start[accepted] * 1.5)
    n_grid = 3 if np.all(accepted[free]) else 10
    quantum = comp.search_quantum

    def loss(values: np.ndarray) -> np.ndarray:
        trial = {**searched, name: _quantized(values, quantum)}
        return solver.step(delay, trial, kappa, theta, linearised=True).joint_loss

    found = _line_search_joints(loss, start, free, lo, hi, n_grid)
    return np.where(free, _quantized(found, quantum), start)


def _line_search_joints(loss: Callable[[np.ndarray], np.ndarray], start: np.ndarray,
                        free: np.ndarray, lo: np.ndarray, hi: np.ndarray, n_grid: int,
                        log: bool = True) -> np.ndarray:
    """Grid and golden-section search of every joint in ``free`` at once (``log``: on a log
    scale): ``loss(values (dof,))`` gives the per-joint losses, each joint's value moves on its own
    grid on [lo_j, hi_j] and is refined around its best (and a rival) local minimum by its own
    golden sections; the joints outside ``free`` stay at ``start``."""
    if not np.any(free):
        return start.copy()
    to = np.log if log else (lambda v: v)
    back = np.exp if log else (lambda v: v)
    joints = np.flatnonzero(free)
    grid = np.linspace(to(lo), to(hi), n_grid)  # (n_grid, dof)

    def at(x: np.ndarray) -> np.ndarray:
        return loss(np.where(free, back(x), start))

    values = np.array([at(g) for g in grid])  # (n_grid, dof)
    best = [[(float(values[k, j]), float(grid[k, j])) for k in range(n_grid)] for j in range(start.size)]
    brackets = []  # per basin rank: (a, b) per joint
    for rank in range(2):
        a, b, any_rival = grid[0].copy(), grid[-1].copy(), False
        for j in joints:
            v = values[:, j]
            minima = [k for k in range(n_grid) if (k == 0 or v[k] <= v[k - 1])
                      and (k == n_grid - 1 or v[k] <= v[k + 1])]
            ranked = sorted(minima, key=lambda k: v[k])
            near = 0.1 * (float(np.max(v)) - float(v[ranked[0]]))
            k = ranked[0]
            if rank == 1 and len(ranked) > 1 and v[ranked[1]] - v[ranked[0]] <= near:
                k, any_rival = ranked[1], True
            a[j], b[j] = grid[max(k - 1, 0), j], grid[min(k + 1, n_grid - 1), j]
        if rank == 0 or any_rival:
            brackets.append((a, b))
    for a, b in brackets:
        for f, x in _golden_joints(at, a, b):
            for j in joints:
                best[j].append((float(f[j]), float(x[j])))
    out = start.copy()
    for j in joints:
        out[j] = float(back(min(best[j])[1]))
    return out


def _golden_joints(loss: Callable[[np.ndarray], np.ndarray], a: np.ndarray, b: np.ndarray,
                   steps: int = 10) -> list[tuple[np.ndarray, np.ndarray]]:
    """Golden-section search on per-joint intervals [a_j, b_j] at once (``loss`` gives per-joint
    losses): its last two (losses, x) pairs."""
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = loss(c), loss(d)
    for _ in range(steps):
        left = fc < fd
        a, b = np.where(left, a, c), np.where(left, d, b)
        new = np.where(left, b - ratio * (b - a), a + ratio * (b - a))
        f_new = loss(new)
        c, d = np.where(left, new, d), np.where(left, c, new)
        fc, fd = np.where(left, f_new, fd), np.where(left, fc, f_new)
    return [(fc, c), (fd, d)]


def fit_model(ctx: Context, joints: Mapping[str, np.ndarray], split: Split, *,
              init: Fit | None = None, search: frozenset[str] | set[str] = frozenset()) -> Fit:
    """Fit the effects in ``joints`` on the fit part of ``split``.

    Args:
        ctx: data and base model.
        joints: effect -> (6,) joint mask.
        split: fit / held-out split (only ``split.train`` is used).
        init: starting values (accepted effects keep their delay / v_s unless searched).
        search: effects whose nonlinear parameter is searched (the delay, ``fit = "delay"``, and
            the components with a ``search`` parameter).
    Returns:
        :class:`Fit` with predictions on all samples.
    """
    joints = {k: np.asarray(v, dtype=bool) for k, v in joints.items()}
    solver = _Solver(ctx, split, joints)
    theta = {k: v.copy() for k, v in (init.theta if init else {}).items() if k in joints}
    gain_name, delay_name = _of_fit(ctx, joints, "gain"), _of_fit(ctx, joints, "delay")
    kappa = init.kappa.copy() if init is not None and gain_name is not None else np.ones(ctx.robot.dof)
    delay = init.delay if init is not None and delay_name is not None else 0.0
    searched: dict[str, Any] = {}  # effect -> its searched parameter (the base model's is kept)
    from_base: set[str] = set()
    dof = ctx.robot.dof
    for name in joints:
        comp = ctx.component(name)
        if comp.search is None:
            continue
        base_value = ctx.base.get(name, {}).get(comp.search)
        if init is not None and init.searched.get(name) is not None:
            searched[name] = init.searched[name]
        else:
            searched[name] = comp.search_default
        if _per_joint_search(ctx, name):
            searched[name] = np.broadcast_to(np.asarray(searched[name], dtype=float), (dof,)).copy()
            if base_value is not None:  # the base's value where the base holds the effect
                kept = comp.search_kept(ctx.base[name])
                searched[name][kept] = np.asarray(base_value, dtype=float)[kept]
                if np.all(kept | ~joints[name]):
                    from_base.add(name)
        elif base_value is not None:
            searched[name] = base_value
            from_base.add(name)
    iterative = any(ctx.component(k).fit == "gain" or ctx.component(k).iterative for k in joints)
    n_outer = 6 if iterative else 1
    result = None
    last = np.inf
    for it in range(n_outer):
        if it == 0 or (it == 1 and gain_name is not None):
            # a global grid for a new effect, a local bracket around an accepted one's value;
            # again once the drive gains have moved from their start (the loss in delay and v_s
            # depends on them)
            if delay_name is not None and delay_name in search:
                lo, hi = DELAY_RANGE[0] - ctx.d0, DELAY_RANGE[1] - ctx.d0
                n_grid = 11
                if init is not None and delay_name in init.joints:
                    lo, hi, n_grid = max(lo, delay - 0.005), min(hi, delay + 0.005), 3
                delay = _line_search(lambda d: solver.step(d, searched, kappa, theta,
                                                           linearised=True).loss, lo, hi, n_grid)
            for name in [n for n in searched if n in search and n not in from_base]:
                if _per_joint_search(ctx, name):
                    searched[name] = _search_joints(ctx, solver, name, joints[name], searched,
                                                    delay, kappa, theta, init)
                    continue
                lo, hi = ctx.component(name).search_range
                n_grid = 10
                if init is not None and name in init.joints and init.searched.get(name) is not None:
                    value = float(searched[name])
                    lo, hi, n_grid = max(lo, value / 1.5), min(hi, value * 1.5), 3
                quantum = ctx.component(name).search_quantum
                searched[name] = _quantized(_line_search(
                    lambda v: solver.step(delay, {**searched, name: _quantized(v, quantum)}, kappa,
                                          theta, linearised=True).loss, lo, hi, n_grid, log=True),
                    quantum)
        step = solver.step(delay, searched, kappa, theta, full=True)
        theta, kappa, loss = step.theta, step.kappa, step.loss
        result = Fit(joints=joints, theta=theta, kappa=kappa, delay=delay, searched=dict(searched),
                     pred=step.pred,
                     train_loss=loss)
        if abs(last - loss) <= 1e-5 * max(loss, 1e-12):
            break
        last = loss
    if result is None:  # n_outer >= 1: the loop ran
        raise RuntimeError("fit_model ran no iteration")
    return result


# -- catalogue parameters ---------------------------------------------------------------------------
def delta_effects(ctx: Context, fit: Fit) -> dict[str, dict[str, Any]]:
    """The fitted effects as catalogue parameters, as changes on top of the base model (each
    component's ``report``: a gain effect reports the true gains, base gain / kappa, a delay the
    added delay). Effects with nothing left (no joints, zero tilt) are omitted."""
    out: dict[str, dict[str, Any]] = {}
    for name, mask in fit.joints.items():
        params = ctx.component(name).report(ctx, fit, mask)
        if params is not None:
            out[name] = params
    return out


def merge_effects(base: EffectsLike, delta: Mapping[str, Mapping[str, Any]], *, check: bool = True
                  ) -> Effects:
    """Base model effects extended by fitted changes (as :func:`delta_effects` reports them), by
    each component's ``merge``: friction levels, rotor inertia, offsets and delay add up, payloads
    combine as rigid bodies, tilts as rotations, drive gains replace the base ones.
    ``check=False``: fitted changes outside an effect's domain (a negative payload mass) are kept
    for the plausibility check instead of raising. The result is the one new :class:`Effects` of a
    fit (the fitted values validated once, here), for the joint count of ``base``."""
    base = as_effects(base)
    out: dict[str, Any] = {k: dict(v) for k, v in base.items()}
    for name, params in Effects.from_dict(delta, base.catalogue, check=check, dof=base.dof).items():
        merged = base.component(name).merge(out[name], params) if name in out else dict(params)
        if merged is None:
            out.pop(name, None)
        else:
            out[name] = merged
    # the changes were checked above (unless check=False); merged in-domain values stay in it
    return Effects.from_dict(out, base.catalogue, check=False, dof=base.dof)


def predict_effects(ctx: Context, effects: EffectsLike) -> np.ndarray:
    """Currents (N, 6) [A] of the nominal model with ``effects``, by the catalogue's apply_effects."""
    data, out = ctx.data, np.empty_like(ctx.data.current)
    effects = as_effects(effects, ctx.catalogue)
    use_wrench = any(effects.component(name).wrench_term for name in effects)
    for idx in data.segments():
        out[idx] = fx.apply_effects(ctx.robot, data.q[idx], data.qd[idx], data.qdd[idx], effects,
                                    wrench=data.wrench[idx] if use_wrench else None,
                                    stamps=data.stamps[idx])
    return out


def predict_fit(ctx: Context, fit: Fit, *, drop: tuple[str, ...] = (), joint: int | None = None
                ) -> np.ndarray:
    """Currents (N, 6) of a fitted model with the effects in ``drop`` switched off (no refit).

    Args:
        ctx, fit: the fitted model.
        drop: effects to switch off.
        joint: switch them off on this joint only (per-joint effects); None: everywhere.
    """
    joints = {k: v for k, v in fit.joints.items()}
    theta = {k: v.copy() for k, v in fit.theta.items()}
    kappa = fit.kappa.copy()
    delay = fit.delay
    for name in drop:
        if name not in joints:
            continue
        fit_kind = ctx.component(name).fit
        if joint is not None and ctx.per_joint(name):
            if fit_kind == "gain":
                kappa[joint] = 1.0
            else:
                theta[name][joint] = 0.0
            continue
        if fit_kind == "gain":
            kappa[:] = 1.0
        if fit_kind == "delay":
            delay = 0.0
        joints.pop(name)
        theta.pop(name, None)
    blocks = _linear_blocks(ctx, joints, fit.searched)
    total = kappa * _torque_sum(ctx, blocks, theta, joints)
    total = _block_sum(_linear_blocks(ctx, joints, fit.searched, torque_side=False), theta, total)
    return ctx.shifter.apply(total, ctx.d0 + delay) + ctx.o0
