"""Confidence of an accepted effect against its look-alikes."""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import numpy as np

from delan_ros.diagnose.lookalikes import lookalikes, nested_in, pairs_with
from delan_ros.diagnose.scoring import Candidate, paired_t
from delan_ros.sim.catalogue import Catalogue


def phi(z: float) -> float:
    """Standard normal CDF."""
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))


def lookalike_confidence(catalogue: Catalogue, best: Candidate, cands: Mapping[str, Candidate],
                         t_crit: float, better: Callable[[Candidate, Candidate], tuple[bool, float]]
                         ) -> tuple[float, list[dict[str, Any]]]:
    """Probability-like confidence that ``best`` (not a look-alike) explains the gain, and its
    alternatives (each look-alike's held-out gain and z against ``best``).

    ``better(a, b)`` is the selection's acceptance test of ``b`` against ``a``: (accepted, t).
    """
    conf = phi(best.t_stat - t_crit) if best.t_stat < 1e5 else 1.0
    alternatives = []
    others = list(lookalikes(catalogue, best.name)) + pairs_with(catalogue, best.name)
    for other in others:
        cand = cands.get(other)
        if cand is None:
            continue
        z = paired_t(cand.block_loss, best.block_loss)
        alternatives.append({"effect": other, "heldout_gain": round(cand.gain, 6),
                             "z": round(float(np.clip(z, -1e3, 1e3)), 3),
                             "valid": bool(cand.valid)})
        if not cand.valid:  # not significant anywhere, or excluded (a Stribeck with s <= c)
            continue
        if nested_in(catalogue, best.name, other):  # best is the simpler one: the richer one not better
            p = phi(t_crit - better(best, cand)[1])
        elif nested_in(catalogue, other, best.name):  # best is the richer one: better than the simpler
            p = phi(better(cand, best)[1] - t_crit)
        else:
            p = phi(z)
        conf = min(conf, p)
    return float(conf), alternatives
