"""Open-loop simulation runs: trajectories + force scenario + effects + noise -> bags and a truth JSON.

One run = ``trajectories`` recordings, each drawn from its own random stream
(``SeedSequence([seed, index])``), so a recording depends only on the seed, its index and the
configuration (same seed, same bytes). Per recording: an analytic trajectory sampled at the simulation
rate, the scenario's wrench in tool0, currents from :func:`delan_ros.sim.effects.apply_effects`
(``external_wrench`` is active whenever the scenario is not ``none``), sensor noise, then plain
decimation to the output rate.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from delan_ros.data.frames import matrix_to_quaternion
from delan_ros.data.outputs import write_text_atomic
from delan_ros.data.recording import Recording
from delan_ros.robot.model import RobotModel, load_robot
from delan_ros.sim.effects import Effects, EffectsLike, as_effects, motor_response
from delan_ros.sim.forces import SCENARIOS, make_scenario, wrench_tool0
from delan_ros.sim.motor import NoiseModel, downsample, preset
from delan_ros.sim.trajectories import (TRAJECTORY_KINDS, Fourier, PointToPoint, RestToRest,
                                        random_trajectory, sample_times)

LOG = logging.getLogger(__name__)

START_NS = 1_700_000_000 * 10**9  # fixed epoch of simulated stamps (deterministic output)
FORMATS = ("mcap", "rosbag2-mcap", "rosbag2-sqlite3")
TRUTH_FILE = "truth.json"


@dataclass
class SimConfig:
    """What to simulate (every field goes into the truth JSON).

    Attributes:
        robot: a robot type of ``KNOWN_ROBOTS`` or a params YAML path.
        trajectories: number of recordings; duration: seconds each.
        rate_hz: output rate (None: the robot's RTDE rate, 500 Hz e-Series / 125 Hz CB3).
        sim_rate_hz: internal rate, an integer multiple of rate_hz (None: rate_hz).
        trajectory: ``ptp`` (rest-to-rest moves with dwells of 0.3-2 s, some joints holding while
            others move), ``fourier`` or ``eq23`` (one paper Eq. 23 move per recording).
        scenario: force scenario (:data:`delan_ros.sim.forces.SCENARIOS`); magnitude: its scale.
        preset: ``ideal`` or ``realistic`` (effects + noise); effects: extra / overriding effects.
        noise: sensor noise overriding the preset's (None: the preset's).
        seed: random seed. truth_extras: also store true qdd and motor torque as /rtde/sim_* topics.
        position_fraction, velocity_fraction: share of the joint limits the trajectories use.
    """

    robot: str = "ur10e"
    trajectories: int = 1
    duration: float = 8.0
    rate_hz: float | None = None
    sim_rate_hz: float | None = None
    trajectory: str = "ptp"
    scenario: str = "none"
    magnitude: float = 1.0
    preset: str = "ideal"
    effects: EffectsLike = field(default_factory=Effects.none)
    noise: NoiseModel | None = None
    seed: int = 0
    truth_extras: bool = False
    position_fraction: float = 0.5
    velocity_fraction: float = 0.5

    def __post_init__(self) -> None:
        self.effects = as_effects(self.effects)  # validated once, here
        self.validate()

    def validate(self) -> None:
        """Raise ValueError on an unusable configuration."""
        if self.trajectories < 1:
            raise ValueError(f"trajectories must be >= 1, got {self.trajectories}")
        if not self.duration > 0:
            raise ValueError(f"duration must be > 0, got {self.duration}")
        if self.trajectory not in TRAJECTORY_KINDS:
            raise ValueError(f"unknown trajectory kind '{self.trajectory}': expected one of "
                             f"{', '.join(TRAJECTORY_KINDS)}")
        if self.scenario not in SCENARIOS:
            raise ValueError(f"unknown force scenario '{self.scenario}': expected one of "
                             f"{', '.join(SCENARIOS)}")
        for rate in (self.rate_hz, self.sim_rate_hz):
            if rate is not None and not rate > 0:
                raise ValueError(f"rates must be > 0, got {rate}")


def _trajectory_dict(traj: PointToPoint | RestToRest | Fourier) -> dict[str, Any]:
    if isinstance(traj, PointToPoint):
        return {"kind": "eq23", "q0": traj.q0.tolist(), "qf": traj.qf.tolist(), "duration_s": traj.duration}
    if isinstance(traj, RestToRest):
        return {"kind": "ptp", "knots_s": traj.knots.tolist(), "goals": traj.goals.tolist()}
    return {"kind": "fourier", "q_center": traj.q_center.tolist(), "a": traj.a.tolist(),
            "b": traj.b.tolist(), "base_hz": traj.base_hz}


def arm_recording(robot: RobotModel, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                  effects: Effects, noise: NoiseModel, rng: np.random.Generator, *,
                  force_base: np.ndarray | None = None, truth_extras: bool = False,
                  meta: dict[str, Any] | None = None) -> Recording:
    """The recording of a simulated arm moving along (q, qd, qdd) at times t [s] (from START_NS).

    Currents from :func:`motor_response`, TCP pose and twist of tool0, the
    wrench of ``force_base`` (N, 3) [N] on the flange if given, then sensor noise drawn from ``rng``.
    """
    stamps = START_NS + np.round(t * 1e9).astype(np.int64)
    tool0 = robot.pose_batch(q)
    pos, rot = tool0.position, tool0.rotation
    wrench = wrench_tool0(force_base, rot) if force_base is not None else None
    response = motor_response(robot, q, qd, qdd, effects, wrench=wrench, stamps=stamps)
    current, tau = response.current, response.tau
    twist = np.einsum("nij,nj->ni", robot.jacobian_batch(q), qd)
    quat = matrix_to_quaternion(rot)  # [x, y, z, w], w >= 0
    extras = {"sim_qdd": qdd, "sim_torque": tau} if truth_extras else {}
    rec = Recording(stamps=stamps, q=q, qd=qd, current=current, wrench=wrench,
                    tcp_pose=np.concatenate([pos, quat], axis=1), tcp_twist=twist,
                    joint_names=tuple(robot.joint_names), extras=extras, meta=dict(meta or {}),
                    bag_metadata={"robot": robot.name})  # written into the bag: its robot type
    return rec if noise.is_zero else noise.apply(rec, rng)


class Simulator:
    """Draws and computes the recordings of one :class:`SimConfig`."""

    def __init__(self, config: SimConfig, robot: RobotModel | None = None) -> None:
        config.validate()
        self.config = config
        self.robot = robot if robot is not None else load_robot(config.robot)
        self.rate_hz = float(config.rate_hz or self.robot.params.rtde_rate_hz)
        self.sim_rate_hz = float(config.sim_rate_hz or self.rate_hz)
        if abs(self.sim_rate_hz / self.rate_hz - round(self.sim_rate_hz / self.rate_hz)) > 1e-9 \
                or self.sim_rate_hz < self.rate_hz:
            raise ValueError(f"sim rate {self.sim_rate_hz:g} Hz must be an integer multiple of the "
                             f"output rate {self.rate_hz:g} Hz")
        base = preset(config.preset, self.robot.params.gear_ratio)
        dof = self.robot.dof  # per-joint parameters: one per joint of the robot simulated
        given = as_effects(config.effects, dof=dof)
        effects = Effects.from_dict(base.effects, given.catalogue, dof=dof).union(given)
        if config.scenario != "none":  # the wrench terms of the catalogue act
            effects = effects.union(Effects.from_dict(
                {comp.name: {} for comp in given.catalogue.wrench_terms()}, given.catalogue, dof=dof))
        self.effects = effects
        self.noise = config.noise if config.noise is not None else base.noise

    def recording(self, index: int) -> tuple[Recording, dict[str, Any]]:
        """Recording ``index`` of the run and its truth entry (trajectory and force parameters)."""
        cfg, robot = self.config, self.robot
        traj_rng, force_rng, noise_rng = (np.random.default_rng(s) for s in
                                          np.random.SeedSequence([cfg.seed, index]).spawn(3))
        traj = random_trajectory(cfg.trajectory, robot.params, cfg.duration, traj_rng,
                                 position_fraction=cfg.position_fraction,
                                 velocity_fraction=cfg.velocity_fraction)
        t = sample_times(cfg.duration, self.sim_rate_hz)
        q, qd, qdd = traj.evaluate(t)
        signal = make_scenario(cfg.scenario, force_rng, cfg.duration, cfg.magnitude)
        force = signal.force_base(t) if cfg.scenario != "none" else None
        rec = arm_recording(robot, t, q, qd, qdd, self.effects, self.noise, noise_rng,
                            force_base=force, truth_extras=cfg.truth_extras,
                            meta={"source": "delan simulate", "robot": robot.name, "index": index})
        rec = downsample(rec, self.rate_hz)
        truth = {"index": index, "samples": len(rec), "trajectory": _trajectory_dict(traj),
                 "force": {"scenario": signal.name, **signal.params}}
        return rec, truth

    def truth(self, entries: Iterable[dict[str, Any]]) -> dict[str, Any]:
        """The truth document of the run: configuration, effects, noise, per-recording draws."""
        cfg = asdict(self.config)
        cfg["noise"] = None if self.config.noise is None else self.config.noise.to_dict()
        cfg["effects"] = as_effects(self.config.effects).to_dict()
        params = self.robot.params
        return {"robot": self.robot.name, "config": cfg, "rate_hz": self.rate_hz,
                "sim_rate_hz": self.sim_rate_hz, "effects": self.effects.to_dict(),
                "noise": self.noise.to_dict(), "nominal_drive_gain": params.drive_gain.tolist(),
                "gear_ratio": params.gear_ratio.tolist(), "recordings": list(entries)}


def bag_name(robot: str, scenario: str, index: int, fmt: str) -> str:
    """File / directory name of recording ``index``."""
    stem = f"{robot}_{scenario}_{index:03d}"
    return stem + ".mcap" if fmt == "mcap" else stem


def simulate(config: SimConfig, out_dir: str | Path, *, fmt: str = "mcap",
             progress: bool = False, compress: bool = False, robot: RobotModel | None = None) -> list[Path]:
    """Write the run's bags and ``truth.json`` into ``out_dir``; return the bag paths.

    Args:
        config: what to simulate.
        out_dir: output folder (created).
        fmt: ``mcap`` (bare .mcap files), ``rosbag2-mcap`` or ``rosbag2-sqlite3`` (directories).
        progress: show a tqdm progress bar (stderr).
        compress: zstd-compress the MCAP chunks (about 3x smaller).
        robot: the model of ``config.robot`` (resolved at the edge; None: loaded here).
    """
    from delan_ros.data.bags import write_recording

    if fmt not in FORMATS:
        raise ValueError(f"unknown bag format '{fmt}': expected one of {', '.join(FORMATS)}")
    sim = Simulator(config, robot)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    storage = "sqlite3" if fmt == "rosbag2-sqlite3" else "mcap"
    paths, entries = [], []
    indices: Iterable[int] = range(config.trajectories)
    if progress:
        from tqdm import tqdm

        indices = tqdm(indices, desc="simulate", unit="traj")
    for index in indices:
        rec, truth = sim.recording(index)
        path = out / bag_name(sim.robot.name, config.scenario, index, fmt)
        write_recording(path, rec, storage=storage, compress=compress)
        truth["file"] = path.name
        entries.append(truth)
        paths.append(path)
    document = sim.truth(entries)
    write_text_atomic(out / TRUTH_FILE, json.dumps(document, indent=1, sort_keys=True) + "\n")
    LOG.info("wrote %d recordings and %s to %s", len(paths), TRUTH_FILE, out)
    return paths
