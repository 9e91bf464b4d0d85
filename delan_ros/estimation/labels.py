"""Are the measured currents labelled with the right joints? A check against the model (no ROS).

A publisher that reorders the joint names of ``/motor_currents`` but not the values (or the other way
round) from its first message on leaves no jump to see: by name, every joint then gets another
joint's current. Over each window of ``samples`` the squared error between every measured joint i and
every predicted joint j is summed (a 6 x 6 table); when some permutation of the joints explains the
measurements at least ``ratio`` times better than the names do, the currents look mislabelled and
:attr:`LabelCheck.warning` says which values fit which joints (None again once a window fits by
name; the estimator pauses collision detection meanwhile). A model that predicts the currents
poorly (the bare nominal model) still fits its own joints far better than a shoulder's gravity
current fits a wrist, so such a model does not trigger it.
"""

from __future__ import annotations

from itertools import permutations
from typing import Sequence

import numpy as np


class LabelCheck:
    """Windowed joint-label test of measured vs predicted currents (see the module docstring)."""

    def __init__(self, joint_names: Sequence[str], samples: int = 250, ratio: float = 4.0) -> None:
        self.joint_names = tuple(joint_names)
        n = len(self.joint_names)
        self.samples, self.ratio = int(samples), float(ratio)
        self._perms = np.array(list(permutations(range(n))), dtype=np.intp)  # 720 for 6 joints
        self._cost = np.zeros((n, n))
        self._n = 0
        self.warning: str | None = None

    def update(self, measured: np.ndarray, predicted: np.ndarray, source: str = "") -> None:
        """Add samples (6,) or (N, 6) of measured and predicted current [A]."""
        if self.samples <= 0:
            return
        m, p = np.atleast_2d(measured), np.atleast_2d(predicted)
        self._cost += ((m[:, :, None] - p[:, None, :]) ** 2).sum(axis=0)
        self._n += m.shape[0]
        if self._n >= self.samples:
            self._judge(source)
            self._cost[:] = 0.0
            self._n = 0

    def _judge(self, source: str) -> None:
        n = self._cost.shape[0]
        by_name = float(np.trace(self._cost))
        costs = self._cost[self._perms, np.arange(n)].sum(axis=1)  # perm[j]: measured for joint j
        best = int(np.argmin(costs))
        perm = self._perms[best]
        if costs[best] * self.ratio >= by_name or np.all(perm == np.arange(n)):
            self.warning = None
            return
        pairs = ", ".join(f"{self.joint_names[int(perm[j])]} -> {self.joint_names[j]}"
                          for j in range(n) if perm[j] != j)
        where = f" ({source})" if source else ""
        self.warning = (f"measured currents{where} look mislabelled: by their names they fit the "
                        f"model {by_name / max(costs[best], 1e-12):.0f} x worse than with the values "
                        f"named {pairs}; are the names reordered without the values?")
