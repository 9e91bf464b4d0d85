"""The datasets of the cells: simulated runs (``delan simulate``'s recipe, in memory) and real splits.

A data spec is a plain JSON-able dict (it is part of a cell's cache key). Datasets are built once per
worker process (``lru_cache``) since many cells share them.
"""

from __future__ import annotations

import json
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from delan_ros.data.datasets import Dataset, dataset_from_recordings, load_dataset, standard_split
from delan_ros.sim.forces import ForceSignal, make_scenario
from delan_ros.sim.motor import NoiseModel
from delan_ros.sim.simulate import SimConfig, Simulator
from delan_ros.sim.trajectories import Trajectory, random_trajectory

# the simulated plants are off the nominal model the "ours" variant uses as its prior: the
# "realistic" preset (paper friction, rotor inertia, current offset, noise) and a payload
PLANT_EFFECTS: dict[str, dict[str, Any]] = {"payload": {"mass": 0.5, "com": [0.03, 0.0, 0.05]}}
REAL_TEST_SPLIT = "test_same"


def shared_root() -> Path | None:
    """``$DELAN_SHARED`` or ``../shared`` beside the repository; None when absent."""
    env = os.environ.get("DELAN_SHARED")
    root = Path(env) if env else Path(__file__).resolve().parents[3] / "shared"
    return root if (root / "data" / "ur10e_real").is_dir() else None


def sim_spec(robot: str, *, trajectories: int, duration: float, rate_hz: float, seed: int,
             scenario: str = "none", magnitude: float = 1.0, preset: str = "realistic",
             plant: bool = True, noise: bool = True) -> dict[str, Any]:
    """Spec of a simulated dataset (``plant``: add :data:`PLANT_EFFECTS`; ``noise``: the preset's sensor noise)."""
    return {"source": "sim", "robot": robot, "trajectories": int(trajectories),
            "duration": float(duration), "rate_hz": float(rate_hz),
            "sim_rate_hz": float(max(rate_hz, 500.0)) if 500.0 % rate_hz == 0 else float(rate_hz),
            "seed": int(seed), "scenario": scenario, "magnitude": float(magnitude), "preset": preset,
            "effects": PLANT_EFFECTS if plant else {}, "noise": bool(noise)}


def real_spec(split: str, *, resample_hz: float | None, max_files: int | None) -> dict[str, Any]:
    """Spec of a standard split of shared/data/ur10e_real (the first ``max_files`` files)."""
    return {"source": "real", "robot": "ur10e", "split": split, "resample_hz": resample_hz,
            "max_files": max_files}


def _sim_config(spec: dict[str, Any]) -> SimConfig:
    return SimConfig(robot=spec["robot"], trajectories=spec["trajectories"], duration=spec["duration"],
                     trajectory=spec.get("trajectory", "eq23"),  # the paper's Eq. 23 moves
                     rate_hz=spec["rate_hz"], sim_rate_hz=spec["sim_rate_hz"],
                     scenario=spec["scenario"], magnitude=spec["magnitude"], preset=spec["preset"],
                     effects=spec["effects"], seed=spec["seed"],
                     noise=None if spec.get("noise", True) else NoiseModel())


@lru_cache(maxsize=16)  # most datasets a quick run needs (about 20 with the tests) stay built in a worker
def _load(key: str) -> Dataset:
    spec = json.loads(key)
    if spec["source"] == "sim":
        sim = Simulator(_sim_config(spec))
        recs = [sim.recording(i)[0] for i in range(spec["trajectories"])]
        return dataset_from_recordings(recs, robot=spec["robot"])
    root = shared_root()
    if root is None:
        raise FileNotFoundError("../shared/data/ur10e_real is not present")
    files = standard_split(spec["split"], root)[:spec["max_files"]]
    return load_dataset(files, "ur10e", resample_hz=spec["resample_hz"])


def load(spec: dict[str, Any]) -> Dataset:
    """The dataset of a spec (built once per process)."""
    return _load(json.dumps(spec, sort_keys=True))


def plan(spec: dict[str, Any], index: int) -> tuple[Trajectory, ForceSignal]:
    """Desired trajectory and force of recording ``index`` of a simulated spec (the simulator's draws)."""
    cfg = _sim_config(spec)
    sim = Simulator(cfg)
    traj_rng, force_rng, _ = (np.random.default_rng(s) for s in
                              np.random.SeedSequence([cfg.seed, index]).spawn(3))
    traj = random_trajectory(cfg.trajectory, sim.robot.params, cfg.duration, traj_rng,
                             position_fraction=cfg.position_fraction,
                             velocity_fraction=cfg.velocity_fraction)
    return traj, make_scenario(cfg.scenario, force_rng, cfg.duration, cfg.magnitude)


def plant_effects(spec: dict[str, Any]) -> dict[str, Any]:
    """Catalogue effects of a simulated spec's plant that act in closed loop (not the sensor ones)."""
    sim = Simulator(_sim_config(spec))
    effects = sim.effects.to_dict()
    return {k: v for k, v in effects.items()
            if k not in ("external_wrench", "current_offset", "time_delay")}
