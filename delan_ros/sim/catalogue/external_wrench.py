"""``external_wrench``: tau_motor -= J(q)^T F, F the recorded environment wrench (no parameter)."""

from __future__ import annotations

import numpy as np

from delan_ros.sim.catalogue.base import Effect, TermInputs
from delan_ros.sim.catalogue.base import EffectParams


def external_wrench(robot, q: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """Motor torque term -J(q)^T F [N m] of an environment wrench F on the flange (N, 6), tool0."""
    return -robot.wrench_torque_batch(np.atleast_2d(q), np.atleast_2d(wrench))


class ExternalWrench(Effect):
    name = "external_wrench"
    per_joint = False
    fit = "given"
    wrench_term = True
    lookalikes = ("payload", "gravity_tilt")

    def torque(self, x: TermInputs, p: EffectParams) -> np.ndarray:
        if x.wrench is None:
            raise ValueError("effect 'external_wrench' needs the wrench (N, 6)")
        return external_wrench(x.robot, x.q, x.wrench)

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        if ctx.data.wrench is None:
            raise ValueError("external_wrench needs a recorded wrench")
        return external_wrench(ctx.robot, ctx.data.q, ctx.data.wrench)[:, :, None]

    def report(self, ctx, fit, mask):
        return {}

    def merge(self, base, delta):
        return {}
