"""Nominal models: golden values of shared/robots, Pinocchio identities, payload and gravity options."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from delan_ros.robot import load_robot, load_robot_params
from delan_ros.robot.model import Placement, rotation_to_zyx

ROBOTS = ["ur10e", "ur5"]


def _rel(got: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(got - ref)) / max(1.0, float(np.max(np.abs(ref)))))


@pytest.mark.parametrize("robot", ["ur10e", "ur5"])
def test_golden_values(shared_dir, robot):
    golden_path = shared_dir / "robots" / f"{robot}_golden.json"
    if not golden_path.exists():
        pytest.skip(f"no golden values for {robot} in ../shared")
    model = load_robot(robot)
    cases = json.loads(golden_path.read_text())["cases"]
    assert len(cases) >= 8
    for case in cases:
        q, qd, qdd = (np.array(case[k]) for k in ("q", "qd", "qdd"))
        tool0 = model.fk(q)
        pos, rot = tool0.position, tool0.rotation
        tau = model.rnea(q, qd, qdd)
        got = {"tool0_position": pos, "tool0_rotation": rot, "jacobian": model.jacobian(q),
               "mass_matrix": model.mass_matrix(q), "gravity": model.gravity(q), "tau": tau,
               "current": model.current(tau)}
        for key, value in got.items():
            assert _rel(value, np.array(case[key])) < 1e-6, (robot, key, case["q"])


def test_params_match_shared(shared_dir):
    for path in (shared_dir / "robots").glob("*.yaml"):
        shared = yaml.safe_load(path.read_text())
        ours = load_robot_params(shared["name"]).raw
        for key, value in shared.items():
            assert ours[key] == value, (path.name, key)


@pytest.mark.parametrize("robot", ROBOTS)
def test_identities(robot):
    model = load_robot(robot)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-2, 2, (3, 6))
        m = model.mass_matrix(q)
        np.testing.assert_allclose(m, m.T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(m) > 0)
        np.testing.assert_allclose(model.rnea(q, np.zeros(6), np.zeros(6)), model.gravity(q), atol=1e-10)
        c = model.coriolis_matrix(q, qd) @ qd
        np.testing.assert_allclose(model.rnea(q, qd, qdd), m @ qdd + c + model.gravity(q), atol=1e-9)
        np.testing.assert_allclose(model.aba(q, qd, model.rnea(q, qd, qdd)), qdd, atol=1e-8)
        assert np.allclose(model.current(model.torque(qd)), qd)


@pytest.mark.parametrize("robot", ROBOTS)
def test_jacobian_matches_finite_differences(robot):
    model = load_robot(robot)
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-2, 2, (2, 6))
    h = 1e-6
    tool0 = model.fk(q)
    p0, r0 = tool0.position, tool0.rotation
    tool0 = model.fk(q + h * qd)
    p1, r1 = tool0.position, tool0.rotation
    v = (p1 - p0) / h
    skew = (r1 - r0) / h @ r0.T
    w = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    np.testing.assert_allclose(model.jacobian(q) @ qd, np.concatenate([v, w]), atol=1e-4)


def test_fk_and_pose_batch_return_named_placements():
    """fk and pose_batch hand back a Placement (position, rotation), not a tuple; the batch is
    sample for sample the single-pose FK."""
    model = load_robot("ur10e")
    q = np.random.default_rng(7).uniform(-2, 2, (3, 6))
    one, batch = model.fk(q[1]), model.pose_batch(q)
    assert isinstance(one, Placement) and isinstance(batch, Placement)
    assert one.position.shape == (3,) and one.rotation.shape == (3, 3)
    assert batch.position.shape == (3, 3) and batch.rotation.shape == (3, 3, 3)
    np.testing.assert_allclose(batch.position[1], one.position, atol=1e-12)
    np.testing.assert_allclose(batch.rotation[1], one.rotation, atol=1e-12)
    np.testing.assert_allclose(one.rotation @ one.rotation.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(model.pose_zyx(q[1])[:3], one.position, atol=1e-12)


def test_zyx_euler_roundtrip():
    rng = np.random.default_rng(5)
    for roll, pitch, yaw in rng.uniform([-3, -1.5, -3], [3, 1.5, 3], (10, 3)):
        cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
        rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
        ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
        rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        np.testing.assert_allclose(rotation_to_zyx(rz @ ry @ rx), [roll, pitch, yaw], atol=1e-12)


def test_payload_equals_point_mass_wrench():
    """A payload of mass m at com c acts like the wrench of its weight at the flange (statics)."""
    model = load_robot("ur10e")
    q = np.array([0.3, -1.2, 1.4, -0.7, 1.1, 0.4])
    mass, com = 2.5, np.array([0.01, -0.02, 0.05])
    base = model.gravity(q)
    rot = model.fk(q).rotation
    weight_base = mass * model.gravity_vector
    force_tool0 = rot.T @ weight_base
    wrench = np.concatenate([force_tool0, np.cross(com, force_tool0)])
    expected = base - model.wrench_torque(q, wrench)
    loaded = model.with_payload(mass, com)
    np.testing.assert_allclose(loaded.gravity(q), expected, atol=1e-9)
    np.testing.assert_allclose(model.gravity(q), base, atol=1e-12)  # the original is unchanged
    assert loaded.payload_mass == mass and model.payload_mass == 0.0
    np.testing.assert_allclose(loaded.payload_com, com)
    np.testing.assert_allclose(loaded.with_payload(0.0).gravity(q), base, atol=1e-12)
    twice = loaded.with_payload(mass, com, added=True)
    np.testing.assert_allclose(twice.gravity(q) - base, 2 * (expected - base), atol=1e-9)
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="payload mass"):
            model.with_payload(bad)
    with pytest.raises(ValueError, match="payload com"):
        model.with_payload(1.0, [0.0, 0.1])
    heavy = model.with_armature(np.full(6, 0.5))
    np.testing.assert_allclose(heavy.mass_matrix(q) - model.mass_matrix(q), 0.5 * np.eye(6),
                               atol=1e-9)
    assert np.all(model.model.armature == 0)


def test_gravity_option_and_batches():
    model = load_robot("ur5")
    rng = np.random.default_rng(6)
    q, qd, qdd, w = rng.uniform(-1, 1, (4, 20, 6))
    ref = np.array([model.rnea(*x) for x in zip(q, qd, qdd, w)])
    np.testing.assert_allclose(model.rnea_batch(q, qd, qdd, w), ref, atol=1e-9)
    free = model.with_gravity([0.0, 0.0, 0.0])
    assert np.allclose(free.gravity(q[0]), 0.0) and not np.allclose(model.gravity(q[0]), 0.0)


@pytest.mark.parametrize("bad", [{"robot": "ur7e"}, {"robot": "nope.yaml"}])
def test_unknown_robot_is_a_clear_error(bad):
    with pytest.raises(ValueError, match="unknown robot"):
        load_robot(bad["robot"])
