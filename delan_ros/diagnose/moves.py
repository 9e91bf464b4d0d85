"""The search of the selection (:func:`select`) and its moves over a
:class:`~delan_ros.diagnose.selection.Selector`: greedy forward steps, swaps for look-alikes, the
joint masks regrown and pruned, the backward pass, and the confidences refreshed against the final
model. Each move reads the selector's evaluation of
candidates and its held-out tests; it changes only the order of accepted effects it returns."""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Mapping

import numpy as np

from delan_ros.diagnose.fit import delta_effects, fit_model, merge_effects, predict_fit
from delan_ros.diagnose.lookalikes import lookalikes, nested_in, pair_members, plainer
from delan_ros.diagnose.plausibility import implausible
from delan_ros.diagnose.results import Accepted
from delan_ros.diagnose.scoring import Candidate, excess, gain_stat
from delan_ros.diagnose.selection import Selector

LOG = logging.getLogger("delan_ros.diagnose.selection")


def select(sel: Selector) -> list[Accepted]:
    """The selection's accepted effects in the order found (``sel.weak``: those left out for
    their low confidence)."""
    excluded = {name for name in sel.exclude if sel.excluded(name).all()}
    banned = set(excluded)  # grows with each swap
    order = search(sel, forward(sel, [], banned), banned)
    weak = [entry for entry in order if entry.confidence < sel.config.min_confidence]
    if not weak:
        return order
    # more likely a look-alike or noise than the effect: banned, and searched again (what the
    # first search swapped out may come back); kept, with its low confidence, when the model
    # without it is significantly worse held out
    strong = [entry for entry in order if entry.confidence >= sel.config.min_confidence]
    banned = excluded | {entry.effect for entry in weak}
    again = search(sel, forward(sel, strong, banned), banned, changed=True)
    weak += [entry for entry in again if entry.confidence < sel.config.min_confidence]
    again = [entry for entry in again if entry.confidence >= sel.config.min_confidence]
    if sel.better_sse(held_out_sse(sel, again), held_out_sse(sel, order))[0]:
        return order
    sel.weak = weak
    return again


def held_out_sse(sel: Selector, order: list[Accepted]) -> np.ndarray:
    """(K, 6) held-out block SSE of the model of ``order`` (all refitted)."""
    full = sel.state(order)[1]
    return sel.scorer.sse(full.pred if full is not None else sel.base_pred())


def search(sel: Selector, order: list[Accepted], banned: set[str], changed: bool = False
            ) -> list[Accepted]:
    """Swaps and forward steps, then the joint masks and the backward pass, until nothing
    changes; the confidences re-evaluated against the final model if anything did."""
    for _ in range(3):
        for _ in range(3):
            if not swap(sel, order, banned):
                break
            changed = True
            order = forward(sel, order, banned)
        order, grown = regrow(sel, order)
        if not grown:
            order, grown = regrow_together(sel, order)
        order, dropped = backward(sel, order)
        order, pruned = prune(sel, order)
        changed |= grown or dropped or pruned
        if not (grown or dropped or pruned) or not order:
            break
    return refresh(sel, order) if changed and order else order


def forward(sel: Selector, order: list[Accepted], banned: set[str]) -> list[Accepted]:
    """Greedy forward steps from ``order`` until no candidate is significant."""
    order = list(order)
    accepted, state = sel.state(order)
    base_sse = sel.scorer.sse(state.pred if state is not None else sel.base_pred())
    while len(order) < sel.config.max_findings:
        cands = {name: sel.evaluate(name, accepted, state, base_sse)
                 for name in sel.candidates(accepted) if name not in banned}
        best = pick(sel, cands)
        if best is None:
            break
        confidence, alternatives = sel.confidence(best, cands)
        LOG.info("accepted %s on joints %s (held-out gain %.3f, t %.1f, confidence %.2f)",
                 best.name, np.flatnonzero(best.joints).tolist(), best.gain, best.t_stat,
                 confidence)
        for name in best.name.split("+"):
            accepted[name] = best.joints_of(name)
            order.append(Accepted(name, best.joints_of(name), confidence, alternatives,
                                  best.t_stat))
        state = fit_model(sel.ctx, accepted, sel.split, init=best.fit,
                          search=set(accepted))
        base_sse = sel.scorer.sse(state.pred)
    return order


