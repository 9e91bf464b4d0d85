"""What limits moving detection on the real benchmark: each push's own statistic against the
threshold, and the contact-free statistic of each held-out run against it.

For every observable push while moving (bench_contact_real.py's pushes, seeds, runs), the push
alone is passed through the contact test's filter and force projection: the deviation of the
pushed run minus that of the same run without pushes (while moving the rest baseline is 0, so
the difference is the observer's response to the push), whitened with the contact-free sigma,
low- and high-passed as the test does, projected on the tool0 force directions. A push whose own
statistic stays below the threshold can only be found where the model error happens to add to
it. The second table: per held-out run the largest contact-free statistic of each regime over
its threshold (the margin a lower threshold would eat). The pushes are also counted by the kind of
run: joint-wise (one joint moves, the others are held) or multi-joint.

    OMP_NUM_THREADS=1 PYTHONPATH=. python bench/bench_contact_limit.py [--seeds 0,1] [--force 20]
        [--runs joint_2,ptp] [--model FILE] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from bench_contact_real import OBSERVABLE_NM, REST_SPEED, AFTER_S, add_run_args, held_out_runs, seeded_pushes, selected
from delan_ros.data.importers import import_csv
from delan_ros.estimation.contact_test import ContactTest, spread_of
from delan_ros.estimation.contacts import add_push, push_profile
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore, load_estimator_params, make_model
from delan_ros.estimation.uncertainty import REGIMES

BANDS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, np.inf)  # push's own statistic / threshold


def run_kind(path: Path) -> str:
    """joint-wise (one joint moves, the others are held) or multi-joint (every joint moves)."""
    return "joint-wise" if path.parent.name == "jointwise_motion" else "multi-joint"


def recorded_run(model, config: EstimatorConfig, rec, current: np.ndarray):
    """The core over a run with a recording contact test: flags, deviation, sigma, statistic,
    regime per sample, and the test (for its filter and Jacobian)."""
    reset = getattr(model, "reset_state", None)
    if callable(reset):
        reset()
    core = EstimatorCore(model, config)
    test = ContactTest(core.contact.spread, config.false_alarms_per_hour, config.contact_statistic,
                       config.release_ratio, config.release_s, record=True)
    test.use_jacobian(core.wrench.jacobian)
    core.contact, core.detector = test, test.detector
    out = core.process_batch(rec.stamps, rec.q, rec.qd, current)
    rows = test.records
    dev, sigma = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
    stat, reg = np.array([r[4] for r in rows]), np.array([r[5] for r in rows])
    return out.collision, dev, sigma, stat, reg, test


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_args(parser)
    parser.add_argument("--force", type=float, default=20.0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    config = EstimatorConfig.from_params(load_estimator_params(args.params))
    model = make_model(args.model, "ur10e")
    if spread_of(model) is None:
        raise SystemExit("the model carries no calibrated residual spread (delan calibrate)")
    robot = getattr(model, "robot_model", None) or make_model("nominal").robot_model
    every = held_out_runs(args.shared / "data" / "ur10e_real")
    pushes_rows, margins = [], []
    for k, path in selected(every, args.runs):  # k: the run's number in the full list (its pushes' seed)
        rec, _ = import_csv(path, "ur10e")
        t = (rec.stamps - rec.stamps[0]) * 1e-9
        _, dev0, sigma0, stat0, reg0, test = recorded_run(model, config, rec, rec.current)
        levels = np.asarray(test.levels)
        margins.append((path.stem, [float(np.max(np.where(reg0 == i, stat0, 0.0)) / levels[i])
                                    for i in range(len(REGIMES))]))
        jv_t = test.jv_t(rec.q)
        dt = np.diff(t, prepend=t[0] - np.median(np.diff(t)))
        for seed in (int(s) for s in args.seeds.split(",")):
            pushes = seeded_pushes(t, seed, k, args.force)
            fb, _ = push_profile(t, pushes)
            current, _, tau = add_push(robot, rec.q, rec.current, fb)
            flags, dev, _, _, reg, _ = recorded_run(model, config, rec, current)
            fresh = ContactTest(test.spread, config.false_alarms_per_hour, config.contact_statistic)
            own = fresh._force(dev - dev0, sigma0, dt, jv_t, np.zeros(t.size, dtype=bool))
            for p in pushes:
                a, b = p["start"], p["start"] + p["duration"]
                inside, window = (t >= a) & (t <= b), (t >= a) & (t <= b + AFTER_S)
                if (np.max(np.abs(tau[inside])) < OBSERVABLE_NM
                        or np.max(np.abs(rec.qd[inside])) < REST_SPEED):
                    continue  # not observable, or at rest
                ratio = float(np.max(own[window] / levels[reg[window]]))
                pushes_rows.append((ratio, bool(flags[window].any()), run_kind(path)))
    kinds = [row[2] for row in pushes_rows]
    r = np.array([row[:2] for row in pushes_rows], dtype=float).reshape(-1, 2)
    print(f"{len(r)} observable moving pushes of {args.force:g} N, {int(r[:, 1].sum())} detected")
    print("| push's own statistic / threshold | pushes | detected |")
    print("|---|---|---|")
    bands = []
    for lo, hi in zip(BANDS[:-1], BANDS[1:]):
        m = (r[:, 0] >= lo) & (r[:, 0] < hi)
        bands.append({"from": lo, "to": hi, "pushes": int(m.sum()), "detected": int(r[m, 1].sum())})
        print(f"| {lo:g} - {hi:g} | {int(m.sum())} | {int(r[m, 1].sum())} |")
    print("\n| runs | pushes | own statistic >= threshold | detected |")
    print("|---|---|---|---|")
    by_kind = {}
    for kind in dict.fromkeys(kinds):
        m = np.array([k == kind for k in kinds])
        by_kind[kind] = {"pushes": int(m.sum()), "own_above": int((r[m, 0] >= 1).sum()),
                         "detected": int(r[m, 1].sum())}
        print(f"| {kind} | {m.sum()} | {by_kind[kind]['own_above']} | {by_kind[kind]['detected']} |")
    print("\n| run | largest contact-free statistic / threshold: " + " / ".join(REGIMES) + " |")
    print("|---|---|")
    for name, m in margins:
        print(f"| {name} | " + " / ".join(f"{x:.2f}" for x in m) + " |")
    if args.json:
        args.json.write_text(json.dumps({"force": args.force, "bands": bands, "by_runs": by_kind, "margins": {
            name: dict(zip(REGIMES, m)) for name, m in margins}}, indent=1, default=str))


if __name__ == "__main__":
    main()
