"""Model files (identity checks), evaluation metrics and the train / evaluate / bench verbs."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from delan_ros.cli import main
from delan_ros.models.inference import DynamicsModel, NominalModel, load_model
from delan_ros.models.trained import TrainedModel
from delan_ros.models.zoo import ModelConfig, Normalisation, ZooModel
from delan_ros.robot import load_robot
from delan_ros.models.modelfile import save_model
from delan_ros.training.evaluation import current_metrics

sys.path.insert(0, str(Path(__file__).parent))
from nominal_data import nominal_dataset  # noqa: E402


def _saved(tmp_path: Path, name: str = "delan-mkf") -> tuple[Path, TrainedModel]:
    p = load_robot("ur10e").params
    net = ZooModel(name, ModelConfig(hidden=(8,), kin_hidden=(8,)), gear_ratio=p.gear_ratio,
                   drive_gain=p.drive_gain, max_torque=p.max_torque, norm=Normalisation(), seed=3)
    with torch.no_grad():
        for param in net.parameters():
            param.add_(0.1)
    model = TrainedModel(net, robot="ur10e", joint_names=p.joint_names,
                         meta={"data": {"samples": 1}, "metrics": {"x": 1.0}}, robot_model=load_robot("ur10e"))
    path = save_model(tmp_path / "m.pt", model, gear_ratio=p.gear_ratio, max_torque=p.max_torque,
                      drive_gain=p.drive_gain)
    return path, model


def test_model_file_round_trip_and_identity(tmp_path: Path) -> None:
    path, model = _saved(tmp_path)
    loaded = load_model(path, robot="ur10e")
    assert isinstance(loaded, DynamicsModel)
    assert loaded.robot == "ur10e" and loaded.joint_names == model.joint_names
    rng = np.random.default_rng(0)
    q, qd, qdd, w = (rng.normal(size=(7, 6)) for _ in range(4))
    a, b = model.predict(q, qd, qdd, w), loaded.predict(q, qd, qdd, w)
    for key in ("current", "tau", "H", "Hdot", "c", "g", "tau_external", "tau_friction"):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.tau, a.tau_inertial + a.tau_coriolis + a.tau_gravity + a.tau_friction
                               + a.tau_external, atol=1e-9)
    np.testing.assert_allclose(a.current * loaded.drive_gain, a.tau, rtol=1e-12)
    one = loaded.predict(q[0], qd[0], qdd[0], w[0])
    assert one.current.shape == (1, 6) and one.H.shape == (1, 6, 6)
    with pytest.raises(ValueError, match="trained for robot 'ur10e'"):
        load_model(path, robot="ur5")
    from delan_ros.models.modelfile import load_checkpoint_model

    with pytest.raises(ValueError, match="expects joints"):
        load_checkpoint_model(path, joint_names=list(reversed(model.joint_names)))
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not a delan model file"):
        load_model(bad)
    torch.save({"format": "something else"}, bad)
    with pytest.raises(ValueError, match="not a delan model file"):
        load_model(bad)


@pytest.mark.parametrize("name", ["smm-c", "delan-ffnn"])
def test_model_file_from_before_the_blackbox_skip_loads_without_it(tmp_path: Path, name: str) -> None:
    path, model = _saved(tmp_path, name)
    key = f"{model.net.blackbox_key}_lin"
    raw = torch.load(path, weights_only=True)
    assert model.net.config.blackbox_skip == "coulomb" and key in raw["state_dict"]
    del raw["model_config"]["blackbox_skip"], raw["state_dict"][key]  # as written before the skip
    torch.save(raw, path)
    loaded = load_model(path, robot="ur10e")
    assert loaded.net.config.blackbox_skip == "none" and key not in loaded.net.state_dict()
    rng = np.random.default_rng(1)
    q, qd, qdd = (rng.normal(size=(5, 6)) for _ in range(3))
    with_skip = model.predict(q, qd, qdd).current
    with torch.no_grad():
        model.net.get_parameter(key).zero_()  # a zero skip is the old model
    zero = TrainedModel(model.net, robot="ur10e", joint_names=model.joint_names, robot_model=load_robot("ur10e"))
    np.testing.assert_allclose(loaded.predict(q, qd, qdd).current, zero.predict(q, qd, qdd).current,
                               rtol=1e-12, atol=1e-12)
    assert not np.allclose(with_skip, zero.predict(q, qd, qdd).current)


def test_nominal_model_matches_rnea_and_bad_input() -> None:
    robot = load_robot("ur10e")
    model = NominalModel(robot)
    rng = np.random.default_rng(1)
    q, qd, qdd, w = (rng.normal(size=(4, 6)) for _ in range(4))
    pred = model.predict(q, qd, qdd, w)
    np.testing.assert_allclose(pred.tau, robot.rnea_batch(q, qd, qdd, w), atol=1e-9)
    np.testing.assert_allclose(pred.current, robot.current(pred.tau), atol=1e-12)
    with pytest.raises(ValueError):
        model.predict(q[:, :5], qd, qdd)
    with pytest.raises(ValueError):
        model.predict(q * np.nan, qd, qdd)


def test_metrics_equal_joint_weighting() -> None:
    rng = np.random.default_rng(0)
    y = rng.normal(size=(500, 6)) * np.array([10, 1, 1, 0.1, 0.1, 0.1])
    res = current_metrics(y, y)
    assert res.r2 == [1.0] * 6 and res.r2_mean == 1.0
    res = current_metrics(y, y + 0.1 * y.std(0) * rng.normal(size=y.shape))
    np.testing.assert_allclose(res.r2, 1 - np.asarray(res.nmse))
    assert abs(res.r2_mean - 0.99) < 0.005  # every joint ~0.99 whatever its magnitude
    with pytest.raises(ValueError):
        current_metrics(y, y[:, :5])


def test_train_and_evaluate_verbs(tmp_path: Path) -> None:
    from delan_ros.data.bags import write_recording
    from delan_ros.data.recording import Recording

    robot = load_robot("ur10e")
    bags = []
    for seed in (0, 1, 2, 3):
        ds = nominal_dataset(robot, 1, seconds=4.0, rate=50.0, seed=seed)
        stamps = (1_000_000_000 + np.round(ds.t * 1e9)).astype(np.int64)
        rec = Recording(stamps=stamps, q=ds.q, qd=ds.qd, current=ds.current, wrench=None, tcp_pose=None,
                        tcp_twist=None, joint_names=tuple(robot.joint_names), extras={}, meta={})
        bags.append(tmp_path / f"run{seed}.mcap")
        write_recording(bags[-1], rec)
    out = tmp_path / "m.pt"
    rc = main(["train", *map(str, bags[:3]), "--model", "delan-motor", "--robot", "ur10e", "--out", str(out),
               "--epochs", "2", "--prior-steps", "50", "--no-progress", "--threads", "1"])
    assert rc == 0 and out.is_file()
    # its last step calibrates the contact-free residual spread on the training bags
    assert load_model(out).meta.get("residual_spread"), "delan train did not calibrate the model"
    report = tmp_path / "r.json"
    rc = main(["evaluate", str(out), str(bags[3]), "--report", str(report), "--plots", str(tmp_path / "plots")])
    assert rc == 0
    data = json.loads(report.read_text())
    assert len(data["nmse"]) == 6 and len(data["r2"]) == 6 and np.isclose(data["r2_mean"], np.mean(data["r2"]))
    assert list((tmp_path / "plots").glob("*.png"))
    # held-out accuracy: two epochs give r2_mean 0.45 on the unseen run; the same model untrained
    # (nominal prior, no friction fit) gives -36, so the bound below fails without real training
    assert data["r2_mean"] > 0.3, data["r2_mean"]
    p = robot.params
    fresh = TrainedModel(ZooModel("delan-motor", ModelConfig(), gear_ratio=p.gear_ratio,
                                  drive_gain=p.drive_gain, max_torque=p.max_torque,
                                  norm=Normalisation(), seed=0),
                         robot="ur10e", joint_names=p.joint_names, robot_model=robot)
    untrained = save_model(tmp_path / "untrained.pt", fresh, gear_ratio=p.gear_ratio,
                           max_torque=p.max_torque, drive_gain=p.drive_gain)
    assert main(["evaluate", str(untrained), str(bags[3]), "--report", str(report)]) == 0
    assert json.loads(report.read_text())["r2_mean"] < 0.0
    assert main(["evaluate", str(out), str(bags[3]), "--report", str(report), "--robot", "ur5"]) == 1
    assert main(["train", str(bags[0]), "--model", "delan-motor", "--robot", "ur10e", "--out", str(out),
                 "--data-fraction", "1.5", "--no-progress"]) == 1  # ERROR: line, nothing written


def test_bench_report_format(tmp_path: Path) -> None:
    report = tmp_path / "bench.json"
    assert main(["bench", "--report", str(report), "--models", "delan-mkf", "--seconds", "0.01"]) == 0
    data = json.loads(report.read_text())
    for name in ("delan-mkf", "delan-mkf[reference]", "delan-mkf[network-only]", "naive-autograd-delan-mkf",
                 "nominal-pinocchio", "nominal-vectorised"):
        row = data["inference"][name]
        assert row["batch1_us"] > 0 and row["batch1000_us"] > 0
        assert row["batch1_cpu_us"] > 0 and row["batch1000_cpu_us"] > 0
    assert data["training"]["delan-mkf"]["samples_per_s"] > 0
