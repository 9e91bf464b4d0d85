"""The arrays a diagnosis works on, the held-out split (contiguous blocks) and the noise floor."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from delan_ros.robot.params import RobotParams

LOG = logging.getLogger(__name__)


@dataclass
class DiagnoseData:
    """Measured samples of one robot, possibly from several recordings (joints in CONTRACT order).

    Attributes:
        q, qd, qdd: (N, dof) joint positions [rad], velocities [rad/s], accelerations [rad/s^2].
        current: (N, dof) measured motor currents [A].
        wrench: (N, 6) environment wrench on the flange (tool0) [N, N m], or None when not recorded.
        stamps: (N,) int64 [ns], strictly increasing inside each trajectory.
        trajectory: (N,) int index of the source recording of each sample.
        sources: names of the source recordings.
        rate_hz: nominal sample rate [Hz].
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    current: np.ndarray
    stamps: np.ndarray
    trajectory: np.ndarray
    wrench: np.ndarray | None = None
    sources: list[str] = field(default_factory=list)
    rate_hz: float = float("nan")

    def __post_init__(self) -> None:
        n, dof = np.shape(self.q)[0], np.shape(self.q)[-1]  # the robot's joints: the columns of q
        for name in ("q", "qd", "qdd", "current") + (("wrench",) if self.wrench is not None else ()):
            value = np.asarray(getattr(self, name), dtype=float)
            width = 6 if name == "wrench" else dof  # a wrench has 6 components whatever the arm
            if value.shape != (n, width):
                raise ValueError(f"{name} has shape {value.shape}, expected ({n}, {width})")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name} contains NaN or inf")
            setattr(self, name, value)
        self.stamps = np.asarray(self.stamps, dtype=np.int64).reshape(-1)
        self.trajectory = np.asarray(self.trajectory, dtype=int).reshape(-1)
        if self.stamps.shape != (n,) or self.trajectory.shape != (n,):
            raise ValueError(f"stamps and trajectory must have shape ({n},)")
        if n < 50:
            raise ValueError(f"too few samples to diagnose: {n} (need at least 50)")
        for idx in self.segments():
            if idx.size < 2 or np.any(np.diff(self.stamps[idx]) <= 0):
                raise ValueError("stamps must be strictly increasing inside each trajectory "
                                 "(and each trajectory needs 2 samples)")

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def has_wrench(self) -> bool:
        return self.wrench is not None

    def segments(self) -> list[np.ndarray]:
        """Sample indices of each trajectory (contiguous runs of one trajectory id)."""
        cuts = np.flatnonzero(np.diff(self.trajectory) != 0) + 1
        return np.split(np.arange(len(self)), cuts)


def from_dataset(ds: Any) -> DiagnoseData:
    """Build :class:`DiagnoseData` from a ``delan_ros.data.datasets.Dataset`` (qdd from the dataset).

    Stamps come from ``ds.t`` (seconds since each trajectory's start) when the dataset has it, else
    they are synthesised per trajectory from ``ds.rate_hz`` (uniform sampling).
    """
    n = ds.q.shape[0]
    traj = np.asarray(getattr(ds, "trajectory", np.zeros(n, dtype=int)), dtype=int)
    t = np.asarray(getattr(ds, "t", np.zeros(0)), dtype=float)
    stamps = np.round(t * 1e9).astype(np.int64) if t.shape == (n,) else None
    rate = float(getattr(ds, "rate_hz", float("nan")))
    if stamps is None:
        if not rate > 0:
            raise ValueError("dataset has neither stamps nor a valid rate_hz")
        stamps = np.zeros(n, dtype=np.int64)
        for idx in np.split(np.arange(n), np.flatnonzero(np.diff(traj) != 0) + 1):
            stamps[idx] = np.round(np.arange(idx.size) * 1e9 / rate).astype(np.int64)
    wrench = ds.wrench if getattr(ds, "has_wrench", ds.wrench is not None) else None
    return DiagnoseData(q=ds.q, qd=ds.qd, qdd=ds.qdd, current=ds.current, stamps=stamps,
                        trajectory=traj, wrench=wrench,
                        sources=[str(s) for s in getattr(ds, "sources", [])], rate_hz=rate)


def load_diagnose_data(paths: Sequence[str | Path], robot: RobotParams | str,
                       topics: Mapping[str, str] | None = None, frames: Any = None
                       ) -> DiagnoseData:
    """Load bags (or the CSVs of shared/data, through the importer) with ``load_dataset``
    (``frames``: how the wrench's frame_id is read)."""
    from delan_ros.data.datasets import load_dataset

    return from_dataset(load_dataset([Path(p) for p in paths], robot, kinematics=False,
                                     topics=topics, frames=frames))


@dataclass(frozen=True)
class Split:
    """Fit part and held-out part of the samples (contiguous blocks, never random samples).

    Attributes:
        train, test: (N,) boolean masks.
        block: (N,) block id of each sample (-1 for none); the held-out blocks are the units of the
            significance tests.
    """

    train: np.ndarray
    test: np.ndarray
    block: np.ndarray

    def test_blocks(self) -> np.ndarray:
        """Ids of the held-out blocks."""
        return np.unique(self.block[self.test])


def block_split(data: DiagnoseData, block_len: int | None = None, test_every: int = 3) -> Split:
    """Cut each trajectory into contiguous blocks; every ``test_every``-th block is held out.

    Args:
        data: the samples.
        block_len: samples per block (default: N / 60, clipped to [50, 400]).
        test_every: one block in this many is held out (the middle one of each group).
    Returns:
        :class:`Split` (about 1/test_every of the samples held out, whole blocks only).
    """
    n = len(data)
    if block_len is None:
        block_len = int(np.clip(n // 60, 50, 400))
    block = np.full(n, -1, dtype=int)
    test = np.zeros(n, dtype=bool)
    next_id = 0
    for idx in data.segments():
        nb = max(1, idx.size // block_len)
        ids = np.minimum(np.arange(idx.size) * nb // idx.size, nb - 1)
        block[idx] = ids + next_id
        if nb >= test_every:
            test[idx] = (ids % test_every) == (test_every // 2)
        elif nb >= 2:
            test[idx] = ids == nb - 1
        next_id += nb
    if not test.any() or test.all():
        raise ValueError(f"cannot hold out whole blocks of {block_len} samples from {n} samples")
    return Split(train=~test, test=test, block=block)


def noise_floor(data: DiagnoseData) -> np.ndarray:
    """Per-joint white-noise variance [A^2] of the measured current (second-difference estimate).

    For white noise e, var(e_k - (e_{k-1} + e_{k+1}) / 2) = 1.5 var(e); smooth signal content
    cancels to second order, so this is a floor the model cannot beat.
    """
    parts = []
    for idx in data.segments():
        i = data.current[idx]
        if i.shape[0] >= 3:
            parts.append(i[1:-1] - 0.5 * (i[:-2] + i[2:]))
    diff = np.concatenate(parts) if parts else np.zeros((1, data.current.shape[1]))
    return np.mean(diff ** 2, axis=0) / 1.5
