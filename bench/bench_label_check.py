"""Joint-label check of the measured currents (estimation/labels.py) on the bundled UR10e bag:
which permutations of /motor_currents it flags, with the nominal and the bundled model.

    .venv/bin/python bench/bench_label_check.py
"""

from __future__ import annotations

from pathlib import Path

from delan_ros.data.bags import read_bag
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore, make_model

REPO = Path(__file__).resolve().parents[1]
PERMS = {"names right": None, "reversed": [5, 4, 3, 2, 1, 0], "pan <-> lift": [1, 0, 2, 3, 4, 5],
         "wrist 1 <-> 2": [0, 1, 2, 4, 3, 5], "wrist 2 <-> 3": [0, 1, 2, 3, 5, 4],
         "pan <-> wrist 1": [3, 1, 2, 0, 4, 5]}


def main() -> None:
    rec = read_bag(REPO / "bags" / "ur10e_test_same_slice.mcap", robot="ur10e")
    print(f"{'currents':<16} {'nominal':>8} {'bundled model':>14}")
    for name, perm in PERMS.items():
        row = []
        for model in ("nominal", REPO / "trained_models" / "ur10e_delan_motor.pt"):
            core = EstimatorCore(make_model(model, "ur10e"), EstimatorConfig(), warn=lambda _: None)
            current = rec.current if perm is None else rec.current[:, perm]
            core.process_batch(rec.stamps, rec.q, rec.qd, current)
            row.append("flagged" if core.labels.warning else "-")
        print(f"{name:<16} {row[0]:>8} {row[1]:>14}")


if __name__ == "__main__":
    main()
