"""CI-sized run of bench/bench_contact_real.py: two held-out static poses of the real UR10e, one
seed of 20 N pushes, through the script itself (its JSON). Skipped without ../shared."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_contact_benchmark_on_two_static_poses(ur10e_real, tmp_path) -> None:
    out = tmp_path / "bench.json"
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    subprocess.run([sys.executable, str(REPO / "bench" / "bench_contact_real.py"),
                    "--shared", str(ur10e_real.parents[1]), "--runs", "p2,p5", "--seeds", "0",
                    "--forces", "20", "--json", str(out), "--plot", str(tmp_path / "c.png")],
                   check=True, env=env, capture_output=True, timeout=600)
    res = json.loads(out.read_text())
    assert res["runs"] == ["ur-20_01_17-p2", "ur-20_01_17-p5"]
    assert res["contact_free"]["events"] == 0
    level = res["levels"]["20"]
    assert level["false_events"] == 0
    rest = level["rest"]
    assert rest["observable"] >= 3 and rest["detected"] >= 0.75 * rest["observable"], rest
    assert rest["split"] == 0  # one push, one event
    assert level["moving"]["pushes"] == 0  # static poses
    assert len(res["hand_pushes"]) == 2 and (tmp_path / "c.png").stat().st_size > 0


def test_contact_limit_benchmark_on_a_moving_run(ur10e_real, tmp_path) -> None:
    """bench/bench_contact_limit.py on one moving test_same run, one seed: every observable moving
    push falls in one band of its own statistic over the threshold, the detected ones among them,
    and the run's contact-free maxima stay below their thresholds (no false event)."""
    out = tmp_path / "limit.json"
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    subprocess.run([sys.executable, str(REPO / "bench" / "bench_contact_limit.py"),
                    "--shared", str(ur10e_real.parents[1]), "--runs", "15harm", "--seeds", "0",
                    "--json", str(out)], check=True, env=env, capture_output=True, timeout=600)
    res = json.loads(out.read_text())
    bands = res["bands"]
    assert sum(b["pushes"] for b in bands) >= 8
    assert all(0 <= b["detected"] <= b["pushes"] for b in bands)
    assert bands[-1]["detected"] == bands[-1]["pushes"]  # 1.5 x the threshold by itself: found
    (name, margin), = res["margins"].items()
    assert name == "ur-20_02_19_15harm50sec" and 0 < margin["moving"] < 1.0


def test_a_run_selection_keeps_each_runs_number() -> None:
    """``--runs`` keeps a run's number in the full list (its pushes' seed) in both benchmarks, so a
    selected run gets the pushes it gets in the full benchmark."""
    sys.path.insert(0, str(REPO / "bench"))
    from bench_contact_real import selected

    runs = [Path(f"/d/ur-{name}.csv") for name in ("p1", "p2", "ptp", "p5", "joint_2")]
    assert selected(runs, "") == list(enumerate(runs))
    assert selected(runs, "p5,joint") == [(3, runs[3]), (4, runs[4])]
    assert selected(runs, "nothing") == []


def test_a_selection_without_well_conditioned_samples_is_scored() -> None:
    """The joint-wise runs of joints 1 and 2 stay singular throughout: a selection of them has no
    well-conditioned sample, whose percentiles and RMSE are None (before: an IndexError)."""
    import numpy as np

    sys.path.insert(0, str(REPO / "bench"))
    from bench_contact_real import p99, rmse_xyz

    assert p99(np.zeros(0)) is None and rmse_xyz([np.zeros((0, 3))]) == [None] * 3
    assert p99(np.arange(101.0)) == 99.0
    assert rmse_xyz([np.full((2, 3), 3.0), np.full((2, 3), -1.0)]) == [np.sqrt(5.0)] * 3
