"""What one cell of a grid computes; a cell is a JSON-able dict, its result a JSON-able dict.

Kinds: ``train_eval`` (train a model, score it on test sets, and score the same architecture
untrained), ``tracking`` (train, then computed-torque control with it as feed-forward, Table 5) and
``inference`` (time one model's prediction). :func:`run_cell` dispatches on ``cell["kind"]``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from delan_ros.reproduce import data

TRACE_POINTS = 300  # samples kept of a trace for the figures


def model_config(cell: dict[str, Any]) -> dict[str, Any]:
    """Network widths of a cell (``hidden``: DeLaN / kinematics; twice that for black-box nets)."""
    h = int(cell["hidden"])
    return {"hidden": (h, h), "kin_hidden": (h, h), "blackbox_hidden": (2 * h, 2 * h)}


def _train(cell: dict[str, Any]):
    from delan_ros.robot import load_robot
    from delan_ros.training.trainer import train_model
    from delan_ros.training.variants import variant_config

    ds = data.load(cell["train_data"])
    robot = load_robot(ds.robot)
    config = variant_config(cell["model"], cell["variant"], model_config=model_config(cell),
                            progress=False, threads=1, **cell["train"])
    return ds, robot, config, train_model(ds, config, robot)


def _metrics(model: Any, ds: Any) -> dict[str, Any]:
    from delan_ros.training.evaluation import evaluate_dataset

    res = evaluate_dataset(model, ds)
    return {"r2": res.r2, "nmse": res.nmse, "r2_mean": res.r2_mean}


def _untrained(cell: dict[str, Any], train_ds: Any, robot: Any, config: Any) -> Any:
    """The cell's architecture at its initialisation (no prior fit, no least squares, no training)."""
    from delan_ros.models.trained import TrainedModel
    from delan_ros.models.zoo import Normalisation, ZooModel

    p = robot.params
    net = ZooModel(cell["model"], config.model_config, gear_ratio=p.gear_ratio, drive_gain=p.drive_gain,
                   max_torque=p.max_torque, seed=config.seed,
                   norm=Normalisation.from_data(train_ds.qd, train_ds.qdd, train_ds.current))
    return TrainedModel(net, robot=robot.name, joint_names=tuple(p.joint_names), robot_model=robot)


def _thin(x: np.ndarray, points: int = TRACE_POINTS) -> list:
    step = max(1, len(x) // points)
    return np.asarray(x)[::step].round(5).tolist()


def train_eval(cell: dict[str, Any]) -> dict[str, Any]:
    """Train ``cell["model"]`` the ``cell["variant"]`` way; metrics on every ``cell["tests"]`` set."""
    t0 = time.perf_counter()
    train_ds, robot, config, result = _train(cell)
    out: dict[str, Any] = {"tests": {}, "train_seconds": result.metrics["train_seconds"],
                           "prior_seconds": result.metrics["prior_seconds"],
                           "epochs": result.metrics["epochs"], "train_samples": result.data_summary["train_samples"]}
    first = None
    for name, spec in cell["tests"].items():
        ds = data.load(spec)
        out["tests"][name] = _metrics(result.model, ds)
        first = first or ds
    out["untrained"] = _metrics(_untrained(cell, train_ds, robot, config), first)
    if cell.get("trace"):
        from delan_ros.training.evaluation import predict_dataset

        idx = np.flatnonzero(first.trajectory == first.trajectory[0])
        pred = predict_dataset(result.model, first.subset(np.isin(np.arange(len(first)), idx)))
        out["trace"] = {"measured": _thin(first.current[idx]), "predicted": _thin(pred)}
    out["seconds"] = time.perf_counter() - t0
    return out


class PlantInverse:
    """The plant's exact inverse dynamics (its catalogue effects and the true force) as a feed-forward model."""

    def __init__(self, robot: Any, effects: dict[str, Any]) -> None:
        self.robot, self.effects = robot, {**effects, "external_wrench": {}}
        self.drive_gain = np.asarray(robot.drive_gain, dtype=float)

    def predict(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, wrench: np.ndarray | None = None):
        from types import SimpleNamespace

        from delan_ros.sim.effects import apply_effects

        w = np.zeros((len(q), 6)) if wrench is None else wrench
        return SimpleNamespace(current=apply_effects(self.robot, q, qd, qdd, self.effects, wrench=w))


def tracking(cell: dict[str, Any]) -> dict[str, Any]:
    """Computed-torque tracking (paper Eq. 24-25) of the training run's first desired trajectory.

    ``cell["model"] == "truth"``: the plant's exact inverse dynamics with the true force (the limit).
    """
    from delan_ros.robot import load_robot
    from delan_ros.sim.closed_loop import run_closed_loop

    t0 = time.perf_counter()
    spec = cell["train_data"]
    effects = data.plant_effects(spec)
    plant = load_robot(spec["robot"])
    model: Any = PlantInverse(load_robot(spec["robot"]), effects)
    out: dict[str, Any] = {}
    if cell["model"] != "truth":
        _, _, _, result = _train(cell)
        model = result.model
        out["train_seconds"] = result.metrics["train_seconds"]
    traj, force = data.plan(spec, 0)
    try:
        log = run_closed_loop(plant, traj, min(cell["duration"], spec["duration"]), model=model,
                              disturbance=force, plant_effects=effects, hold=True)
        rmse = log.rmse
        out["diverged"] = not bool(np.all(np.isfinite(rmse)))
        out["rmse"] = [float(x) if np.isfinite(x) else None for x in rmse]
        out["trace"] = {"t": _thin(log.t), "q": _thin(log.q), "q_des": _thin(log.q_des)}
    except (FloatingPointError, ValueError, RuntimeError) as error:  # a model that destabilises the loop
        out.update(diverged=True, rmse=[None] * 6, error=str(error))
    out["seconds"] = time.perf_counter() - t0
    return out


def inference(cell: dict[str, Any]) -> dict[str, Any]:
    """Per-sample prediction time [us] at batch 1 and 1000 (one thread) of an untrained model."""
    import torch

    from delan_ros.models.bench import make_model, smooth_inputs, timing_row
    from delan_ros.models.trained import TrainedModel
    from delan_ros.robot import load_robot
    from delan_ros.training.variants import variant_config

    torch.set_num_threads(1)
    robot = load_robot(cell["robot"])
    mc = variant_config(cell["model"], cell["variant"]).model_config
    net = make_model(cell["model"], robot, mc)
    model = TrainedModel(net, robot=robot.name, joint_names=robot.joint_names, robot_model=robot)
    return timing_row(model.predict, {1: smooth_inputs(1), 1000: smooth_inputs(1000)}, cell["seconds"])


KINDS = {"train_eval": train_eval, "tracking": tracking, "inference": inference}


def run_cell(cell: dict[str, Any]) -> dict[str, Any]:
    """Compute one cell (dispatch on ``cell["kind"]``)."""
    import torch

    torch.set_num_threads(1)
    c0 = time.process_time()
    out = KINDS[cell["kind"]](cell)
    out["cpu_seconds"] = time.process_time() - c0  # this process's CPU time: the cell's cost on an idle core
    return out
