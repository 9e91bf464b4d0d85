"""Datasets: filtered accelerations, resampling, kinematics source, splits by trajectory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from delan_ros.data.bags import write_recording
from delan_ros.data.datasets import (SPLIT_NAMES, dataset_from_recordings, joint_accelerations,
                                     load_dataset, split_by_trajectory, standard_split)
from delan_ros.data.recording import Recording, RecordingError
from delan_ros.robot import load_robot

OMEGA = 2 * np.pi * np.array([0.1, 0.2, 0.3, 0.5, 0.8, 1.2])  # excitation-like frequencies


def _sine_recording(n: int = 1000, rate: float = 100.0, seed: int = 0, noise: float = 0.0,
                    jitter: bool = True, offset: float = 0.0) -> Recording:
    rng = np.random.default_rng(seed)
    steps = rng.choice([0.8, 1.0, 1.2], size=n) if jitter else np.ones(n)
    stamps = np.cumsum(np.round(steps * 1e9 / rate)).astype(np.int64)
    t = (stamps - stamps[0]) * 1e-9
    w = OMEGA
    q = 0.5 * np.sin(w * t[:, None]) + offset
    qd = 0.5 * w * np.cos(w * t[:, None]) + noise * rng.normal(size=(n, 6))
    return Recording(stamps=stamps, q=q, qd=qd, current=np.sin(t)[:, None] * np.ones(6),
                     meta={"source": f"sine{seed}", "robot": "ur10e"})


def _true_qdd(rec: Recording) -> np.ndarray:
    w = OMEGA
    return -0.5 * w ** 2 * np.sin(w * rec.t[:, None])


def test_accelerations_of_a_jittered_sine() -> None:
    rec = _sine_recording(noise=0.01)
    qdd = joint_accelerations(rec.stamps, rec.qd)
    err = np.abs(qdd - _true_qdd(rec))[20:-20]  # filter edge transients excluded
    assert err.max() < 0.05 * np.abs(_true_qdd(rec)).max()
    raw = np.gradient(rec.qd, rec.t, axis=0)
    assert np.abs(raw - _true_qdd(rec))[20:-20].std() > 2 * err.std()  # the filter does something


def test_too_short_to_filter() -> None:
    with pytest.raises(RecordingError, match="too few to filter"):
        dataset_from_recordings([_sine_recording(8)], kinematics=False)


def test_resampling_and_concatenation() -> None:
    recs = [_sine_recording(1000, seed=1), _sine_recording(700, rate=500.0, seed=2, jitter=False)]
    ds = dataset_from_recordings(recs, resample_hz=50.0)
    assert ds.rate_hz == 50.0 and ds.kinematics_source == "model" and not ds.has_wrench
    for k in (0, 1):
        t = ds.t[ds.trajectory == k]
        assert np.allclose(np.diff(t), 0.02) and t[0] == 0.0
    assert np.array_equal(np.unique(ds.trajectory), [0, 1]) and ds.sources == ["sine1", "sine2"]
    sel = ds.trajectory == 0
    ref = np.interp(ds.t[sel], recs[0].t, recs[0].q[:, 3])
    assert np.allclose(ds.q[sel, 3], ref) and ds.qdd.shape == ds.q.shape == ds.wrench.shape
    assert not ds.wrench.any() and not ds.wrench_valid.any()


def test_model_kinematics_when_not_measured() -> None:
    rec = _sine_recording(100, offset=0.3)
    ds = dataset_from_recordings([rec])
    robot = load_robot("ur10e")
    k = 37
    tool0 = robot.fk(rec.q[k])
    pos, rot = tool0.position, tool0.rotation
    assert np.allclose(ds.tcp_twist[k], robot.jacobian(rec.q[k]) @ rec.qd[k])
    assert np.allclose(ds.pose_zyx[k, :3], pos) and np.allclose(ds.tcp_pose[k, :3], pos)
    roll, pitch, yaw = ds.pose_zyx[k, 3:]
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    ry = np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
    rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
    assert np.allclose(rz @ ry @ rx, rot)
    assert np.all(np.abs(np.diff(ds.pose_zyx[:, 3:], axis=0)) < np.pi)  # unwrapped


def test_measured_kinematics_are_kept(make_recording) -> None:
    rec = make_recording(100)
    rec.tcp_pose[:, 3:] /= np.linalg.norm(rec.tcp_pose[:, 3:], axis=1, keepdims=True)
    ds = dataset_from_recordings([rec], robot="ur10e")
    assert ds.kinematics_source == "measured" and ds.has_wrench and ds.wrench_valid.all()
    assert np.array_equal(ds.tcp_twist, rec.tcp_twist) and np.array_equal(ds.wrench, rec.wrench)


def test_subset_and_split_by_trajectory() -> None:
    ds = dataset_from_recordings([_sine_recording(60, seed=s) for s in range(10)], kinematics=False)
    parts = split_by_trajectory(ds, (0.6, 0.2, 0.2), seed=3)
    ids = [set(np.unique(p.trajectory)) for p in parts]
    assert [len(i) for i in ids] == [6, 2, 2] and set().union(*ids) == set(range(10))
    assert sum(len(p) for p in parts) == len(ds)
    again = split_by_trajectory(ds, (0.6, 0.2, 0.2), seed=3)
    assert all(np.array_equal(a.q, b.q) for a, b in zip(parts, again))
    assert ids != [set(np.unique(p.trajectory)) for p in split_by_trajectory(ds, (0.6, 0.2, 0.2), seed=4)]
    sub = ds.subset(ds.trajectory == 4)
    assert len(sub) == 60 and np.array_equal(sub.qdd, ds.qdd[ds.trajectory == 4])
    with pytest.raises(ValueError, match="sum to 1"):
        split_by_trajectory(ds, (0.5, 0.2))
    with pytest.raises(ValueError, match="cannot fill"):
        split_by_trajectory(ds.subset(ds.trajectory < 2), (0.4, 0.3, 0.3))
    with pytest.raises(ValueError, match="mask has shape"):
        ds.subset(np.ones(3, dtype=bool))


def test_load_dataset_from_bags(tmp_path: Path) -> None:
    paths = [write_recording(tmp_path / f"r{s}.mcap", _sine_recording(200, seed=s)) for s in range(2)]
    ds = load_dataset(paths, "ur10e", resample_hz=50)
    assert ds.n_trajectories == 2 and ds.rate_hz == 50 and ds.robot == "ur10e"
    assert ds.sources == [str(p) for p in paths]


def test_standard_split(ur10e_real: Path) -> None:
    splits = {name: standard_split(name, ur10e_real.parent.parent) for name in SPLIT_NAMES}
    assert len(splits["payload"]) == 4 and len(splits["test_same"]) == 2
    assert [p.name for p in splits["test_ptp"]] == ["ur-20_01_17-ptp_10_points.csv"]
    assert len(splits["contact"]) == 2 and len(splits["train"]) == 16
    names = [p.name for p in splits["train"]]
    assert "ur-20_01_31-unload.csv" in names and "ur-20_01_31-load.csv" not in names
    ident = {p.name for p in (ur10e_real / "identification_data").glob("*.csv")}
    assert set(names) | {p.name for p in splits["payload"] + splits["test_same"]} == ident
    assert standard_split("train", ur10e_real) == splits["train"]
    with pytest.raises(ValueError, match="unknown split"):
        standard_split("validation", ur10e_real)
    ds = load_dataset(splits["test_same"][:1], "ur10e", resample_hz=50)
    assert ds.rate_hz == 50 and len(ds) > 2500 and np.abs(ds.qdd).max() < 5.0
