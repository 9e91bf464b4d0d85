"""Watch the estimator's outputs for a few seconds without the ``ros2`` command (which the
README's set-up does not install): message count and rate of every /delan/* topic, the
collision flag, and the last residual and wrench.

Run (with the estimator running):  .venv/bin/python scripts/watch_outputs.py --seconds 10
Namespaced estimator (``-r __ns:=/ur``):  ... --namespace /ur
"""

from __future__ import annotations

import argparse
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from delan_ros import topics as T

TYPES = {T.PREDICTED_CURRENTS: JointState, T.EXTERNAL_TORQUE: JointState,
         T.COLLISION_RESIDUAL: JointState, T.COLLISION: Bool, T.ESTIMATED_WRENCH: WrenchStamped,
         T.COLLISION_EVENT: DiagnosticArray}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="how long to listen (default 10)")
    parser.add_argument("--namespace", default="", help="the estimator's namespace (e.g. /ur)")
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("delan_watch_outputs")
    counts = {topic: 0 for topic in TYPES}
    last: dict[str, object] = {}
    flagged = [0]

    def on(topic: str):
        def callback(msg: object) -> None:
            counts[topic] += 1
            last[topic] = msg
            if topic == T.COLLISION and msg.data:  # type: ignore[attr-defined]
                flagged[0] += 1
        return callback

    for topic, msgtype in TYPES.items():
        node.create_subscription(msgtype, args.namespace.rstrip("/") + topic, on(topic), 50)
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    for topic in TYPES:
        print(f"{args.namespace.rstrip('/') + topic:<32} {counts[topic]:>7} messages "
              f"{counts[topic] / args.seconds:7.1f} Hz")
    if counts[T.COLLISION]:
        print(f"collision flag true on {flagged[0]} of {counts[T.COLLISION]} messages")
    if T.COLLISION_RESIDUAL in last:
        print("last collision residual [N m]: "
              + " ".join(f"{v:.2f}" for v in last[T.COLLISION_RESIDUAL].effort))  # type: ignore[attr-defined]
    if T.ESTIMATED_WRENCH in last:
        f = last[T.ESTIMATED_WRENCH].wrench.force  # type: ignore[attr-defined]
        print(f"last wrench force [N]: {f.x:.1f} {f.y:.1f} {f.z:.1f}")
    node.destroy_node()
    rclpy.shutdown()
    return 0 if any(counts.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
