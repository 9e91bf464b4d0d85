"""Issue 19's diagnosis checks on rest-to-rest motion of the independent generator (test/diagnose/indgen.py).

    OMP_NUM_THREADS=1 python bench/bench_diagnose_rest_to_rest.py --cases 10 --out out/r2r.json

Per seed three cases on the same kind of motion (ptp family: quintic moves with dwells of 0.3-2 s,
some joints holding while others move; UR5 / UR10e, 100 / 125 / 500 Hz, white / coloured noise):
Coulomb friction with memory (Dahl, indgen's own backward-Euler integration, random joints, c at
6-30 noise std, x0 0.002-0.03 rad drawn per joint), plain Coulomb friction, and a clean run
(``--kinds`` runs some of them; the cases stay the same). Counts: memory found on exactly its
joints with c within 25 % (and x0 per joint within 25 %); plain Coulomb reported as memory; a
time_delay reported on the Coulomb or clean runs; anything reported on a clean run.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

from delan_ros.diagnose import diagnose  # noqa: E402
from delan_ros.robot import load_robot  # noqa: E402
from diagnose import indgen  # noqa: E402

RATES = (100.0, 125.0, 500.0)
KINDS = ("friction_memory", "coulomb_friction", "clean")


def run(seed: int, kinds: tuple[str, ...] = KINDS) -> list[dict]:
    rng = np.random.default_rng([seed, 1919])
    robot = str(rng.choice(["ur5", "ur10e"]))
    rate = float(rng.choice(RATES))
    coloured = bool(rng.random() < 0.3)
    duration = 30.0 if rate == 500.0 else 60.0
    kw = dict(rate=rate, duration=duration, family="ptp", noise=0.02, coloured=coloured)
    probe = indgen.record(robot, {}, seed, **kw)
    rows = []
    for kind in KINDS:
        effects, joints = {}, None
        if kind != "clean":
            params, joints = indgen.random_effect(kind, rng, robot, probe, 0.02)
            effects = {kind: params}
        if kind not in kinds:  # drawn all the same: the other kinds' cases stay as they are
            continue
        rec = indgen.record(robot, effects, seed, **kw)
        start = time.process_time()
        result = diagnose(load_robot(robot), rec.data)
        cpu = time.process_time() - start
        found = {f.effect: f for f in result.findings}
        row = {"seed": seed, "kind": kind, "robot": robot, "rate": rate, "coloured": coloured,
               "found": sorted(found), "cpu_s": round(cpu, 2),
               "delay": "time_delay" in found, "memory": "friction_memory" in found}
        if kind == "friction_memory":
            f = found.get(kind)
            c_true = np.asarray(effects[kind]["c"])
            row["joints_right"] = bool(f is not None and f.joints == joints)
            row["c_error"] = (float(np.max(np.abs(f.parameters["c"][joints] - c_true[joints])
                                           / c_true[joints])) if f is not None else None)
            x0_true = np.asarray(effects[kind]["x0"])[joints]  # one per memory joint
            row["x0_true"] = x0_true.tolist()
            row["x0_found"] = (np.asarray(f.parameters["x0"])[joints].tolist()
                               if f is not None else None)
            row["x0_error"] = (float(np.max(np.abs(np.asarray(row["x0_found"]) - x0_true) / x0_true))
                               if f is not None else None)
            row["right"] = bool(row["joints_right"] and row["c_error"] <= 0.25
                                and set(found) == {kind})
        elif kind == "coulomb_friction":
            f = found.get(kind)
            row["right"] = bool(set(found) == {kind} and f.joints == joints)
        else:
            row["right"] = not found
        print(f"{seed} {robot:5s} {rate:5.0f} Hz {'col' if coloured else 'wht'} {kind:16s} "
              f"{'RIGHT' if row['right'] else 'WRONG'} found={row['found']} "
              f"{'c_err=%.3f' % row['c_error'] if row.get('c_error') is not None else ''} "
              f"cpu={cpu:.1f}s", flush=True)
        rows.append(row)
    return rows


def summary(rows: list[dict]) -> str:
    mem = [r for r in rows if r["kind"] == "friction_memory"]
    cou = [r for r in rows if r["kind"] == "coulomb_friction"]
    cle = [r for r in rows if r["kind"] == "clean"]
    errs = sorted(r["c_error"] for r in mem if r.get("c_error") is not None)
    x0_errs = sorted(r["x0_error"] for r in mem if r.get("x0_error") is not None)
    lines = [
        "| check | cases | result |", "|---|---|---|",
        f"| memory found on exactly its joints, c within 25 %, nothing else | {len(mem)} | "
        f"{sum(r['right'] for r in mem)} (c error median "
        f"{errs[len(errs) // 2] if errs else float('nan'):.3f}, max {max(errs) if errs else float('nan'):.3f}) |",
        f"| x0 within 25 % on each memory joint (x0 per joint) | {len(mem)} | "
        f"{sum(e <= 0.25 for e in x0_errs)} (x0 error median "
        f"{x0_errs[len(x0_errs) // 2] if x0_errs else float('nan'):.3f}, max "
        f"{max(x0_errs) if x0_errs else float('nan'):.3f}) |",
        f"| plain Coulomb reported as memory | {len(cou)} | {sum(r['memory'] for r in cou)} |",
        f"| plain Coulomb right (exactly Coulomb on its joints) | {len(cou)} | {sum(r['right'] for r in cou)} |",
        f"| time_delay on plain-Coulomb or clean runs | {len(cou) + len(cle)} | "
        f"{sum(r['delay'] for r in cou + cle)} |",
        f"| clean runs with no finding | {len(cle)} | {sum(r['right'] for r in cle)} |",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10)
    parser.add_argument("--seed0", type=int, default=19000)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))
    args = parser.parse_args()
    rows = [row for seed in range(args.seed0, args.seed0 + args.cases)
            for row in run(seed, tuple(args.kinds))]
    print(summary(rows))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
