"""``diagnose()``: run the selection, exclude implausible best fits, and report the findings in
order of importance with held-out NMSE before / after each."""

from __future__ import annotations

import logging
import numpy as np

from delan_ros.diagnose.data import DiagnoseData, Split, block_split, noise_floor
from delan_ros.diagnose.fit import (Fit, delta_effects, fit_model, merge_effects, predict_effects,
                                    predict_fit)
from delan_ros.diagnose.joint_order import find_swap
from delan_ros.diagnose.lookalikes import lookalike_notes
from delan_ros.diagnose.moves import select
from delan_ros.diagnose.plausibility import DataProblem, implausible, likely_causes
from delan_ros.diagnose.results import Accepted, Diagnosis, Finding
from delan_ros.diagnose.selection import DiagnoseConfig, Selector
from delan_ros.diagnose.terms import Context
from delan_ros.metrics import nmse
from delan_ros.robot.model import RobotModel
from delan_ros.sim.catalogue import Catalogue
from delan_ros.sim.effects import Effects, EffectsLike

LOG = logging.getLogger(__name__)

#: Likely causes that say the data themselves are wrong (no rerun of the selection then); a
#: current scale alone ("units or robot type") may also be large effects, so it does not stop it.
WRONG_DATA = ("joint order", "units:", "sign", "robot type")


def diagnose(robot: RobotModel, data: DiagnoseData, *,
             base: EffectsLike | None = None, config: DiagnoseConfig = DiagnoseConfig(),
             catalogue: Catalogue | None = None) -> Diagnosis:
    """Find what the base model (nominal + ``base`` effects) gets wrong in ``data``.

    Args:
        robot: nominal robot model.
        data: measured samples (several trajectories allowed).
        base: effects already in the model (an ``--extends`` overlay); None = nominal.
        config: selection thresholds.
        catalogue: the effects looked for (default: that of ``base``, else the built-in one).
    Returns:
        :class:`Diagnosis`: findings in order of importance with held-out NMSE before / after each.
    """
    ctx = Context(robot, data, base, catalogue)
    split = block_split(data, config.block_len)
    pred_sim = predict_effects(ctx, ctx.base)
    exclude: dict[str, np.ndarray] = {}
    problems: list[DataProblem] = []
    best_loss: np.ndarray | None = None  # held-out block loss of the first, implausible best fit
    causes: list[str] = []
    for _ in range(4):  # an implausible best fit is excluded where it is implausible, and rerun
        selector = Selector(ctx, split, config, exclude)
        findings, effects, pred_ext = _findings(ctx, split, selector, select(selector), pred_sim)
        bad = _implausible(findings, effects, robot)
        if not bad:
            break
        for problem, joints in bad:
            LOG.warning("implausible best fit %s: %s", problem.effect, "; ".join(problem.problems))
            exclude[problem.effect] = exclude.get(problem.effect, np.zeros(robot.dof, dtype=bool)) | joints
        problems += [problem for problem, _ in bad]
        if best_loss is None:
            best_loss = selector.scorer.loss(selector.scorer.sse(pred_ext))
        causes = likely_causes(robot, data, pred_sim)
        if any(cause.startswith(WRONG_DATA) for cause in causes):
            break  # the data themselves are wrong: rerunning the selection would not help
    notes: list[str] = []
    if problems:  # keep only the plausible findings of the last run
        findings = [f for f in findings if not _implausible([f], effects, robot)]
        # the parameters are changes on top of the base model: their total is what must be valid
        effects = merge_effects(ctx.base, {f.effect: f.parameters for f in findings}, check=False)
        if effects.in_domain():
            pred_ext = predict_effects(ctx, effects)
        loss = selector.scorer.loss(selector.scorer.sse(pred_ext))
        wrong_data = any(cause.startswith(WRONG_DATA) for cause in causes)
        if not wrong_data and best_loss is not None and not selector.better(loss, best_loss)[0]:
            # a plausible model does as well held out: the implausible fits stood in for an effect
            # found later, they say nothing about the data
            notes += [f"{p.effect} fitted implausibly on joints {p.joints} while other effects "
                      f"were missing ({'; '.join(p.problems)}); selection rerun without it there"
                      for p in problems]
            problems = []
    swap = find_swap(robot, data, pred_sim)
    if swap is not None:  # the data fit far better with two joints swapped: no effect explains that
        LOG.warning("%s", swap.describe())
        causes = [swap.describe()] + [c for c in causes if not c.startswith("joint order")]
        problems.insert(0, DataProblem("joint_order", list(swap.joints), {"swapped": swap.what},
                                       [f"the {swap.what} of joints {swap.joints[0]} and "
                                        f"{swap.joints[1]} fit {swap.ratio:.0f}x better swapped"]))
    notes = lookalike_notes(ctx.catalogue, findings) + selector.weak_notes() + notes
    if problems:
        for problem in problems:
            problem.likely_causes = causes
        for finding in findings:  # found beside an implausible fit: not confident
            finding.confidence = min(finding.confidence, 0.5)
        notes.append("the data look wrong (see data_problems): the remaining findings are "
                     "uncertain until the cause is fixed")
    return Diagnosis(robot=robot.name, data=data, split=split, base=ctx.base,
                     findings=findings, effects=effects, pred_simulation=pred_sim,
                     pred_extended=pred_ext, noise_var=noise_floor(data),
                     pred_nominal=predict_effects(ctx, {}) if ctx.base else None,
                     data_problems=[p.as_dict() for p in problems], notes=notes)