def pick(sel: Selector, cands: Mapping[str, Candidate]) -> Candidate | None:
    """The valid candidate of largest held-out gain, or the simplest not significantly worse."""
    valid = [cand for cand in cands.values() if cand.valid]
    if not valid:
        return None
    cat = sel.ctx.catalogue
    top = best = max(valid, key=lambda cand: cand.gain)
    while True:  # parsimony: a special case or a plainer look-alike that is not significantly
        # worse than the best one wins (the data do not separate them)
        simpler = [cand for cand in valid
                   if (nested_in(cat, cand.name, best.name) or plainer(cat, cand.name, best.name))
                   and not sel.better_candidate(cand, top)[0]]
        if not simpler:
            return best
        best = max(simpler, key=lambda cand: cand.gain)


def swap(sel: Selector, order: list[Accepted], banned: set[str]) -> bool:
    """Replace one accepted effect by a look-alike when that is significantly better held out,
    or by a special case of it (Coulomb for asymmetric Coulomb) that is not significantly worse.

    Greedy selection can take a look-alike first (say asymmetric Coulomb absorbing part of a
    payload); once the other effects are in, its look-alikes are tried in its place.
    """
    if not order:
        return False
    sc = sel.scorer
    cat = sel.ctx.catalogue
    pairs, members = cat.pairs(), pair_members(cat)
    accepted, full = sel.state(order)
    if full is None:  # order is not empty
        raise RuntimeError("no fit of the accepted findings")
    full_sse = sc.sse(full.pred)
    best: tuple[float, str, Candidate, dict[str, Candidate]] | None = None
    for name in [entry.effect for entry in order]:
        rest, rest_fit, rest_sse = sel.without(accepted, full, name)
        alts = list(lookalikes(cat, name)) + [pair for pair in pairs if name in lookalikes(cat, pair)]
        cands = {}
        for alt in alts:
            parts = alt.split("+")
            if alt in banned or any(p in banned or (p in rest and p not in members)
                                    for p in parts):
                continue
            if alt in pairs and name in parts:
                continue
            if not sel.available(alt):
                continue
            cand = sel.evaluate(alt, rest, rest_fit, rest_sse)
            cands[alt] = cand
            if not cand.valid:
                continue
            # judged on the joints either acts on (a local look-alike is not diluted by the
            # loss on the other joints)
            mask = np.asarray(cand.joints, dtype=bool) | np.asarray(accepted[name], dtype=bool)
            wins, t = sel.better_sse(full_sse, cand.block_sse, mask)
            if wins:
                score = t  # significantly better than the current model
            elif ((nested_in(cat, alt, name) or plainer(cat, alt, name))
                  and not sel.better_sse(cand.block_sse, full_sse, mask)[0]):
                score = -1e6  # a special case of the accepted effect, not significantly worse
            else:
                continue
            if best is None or score > best[0]:
                best = (score, name, cand, cands)
    if best is None:
        return False
    t, name, cand, cands = best
    confidence, alternatives = sel.confidence(cand, cands)
    LOG.info("swapped %s for %s (%s)", name, cand.name,
             "simpler, as good held out" if t < 0 else f"held-out better by t {t:.1f}")
    banned.add(name)
    parts = cand.name.split("+")
    order[:] = [entry for entry in order if entry.effect != name and entry.effect not in parts]
    for part in parts:
        order.append(Accepted(part, cand.joints_of(part), confidence, alternatives, cand.t_stat))
    return True


