"""Is there motion enough in training data to identify a model? ``delan train`` refuses data of an
arm that stands still (its currents are constant: a validation R² of -5.9e11 says nothing) and
marks a model whose data leaves some joints still."""

from __future__ import annotations

from typing import Sequence

import numpy as np

#: a joint moves when its 95th-percentile speed and its position range reach these
MIN_SPEED_RAD_S = 0.05
MIN_RANGE_RAD = 0.05


def joint_motion(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per joint: the 95th percentile of |qd| [rad/s] and the range of q [rad]."""
    if q.shape[0] == 0:
        return np.zeros(q.shape[1]), np.zeros(q.shape[1])
    return np.percentile(np.abs(qd), 95, axis=0), np.ptp(q, axis=0)


def check_excitation(q: np.ndarray, qd: np.ndarray, joint_names: Sequence[str]) -> str | None:
    """None when every joint moves; a warning naming the joints that do not (their currents are
    not identified, their R² means nothing).

    Raises:
        ValueError: no joint moves (the arm stands still): nothing can be identified.
    """
    speed, span = joint_motion(np.asarray(q, dtype=float), np.asarray(qd, dtype=float))
    moving = (speed >= MIN_SPEED_RAD_S) & (span >= MIN_RANGE_RAD)
    if not moving.any():
        raise ValueError(
            f"the arm barely moves in the training data (largest joint speed {speed.max():.3g} "
            f"rad/s, largest range {span.max():.3g} rad; a joint needs {MIN_SPEED_RAD_S} rad/s and "
            f"{MIN_RANGE_RAD} rad): a model cannot be identified from it; record an excitation "
            "run (delan excite)")
    if moving.all():
        return None
    still = [name for name, m in zip(joint_names, moving) if not m]
    return (f"{len(still)} joint(s) barely move in the training data ({', '.join(still)}): their "
            "currents are not identified and their validation R² means nothing")
