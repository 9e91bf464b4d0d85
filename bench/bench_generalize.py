"""Generalisation of the force models on an independent simulator (issue 15's model goals).

The data come from ``test/models/independent_generator.py`` (its own Pinocchio arm with link
inertias and a payload off nominal, its own friction laws, J^T F of 5-30 N contact wrenches at
tool0, current noise; no ``delan_ros.sim`` code). Each model is trained with its defaults (what
``delan train`` does) on one run and evaluated on another trajectory of the same arm at 1x and 10x
the contact force (and on its training run). Prints per-joint R², the mean R² and the NMSE against
the noise floor (the NMSE of the current noise alone); writes a JSON report.

    OMP_NUM_THREADS=1 PYTHONPATH=. python bench/bench_generalize.py --report /tmp/gen.json
    python bench/bench_generalize.py --bags /tmp/genbags   # the same runs as bags, for delan train

``--ptp`` (issue 19): the plant's Coulomb + Stribeck friction is the generator's stiff LuGre-like
bristle law (static friction that holds at standstill, ``--bristle``), the force models are trained
on one multi-sine run and scored on another multi-sine run and on rest-to-rest motion (moves
between random poses with dwells of 0.3-2 s, some joints holding while others move); besides R²
the report splits each joint's squared error into standstill (|qd| < 0.01 rad/s) and moving.

    OMP_NUM_THREADS=1 PYTHONPATH=. python bench/bench_generalize.py --ptp --report /tmp/gen_ptp.json
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test" / "models"))

from independent_generator import generate, make_plant  # noqa: E402

from delan_ros.data.datasets import dataset_from_recordings  # noqa: E402
from delan_ros.robot import load_robot  # noqa: E402
from delan_ros.training.config import TrainConfig  # noqa: E402
from delan_ros.training.evaluation import STANDSTILL, current_metrics, predict_dataset  # noqa: E402
from delan_ros.training.trainer import train_model  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=["delan", "delan-mkf", "delan-mjf"])
    parser.add_argument("--seconds", type=float, default=240.0, help="training run length [s]")
    parser.add_argument("--test-seconds", type=float, default=120.0)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--plant-seed", type=int, default=0)
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--epochs", type=int, default=None, help="cap (default: TrainConfig's)")
    parser.add_argument("--max-minutes", type=float, default=None, help="time cap (default: TrainConfig's)")
    parser.add_argument("--report", type=Path)
    parser.add_argument("--ptp", action="store_true", help="issue 19: static friction that holds; test on "
                        "another multi-sine run and on rest-to-rest motion (models: delan-mkf, delan-mjf)")
    parser.add_argument("--bristle", type=float, default=3e-4, help="--ptp: bristle length of the plant [rad]")
    parser.add_argument("--bags", type=Path, help="also write the runs as MCAP bags here (for delan train / "
                        "evaluate) and stop")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    robot = load_robot("ur10e")
    if args.ptp:
        if args.models == parser.get_default("models"):
            args.models = ["delan-mkf", "delan-mjf"]
        plant = make_plant("ur10e", args.plant_seed, bristle=args.bristle)
        runs = {"train": generate(plant, args.seconds, seed=1, rate=args.rate),
                "test": generate(plant, args.test_seconds, seed=2, rate=args.rate),
                "test_ptp": generate(plant, args.test_seconds, seed=3, rate=args.rate, trajectory="ptp")}
    else:
        plant = make_plant("ur10e", args.plant_seed)
        runs = {"train": generate(plant, args.seconds, seed=1, rate=args.rate),
                "test": generate(plant, args.test_seconds, seed=2, rate=args.rate),
                "test_10x": generate(plant, args.test_seconds, seed=2, rate=args.rate, force_scale=10.0)}
    if args.bags:
        from delan_ros.data.bagwriter import write_recording

        for key, run in runs.items():
            print(write_recording(args.bags / f"independent_{key}.mcap", run.recording, "mcap"))
        return
    data = {k: dataset_from_recordings([r.recording], robot="ur10e") for k, r in runs.items()}
    floor = {k: (r.noise_std ** 2 / r.recording.current.var(0)).tolist() for k, r in runs.items()}
    report = {"command": "python " + " ".join(sys.argv), "plant": plant.payload, "bristle": plant.bristle,
              "noise_floor_nmse": floor, "models": {}}
    print("noise floor NMSE (test):", " ".join(f"{v:.4f}" for v in floor["test"]))
    for name in args.models:
        config = TrainConfig(model=name, seed=args.seed, progress=False)
        if args.epochs:
            config.epochs = args.epochs
        if args.max_minutes:
            config.max_minutes = args.max_minutes
        t0 = time.perf_counter()
        result = train_model(data["train"], config, robot)
        entry = {"train_seconds": time.perf_counter() - t0, "epochs": result.metrics["epochs"]}
        for key, ds in data.items():
            predicted = predict_dataset(result.model, ds)
            res = current_metrics(ds.current, predicted, ds.qd)
            entry[key] = {**res.to_dict(), **error_split(ds.current, predicted, ds.qd)}
            print(f"{name:10s} {key:9s} mean R² {res.r2_mean:.4f}  R² "
                  + " ".join(f"{v:.4f}" for v in res.r2)
                  + "  NMSE/floor " + " ".join(f"{e / f:.1f}" for e, f in zip(res.nmse, floor[key])))
            if args.ptp:
                split = entry[key]
                print(f"{'':10s} {'':9s} NMSE at rest " + " ".join(f"{v:.4f}" for v in split["nmse_still"])
                      + "  moving " + " ".join(f"{v:.4f}" for v in split["nmse_moving"])
                      + f"  (rest: {100 * split['still_fraction']:.0f} % of the samples)")
        print(f"{name:10s} trained in {entry['train_seconds']:.0f} s, {entry['epochs']} epochs", flush=True)
        report["models"][name] = entry
    if args.report:
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(json.dumps(report, indent=1))


def error_split(measured, predicted, qd) -> dict:
    """Each joint's NMSE split into its standstill (|qd| < STANDSTILL) and moving parts (they add up)."""
    err = (measured - predicted) ** 2
    still = abs(qd) < STANDSTILL
    var = measured.var(0) * len(measured)
    return {"nmse_still": ((err * still).sum(0) / var).tolist(),
            "nmse_moving": ((err * ~still).sum(0) / var).tolist(),
            "still_fraction": float(still.mean())}


if __name__ == "__main__":
    main()
