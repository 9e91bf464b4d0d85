"""One reading of a bag's wrench frame for every command (issue 11, "beside the UR driver").

The same simulated run (currents with the contact torque J^T F of a tool0 wrench) is written once
with the wrench in tool0 and again as the UR driver publishes it: in ``tool0_controller``, the TCP
0.2 m along z and tilted 0.5 rad about x, moment about the TCP. The test moves the wrench to the
TCP by hand (not with the code under test). ``delan evaluate`` / ``diagnose`` / ``replay`` must
see the same tool0 wrench in both, with the TCP offset from the params file or from the driver's
TCP pose; a wrench in an unknown frame is not used, with one warning. Before, evaluate and
diagnose read any frame as tool0 and replay knew the TCP offset only from the params file.
"""

from __future__ import annotations

import json
import logging

import numpy as np
import pinocchio as pin
import pytest
import yaml

from delan_ros import topics as T
from delan_ros.cli import main
from delan_ros.data.bags import BagWriter, read_bag
from delan_ros.data.datasets import load_dataset
from delan_ros.sim.overlay import write_overlay
from delan_ros.estimation.core import load_estimator_params
from delan_ros.data.wrench_frame import frames_from_params
from delan_ros.robot.model import load_robot
from delan_ros.robot.params import JOINT_NAMES
from delan_ros.sim.effects import apply_effects

RATE = 100.0
TCP_P = np.array([0.0, 0.0, 0.2])  # TCP in tool0 [m]
TCP_ANGLE = 0.5  # TCP axes: tool0 axes turned about x [rad]
TCP_R = np.array([[1.0, 0.0, 0.0],
                  [0.0, np.cos(TCP_ANGLE), -np.sin(TCP_ANGLE)],
                  [0.0, np.sin(TCP_ANGLE), np.cos(TCP_ANGLE)]])
TCP_OFFSET = [0.0, 0.0, 0.2, TCP_ANGLE, 0.0, 0.0]  # as the pendant gives it (rotation vector)


