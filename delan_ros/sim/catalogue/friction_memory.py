"""``friction_memory``: Coulomb friction with memory (Dahl), integrated along the joint's path.

dF/dq = (c / x0) (1 - F sign(dq) / c): F tends to +-c over about x0 of travel after a reversal and
keeps its value while the joint stands still (a holding current that depends on the direction the
joint arrived from). Parameters ``c`` [N m] and ``x0`` [rad] per joint (CONTRACT section 6). Over
one step of constant direction s the equation integrates exactly:
F <- s c + (F - s c) exp(-|dq| / x0), so F needs the samples in order (one trajectory from F = 0).
"""

from __future__ import annotations

import numpy as np

from delan_ros.sim.catalogue.base import Effect, ParamSpec, TermInputs
from delan_ros.sim.catalogue.base import EffectParams
from delan_ros.sim.catalogue.friction import negative_levels

X0_RANGE = (2e-4, 0.2)  # [rad] plausible (and searched) Dahl lengths
CHUNK = 600.0  # travel [x0] integrated at once (exp(600) is far from float64 overflow)
CLIP = 50.0  # a step of more travel [x0] forgets the past entirely (exp(-50) = 0)


def _unit_path(dq: np.ndarray, x0: float, z0: float) -> np.ndarray:
    """z = F / c along one joint's steps dq (M,), from z0: (M + 1,) values, vectorised in chunks.

    z[k + 1] = a_k z[k] + s_k (1 - a_k), a_k = exp(-|dq_k| / x0): inside a chunk with travel
    U (in x0), z[n] = exp(-U[n]) (z[start] + cumsum(b_k exp(U[k + 1]))).
    """
    u = np.minimum(np.abs(dq) / x0, CLIP)
    b = np.sign(dq) * (1.0 - np.exp(-u))
    big_u = np.concatenate([[0.0], np.cumsum(u)])
    z = np.empty(dq.size + 1)
    z[0] = z0
    start = 0
    while start < dq.size:
        end = max(int(np.searchsorted(big_u, big_u[start] + CHUNK, side="right")) - 1, start + 1)
        end = min(end, dq.size)
        rel = big_u[start + 1:end + 1] - big_u[start]
        z[start + 1:end + 1] = np.exp(-rel) * (z[start] + np.cumsum(b[start:end] * np.exp(rel)))
        start = end
    return z


