"""``delan replay``: outputs bag with the four topics per input sample, report fields, CLI summary."""

from __future__ import annotations

import json

import numpy as np
import pytest

from delan_ros import topics as T
from delan_ros.cli import main
from delan_ros.data.bags import bag_topics, iter_messages, write_recording
from delan_ros.data.recording import Recording
from delan_ros.estimation.contacts import synthesize
from delan_ros.estimation.core import EstimatorConfig, load_estimator_params
from delan_ros.estimation.replay import replay
from delan_ros.resources import params_path
from delan_ros.robot.model import load_robot


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    d = synthesize(load_robot("ur10e"), 3.0, n_contacts=2, force_n=25.0, seed=12)
    rec = Recording(stamps=d.stamps, q=d.q, qd=d.qd, current=d.current, wrench=d.wrench)
    path = tmp_path_factory.mktemp("replay") / "sim.mcap"
    write_recording(path, rec)
    return path, d


def test_replay_writes_outputs_and_report(bag, tmp_path) -> None:
    path, d = bag
    out = tmp_path / "out.mcap"
    sim = EstimatorConfig.from_params(load_estimator_params(params_path("estimator_sim")))
    result = replay(path, "nominal", out, report_path=tmp_path / "r.json", config=sim)
    report = json.loads((tmp_path / "r.json").read_text())
    assert len(report["nmse"]) == 6 and len(report["r2"]) == 6
    assert report["r2_mean"] == pytest.approx(np.mean(report["r2"]))
    assert min(report["r2"][:3]) > 0.9  # exact model, 0.05 A noise, contacts unmodelled
    assert report["collision"]["count"] == 2
    assert report["throughput"]["samples_per_s"] > 0
    assert "sensor_comparison" in report
    by_topic: dict[str, list[int]] = {}
    for topic, stamp, _ in iter_messages(out):
        by_topic.setdefault(topic, []).append(stamp)
    for topic in T.OUTPUT_TOPICS:
        assert by_topic[topic] == d.stamps.tolist(), topic
    assert by_topic[T.JOINT_STATES] == d.stamps.tolist()
    flags = [m.data for t, _, m in iter_messages(out, [T.COLLISION])]
    np.testing.assert_array_equal(flags, result.output.collision)


def test_cli_replay_prints_summary(bag, tmp_path, capsys) -> None:
    path, _ = bag
    out = tmp_path / "cli.mcap"
    code = main(["replay", str(path), "--model", "nominal", "--out", str(out), "--report",
                 str(tmp_path / "cli.json"), "--outputs-only", "--plots", str(tmp_path / "plots"),
                 "--params", str(params_path("estimator_sim"))])
    text = capsys.readouterr().out
    assert code == 0
    assert "r2_mean" in text and f"output bag: {out}" in text and "collisions: 2" in text
    assert (tmp_path / "plots" / "currents.png").is_file()
    topics = {t for t, _, _ in iter_messages(out)}
    assert topics == set(T.OUTPUT_TOPICS)


def test_cli_replay_errors(bag, tmp_path, capsys) -> None:
    path, _ = bag
    assert main(["replay", str(path), "--model", "nominal", "--out", str(path)]) == 1
    assert "ERROR:" in capsys.readouterr().err
    bogus = tmp_path / "bogus.pt"
    bogus.write_bytes(b"x")
    assert main(["replay", str(path), "--model", str(bogus), "--out", str(tmp_path / "o.mcap")]) == 1
    assert "ERROR:" in capsys.readouterr().err


def test_cli_effort_is_torque(tmp_path, capsys) -> None:
    """A UR driver bag with joint torques in /joint_states effort and no /motor_currents."""
    from delan_ros.data.bags import BagWriter

    robot = load_robot("ur10e")
    d = synthesize(robot, 2.0, seed=14)
    torque = robot.torque(d.current)
    bag = tmp_path / "ur_driver.mcap"
    with BagWriter(bag) as w:
        for k, s in enumerate(d.stamps.tolist()):
            w.write_joint_state(T.JOINT_STATES, s, robot.joint_names, d.q[k], d.qd[k], torque[k])
    reports = {}
    for kind in ("torque", "current"):
        out = tmp_path / f"{kind}.json"
        assert main(["replay", str(bag), "--model", "nominal", "--out", str(tmp_path / f"{kind}.mcap"),
                     "--report", str(out), "--effort-is", kind, "--outputs-only"]) == 0
        reports[kind] = json.loads(out.read_text())
    assert min(reports["torque"]["r2"][:3]) > 0.9
    assert not any("effort_is" in w for w in reports["torque"].get("warnings", []))
    assert "effort_is: torque" in reports["current"]["warnings"][0]
    assert "WARNING" in capsys.readouterr().out


def test_readme_main_job(tmp_path, capsys) -> None:
    """README: replay the bundled held-out bag with the bundled trained model."""
    from delan_ros.resources import resource_dir

    bag = resource_dir("bags") / "ur10e_test_same_slice.mcap"
    model = resource_dir("trained_models") / "ur10e_delan_motor.pt"
    out = tmp_path / "replay.mcap"
    assert main(["replay", str(bag), "--model", str(model), "--out", str(out), "--report",
                 str(tmp_path / "replay.json")]) == 0
    text = capsys.readouterr().out
    report = json.loads((tmp_path / "replay.json").read_text())
    assert report["r2_mean"] > 0.98 and f"output bag: {out}" in text
    # every output topic of CONTRACT section 2 is in the output bag, one message per input sample
    topics = bag_topics(out)
    assert all(topics[name] == (T.MSG_TYPES[name], 2500) for name in T.OUTPUT_TOPICS)


def test_replay_reads_and_writes_rosbag2_directories(bag, tmp_path) -> None:
    path, d = bag
    from delan_ros.data.bags import read_bag

    rec = read_bag(path, robot="ur10e")
    sqlite_dir = tmp_path / "in_sqlite"
    write_recording(sqlite_dir, rec, storage="sqlite3")
    out_dir = tmp_path / "out_dir"
    replay(sqlite_dir, "nominal", out_dir, with_inputs=False)
    assert out_dir.is_dir()
    stamps = [s for _, s, _ in iter_messages(out_dir, [T.COLLISION_RESIDUAL])]
    assert stamps == d.stamps.tolist()


def test_replay_and_evaluate_draw_currents_alike(tmp_path):
    """Issue 20.9: replay's currents.png said "joint 0..5" and no R2, where evaluate's had joint
    names and R2. One figure for both: joint names, each joint's R2, the mean in the title."""
    from delan_ros.data.bags import read_bag
    from delan_ros.metrics import r2
    from delan_ros.resources import resource_dir
    from delan_ros.training.evaluation import currents_figure

    rec = read_bag(resource_dir("bags") / "ur10e_test_same_slice.mcap")
    predicted = rec.current + 0.3 * np.sin(rec.t)[:, None]
    names = [f"j{k}_joint" for k in range(6)]
    fig = currents_figure(rec.t, rec.current, predicted, title="x", joint_names=names)
    score = r2(rec.current, predicted)
    for ax, name, value in zip(fig.axes, names, score):
        assert ax.get_ylabel().startswith(name)
        assert f"R² {value:.4f}" in [t.get_text() for t in ax.texts]
    assert fig._suptitle.get_text() == f"x: mean R² {np.mean(score):.4f}"
