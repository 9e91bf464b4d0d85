"""Held-out scoring: per-block losses against the noise floor, the paired tests between them, and the
scored candidate."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from delan_ros.diagnose.data import Split, noise_floor
from delan_ros.diagnose.fit import Fit
from delan_ros.diagnose.terms import Context


@dataclass
class Candidate:
    """A candidate effect (or pair) fitted with the accepted ones, and its held-out score."""

    name: str
    fit: Fit
    joints: np.ndarray
    block_loss: np.ndarray  # (K,) weighted held-out loss per block
    block_sse: np.ndarray  # (K, 6)
    valid: bool
    gain: float = 0.0
    t_stat: float = 0.0
    parts: dict[str, np.ndarray] = field(default_factory=dict)  # per-part joints (per-joint effects)

    def joints_of(self, part: str) -> np.ndarray:
        return self.parts.get(part, self.joints)


class Scorer:
    """Held-out losses per block and joint."""

    def __init__(self, ctx: Context, split: Split) -> None:
        self.ctx, self.split = ctx, split
        self.rows = np.flatnonzero(split.test)
        blocks = split.block[self.rows]
        self.ids, self.index = np.unique(blocks, return_inverse=True)
        self.meas = ctx.data.current[self.rows]
        self.w2 = ctx.weight ** 2
        self.floor = self.rows.size * noise_floor(ctx.data)  # (6,) noise SSE on the held-out part

    def sse(self, pred: np.ndarray | None) -> np.ndarray:
        """(K, 6) held-out squared error per block and joint of predictions (N, 6).

        Raises:
            ValueError: no predictions (a fit made without them).
        """
        if pred is None:
            raise ValueError("held-out error of a fit without predictions")
        err2 = (pred[self.rows] - self.meas) ** 2
        out = np.empty((self.ids.size, err2.shape[1]))
        for j in range(err2.shape[1]):
            out[:, j] = np.bincount(self.index, weights=err2[:, j], minlength=self.ids.size)
        return out

    def loss(self, sse: np.ndarray) -> np.ndarray:
        return sse @ self.w2


def paired_t(before: np.ndarray, after: np.ndarray) -> float:
    """t-statistic of the mean of before - after over blocks (positive: after is better)."""
    d = np.asarray(before, dtype=float) - np.asarray(after, dtype=float)
    if d.size < 2:
        return 0.0
    sd = float(np.std(d, ddof=1))
    mean = float(np.mean(d))
    if sd <= 1e-300:
        return math.copysign(1e6, mean) if mean != 0 else 0.0
    return mean / (sd / math.sqrt(d.size))


def gain_stat(before: np.ndarray, after: np.ndarray) -> float:
    """Evidence that ``after`` beats ``before`` over held-out blocks: the larger of the paired t of
    the block losses and the paired t of their log ratios (robust when gains scale with the signal,
    e.g. a gain error that shows only in the blocks with large currents)."""
    t = paired_t(before, after)
    b, a = np.asarray(before, dtype=float), np.asarray(after, dtype=float)
    if np.all(b > 0) and np.all(a > 0):
        t = max(t, paired_t(np.log(b), np.log(a)))
    return t


def excess(loss: float, floor: float) -> float:
    """The part of a held-out loss above the noise floor (at least 2 % of the loss)."""
    return max(loss - floor, 0.02 * loss, 1e-300)

