"""Randomized diagnosis benchmark on data of an independent generator (test/diagnose/indgen.py).

    OMP_NUM_THREADS=1 python bench/bench_diagnose_random.py --cases 120 --out out/random.json

Cases: seeds ``--seed0 .. --seed0 + cases - 1``; each a UR5 or UR10e, Fourier or point-to-point
motion at 100 / 125 / 500 Hz, white or coloured 0.02 A noise, 1e-4 rad position quantisation,
0-3 hidden effects at random sizes on random joints (see test/diagnose/randomsuite.py); ``--robot
ur5e`` runs the same cases on one type (an e-Series arm). Prints the
score table (right / spurious / missed / parameter error by effect and by combination size).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))  # the test-only generator: test/diagnose/indgen.py

from delan_ros.diagnose import diagnose  # noqa: E402
from delan_ros.diagnose.plausibility import implausible  # noqa: E402
from delan_ros.robot import load_robot  # noqa: E402
from delan_ros.sim.catalogue import CATALOGUE  # noqa: E402
from delan_ros.sim.effects import Effects  # noqa: E402
from diagnose import randomsuite  # noqa: E402


def run_case(seed: int, size: int | None, robot: str | None = None) -> dict:
    case = randomsuite.make_case(seed, size, robot)
    rec = randomsuite.record(case)
    start = time.process_time()
    result = diagnose(load_robot(case.robot), rec.data)
    cpu = time.process_time() - start
    row = randomsuite.score(case, rec, result)
    row["cpu_s"] = cpu
    row["samples"] = len(rec.data)
    row["confidence"] = {f.effect: f.confidence for f in result.findings}
    row["truth"] = {k: {p: (v.tolist() if hasattr(v, "tolist") else v) for p, v in prm.items()}
                    for k, prm in case.params.items()}
    row["reported"] = {f.effect: {"joints": f.joints, "parameters": {
        p: (v.tolist() if hasattr(v, "tolist") else v) for p, v in f.parameters.items()}}
        for f in result.findings}
    return row


def table(rows: list[dict]) -> str:
    groups: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        size = len(row["case"].split("+")) if row["case"] != "clean" else 0
        groups[{0: "clean", 1: "single", 2: "pairs", 3: "triples"}[size]].append(row)
        if size == 1:
            groups["  " + row["case"]].append(row)
    lines = ["| cases | n | right | spurious | missed | wrong joints | median param error | max |",
             "|---|---|---|---|---|---|---|---|"]
    order = ["clean", "single"] + sorted(k for k in groups if k.startswith("  ")) + ["pairs", "triples"]
    for key in order:
        rs = groups.get(key, [])
        if not rs:
            continue
        errs = [e for r in rs for e in r["param_error"].values()]
        med = f"{sorted(errs)[len(errs) // 2]:.3f}" if errs else "-"
        mx = f"{max(errs):.3f}" if errs else "-"
        lines.append(f"| {key.strip()} | {len(rs)} | {sum(r['right'] for r in rs)} | "
                     f"{sum(bool(r['spurious']) for r in rs)} | {sum(bool(r['missed']) for r in rs)} | "
                     f"{sum(bool(r['joints_wrong']) for r in rs)} | {med} | {mx} |")
    lines += ["", f"findings outside their plausible range: {implausible_count(rows)}; "
              f"data problems raised: {sum(r['data_problems'] for r in rows)}",
              "", calibration(rows), "", speed(rows)]
    return "\n".join(lines)


def implausible_count(rows: list[dict]) -> int:
    """Reported findings whose parameters violate their component's plausible range."""
    count = 0
    for row in rows:
        robot = load_robot(row["robot"])
        for name, found in row["reported"].items():
            params = Effects.from_dict({name: found["parameters"]})
            joints = found["joints"] if CATALOGUE.component(name).per_joint else list(range(6))
            count += bool(implausible(params, name, joints, robot))
    return count


def calibration(rows: list[dict]) -> str:
    """How often a finding of a given confidence is right (its effect hidden, its joints and
    parameters right)."""
    bins = [(0.0, 0.5), (0.5, 0.9), (0.9, 0.99), (0.99, 1.01)]
    counts = {b: [0, 0] for b in bins}
    for row in rows:
        for effect, conf in row["confidence"].items():
            ok = (effect in row["case"].split("+") and effect not in row["joints_wrong"]
                  and row["param_error"].get(effect, 1.0) <= randomsuite.TOL)
            for b in bins:
                if b[0] <= conf < b[1]:
                    counts[b][0] += 1
                    counts[b][1] += ok
    lines = ["| confidence | findings | right |", "|---|---|---|"]
    for (lo, hi), (n, ok) in counts.items():
        lines.append(f"| {lo:.2f}-{min(hi, 1.0):.2f} | {n} | {ok}" + (f" ({ok / n:.0%})" if n else "")
                     + " |")
    return "\n".join(lines)


def speed(rows: list[dict]) -> str:
    """CPU seconds of the diagnosis (one core) per samples, 100 / 125 Hz cases (2 x 60 s)."""
    lines = ["| rate | cases | samples | median CPU s | max CPU s |", "|---|---|---|---|---|"]
    for rate in sorted({r["rate"] for r in rows}):
        rs = [r for r in rows if r["rate"] == rate]
        cpu = sorted(r["cpu_s"] for r in rs)
        lines.append(f"| {rate:g} Hz | {len(rs)} | {rs[0]['samples']} | {cpu[len(cpu) // 2]:.1f} | "
                     f"{cpu[-1]:.1f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--cases", type=int, default=120)
    parser.add_argument("--seed0", type=int, default=20000)
    parser.add_argument("--size", type=int, default=None, help="hidden effects per case (default random)")
    parser.add_argument("--robot", default=None, help="one UR type for every case (default: UR5 or UR10e)")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--table", type=Path, default=None, help="only print the table of a saved run")
    args = parser.parse_args()
    if args.table:
        print(table(json.loads(args.table.read_text())))
        return
    rows = []
    for seed in range(args.seed0, args.seed0 + args.cases):
        row = run_case(seed, args.size, args.robot)
        rows.append(row)
        print(f"{seed} {row['robot']:5s} {row['family']:7s} {row['rate']:5.0f} Hz "
              f"{'col' if row['coloured'] else 'wht'} {row['case']:50s} "
              f"{'RIGHT' if row['right'] else 'wrong'} found={row['found']} "
              f"jw={row['joints_wrong']} err={ {k: round(v, 3) for k, v in row['param_error'].items()} } "
              f"rem={row['removed']:.2f} cpu={row['cpu_s']:.1f}s", flush=True)
        if args.out:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(rows, indent=1, default=float))
    print(table(rows))


if __name__ == "__main__":
    main()
