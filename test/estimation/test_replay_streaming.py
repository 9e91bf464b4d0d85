"""``delan replay`` streams the bag (issue 23 point 11): read in pieces, estimated and written piece
by piece, with the same results as the whole bag at once (the memory figure: bench/
bench_replay_memory.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from delan_ros import topics as T
from delan_ros.data.bagreader import read_bag, read_bag_chunks
from delan_ros.data.bags import iter_messages, write_recording
from delan_ros.data.bagwriter import BagWriter
from delan_ros.data.recording import Recording
from delan_ros.estimation.contacts import synthesize
from delan_ros.estimation.core import EstimatorConfig, load_estimator_params
from delan_ros.estimation.replay import replay
from delan_ros.resources import params_path
from delan_ros.robot.model import load_robot


@pytest.fixture(scope="module")
def contact_run():
    return synthesize(load_robot("ur10e"), 1.6, n_contacts=2, force_n=25.0, contact_s=0.2,
                      quiet_s=0.5, seed=21)


@pytest.fixture(scope="module")
def skewed_bag(tmp_path_factory, contact_run):
    """Currents on other stamps (interpolated), starting later and ending earlier than the joint
    states (trimmed), and a wrench at half the rate."""
    d = contact_run
    names = load_robot("ur10e").joint_names
    path = tmp_path_factory.mktemp("streaming") / "skewed.mcap"
    offset = 700_000  # 0.7 ms
    with BagWriter(path) as bag:
        for k, s in enumerate(d.stamps.tolist()):
            bag.write_joint_state(T.JOINT_STATES, s, names, d.q[k], d.qd[k])
            if 20 <= k < len(d.stamps) - 15:
                bag.write_joint_state(T.MOTOR_CURRENTS, s + offset, names, effort=d.current[k])
            if k % 2 == 0:
                bag.write_wrench(T.WRENCH, s + offset, d.wrench[k], "tool0")
    return path


@pytest.mark.parametrize("chunk", [2, 97, 256, 10_000])
def test_pieces_put_together_are_the_whole_recording(skewed_bag, chunk) -> None:
    whole = read_bag(skewed_bag, "ur10e", extras=False, kinematics=False)
    pieces = list(read_bag_chunks(skewed_bag, "ur10e", chunk=chunk))
    assert (len(pieces) > 1) == (chunk < len(whole))
    assert whole.meta["alignment"] == {T.MOTOR_CURRENTS: "interpolated", T.WRENCH: "interpolated"}
    for field in ("stamps", "q", "qd", "current", "wrench"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, field) for p in pieces]),
                                      getattr(whole, field), err_msg=field)
    assert all(p.meta["frame_ids"] == whole.meta["frame_ids"] for p in pieces)


def test_streamed_replay_equals_the_whole_bag_at_once(contact_run, tmp_path) -> None:
    d = contact_run
    bag = tmp_path / "run.mcap"
    write_recording(bag, Recording(stamps=d.stamps, q=d.q, qd=d.qd, current=d.current,
                                   wrench=d.wrench))
    config = EstimatorConfig.from_params(load_estimator_params(params_path("estimator_sim")))
    results = {}
    for name, chunk in (("whole", 10 ** 9), ("pieces", 300)):
        results[name] = replay(bag, "nominal", tmp_path / f"{name}.mcap", chunk=chunk,
                               config=config, report_path=tmp_path / f"{name}.json")
    whole, pieces = results["whole"], results["pieces"]
    a, b = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("whole", "pieces"))
    assert a["samples"] == b["samples"] == len(d.stamps)
    assert a["collision"]["count"] == b["collision"]["count"] >= 2
    assert a["collision"]["events"] == b["collision"]["events"]
    for key in ("nmse", "r2", "rmse_current"):
        np.testing.assert_allclose(b[key], a[key], rtol=1e-9, atol=1e-12, err_msg=key)
    for group in ("external_torque", "residual", "wrench"):
        for stat in ("mean", "std", "rms", "max_abs"):
            np.testing.assert_allclose(b[group][stat], a[group][stat], rtol=1e-9, atol=1e-12,
                                       err_msg=f"{group} {stat}")
    np.testing.assert_allclose(b["sensor_comparison"]["rmse_ext_vs_JtF"],
                               a["sensor_comparison"]["rmse_ext_vs_JtF"], rtol=1e-9)
    for field in ("predicted_current", "external_torque", "residual", "wrench"):
        np.testing.assert_allclose(getattr(pieces.output, field), getattr(whole.output, field),
                                   rtol=1e-9, atol=1e-12, err_msg=field)
    np.testing.assert_array_equal(pieces.output.collision, whole.output.collision)
    counts = [sum(1 for _ in iter_messages(tmp_path / f"{n}.mcap", [T.EXTERNAL_TORQUE]))
              for n in ("whole", "pieces")]
    assert counts == [len(d.stamps)] * 2


def test_the_cli_replay_keeps_no_outputs(contact_run, tmp_path, monkeypatch) -> None:
    """``delan replay`` asks the replay to keep nothing per sample (the memory stays bounded)."""
    import delan_ros.estimation.replay as module
    from delan_ros.cli import main

    d = contact_run
    bag = tmp_path / "run.mcap"
    write_recording(bag, Recording(stamps=d.stamps, q=d.q, qd=d.qd, current=d.current))
    seen = {}
    real = module.replay

    def spy(*args, **kwargs):
        result = real(*args, **kwargs)
        seen["output"] = result.output
        return result

    monkeypatch.setattr(module, "replay", spy)
    assert main(["replay", str(bag), "--model", "nominal", "--out", str(tmp_path / "o.mcap")]) == 0
    assert "output" in seen and seen["output"] is None