def _run(robot, duration: float = 30.0, seed: int = 5):
    """Multi-sine motion, a slowly varying contact wrench in tool0, currents with J^T F."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration * RATE)) / RATE
    w = 2 * np.pi * 0.08 * np.arange(1, 5)
    amp = rng.uniform(0.05, 0.25, (6, 4))
    phase = rng.uniform(0, 2 * np.pi, (6, 4))
    arg = t[:, None, None] * w + phase[None]
    q = np.array([0.0, -1.4, 1.2, -1.3, -1.57, 0.0]) + np.sum(amp * np.sin(arg), axis=2)
    qd = np.sum(amp * w * np.cos(arg), axis=2)
    qdd = -np.sum(amp * w ** 2 * np.sin(arg), axis=2)
    scale = np.array([30.0, 30.0, 30.0, 3.0, 3.0, 3.0])
    wrench = scale * np.sin(2 * np.pi * 0.11 * t[:, None] * rng.uniform(0.5, 1.5, 6)
                            + rng.uniform(0, 6.3, 6))
    current = apply_effects(robot, q, qd, qdd, {"external_wrench": {}}, wrench=wrench)
    current = current + rng.normal(0.0, 0.01, current.shape)
    stamps = 1_000_000_000 + np.round(t * 1e9).astype(np.int64)
    return stamps, q, qd, current, wrench


def _at_tcp(wrench: np.ndarray) -> np.ndarray:
    """The tool0 wrench as the driver gives it: TCP axes, moment about the TCP (by hand)."""
    force, moment = wrench[:, :3], wrench[:, 3:]
    return np.hstack([force @ TCP_R, (moment - np.cross(TCP_P, force)) @ TCP_R])


def _write(path, run, wrench=None, frame="tool0", prefix="", pose_topic=None, robot=None):
    stamps, q, qd, current, _ = run
    names = [prefix + n for n in JOINT_NAMES]
    with BagWriter(path, metadata={"robot": "ur10e"}) as bag:
        for k, s in enumerate(stamps.tolist()):
            bag.write_joint_state(T.JOINT_STATES, s, names, q[k], qd[k], current[k])
            if wrench is not None:
                bag.write_wrench(T.WRENCH, s, wrench[k], frame_id=frame)
            if pose_topic is not None:  # the driver's TCP pose in base
                tool0 = robot.fk(q[k])
                pos, rot = tool0.position, tool0.rotation
                quat = pin.Quaternion(rot @ TCP_R).coeffs()  # x, y, z, w
                bag.write_pose(pose_topic, s, np.concatenate([pos + rot @ TCP_P, quat]))
    return path


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    robot = load_robot("ur10e")
    run = _run(robot)
    folder = tmp_path_factory.mktemp("wframe")
    w_tool0, w_tcp = run[4], _at_tcp(run[4])
    params = folder / "est.yaml"
    params.write_text(yaml.safe_dump({"estimator": {"ros__parameters": {"tcp_offset": TCP_OFFSET}}}))
    overlay = write_overlay(folder / "unit.yaml", "ur10e", {"external_wrench": {}})
    return {
        "run": run, "robot": robot, "params": str(params), "overlay": str(overlay),
        "tool0": str(_write(folder / "tool0.mcap", run, w_tool0)),
        # the driver with tf_prefix ur_ and the TCP offset in the estimator's params file
        "tcp_param": str(_write(folder / "tcp_param.mcap", run, w_tcp, "ur_tool0_controller", "ur_")),
        # no tcp_offset: the driver's TCP pose (in namespace /ur) gives it
        "tcp_pose": str(_write(folder / "tcp_pose.mcap", run, w_tcp, "tool0_controller",
                               pose_topic="/ur" + T.TCP_POSE_BROADCASTER, robot=robot)),
        "unknown": str(_write(folder / "unknown.mcap", run, w_tool0, "camera_link")),
        "none": str(_write(folder / "none.mcap", run)),
    }


def _evaluate(bags, tmp_path, name, *extra):
    report = tmp_path / f"{name}.json"
    assert main(["evaluate", bags["overlay"], bags[name], "--report", str(report), *extra]) == 0
    return json.loads(report.read_text())


def test_evaluate_reads_the_wrench_in_its_frame(bags, tmp_path, caplog, capsys) -> None:
    """Same metrics in tool0 and in tool0_controller (offset from params / from the TCP pose);
    an unknown frame: the metrics of no wrench at all, and one warning line naming the frame."""
    ref = _evaluate(bags, tmp_path, "tool0")
    without = _evaluate(bags, tmp_path, "none")
    assert ref["r2_mean"] > 0.99 and without["r2_mean"] < ref["r2_mean"] - 0.01  # the wrench matters
    for name, extra in (("tcp_param", ("--params-file", bags["params"])), ("tcp_pose", ())):
        got = _evaluate(bags, tmp_path, name, *extra)
        np.testing.assert_allclose(got["nmse"], ref["nmse"], rtol=1e-7, err_msg=name)
        np.testing.assert_allclose(got["r2"], ref["r2"], rtol=1e-9, err_msg=name)
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        got = _evaluate(bags, tmp_path, "unknown")
    lines = [r.getMessage() for r in caplog.records if "camera_link" in r.getMessage()]
    assert len(lines) == 1 and "unknown frame 'camera_link'" in lines[0] and "not used" in lines[0]
    np.testing.assert_allclose(got["nmse"], without["nmse"], rtol=1e-12)
    capsys.readouterr()


def _external_wrench(bags, tmp_path, name, *extra):
    report = tmp_path / f"d_{name}.json"
    assert main(["diagnose", bags[name], "--robot", "ur10e", "--report", str(report), *extra]) == 0
    out = json.loads(report.read_text())
    return [f for f in out["findings"] if f["effect"] == "external_wrench"], out


def test_diagnose_finds_the_same_external_wrench(bags, tmp_path, caplog, capsys) -> None:
    ref, ref_report = _external_wrench(bags, tmp_path, "tool0")
    assert len(ref) == 1  # the hidden contact, found on the tool0 bag
    got, report = _external_wrench(bags, tmp_path, "tcp_param", "--params-file", bags["params"])
    assert got == ref
    assert report["extended"]["r2_mean"] == pytest.approx(ref_report["extended"]["r2_mean"],
                                                          abs=1e-9)
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        got, _ = _external_wrench(bags, tmp_path, "unknown")
    assert got == []  # no wrench: the effect cannot be tried
    assert sum("unknown frame 'camera_link'" in r.getMessage() for r in caplog.records) == 1
    capsys.readouterr()


def test_replay_and_training_data_take_the_offset_from_the_tcp_pose(bags, tmp_path, capsys) -> None:
    """Without tcp_offset, replay and load_dataset (delan train's reader) measure the TCP offset
    from the driver's TCP pose against the flange FK: the tool0 wrench of the run comes out."""
    w_tool0 = bags["run"][4]
    out = tmp_path / "o.mcap"
    assert main(["replay", bags["tcp_pose"], "--model", "nominal", "--out", str(out)]) == 0
    np.testing.assert_allclose(read_bag(out, "ur10e").wrench, w_tool0, atol=1e-9)
    for name, params in (("tcp_pose", None), ("tcp_param", bags["params"])):
        frames = frames_from_params(load_estimator_params(params)) if params else None
        ds = load_dataset([bags[name]], "ur10e", frames=frames)
        np.testing.assert_allclose(ds.wrench, w_tool0, atol=1e-9, err_msg=name)
    capsys.readouterr()


def test_without_an_offset_or_with_mixed_frames_the_wrench_is_dropped(bags, tmp_path) -> None:
    from delan_ros.data.bag_wrench import wrench_in_tool0

    run = bags["run"]
    rec = read_bag(_write(tmp_path / "tcp.mcap", run, _at_tcp(run[4]), "tool0_controller"), "ur10e")
    assert rec.meta["frame_ids"] == {T.WRENCH: ["tool0_controller"]}
    kept, warning = wrench_in_tool0(rec)
    assert kept.wrench is None and "no TCP offset" in warning and "--params-file" in warning
    mixed = tmp_path / "mixed.mcap"
    stamps, q, qd, current, wrench = run
    with BagWriter(mixed) as bag:
        for k, s in enumerate(stamps[:50].tolist()):
            bag.write_joint_state(T.JOINT_STATES, s, JOINT_NAMES, q[k], qd[k], current[k])
            bag.write_wrench(T.WRENCH, s, wrench[k], frame_id="tool0" if k < 30 else "base")
    kept, warning = wrench_in_tool0(read_bag(mixed, "ur10e"))
    assert kept.wrench is None and "several frames ['tool0', 'base']" in warning
