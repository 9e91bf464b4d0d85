"""Sensorless tool wrench in simulation: delan-mkf trained on simulated runs WITH the F/T topic,
replayed (``delan replay`` core) on other trajectories WITHOUT it; force RMSE per axis against the
wrench that acted (tool0), while the arm moves. Also the nominal model in both wrench modes.

    OMP_NUM_THREADS=1 PYTHONPATH=. nice -n 10 python bench/bench_wrench.py --out /tmp/bench_wrench \
        [--model /tmp/bench_wrench/delan-mkf.pt]   # reuse a model trained by an earlier run

``wrench`` rows use the default moment test (``wrench_moment_test``); ``wrench-6d`` rows turn it
off.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from delan_ros.data.bags import read_bag
from delan_ros.data.datasets import load_dataset
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore, load_estimator_params, make_model
from delan_ros.robot import load_robot
from delan_ros.sim.simulate import SimConfig, simulate
from delan_ros.models.modelfile import save_model
from delan_ros.training.config import TrainConfig
from delan_ros.training.trainer import train_model

MOVING = 0.05  # [rad/s]: a sample counts as "while the arm moves" when max |qd| exceeds it


def wrench_rmse(model, bag: Path, cfg: EstimatorConfig) -> dict:
    """Replay ``bag`` without its wrench; RMSE of the sensorless wrench against the bag's F/T."""
    rec = read_bag(bag, robot="ur10e", extras=False, kinematics=False)
    core = EstimatorCore(model, replace(cfg, use_wrench=False))
    out = core.process_batch(rec.stamps, rec.q, rec.qd, rec.current, None)
    moving = np.abs(rec.qd).max(1) > MOVING
    moving[:250] = False  # observer start-up (0.5 s)
    err = out.wrench[moving] - rec.wrench[moving]
    return {"bag": bag.name, "samples": int(moving.sum()),
            "force_rmse": np.sqrt(np.mean(err[:, :3] ** 2, 0)).round(3).tolist(),
            "moment_rmse": np.sqrt(np.mean(err[:, 3:] ** 2, 0)).round(3).tolist(),
            "force_peak": np.abs(rec.wrench[moving, :3]).max(0).round(1).tolist(),
            "mean_std": out.wrench_std[moving].mean(0).round(2).tolist(),
            "jacobian": core.wrench.source_name, "sigma": core.wrench_sigma_source}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--train-runs", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--magnitude", type=float, default=2.0, help="x 10 N peak (Table 3)")
    parser.add_argument("--max-minutes", type=float, default=6.0)
    parser.add_argument("--model", type=Path, help="reuse this delan-mkf file (no training)")
    args = parser.parse_args()
    out = args.out
    robot = load_robot("ur10e")
    sim = dict(robot="ur10e", duration=args.seconds, scenario="random_disturbance",
               magnitude=args.magnitude, trajectory="fourier")
    train_bags = simulate(SimConfig(trajectories=args.train_runs, seed=1, **sim), out / "train")
    test_bags = simulate(SimConfig(trajectories=2, seed=2, **sim), out / "test")
    report = {"command": "OMP_NUM_THREADS=1 python " + " ".join(sys.argv), "runs": {}}
    model_path = args.model
    if model_path is None:
        t0 = time.perf_counter()
        result = train_model(load_dataset(train_bags, "ur10e"),
                             TrainConfig(model="delan-mkf", progress=False,
                                         max_minutes=args.max_minutes), robot)
        p = robot.params
        model_path = save_model(out / "delan-mkf.pt", result.model, gear_ratio=p.gear_ratio,
                                max_torque=p.max_torque, drive_gain=p.drive_gain)
        report.update(train_seconds=time.perf_counter() - t0,
                      validation_r2_mean=result.metrics["validation"]["r2_mean"])
    base = EstimatorConfig.from_params(load_estimator_params())
    for name, path, mode in (("delan-mkf", model_path, "wrench"),
                             ("delan-mkf", model_path, "wrench-6d"),
                             ("delan-mkf", model_path, "force"), ("nominal", None, "wrench"),
                             ("nominal", None, "force")):
        model = make_model(path, "ur10e")
        cfg = replace(base, wrench_mode=mode.removesuffix("-6d"))
        if mode == "wrench-6d":
            cfg = replace(cfg, wrench_moment_test=0.0)
        rows = [wrench_rmse(model, bag, cfg) for bag in test_bags]
        report["runs"][f"{name} {mode}"] = rows
        for row in rows:
            print(f"{name:9s} {mode:9s} {row['bag']}: force RMSE [N] {row['force_rmse']} "
                  f"(peak {row['force_peak']}, std {row['mean_std'][:3]}, J {row['jacobian']})",
                  flush=True)
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