def _implausible(findings: list[Finding], effects: Effects,
                 robot: RobotModel) -> list[tuple[DataProblem, np.ndarray]]:
    """Findings whose (base + fitted) parameters are physically implausible, each with the joints
    (6,) to exclude: those implausible on their own (per-joint effects), else every joint."""
    out = []
    for finding in findings:
        name = finding.effect
        shared = not effects.component(name).per_joint
        joints = list(range(robot.dof)) if shared else finding.joints
        reasons = implausible(effects, name, joints, robot)
        if not reasons:
            continue
        mask = np.zeros(robot.dof, dtype=bool)
        if not shared:
            mask[[j for j in joints if implausible(effects, name, [j], robot)]] = True
        if not mask.any():
            mask[:] = True
        out.append((DataProblem(name, finding.joints, finding.parameters, reasons), mask))
    return out


def _by_importance(ctx: Context, split: Split, selector: Selector, order: list[Accepted],
                   full: Fit | None) -> list[Accepted]:
    """Accepted effects, most important first: by how much the held-out loss of the model of all
    findings grows when the effect is left out (and the rest refitted)."""
    if full is None or len(order) < 2:
        return order
    sc = selector.scorer
    accepted = {entry.effect: entry.joints for entry in order}
    loss = {}
    for name in accepted:
        rest = {k: v for k, v in accepted.items() if k != name}
        loss[name] = float(np.sum(sc.loss(sc.sse(fit_model(ctx, rest, split, init=full).pred))))
    return sorted(order, key=lambda entry: -loss[entry.effect])


def _findings(ctx: Context, split: Split, selector: Selector, order: list[Accepted],
              pred_sim: np.ndarray) -> tuple[list[Finding], Effects, np.ndarray]:
    """Findings of the accepted effects (held-out NMSE before / after each, parameters of the
    final fit), the extended model's effects and its currents."""
    test = split.test
    meas = ctx.data.current[test]
    findings: list[Finding] = []
    prefix: dict[str, np.ndarray] = {}
    prev_pred = pred_sim
    effects = ctx.base
    full = fit_model(ctx, {entry.effect: entry.joints for entry in order}, split,
                     search={entry.effect for entry in order}) if order else None
    order = _by_importance(ctx, split, selector, order, full)
    for entry in order:
        name, mask = entry.effect, entry.joints
        prefix[name] = mask
        fit = fit_model(ctx, prefix, split, init=full)
        deltas = delta_effects(ctx, fit)
        effects = merge_effects(ctx.base, deltas, check=False)
        if effects.in_domain():
            pred = predict_effects(ctx, effects)
        else:  # a change outside an effect's domain (a negative payload mass):
            pred = fit.pred  # the fit's own currents; plausibility reports the value
        before, after = nmse(meas, prev_pred[test]), nmse(meas, pred[test])
        findings.append(Finding(
            effect=name, joints=_reported_joints(name, mask, selector, full),
            parameters=deltas.get(name, {}), nmse_before=before, nmse_after=after,
            gain=float(1.0 - np.sum(after) / max(float(np.sum(before)), 1e-300)),
            t_stat=entry.t_stat, confidence=entry.confidence,
            alternatives=entry.alternatives))
        prev_pred = pred
    # parameters of earlier findings as refitted with every finding
    if full is not None:
        final = delta_effects(ctx, full)
        for finding in findings:
            finding.parameters = final.get(finding.effect, finding.parameters)
        effects = merge_effects(ctx.base, {f.effect: f.parameters for f in findings}, check=False)
    return findings, effects, prev_pred


def _reported_joints(name: str, mask: np.ndarray, selector: Selector, full: Fit | None
                     ) -> list[int]:
    """Per-joint effects: their joints; shared effects: the joints where the effect's own term in
    the final model is significant held out (switched off without refit)."""
    if selector.ctx.per_joint(name) or full is None:
        return np.flatnonzero(mask).tolist()
    sc = selector.scorer
    off = sc.sse(predict_fit(selector.ctx, full, drop=(name,)))
    return np.flatnonzero(selector.significant_joints(off, sc.sse(full.pred))).tolist()
