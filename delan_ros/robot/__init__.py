"""Nominal UR robot models: parameters from params/*.yaml, rigid-body dynamics from Pinocchio."""

from delan_ros.robot.params import JOINT_NAMES, RobotParams, as_robot_params, load_robot_params
from delan_ros.robot.model import RobotModel, load_robot

__all__ = ["JOINT_NAMES", "RobotParams", "as_robot_params", "load_robot_params", "RobotModel", "load_robot"]
