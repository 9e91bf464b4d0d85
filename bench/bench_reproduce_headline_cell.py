"""CPU cost of one `delan reproduce --headline` cell, in parts: its data, a few epochs, the prior fit, the test.

    PYTHONPATH=$PWD OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python bench/bench_reproduce_headline_cell.py --epochs 2

Prints one JSON line per model (CPU seconds by time.process_time, wall seconds from the trainer);
docs/reproduce.md multiplies them into the headline run's estimate.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import torch

from delan_ros.reproduce import cells, data
from delan_ros.reproduce.experiments import forces
from delan_ros.reproduce.sizes import HEADLINE
from delan_ros.training.evaluation import evaluate_dataset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--models", default="delan-mkf:paper,delan-mkf:ours")
    args = parser.parse_args()
    torch.set_num_threads(1)
    sizes = replace(HEADLINE, epochs=args.epochs, patience=args.epochs + 1, max_minutes=60.0)
    for item in args.models.split(","):
        model, variant = item.split(":")
        cell = forces.force_cell(model, variant, 0, "push_pull", 1.0, sizes)
        c0 = time.process_time()
        data.load(cell["train_data"])
        test = data.load(cell["tests"]["test"])
        c1 = time.process_time()
        _, _, _, res = cells._train(cell)
        c2 = time.process_time()
        evaluate_dataset(res.model, test)
        c3 = time.process_time()
        print(json.dumps({"model": model, "variant": variant, "samples": res.data_summary["train_samples"],
                          "data_cpu": round(c1 - c0, 1), "train_cpu": round(c2 - c1, 1),
                          "epochs": res.metrics["epochs"], "eval_cpu": round(c3 - c2, 1)}), flush=True)


if __name__ == "__main__":
    main()
