"""Joint-order check: do the data fit far better with two joints (or two current columns) swapped?

A bag whose joint names are permuted against the values (every topic, or only the currents) can
still be fitted by some effect set, which then reports confident nonsense. Each joint's current is
compared, by a small per-joint least-squares model that stands for any effect set of the catalogue
acting on that joint (its nominal current scaled, plus Coulomb, viscous, rotor inertia and an
offset; the gain within +-30 %), with the same model under every transposition of two joints: of the current columns, of
the joint states (positions, velocities and accelerations, so the gravity and inertia signature
moves with them), or of both. A transposition that leaves far less unexplained (by
:data:`FACTOR` and by :data:`MIN_GAIN` noise floors) is a data problem, not an effect.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from delan_ros.diagnose.data import DiagnoseData, noise_floor
from delan_ros.robot.model import RobotModel
from delan_ros.sim.catalogue.base import smooth_sign

LOG = logging.getLogger(__name__)

FACTOR = 3.0  # the swapped order must leave at most 1 / FACTOR of the unexplained current
GAINS = np.linspace(0.7, 1.3, 5)  # nominal / true drive gains tried (CONTRACT: within +-30 %)
ROWS = 2500  # samples the check uses at most (evenly spaced)
MIN_GAIN = 3.0  # ... and explain at least this many noise variances more (mean square per joint, summed)


@dataclass(frozen=True)
class Swap:
    """A transposition that explains the data far better than the recorded joint order."""

    joints: tuple[int, int]
    what: str  # "currents", "joint states" or "joints" (states and currents)
    ratio: float  # unexplained current (noise floors) in the recorded order / in the swapped one

    def describe(self) -> str:
        i, k = self.joints
        return (f"joint order: the {self.what} of joints {i} and {k} look swapped (the swapped "
                f"order leaves {self.ratio:.0f}x less of the currents unexplained; joint names "
                "permuted against the values?)")


def _unexplained(current: np.ndarray, pred: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 floor: np.ndarray) -> np.ndarray:
    """Per joint (6,): residual SSE in noise floors of current_j on [pred_j, sign, qd, qdd, 1]_j."""
    out = np.empty(current.shape[1])
    ones = np.ones(current.shape[0])
    for j in range(current.shape[1]):
        a = np.column_stack([smooth_sign(qd[:, j]), qd[:, j], qdd[:, j], ones])
        scale = np.maximum(np.linalg.norm(a, axis=0), 1e-12)
        best = np.inf
        for gain in GAINS:  # a drive gain within its plausible range
            y = current[:, j] - gain * pred[:, j]
            x, *_ = np.linalg.lstsq(a / scale, y, rcond=None)
            r = y - (a / scale) @ x
            best = min(best, float(r @ r))
        out[j] = best / max(float(floor[j]), 1e-300)
    return out


def find_swap(robot: RobotModel, data: DiagnoseData, pred: np.ndarray) -> Swap | None:
    """The transposition of two joints that explains the data far better than the recorded order,
    or None. ``pred``: (N, 6) the base model's currents at the recorded states."""
    rows = np.unique(np.linspace(0, len(data) - 1, min(ROWS, len(data))).astype(int))
    floor = np.maximum(noise_floor(data), 1e-12) * rows.size
    q0, qd0, qdd0, cur, pred = (x[rows] for x in (data.q, data.qd, data.qdd, data.current, pred))
    base = _unexplained(cur, pred, qd0, qdd0, floor)
    best: Swap | None = None
    for i, k in combinations(range(pred.shape[1]), 2):
        perm = np.arange(pred.shape[1])
        perm[[i, k]] = [k, i]
        q, qd, qdd = q0[:, perm], qd0[:, perm], qdd0[:, perm]
        moved = robot.rnea_batch(q, qd, qdd) / np.asarray(robot.drive_gain)
        trials = {"currents": (cur[:, perm], pred, qd0, qdd0, floor[perm]),
                  "joint states": (cur, moved, qd, qdd, floor),
                  "joints": (cur[:, perm], moved, qd, qdd, floor[perm])}
        for what, args in trials.items():
            left = _unexplained(*args)
            before, after = base[i] + base[k], left[i] + left[k]
            if what != "currents":  # moved states change every joint's gravity and inertia
                before, after = float(np.sum(base)), float(np.sum(left))
            ratio = before / max(after, 1e-12)
            LOG.debug("swap %s of %d, %d: %.1f -> %.1f noise floors", what, i, k, before, after)
            if ratio > FACTOR and before - after > MIN_GAIN and (best is None or ratio > best.ratio):
                best = Swap((i, k), what, ratio)
    return best
