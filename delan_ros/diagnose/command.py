"""``delan diagnose``: load bags, diagnose against nominal (+ overlay), write report / plots / overlay."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from delan_ros.diagnose.data import DiagnoseData, load_diagnose_data
from delan_ros.sim.overlay import load_overlay, write_overlay
from delan_ros.diagnose.report import compare_learned, markdown_summary, report_dict, write_report
from delan_ros.diagnose.pipeline import diagnose
from delan_ros.diagnose.results import Diagnosis
from delan_ros.diagnose.selection import DiagnoseConfig
from delan_ros.robot.model import RobotModel
from delan_ros.robot.params import RobotParams, as_robot_params
from delan_ros.sim.effects import rigid_body_torque

LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class DiagnoseRun:
    """What one ``delan diagnose`` made: the diagnosis and its report dict (as written to ``report``)."""

    diagnosis: Diagnosis
    report: dict[str, Any]


def diagnose_data(data: DiagnoseData, robot: RobotModel | RobotParams | str, *,
                  report: str | Path | None = None,
                  plots: str | Path | None = None, overlay_out: str | Path | None = None,
                  extends: str | Path | None = None, model: str | Path | None = None,
                  config: DiagnoseConfig = DiagnoseConfig()) -> DiagnoseRun:
    """Diagnose loaded data and write the requested outputs (the markdown summary goes next to the
    report, ``.md``). ``robot``: the arm, resolved at the edge (a name is loaded here, once)."""
    from delan_ros.data.outputs import check_writable, markdown_beside, write_text_atomic

    start = time.perf_counter()
    # before the work: no report / plots without the overlay
    check_writable(report, overlay_out, markdown_beside(report) if report is not None else None)
    check_writable(plots, folder=True)
    robot_model = robot if isinstance(robot, RobotModel) else RobotModel(as_robot_params(robot))
    base = load_overlay(extends, robot_model.name) if extends else None
    learned = None
    if model is not None:  # a bad model file fails before the work
        from delan_ros.models.inference import load_model

        learned = load_model(model, robot_model.params)
    dg = diagnose(robot_model, data, base=base, config=config)
    if learned is not None:
        compare_learned(dg, learned)
    tau_rb = rigid_body_torque(robot_model, data.q, data.qd, data.qdd, dg.base)
    wrench_torque = (robot_model.wrench_torque_batch(data.q, data.wrench)
                     if data.wrench is not None else None)
    out = report_dict(dg, tau_rb=tau_rb, wrench_torque=wrench_torque,
                      model_path=str(model) if model else None)
    out["extends"] = str(extends) if extends else None
    out["seconds"] = round(time.perf_counter() - start, 3)
    if report is not None:
        write_report(report, out)
        markdown = markdown_beside(report)  # none beside a stream (/dev/null, a FIFO, -)
        if markdown is not None:
            write_text_atomic(markdown, markdown_summary(out))
    if plots is not None:
        from delan_ros.diagnose.plots import write_plots

        write_plots(dg, plots)
    if overlay_out is not None:
        write_overlay(overlay_out, robot_model.name, dg.effects, provenance={
            "sources": [Path(s).name for s in data.sources],
            "extends": Path(extends).name if extends else None,
            "findings": [f.effect for f in dg.findings],
            "heldout_r2_mean": out["extended"]["r2_mean"]})
    return DiagnoseRun(dg, out)


def run_diagnose(paths: Sequence[str | Path], robot: RobotParams | str,
                 topics: Mapping[str, str] | None = None, frames: Any = None,
                 **kwargs: Any) -> DiagnoseRun:
    """:func:`diagnose_data` of bags (or shared/data CSVs) loaded with ``load_dataset`` (``topics``:
    the bag's input topics, :func:`delan_ros.data.topic_map.topic_map`; ``frames``: how their
    wrench frame_id is read, :func:`delan_ros.data.bag_wrench.wrench_in_tool0`)."""
    robot_model = RobotModel(as_robot_params(robot))  # once, for the data and the diagnosis
    data = load_diagnose_data(paths, robot_model.params, topics, frames)
    return diagnose_data(data, robot_model, **kwargs)
