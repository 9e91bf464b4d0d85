"""Sensorless tool wrench on contacts from a generator other than ours (issue 18, simulated case).

The data come from ``test/models/independent_generator.py`` (its own Pinocchio arm with link
inertias and a payload off nominal, its own friction laws, drive gains off nominal, J^T F of 5-30 N
contact wrenches at tool0 with a lever-arm moment, current noise; no ``delan_ros.sim`` code).
delan-mkf is trained (what ``delan train`` does) on one multi-sine run WITH the F/T wrench, then
the estimator core (``delan replay``'s ``process_batch``) runs on another trajectory with other
contacts WITHOUT the F/T topic. Reported per tool0 force axis: RMSE while the arm moves (max |qd|
above the rest threshold) during the pushes (|F| > 1 N) and over all moving samples, and |F| p99 /
max where nothing pushes; ``--sources``: the residual's error per joint against the true external
torque and the force error of the solve fed with the true torque (the default row).

    OMP_NUM_THREADS=1 PYTHONPATH=. python bench/bench_wrench_other_generator.py --out /tmp/bwo
    ... --model /tmp/bwo/delan-mkf.pt     # reuse the model of an earlier run (no training)
    ... --quick                           # 60 s training run, 10 epochs, 40 s test (a smoke run)
    ... --sources                         # where the error comes from
    ... --train epochs=0                  # TrainConfig overrides (here: the least-squares start only)
    ... --lever-arm 0.05                  # wrench_lever_arm for every row
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test" / "models"))

from independent_generator import generate, make_plant  # noqa: E402

from delan_ros.data.datasets import dataset_from_recordings  # noqa: E402
from delan_ros.estimation.calibrate import fit_model_spread, write_spread  # noqa: E402
from delan_ros.estimation.core import EstimatorConfig, EstimatorCore, load_estimator_params, make_model  # noqa: E402
from delan_ros.models.modelfile import save_model  # noqa: E402
from delan_ros.robot import load_robot  # noqa: E402
from delan_ros.training.config import TrainConfig  # noqa: E402
from delan_ros.training.evaluation import STANDSTILL  # noqa: E402
from delan_ros.training.trainer import train_model  # noqa: E402

PUSH = 1.0  # [N]: a sample is "during a push" when the true |F| exceeds it
START = 0.5  # [s] observer / filter start-up left out


def train(out: Path, seconds: float, plant, rate: float, epochs: int | None, max_minutes: float,
          seed: int, cap_clock: str = "cpu", overrides: dict | None = None) -> tuple[Path, dict]:
    """delan-mkf on one run with the F/T wrench (``overrides``: TrainConfig fields); the saved
    file and the training figures."""
    robot = load_robot("ur10e")
    run = generate(plant, seconds, seed=1, rate=rate)
    data = dataset_from_recordings([run.recording], robot="ur10e")
    config = TrainConfig(model="delan-mkf", seed=seed, progress=False, max_minutes=max_minutes,
                         cap_clock=cap_clock, **(overrides or {}))
    if epochs:
        config.epochs = epochs
    t0 = time.perf_counter()
    result = train_model(data, config, robot)
    p = robot.params
    path = save_model(out / "delan-mkf.pt", result.model, gear_ratio=p.gear_ratio,
                      max_torque=p.max_torque, drive_gain=p.drive_gain)
    return path, {"train_seconds": round(time.perf_counter() - t0, 1),
                  "epochs": result.metrics["epochs"],
                  "stop": result.metrics["stop"]["reason"],
                  "validation_r2_mean": result.metrics["validation"]["r2_mean"],
                  "free_motion_torque_rmse": result.metrics["free_motion_torque_rmse"]}


def score(rec, wrench: np.ndarray, moving_threshold: float = STANDSTILL) -> dict:
    """Force RMSE per axis while moving, in pushes and overall; |F| where nothing pushes."""
    t = (rec.stamps - rec.stamps[0]) * 1e-9
    moving = (np.abs(rec.qd).max(1) > moving_threshold) & (t > START)
    push = np.linalg.norm(rec.wrench[:, :3], axis=1) > PUSH
    err = wrench[:, :3] - rec.wrench[:, :3]
    rmse = lambda m: np.sqrt(np.mean(err[m] ** 2, 0)).round(3).tolist()  # noqa: E731
    free = np.linalg.norm(wrench[moving & ~push, :3], axis=1)
    return {"moving_samples": int(moving.sum()), "push_samples": int((moving & push).sum()),
            "force_rmse_push_moving": rmse(moving & push), "force_rmse_moving": rmse(moving),
            "free_force_p99": round(float(np.percentile(free, 99)), 2) if free.size else None,
            "free_force_max": round(float(free.max()), 2) if free.size else None,
            "push_peak": np.abs(rec.wrench[moving & push, :3]).max(0).round(1).tolist()}


def replay(model, rec, cfg: EstimatorConfig):
    """The estimator core over the run, without the F/T topic (as ``delan replay`` on a bag
    without it)."""
    core = EstimatorCore(model, replace(cfg, use_wrench=False))
    return core, core.process_batch(rec.stamps, rec.q, rec.qd, rec.current, None)


def error_sources(plant, rec, core, out) -> dict:
    """Where the error comes from: the residual's error against the true external torque
    J_true^T F (the generator's own Pinocchio model) per joint, in pushes and without, and the
    force error of the solve fed with that true torque (model error and noise removed)."""
    import pinocchio as pin

    from delan_ros.estimation.wrench import solve_wrench

    data = plant.model.createData()
    J = np.empty((len(rec.q), 6, 6))
    for k, q in enumerate(rec.q):
        pin.computeJointJacobians(plant.model, data, q)
        pin.updateFramePlacements(plant.model, data)
        J[k] = pin.getFrameJacobian(plant.model, data, plant.tool0, pin.ReferenceFrame.LOCAL)
    tau = np.einsum("nji,nj->ni", J, rec.wrench)
    t = (rec.stamps - rec.stamps[0]) * 1e-9
    moving = (np.abs(rec.qd).max(1) > STANDSTILL) & (t > START)
    push = np.linalg.norm(rec.wrench[:, :3], axis=1) > PUSH
    err = out.residual - tau
    rms = lambda m: np.sqrt(np.mean(err[m] ** 2, 0)).round(3).tolist()  # noqa: E731
    true_tau, _ = solve_wrench(core.wrench.jacobian(rec.q), tau, core.wrench_sigma, core.wrench.config)
    return {"residual_error_push_moving": rms(moving & push),
            "residual_error_free_moving": rms(moving & ~push),
            "force_rmse_from_true_torque": score(rec, true_tau)["force_rmse_push_moving"]}


def calibrate_copy(model_path: Path, model, plant, args) -> Path:
    """A copy of the model calibrated (``delan calibrate``) on a contact-free run of the same arm
    (another trajectory; what ``delan train`` asks for when the training data has F/T forces)."""
    free = generate(plant, args.test_seconds, seed=args.test_seed + 1, rate=args.rate, force_scale=0.0)
    spread = fit_model_spread(model, [free.recording], source="independent contact-free run")
    return write_spread(model_path, spread, args.out / "delan-mkf_calibrated.pt")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--model", type=Path, help="reuse this delan-mkf file (no training)")
    parser.add_argument("--seconds", type=float, default=240.0, help="training run [s]")
    parser.add_argument("--test-seconds", type=float, default=120.0)
    parser.add_argument("--rate", type=float, default=100.0, help="generator rate [Hz]")
    parser.add_argument("--plant-seed", type=int, default=0)
    parser.add_argument("--test-seed", type=int, default=2, help="trajectory and contacts of the test run")
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--epochs", type=int, default=None)
    parser.add_argument("--max-minutes", type=float, default=TrainConfig.max_minutes,
                        help="training cap (default: TrainConfig's)")
    parser.add_argument("--cap-clock", default="cpu", choices=("cpu", "wall"),
                        help="the cap counts this process's CPU time (same model on a loaded machine)")
    parser.add_argument("--train", nargs="*", default=[], metavar="KEY=NUMBER",
                        help="TrainConfig overrides, e.g. epochs=0 (the least-squares start only)")
    parser.add_argument("--lever-arm", type=float, default=None,
                        help="wrench_lever_arm for every row (default: params/estimator.yaml's)")
    parser.add_argument("--quick", action="store_true", help="60 s training, 10 epochs, 40 s test")
    parser.add_argument("--sources", action="store_true",
                        help="also the error sources (true external torque through the solve, ...)")
    args = parser.parse_args()
    if args.quick:
        args.seconds, args.test_seconds, args.epochs = 60.0, 40.0, args.epochs or 10
    args.out.mkdir(parents=True, exist_ok=True)
    plant = make_plant("ur10e", args.plant_seed)
    report: dict = {"command": "OMP_NUM_THREADS=1 python " + " ".join(sys.argv), "rows": {}}
    model_path = args.model
    if model_path is None:
        model_path, report["training"] = train(args.out, args.seconds, plant, args.rate, args.epochs,
                                               args.max_minutes, args.seed, args.cap_clock,
                                               {k: int(v) if k == "epochs" else float(v) for k, v in
                                                (item.split("=", 1) for item in args.train)})
        print("trained:", report["training"], flush=True)
    model = make_model(model_path, "ur10e")
    test = generate(plant, args.test_seconds, seed=args.test_seed, rate=args.rate).recording
    base = EstimatorConfig.from_params(load_estimator_params())
    if args.lever_arm is not None:
        base = replace(base, wrench_lever_arm=args.lever_arm)
    calibrated = make_model(calibrate_copy(model_path, model, plant, args), "ur10e")
    rows = {"delan-mkf wrench (default)": (model, base),
            "delan-mkf force": (model, replace(base, wrench_mode="force")),
            "calibrated wrench (default)": (calibrated, base),
            "calibrated wrench, no gate": (calibrated, replace(base, wrench_gate=False)),
            "nominal wrench": (make_model(None, "ur10e"), base)}
    for name, (m, cfg) in rows.items():
        core, out = replay(m, test, cfg)
        row = score(test, out.wrench)
        row["jacobian"], row["sigma"] = core.wrench.source_name, core.wrench_sigma_source
        if args.sources and name.startswith("delan-mkf wrench"):
            row["sources"] = error_sources(plant, test, core, out)
            print("  error sources:", row["sources"], flush=True)
        report["rows"][name] = row
        print(f"{name:28s} force RMSE moving, pushes [N] {row['force_rmse_push_moving']}  "
              f"all moving {row['force_rmse_moving']}  |F| free p99 {row['free_force_p99']} "
              f"max {row['free_force_max']}  ({row['push_samples']} push samples, peaks "
              f"{row['push_peak']})", flush=True)
    (args.out / "report.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
