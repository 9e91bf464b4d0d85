"""Contact sensing on the real UR10e: seeded pushes added to held-out contact-free real runs.

Runs (../shared/data/ur10e_real, none in the standard split's train): validation_data p1-p10
(static poses) and the ptp run, the six jointwise_motion runs, the two test_same runs. Pushes: a
raised cosine of 0.3-0.8 s, a random direction (uniform on the sphere, base frame), |F| = 10 / 20 /
40 N at tool0, one every 3-5 s, added to the measured currents as -J(q)^T F / gain (the current a
push takes off the motors: the estimator's external torque is +J^T F). The estimator core runs as
the node does (bundled model, params/estimator.yaml; ``--model`` for a calibrated file).

Scores, per force level and rest / moving (max |qd| during the push below / above 0.01 rad/s):
* detected: share of the *observable* pushes (some joint loaded >= 5 N m at the peak) with a rising
  flag inside [start, end + 0.3 s]; delay = first flag - start;
* split: observable pushes that make more than one event (the core's events starting in the
  window; one push should be one event);
* false events per hour: rising flags outside every push window, over the runs' duration;
* wrench RMSE per tool0 force axis during the pushes (force shape > 0) where J_v^T is well
  conditioned (smallest singular value >= 0.1 m), and |F| p99 where nothing pushes (outside every
  window, same conditioning), and over the ill-conditioned samples;
* the real hand pushes (collision/): events per run.

    OMP_NUM_THREADS=1 PYTHONPATH=. python bench/bench_contact_real.py [--model FILE] [--seeds 0,1]
        [--json out.json] [--plot docs/img/contact_real_detection.png] [--runs p1,ptp]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from delan_ros.data.datasets import standard_split
from delan_ros.data.importers import import_csv
from delan_ros.estimation.contacts import add_push, push_profile, push_schedule
from delan_ros.estimation.core import (
    EstimatorConfig,
    EstimatorCore,
    load_estimator_params,
    make_model,
)
from delan_ros.resources import params_path, resource_dir

FORCES = (10.0, 20.0, 40.0)
REST_SPEED = 0.01  # [rad/s]
OBSERVABLE_NM = 5.0
WELL_CONDITIONED = 0.1  # smallest singular value of J_v^T [m]
AFTER_S = 0.3


def held_out_runs(root: Path) -> list[Path]:
    """The held-out contact-free real runs of the issue (none used for training)."""
    val = sorted((root / "validation_data").glob("*.csv"))
    return val + sorted((root / "jointwise_motion").glob("*.csv")) + standard_split("test_same", root)


def add_run_args(parser: argparse.ArgumentParser) -> None:
    """The options this benchmark and bench_contact_limit.py share: data, model, params, seeds, runs."""
    parser.add_argument("--shared", type=Path, default=Path("../shared"))
    parser.add_argument("--model", default=str(resource_dir("trained_models") / "ur10e_delan_motor.pt"))
    parser.add_argument("--params", default=str(params_path("estimator")))
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--runs", default="", help="comma-separated name parts (default: all)")


def selected(runs: list[Path], names: str) -> list[tuple[int, Path]]:
    """(number in ``runs``, run) of the runs whose name contains one of the comma-separated parts
    of ``names`` ("": all); the number seeds the run's pushes, so a selection keeps them."""
    return [(k, p) for k, p in enumerate(runs)
            if not names or any(part in p.stem for part in names.split(","))]


def seeded_pushes(t: np.ndarray, seed: int, k: int, force: float) -> list[dict]:
    """The pushes of ``force`` [N] on run number ``k`` for ``seed`` (push_schedule, seeded)."""
    return push_schedule(t, np.random.default_rng([seed, k, int(force)]), force)


def conditioning(robot, q: np.ndarray) -> np.ndarray:
    """Smallest singular value of J_v^T (tool0 linear rows) per sample [m]."""
    from delan_ros.estimation.wrench import tool_jacobian

    jac, _ = tool_jacobian(None, robot)
    J = jac(q)
    return np.linalg.svd(J[:, :3, :], compute_uv=False)[:, -1]


def fresh_core(model, config: EstimatorConfig) -> EstimatorCore:
    """A core for a new run; a model with state (presliding) starts fresh too (a new core does
    not reset it: the order of the runs would change the results)."""
    reset = getattr(model, "reset_state", None)
    if callable(reset):
        reset()
    return EstimatorCore(model, config)


def p99(x: np.ndarray) -> float | None:
    """99th percentile, None for no samples (a selection of runs without well-conditioned ones)."""
    return float(np.percentile(x, 99)) if x.size else None


def rmse_xyz(err: list[np.ndarray]) -> list[float | None]:
    """RMSE per axis of the stacked errors, None per axis for no samples."""
    e = np.concatenate(err)
    return np.sqrt(np.mean(e ** 2, axis=0)).tolist() if e.size else [None] * 3


