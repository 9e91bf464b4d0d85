"""R² and CPU cost of one `delan reproduce --quick` reference cell at changed sizes (issue 22.2's search).

    PYTHONPATH=$PWD DELAN_SHARED=../shared OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python \\
        bench/bench_reproduce_quick_cell.py vib delan-kf paper trajectories=40 duration=6 ur5_hz=50

GROUP: ``vib`` (Fig 7 vibration, the UR5 reference), ``rd`` (Fig 7 random disturbance), ``t4`` (Table 4),
``ideal`` / ``real`` (Table 2); then ``Sizes`` fields of QUICK to change (``None`` for None). Prints one JSON
line: R² (mean over joints) on each test set, epochs, the best epoch, why training stopped, CPU seconds
(``time.process_time``, with the data) and every tenth epoch's validation current loss and training loss.
docs/reproduce.md ("Why the paper-style models did not learn") tabulates them.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace

import torch

from delan_ros.reproduce import cells, data
from delan_ros.reproduce.experiments import forces, table2, transport
from delan_ros.reproduce.sizes import QUICK


def _value(key: str, text: str):
    default = getattr(QUICK, key)
    if text == "None":
        return None
    return float(text) if default is None else type(default)(text)


def main(argv: list[str]) -> None:
    group, model, variant = argv[:3]
    changes = {k: _value(k, v) for k, v in (a.split("=", 1) for a in argv[3:])}
    sizes = replace(QUICK, **changes)
    torch.set_num_threads(1)
    if group in ("vib", "rd"):
        cell = forces.force_cell(model, variant, 0, "vibration" if group == "vib" else forces.BASE, 1.0, sizes)
    elif group == "t4":
        cell = transport.cell(model, variant, 0, sizes)
    else:
        cell = table2._cell(group, model, variant, 0, sizes)
    c0 = time.process_time()
    _, _, _, res = cells._train(cell)
    r2 = {k: round(cells._metrics(res.model, data.load(s))["r2_mean"], 3) for k, s in cell["tests"].items()}
    h, stop = res.history, res.metrics["stop"]
    step = max(1, len(h) // 10)
    print(json.dumps({"group": group, "model": model, "variant": variant, **changes,
                      "train_samples": res.data_summary["train_samples"], "r2": r2, "epochs": len(h),
                      "best_epoch": stop["best_epoch"], "stop": stop["reason"],
                      "cpu_s": round(time.process_time() - c0, 1),
                      "val_current": [round(r["val_current"], 4) for r in h][::step],
                      "train_loss": [round(r["train_loss"], 4) for r in h][::step]}), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