def refresh(sel: Selector, order: list[Accepted]) -> list[Accepted]:
    """Confidence and alternatives of each finding re-evaluated against the final model."""
    accepted, full = sel.state(order)
    out = []
    for entry in order:
        name, mask = entry.effect, entry.joints
        rest, rest_fit, rest_sse = sel.without(accepted, full, name)
        names = [name] + list(lookalikes(sel.ctx.catalogue, name)) + list(sel.ctx.catalogue.pairs())
        cands = {}
        for alt in dict.fromkeys(names):
            parts = alt.split("+")
            if any(p in rest for p in parts) or sel.lacks_wrench(alt):
                continue
            cands[alt] = sel.evaluate(alt, rest, rest_fit, rest_sse,
                                       start=mask if alt == name else None)
        confidence, alternatives = sel.confidence(cands[name], cands)
        out.append(Accepted(name, mask, confidence, alternatives,
                            max(entry.t_stat, cands[name].t_stat)))
    return out


def regrow(sel: Selector, order: list[Accepted]) -> tuple[list[Accepted], bool]:
    """Per-joint effects take the joints they now need: each is refitted on every joint with
    the other findings in the model and keeps the joints where its own term is significant
    (a joint it missed while a later finding's effect still hid it); returns the order and
    whether any mask changed."""
    changed = False
    for k, entry in enumerate(order):
        if not sel.ctx.per_joint(entry.effect):
            continue
        accepted, full = sel.state(order)
        rest, rest_fit, rest_sse = sel.without(accepted, full, entry.effect)
        cand = sel.evaluate(entry.effect, rest, rest_fit, rest_sse, readmit=True)
        mask = cand.joints_of(entry.effect)
        old = np.asarray(entry.joints, dtype=bool)
        if not cand.valid or not (mask & ~old).any():
            continue
        if sel.excluded(entry.effect)[mask & ~old].any():
            # an excluded joint comes back only where its fit with every finding is plausible
            # (changes on top of the base model, judged on their total: a payload change < 0 on a
            # base payload is a lighter payload)
            total = merge_effects(sel.ctx.base, delta_effects(sel.ctx, cand.fit), check=False)
            if implausible(total, entry.effect,
                           np.flatnonzero(mask & ~old).tolist(), sel.ctx.robot):
                mask = mask & ~sel.excluded(entry.effect)
                if not (mask & ~old).any():
                    continue
        LOG.info("%s: joints %s -> %s given the other findings", entry.effect,
                 np.flatnonzero(old).tolist(), np.flatnonzero(mask).tolist())
        order[k] = replace(entry, joints=mask | old)  # pruning removes what is not needed
        changed = True
    return order, changed


def regrow_together(sel: Selector, order: list[Accepted]) -> tuple[list[Accepted], bool]:
    """Per-joint effects that each hide the other on a joint (an offset at standstill and a
    Stribeck hump in motion: neither alone is significant there) take the joint together:
    every accepted per-joint effect missing on the joint is refitted there at once, and those
    whose own term is then significant keep it when the model is significantly better on that
    joint; returns the order and whether any mask changed."""
    per = [k for k, entry in enumerate(order) if sel.ctx.per_joint(entry.effect)]
    if len(per) < 2:
        return order, False
    sc = sel.scorer
    accepted, full = sel.state(order)
    if full is None:
        raise RuntimeError("no fit of the accepted findings")
    full_sse = sc.sse(full.pred)
    for j in range(sel.dof):
        names = [order[k].effect for k in per if not order[k].joints[j]
                 and not sel.excluded(order[k].effect)[j]
                 and sel.identifiable([order[k].effect])[j]]
        if len(names) < 2:
            continue
        joints = {k: np.asarray(v, dtype=bool).copy() for k, v in accepted.items()}
        for name in names:
            joints[name][j] = True
        fit = fit_model(sel.ctx, joints, sel.split, init=full)
        sse = sc.sse(fit.pred)
        gained = []
        for name in names:
            off = sc.sse(predict_fit(sel.ctx, fit, drop=(name,), joint=j))
            size = sel.config.min_size_more if sel.ctx.component(name).every_joint else None
            ok = sel.joint_tests(off, sse, size)[0][j]
            ok &= bool(sel.ctx.component(name).shape_ok(fit.theta.get(name), sel.dof)[j])
            if ok:
                gained.append(name)
        only = np.zeros(sel.dof, dtype=bool)
        only[j] = True
        if len(gained) < 2 or not sel.better_sse(full_sse, sse, only)[0]:
            continue
        LOG.info("%s: joint %d taken together given the other findings", "+".join(gained), j)
        order = [replace(entry, joints=np.asarray(entry.joints, dtype=bool) | only)
                 if entry.effect in gained else entry for entry in order]
        return order, True
    return order, False


