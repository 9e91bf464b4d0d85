"""What the selection accepts and what a diagnosis reports: accepted effects, findings, diagnosis."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from delan_ros.diagnose.data import DiagnoseData, Split
from delan_ros.sim.effects import Effects


@dataclass(frozen=True)
class Accepted:
    """An effect the selection accepted, with its held-out evidence."""

    effect: str
    joints: np.ndarray  # (6,) bool joint mask
    confidence: float
    alternatives: list[dict[str, Any]]
    t_stat: float  # held-out t-statistic


@dataclass
class Finding:
    """One accepted effect with its held-out evidence."""

    effect: str
    joints: list[int]
    parameters: dict[str, Any]
    nmse_before: np.ndarray
    nmse_after: np.ndarray
    gain: float  # relative held-out loss reduction when added
    t_stat: float
    confidence: float
    alternatives: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class Diagnosis:
    """Everything a report, a plot or an overlay needs."""

    robot: str
    data: DiagnoseData
    split: Split
    base: Effects  # the base model's effects (an --extends overlay; none: nominal)
    findings: list[Finding]
    effects: Effects  # base + every finding
    pred_simulation: np.ndarray  # (N, 6) base model currents
    pred_extended: np.ndarray  # (N, 6) extended model currents
    noise_var: np.ndarray  # (6,) [A^2]
    learned: dict[str, Any] | None = None
    pred_learned: np.ndarray | None = None
    pred_nominal: np.ndarray | None = None  # (N, 6) nominal model currents when a base is used
    data_problems: list[dict[str, Any]] = field(default_factory=list)  # implausible best fits
    notes: list[str] = field(default_factory=list)  # look-alikes the data cannot tell apart

