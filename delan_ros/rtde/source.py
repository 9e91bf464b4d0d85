"""What the RTDE protocol server streams: per-sample RTDE output values from a bag or a simulation."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from delan_ros.data.recording import Recording
from delan_ros.rtde import convert
from delan_ros.rtde.protocol import OUTPUT_TYPES, TYPE_LAYOUT

# Values of a healthy, running e-Series controller for variables a recording does not carry.
DEFAULTS: dict[str, float | list[float]] = {
    "robot_mode": 7,  # ROBOT_MODE_RUNNING
    "safety_mode": 1,  # SAFETY_MODE_NORMAL
    "safety_status": 1,
    "joint_mode": [253] * 6,  # JOINT_RUNNING_MODE
    "runtime_state": 2,  # playing
    "robot_status_bits": 0b11,  # power on, program running
    "safety_status_bits": 0b1,  # normal mode
    "speed_scaling": 1.0, "target_speed_fraction": 1.0,
    "joint_temperatures": [30.0] * 6,
    "actual_main_voltage": 48.0, "actual_robot_voltage": 48.0,
    "actual_joint_voltage": [48.0] * 6,
    "actual_tool_accelerometer": [0.0, 0.0, -9.81],
}


@dataclass
class StreamSource:
    """RTDE output columns (name -> (N,) or (N, k) array) replayed in a loop at ``rate_hz``.

    ``timestamp`` is not a column: the server derives it from its own controller clock.
    """

    columns: dict[str, np.ndarray]
    rate_hz: float = 500.0
    name: str = "stream"
    meta: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.columns:
            raise ValueError("a stream source needs at least one column")
        lengths = {k: len(v) for k, v in self.columns.items()}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"stream columns differ in length: {lengths}")
        for key in self.columns:
            if key not in OUTPUT_TYPES or key == "timestamp":
                raise ValueError(f"'{key}' is not an RTDE output the source can provide")
        if not self.rate_hz > 0:
            raise ValueError(f"rate must be positive, got {self.rate_hz}")

    def __len__(self) -> int:
        return len(next(iter(self.columns.values())))

    def column(self, name: str) -> np.ndarray:
        """(N, k) values of an RTDE output: the source's own, else the running-controller default."""
        base, count = TYPE_LAYOUT[OUTPUT_TYPES[name]]
        n = len(self)
        if name in self.columns:
            return np.asarray(self.columns[name]).reshape(n, count)
        default = np.asarray(DEFAULTS.get(name, [0] * count), dtype=float).reshape(1, count)
        return np.repeat(default, n, axis=0)

    # -- constructors ---------------------------------------------------------------------------
    @classmethod
    def from_recording(cls, rec: Recording, rate_hz: float | None = None,
                       name: str = "recording") -> "StreamSource":
        """Serve a recording: CONTRACT frames converted back to RTDE (TCP = tool0).

        Args:
            rec: the recording (its extras named like RTDE outputs are served verbatim).
            rate_hz: stream rate (default: the recording's median rate).
        """
        cols: dict[str, np.ndarray] = {"actual_q": rec.q, "actual_qd": rec.qd,
                                       "actual_current": rec.current, "target_q": rec.q,
                                       "target_qd": rec.qd}
        if rec.tcp_pose is not None:
            cols["actual_TCP_pose"] = convert.rtde_tcp_pose(rec.tcp_pose)
            if rec.wrench is not None:
                cols["actual_TCP_force"] = convert.rtde_tcp_force(rec.wrench, rec.tcp_pose)
        elif rec.wrench is not None:
            raise ValueError("a recording with a wrench but no tcp_pose cannot be served "
                             "(actual_TCP_force is in the base frame)")
        if rec.tcp_twist is not None:
            cols["actual_TCP_speed"] = rec.tcp_twist
        for key, value in rec.extras.items():
            if key in OUTPUT_TYPES and key != "timestamp":
                width = TYPE_LAYOUT[OUTPUT_TYPES[key]][1]
                if int(np.prod(value.shape[1:])) == width:
                    cols[key] = value.reshape(len(rec), width)
        rate = float(rate_hz) if rate_hz else float(rec.rate_hz)
        return cls({k: np.asarray(v) for k, v in cols.items()}, rate, name,
                   {"source": rec.meta.get("source", name), "samples": len(rec)})

    @classmethod
    def from_bag(cls, path: str | Path, robot: str | None = None,
                 rate_hz: float | None = None) -> "StreamSource":
        """Serve a bag (any form read_bag accepts)."""
        from delan_ros.data.bags import read_bag

        return cls.from_recording(read_bag(path, robot=robot), rate_hz, name=str(path))

    @classmethod
    def from_trajectory(cls, path: str | Path, robot: str = "ur10e", *, rate_hz: float | None = None,
                        preset_name: str = "realistic", effects: dict[str, dict] | None = None,
                        noise: bool = True, seed: int = 0) -> "StreamSource":
        """A simulated arm following a ``trajectory_msgs/JointTrajectory`` YAML (``delan excite``).

        The arm follows the trajectory as the UR driver's trajectory controller does (quintic
        splines through the points) at ``rate_hz`` (default: the robot's); its currents come from
        the simulator's motor effects (``preset_name`` of :func:`delan_ros.sim.motor.preset`,
        ``effects`` added or overriding) with the preset's sensor noise (``noise``). The trajectory
        should end where it starts, at rest (``delan excite``'s do), as the server loops it.
        """
        from delan_ros.excite.outputs import interpolate, read_joint_trajectory
        from delan_ros.robot import load_robot
        from delan_ros.sim.effects import Effects
        from delan_ros.sim.motor import NoiseModel, preset
        from delan_ros.sim.simulate import arm_recording

        model = load_robot(robot)
        names, t_points, q_points, qd_points, qdd_points = read_joint_trajectory(path)
        if list(names) != list(model.joint_names):
            raise ValueError(f"{path}: joint names {names} are not those of {model.name}")
        rate = float(rate_hz or model.params.rtde_rate_hz)
        t = np.arange(int(np.floor((t_points[-1] - t_points[0]) * rate))) / rate + t_points[0]
        q, qd, qdd = interpolate(t_points, q_points, qd_points, qdd_points, t)
        arm = preset(preset_name, model.params.gear_ratio)
        rec = arm_recording(model, t - t[0], q, qd, qdd,
                            Effects.from_dict({**arm.effects, **(effects or {})}),
                            arm.noise if noise else NoiseModel(), np.random.default_rng(seed),
                            meta={"source": f"simulated {model.name} on {path}"})
        src = cls.from_recording(rec, rate, name=f"trajectory {path}")
        src.columns["target_q"], src.columns["target_qd"] = q, qd  # the commanded, noise-free path
        src.columns["target_qdd"] = qdd
        return src

    @classmethod
    def synthetic(cls, robot: str = "ur10e", duration: float = 20.0, rate_hz: float = 500.0,
                  seed: int = 0) -> "StreamSource":
        """Nominal-model stream: a periodic multi-sine excitation (period ``duration`` [s]).

        Currents are the nominal RNEA torques over the drive gains, including a smooth contact push
        on the flange (so every RTDE field varies); temperatures drift slowly.
        """
        from delan_ros.robot import load_robot
        from delan_ros.sim.trajectories import random_fourier, sample_times

        model = load_robot(robot)
        traj = random_fourier(model.params, duration, np.random.default_rng(seed),
                              position_fraction=0.3, velocity_fraction=0.3)
        t = sample_times(duration, rate_hz)
        q, qd, qdd = traj.evaluate(t)
        push = np.sin(np.pi * t / duration) ** 2  # 0 -> 1 -> 0 over one period
        wrench = np.outer(push, [5.0, -3.0, 8.0, 0.4, -0.2, 0.1])
        current = model.current(model.rnea_batch(q, qd, qdd, wrench))
        tool0 = model.pose_batch(q)
        from scipy.spatial.transform import Rotation

        pose7 = np.hstack([tool0.position, Rotation.from_matrix(tool0.rotation).as_quat()])
        twist = np.einsum("nij,nj->ni", model.jacobian_batch(q), qd)
        temps = 30.0 + np.outer(t / duration, [1.0, 1.5, 1.2, 0.5, 0.4, 0.3])
        rec = Recording(stamps=np.round(t * 1e9).astype(np.int64), q=q, qd=qd, current=current,
                        wrench=wrench, tcp_pose=pose7, tcp_twist=twist,
                        extras={"joint_temperatures": temps,
                                "target_current": current.copy()},
                        meta={"source": f"synthetic {robot} seed {seed}"})
        src = cls.from_recording(rec, rate_hz, name=f"synthetic-{robot}")
        src.columns["target_qdd"] = qdd
        src.columns["ft_raw_wrench"] = src.columns["actual_TCP_force"] + 2.0  # uncompensated offset
        return src
