"""Runtime parameters of a real estimator node are judged by EstimatorConfig (one set of rules)."""

from __future__ import annotations

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.parameter import Parameter  # noqa: E402

from delan_ros.nodes.estimator import EstimatorNode  # noqa: E402


@pytest.fixture(scope="module")
def node(ros):
    est = EstimatorNode()
    yield est
    est.destroy_node()


def test_bad_changes_are_refused_with_the_config_error(node) -> None:
    result = node.set_parameters_atomically([Parameter("release_ratio", value=2.0),
                                             Parameter("release_s", value=-1.0),
                                             Parameter("payload_mass", value=-3.0)])
    assert not result.successful
    for name in ("release_ratio", "release_s", "payload_mass"):  # every bad field, one reason
        assert name in result.reason, result.reason
    assert node.get_parameter("release_ratio").value == 0.5 and node.core.config.release_ratio == 0.5
    assert node.core.detector.release_ratio == 0.5 and node.core.adjust.payload_mass == 0.0
    for name, value in (("observer_gain", [0.0] * 6), ("gravity", [0.0, float("nan"), 1.0]),
                        ("threshold_velocity", [1.0, 2.0]), ("effort_is", "volts")):
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and name in result.reason, (name, result.reason)
    result = node.set_parameters([Parameter("rate_hz", value=125.0)])[0]
    assert not result.successful and "start-up" in result.reason


def test_good_changes_reach_the_config_and_the_core(node) -> None:
    results = node.set_parameters([Parameter("release_ratio", value=0.25),
                                   Parameter("payload_mass", value=1.5),
                                   Parameter("payload_com", value=[0.0, 0.0, 0.1])])
    assert all(r.successful for r in results)
    assert node.core.config.release_ratio == 0.25 and node.get_parameter("release_ratio").value == 0.25
    assert node.core.detector.release_ratio == 0.25
    assert node.core.config.payload_mass == 1.5 and node.core.adjust.payload_mass == 1.5
    assert node.core.config.payload_com == (0.0, 0.0, 0.1)
    result = node.set_parameters([Parameter("release_s", value=-0.1)])[0]  # judged on the new config
    assert not result.successful and "release_s" in result.reason
    assert node.core.config.release_ratio == 0.25 and node.core.config.release_s == 0.05