def friction_memory(q: np.ndarray, c: np.ndarray, x0: np.ndarray,
                    f0: np.ndarray | None = None) -> np.ndarray:
    """Dahl friction torque (N, 6) [N m] along the positions q (N, 6) [rad] in sample order.

    Args:
        q: joint positions of one trajectory, in order.
        c: (6,) levels [N m] (>= 0); x0: (6,) lengths [rad] (> 0).
        f0: (6,) torque at the first sample (default 0).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    c = np.broadcast_to(np.asarray(c, dtype=float), (q.shape[1],))
    x0 = np.broadcast_to(np.asarray(x0, dtype=float), (q.shape[1],))
    f0 = np.zeros(q.shape[1]) if f0 is None else np.asarray(f0, dtype=float)
    out = np.zeros_like(q)
    if q.shape[0] == 0:
        return out
    dq = np.diff(q, axis=0)
    for j in range(q.shape[1]):
        if c[j] != 0.0:
            out[:, j] = c[j] * _unit_path(dq[:, j], float(x0[j]), float(f0[j] / c[j]))
    return out


def dahl_step(f: np.ndarray, dq: np.ndarray, c: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """F (6,) after one step dq (6,) of the joints (exact for a step of constant direction)."""
    s = np.sign(dq)
    return np.where(s == 0, f, s * c + (f - s * c) * np.exp(-np.abs(dq) / x0))


class FrictionMemory(Effect):
    name = "friction_memory"
    nonnegative = True
    params = (ParamSpec("c", "joint", "N m"), ParamSpec("x0", "joint", "rad"))
    friction = True
    stateful = True
    search = "x0"
    search_range = X0_RANGE
    search_default = 0.01
    search_quantum = 0.03  # x0 to 3 %: the path integral is built once per value
    # at standstill Coulomb's tanh(qd / 0.01) is 0 while memory holds +-c; on motion without rests
    # they look alike, and the plainer Coulomb is kept unless memory is significantly better
    lookalikes = ("coulomb_friction", "stribeck", "asymmetric_coulomb", "current_offset")
    plainer = ("coulomb_friction",)

    def check(self, p: EffectParams) -> None:
        if not np.all(np.asarray(p["x0"]) > 0):
            raise ValueError(f"effect 'friction_memory': x0 must be > 0 on every joint, got {p['x0']}")

    def torque(self, x: TermInputs, p: EffectParams) -> np.ndarray:
        if x.state is not None and self.name in x.state:
            return np.broadcast_to(x.state[self.name], np.shape(x.qd)).copy()
        return friction_memory(x.q, p["c"], p["x0"])

    def start_state(self, p: EffectParams) -> np.ndarray:
        return np.zeros_like(p["c"])

    def advance(self, state, q_from, q_to, p) -> np.ndarray:
        return dahl_step(state, np.asarray(q_to) - np.asarray(q_from), p["c"], p["x0"])

    def path_state(self, state, q_from, q, p) -> np.ndarray:
        """F (N, dof) along the rows of q, continuing from F = ``state`` at ``q_from`` (the one
        integral, :func:`friction_memory`; :func:`dahl_step` for a single streamed sample)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q_from is None:
            return friction_memory(q, p["c"], p["x0"])
        if q.shape[0] == 1:
            return dahl_step(np.asarray(state, dtype=float), q[0] - q_from, p["c"], p["x0"])[None]
        return friction_memory(np.vstack([q_from, q]), p["c"], p["x0"], f0=state)[1:]

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        """F at c = 1 (N, dof, 1) with the Dahl lengths ``nonlinear`` (one per joint, or one for
        all); each joint's column is built once per length (the diagnosis searches them per joint)."""
        if nonlinear is None:
            raise ValueError("friction_memory columns need x0")
        q = ctx.data.q
        x0 = np.broadcast_to(np.asarray(nonlinear, dtype=float), q.shape[1:])
        out = np.zeros((q.shape[0], q.shape[1], 1))
        for j in range(q.shape[1]):
            out[:, j, 0] = ctx.cached((("friction_memory", j), round(float(x0[j]), 12)),
                                      lambda: self._unit_column(ctx, j, float(x0[j])), keep=48)
        return out

    @staticmethod
    def _unit_column(ctx, j: int, x0: float) -> np.ndarray:
        q = ctx.data.q[:, j]
        out = np.zeros(q.shape[0])
        for idx in ctx.data.segments():  # F = 0 at the start of each recording
            out[idx] = _unit_path(np.diff(q[idx]), x0, 0.0)
        return out

    def report(self, ctx, fit, mask):
        th = fit.theta[self.name]
        x0 = np.broadcast_to(np.asarray(fit.searched[self.name], dtype=float), th.shape[:1]).copy()
        return {"c": np.where(mask, th[:, 0], 0.0), "x0": x0}

    def search_kept(self, base) -> np.ndarray:
        """A base model's x0 is kept where it holds memory friction (c > 0); searched elsewhere."""
        return np.asarray(base["c"], dtype=float) > 0

    def merge(self, base, delta):
        """Levels add; x0 is the base's where the base holds memory friction, else the change's."""
        return {"c": base["c"] + delta["c"],
                "x0": np.where(self.search_kept(base), base["x0"], delta["x0"])}

    def plausible(self, p, joints, robot) -> list[str]:
        out = negative_levels(self.name, p, ("c",), joints)
        x0 = np.asarray(p["x0"], dtype=float)
        bad = [j for j in joints if not X0_RANGE[0] * 0.999 <= x0[j] <= X0_RANGE[1] * 1.001]
        if bad:
            out.append(f"friction_memory.x0 outside {X0_RANGE} rad on joints {bad}")
        return out
