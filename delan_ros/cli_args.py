"""Argument types and options shared by the ``delan`` verbs (:mod:`delan_ros.cli`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any, overload

if TYPE_CHECKING:
    from delan_ros.robot.params import RobotParams


class CommandError(Exception):
    """An error the user can fix; printed as one ``ERROR:`` line."""


def existing_path(value: str) -> Path:
    path = Path(value)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"no such file or directory: {value}")
    return path


def positive_float(value: str) -> float:
    number = float(value)
    if not number > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {value}")
    return number


@overload
def robot_params(robot: str) -> RobotParams: ...
@overload
def robot_params(robot: None) -> None: ...
@overload
def robot_params(robot: str | None) -> RobotParams | None: ...


def robot_params(robot: str | None) -> RobotParams | None:
    """``--robot`` resolved once, at the edge: its params, passed down as a value (None: not given).

    Raises:
        ValueError: an unknown robot type or a bad params YAML (one line naming the file).
    """
    from delan_ros.robot.params import load_robot_params

    return None if robot is None else load_robot_params(robot)


def robot_arg(parser: argparse.ArgumentParser, required: bool = True) -> None:
    from delan_ros.robot.params import KNOWN_ROBOTS

    parser.add_argument("--robot", "--ur-type", dest="robot", required=required,
                        default=None if required else "ur10e",
                        help=f"robot type ({', '.join(KNOWN_ROBOTS)}; the UR driver's ur_type) or a params YAML")


def bag_robot_arg(parser: argparse.ArgumentParser) -> None:
    """--robot of a verb reading bags: default the robot the bags record (:func:`bags_robot`)."""
    from delan_ros.robot.params import KNOWN_ROBOTS

    parser.add_argument("--robot", "--ur-type", dest="robot", default=None,
                        help=f"robot type ({', '.join(KNOWN_ROBOTS)}; the UR driver's ur_type) or a "
                        "params YAML (default: the robot the bags record; needed for bags and CSV "
                        "logs that record none)")


def bags_robot(paths: Any, given: str | None) -> str:
    """``given``, else the one robot type the bags record (bag metadata ``robot``).

    Raises:
        CommandError: no ``--robot`` and a bag (or CSV log) records none, or the bags record
            different types.
    """
    if given is not None:
        return given
    from delan_ros.data.bags import read_bag_metadata

    recorded: dict[str, str | None] = {}
    for path in paths:
        path = Path(path)
        recorded[str(path)] = None if path.suffix == ".csv" else read_bag_metadata(path).get("robot")
    missing = [path for path, robot in recorded.items() if robot is None]
    if missing:
        raise CommandError(f"{missing[0]} does not record its robot: give --robot "
                           "(e.g. --robot ur10e)")
    types = sorted({robot for robot in recorded.values() if robot is not None})
    if len(types) > 1:
        raise CommandError(f"the bags record different robots ({', '.join(types)}): give them "
                           "one at a time")
    return types[0]


def topic_args(parser: argparse.ArgumentParser, params_file: bool = True) -> None:
    """--topics / --namespace (and --params-file): where a bag holds the inputs (namespaced driver)."""
    parser.add_argument("--topics", metavar="ROLE=TOPIC,...", default=None,
                        help="input topics of the bag, e.g. joint_states=/ur/joint_states,"
                        "motor_currents=/ur/motor_currents,wrench=/ur/ft/wrench")
    parser.add_argument("--namespace", default="/",
                        help="namespace of relative topic names (e.g. /ur, as -r __ns:=/ur)")
    if params_file:
        parser.add_argument("--params-file", dest="params", type=existing_path, default=None,
                            help="the estimator's params file: its *_topic names, tcp_offset and "
                            "tf_prefix (the wrench's frame) are read")


def estimator_params(path: str | Path | None) -> dict[str, Any]:
    """The estimator's params file (default params/estimator.yaml); CommandError naming the file
    when it is not a ROS params YAML."""
    import yaml

    from delan_ros.estimation.core import load_estimator_params

    try:
        return load_estimator_params(path)
    except (yaml.YAMLError, UnicodeDecodeError, AttributeError, TypeError) as error:
        what = " ".join(str(error).split()) or type(error).__name__
        raise CommandError(f"{path}: not a ROS params file ({what})") from None


def bag_topics(args: argparse.Namespace) -> dict[str, str]:
    from delan_ros.data.topic_map import topic_map

    params = estimator_params(args.params) if args.params else None
    return topic_map(params, args.topics, args.namespace)


def bag_frames(args: argparse.Namespace) -> Any:
    """How the bags' wrench frame_id is read: ``tcp_offset`` / ``tf_prefix`` of ``--params-file``
    (None without one: the TCP offset is measured from the bag's TCP pose)."""
    from delan_ros.data.wrench_frame import frames_from_params

    return frames_from_params(estimator_params(args.params)) if args.params else None
