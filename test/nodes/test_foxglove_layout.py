"""The Foxglove layout in docs/foxglove/ shows what the estimator publishes, beside its inputs:
generated from delan_ros.topics, its /delan/* topics are the real node's publishers, and every
message path names a field of the message type."""

from __future__ import annotations

import importlib
import json

import pytest

rclpy = pytest.importorskip("rclpy")

from delan_ros import topics as T  # noqa: E402
from delan_ros.foxglove_layout import LAYOUT_FILE, layout_text, layout_topics  # noqa: E402
from delan_ros.nodes.estimator import EstimatorNode  # noqa: E402


def get_message(msgtype: str) -> type:
    """The rclpy message class of a type name like ``sensor_msgs/msg/JointState``."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


@pytest.fixture(scope="module")
def committed() -> dict:
    return json.loads(LAYOUT_FILE.read_text(encoding="utf-8"))


def test_the_committed_layout_is_generated_from_the_topic_source(committed):
    assert LAYOUT_FILE.read_text(encoding="utf-8") == layout_text(), (
        "regenerate: python -m delan_ros.foxglove_layout")


def test_its_outputs_are_what_the_estimator_publishes(ros, committed):
    node = EstimatorNode()
    try:
        published = {name: types for name, types in node.get_publisher_names_and_types_by_node(
            node.get_name(), node.get_namespace())}
    finally:
        node.destroy_node()
    shown = layout_topics(committed)
    outputs = {t for t in published if t.startswith("/delan/")}
    assert outputs and {t for t in shown if t.startswith("/delan/")} == outputs
    assert "/diagnostics" in shown and "/diagnostics" in published
    assert shown - outputs - {"/diagnostics"} == set(T.INPUT_TOPICS) - {T.TCP_POSE, T.TCP_TWIST}
    for topic in outputs:
        assert published[topic] == [T.MSG_TYPES[topic]], topic


def test_every_message_path_is_a_field_of_its_type(committed):
    for panel in committed["configById"].values():
        for path in panel.get("paths", []):
            topic, field = path["value"].split(".", 1)
            msg = get_message(T.MSG_TYPES[topic])()
            value = msg
            for part in field.replace("]", "").split("."):
                name, _, index = part.partition("[")
                value = getattr(value, name)
                if index:
                    assert int(index) < 6 and hasattr(value, "__len__"), path
            assert path["timestampMethod"] in ("headerStamp", "receiveTime")
            assert (path["timestampMethod"] == "headerStamp") == hasattr(msg, "header"), path
