"""Topic names, message types and defaults of CONTRACT section 2: the one place they are defined."""

from __future__ import annotations

JOINT_STATES = "/joint_states"
MOTOR_CURRENTS = "/motor_currents"
WRENCH = "/force_torque_sensor_broadcaster/wrench"
TCP_POSE = "/tcp_pose"
TCP_TWIST = "/tcp_twist"

PREDICTED_CURRENTS = "/delan/predicted_currents"
EXTERNAL_TORQUE = "/delan/external_torque"
COLLISION_RESIDUAL = "/delan/collision_residual"
COLLISION = "/delan/collision"
ESTIMATED_WRENCH = "/delan/wrench"  # sensorless tool wrench, frame tool0 (environment on the flange)
# collision onset / release: diagnostic_msgs/DiagnosticArray (docs/estimation.md, "Collision events")
COLLISION_EVENT = "/delan/collision_event"
# wrench observability: diagnostic_msgs/DiagnosticArray on each change (docs/estimation.md, "Honest
# wrench"): OK observable / no contact (wrench 0), WARN unobservable axes; per-axis std in values
ESTIMATED_WRENCH_STATUS = "/delan/wrench_status"

# Further RTDE signals kept in bags (Recording.extras): sensor_msgs/JointState, values in effort,
# topic /rtde/<RTDE output name>.
RTDE_PREFIX = "/rtde"
RTDE_TARGET_CURRENT = RTDE_PREFIX + "/target_current"
RTDE_TARGET_MOMENT = RTDE_PREFIX + "/target_moment"
# rtde_bridge: further RTDE outputs under their RTDE names (JointState effort, read back as extras),
# robot / safety mode (std_msgs/Int32, RTDE integer codes) and the gap marker (std_msgs/Int32: number
# of controller cycles lost just before the next sample, published when the gap is detected).
RTDE_JOINT_TEMPERATURES = RTDE_PREFIX + "/joint_temperatures"
RTDE_FT_RAW_WRENCH = RTDE_PREFIX + "/ft_raw_wrench"
RTDE_ROBOT_MODE = RTDE_PREFIX + "/robot_mode"
RTDE_SAFETY_MODE = RTDE_PREFIX + "/safety_mode"
RTDE_LOST_SAMPLES = "/rtde_bridge/lost_samples"
RTDE_FREEDRIVE = RTDE_PREFIX + "/freedrive"  # std_msgs/Bool, True while hand guiding (gates collisions)

# The UR driver's TCP pose (geometry_msgs/PoseStamped, TCP in base): the TCP offset of a wrench
# given in tool0_controller (estimator parameter tcp_offset otherwise).
TCP_POSE_BROADCASTER = "/tcp_pose_broadcaster/pose"

BASE_FRAME = "base"
TOOL_FRAME = "tool0"

# ROS 2 message type names as they appear in bags.
MSG_TYPES: dict[str, str] = {
    JOINT_STATES: "sensor_msgs/msg/JointState",
    MOTOR_CURRENTS: "sensor_msgs/msg/JointState",
    WRENCH: "geometry_msgs/msg/WrenchStamped",
    TCP_POSE: "geometry_msgs/msg/PoseStamped",
    TCP_TWIST: "geometry_msgs/msg/TwistStamped",
    PREDICTED_CURRENTS: "sensor_msgs/msg/JointState",
    EXTERNAL_TORQUE: "sensor_msgs/msg/JointState",
    COLLISION_RESIDUAL: "sensor_msgs/msg/JointState",
    COLLISION: "std_msgs/msg/Bool",
    ESTIMATED_WRENCH: "geometry_msgs/msg/WrenchStamped",
    COLLISION_EVENT: "diagnostic_msgs/msg/DiagnosticArray",
    ESTIMATED_WRENCH_STATUS: "diagnostic_msgs/msg/DiagnosticArray",
    RTDE_FREEDRIVE: "std_msgs/msg/Bool",
    RTDE_TARGET_CURRENT: "sensor_msgs/msg/JointState",
    RTDE_TARGET_MOMENT: "sensor_msgs/msg/JointState",
    RTDE_JOINT_TEMPERATURES: "sensor_msgs/msg/JointState",
    RTDE_FT_RAW_WRENCH: "sensor_msgs/msg/JointState",
    RTDE_ROBOT_MODE: "std_msgs/msg/Int32",
    RTDE_SAFETY_MODE: "std_msgs/msg/Int32",
    RTDE_LOST_SAMPLES: "std_msgs/msg/Int32",
}

INPUT_TOPICS = (JOINT_STATES, MOTOR_CURRENTS, WRENCH, TCP_POSE, TCP_TWIST)
OUTPUT_TOPICS = (PREDICTED_CURRENTS, EXTERNAL_TORQUE, COLLISION_RESIDUAL, COLLISION, ESTIMATED_WRENCH)


def extra_topic(name: str) -> str:
    """Topic of a recording extra by its RTDE name: ``target_current`` -> ``/rtde/target_current``."""
    if not name or "/" in name or not name.replace("_", "").isalnum():
        raise ValueError(f"extra name '{name}' is not a plain RTDE name")
    return f"{RTDE_PREFIX}/{name}"


def extra_name(topic: str) -> str | None:
    """Inverse of :func:`extra_topic` (None for a topic outside /rtde/)."""
    prefix = RTDE_PREFIX + "/"
    return topic[len(prefix):] if topic.startswith(prefix) and len(topic) > len(prefix) else None


def relative(topic: str) -> str:
    """The node-side name of a topic: relative (``/delan/wrench`` -> ``delan/wrench``), so that
    ``--ros-args -r __ns:=/ur`` moves it under ``/ur`` (CONTRACT section 2); bags keep the
    absolute names above."""
    return topic.lstrip("/")
