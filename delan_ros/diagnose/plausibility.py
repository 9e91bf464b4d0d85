"""Physical plausibility of fitted effects, and what implausible fits most likely say about the data.

Each catalogue component states its plausible range (friction >= 0, drive gains within +-30 % of
nominal, payload within the robot's rating, delays under 100 ms, tilt under 20 deg, ...). A best
fit outside it is not reported as an effect: it becomes a *data problem* with the likely causes,
found by cheap checks on the data itself (joint order, units, robot type, holding currents).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from delan_ros.diagnose.data import DiagnoseData
from delan_ros.robot.model import RobotModel
from delan_ros.robot.params import KNOWN_ROBOTS
from delan_ros.robot.plausibility import plausibility_warning
from delan_ros.sim.effects import Effects

STANDSTILL = 0.01  # [rad/s] below this a joint counts as standing still


@dataclass
class DataProblem:
    """An implausible best fit and what it most likely means."""

    effect: str
    joints: list[int]
    parameters: dict[str, Any]
    problems: list[str]
    likely_causes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {"effect": self.effect, "joints": list(self.joints), "parameters": self.parameters,
                "problems": list(self.problems), "likely_causes": list(self.likely_causes)}


def implausible(total: Effects, name: str, joints: list[int], robot: RobotModel) -> list[str]:
    """The reasons why effect ``name`` with its (base + fitted) parameters in ``total`` is
    physically implausible on ``joints``; [] when plausible."""
    return total.component(name).plausible(dict(total[name]), list(joints), robot)


def _fit_scale(meas: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """Per-joint least-squares scale k (6,) with meas ~ k pred (mean removed)."""
    m, p = meas - meas.mean(0), pred - pred.mean(0)
    return np.sum(m * p, axis=0) / np.maximum(np.sum(p * p, axis=0), 1e-300)


def likely_causes(robot: RobotModel, data: DiagnoseData, pred: np.ndarray) -> list[str]:
    """What is most likely wrong with the data, from the measured vs nominal currents.

    Args:
        robot: the robot the data is said to come from.
        data: the measured samples.
        pred: (N, 6) the base model's currents at the measured states.
    """
    causes: list[str] = []
    meas = data.current
    m, p = meas - meas.mean(0), pred - pred.mean(0)
    norm = np.sqrt(np.sum(m * m, 0))[:, None] * np.sqrt(np.sum(p * p, 0))[None, :]
    corr = (m.T @ p) / np.maximum(norm, 1e-300)  # corr[i, k]: measured joint i vs nominal joint k
    best = np.argmax(np.abs(corr), axis=1)
    moved = [(i, int(k)) for i, k in enumerate(best)
             if k != i and abs(corr[i, k]) > abs(corr[i, i]) + 0.2]
    if moved and {i for i, _ in moved} == {k for _, k in moved}:  # the moved joints permute
        causes.append("joint order: " + ", ".join(f"measured joint {i} looks like nominal joint {k}"
                                                  for i, k in moved)
                      + " (joint names permuted against the values?)")
    scale = _fit_scale(meas, pred)
    gain = np.asarray(robot.drive_gain, dtype=float)
    ok = np.abs(np.diag(corr)) > 0.5
    if ok.any():
        s = float(np.median(np.abs(scale[ok])))
        if 300 < s < 3000:
            causes.append(f"units: currents about {s:.0f}x the model's (mA instead of A?)")
        elif np.all(np.abs(np.abs(scale[ok]) / gain[ok] - 1) < 0.4):
            causes.append("units: the 'currents' scale like joint torques (N m instead of A? "
                          "effort instead of current)")
        elif s < 0.5 or s > 2:
            causes.append(f"units or robot type: currents {s:.2g}x the model's")
        if np.any(scale[ok] < 0):
            causes.append(f"sign: joints {np.flatnonzero(ok & (scale < 0)).tolist()} have currents "
                          "of the opposite sign of the model's")
    if robot.name in KNOWN_ROBOTS:
        warning = plausibility_warning(data.q, data.qd, meas, robot.name)
        if warning:
            causes.append(f"robot type: {warning}")
    still = np.abs(data.qd) < STANDSTILL
    resid = meas - pred
    for j in range(resid.shape[1]):
        if still[:, j].sum() > 50 and (~still[:, j]).sum() > 50:
            hold = float(np.mean(resid[still[:, j], j]))
            spread = float(np.std(resid[~still[:, j], j]))
            if abs(hold) > max(0.5 * spread, 0.05):
                causes.append(f"effort holding torque: joint {j} draws {hold:+.2f} A beyond the "
                              "model while standing still (brake or holding current)")
    if not causes:
        causes.append("no single cause found: check joint order, units, the robot type and "
                      "whether the efforts are currents")
    return causes

