"""Cost of the robot-type plausibility check (delan_ros.robot.plausibility) on a 60 s, 500 Hz bag.

Run:  OMP_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python bench/bench_plausibility.py

Reports the check's time in a fresh process (first call: builds the nine nominal models) and warm
(later calls), beside the time to read the same bag in the same process (the baseline it must stay
small against; target < 0.5 s per 60 s bag); and warm on the bundled excitation bag, which has no
slow samples (the full-dynamics fit).
"""

from __future__ import annotations

import json
import platform
import tempfile
import time
from pathlib import Path

from delan_ros.data.bags import read_bag
from delan_ros.data.datasets import check_recording_robot
from delan_ros.robot.plausibility import ImplausibleRobotError
from delan_ros.sim.simulate import SimConfig, simulate


def _refusal(rec) -> str | None:
    """The check's refusal of ``rec`` stated as ur10e (None: it passes)."""
    try:
        check_recording_robot(rec, "ur10e")
    except ImplausibleRobotError as error:
        return str(error)
    return None


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        simulate(SimConfig(robot="ur5e", duration=60.0, rate_hz=500.0, preset="realistic"), tmp,
                 progress=False)
        bag = next(Path(tmp).glob("*.mcap"))
        start = time.perf_counter()
        rec = read_bag(bag, robot="ur5e")
        read_s = time.perf_counter() - start
        rec.bag_metadata = {}  # as a bag that does not record its robot
        start = time.perf_counter()
        warning = _refusal(rec)
        first_s = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(5):
            _refusal(rec)
        warm_s = (time.perf_counter() - start) / 5
    # an excitation run without slow samples: the full-dynamics fit (bundled bag, no metadata)
    moving = read_bag(Path(__file__).resolve().parents[1] / "bags" / "ur10e_test_same_slice.mcap")
    moving.bag_metadata = {}
    start = time.perf_counter()
    for _ in range(5):
        check_recording_robot(moving, "ur10e")
    moving_s = (time.perf_counter() - start) / 5
    print(json.dumps({"samples": len(rec), "read_bag_s": round(read_s, 3),
                      "moving_samples": len(moving), "moving_check_warm_s": round(moving_s, 3),
                      "check_first_s": round(first_s, 3), "check_warm_s": round(warm_s, 3),
                      "warning": warning, "machine": platform.processor() or platform.machine()},
                     indent=1))


if __name__ == "__main__":
    main()