def prune(sel: Selector, order: list[Accepted]) -> tuple[list[Accepted], bool]:
    """Per-joint effects keep only the joints they are needed on: a joint goes when the
    effect's own term there is not significant in the model of all accepted effects (a joint
    it took before a later effect explained it); returns the order and whether any joint was
    removed."""
    changed = False
    sc = sel.scorer
    for _ in range(6):
        accepted, full = sel.state(order)
        if full is None:
            break
        full_sse = sc.sse(full.pred)
        drop: tuple[str, int] | None = None
        why = "its term is not significant"
        for name, mask in accepted.items():
            if not sel.ctx.per_joint(name):
                continue
            sig = np.zeros(sel.dof, dtype=bool)
            more = np.zeros(sel.dof, dtype=bool)
            for j in np.flatnonzero(mask):
                off = sc.sse(predict_fit(sel.ctx, full, drop=(name,), joint=int(j)))
                sig[j] = sel.joint_tests(off, full_sse)[0][j]
                more[j] = sel.joint_tests(off, full_sse, sel.config.min_size_more)[0][j]
            # further joints of an effect that is there (and on every joint of a real arm)
            keep = more if sig.any() and sel.ctx.component(name).every_joint else sig
            gone = np.flatnonzero(mask & ~keep)
            if gone.size and drop is None:
                drop = (name, int(gone[0]))
        if drop is None:
            break
        name, joint = drop
        LOG.info("%s: not needed on joint %d given the other findings (%s)", name, joint, why)
        changed = True
        out = []
        for entry in order:
            if entry.effect == name:
                mask = np.asarray(entry.joints, dtype=bool).copy()
                mask[joint] = False
                if not mask.any():
                    continue
                entry = replace(entry, joints=mask)
            out.append(entry)
        order = out
    return order, changed


def backward(sel: Selector, order: list[Accepted]) -> tuple[list[Accepted], bool]:
    """Drop accepted effects whose removal does not significantly hurt the held-out loss;
    returns the remaining ones and whether any was dropped."""
    if not order:
        return order, False
    c, sc = sel.config, sel.scorer
    changed, dropped = True, False
    while changed and order:
        changed = False
        full, full_fit = sel.state(order)
        if full_fit is None:  # order is not empty
            raise RuntimeError("no fit of the accepted findings")
        full_sse = sc.sse(full_fit.pred)
        full_loss = sc.loss(full_sse)
        for k in range(len(order) - 1, -1, -1):
            name = order[k].effect
            rest = {n: m for n, m in full.items() if n != name}
            fit = fit_model(sel.ctx, rest, sel.split, init=full_fit)
            sse = sc.sse(fit.pred)
            loss = sc.loss(sse)
            total = float(np.sum(loss))
            gain = (total - float(np.sum(full_loss))) / excess(total, float(sc.floor @ sc.w2))
            # the evidence of the forward step: the total loss or a joint the effect acts on
            mask = np.asarray(order[k].joints, dtype=bool)
            joint_sig = sel.joint_tests(sse, full_sse)[0] & mask
            gain = max(gain, sel.local_gain(sse, full_sse, mask))  # as the forward step
            if gain <= c.min_rel_gain or (gain_stat(loss, full_loss) <= c.t_crit
                                          and not joint_sig.any()):
                LOG.info("dropping %s: redundant given the other findings", name)
                del order[k]
                changed = dropped = True
                break
    return order, dropped