def rises(flags: np.ndarray) -> np.ndarray:
    return np.flatnonzero(flags & ~np.concatenate([[False], flags[:-1]]))


def score_run(t, flags, pushes, tau, qd, onsets=None) -> tuple[list[dict], int]:
    """Per push: observable, moving, detected, delay, events (onsets [s] of the core's events
    inside its window: one push should be one event); and the false rising edges."""
    rows = []
    up = rises(flags)
    claimed = np.zeros(up.size, dtype=bool)
    for p in pushes:
        a, b = p["start"], p["start"] + p["duration"]
        inside = (t >= a) & (t <= b)
        peak = float(np.max(np.abs(tau[inside]))) if inside.any() else 0.0
        window = (t >= a) & (t <= b + AFTER_S)
        hit = np.flatnonzero(flags & window)
        claimed |= (t[up] >= a) & (t[up] <= b + AFTER_S)
        rows.append({"observable": peak >= OBSERVABLE_NM, "peak_nm": peak,
                     "moving": bool(np.max(np.abs(qd[inside])) >= REST_SPEED) if inside.any() else False,
                     "detected": bool(hit.size), "delay_s": float(t[hit[0]] - a) if hit.size else None,
                     "events": None if onsets is None
                     else int(np.sum((onsets >= a) & (onsets <= b + AFTER_S)))})
    return rows, int(np.sum(~claimed))


def run(model_file: str, runs: list[tuple[int, Path]], seeds: list[int], config: EstimatorConfig,
        forces=FORCES) -> dict:
    model = make_model(model_file, "ur10e")
    robot = getattr(model, "robot_model", None) or make_model("nominal").robot_model
    data = []
    for k, path in runs:
        rec, _ = import_csv(path, "ur10e")
        data.append((k, path.stem, rec, conditioning(robot, rec.q)))
    results: dict = {"model": model_file, "runs": [n for _, n, _, _ in data], "levels": {}}
    seconds = sum(float((r.stamps[-1] - r.stamps[0]) * 1e-9) for _, _, r, _ in data)
    # contact-free: false events and |F| where nothing pushes
    free_events, free_f = 0, []
    for _, name, rec, smin in data:
        core = fresh_core(model, config)
        out = core.process_batch(rec.stamps, rec.q, rec.qd, rec.current)
        free_events += len(out.events)
        good = smin >= WELL_CONDITIONED
        free_f.append((np.linalg.norm(out.wrench[:, :3], axis=1), good))
    fn = np.concatenate([f for f, _ in free_f])
    gd = np.concatenate([g for _, g in free_f])
    results["contact_free"] = {
        "seconds": seconds, "events": free_events, "events_per_hour": free_events / seconds * 3600,
        "force_p99_well_conditioned": p99(fn[gd]),
        "force_max_well_conditioned": float(fn[gd].max()) if gd.any() else None,
        "force_p99_ill_conditioned": p99(fn[~gd]),
        "force_max_ill_conditioned": float(fn[~gd].max()) if (~gd).any() else None,
        "well_conditioned_share": float(gd.mean())}
    for force in forces:
        rows, false, err, err_on, quiet = [], 0, [], [], []
        for seed in seeds:
            for k, name, rec, smin in data:
                t = (rec.stamps - rec.stamps[0]) * 1e-9
                pushes = seeded_pushes(t, seed, k, force)
                fb, shape = push_profile(t, pushes)
                current, wrench, tau = add_push(robot, rec.q, rec.current, fb)
                core = fresh_core(model, config)
                out = core.process_batch(rec.stamps, rec.q, rec.qd, current)
                onsets = np.array([(e.start_ns - rec.stamps[0]) * 1e-9 for e in out.events])
                r, f = score_run(t, out.collision, pushes, tau, rec.qd, onsets)
                rows += r
                false += f
                good = smin >= WELL_CONDITIONED
                pushing = shape > 0
                err.append(out.wrench[pushing & good, :3] - wrench[pushing & good, :3])
                on = pushing & good & out.collision  # while the push is flagged
                err_on.append(out.wrench[on, :3] - wrench[on, :3])
                window = np.zeros(t.size, dtype=bool)
                for p in pushes:
                    window |= (t >= p["start"] - 0.05) & (t <= p["start"] + p["duration"] + AFTER_S)
                quiet.append(np.linalg.norm(out.wrench[~window & good, :3], axis=1))
        level = {"false_events": false,
                 "false_per_hour": false / (seconds * len(seeds)) * 3600,
                 "wrench_rmse_xyz": rmse_xyz(err), "wrench_rmse_flagged_xyz": rmse_xyz(err_on),
                 "wrench_flagged_samples": int(sum(len(e) for e in err_on)),
                 "force_p99_no_push": p99(np.concatenate(quiet))}
        for part, sel in (("rest", lambda r: not r["moving"]), ("moving", lambda r: r["moving"]),
                          ("all", lambda r: True)):
            obs = [r for r in rows if r["observable"] and sel(r)]
            hit = [r["delay_s"] for r in obs if r["detected"]]
            level[part] = {"pushes": sum(1 for r in rows if sel(r)), "observable": len(obs),
                           "detected": len(hit),
                           "split": sum(1 for r in obs if (r["events"] or 0) > 1),
                           "share": len(hit) / len(obs) if obs else None,
                           "delay_ms_p50": float(np.median(hit) * 1e3) if hit else None}
        results["levels"][str(int(force))] = level
    return results


