"""Helpers for node tests on real DDS (localhost): message builders, a player and a collector."""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from delan_ros import topics as T

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def stamp_of(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def joint_state(stamp_ns: int, names: list[str], position=None, velocity=None, effort=None):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.name = list(names)
    msg.position = [] if position is None else [float(x) for x in position]
    msg.velocity = [] if velocity is None else [float(x) for x in velocity]
    msg.effort = [] if effort is None else [float(x) for x in effort]
    return msg


def wrench(stamp_ns: int, w) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.header.frame_id = T.TOOL_FRAME
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, m.x, m.y, m.z = (float(x) for x in w)
    return msg


class Player(Node):
    """Publishes input topics; collects the estimator outputs (``outputs``: the topics to collect,
    all four by default; a test that reads only some subscribes to only those, as taking and
    converting every output message in Python costs more than the estimator's own work)."""

    def __init__(self, outputs: tuple[str, ...] | None = None) -> None:
        super().__init__("test_player")
        self.pub = {T.JOINT_STATES: self.create_publisher(JointState, T.JOINT_STATES, QOS),
                    T.MOTOR_CURRENTS: self.create_publisher(JointState, T.MOTOR_CURRENTS, QOS),
                    T.WRENCH: self.create_publisher(WrenchStamped, T.WRENCH, QOS)}
        # the four joint-space outputs and the Bool (the wrench: test_estimator_contact.py)
        topics = tuple(t for t in T.OUTPUT_TOPICS if t != T.ESTIMATED_WRENCH)
        if outputs is not None:
            unknown = set(outputs) - set(topics)
            assert not unknown, f"Player collects none of {sorted(unknown)}"
            topics = tuple(outputs)
        self.got: dict[str, list[Any]] = {t: [] for t in topics}
        for topic in topics:
            self.create_subscription(Bool if topic == T.COLLISION else JointState, topic,
                                     self._keep(topic), QOS)

    def _keep(self, topic: str) -> Callable[[Any], None]:
        def cb(msg: Any) -> None:
            self.got[topic].append(msg)
        return cb

    def wait_matched(self, subscribers: dict[str, int] | None = None, timeout: float = 20.0) -> None:
        """Wait until DDS discovery connected every input publisher and output subscriber."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            ok = all(p.get_subscription_count() >= 1 for p in self.pub.values())
            if ok:
                return
            time.sleep(0.05)
        raise TimeoutError("estimator / recorder did not subscribe in time")


@contextmanager
def spinning(*nodes: Node) -> Iterator[SingleThreadedExecutor]:
    """One executor over ``nodes`` (inside the ``ros`` fixture of conftest.py); on leaving it
    stops and the nodes are destroyed."""
    ex = SingleThreadedExecutor()
    for node in nodes:
        ex.add_node(node)
    try:
        yield ex
    finally:
        ex.shutdown()
        for node in nodes:
            node.destroy_node()


def spin_until(executor: MultiThreadedExecutor, done: Callable[[], bool], timeout: float) -> bool:
    """Spin in this thread until ``done()`` or the timeout [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
        if done():
            return True
    return done()


def play(executor: MultiThreadedExecutor, player: Player, messages: list[tuple[str, Any]],
         spin_every: int = 3) -> None:
    """Publish (topic, msg) in order, spinning in between so nothing queues up unboundedly."""
    for k, (topic, msg) in enumerate(messages):
        player.pub[topic].publish(msg)
        if k % spin_every == 0:
            executor.spin_once(timeout_sec=0.0)


def arrays(msgs: list[Any]) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([stamp_of(m) for m in msgs], dtype=np.int64),
            np.array([list(m.effort) for m in msgs]))
