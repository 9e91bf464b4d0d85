"""delan reproduce: the grid on a real local Ray (2 CPUs), the result cache, the report; no Ray in the core."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from delan_ros.models.zoo import Normalisation, ZooModel
from delan_ros.reproduce.cache import ResultCache
from delan_ros.reproduce.experiments.control import PAPER as TABLE5_PAPER
from delan_ros.reproduce.report import RESULT_KEYS
from delan_ros.reproduce.run import EXPERIMENTS, reproduce, select
from delan_ros.reproduce.sizes import CI
from delan_ros.robot import load_robot
from delan_ros.training.variants import variant_config

REPO = Path(__file__).resolve().parents[2]
ONLY = "fig5,fig8,inference"


def test_estimator_nodes_and_core_do_not_import_ray() -> None:
    code = ("import sys\n"
            "import delan_ros.nodes.estimator, delan_ros.nodes.recorder, delan_ros.estimation.core\n"
            "import delan_ros.cli, delan_ros.models.trained, delan_ros.training.trainer\n"
            "import delan_ros.reproduce.run, delan_ros.reproduce.cells\n"
            "bad = sorted(m for m in sys.modules if m == 'ray' or m.startswith('ray.'))\n"
            "assert not bad, bad\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=REPO, timeout=120)


def test_paper_variant_turns_our_additions_off() -> None:
    ours, paper = variant_config("delan-mkf", "ours"), variant_config("delan-mkf", "paper", epochs=3)
    assert (ours.model_config.prior, ours.model_config.kin_prior, ours.friction_init) == ("residual", "residual", True)
    mc = paper.model_config
    assert (mc.prior, mc.kin_prior, mc.presliding, mc.rotor_acceleration, mc.blackbox_skip) == \
        ("none", "none", False, False, "none")
    assert not paper.friction_init and paper.epochs == 3
    p = load_robot("ur5").params
    net = lambda cfg: ZooModel("delan-mkf", cfg.model_config, gear_ratio=p.gear_ratio,  # noqa: E731
                               drive_gain=p.drive_gain, max_torque=p.max_torque, norm=Normalisation())
    assert net(ours).uses_nominal and not net(paper).uses_nominal
    with pytest.raises(ValueError, match="variant"):
        variant_config("delan", "tuned")


def test_cache_keys_resume_and_code_version(tmp_path: Path) -> None:
    cell = {"kind": "train_eval", "model": "delan", "train": {"seed": 0, "epochs": 3}}
    cache = ResultCache(tmp_path, version="v1")
    assert cache.get(cell) is None
    cache.put(cell, {"r2": 0.5})
    assert cache.get(cell) == {"r2": 0.5}
    assert cache.key(dict(reversed(list(cell.items())))) == cache.key(cell)  # canonical JSON
    assert cache.key({**cell, "train": {"seed": 1, "epochs": 3}}) != cache.key(cell)
    assert ResultCache(tmp_path, version="v2").get(cell) is None  # a code change recomputes
    (tmp_path / f"{cache.key(cell)}.json").write_text('{"cell": {', encoding="utf-8")  # interrupted write
    assert cache.get(cell) is None


def test_every_experiment_has_cells_and_paper_beside_ours() -> None:
    assert tuple(EXPERIMENTS) == RESULT_KEYS and select(None) == list(RESULT_KEYS)
    with pytest.raises(ValueError, match="fig99"):
        select("fig7,fig99")
    for key, exp in EXPERIMENTS.items():
        assert exp.cells(CI), key
        summary = exp.summarise(lambda cell: None, CI)  # nothing computed: every "ours" is missing
        assert summary["rows"] and all("paper" in r and "ours" in r for r in summary["rows"]), key
        assert all(r["ours"] is None for r in summary["rows"]), key
    t2 = {(r["env"], r["model"]): r["paper"] for r in EXPERIMENTS["table2"].summarise(lambda c: None, CI)["rows"]}
    assert t2[("ideal", "delan-motor")] == 0.9972 and t2[("ideal", "ffnn")] == 0.879
    t4 = {r["model"]: r["paper"] for r in EXPERIMENTS["table4"].summarise(lambda c: None, CI)["rows"]}
    assert t4["delan-mkf"] == 0.9815 and t4["delan-mjf"] == 0.9752 and t4["ffnn"] == 0.9002
    assert TABLE5_PAPER["delan"][5] == 1.576 and TABLE5_PAPER["delan-kf"][5] == 0.664


def test_cli_refuses_an_unknown_experiment_before_starting_ray(tmp_path: Path, capsys) -> None:
    from delan_ros.cli import main

    assert main(["reproduce", "--quick", "--only", "fig7,fig99", "--out", str(tmp_path / "r")]) == 1
    assert "unknown experiment(s) fig99" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


@pytest.fixture(scope="module")
def local_ray():
    import ray

    from delan_ros.reproduce.grid import start_ray

    assert start_ray(workers=2)
    yield ray
    ray.shutdown()


def test_reproduce_on_ray_cache_report_and_training(tmp_path: Path, local_ray) -> None:
    out = tmp_path / "rep"
    done = reproduce(out, sizes=CI, only=ONLY, progress=False)
    grid = done["grid"]
    print("grid:", grid)
    assert grid["failed"] == 0 and grid["cached"] == 0 and grid["computed"] == grid["cells"] > 30
    doc = json.loads((out / "results.json").read_text())
    assert set(doc) == set(ONLY.split(",")) | {"meta"}
    for key in ONLY.split(","):
        rows = doc[key]["rows"]
        assert rows and all(isinstance(r["ours"], float) for r in rows), key  # every cell delivered
    inference = {(r["model"], r["variant"]): r for r in doc["inference"]["rows"]}
    assert inference[("delan-mkf", "ours")]["paper"] == 1.20693 and inference[("delan-mkf", "ours")]["ours"] > 0
    for name in ("fig5_lambda.png", "fig8_generalisation.png"):
        assert (out / name).stat().st_size > 10_000, name
    md = (out / "results.md").read_text()
    assert "## fig8" in md and "| factor | model | variant |" in md and "> 0.8" in md
    # trained beats untrained: every model trained from scratch (the paper variant) ends far above its
    # initialisation, and most models of ours above the nominal-prior start (the motor models at these
    # tiny sizes may not: see docs/reproduce.md)
    gains = {}
    for path in (out / "cache").glob("*.json"):
        entry = json.loads(path.read_text())
        if entry["cell"]["kind"] == "train_eval":
            res = entry["result"]
            gains[(entry["cell"]["model"], entry["cell"]["variant"], json.dumps(entry["cell"]["train"]))] = \
                res["tests"]["test"]["r2_mean"] - res["untrained"]["r2_mean"]
    paper = [g for (m, v, _), g in gains.items() if v == "paper"]
    ours = [g for (m, v, _), g in gains.items() if v == "ours"]
    print("R2 gain of training, paper variant:", sorted(round(g, 3) for g in paper))
    print("R2 gain of training, ours:", sorted(round(g, 3) for g in ours))
    assert len(paper) >= 10 and min(paper) > 0.3
    assert sum(g > 0 for g in ours) > 0.6 * len(ours)
    # a rerun reads everything from the cache; a wider lambda grid computes only its new cells
    again = reproduce(out, sizes=CI, only=ONLY, progress=False)
    assert again["grid"]["computed"] == 0 and again["grid"]["cached"] == grid["cells"]
    wider = reproduce(out, sizes=replace(CI, lambdas=(*CI.lambdas, 100.0)), only="fig5", progress=False)
    assert wider["grid"]["computed"] == 2 and wider["grid"]["cached"] == len(CI.lambdas) * 2


def test_an_empty_sweep_panel_says_why():
    """Issue 20.9: fig5_lambda.png's left panel was empty without a word (every R2 of the paper's
    variant outside [0, 1], omitted as in the paper)."""
    from delan_ros.reproduce.plots import lines_figure

    rows = [{"model": "delan-kf", "variant": "paper", "lambda": lam, "ours": -3.0 - lam}
            for lam in (0.1, 1.0, 10.0)]
    rows += [{"model": "delan-kf", "variant": "ours", "lambda": lam, "ours": 0.97}
             for lam in (0.1, 1.0, 10.0)]
    fig = lines_figure({"rows": rows, "title": "Fig 5"}, "lambda", "λ", logx=True)
    paper, ours = fig.axes[:2]
    assert not paper.get_lines() and len(ours.get_lines()) == 1
    note = " ".join(t.get_text() for t in paper.texts)
    assert "all 3 R² values (from -13 to -3.1)" in note and "outside [0, 1]" in note
    assert not ours.texts
    only_ours = lines_figure({"rows": rows[3:], "title": "Fig 5"}, "lambda", "λ")
    assert "not run here" in " ".join(t.get_text() for t in only_ours.axes[0].texts)