def hand_pushes(model_file: str, root: Path, config: EstimatorConfig) -> list[dict]:
    model = make_model(model_file, "ur10e")
    out = []
    for path in standard_split("contact", root):
        rec, _ = import_csv(path, "ur10e")
        res = fresh_core(model, config).process_batch(rec.stamps, rec.q, rec.qd, rec.current)
        t0 = rec.stamps[0]
        out.append({"run": path.stem, "events": [
            (round((e.start_ns - t0) * 1e-9, 2), round((e.end_ns - e.start_ns) * 1e-9, 2),
             e.peak_joint, round(e.peak_residual, 1)) for e in res.events]})
    return out


def plot(results: dict, path: Path, baseline: dict | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    forces = sorted(int(k) for k in results["levels"])
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for res, tag, alpha in ((results, "", 1.0), (baseline, " (baseline)", 0.45)):
        if res is None:
            continue
        for part, style, color in (("rest", "o-", "C0"), ("moving", "s--", "C1")):
            share = [res["levels"][str(f)][part]["share"] for f in forces]
            ax.plot(forces, [100 * (s or 0) for s in share], style, color=color, alpha=alpha,
                    label=part + tag)
    ax.set_xlabel("push force at tool0 [N]")
    ax.set_ylabel("observable pushes detected [%]")
    ax.set_ylim(0, 105)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Real UR10e, held-out runs + added pushes")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_args(parser)
    parser.add_argument("--forces", default="10,20,40", help="push forces [N]")
    parser.add_argument("--set", default="", help="config overrides, e.g. contact_statistic=chi2")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--plot", type=Path)
    parser.add_argument("--baseline", type=Path, help="a --json of another run, drawn faded")
    args = parser.parse_args()
    root = args.shared / "data" / "ur10e_real"
    config = EstimatorConfig.from_params(load_estimator_params(args.params))
    for item in filter(None, args.set.split(",")):
        key, value = item.split("=")
        kind = type(getattr(config, key))
        config = replace(config, **{key: value.lower() in ("1", "true") if kind is bool
                                    else kind(value)})
    runs = selected(held_out_runs(root), args.runs)
    start = time.time()
    res = run(args.model, runs, [int(s) for s in args.seeds.split(",")], config,
              tuple(float(f) for f in args.forces.split(",")))
    res["hand_pushes"] = hand_pushes(args.model, root, config)
    res["seconds_wall"] = time.time() - start
    cf = res["contact_free"]

    def num(x: float | None, fmt: str = ".1f") -> str:
        return "-" if x is None else format(x, fmt)

    print(f"{len(runs)} runs, {cf['seconds']:.0f} s; contact-free: {cf['events']} events "
          f"({cf['events_per_hour']:.1f}/h), |F| p99 {num(cf['force_p99_well_conditioned'])} N "
          f"(well conditioned, {100 * cf['well_conditioned_share']:.0f} % of samples), "
          f"ill-conditioned p99 {num(cf['force_p99_ill_conditioned'])} "
          f"max {num(cf['force_max_ill_conditioned'])}")
    print("| force | rest: detected / observable (delay p50) | moving | false events (per h) | "
          "wrench RMSE x / y / z [N] | \\|F\\| p99 no push [N] |")
    for f, lv in res["levels"].items():
        def cell(p: str, lv: dict = lv) -> str:
            return (f"{lv[p]['detected']} / {lv[p]['observable']} "
                    f"({lv[p]['delay_ms_p50'] or float('nan'):.0f} ms, {lv[p]['split']} split)")
        print(f"| {f} N | {cell('rest')} | {cell('moving')} | {lv['false_events']} "
              f"({lv['false_per_hour']:.1f}) | "
              + " / ".join(num(x, ".2f") for x in lv["wrench_rmse_xyz"]) + " (flagged: "
              + " / ".join(num(x, ".2f") for x in lv["wrench_rmse_flagged_xyz"]) + ")"
              + f" | {num(lv['force_p99_no_push'])} |")
    for h in res["hand_pushes"]:
        print(f"{h['run']}: {len(h['events'])} events {h['events']}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=1, default=float))
    if args.plot:
        plot(res, args.plot, json.loads(args.baseline.read_text()) if args.baseline else None)
    print(f"wall {res['seconds_wall']:.0f} s")


if __name__ == "__main__":
    main()
