"""Peak memory of ``delan replay`` on a 1-minute and a 10-minute 500 Hz bag: the replay streams the
bag, so the peak must not grow with its length (issue 23: ratio <= 1.2).

Each replay runs as its own process (the CLI, as a user runs it); its peak resident set size is
``ru_maxrss`` of that child (os.wait4). The bags are simulated with ``delan simulate`` (fourier
trajectory, ideal preset) and kept in --work between runs.

    OMP_NUM_THREADS=1 PYTHONPATH=. python bench/bench_replay_memory.py [--minutes 1 10] \
        [--model trained_models/ur10e_delan_motor.pt] [--work /tmp/replay_memory]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from delan_ros.resources import resource_dir

CLI = [sys.executable, "-m", "delan_ros.cli"]


def simulated_bag(work: Path, minutes: float, rate_hz: float, robot: str) -> Path:
    """A ``delan simulate`` bag of ``minutes`` at ``rate_hz`` (made once, then reused)."""
    out = work / f"sim_{minutes:g}min_{rate_hz:g}hz"
    bags = sorted(out.glob("*.mcap"))
    if not bags:
        subprocess.run(CLI + ["simulate", "--robot", robot, "--duration", str(60.0 * minutes),
                              "--rate", str(rate_hz), "--trajectory", "fourier", "--out", str(out),
                              "--no-progress"], check=True, stdout=subprocess.DEVNULL)
        bags = sorted(out.glob("*.mcap"))
    return bags[0]


def peak_rss_mb(command: list[str]) -> tuple[float, float]:
    """(peak RSS [MB], wall [s]) of ``command`` run as a child process."""
    start = time.perf_counter()
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    err = child.stderr.read().decode() if child.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {err.strip()}")
    return usage.ru_maxrss / 1024.0, wall  # ru_maxrss is in KiB on Linux


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, nargs="+", default=[1.0, 10.0])
    parser.add_argument("--rate", type=float, default=500.0, help="bag rate [Hz] (default 500)")
    parser.add_argument("--model", default=str(resource_dir("trained_models") / "ur10e_delan_motor.pt"))
    parser.add_argument("--robot", default="ur10e")
    parser.add_argument("--work", type=Path, default=Path("/tmp/replay_memory"))
    parser.add_argument("--json", type=Path, help="also write the results as JSON")
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    rows = []
    for minutes in args.minutes:
        bag = simulated_bag(args.work, minutes, args.rate, args.robot)
        out = args.work / f"replay_{minutes:g}min.mcap"
        peak, wall = peak_rss_mb(CLI + ["replay", str(bag), "--model", args.model, "--out", str(out),
                                        "--report", str(out.with_suffix(".json"))])
        report = json.loads(out.with_suffix(".json").read_text())
        rows.append({"minutes": minutes, "samples": report["samples"], "peak_rss_mb": peak,
                     "wall_s": wall, "r2_mean": report["r2_mean"]})
        out.unlink()
    base = rows[0]["peak_rss_mb"]
    print(f"delan replay peak memory ({platform.node()}, {os.cpu_count()} CPUs, "
          f"{platform.python_version()}), model {Path(args.model).name}:")
    for row in rows:
        row["ratio"] = row["peak_rss_mb"] / base
        print(f"  {row['minutes']:5g} min {row['samples']:8d} samples: peak RSS "
              f"{row['peak_rss_mb']:7.1f} MB ({row['ratio']:.3f} x the {rows[0]['minutes']:g}-min "
              f"bag), {row['wall_s']:.1f} s, R2 {row['r2_mean']:.4f}")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
