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
from delan_ros.reproduce.claims import claims
from delan_ros.reproduce.learned import NOT_TRAINED, floor, reference_cell, reference_r2
from delan_ros.reproduce.experiments.control import PAPER as TABLE5_PAPER
from delan_ros.reproduce.report import RESULT_KEYS
from delan_ros.reproduce.run import EXPERIMENTS, grid_cells, reproduce, select
from delan_ros.reproduce.sizes import CI, FULL, HEADLINE, QUICK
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


HEADLINE_MODELS = {"ffnn", "delan", "delan-kf", "delan-jf", "delan-mkf", "delan-mjf"}


def test_headline_preset_is_the_claim_cells_at_the_paper_sizes() -> None:
    from delan_ros.cli import build_parser
    from delan_ros.reproduce.cache import ResultCache
    from delan_ros.reproduce.data import shared_root
    from delan_ros.reproduce.experiments.forces import SCENARIOS

    assert build_parser().parse_args(["reproduce", "--headline", "--out", "x"]).sizes == "headline"
    keys = select(None, HEADLINE)
    assert keys == ["table2", "fig7", "fig8", "table4"] and select(None, QUICK) == list(RESULT_KEYS)
    unique = {ResultCache("/nonexistent").key(c): c for c in grid_cells(keys, HEADLINE)}
    cells = list(unique.values())
    sim = [c for c in cells if c["train_data"]["source"] == "sim"]
    real = [c for c in cells if c["train_data"]["source"] == "real"]
    ur5 = {(c["train_data"]["scenario"], c["model"], c["variant"]) for c in sim if c["train_data"]["robot"] == "ur5"}
    ten = {(c["model"], c["variant"]) for c in sim if c["train_data"]["scenario"] == "transport"}
    ideal = {(c["model"], c["variant"]) for c in sim if c["train_data"]["robot"] == "ur10e"
             and c["train_data"]["scenario"] == "none"}
    both = lambda models: {(m, "paper" if m == "ffnn" else v) for m in models for v in ("ours", "paper")}  # noqa: E731
    assert ur5 == {(sc, m, v) for sc in SCENARIOS for m, v in both(HEADLINE_MODELS)}  # Fig 7 (and Fig 8's 1x)
    assert ten == both(("ffnn", "lnn", "smm-c", "delan-ffnn", "delan-mjf", "delan-mkf"))  # Table 4
    assert ideal == both(("ffnn", "delan-motor"))
    real_expected = both(("ffnn", "delan-motor")) if shared_root() is not None else set()
    assert {(c["model"], c["variant"]) for c in real} == real_expected
    assert len(cells) == 7 * 11 + 11 + 3 + len(real_expected)  # 94 with ../shared
    for c in cells:  # the paper's data sizes and training budget
        assert c["kind"] == "train_eval" and c["hidden"] == 64, c
        assert {k: c["train"][k] for k in ("epochs", "batch_size", "patience")} == {"epochs": 150, "batch_size": 256,
                                                                                    "patience": 15}
        d = c["train_data"]
        if d["source"] == "sim":
            assert (d["trajectories"], d["duration"]) == (FULL.trajectories, FULL.duration) == (200, 8.0)
            assert d["rate_hz"] == (500.0 if d["robot"] == "ur10e" and d["scenario"] == "none" else 50.0)
            assert all(t["trajectories"] == 40 for t in c["tests"].values())
        else:
            assert (d["max_files"], d["resample_hz"]) == (None, None)  # every file of the split, native rate
    base = [c for c in sim if c["train_data"].get("scenario") == "random_disturbance"]
    assert base and all(set(c["tests"]) == {"test", "x20"} for c in base)  # Fig 8 at 1x and 20x


