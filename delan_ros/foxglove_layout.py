"""A Foxglove layout (JSON) showing the estimator's outputs beside its inputs, built from
:mod:`delan_ros.topics` (the one place topic names are defined).

The committed file is ``docs/foxglove/delan_estimator.json`` (docs/foxglove.md); regenerate it with
``python -m delan_ros.foxglove_layout docs/foxglove/delan_estimator.json``. Message paths are
Foxglove's (``/topic.field[index]``), plotted against the header stamp.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from delan_ros import topics as T

LAYOUT_FILE = Path(__file__).resolve().parents[1] / "docs" / "foxglove" / "delan_estimator.json"
JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
AXES = ("x", "y", "z")


def _path(topic: str, field: str, label: str) -> dict[str, Any]:
    return {"value": f"{topic}.{field}", "enabled": True, "timestampMethod": "headerStamp",
            "label": label}


def _plot(title: str, paths: list[dict[str, Any]]) -> dict[str, Any]:
    return {"title": title, "paths": paths, "showXAxisLabels": True, "showYAxisLabels": True,
            "showLegend": True, "legendDisplay": "floating", "showPlotValuesInLegend": False,
            "isSynced": True, "xAxisVal": "timestamp", "sidebarDimension": 240}


def _joint_plots(panels: dict[str, Any], key: str, title: str,
                 series: list[tuple[str, str, str]], joints: range) -> list[str]:
    """One plot per joint group: ``series`` = (topic, array field, legend) plotted for each joint."""
    ids = []
    for group in (joints[:3], joints[3:]):
        panel = f"Plot!{key}{group[0]}"
        panels[panel] = _plot(f"{title} (joints {group[0] + 1}-{group[-1] + 1})", [
            _path(topic, f"{field}[{j}]", f"{legend} {JOINTS[j]}")
            for j in group for topic, field, legend in series])
        ids.append(panel)
    return ids


def _split(items: list[Any], direction: str) -> Any:
    """A Foxglove mosaic tree splitting ``items`` evenly in ``direction`` (row / column)."""
    if len(items) == 1:
        return items[0]
    half = len(items) // 2
    return {"first": _split(items[:half], direction), "second": _split(items[half:], direction),
            "direction": direction, "splitPercentage": 100.0 * half / len(items)}


def layout() -> dict[str, Any]:
    """The layout: inputs (joint positions, velocities, measured currents, F/T wrench) in the left
    column; currents measured vs predicted in the middle; external torque and collision residual,
    the collision flag and events, the sensorless wrench beside the sensor's, and /diagnostics on
    the right."""
    panels: dict[str, Any] = {}
    joints = range(6)
    inputs = _joint_plots(panels, "q", "inputs: joint position [rad] and velocity [rad/s]",
                          [(T.JOINT_STATES, "position", "q"), (T.JOINT_STATES, "velocity", "qd")],
                          joints)
    currents = _joint_plots(panels, "i", "motor current [A]: measured vs predicted",
                            [(T.MOTOR_CURRENTS, "effort", "measured"),
                             (T.PREDICTED_CURRENTS, "effort", "predicted")], joints)
    torques = _joint_plots(panels, "tau", "external torque and collision residual [N m]",
                           [(T.EXTERNAL_TORQUE, "effort", "tau_ext"),
                            (T.COLLISION_RESIDUAL, "effort", "residual")], joints)
    panels["Plot!collision"] = _plot("collision flag", [_path(T.COLLISION, "data", "collision")])
    panels["Plot!collision"]["paths"][0]["timestampMethod"] = "receiveTime"  # Bool: no header
    panels["Plot!wrench"] = _plot("tool wrench force [N]: sensorless vs F/T sensor", [
        _path(topic, f"wrench.force.{axis}", f"{legend} f{axis}") for axis in AXES
        for topic, legend in ((T.ESTIMATED_WRENCH, "estimated"), (T.WRENCH, "sensor"))])
    panels["RawMessages!events"] = {"topicPath": T.COLLISION_EVENT, "diffEnabled": False,
                                    "diffMethod": "custom", "diffTopicPath": "",
                                    "showFullMessageForDiff": False}
    panels["DiagnosticSummary!diag"] = {"topicToRender": "/diagnostics", "pinnedIds": [],
                                        "hardwareIdFilter": "", "sortByLevel": True}
    panels["DiagnosticSummary!wrench_status"] = {"topicToRender": T.ESTIMATED_WRENCH_STATUS,
                                                 "pinnedIds": [], "hardwareIdFilter": "",
                                                 "sortByLevel": True}  # observable or not
    right = [torques[0], torques[1], "Plot!collision", "Plot!wrench",
             _split(["RawMessages!events", "DiagnosticSummary!wrench_status",
                     "DiagnosticSummary!diag"], "row")]
    tree = _split([_split(inputs + ["Plot!wrench_in"], "column"), _split(currents, "column"),
                   _split(right, "column")], "row")
    panels["Plot!wrench_in"] = _plot("input: F/T sensor wrench [N]", [
        _path(T.WRENCH, f"wrench.force.{axis}", f"f{axis}") for axis in AXES])
    return {"configById": panels, "globalVariables": {}, "userNodes": {},
            "playbackConfig": {"speed": 1.0}, "layout": tree}


def layout_topics(data: dict[str, Any]) -> set[str]:
    """Every topic a layout shows (message paths of plots, raw-message and diagnostics panels)."""
    out: set[str] = set()
    for panel in data["configById"].values():
        for path in panel.get("paths", []):
            out.add(path["value"].split(".", 1)[0])
        for key in ("topicPath", "topicToRender"):
            if key in panel:
                out.add(panel[key].split(".", 1)[0])
    return out


def layout_text() -> str:
    """The layout as the committed JSON text."""
    return json.dumps(layout(), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else LAYOUT_FILE
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(layout_text(), encoding="utf-8")
    print(f"wrote {target}")
