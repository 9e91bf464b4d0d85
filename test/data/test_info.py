"""`delan info`: every topic with type, count and rate, and a summary of the estimator's outputs
(issue 20.5: it listed q, qd and current only, not the /delan/* outputs of a replay bag)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from delan_ros import topics as T
from delan_ros.cli import main
from delan_ros.data.bags import BagWriter, bag_topics, bool_stream, joint_state_stream, wrench_stream
from delan_ros.robot.params import JOINT_NAMES

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "ur10e_test_same_slice.mcap"
MODEL = ROOT / "trained_models" / "ur10e_delan_motor.pt"


def _info(capsys, path: Path) -> str:
    assert main(["info", str(path)]) == 0
    return capsys.readouterr().out


def test_info_of_a_replay_bag_lists_every_topic_and_the_score(tmp_path, capsys):
    if not (BAG.exists() and MODEL.exists()):
        pytest.skip("no bundled bag / model")
    out, report = tmp_path / "replay.mcap", tmp_path / "replay.json"
    assert main(["replay", str(BAG), "--model", str(MODEL), "--out", str(out), "--report",
                 str(report)]) == 0
    capsys.readouterr()
    text = _info(capsys, out)
    rep = json.loads(report.read_text())
    for topic, (msgtype, count) in bag_topics(out).items():
        assert re.search(rf"^  {re.escape(topic)}\s+{re.escape(msgtype)}\s+{count}\s+\d", text, re.M), topic
    assert {T.PREDICTED_CURRENTS, T.COLLISION, T.ESTIMATED_WRENCH} <= set(bag_topics(out))
    assert f"mean {rep['r2_mean']:.4f}" in text
    assert f"{rep['collision']['samples_flagged']} of {rep['samples']} samples flagged" in text
    assert "/delan/wrench range: fx" in text
    assert "bag metadata: robot=ur10e" in text  # replay records the robot in its output bag
    assert "bag metadata: robot=ur10e" in _info(capsys, BAG)  # as the input bag does


def test_info_summarises_outputs_it_did_not_write(tmp_path, capsys):
    """A bag of known outputs: two collision events, a known R2 and wrench range."""
    n = 200
    stamps = np.arange(1, n + 1, dtype=np.int64) * 2_000_000
    t = np.arange(n) * 0.002
    measured = np.stack([np.sin(2 * np.pi * (j + 1) * t) for j in range(6)], axis=1)
    predicted = measured + 0.1 * np.cos(2 * np.pi * 3 * t)[:, None]
    flag = np.zeros(n, dtype=bool)
    flag[20:30] = flag[100:150] = True
    wrench = np.zeros((n, 6))
    wrench[:, 2] = np.linspace(-5.0, 12.5, n)
    path = tmp_path / "outputs.mcap"
    with BagWriter(path) as bag:
        bag.write_streams(stamps, [
            joint_state_stream(T.MOTOR_CURRENTS, JOINT_NAMES, effort=measured),
            joint_state_stream(T.PREDICTED_CURRENTS, JOINT_NAMES, effort=predicted),
            bool_stream(T.COLLISION, flag), wrench_stream(T.ESTIMATED_WRENCH, wrench)])
    text = _info(capsys, path)
    sse = ((measured - predicted) ** 2).sum(0)
    sst = ((measured - measured.mean(0)) ** 2).sum(0)
    assert f"mean {np.mean(1 - sse / sst):.4f}" in text
    assert "2 collision event(s), 60 of 200 samples flagged (30.0 %)" in text
    assert "fz -5.0..12.5" in text
    assert re.search(rf"{T.COLLISION}\s+std_msgs/msg/Bool\s+200\s+500.0 Hz", text)
