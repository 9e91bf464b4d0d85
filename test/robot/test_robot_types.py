"""Every UR type (KNOWN_ROBOTS): Pinocchio identities, the params against the UR description's own
numbers (independent URDF-chain kinematics and inertial transforms written here), joint limits, and for
the UR5e the gravity torques at rest against the controller's target_moment (shared/data/ur5e_ft_real)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from delan_ros.robot import load_robot, load_robot_params
from delan_ros.robot.params import KNOWN_ROBOTS

DESCRIPTION = json.loads((Path(__file__).parent / "data" / "ur_description.json").read_text())["types"]
ALL_TYPES = ("ur3", "ur5", "ur10", "ur3e", "ur5e", "ur10e", "ur16e", "ur20", "ur30")
# documented departures from the description (see the params files' headers)
UR_TABLE_LINKS = {("ur20", 5): (0.846, [0.0, -0.0003, -0.0318])}  # UR's published table wins
GOLDEN_UR5_CYLINDER_AXES = {("ur5", 0), ("ur5", 3), ("ur5", 4)}  # shared/robots/ur5.yaml, kept as is


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return _rz(y) @ _ry(p) @ _rx(r)


def _h(rot: np.ndarray, pos) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rot, pos
    return out


def urdf_links(robot: str, q: np.ndarray) -> list[np.ndarray]:
    """World poses of the description's six link frames (ur_macro.xacro: joint origin, then Rz(q))."""
    pose, out = np.eye(4), []
    for joint, qi in zip(DESCRIPTION[robot]["joints"], q):
        pose = pose @ _h(_rpy(*joint["rpy"]), joint["xyz"]) @ _h(_rz(qi), np.zeros(3))
        out.append(pose)
    return out


def urdf_tool0(robot: str, q: np.ndarray) -> np.ndarray:
    """tool0 in 'base' (= base_link_inertia): wrist_3_link -> flange (0, -pi/2, -pi/2) -> tool0 (pi/2, 0, pi/2)."""
    return urdf_links(robot, q)[-1] @ _h(_rpy(0, -np.pi / 2, -np.pi / 2), np.zeros(3)) \
        @ _h(_rpy(np.pi / 2, 0, np.pi / 2), np.zeros(3))


def dh_frames(params, q: np.ndarray) -> list[np.ndarray]:
    """Standard DH frames 1..6: Rz(q) Tz(d) Tx(a) Rx(alpha), written independently of robot/model.py."""
    pose, out = np.eye(4), []
    for i in range(6):
        pose = pose @ _h(_rz(q[i]), [0, 0, params.dh_d[i]]) @ _h(_rx(params.dh_alpha[i]), [params.dh_a[i], 0, 0])
        out.append(pose)
    return out


def description_inertials_in_dh(robot: str) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(mass, com, 3x3 inertia) of each link, moved from the description's inertial frames into DH frame i."""
    params = load_robot_params(robot)
    q = np.zeros(6)  # both frames are fixed to link i: their relation does not depend on q
    out = []
    for link, urdf, dh in zip(DESCRIPTION[robot]["links"], urdf_links(robot, q), dh_frames(params, q)):
        rel = np.linalg.inv(dh) @ urdf
        com = (rel @ np.r_[link["cog"], 1.0])[:3]
        rot = rel[:3, :3] @ _rpy(*link["rpy"])
        ixx, iyy, izz, ixy, ixz, iyz = link["tensor"]
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        out.append((link["mass"], com, rot @ tensor @ rot.T))
    return out


def _tensor(six) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = six
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def test_known_robots_are_the_drivers_nine_types():
    assert set(KNOWN_ROBOTS) == set(ALL_TYPES)
    for robot in KNOWN_ROBOTS:
        assert load_robot_params(robot).name == robot


