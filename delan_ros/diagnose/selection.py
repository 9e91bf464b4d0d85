"""Greedy forward selection of catalogue effects, scored on held-out blocks against the noise floor.

Each round fits every remaining candidate together with all accepted effects (refit of everything),
keeps, per joint, only joints whose held-out gain is significant (paired t-test over held-out blocks
and a minimum relative gain), and accepts the candidate with the largest held-out gain. Nested
look-alikes (Coulomb inside Stribeck and asymmetric Coulomb) go to the simpler one unless the richer
one is significantly better. A backward pass drops accepted effects that later ones made redundant.
The search itself (:func:`delan_ros.diagnose.moves.select`) and its moves live in
:mod:`delan_ros.diagnose.moves`; this class evaluates candidates and holds the held-out tests and
the fits they share.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from delan_ros.diagnose.confidence import lookalike_confidence
from delan_ros.diagnose.data import Split, noise_floor
from delan_ros.diagnose.fit import Fit, fit_model, predict_fit
from delan_ros.diagnose.results import Accepted
from delan_ros.diagnose.scoring import Candidate, Scorer, excess, gain_stat
from delan_ros.diagnose.terms import Context

LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class DiagnoseConfig:
    """Selection thresholds.

    Attributes:
        t_crit: paired t-statistic over held-out blocks a gain must exceed.
        min_rel_gain: smallest held-out loss reduction accepted, relative to the loss before.
        min_confidence: findings below it are left out (listed in the notes).
        min_size: smallest effect reported on a joint: RMS in held-out noise std.
        min_size_more: smallest term on a further joint of a per-joint effect present on every
            joint of a real arm (its component's ``every_joint``) that is at least ``min_size`` on
            one of its joints (viscous friction of the wrists beside that of the
            base joints: the effect is there, its size on each joint is what the data say).
        max_findings: most effects accepted.
        block_len: samples per held-out block (None: automatic).
        candidates: effects considered (default: the whole catalogue).
    """

    t_crit: float = 3.0
    min_confidence: float = 0.5
    min_size: float = 0.5
    min_size_more: float = 0.2
    min_rel_gain: float = 0.01
    max_findings: int = 11
    block_len: int | None = None
    candidates: tuple[str, ...] | None = None  # None: every registered effect the fit handles


class Selector:
    """Greedy forward selection with refit, then backward elimination."""

    def __init__(self, ctx: Context, split: Split, config: DiagnoseConfig,
                 exclude: Mapping[str, np.ndarray] | None = None) -> None:
        self.ctx, self.split, self.config = ctx, split, config
        self.scorer = Scorer(ctx, split)
        self.has_wrench = ctx.data.wrench is not None
        # effect -> joints (6,) where its best fit was implausible: never tried there again
        self.exclude = {k: np.asarray(v, dtype=bool) for k, v in (exclude or {}).items()}
        self.weak: list[Accepted] = []  # accepted, then left out for their low confidence
        self._fits: dict[tuple, Fit] = {}  # full fits of sets of findings (see _state)
        self._base: np.ndarray | None = None  # currents of the base model (see _base_pred)

    def candidates(self, accepted: Mapping[str, np.ndarray]) -> list[str]:
        """Effects still to try (a wrench term only with a recorded wrench), and the declared
        pairs whose members are all still to try."""
        out = []
        names = self.config.candidates
        if names is None:
            names = tuple(comp.name for comp in self.ctx.catalogue if comp.fit != "none")
        for name in names:
            if name in accepted or self.excluded(name).all():
                continue
            if not self.available(name):
                continue
            out.append(name)
        for pair in self.ctx.catalogue.pairs():
            if all(name in out for name in pair.split("+")):
                out.append(pair)
        return out

    def lacks_wrench(self, name: str) -> bool:
        """Whether candidate ``name`` (an effect or ``a+b``) has a wrench term but the data no
        recorded wrench."""
        return not self.has_wrench and any(self.ctx.component(p).wrench_term
                                           for p in name.split("+"))

    def available(self, name: str) -> bool:
        """Whether candidate ``name`` can be tried: no wrench term without a recorded wrench or
        already in the base model."""
        return not self.lacks_wrench(name) and not any(
            self.ctx.component(p).wrench_term and p in self.ctx.base for p in name.split("+"))

    @property
    def dof(self) -> int:
        """The robot's joint count."""
        return int(self.ctx.robot.dof)

    def significant_joints(self, before: np.ndarray, after: np.ndarray) -> np.ndarray:
        """Joints whose held-out loss ``after`` is significantly below ``before`` (K, 6 block SSE)."""
        return self.joint_tests(before, after)[0]

    def joint_tests(self, before: np.ndarray, after: np.ndarray, size: float | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(significant (6,), evidence t (6,)) per joint (``size``: the smallest term in noise std
        RMS, default ``min_size``)."""
        c = self.config
        size = c.min_size if size is None else size
        mask = np.zeros(self.dof, dtype=bool)
        tvals = np.zeros(self.dof)
        for j in range(self.dof):
            total = float(np.sum(before[:, j]))
            gain = total - float(np.sum(after[:, j]))
            floor = float(self.scorer.floor[j])
            # at least min_rel_gain of what is above the noise, and min_size^2 of the noise itself
            # (a term of RMS min_size noise std on the joint removes that much)
            tvals[j] = gain_stat(before[:, j], after[:, j])
            mask[j] = (gain > max(c.min_rel_gain * excess(total, floor), size ** 2 * floor)
                       and tvals[j] > c.t_crit)
        return mask, tvals

    def own_joints(self, fit: Fit, names: list[str], sse: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Joints where the candidate's own terms (switched off without refit) matter held out,
        with the per-joint evidence t.

        Comparing against the model before the candidate would credit the candidate with what the
        refit of the accepted effects gains on other joints.
        """
        sc = self.scorer
        if self.ctx.per_joint(names[0]):
            sig, more, tvals = np.zeros(self.dof, dtype=bool), np.zeros(self.dof, dtype=bool), np.zeros(self.dof)
            for j in range(self.dof):
                off = sc.sse(predict_fit(self.ctx, fit, drop=tuple(names), joint=j))
                mask, t = self.joint_tests(off, sse)
                sig[j], tvals[j] = mask[j], t[j]
                more[j] = self.joint_tests(off, sse, self.config.min_size_more)[0][j]
            spread = sig.any() and all(self.ctx.component(n).every_joint for n in names)
            return (more if spread else sig), tvals
        return self.joint_tests(sc.sse(predict_fit(self.ctx, fit, drop=tuple(names))), sse)

    def evaluate(self, name: str, accepted: dict[str, np.ndarray], state: Fit | None,
                 base_sse: np.ndarray, start: np.ndarray | None = None,
                 readmit: bool = False) -> Candidate:
        """Fit candidate ``name`` (an effect or ``a+b``) with every accepted effect; keep the joints
        (of ``start``, default all; ``readmit``: the excluded ones too) where it helps on held-out
        data."""
        c, sc = self.config, self.scorer
        names = name.split("+")
        joints = dict(accepted)
        first = np.ones(self.dof, dtype=bool) if start is None else np.asarray(start, dtype=bool)
        first = first & self.identifiable(names)
        for n in names:
            first &= readmit | ~self.excluded(n)
        joints.update({n: first.copy() for n in names})
        fit = fit_model(self.ctx, joints, self.split, init=state, search=set(names))
        sse = sc.sse(fit.pred)
        parts: dict[str, np.ndarray] = {}
        if self.ctx.per_joint(names[0]):
            # each part keeps the joints where its own term is significant; refit on those until
            # every kept joint is still significant (masks only shrink)
            for _ in range(3):
                tvals = np.zeros(self.dof)
                for n in names:
                    sig_n, t_n = self.own_joints(fit, [n], sse)
                    sig_n &= self.ctx.component(n).shape_ok(fit.theta.get(n), self.dof)  # a Stribeck hump: s > c
                    parts[n] = joints[n] & sig_n
                    tvals = np.maximum(tvals, np.where(parts[n], t_n, 0.0))
                if not any(parts[n].any() for n in names):
                    return Candidate(name, fit, np.zeros(self.dof, dtype=bool), sc.loss(sse), sse,
                                     valid=False)
                if all(np.array_equal(parts[n], joints[n]) for n in names):
                    break
                joints.update(parts)
                fit = fit_model(self.ctx, joints, self.split, init=fit, search=set(names))
                sse = sc.sse(fit.pred)
            mask = np.logical_or.reduce([parts[n] for n in names])
            if not all(parts[n].any() for n in names):  # a pair needs both members
                return Candidate(name, fit, mask, sc.loss(sse), sse, valid=False)
        else:
            mask, tvals = self.own_joints(fit, names, sse)
        valid_form = mask.any() and all(self.beats_counterpart(n, joints, fit, sse, mask)
                                        for n in names)
        before, after = sc.loss(base_sse), sc.loss(sse)
        total = float(np.sum(before))
        gain = (total - float(np.sum(after))) / excess(total, float(sc.floor @ sc.w2))
        # evidence: the total held-out loss, or the strongest joint the effect acts on
        t = max(gain_stat(before, after), float(np.max(tvals[mask])) if mask.any() else 0.0)
        valid = bool(mask.any() and max(gain, self.local_gain(base_sse, sse, mask)) > c.min_rel_gain
                     and t > c.t_crit and valid_form)
        if valid and name in self.ctx.catalogue:  # a change its component can accept at all
            comp = self.ctx.component(name)  # (a payload's total mass >= 0)
            valid = comp.valid_change(self.ctx.base.get(name),
                                      comp.report(self.ctx, fit, fit.joints[name]))
        return Candidate(name, fit, mask, after, sse, valid=valid, gain=gain, t_stat=t,
                         parts=parts)

    def beats_counterpart(self, name: str, joints: Mapping[str, np.ndarray], fit: Fit,
                           sse: np.ndarray, mask: np.ndarray) -> bool:
        """Whether the fit beats its component's counterpart (the same form without the physics,
        e.g. a delay's mirror image, refitted with its nonlinear parameter held) by the acceptance
        standard held out on the joints of ``mask`` (where the candidate acts); True when the
        component has none."""
        other = self.ctx.component(name).counterpart(fit)
        if other is None:
            return True
        rival = fit_model(self.ctx, {k: joints[k] for k in fit.joints}, self.split, init=other)
        return self.better_sse(self.scorer.sse(rival.pred), sse, mask)[0]

    def excluded(self, name: str) -> np.ndarray:
        """Joints (6,) where ``name`` may not be tried (its best fit there was implausible)."""
        return self.exclude.get(name, np.zeros(self.dof, dtype=bool))

    def identifiable(self, names: list[str]) -> np.ndarray:
        """Joints (6,) where every part of a candidate can be told from the noise at all (each
        component's ``identifiable``: a drive gain needs a rigid-body current well above it)."""
        mask = np.ones(self.dof, dtype=bool)
        noise = np.sqrt(noise_floor(self.ctx.data))
        for name in names:
            mask &= self.ctx.component(name).identifiable(self.ctx, noise)
        return mask

    def local_gain(self, before: np.ndarray, after: np.ndarray, mask: np.ndarray) -> float:
        """Relative held-out gain on the joints of ``mask`` (K, 6 block SSE): what a per-joint
        effect removes of the loss above the noise there (not diluted by the other joints)."""
        sc = self.scorer
        w2 = np.where(mask, sc.w2, 0.0)
        total = float(np.sum(before @ w2))
        return (total - float(np.sum(after @ w2))) / excess(total, float(sc.floor @ w2))

    def weak_notes(self) -> list[str]:
        """One line per effect left out for its low confidence."""
        return [f"{entry.effect} on joints {np.flatnonzero(entry.joints).tolist()} not reported: "
                f"confidence {entry.confidence:.2f} < {self.config.min_confidence} (a look-alike "
                "explains it as well or better, or it is at the noise)" for entry in self.weak]

    def state(self, order: list[Accepted]) -> tuple[dict[str, np.ndarray], Fit | None]:
        accepted = {entry.effect: entry.joints for entry in order}
        if not accepted:
            return accepted, None
        key = tuple(sorted((name, np.asarray(mask, dtype=bool).tobytes())
                           for name, mask in accepted.items()))
        if key not in self._fits:  # the same set of findings is refitted by several passes
            self._fits[key] = fit_model(self.ctx, accepted, self.split, search=set(accepted))
        return accepted, self._fits[key]

    def base_pred(self) -> np.ndarray:
        """Currents of the base model (no finding), computed once."""
        if self._base is None:
            self._base = fit_model(self.ctx, {}, self.split).pred
        return self._base

    def without(self, accepted: Mapping[str, np.ndarray], full: Fit | None, name: str
                 ) -> tuple[dict[str, np.ndarray], Fit | None, np.ndarray]:
        """The findings but ``name``, their fit (from ``full``) and its held-out block SSE."""
        rest = {k: v for k, v in accepted.items() if k != name}
        rest_fit = fit_model(self.ctx, rest, self.split, init=full) if rest else None
        return rest, rest_fit, self.scorer.sse(rest_fit.pred if rest_fit is not None
                                                else self.base_pred())

    def confidence(self, best: Candidate, cands: Mapping[str, Candidate]
                    ) -> tuple[float, list[dict[str, Any]]]:
        """Probability-like confidence that ``best`` (not a look-alike) explains the gain."""
        return lookalike_confidence(self.ctx.catalogue, best, cands, self.config.t_crit,
                                    self.better_candidate)

    def better_candidate(self, a: Candidate, b: Candidate) -> tuple[bool, float]:
        """Whether candidate ``b`` beats ``a`` by the acceptance standard on the joints either acts
        on, and the t."""
        return self.better_sse(a.block_sse, b.block_sse, np.asarray(a.joints, dtype=bool)
                               | np.asarray(b.joints, dtype=bool))

    def better_sse(self, before: np.ndarray, after: np.ndarray, mask: np.ndarray | None = None
                   ) -> tuple[bool, float]:
        """Whether block SSE (K, 6) ``after`` beats ``before`` on the joints of ``mask`` (None or
        empty: all) by the acceptance standard, and the t. The gain must also be worth a term of
        ``min_size`` noise std RMS on one of those joints (two look-alikes whose predictions differ
        by less are not told apart, however consistent the difference)."""
        sc = self.scorer
        w2 = sc.w2 if mask is None or not np.any(mask) else np.where(mask, sc.w2, 0.0)
        c = self.config
        b, a = before @ w2, after @ w2
        t = gain_stat(b, a)
        total = float(np.sum(b))
        gain = total - float(np.sum(a))
        floor = float(sc.floor @ w2)
        size = c.min_size ** 2 * floor / max(int(np.count_nonzero(w2)), 1)
        if gain <= max(c.min_rel_gain * excess(total, floor), size):
            t = min(t, c.t_crit)  # too small to matter: no evidence beyond the boundary
        return bool(t > c.t_crit), float(min(t, 1e6))

    def better(self, before: np.ndarray, after: np.ndarray) -> tuple[bool, float]:
        """Whether block losses ``after`` beat ``before`` by the acceptance standard, and the t."""
        c, sc = self.config, self.scorer
        t = gain_stat(before, after)
        total = float(np.sum(before))
        rel = (total - float(np.sum(after))) / excess(total, float(sc.floor @ sc.w2))
        return bool(t > c.t_crit and rel > c.min_rel_gain), float(min(t, 1e6))

