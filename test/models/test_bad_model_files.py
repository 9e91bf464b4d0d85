"""One table of bad model files (issue 23 point 4, issue 20 point 2): each is refused at load with
one reason; ``delan replay`` prints one ERROR line and exits nonzero; the estimator node publishes
no estimate (never NaN) and reports ERROR with the reason on /diagnostics. A model without a
``robot`` parameter gives the node its robot (test/nodes/test_estimator_node.py)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import pytest
import torch

from delan_ros.models.modelfile import load_checkpoint_model

REPO = Path(__file__).resolve().parents[2]
MODEL = REPO / "trained_models" / "ur10e_delan_motor.pt"
BAG = REPO / "bags" / "ur10e_test_same_slice.mcap"


def _edited(edit: Callable[[dict], None]) -> Callable[[Path], Path]:
    def write(folder: Path) -> Path:
        raw = torch.load(MODEL, map_location="cpu", weights_only=True)
        edit(raw)
        path = folder / "model.pt"
        torch.save(raw, path)
        return path
    return write


def _bytes(data: Callable[[bytes], bytes]) -> Callable[[Path], Path]:
    def write(folder: Path) -> Path:
        path = folder / "model.pt"
        path.write_bytes(data(MODEL.read_bytes()))
        return path
    return write


def _poison(key: str, value: float) -> Callable[[dict], None]:
    def edit(raw: dict) -> None:
        tensor = raw["state_dict"][key].clone()
        tensor.view(-1)[3] = value
        raw["state_dict"][key] = tensor
    return edit


def _group(group: str, key: str) -> Callable[[dict], None]:
    def edit(raw: dict) -> None:
        values = list(raw[group][key])
        values[1] = float("nan")
        raw[group][key] = values
    return edit


# (case, file builder, robot asked for ("" none), what the reason says)
BAD_MODELS = [
    ("nan weight", _edited(_poison("lv.W1", float("nan"))), "",
     "non-finite value(s) (NaN/inf) in weight 'lv.W1'"),
    ("inf weight", _edited(_poison("mf_kv_raw", float("inf"))), "", "in weight 'mf_kv_raw'"),
    ("-inf weight", _edited(_poison("sd", -float("inf"))), "", "in weight 'sd'"),
    ("nan normalisation", _edited(_group("normalisation", "current_std")), "",
     "normalisation 'current_std'"),
    ("nan drive gain", _edited(_group("robot_params", "drive_gain")), "",
     "robot_params 'drive_gain'"),
    ("not a model", _bytes(lambda _: b"not a model"), "", "not a delan model file"),
    ("truncated", _bytes(lambda b: b[: len(b) // 2]), "", "not a delan model file"),
    ("another robot", _bytes(lambda b: b), "ur5", "trained for robot 'ur10e', not 'ur5'"),
]
IDS = [case for case, *_ in BAD_MODELS]
# the loader already refused unreadable files and other robots: its test covers non-finite numbers
NON_FINITE = [row for row in BAD_MODELS if row[0].startswith(("nan", "inf", "-inf"))]


@pytest.fixture(scope="module", autouse=True)
def bundled_model():
    if not MODEL.is_file():
        pytest.skip("bundled model missing")


@pytest.mark.parametrize("case, build, robot, reason", NON_FINITE, ids=[r[0] for r in NON_FINITE])
def test_bad_model_file_is_refused_by_the_loader_and_replay(tmp_path, capsys, case, build, robot,
                                                            reason) -> None:
    from delan_ros.cli import main

    path = build(tmp_path)
    with pytest.raises(ValueError) as info:
        load_checkpoint_model(path, robot=robot or None)
    assert reason in str(info.value)
    args = ["replay", str(BAG), "--model", str(path), "--out", str(tmp_path / "out.mcap")]
    code = main(args + (["--robot", robot] if robot else []))
    err = capsys.readouterr().err.strip().splitlines()
    assert code != 0
    assert len(err) == 1 and err[0].startswith("ERROR:") and reason in err[0], err
    assert not (tmp_path / "out.mcap").exists()


@pytest.fixture(scope="module")
def ros():
    rclpy = pytest.importorskip("rclpy")
    rclpy.init()
    yield rclpy
    rclpy.shutdown()


def _diagnostics(ros, node):
    """The node's next /diagnostics status, received over DDS."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    def spin_until(ex, done, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        return done()

    listener = ros.create_node("test_model_diagnostics")
    got = []
    listener.create_subscription(DiagnosticArray, "/diagnostics",
                                 lambda m: got.extend(s for s in m.status
                                                      if s.name == "delan_ros: estimator"), 10)
    ex = SingleThreadedExecutor()
    ex.add_node(listener)
    try:
        assert spin_until(ex, lambda: node.pub_diag.get_subscription_count() >= 1, 20.0)
        node.publish_diagnostics()
        assert spin_until(ex, lambda: bool(got), 10.0)
        return got[-1]
    finally:
        ex.shutdown()
        listener.destroy_node()


@pytest.mark.parametrize("case, build, robot, reason", BAD_MODELS, ids=IDS)
def test_node_with_a_bad_model_file_estimates_nothing_and_reports_error(ros, tmp_path, case, build,
                                                                        robot, reason) -> None:
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.parameter import Parameter

    from delan_ros.nodes.estimator import EstimatorNode

    params = [Parameter("model", value=str(build(tmp_path))),
              Parameter("diagnostics_period_s", value=3600.0)]
    node = EstimatorNode(parameter_overrides=params + ([Parameter("robot", value=robot)]
                                                       if robot else []))
    try:
        assert node.core is None  # no fallback to another model
        assert not list(node.subscriptions)  # nothing is estimated, nothing published but diagnostics
        assert [p.topic_name for p in node.publishers if "diagnostics" in p.topic_name] \
            == ["/diagnostics"]
        assert not [p for p in node.publishers if "delan" in p.topic_name]
        status = _diagnostics(ros, node)
        assert status.level == DiagnosticStatus.ERROR
        assert reason in status.message and "NOT estimating" in status.message, status.message
        refused = node.set_parameters([Parameter("payload_mass", value=1.0)])[0]
        assert not refused.successful and "restart" in refused.reason
    finally:
        node.destroy_node()
