"""Simulation runs: ideal currents through a bag, truth JSON, same seed -> same bytes, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from delan_ros.cli import main
from delan_ros.data.bags import read_bag
from delan_ros.robot import load_robot
from delan_ros.sim.motor import NoiseModel
from delan_ros.sim.simulate import SimConfig, Simulator, simulate


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_ideal_currents_through_the_bag(tmp_path):
    config = SimConfig(robot="ur5", trajectories=1, duration=1.0, rate_hz=125.0, sim_rate_hz=500.0,
                       truth_extras=True, seed=3)
    (path,) = simulate(config, tmp_path)
    rec = read_bag(path, robot="ur5")
    assert len(rec) == 125 and rec.rate_hz == pytest.approx(125.0)
    robot = load_robot("ur5")
    data = robot.model.createData()
    qdd = rec.extras["sim_qdd"]
    tau = np.stack([pin.rnea(robot.model, data, rec.q[k], rec.qd[k], qdd[k]) for k in range(len(rec))])
    np.testing.assert_array_equal(rec.current, tau / robot.params.drive_gain)
    assert rec.wrench is None
    pos = np.stack([robot.fk(q).position for q in rec.q])
    np.testing.assert_allclose(rec.tcp_pose[:, :3], pos, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(rec.tcp_pose[:, 3:], axis=1), 1.0, atol=1e-12)


def test_effects_scenario_and_truth(tmp_path):
    effects = {"viscous_friction": {"b": [0.5, 0.5, 0.5, 0.1, 0.1, 0.1]},
               "payload": {"mass": 1.0, "com": [0, 0, 0.05]}}
    config = SimConfig(robot="ur10e", trajectories=2, duration=1.0, scenario="impact",
                       magnitude=1.5, effects=effects, truth_extras=True, seed=1)
    paths = simulate(config, tmp_path)
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["robot"] == "ur10e" and truth["rate_hz"] == 500.0
    assert set(truth["effects"]) == {"viscous_friction", "payload", "external_wrench"}
    assert truth["effects"]["payload"]["com"] == [0.0, 0.0, 0.05]
    assert [r["file"] for r in truth["recordings"]] == [p.name for p in paths]
    assert truth["recordings"][0]["force"]["scenario"] == "impact"
    assert truth["recordings"][0]["force"]["scale"] == 1.5
    # the bag's currents follow the declared effects: rebuild them independently
    rec = read_bag(paths[0], robot="ur10e")
    assert rec.wrench is not None and np.abs(rec.wrench).max() > 1.0
    robot = load_robot("ur10e").with_payload(1.0, np.array([0, 0, 0.05]))
    tau = robot.rnea_batch(rec.q, rec.qd, rec.extras["sim_qdd"], rec.wrench)
    tau += np.array([0.5, 0.5, 0.5, 0.1, 0.1, 0.1]) * rec.qd
    np.testing.assert_allclose(rec.current, tau / robot.params.drive_gain, rtol=1e-9, atol=1e-10)


def test_same_seed_same_bytes(tmp_path):
    def run(folder, seed, compress=False):
        config = SimConfig(robot="ur10e", trajectories=2, duration=0.5, scenario="random_disturbance",
                           preset="realistic", seed=seed, effects={"time_delay": {"delay_s": 0.004}})
        simulate(config, folder, compress=compress)
        return _files(folder)
    first, second, other = run(tmp_path / "a", 7), run(tmp_path / "b", 7), run(tmp_path / "c", 8)
    assert first == second
    assert run(tmp_path / "z1", 7, True) == run(tmp_path / "z2", 7, True)
    assert first.keys() == other.keys()
    assert all(first[name] != other[name] for name in first)
    # a recording depends on seed and index only, not on how many were asked for
    sim = Simulator(SimConfig(robot="ur10e", trajectories=5, duration=0.5,
                              scenario="random_disturbance", preset="realistic", seed=7,
                              effects={"time_delay": {"delay_s": 0.004}}))
    rec, _ = sim.recording(1)
    np.testing.assert_array_equal(rec.current, read_bag(tmp_path / "a" / "ur10e_random_disturbance_001.mcap",
                                                        robot="ur10e").current)


def test_realistic_noise_and_no_noise():
    base = dict(robot="ur5", duration=0.5, preset="realistic", seed=2)
    noisy, _ = Simulator(SimConfig(**base)).recording(0)
    clean, _ = Simulator(SimConfig(**base, noise=NoiseModel())).recording(0)
    diff = noisy.current - clean.current
    assert 0.01 < diff.std() < 0.1
    np.testing.assert_allclose(noisy.stamps, clean.stamps)


def test_cli_simulate(tmp_path, capsys):
    out = tmp_path / "sim"
    rc = main(["simulate", "--robot", "ur5", "--trajectories", "2", "--duration", "0.5",
               "--rate", "50", "--sim-rate", "500", "--scenario", "cyclic", "--magnitude", "0.5",
               "--effect", "viscous_friction:b=0.5,1,1,0.2,0.2,0.2",
               "--effect", "payload:mass=1.2;com=0,0,0.05", "--seed", "4", "--no-progress",
               "--out", str(out)])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["truth.json", "ur5_cyclic_000.mcap",
                                                     "ur5_cyclic_001.mcap"]
    truth = json.loads((out / "truth.json").read_text())
    assert truth["effects"]["viscous_friction"]["b"] == [0.5, 1, 1, 0.2, 0.2, 0.2]
    assert truth["config"]["seed"] == 4 and truth["rate_hz"] == 50.0
    assert len(read_bag(out / "ur5_cyclic_000.mcap", robot="ur5")) == 25
    effects = tmp_path / "effects.yaml"
    effects.write_text("current_offset: {offset: [0.1, 0, 0, 0, 0, 0]}\n")
    assert main(["simulate", "--robot", "ur5", "--duration", "0.2", "--effects", str(effects),
                 "--no-progress", "--format", "rosbag2-sqlite3", "--out", str(tmp_path / "sq")]) == 0
    assert (tmp_path / "sq" / "ur5_none_000" / "metadata.yaml").exists()


@pytest.mark.parametrize("args, message", [
    (["--effect", "friction:b=1"], "unknown effect"),
    (["--effect", "stribeck:c=1"], "missing parameter"),
    (["--scenario", "earthquake"], "unknown force scenario"),
    (["--rate", "50", "--sim-rate", "120"], "integer multiple"),
])
def test_cli_errors_write_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "sim"
    assert main(["simulate", "--robot", "ur5", "--duration", "0.2", "--no-progress",
                 "--out", str(out), *args]) == 1
    assert message in capsys.readouterr().err
    assert not out.exists()
