"""recorder node on real DDS: the bag holds exactly what was sent, rotation splits without losing a
message, close() (the SIGINT path) finishes the files and writes the dataset and summary."""

from __future__ import annotations

import json

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from delan_ros import topics as T  # noqa: E402
from delan_ros.data.bags import iter_messages, read_bag, read_bag_metadata  # noqa: E402
from delan_ros.estimation.contacts import synthesize  # noqa: E402
from delan_ros.nodes.recorder import RecorderNode  # noqa: E402
from delan_ros.robot.model import load_robot  # noqa: E402

from .rosutil import Player, joint_state, play, spin_until, wrench  # noqa: E402

NAMES = list(load_robot("ur10e").joint_names)


def record(tmp_path, d, n, **params):
    overrides = [Parameter("output_dir", value=str(tmp_path)), Parameter("prefix", value="run")]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    rec = RecorderNode(parameter_overrides=overrides)
    player = Player()
    ex = SingleThreadedExecutor()
    ex.add_node(rec)
    ex.add_node(player)
    try:
        assert spin_until(ex, lambda: all(p.get_subscription_count() >= 1
                                          for p in player.pub.values()), 20.0)
        msgs = []
        for k in range(n):
            s = int(d.stamps[k])
            msgs += [(T.JOINT_STATES, joint_state(s, NAMES[::-1], d.q[k][::-1], d.qd[k][::-1])),
                     (T.MOTOR_CURRENTS, joint_state(s, NAMES, effort=d.current[k])),
                     (T.WRENCH, wrench(s, d.wrench[k]))]
        play(ex, player, msgs)
        assert spin_until(ex, lambda: rec.total >= 3 * n, 30.0), rec.total
        rec.close()  # what spin_node does on SIGINT
    finally:
        ex.shutdown()
        rec.destroy_node()
        player.destroy_node()
    return rec


def test_bag_equals_what_was_sent_and_dataset_is_written(ros, tmp_path) -> None:
    d = synthesize(load_robot("ur10e"), 0.4, n_contacts=1, force_n=15.0, quiet_s=0.1, seed=8)
    n = d.stamps.shape[0]
    rec = record(tmp_path, d, n)
    files = rec.summary["files"]
    assert len(files) == 1 and files[0]["messages"] == {T.JOINT_STATES: n, T.MOTOR_CURRENTS: n,
                                                         T.WRENCH: n}
    back = read_bag(files[0]["bag"], robot="ur10e")
    np.testing.assert_array_equal(back.stamps, d.stamps)
    np.testing.assert_array_equal(back.q, d.q)
    np.testing.assert_array_equal(back.qd, d.qd)
    np.testing.assert_array_equal(back.current, d.current)
    np.testing.assert_array_equal(back.wrench, d.wrench)
    names = [list(m.name) for t, _, m in iter_messages(files[0]["bag"], [T.JOINT_STATES])]
    assert names[0] == NAMES[::-1]  # written as received
    data = np.load(files[0]["dataset"])
    assert data["q"].shape == (n, 6) and data["qdd"].shape == (n, 6)
    np.testing.assert_allclose(data["current"], d.current)
    summary = json.loads((tmp_path / "run_summary.json").read_text())
    assert summary["total_messages"] == 3 * n and summary["rejected"] == 0


def test_rotation_by_size_keeps_every_message(ros, tmp_path) -> None:
    d = synthesize(load_robot("ur10e"), 0.6, seed=9)
    n = d.stamps.shape[0]
    rec = record(tmp_path, d, n, split_size_mb=0.05, write_dataset=False)
    files = rec.summary["files"]
    assert len(files) >= 3
    stamps = []
    for f in files:
        stamps += [s for _, s, _ in iter_messages(f["bag"], [T.JOINT_STATES])]
        assert "dataset" not in f
    assert sorted(stamps) == d.stamps.tolist()
    assert sum(sum(f["messages"].values()) for f in files) == 3 * n


def test_malformed_message_is_counted_not_written(ros, tmp_path) -> None:
    node = RecorderNode(parameter_overrides=[Parameter("output_dir", value=str(tmp_path)),
                                             Parameter("prefix", value="bad")])
    try:
        callback = node._bind(node._joint_state, T.JOINT_STATES)
        callback(joint_state(1_000_000_000, NAMES, [0.0] * 4, [0.0] * 6))  # 4 positions, 6 names
        callback(joint_state(1_002_000_000, NAMES, [0.0] * 6, [0.0] * 6))
        node.close()
    finally:
        node.destroy_node()
    assert node.errors == 1 and node.total == 1
    stamps = [s for _, s, _ in iter_messages(node.summary["files"][0]["bag"])]
    assert stamps == [1_002_000_000]


def test_sigint_flushes_every_received_message(ros, tmp_path) -> None:
    """The real executable: messages sent, then SIGINT: the bag holds all of them."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(repo), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "delan_ros.nodes.recorder", "--ros-args",
                             "-p", f"output_dir:={tmp_path}", "-p", "prefix:=sig",
                             "-p", "write_dataset:=false"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    player = Player()
    ex = SingleThreadedExecutor()
    ex.add_node(player)
    try:
        assert spin_until(ex, lambda: player.pub[T.JOINT_STATES].get_subscription_count() >= 1
                          and player.pub[T.MOTOR_CURRENTS].get_subscription_count() >= 1, 60.0)
        d = synthesize(load_robot("ur10e"), 0.2, seed=13)
        for k in range(d.stamps.shape[0]):
            s = int(d.stamps[k])
            player.pub[T.JOINT_STATES].publish(joint_state(s, NAMES, d.q[k], d.qd[k]))
            player.pub[T.MOTOR_CURRENTS].publish(joint_state(s, NAMES, effort=d.current[k]))
        time.sleep(1.5)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        ex.shutdown()
        player.destroy_node()
    assert proc.returncode == 0, out
    back = read_bag(tmp_path / "sig_000.mcap", robot="ur10e")
    np.testing.assert_array_equal(back.stamps, d.stamps)
    np.testing.assert_array_equal(back.current, d.current)
    summary = json.loads((tmp_path / "sig_summary.json").read_text())
    assert summary["total_messages"] == 2 * d.stamps.shape[0]
    assert "Traceback" not in out


def test_rotation_by_time(ros, tmp_path) -> None:
    import time

    node = RecorderNode(parameter_overrides=[Parameter("output_dir", value=str(tmp_path)),
                                             Parameter("prefix", value="timed"),
                                             Parameter("split_duration_s", value=0.2),
                                             Parameter("write_dataset", value=False)])
    try:
        callback = node._bind(node._joint_state, T.JOINT_STATES)
        for k in range(9):
            callback(joint_state(1_000_000_000 + k * 2_000_000, NAMES, [0.0] * 6, [0.0] * 6))
            if k % 3 == 2:
                time.sleep(0.25)
        node.close()
    finally:
        node.destroy_node()
    files = node.summary["files"]
    assert [f["messages"][T.JOINT_STATES] for f in files] == [3, 3, 3]


def test_bag_records_the_robot_type(ros, tmp_path) -> None:
    d = synthesize(load_robot("ur10e"), 0.1, seed=21)
    n = d.stamps.shape[0]
    named = record(tmp_path / "named", d, n, ur_type="ur10e")
    assert read_bag_metadata(named.summary["files"][0]["bag"]) == {"robot": "ur10e"}
    unnamed = record(tmp_path / "unnamed", d, n)  # no robot given: nothing is claimed
    assert read_bag_metadata(unnamed.summary["files"][0]["bag"]) == {}
