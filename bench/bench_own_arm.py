"""The own-arm chain at full size (docs/own-arm.md): excite -> RTDE fixture playing a simulated unit ->
delan rtde-record -> delan train -> delan replay on a held-out check run; prints every step's output.

Recording is real time (the fixture streams at 500 Hz), so the default sizes (a 300 s identification
run and a 60 s check run, training capped at 4 min) fit about 10 minutes of a shared 2-core VM:

    nice -n 10 env OMP_NUM_THREADS=1 .venv/bin/python bench/bench_own_arm.py --out out/own_arm \
        --report out/own_arm/report.json
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from delan_ros.own_arm import UNIT_EFFECTS, ChainConfig, run_chain


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="work folder")
    parser.add_argument("--report", type=Path, required=True, help="report JSON")
    parser.add_argument("--robot", default="ur10e")
    parser.add_argument("--train-s", type=float, default=300.0, help="identification run [s]")
    parser.add_argument("--check-s", type=float, default=60.0, help="held-out check run [s]")
    parser.add_argument("--model", default="delan-motor")
    parser.add_argument("--max-minutes", type=float, default=4.0, help="training cap [min]")
    parser.add_argument("--no-noise", action="store_true",
                        help="a unit without sensor noise (the R² measures the model error alone)")
    args = parser.parse_args()
    config = ChainConfig(robot=args.robot, train_s=args.train_s, check_s=args.check_s,
                         model=args.model, max_minutes=args.max_minutes,
                         noise=not args.no_noise)
    started = time.monotonic()
    result = run_chain(args.out, config, log=lambda text: print(text, flush=True))
    result.update({"config": vars(config), "unit_effects": UNIT_EFFECTS,
                   "wall_seconds": time.monotonic() - started,
                   "machine": f"{platform.processor() or platform.machine()}, "
                              f"{platform.platform()} (shared 2-core VM)"})
    args.report.parent.mkdir(parents=True, exist_ok=True)
    args.report.write_text(json.dumps(result, indent=1) + "\n")
    print(f"held-out R2 {result['r2_held_out']:.4f} (nominal {result['r2_nominal_held_out']:.4f}); "
          f"{result['wall_seconds']:.0f} s; wrote {args.report}")


if __name__ == "__main__":
    main()
