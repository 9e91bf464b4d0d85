"""Cores of ``delan train`` / ``delan evaluate`` (argument handling stays in delan_ros/cli.py)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from delan_ros.robot.params import RobotParams
from delan_ros.training.config import TrainConfig
from delan_ros.training.excitation import check_excitation
from delan_ros.training.evaluation import (EvalResult, current_metrics, markdown_table,
                                           plot_currents, predict_dataset, write_report)

log = logging.getLogger(__name__)


def train_from_files(bags: Sequence[Path], robot: RobotParams, out: Path, config: TrainConfig, *,
                     resample_hz: float | None = None, topics: dict[str, str] | None = None,
                     frames: Any = None) -> tuple[Any, str]:
    """Load bags / CSV logs, train, save the model file; returns (TrainResult, summary text).
    ``robot``: its params, resolved once at the edge (the CLI); ``topics`` / ``frames``: the bags'
    input topics and wrench frames (:func:`evaluate_files`)."""
    from delan_ros.data.datasets import load_dataset
    from delan_ros.data.outputs import check_writable
    from delan_ros.models.modelfile import save_model
    from delan_ros.robot.model import RobotModel
    from delan_ros.training.trainer import train_model

    check_writable(out)  # before minutes of training
    robot_model = RobotModel(robot)
    ds = load_dataset(list(bags), robot, resample_hz=resample_hz, topics=topics,
                      frames=frames)
    warning = check_excitation(ds.q, ds.qd, robot_model.joint_names)  # raises on a still arm
    if warning:
        log.warning("WARNING: %s", warning)
    result = train_model(ds, config, robot_model)
    if warning:  # the model file carries it
        result.metrics.setdefault("warnings", []).append(warning)
    p = robot_model.params
    save_model(out, result.model, gear_ratio=p.gear_ratio, max_torque=p.max_torque,
               drive_gain=p.drive_gain)
    m = result.metrics
    val = m["validation"]
    n_traj = ds.n_trajectories
    text = (f"trained {config.model} for {robot_model.name} on {len(ds)} samples "
            f"({n_traj} {'trajectory' if n_traj == 1 else 'trajectories'}, "
            f"{result.data_summary['val_samples']} held out for "
            f"validation) in {m['prior_seconds'] + m['train_seconds']:.0f} s, {m['epochs']} epochs"
            + (f", {m['samples_per_second']:.0f} samples/s" if m["epochs"] else "")
            + f"\n{stop_text(m['stop'])}\n"
            + structure_text(m["friction_init"].get("structure"))
            + f"validation: mean R2 {np.mean(val['r2']):.4f}, NMSE "
            + " ".join(f"{v:.4f}" for v in val["nmse"]) + f"\nwrote {out}"
            + "".join(f"\nWARNING: {w}" for w in m.get("warnings", [])))
    result.data_summary["external_forces"] = bool(
        ds.has_wrench and np.any(np.abs(ds.wrench[ds.wrench_valid]) > 1.0))
    return result, text


def structure_text(structure: dict[str, Any] | None) -> str:
    """One line on the friction structure the least-squares start chose (empty if it chose none)."""
    if not structure:
        return ""
    configured = structure["tried"][0]
    held = "held at standstill" if structure["friction_hold"] else "memoryless (not held at standstill)"
    chosen = next(t for t in structure["tried"] if (t["friction_hold"], t["coulomb_scale"])
                  == (structure["friction_hold"], structure["coulomb_scale"]))
    from delan_ros.training.trainer import SELECT_MARGIN

    which = (f"the configured one: no other start was {SELECT_MARGIN:.0%} better on validation"
             if chosen is configured else
             f"validation loss {chosen['val_loss']:.4g} against {configured['val_loss']:.4g} for the "
             "configured one; --fixed-friction keeps that")
    return f"friction structure: {held}, Coulomb velocity scale x {structure['coulomb_scale']:g} ({which})\n"


def stop_text(stop: dict[str, Any]) -> str:
    """Why training ended, at which epoch, and which epoch's weights were kept."""
    if stop["reason"] == "least_squares":
        return "no gradient phase (--epochs 0): the model is the least-squares identification"
    kept = f"; kept the weights of epoch {stop['best_epoch']} (best validation loss)"
    if stop["reason"] == "patience":
        return (f"stopped early at epoch {stop['epoch']} of {stop['max_epochs']}: the validation "
                f"loss had not improved for {stop['patience']} epochs (early stopping){kept}")
    if stop["reason"] == "time":
        return (f"stopped at epoch {stop['epoch']} of {stop['max_epochs']}: the {stop['max_minutes']:g} "
                f"min cap (--max-minutes) was reached{kept}")
    return f"ran all {stop['epoch']} epochs (--epochs){kept}"


def evaluate_files(model_path: Path, bags: Sequence[Path], report: Path, *,
                   plots: Path | None = None, robot: RobotParams | None = None,
                   topics: dict[str, str] | None = None, frames: Any = None
                   ) -> tuple[EvalResult, str]:
    """Evaluate a model file (or an overlay) on bags / CSV logs; writes the report JSON (and plots).
    ``robot``: the expected robot's params (resolved once at the edge; None: the model's);
    ``topics``: the bags' input topics (:func:`delan_ros.data.topic_map.topic_map`); ``frames``:
    how their wrench frame_id is read (:func:`delan_ros.data.bag_wrench.wrench_in_tool0`)."""
    from delan_ros.data.datasets import load_dataset
    from delan_ros.data.outputs import check_writable
    from delan_ros.models.inference import load_model

    check_writable(report)
    check_writable(plots, folder=True)
    model = load_model(model_path, robot=robot)
    ds = load_dataset(list(bags), robot if robot is not None else model.robot, topics=topics, frames=frames)
    pred = predict_dataset(model, ds)
    result = current_metrics(ds.current, pred, ds.qd)
    per_bag = {}
    for tid in np.unique(ds.trajectory):
        idx = ds.trajectory == tid
        if idx.sum() >= 2:
            per_bag[ds.sources[tid]] = current_metrics(ds.current[idx], pred[idx], ds.qd[idx])
    extra = {"model": model.name, "model_file": str(model_path), "robot": model.robot,
             "bags": [str(b) for b in bags],
             "per_bag": {k: {"nmse": v.nmse, "r2": v.r2, "r2_mean": v.r2_mean} for k, v in per_bag.items()}}
    write_report(report, result, extra)
    if plots is not None:
        for tid in np.unique(ds.trajectory):
            idx = ds.trajectory == tid
            name = Path(ds.sources[tid]).stem or f"trajectory_{tid}"
            plot_currents(Path(plots) / f"{name}_{model.name}.png", ds.t[idx], ds.current[idx],
                          pred[idx], title=f"{model.name} on {name}", joint_names=model.joint_names)
    rows = {model.name: result}
    text = markdown_table(rows) + f"\n\nmean R2 {result.r2_mean:.4f} on {result.samples} samples; " \
        f"wrote {report}"
    return result, text
