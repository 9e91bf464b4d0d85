"""Greedy forward selection of catalogue effects, scored on held-out blocks against the noise floor.

Each round fits every remaining candidate together with all accepted effects (refit of everything),
keeps, per joint, only joints whose held-out gain is significant (paired t-test over held-out blocks
and a minimum relative gain), and accepts the candidate with the largest held-out gain. Nested
look-alikes (Coulomb inside Stribeck and asymmetric Coulomb) go to the simpler one unless the richer
one is significantly better. A backward pass drops accepted effects that later ones made redundant.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from delan_ros.diagnose.confidence import lookalike_confidence
from delan_ros.diagnose.data import Split, noise_floor
from delan_ros.diagnose.fit import Fit, delta_effects, fit_model, merge_effects, predict_fit
from delan_ros.diagnose.lookalikes import PAIR, lookalikes, nested_in, plainer
from delan_ros.diagnose.plausibility import implausible
from delan_ros.diagnose.results import Accepted
from delan_ros.diagnose.scoring import Candidate, Scorer, excess, gain_stat
from delan_ros.diagnose.terms import Context, per_joint
from delan_ros.sim.catalogue import COMPONENTS, component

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
        """Effects still to try (external_wrench only with a recorded wrench)."""
        out = []
        names = self.config.candidates
        if names is None:
            names = tuple(n for n, comp in COMPONENTS.items() if comp.fit != "none")
        for name in names:
            if name in accepted or self.excluded(name).all():
                continue
            if name == "external_wrench" and (not self.has_wrench or name in self.ctx.base):
                continue
            out.append(name)
        if all(name in out for name in PAIR.split("+")):
            out.append(PAIR)
        return out

    def significant_joints(self, before: np.ndarray, after: np.ndarray) -> np.ndarray:
        """Joints whose held-out loss ``after`` is significantly below ``before`` (K, 6 block SSE)."""
        return self._joint_tests(before, after)[0]

    def _joint_tests(self, before: np.ndarray, after: np.ndarray, size: float | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(significant (6,), evidence t (6,)) per joint (``size``: the smallest term in noise std
        RMS, default ``min_size``)."""
        c = self.config
        size = c.min_size if size is None else size
        mask = np.zeros(6, dtype=bool)
        tvals = np.zeros(6)
        for j in range(6):
            total = float(np.sum(before[:, j]))
            gain = total - float(np.sum(after[:, j]))
            floor = float(self.scorer.floor[j])
            # at least min_rel_gain of what is above the noise, and min_size^2 of the noise itself
            # (a term of RMS min_size noise std on the joint removes that much)
            tvals[j] = gain_stat(before[:, j], after[:, j])
            mask[j] = (gain > max(c.min_rel_gain * excess(total, floor), size ** 2 * floor)
                       and tvals[j] > c.t_crit)
        return mask, tvals

    def _own_joints(self, fit: Fit, names: list[str], sse: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Joints where the candidate's own terms (switched off without refit) matter held out,
        with the per-joint evidence t.

        Comparing against the model before the candidate would credit the candidate with what the
        refit of the accepted effects gains on other joints.
        """
        sc = self.scorer
        if per_joint(names[0]):
            sig, more, tvals = np.zeros(6, dtype=bool), np.zeros(6, dtype=bool), np.zeros(6)
            for j in range(6):
                off = sc.sse(predict_fit(self.ctx, fit, drop=tuple(names), joint=j))
                mask, t = self._joint_tests(off, sse)
                sig[j], tvals[j] = mask[j], t[j]
                more[j] = self._joint_tests(off, sse, self.config.min_size_more)[0][j]
            spread = sig.any() and all(component(n).every_joint for n in names)
            return (more if spread else sig), tvals
        return self._joint_tests(sc.sse(predict_fit(self.ctx, fit, drop=tuple(names))), sse)

    def evaluate(self, name: str, accepted: dict[str, np.ndarray], state: Fit | None,
                 base_sse: np.ndarray, start: np.ndarray | None = None,
                 readmit: bool = False) -> Candidate:
        """Fit candidate ``name`` (an effect or ``a+b``) with every accepted effect; keep the joints
        (of ``start``, default all; ``readmit``: the excluded ones too) where it helps on held-out
        data."""
        c, sc = self.config, self.scorer
        names = name.split("+")
        joints = dict(accepted)
        first = np.ones(6, dtype=bool) if start is None else np.asarray(start, dtype=bool)
        first = first & self.identifiable(names)
        for n in names:
            first &= readmit | ~self.excluded(n)
        joints.update({n: first.copy() for n in names})
        fit = fit_model(self.ctx, joints, self.split, init=state, search=set(names))
        sse = sc.sse(fit.pred)
        parts: dict[str, np.ndarray] = {}
        if per_joint(names[0]):
            # each part keeps the joints where its own term is significant; refit on those until
            # every kept joint is still significant (masks only shrink)
            for _ in range(3):
                tvals = np.zeros(6)
                for n in names:
                    sig_n, t_n = self._own_joints(fit, [n], sse)
                    sig_n &= component(n).shape_ok(fit.theta.get(n))  # a Stribeck hump: s > c
                    parts[n] = joints[n] & sig_n
                    tvals = np.maximum(tvals, np.where(parts[n], t_n, 0.0))
                if not any(parts[n].any() for n in names):
                    return Candidate(name, fit, np.zeros(6, dtype=bool), sc.loss(sse), sse,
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
            mask, tvals = self._own_joints(fit, names, sse)
        valid_form = mask.any() and all(self._beats_counterpart(n, joints, fit, sse, mask)
                                        for n in names)
        before, after = sc.loss(base_sse), sc.loss(sse)
        total = float(np.sum(before))
        gain = (total - float(np.sum(after))) / excess(total, float(sc.floor @ sc.w2))
        # evidence: the total held-out loss, or the strongest joint the effect acts on
        t = max(gain_stat(before, after), float(np.max(tvals[mask])) if mask.any() else 0.0)
        valid = bool(mask.any() and max(gain, self._local_gain(base_sse, sse, mask)) > c.min_rel_gain
                     and t > c.t_crit and valid_form)
        if name == "payload" and valid:
            mass = delta_effects(self.ctx, fit).get("payload", {}).get("mass", 0.0)
            base_mass = self.ctx.base.get("payload", {}).get("mass", 0.0)
            valid = mass + base_mass >= 0.0
        return Candidate(name, fit, mask, after, sse, valid=valid, gain=gain, t_stat=t,
                         parts=parts)

    def _beats_counterpart(self, name: str, joints: Mapping[str, np.ndarray], fit: Fit,
                           sse: np.ndarray, mask: np.ndarray) -> bool:
        """Whether the fit beats its component's counterpart (the same form without the physics,
        e.g. a delay's mirror image, refitted with its nonlinear parameter held) by the acceptance
        standard held out on the joints of ``mask`` (where the candidate acts); True when the
        component has none."""
        other = component(name).counterpart(fit)
        if other is None:
            return True
        rival = fit_model(self.ctx, {k: joints[k] for k in fit.joints}, self.split, init=other)
        return self.better_sse(self.scorer.sse(rival.pred), sse, mask)[0]

    def excluded(self, name: str) -> np.ndarray:
        """Joints (6,) where ``name`` may not be tried (its best fit there was implausible)."""
        return self.exclude.get(name, np.zeros(6, dtype=bool))

    def identifiable(self, names: list[str]) -> np.ndarray:
        """Joints (6,) where every part of a candidate can be told from the noise at all (each
        component's ``identifiable``: a drive gain needs a rigid-body current well above it)."""
        mask = np.ones(6, dtype=bool)
        noise = np.sqrt(noise_floor(self.ctx.data))
        for name in names:
            mask &= component(name).identifiable(self.ctx, noise)
        return mask

    def _local_gain(self, before: np.ndarray, after: np.ndarray, mask: np.ndarray) -> float:
        """Relative held-out gain on the joints of ``mask`` (K, 6 block SSE): what a per-joint
        effect removes of the loss above the noise there (not diluted by the other joints)."""
        sc = self.scorer
        w2 = np.where(mask, sc.w2, 0.0)
        total = float(np.sum(before @ w2))
        return (total - float(np.sum(after @ w2))) / excess(total, float(sc.floor @ w2))

    def run(self) -> list[Accepted]:
        """Accepted effects in the order found."""
        excluded = {name for name in self.exclude if self.excluded(name).all()}
        banned = set(excluded)  # grows with each swap
        order = self._search(self._forward([], banned), banned)
        weak = [entry for entry in order if entry.confidence < self.config.min_confidence]
        if not weak:
            return order
        # more likely a look-alike or noise than the effect: banned, and searched again (what the
        # first search swapped out may come back); kept, with its low confidence, when the model
        # without it is significantly worse held out
        strong = [entry for entry in order if entry.confidence >= self.config.min_confidence]
        banned = excluded | {entry.effect for entry in weak}
        again = self._search(self._forward(strong, banned), banned, changed=True)
        weak += [entry for entry in again if entry.confidence < self.config.min_confidence]
        again = [entry for entry in again if entry.confidence >= self.config.min_confidence]
        if self.better_sse(self._held_out_sse(again), self._held_out_sse(order))[0]:
            return order
        self.weak = weak
        return again

    def _held_out_sse(self, order: list[Accepted]) -> np.ndarray:
        """(K, 6) held-out block SSE of the model of ``order`` (all refitted)."""
        full = self._state(order)[1]
        return self.scorer.sse(full.pred if full is not None else self._base_pred())

    def _search(self, order: list[Accepted], banned: set[str], changed: bool = False
                ) -> list[Accepted]:
        """Swaps and forward steps, then the joint masks and the backward pass, until nothing
        changes; the confidences re-evaluated against the final model if anything did."""
        for _ in range(3):
            for _ in range(3):
                if not self._swap(order, banned):
                    break
                changed = True
                order = self._forward(order, banned)
            order, grown = self._regrow(order)
            if not grown:
                order, grown = self._regrow_together(order)
            order, dropped = self._backward(order)
            order, pruned = self._prune(order)
            changed |= grown or dropped or pruned
            if not (grown or dropped or pruned) or not order:
                break
        return self._refresh(order) if changed and order else order

    def weak_notes(self) -> list[str]:
        """One line per effect left out for its low confidence."""
        return [f"{entry.effect} on joints {np.flatnonzero(entry.joints).tolist()} not reported: "
                f"confidence {entry.confidence:.2f} < {self.config.min_confidence} (a look-alike "
                "explains it as well or better, or it is at the noise)" for entry in self.weak]

    def _state(self, order: list[Accepted]) -> tuple[dict[str, np.ndarray], Fit | None]:
        accepted = {entry.effect: entry.joints for entry in order}
        if not accepted:
            return accepted, None
        key = tuple(sorted((name, np.asarray(mask, dtype=bool).tobytes())
                           for name, mask in accepted.items()))
        if key not in self._fits:  # the same set of findings is refitted by several passes
            self._fits[key] = fit_model(self.ctx, accepted, self.split, search=set(accepted))
        return accepted, self._fits[key]

    def _pick(self, cands: Mapping[str, Candidate]) -> Candidate | None:
        """The valid candidate of largest held-out gain, or the simplest not significantly worse."""
        valid = [cand for cand in cands.values() if cand.valid]
        if not valid:
            return None
        top = best = max(valid, key=lambda cand: cand.gain)
        while True:  # parsimony: a special case or a plainer look-alike that is not significantly
            # worse than the best one wins (the data do not separate them)
            simpler = [cand for cand in valid
                       if (nested_in(cand.name, best.name) or plainer(cand.name, best.name))
                       and not self.better_candidate(cand, top)[0]]
            if not simpler:
                return best
            best = max(simpler, key=lambda cand: cand.gain)

    def _forward(self, order: list[Accepted], banned: set[str]) -> list[Accepted]:
        """Greedy forward steps from ``order`` until no candidate is significant."""
        order = list(order)
        accepted, state = self._state(order)
        base_sse = self.scorer.sse(state.pred if state is not None else self._base_pred())
        while len(order) < self.config.max_findings:
            cands = {name: self.evaluate(name, accepted, state, base_sse)
                     for name in self.candidates(accepted) if name not in banned}
            best = self._pick(cands)
            if best is None:
                break
            confidence, alternatives = self._confidence(best, cands)
            LOG.info("accepted %s on joints %s (held-out gain %.3f, t %.1f, confidence %.2f)",
                     best.name, np.flatnonzero(best.joints).tolist(), best.gain, best.t_stat,
                     confidence)
            for name in best.name.split("+"):
                accepted[name] = best.joints_of(name)
                order.append(Accepted(name, best.joints_of(name), confidence, alternatives,
                                      best.t_stat))
            state = fit_model(self.ctx, accepted, self.split, init=best.fit,
                              search=set(accepted))
            base_sse = self.scorer.sse(state.pred)
        return order

    def _swap(self, order: list[Accepted], banned: set[str]) -> bool:
        """Replace one accepted effect by a look-alike when that is significantly better held out,
        or by a special case of it (Coulomb for asymmetric Coulomb) that is not significantly worse.

        Greedy selection can take a look-alike first (say asymmetric Coulomb absorbing part of a
        payload); once the other effects are in, its look-alikes are tried in its place.
        """
        if not order:
            return False
        sc = self.scorer
        accepted, full = self._state(order)
        if full is None:  # order is not empty
            raise RuntimeError("no fit of the accepted findings")
        full_sse = sc.sse(full.pred)
        best: tuple[float, str, Candidate, dict[str, Candidate]] | None = None
        for name in [entry.effect for entry in order]:
            rest, rest_fit, rest_sse = self._without(accepted, full, name)
            alts = list(lookalikes(name))
            if name in lookalikes(PAIR):
                alts.append(PAIR)
            cands = {}
            for alt in alts:
                parts = alt.split("+")
                if alt in banned or any(p in banned or (p in rest and p not in PAIR.split("+"))
                                        for p in parts):
                    continue
                if alt == PAIR and name in parts:
                    continue
                if alt == "external_wrench" and (not self.has_wrench or alt in self.ctx.base):
                    continue
                cand = self.evaluate(alt, rest, rest_fit, rest_sse)
                cands[alt] = cand
                if not cand.valid:
                    continue
                # judged on the joints either acts on (a local look-alike is not diluted by the
                # loss on the other joints)
                mask = np.asarray(cand.joints, dtype=bool) | np.asarray(accepted[name], dtype=bool)
                wins, t = self.better_sse(full_sse, cand.block_sse, mask)
                if wins:
                    score = t  # significantly better than the current model
                elif ((nested_in(alt, name) or plainer(alt, name))
                      and not self.better_sse(cand.block_sse, full_sse, mask)[0]):
                    score = -1e6  # a special case of the accepted effect, not significantly worse
                else:
                    continue
                if best is None or score > best[0]:
                    best = (score, name, cand, cands)
        if best is None:
            return False
        t, name, cand, cands = best
        confidence, alternatives = self._confidence(cand, cands)
        LOG.info("swapped %s for %s (%s)", name, cand.name,
                 "simpler, as good held out" if t < 0 else f"held-out better by t {t:.1f}")
        banned.add(name)
        parts = cand.name.split("+")
        order[:] = [entry for entry in order if entry.effect != name and entry.effect not in parts]
        for part in parts:
            order.append(Accepted(part, cand.joints_of(part), confidence, alternatives, cand.t_stat))
        return True

    def _base_pred(self) -> np.ndarray:
        """Currents of the base model (no finding), computed once."""
        if self._base is None:
            self._base = fit_model(self.ctx, {}, self.split).pred
        return self._base

    def _without(self, accepted: Mapping[str, np.ndarray], full: Fit | None, name: str
                 ) -> tuple[dict[str, np.ndarray], Fit | None, np.ndarray]:
        """The findings but ``name``, their fit (from ``full``) and its held-out block SSE."""
        rest = {k: v for k, v in accepted.items() if k != name}
        rest_fit = fit_model(self.ctx, rest, self.split, init=full) if rest else None
        return rest, rest_fit, self.scorer.sse(rest_fit.pred if rest_fit is not None
                                                else self._base_pred())

    def _confidence(self, best: Candidate, cands: Mapping[str, Candidate]
                    ) -> tuple[float, list[dict[str, Any]]]:
        """Probability-like confidence that ``best`` (not a look-alike) explains the gain."""
        return lookalike_confidence(best, cands, self.config.t_crit, self.better_candidate)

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

    def _refresh(self, order: list[Accepted]) -> list[Accepted]:
        """Confidence and alternatives of each finding re-evaluated against the final model."""
        accepted, full = self._state(order)
        out = []
        for entry in order:
            name, mask = entry.effect, entry.joints
            rest, rest_fit, rest_sse = self._without(accepted, full, name)
            names = [name] + list(lookalikes(name)) + [PAIR]
            cands = {}
            for alt in dict.fromkeys(names):
                parts = alt.split("+")
                if any(p in rest for p in parts) or (alt == "external_wrench"
                                                     and not self.has_wrench):
                    continue
                cands[alt] = self.evaluate(alt, rest, rest_fit, rest_sse,
                                           start=mask if alt == name else None)
            confidence, alternatives = self._confidence(cands[name], cands)
            out.append(Accepted(name, mask, confidence, alternatives,
                                max(entry.t_stat, cands[name].t_stat)))
        return out

    def _regrow(self, order: list[Accepted]) -> tuple[list[Accepted], bool]:
        """Per-joint effects take the joints they now need: each is refitted on every joint with
        the other findings in the model and keeps the joints where its own term is significant
        (a joint it missed while a later finding's effect still hid it); returns the order and
        whether any mask changed."""
        changed = False
        for k, entry in enumerate(order):
            if not per_joint(entry.effect):
                continue
            accepted, full = self._state(order)
            rest, rest_fit, rest_sse = self._without(accepted, full, entry.effect)
            cand = self.evaluate(entry.effect, rest, rest_fit, rest_sse, readmit=True)
            mask = cand.joints_of(entry.effect)
            old = np.asarray(entry.joints, dtype=bool)
            if not cand.valid or not (mask & ~old).any():
                continue
            if self.excluded(entry.effect)[mask & ~old].any():
                # an excluded joint comes back only where its fit with every finding is plausible
                total = merge_effects(self.ctx.base, delta_effects(self.ctx, cand.fit))
                if implausible(entry.effect, total[entry.effect],
                               np.flatnonzero(mask & ~old).tolist(), self.ctx.robot):
                    mask = mask & ~self.excluded(entry.effect)
                    if not (mask & ~old).any():
                        continue
            LOG.info("%s: joints %s -> %s given the other findings", entry.effect,
                     np.flatnonzero(old).tolist(), np.flatnonzero(mask).tolist())
            order[k] = replace(entry, joints=mask | old)  # pruning removes what is not needed
            changed = True
        return order, changed

    def _regrow_together(self, order: list[Accepted]) -> tuple[list[Accepted], bool]:
        """Per-joint effects that each hide the other on a joint (an offset at standstill and a
        Stribeck hump in motion: neither alone is significant there) take the joint together:
        every accepted per-joint effect missing on the joint is refitted there at once, and those
        whose own term is then significant keep it when the model is significantly better on that
        joint; returns the order and whether any mask changed."""
        per = [k for k, entry in enumerate(order) if per_joint(entry.effect)]
        if len(per) < 2:
            return order, False
        sc = self.scorer
        accepted, full = self._state(order)
        if full is None:
            raise RuntimeError("no fit of the accepted findings")
        full_sse = sc.sse(full.pred)
        for j in range(6):
            names = [order[k].effect for k in per if not order[k].joints[j]
                     and not self.excluded(order[k].effect)[j]
                     and self.identifiable([order[k].effect])[j]]
            if len(names) < 2:
                continue
            joints = {k: np.asarray(v, dtype=bool).copy() for k, v in accepted.items()}
            for name in names:
                joints[name][j] = True
            fit = fit_model(self.ctx, joints, self.split, init=full)
            sse = sc.sse(fit.pred)
            gained = []
            for name in names:
                off = sc.sse(predict_fit(self.ctx, fit, drop=(name,), joint=j))
                size = self.config.min_size_more if component(name).every_joint else None
                ok = self._joint_tests(off, sse, size)[0][j]
                ok &= bool(component(name).shape_ok(fit.theta.get(name))[j])
                if ok:
                    gained.append(name)
            only = np.zeros(6, dtype=bool)
            only[j] = True
            if len(gained) < 2 or not self.better_sse(full_sse, sse, only)[0]:
                continue
            LOG.info("%s: joint %d taken together given the other findings", "+".join(gained), j)
            order = [replace(entry, joints=np.asarray(entry.joints, dtype=bool) | only)
                     if entry.effect in gained else entry for entry in order]
            return order, True
        return order, False

    def _prune(self, order: list[Accepted]) -> tuple[list[Accepted], bool]:
        """Per-joint effects keep only the joints they are needed on: a joint goes when the
        effect's own term there is not significant in the model of all accepted effects (a joint
        it took before a later effect explained it); returns the order and whether any joint was
        removed."""
        changed = False
        sc = self.scorer
        for _ in range(6):
            accepted, full = self._state(order)
            if full is None:
                break
            full_sse = sc.sse(full.pred)
            drop: tuple[str, int] | None = None
            why = "its term is not significant"
            for name, mask in accepted.items():
                if not per_joint(name):
                    continue
                sig = np.zeros(6, dtype=bool)
                more = np.zeros(6, dtype=bool)
                for j in np.flatnonzero(mask):
                    off = sc.sse(predict_fit(self.ctx, full, drop=(name,), joint=int(j)))
                    sig[j] = self._joint_tests(off, full_sse)[0][j]
                    more[j] = self._joint_tests(off, full_sse, self.config.min_size_more)[0][j]
                # further joints of an effect that is there (and on every joint of a real arm)
                keep = more if sig.any() and component(name).every_joint else sig
                gone = np.flatnonzero(mask & ~keep)
                if gone.size and drop is None:
                    drop = (name, int(gone[0]))
            if drop is None:
                break
            name, j = drop
            LOG.info("%s: not needed on joint %d given the other findings (%s)", name, j, why)
            changed = True
            out = []
            for entry in order:
                if entry.effect == name:
                    mask = np.asarray(entry.joints, dtype=bool).copy()
                    mask[j] = False
                    if not mask.any():
                        continue
                    entry = replace(entry, joints=mask)
                out.append(entry)
            order = out
        return order, changed

    def _backward(self, order: list[Accepted]) -> tuple[list[Accepted], bool]:
        """Drop accepted effects whose removal does not significantly hurt the held-out loss;
        returns the remaining ones and whether any was dropped."""
        if not order:
            return order, False
        c, sc = self.config, self.scorer
        changed, dropped = True, False
        while changed and order:
            changed = False
            full, full_fit = self._state(order)
            full_sse = sc.sse(full_fit.pred)
            full_loss = sc.loss(full_sse)
            for k in range(len(order) - 1, -1, -1):
                name = order[k].effect
                rest = {n: m for n, m in full.items() if n != name}
                fit = fit_model(self.ctx, rest, self.split, init=full_fit)
                sse = sc.sse(fit.pred)
                loss = sc.loss(sse)
                total = float(np.sum(loss))
                gain = (total - float(np.sum(full_loss))) / excess(total, float(sc.floor @ sc.w2))
                # the evidence of the forward step: the total loss or a joint the effect acts on
                mask = np.asarray(order[k].joints, dtype=bool)
                joint_sig = self._joint_tests(sse, full_sse)[0] & mask
                gain = max(gain, self._local_gain(sse, full_sse, mask))  # as the forward step
                if gain <= c.min_rel_gain or (gain_stat(loss, full_loss) <= c.t_crit
                                              and not joint_sig.any()):
                    LOG.info("dropping %s: redundant given the other findings", name)
                    del order[k]
                    changed = dropped = True
                    break
        return order, dropped

