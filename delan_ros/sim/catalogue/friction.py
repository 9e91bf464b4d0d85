"""What the friction effects share: their plausible range (friction levels are >= 0)."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np


def negative_levels(effect: str, p: Mapping[str, Any], keys: tuple[str, ...], joints: list[int]
                    ) -> list[str]:
    """Problems for friction levels below zero on ``joints`` (friction never drives a joint)."""
    out = []
    for key in keys:
        values = np.asarray(p[key], dtype=float)
        bad = [j for j in joints if values[j] < 0]
        if bad:
            out.append(f"{effect}.{key} < 0 on joints {bad} "
                       f"({', '.join(f'{values[j]:.3g}' for j in bad)}): friction cannot drive a joint")
    return out
