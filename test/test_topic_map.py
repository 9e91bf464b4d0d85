"""`delan replay / evaluate / diagnose` read a bag of a namespaced UR driver (/ur/joint_states,
ur_ joint names): --topics, or the estimator's params file (+ --namespace); replay reads the
wrench's frame_id. Before, replay ignored joint_states_topic and no command could read such a bag,
and a TCP-frame wrench was read as tool0 (issue 11 part 5)."""

from __future__ import annotations

import json

import pytest
import yaml

from delan_ros import topics as T
from delan_ros.cli import main
from delan_ros.data.bags import BagWriter, read_bag
from delan_ros.data.topic_map import parse_topics, resolve, topic_map
from delan_ros.resources import resource_dir
from delan_ros.robot.params import JOINT_NAMES


def test_topic_names_resolve_like_ros() -> None:
    assert resolve("joint_states", "/ur") == "/ur/joint_states"
    assert resolve("/joint_states", "/ur") == "/joint_states"
    assert resolve("delan/x") == "/delan/x"
    assert parse_topics("joint_states=/ur/joint_states, wrench_topic=ft/wrench", "/ur") == {
        T.JOINT_STATES: "/ur/joint_states", T.WRENCH: "/ur/ft/wrench"}
    assert topic_map({"joint_states_topic": "joint_states"}, None, "/ur")[T.MOTOR_CURRENTS] == \
        "/ur/motor_currents"
    assert topic_map({"joint_states_topic": "joint_states"}) == {}  # the CONTRACT names
    # --topics wins over the params file
    assert topic_map({"joint_states_topic": "/a"}, "joint_states=/b")[T.JOINT_STATES] == "/b"
    for bad in ("joint_states", "speed=/x", "joint_states="):
        with pytest.raises(ValueError):
            parse_topics(bad)


@pytest.fixture(scope="module")
def namespaced_bag(tmp_path_factory):
    """The bundled real UR10e slice as a driver in /ur with tf_prefix ur_ would record it."""
    rec = read_bag(resource_dir("bags") / "ur10e_identification_slice.mcap", "ur10e")
    names = ["ur_" + n for n in JOINT_NAMES]
    path = tmp_path_factory.mktemp("ns") / "ur.mcap"
    with BagWriter(path) as bag:
        for k, s in enumerate(rec.stamps[:1200].tolist()):
            bag.write_joint_state("/ur/joint_states", s, names, rec.q[k], rec.qd[k])
            bag.write_joint_state("/ur/motor_currents", s, names, effort=rec.current[k])
    return path


def test_replay_evaluate_diagnose_take_the_topics(namespaced_bag, tmp_path, capsys) -> None:
    bag = str(namespaced_bag)
    out = str(tmp_path / "o.mcap")
    assert main(["replay", bag, "--model", "nominal", "--out", out]) == 1
    assert "/joint_states is missing" in capsys.readouterr().err
    assert main(["replay", bag, "--model", "nominal", "--out", out, "--report",
                 str(tmp_path / "r.json"), "--topics",
                 "joint_states=/ur/joint_states,motor_currents=/ur/motor_currents"]) == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["samples"] == 1200 and report["current_source"] == "/ur/motor_currents"
    # the currents topic is known as such: effort_is (joint_states effort) does not apply to it
    assert main(["replay", bag, "--model", "nominal", "--out", out, "--report",
                 str(tmp_path / "t.json"), "--effort-is", "torque", "--topics",
                 "joint_states=/ur/joint_states,motor_currents=/ur/motor_currents"]) == 0
    assert json.loads((tmp_path / "t.json").read_text())["r2"] == report["r2"]
    # the estimator's params file, as the node ran in the namespace (relative names)
    params = tmp_path / "est.yaml"
    params.write_text(yaml.safe_dump({"estimator": {"ros__parameters": {
        "joint_states_topic": "joint_states", "motor_currents_topic": "motor_currents"}}}))
    model = str(resource_dir("trained_models") / "ur10e_delan_motor.pt")
    assert main(["evaluate", model, bag, "--report", str(tmp_path / "e.json"), "--params-file",
                 str(params), "--namespace", "/ur"]) == 0
    assert json.loads((tmp_path / "e.json").read_text())["r2_mean"] > 0.95
    assert main(["replay", bag, "--model", "nominal", "--out", out, "--params-file", str(params),
                 "--namespace", "/ur"]) == 0
    assert main(["diagnose", bag, "--robot", "ur10e", "--report", str(tmp_path / "d.json"),
                 "--topics", "joint_states=/ur/joint_states,motor_currents=/ur/motor_currents"]) == 0
    assert json.loads((tmp_path / "d.json").read_text())["samples"] == 1200
    capsys.readouterr()


def test_replay_reads_the_wrench_frame_id(tmp_path, capsys) -> None:
    """A driver bag with the wrench in tool0_controller: with the params file's tcp_offset it is
    moved to tool0 (J^T F of the moved wrench); an unknown frame: not used, with a warning."""
    import numpy as np

    from delan_ros.estimation.contacts import synthesize
    from delan_ros.data.wrench_frame import wrench_tcp_to_tool0
    from delan_ros.robot.model import load_robot

    robot = load_robot("ur10e")
    d = synthesize(robot, 1.0, seed=3)
    w_tcp = np.random.default_rng(0).normal(0, 20, (d.stamps.shape[0], 6))
    offset = [0.0, 0.02, 0.12, 0.0, 0.4, 0.0]
    params = tmp_path / "est.yaml"
    params.write_text(yaml.safe_dump({"estimator": {"ros__parameters": {"tcp_offset": offset}}}))
    for frame in ("tool0_controller", "camera_link"):
        bag = tmp_path / f"{frame}.mcap"
        with BagWriter(bag) as w:
            for k, s in enumerate(d.stamps.tolist()):
                w.write_joint_state(T.JOINT_STATES, s, JOINT_NAMES, d.q[k], d.qd[k], d.current[k])
                w.write_wrench(T.WRENCH, s, w_tcp[k], frame_id=frame)
        report = tmp_path / f"{frame}.json"
        assert main(["replay", str(bag), "--model", "nominal", "--out", str(tmp_path / "o.mcap"),
                     "--report", str(report), "--params-file", str(params)]) == 0
        out = json.loads(report.read_text())
        if frame == "tool0_controller":
            w_tool0 = wrench_tcp_to_tool0(w_tcp, offset)
            jtf = robot.wrench_torque_batch(d.q, w_tool0)
            np.testing.assert_allclose(out["sensor_comparison"]["JtF"]["rms"],
                                       np.sqrt(np.mean(jtf ** 2, 0)), rtol=1e-9)
            np.testing.assert_allclose(read_bag(tmp_path / "o.mcap", "ur10e").wrench, w_tool0)
        else:
            assert "sensor_comparison" not in out
            assert any("unknown frame 'camera_link'" in w for w in out["warnings"])
    capsys.readouterr()
