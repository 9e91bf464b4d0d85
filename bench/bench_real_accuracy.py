"""Accuracy of every Table-1 model on the real UR10e data (shared/data/ur10e_real, standard split).

Trains each model with its defaults (exactly what ``delan train`` does) on the ``train`` split and
evaluates it on ``test_same``, ``test_ptp`` and the static poses p1-p10 of validation_data (all
held out); the nominal rigid-body model is the reference row.
Writes a JSON report and a markdown table (docs/models.md quotes them).

    OMP_NUM_THREADS=1 python bench/bench_real_accuracy.py --shared ../shared --out /tmp/zoo \
        --report /tmp/zoo/accuracy.json
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

from delan_ros.data.datasets import load_dataset, standard_split
from delan_ros.models.inference import NominalModel
from delan_ros.models.registry import MODELS
from delan_ros.models.zoo import ModelConfig
from delan_ros.robot import load_robot
from delan_ros.models.modelfile import save_model
from delan_ros.training.config import TrainConfig
from delan_ros.training.evaluation import evaluate_dataset, markdown_table
from delan_ros.training.trainer import train_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[2] / "shared")
    parser.add_argument("--models", nargs="+", default=list(MODELS))
    parser.add_argument("--out", type=Path, required=True, help="folder for the model files")
    parser.add_argument("--report", type=Path, required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--without", nargs="*", default=[], metavar="FLAG",
                        help="ModelConfig flags set to False (e.g. friction_memory: the model without the term)")
    parser.add_argument("--config", nargs="*", default=[], metavar="KEY=NUMBER",
                        help="numeric ModelConfig values (e.g. potential_scale=0: no network gravity)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    robot = load_robot("ur10e")
    root = args.shared / "data" / "ur10e_real"
    train = load_dataset(standard_split("train", root), "ur10e")
    tests = {name: load_dataset(standard_split(name, root), "ur10e") for name in ("test_same", "test_ptp")}
    static = [root / "validation_data" / f"ur-20_01_17-p{k}.csv" for k in range(1, 11)]
    tests["static_p1_p10"] = load_dataset(static, "ur10e")  # held out: ten poses at rest (current RMSE)
    report: dict = {"models": {}}
    if args.report.exists():  # add to an earlier run (models trained one at a time)
        report = json.loads(args.report.read_text())
    report.setdefault("commands", []).append("OMP_NUM_THREADS=1 python " + " ".join(sys.argv))
    report["train_samples"] = len(train)
    rows: dict[str, dict] = {}
    nominal = NominalModel(robot)
    report["models"]["nominal"] = {k: evaluate_dataset(nominal, ds).to_dict() for k, ds in tests.items()}
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.models:
        t0 = time.perf_counter()
        values = {k: float(v) for k, v in (item.split("=", 1) for item in args.config)}
        model_config = ModelConfig(**{flag: False for flag in args.without}, **values)
        result = train_model(train, TrainConfig(model=name, seed=args.seed, progress=False,
                                                model_config=model_config), robot)
        seconds = time.perf_counter() - t0
        p = robot.params
        save_model(args.out / f"{name}.pt", result.model, gear_ratio=p.gear_ratio,
                   max_torque=p.max_torque, drive_gain=p.drive_gain)
        entry = {k: evaluate_dataset(result.model, ds).to_dict() for k, ds in tests.items()}
        entry.update(train_seconds=seconds, epochs=result.metrics["epochs"],
                     samples_per_second=result.metrics["samples_per_second"],
                     validation_r2_mean=result.metrics["validation"]["r2_mean"])
        report["models"][name] = entry
        rmse = " ".join(f"{v:.3f}" for v in entry["static_p1_p10"]["rmse"])
        print(f"{name}: test_same {entry['test_same']['r2_mean']:.4f}  test_ptp "
              f"{entry['test_ptp']['r2_mean']:.4f}  static p1-p10 RMSE [A] {rmse}  ({seconds:.0f} s, "
              f"{entry['epochs']} epochs)", flush=True)
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(json.dumps(report, indent=2))
    from delan_ros.training.evaluation import EvalResult

    for split in tests:
        rows = {}
        for name, entry in report["models"].items():
            d = entry[split]
            rows[name] = EvalResult(nmse=d["nmse"], rmse=d["rmse"], r2=d["r2"], samples=d["samples"])
        print(f"\n### {split}\n\n{markdown_table(rows)}")


if __name__ == "__main__":
    main()
