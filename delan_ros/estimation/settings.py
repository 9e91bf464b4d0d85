"""The estimator node's parameters without ROS: every name with its default (topics from
topics.py, the rest from :class:`EstimatorConfig`) and the start-up check that turns them into a
:class:`StartSettings` value (config, robot, wrench frames) or one error naming every bad value."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from delan_ros import topics as T
from delan_ros.data.wrench_frame import WrenchFrames, frames_from_params
from delan_ros.estimation.core import EstimatorConfig
from delan_ros.estimation.limits import range_errors
from delan_ros.robot.params import RobotParams, load_robot_params

TOPIC_DEFAULTS: dict[str, str] = {key: T.relative(topic) for key, topic in {
    "joint_states_topic": T.JOINT_STATES, "motor_currents_topic": T.MOTOR_CURRENTS,
    "wrench_topic": T.WRENCH, "predicted_currents_topic": T.PREDICTED_CURRENTS,
    "external_torque_topic": T.EXTERNAL_TORQUE, "collision_residual_topic": T.COLLISION_RESIDUAL,
    "collision_topic": T.COLLISION, "estimated_wrench_topic": T.ESTIMATED_WRENCH,
    "collision_event_topic": T.COLLISION_EVENT, "robot_mode_topic": T.RTDE_ROBOT_MODE,
    "estimated_wrench_status_topic": T.ESTIMATED_WRENCH_STATUS,
    "safety_mode_topic": T.RTDE_SAFETY_MODE, "freedrive_topic": T.RTDE_FREEDRIVE,
    "tcp_pose_topic": T.TCP_POSE_BROADCASTER,
}.items()}  # relative names: --ros-args -r __ns:=/ur moves them all

NODE_RANGED = ("qos_depth", "diagnostics_period_s", "tcp_offset")  # the node's own ranged parameters
QOS_RELIABILITY = ("best_effort", "reliable")


def default_parameters() -> dict[str, Any]:
    """Every parameter with its default: topics from topics.py, the rest from EstimatorConfig."""
    cfg = EstimatorConfig()
    out: dict[str, Any] = {"model": "", "robot": "", "ur_type": "",  # ur_type: the driver's name
                           **TOPIC_DEFAULTS, "tf_prefix": "", "tcp_offset": [0.0] * 6,  # 6-D pose
                           "qos_depth": 100, "qos_reliability": "best_effort",
                           "diagnostics_period_s": 1.0}
    for name in EstimatorConfig.__dataclass_fields__:
        if name != "sync":
            value = getattr(cfg, name)
            out[name] = [float(x) for x in value] if isinstance(value, tuple) else value
    sync = cfg.sync
    out.update(sync_tolerance_s=sync.tolerance_ns * 1e-9, sync_max_wait_s=sync.max_wait_ns * 1e-9,
               stream_timeout_s=sync.stream_timeout_ns * 1e-9,
               reset_jump_s=sync.reset_jump_ns * 1e-9)
    return out


DEFAULTS = default_parameters()


@dataclass(frozen=True)
class StartSettings:
    """The start parameters, checked: the config, the robot (None: the model file's) and the
    wrench frames (tcp_offset, tf_prefix)."""

    config: EstimatorConfig
    robot: RobotParams | None
    frames: WrenchFrames


def check_start(params: Mapping[str, Any]) -> StartSettings:
    """The settings of the start parameters, or ValueError naming every bad one."""
    bad = range_errors({k: params[k] for k in NODE_RANGED})
    for name, default in DEFAULTS.items():  # the types of the flags and names (numbers: ranges)
        if isinstance(default, (bool, str)) and type(params[name]) is not type(default):
            kind = "true or false" if isinstance(default, bool) else "a string"
            bad.append(f"{name} must be {kind}, got {params[name]!r}")
    if params["qos_reliability"] not in QOS_RELIABILITY:
        bad.append(f"qos_reliability must be one of {', '.join(QOS_RELIABILITY)}, got "
                   f"{params['qos_reliability']!r}")
    config: EstimatorConfig | None = None
    robot: RobotParams | None = None
    frames: WrenchFrames | None = None
    try:
        config = EstimatorConfig.from_params(params)
    except (TypeError, ValueError) as error:
        bad.append(str(error))
    robot_name = str(params["ur_type"] or params["robot"])
    if robot_name:  # resolved once here: the node passes the params value on
        try:
            robot = load_robot_params(robot_name)
        except (ValueError, OSError) as error:
            bad.append(str(error))
    try:
        frames = frames_from_params(params)
    except (TypeError, ValueError) as error:
        bad.append(str(error))
    if bad or config is None or frames is None:
        raise ValueError("estimator cannot start: " + "; ".join(bad))
    return StartSettings(config, robot, frames)
