"""estimator node: the UR driver's parameter name ``ur_type`` selects the robot as ``robot`` does."""

from __future__ import annotations

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.parameter import Parameter  # noqa: E402

from delan_ros.nodes.estimator import EstimatorNode  # noqa: E402


@pytest.mark.parametrize("params, expected", [
    ({"ur_type": "ur5e"}, "ur5e"),
    ({"robot": "ur3"}, "ur3"),
    ({"ur_type": "ur16e", "robot": "ur10e"}, "ur16e"),  # the driver's name wins when both are set
])
def test_ur_type_selects_the_robot(ros, params, expected):
    node = EstimatorNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    try:
        assert node.core.model.robot == expected
        assert node.core.joint_names == tuple(node.online.names)
    finally:
        node.destroy_node()
