"""`recorder` node: live input topics -> MCAP bags (+ training datasets), rotated by size/time.

Every received message is written when it arrives; the bag is flushed periodically and closed on
shutdown (SIGINT included, via ``close()``), so no received sample is lost. After a file closes it
is read back with the data layer (``read_bag``) and saved as a dataset ``.npz`` next to it
(``dataset_from_recordings``); a summary of everything written is logged and saved as JSON.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import fields
from pathlib import Path
from typing import Any, Callable

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from delan_ros import __version__
from delan_ros import topics as T
from delan_ros.data.outputs import write_text_atomic
from delan_ros.nodes.spin import declare_parameters, events_executor, spin_node
from delan_ros.robot.params import load_robot_params

# parameter -> the CONTRACT name the topic gets in the bag (whatever namespace / remap it came from)
BAG_TOPICS: dict[str, str] = {
    "joint_states_topic": T.JOINT_STATES, "motor_currents_topic": T.MOTOR_CURRENTS,
    "wrench_topic": T.WRENCH, "tcp_pose_topic": T.TCP_POSE, "tcp_twist_topic": T.TCP_TWIST}
DEFAULTS: dict[str, Any] = {
    "output_dir": "recordings", "prefix": "", "storage": "mcap",
    "robot": "", "ur_type": "",  # recorded in each bag's metadata; empty: not recorded
    **{key: T.relative(topic) for key, topic in BAG_TOPICS.items()},  # relative: -r __ns:=/ur
    "qos_depth": 1000, "qos_reliability": "reliable",
    "split_size_mb": 0.0, "split_duration_s": 0.0, "flush_period_s": 1.0, "write_dataset": True,
}


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _arr(values: Any) -> np.ndarray | None:
    return np.asarray(values, dtype=float) if len(values) else None


def save_dataset(dataset: Any, path: Path) -> None:
    """Save a data-layer ``Dataset`` as .npz (array fields; scalars and lists as 0-d/str arrays)."""
    arrays: dict[str, Any] = {}
    for f in fields(dataset):
        value = getattr(dataset, f.name)
        if value is None:
            continue
        arrays[f.name] = np.asarray(value) if not isinstance(value, (list, tuple)) else \
            np.asarray([str(v) for v in value])
    np.savez_compressed(path, **arrays)


class RecorderNode(Node):
    """Writes the CONTRACT input topics to rotating bags plus datasets."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        p = declare_parameters(self, DEFAULTS)
        self.params = p
        self.output_dir = Path(str(p["output_dir"])).expanduser()
        self.prefix = str(p["prefix"]) or time.strftime("rec_%Y%m%d_%H%M%S")
        self.split_bytes = float(p["split_size_mb"]) * 1e6
        self.split_s = float(p["split_duration_s"])
        self.files: list[dict[str, Any]] = []
        self.total = 0
        self.errors = 0
        self._writer: Any = None
        self._closed = False
        self.robot = str(p["ur_type"] or p["robot"])
        self.bag_metadata = {"robot": load_robot_params(self.robot).name} if self.robot else None
        self._open()
        reliability = (ReliabilityPolicy.RELIABLE if p["qos_reliability"] == "reliable"
                       else ReliabilityPolicy.BEST_EFFORT)
        qos = QoSProfile(depth=int(p["qos_depth"]), history=HistoryPolicy.KEEP_LAST,
                         reliability=reliability)
        self.topics = {"joint_states": p["joint_states_topic"],
                       "motor_currents": p["motor_currents_topic"], "wrench": p["wrench_topic"],
                       "tcp_pose": p["tcp_pose_topic"], "tcp_twist": p["tcp_twist_topic"]}
        for key, msgtype, handler in (("joint_states", JointState, self._joint_state),
                                      ("motor_currents", JointState, self._joint_state),
                                      ("wrench", WrenchStamped, self._wrench),
                                      ("tcp_pose", PoseStamped, self._pose),
                                      ("tcp_twist", TwistStamped, self._twist)):
            topic = self.topics[key]
            self.create_subscription(msgtype, topic, self._bind(handler, BAG_TOPICS[key + "_topic"]),
                                     qos)
        if float(p["flush_period_s"]) > 0:
            self.create_timer(float(p["flush_period_s"]), self.flush)
        self.get_logger().info(f"delan_ros recorder {__version__} started: writing {self.output_dir}/"
                               f"{self.prefix}_*.mcap from {', '.join(self.topics.values())}")

    # -- files ----------------------------------------------------------------------------------
    def _open(self) -> None:
        from delan_ros.data.bags import BagWriter

        index = len(self.files)
        path = self.output_dir / f"{self.prefix}_{index:03d}.mcap"
        self._writer = BagWriter(path, storage="mcap", metadata=self.bag_metadata)
        self._current = {"bag": str(path), "messages": {}, "bytes": 0, "opened": None,
                         "first_stamp_ns": None, "last_stamp_ns": None}
        self.files.append(self._current)

    def _finish(self) -> None:
        """Close the current bag and write its dataset."""
        writer, info = self._writer, self._current
        self._writer = None
        writer.close()
        info.pop("opened", None)
        if not info["messages"]:
            Path(info["bag"]).unlink(missing_ok=True)
            info["bag"] = None
            return
        if self.params["write_dataset"]:
            info["dataset"] = self._write_dataset(Path(info["bag"]))

    def _write_dataset(self, bag: Path) -> str | None:
        try:
            from delan_ros.data.bags import read_bag
            from delan_ros.data.datasets import dataset_from_recordings

            rec = read_bag(bag, robot=self.robot or None)
            dataset = dataset_from_recordings([rec], robot=self.robot or None)
            path = bag.with_suffix(".npz")
            save_dataset(dataset, path)
            return str(path)
        except (ImportError, ValueError, OSError) as error:
            self.get_logger().warning(f"{bag}: bag kept, but no dataset written: {error}")
            return None

    def _rotate_if_due(self) -> None:
        info = self._current
        if info["messages"] and ((self.split_bytes > 0 and info["bytes"] >= self.split_bytes) or
                                 (self.split_s > 0 and time.monotonic() - info["opened"]
                                  >= self.split_s)):  # time counted from the file's first message
            self._finish()
            self._open()

    def flush(self) -> None:
        """Push buffered messages to disk (periodic timer)."""
        if self._writer is not None:
            self._writer.flush()

    def close(self) -> None:
        """Finish the current file and log / save the summary (called on shutdown)."""
        if self._closed:
            return
        self._closed = True
        if self._writer is not None:
            self._finish()
        written = [f for f in self.files if f["bag"]]
        summary = {"total_messages": self.total, "rejected": self.errors, "files": written}
        self.output_dir.mkdir(parents=True, exist_ok=True)
        path = self.output_dir / f"{self.prefix}_summary.json"
        write_text_atomic(path, json.dumps(summary, indent=2) + "\n")
        self.summary = summary
        for f in written:
            span = ((f["last_stamp_ns"] - f["first_stamp_ns"]) * 1e-9
                    if f["first_stamp_ns"] is not None else 0.0)
            counts = ", ".join(f"{t}: {n}" for t, n in sorted(f["messages"].items()))
            self.get_logger().info(f"wrote {f['bag']} ({span:.2f} s; {counts})"
                                   + (f", dataset {f['dataset']}" if f.get("dataset") else ""))
        self.get_logger().info(f"recorder: {self.total} messages in {len(written)} file(s), "
                               f"{self.errors} rejected; summary {path}")

    # -- messages -------------------------------------------------------------------------------
    def _bind(self, handler: Callable[[str, Any], int], topic: str) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            if self._closed:
                return
            stamp = _stamp_ns(msg)
            self._rotate_if_due()
            try:
                size = handler(topic, msg)
            except ValueError as error:
                self.errors += 1
                self.get_logger().warning(f"{topic}: message at {stamp} ns not written: {error}")
                return
            info = self._current
            if info["opened"] is None:
                info["opened"] = time.monotonic()
            info["messages"][topic] = info["messages"].get(topic, 0) + 1
            info["bytes"] += size
            if info["first_stamp_ns"] is None or stamp < info["first_stamp_ns"]:
                info["first_stamp_ns"] = stamp
            if info["last_stamp_ns"] is None or stamp > info["last_stamp_ns"]:
                info["last_stamp_ns"] = stamp
            self.total += 1
        return callback

    def _joint_state(self, topic: str, msg: JointState) -> int:
        names = list(msg.name)
        self._writer.write_joint_state(topic, _stamp_ns(msg), names, _arr(msg.position),
                                       _arr(msg.velocity), _arr(msg.effort),
                                       frame_id=msg.header.frame_id)
        return 64 + sum(len(n) + 4 for n in names) + 8 * (len(msg.position) + len(msg.velocity)
                                                          + len(msg.effort))

    def _wrench(self, topic: str, msg: WrenchStamped) -> int:
        f, m = msg.wrench.force, msg.wrench.torque
        self._writer.write_wrench(topic, _stamp_ns(msg), [f.x, f.y, f.z, m.x, m.y, m.z],
                                  frame_id=msg.header.frame_id or T.TOOL_FRAME)
        return 112

    def _pose(self, topic: str, msg: PoseStamped) -> int:
        p, o = msg.pose.position, msg.pose.orientation
        self._writer.write_pose(topic, _stamp_ns(msg), [p.x, p.y, p.z, o.x, o.y, o.z, o.w],
                                frame_id=msg.header.frame_id or T.BASE_FRAME)
        return 120

    def _twist(self, topic: str, msg: TwistStamped) -> int:
        v, w = msg.twist.linear, msg.twist.angular
        self._writer.write_twist(topic, _stamp_ns(msg), [v.x, v.y, v.z, w.x, w.y, w.z],
                                 frame_id=msg.header.frame_id or T.BASE_FRAME)
        return 112


def main(args: list[str] | None = None) -> int:
    return spin_node(RecorderNode, args, executor=events_executor)


if __name__ == "__main__":
    sys.exit(main())