def test_quick_preset_trades_grid_points_for_distinct_moves() -> None:
    """Issue 22.2: every --quick training set has >= 200 distinct moves (the paper-style models trained from
    scratch learn from the number of moves, not from more samples of a few: docs/reproduce.md), every real
    train file, a CPU-time cap, all nine experiments on fewer grid points; the longest cells start first."""
    from delan_ros.reproduce.grid import _cost

    assert select(None, QUICK) == list(RESULT_KEYS)
    unique = {ResultCache("/nonexistent").key(c): c for c in grid_cells(list(RESULT_KEYS), QUICK)}
    train = [c for c in unique.values() if c["kind"] in ("train_eval", "tracking") and c["model"] != "truth"]
    assert len(unique) == 57 and len(train) == 36  # docs/reproduce.md, "Sizes"
    for c in train:
        d = c["train_data"]
        assert c["train"]["cap_clock"] == "cpu" and c["train"]["epochs"] == QUICK.epochs == 30, c
        if d["source"] == "sim":
            # 10-12k samples per set; the transport task (noise, the FK net from scratch) 4x the moves
            budget = 48_000 if d.get("scenario") == "transport" else 24_000
            assert d["trajectories"] >= 200 and d["trajectories"] * d["duration"] * d["rate_hz"] <= budget, d
            assert all(t["trajectories"] >= 20 for t in c.get("tests", {}).values()), c
        else:
            assert (d["max_files"], d["resample_hz"]) == (None, 50.0)  # every file of the split
    models = {(c["model"], c["variant"]) for c in train}
    assert {m for m, _ in models} == {"ffnn", "delan", "delan-kf", "delan-motor", "delan-mjf", "delan-mkf"}
    assert all((m, v) in models for m, _ in models if m != "ffnn" for v in ("ours", "paper"))
    order = sorted(unique.values(), key=lambda c: -_cost(c))  # the longest (most samples x epochs) first
    assert order[0]["train_data"]["scenario"] == "transport" and order[0]["model"] != "ffnn"
    assert {c["kind"] for c in order[-20:]} == {"inference"}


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
    assert set(doc) == set(ONLY.split(",")) | {"meta", "claims"}
    cache = ResultCache(out / "cache")
    for key in ONLY.split(","):
        rows = doc[key]["rows"]
        assert rows and all(isinstance(r["ours"], float) or r.get("trained") == NOT_TRAINED for r in rows), key
        for r in rows:  # a model is "not trained" exactly when its reference cell is below the floor
            ref = reference_cell(key, r, CI)
            if ref is not None:
                r2 = reference_r2(cache.get(ref))
                assert (r["trained"] == NOT_TRAINED) == (r2 < floor(r["model"])), (key, r)
                assert (r["ours"] is None) == (r["trained"] == NOT_TRAINED), (key, r)
    assert {r["model"] for r in doc["fig8"]["rows"]} == set(CI.models["fig8"])
    inference = {(r["model"], r["variant"]): r for r in doc["inference"]["rows"]}
    assert inference[("delan-mkf", "ours")]["paper"] == 1.20693 and inference[("delan-mkf", "ours")]["ours"] > 0
    for name in ("fig5_lambda.png", "fig8_generalisation.png"):
        assert (out / name).stat().st_size > 10_000, name
    md = (out / "results.md").read_text()
    assert "## fig8" in md and "| factor | model | variant |" in md and "> 0.8" in md
    # the claims table: the two Fig 8 claims, each variant judged from the rows above
    fig8 = [c for c in doc["claims"] if c["experiment"] == "fig8"]
    assert len(fig8) == 2 and {c["experiment"] for c in doc["claims"]} == {"fig8"}
    assert doc["claims"] == claims({k: doc[k] for k in ONLY.split(",")})
    kf20 = {r["variant"]: r["ours"] for r in doc["fig8"]["rows"] if r["model"] == "delan-kf" and r["factor"] == 20}
    for c in fig8[:1]:
        for variant, name in (("ours", "ours"), ("paper", "paper_style")):
            expect = None if kf20[variant] is None else kf20[variant] > 0.8
            assert c[name]["holds"] is expect, (c, kf20)
    assert "## Claims of the paper at the ci sizes" in md and "| fig8 | Fig 8: DeLaN-KF > 0.8" in md
    # trained beats untrained: every model trained from scratch (the paper variant) ends far above its
    # initialisation, and most models of ours above the nominal-prior start (the motor models at these
    # tiny sizes may not: see docs/reproduce.md)
    gains = {}
    for path in (out / "cache").glob("*.json"):
        entry = json.loads(path.read_text())
        if entry["cell"]["kind"] == "train_eval":
            res = entry["result"]
            gains[(entry["cell"]["model"], entry["cell"]["variant"], path.stem)] = \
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
    report = reproduce(tmp_path / "report", sizes=replace(CI, lambdas=(*CI.lambdas, 100.0)), only="fig5",
                       progress=False, cache_dir=out / "cache", compute=False)  # --report-only: nothing trained
    assert report["grid"]["missing"] == 2 and report["grid"]["computed"] == 0
    assert [r["ours"] for r in report["results"]["fig5"]["rows"] if r["lambda"] == 100.0] == [None, None]
    assert "2 MISSING" in (tmp_path / "report" / "results.md").read_text()
    wider = reproduce(out, sizes=replace(CI, lambdas=(*CI.lambdas, 100.0)), only="fig5", progress=False)
    assert wider["grid"]["computed"] == 2 and wider["grid"]["cached"] == len(CI.lambdas) * 2 + 2  # + 2 references


def test_claims_hold_break_or_are_not_measured() -> None:
    def fig8(kf: float | None, delan: float | None) -> dict:
        rows = [{"factor": f, "model": m, "variant": v, "ours": x} for f in (1.0, 20.0) for v in ("ours", "paper")
                for m, x in (("delan-kf", kf), ("delan", delan))]
        return {"fig8": {"rows": rows}}

    def verdicts(summaries: dict) -> dict:
        return {c["claim"]: c["ours"]["holds"] for c in claims(summaries)}

    assert verdicts(fig8(0.9, 0.2)) == {"Fig 8: DeLaN-KF > 0.8 at 20x force (trained at 1x)": True,
                                        "Fig 8: DeLaN < 0.5 at 20x force, below DeLaN-KF": True}
    assert set(verdicts(fig8(0.7, 0.6)).values()) == {False}
    assert set(verdicts(fig8(None, None)).values()) == {None}  # not trained: not measured, never "no"
    order = ("delan-mkf", "delan-mjf", "delan-ffnn", "ffnn", "smm-c", "lnn")
    t4 = lambda vals: {"table4": {"rows": [{"model": m, "variant": "ours", "ours": x}  # noqa: E731
                                           for m, x in zip(order, vals)]}}
    assert verdicts(t4([0.98, 0.97, 0.9, 0.8, 0.7, 0.6])) == {next(iter(verdicts(t4([0.9] * 6)))): True}
    bad = claims(t4([0.98, 0.99, 0.9, 0.8, 0.7, 0.6]))[0]["ours"]
    assert bad["holds"] is False and "delan-mkf 0.980 vs delan-mjf 0.990" in bad["why"]
    assert claims(t4([0.98, None, 0.9, None, None, None]))[0]["ours"]["holds"] is True  # the measured two in order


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