@pytest.mark.parametrize("robot", ALL_TYPES)
def test_pinocchio_identities(robot):
    model = load_robot(robot)
    pm, data = model.model, model.model.createData()
    rng = np.random.default_rng(11)
    for _ in range(4):
        q, v, a = rng.uniform(-2, 2, (3, 6))
        nle = pin.nonLinearEffects(pm, data, q, v).copy()
        np.testing.assert_allclose(nle, pin.rnea(pm, data, q, v, np.zeros(6)), atol=1e-10)
        grav = pin.computeGeneralizedGravity(pm, data, q).copy()
        np.testing.assert_allclose(grav, pin.rnea(pm, data, q, np.zeros(6), np.zeros(6)), atol=1e-10)
        tau = pin.rnea(pm, data, q, v, a).copy()
        np.testing.assert_allclose(pin.aba(pm, data, q, v, tau), a, atol=1e-8)
        mass = pin.crba(pm, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        np.testing.assert_allclose(model.mass_matrix(q), mass, atol=1e-12)
        assert np.min(np.linalg.eigvalsh(mass)) > 0
        np.testing.assert_allclose(model.gravity(q), grav, atol=1e-10)
    # a mass-less or mirrored link would leave gravity torques near zero: the arm must weigh something
    horizontal = np.array([0.0, -np.pi / 2 + 0.4, 0.3, 0.0, 0.0, 0.0])
    assert abs(model.gravity(horizontal)[1]) > 2.0


@pytest.mark.parametrize("robot", ALL_TYPES)
def test_fk_matches_the_descriptions_kinematics(robot):
    model = load_robot(robot)
    rng = np.random.default_rng(5)
    for q in rng.uniform(-np.pi, np.pi, (6, 6)):
        tool0 = model.fk(q)
        pos, rot = tool0.position, tool0.rotation
        ref = urdf_tool0(robot, q)
        np.testing.assert_allclose(pos, ref[:3, 3], atol=1e-9)
        np.testing.assert_allclose(rot, ref[:3, :3], atol=1e-8)


@pytest.mark.parametrize("robot", ALL_TYPES)
def test_inertials_are_the_descriptions_in_dh_frames(robot):
    params = load_robot_params(robot)
    for i, ((mass, com, tensor), link) in enumerate(zip(description_inertials_in_dh(robot), params.links)):
        if (robot, i) in UR_TABLE_LINKS:
            mass, com = UR_TABLE_LINKS[robot, i]
        assert link.mass == pytest.approx(mass, abs=1e-9), (robot, i)
        np.testing.assert_allclose(link.com, com, atol=1e-6, err_msg=f"{robot} link {i + 1} com")
        ours = _tensor(link.inertia)
        if (robot, i) in GOLDEN_UR5_CYLINDER_AXES:  # same cylinder, axis as in the golden file
            np.testing.assert_allclose(np.linalg.eigvalsh(ours), np.linalg.eigvalsh(tensor), rtol=1e-4)
        else:
            np.testing.assert_allclose(ours, tensor, rtol=1e-5, atol=1e-9, err_msg=f"{robot} link {i + 1} inertia")


def test_the_transform_leaves_ur10e_unchanged_and_turns_cylinders():
    """The description's ur10e tensors are already in DH axes; its ur5e cylinders are not (pitch pi/2)."""
    ur10e = description_inertials_in_dh("ur10e")
    for (_, _, tensor), link in zip(ur10e, DESCRIPTION["ur10e"]["links"]):
        np.testing.assert_allclose(tensor, _tensor(link["tensor"]), atol=1e-12)
    upper_arm = load_robot_params("ur5e").links[1].inertia
    assert upper_arm[0] < 0.2 * upper_arm[1]  # long axis along DH x: small Ixx, large Iyy = Izz


@pytest.mark.parametrize("robot", ALL_TYPES)
def test_limits_and_rates(robot):
    params = load_robot_params(robot)
    limits = DESCRIPTION[robot]["limits"]
    np.testing.assert_allclose(params.max_torque, [x["effort"] for x in limits])
    np.testing.assert_allclose(params.max_velocity, [x["velocity"] for x in limits], atol=1e-4)
    np.testing.assert_allclose(params.position_limit, [x["position"] for x in limits], atol=1e-4)
    assert params.rtde_rate_hz == (125 if robot in ("ur3", "ur5", "ur10") else 500)
    assert np.all(params.gear_ratio == 101)
    assert np.all((params.torque_constant > 0.05) & (params.torque_constant < 0.2))


def _ur5e_csvs(shared_dir: Path) -> list[Path]:
    files = sorted((shared_dir / "data" / "ur5e_ft_real").glob("*.csv"))
    if not files:
        pytest.skip("no shared/data/ur5e_ft_real")
    return files


def _columns(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, encoding="utf-8") as stream:
        header = next(csv.reader(stream))
    return header, np.genfromtxt(path, delimiter=",", skip_header=1, invalid_raise=False)


def test_ur5e_gravity_matches_the_controllers_target_moment(shared_dir):
    """At near-static samples the controller's own model (target_moment) is gravity + payload: the
    nominal UR5e with the logged payload (1.28 kg in recorded_data.csv, at payload_cog in the flange
    frame) must reproduce it within 1 % on every joint that carries a load (> 1 N m)."""
    base, base_other = load_robot("ur5e"), load_robot("ur5")
    checked = 0
    for path in _ur5e_csvs(shared_dir):
        header, data = _columns(path)
        cols = lambda name, n=6: data[:, [header.index(f"{name}_{i}") for i in range(n)]]  # noqa: E731
        q, qd, qdd, moment = cols("target_q"), cols("target_qd"), cols("target_qdd"), cols("target_moment")
        static = (np.abs(qd).max(axis=1) < 0.02) & (np.abs(qdd).max(axis=1) < 0.05)
        assert static.sum() > 100, path.name
        payload, cog = float(data[0, header.index("payload")]), cols("payload_cog", 3)[0]
        robot, other = (m.with_payload(payload, cog) for m in (base, base_other))
        gravity, ref = robot.gravity_batch(q[static]), moment[static]
        loaded = np.abs(ref).mean(axis=0) > 1.0
        assert loaded[1] and loaded[2], path.name  # shoulder and elbow carry the arm
        rel = np.abs(gravity - ref).mean(axis=0)[loaded] / np.abs(ref).mean(axis=0)[loaded]
        assert np.all(rel < 0.01), (path.name, rel)
        wrong = np.abs(other.gravity_batch(q[static]) - ref).mean(axis=0)[loaded] / np.abs(ref).mean(axis=0)[loaded]
        assert np.max(wrong) > 0.05, (path.name, wrong)  # the test can tell a UR5 (CB3) from a UR5e
        checked += int(static.sum())
    assert checked > 1000


@pytest.mark.parametrize("robot", ALL_TYPES)
def test_every_type_simulates_and_closes_the_loop(robot, tmp_path):
    from delan_ros.cli import main
    from delan_ros.data.bags import read_bag
    from delan_ros.sim.closed_loop import run_closed_loop
    from delan_ros.sim.trajectories import random_ptp

    assert main(["simulate", "--ur-type", robot, "--out", str(tmp_path), "--duration", "0.5",
                 "--no-progress", "--truth-extras"]) == 0
    rec = read_bag(next(tmp_path.glob("*.mcap")), robot=robot)
    plant = load_robot(robot)
    assert rec.t.size == int(0.5 * plant.params.rtde_rate_hz)
    tau = plant.rnea_batch(rec.q, rec.qd, rec.extras["sim_qdd"])  # ideal preset: rigid body + gain
    np.testing.assert_allclose(rec.current, tau / plant.drive_gain, atol=1e-3 * np.abs(rec.current).max())
    traj = random_ptp(plant.params, 0.5, np.random.default_rng(2))
    loop = run_closed_loop(plant, traj, 0.5, rate_hz=1000.0)
    assert np.all(loop.rmse < 1e-3)
