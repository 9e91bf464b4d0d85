"""delan excite: the identification regressor, the designed path (C2, rest to rest at the start pose,
inside every limit and the keep-out, checked with an independent DH forward kinematics), the URScript
and JointTrajectory files parsed back, and the command line's refusals."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from delan_ros.cli import main
from delan_ros.excite import outputs as O
from delan_ros.excite.design import ExciteConfig, check_path, design, limits_for, report_condition
from delan_ros.excite.regressor import base_columns, condition_number, regressor_rows
from delan_ros.robot.model import load_robot
from delan_ros.sim.effects import motor_response

ROBOT = load_robot("ur10e")


def nominal_parameters(robot: Any) -> np.ndarray:
    """The nominal rigid-body parameter vector (10 dof) of Pinocchio's regressor (friction not included)."""
    return np.concatenate([robot.model.inertias[j].toDynamicParameters()
                           for j in range(1, robot.dof + 1)])

_SERVOJ = re.compile(r"^\s*s\(\[([^\]]*)\]\)\s*$")
_CALL = re.compile(r"^\s*(def \w+\(.*\):|end|[a-z_]+\(.*\)|#.*)\s*$")


def parse_urscript(text: str) -> tuple[np.ndarray, float, np.ndarray]:
    """(start pose of the movej, servoj t [s], servoj targets (N, 6)) of a :func:`write_urscript`
    program; ValueError on a line that is not a known call, unbalanced def/end or a bad target."""
    depth, targets, start, t = 0, [], None, None
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        if not _CALL.match(line):
            raise ValueError(f"URScript line {number}: not a call, def, end or comment: {line!r}")
        stripped = line.strip()
        if stripped.startswith("def "):
            depth += 1
        elif stripped == "end":
            depth -= 1
            if depth < 0:
                raise ValueError(f"URScript line {number}: 'end' without 'def'")
        m = _SERVOJ.match(line)
        if m:
            values = [float(x) for x in m.group(1).split(",")]
            if len(values) != 6:
                raise ValueError(f"URScript line {number}: servoj target of {len(values)} joints")
            targets.append(values)
        elif stripped.startswith("movej(["):
            start = np.array([float(x) for x in stripped[7:stripped.index("]")].split(",")])
        elif stripped.startswith("servoj("):
            t = float(re.search(r"t=([0-9.eE+-]+)", stripped).group(1))  # type: ignore[union-attr]
    if depth != 0:
        raise ValueError("URScript: unbalanced def / end")
    if start is None or t is None or not targets:
        raise ValueError("URScript: no movej start, servoj definition or targets")
    return start, t, np.array(targets)


def dh_tool0(q: np.ndarray) -> np.ndarray:
    """tool0 positions (N, 3) from the standard DH table by hand (not Pinocchio)."""
    p = ROBOT.params
    out = np.empty((len(q), 3))
    for k, row in enumerate(q):
        T = np.eye(4)
        for j in range(6):
            c, s = np.cos(row[j]), np.sin(row[j])
            ca, sa = np.cos(p.dh_alpha[j]), np.sin(p.dh_alpha[j])
            T = T @ np.array([[c, -s * ca, s * sa, p.dh_a[j] * c], [s, c * ca, -c * sa, p.dh_a[j] * s],
                              [0, sa, ca, p.dh_d[j]], [0, 0, 0, 1]])
        out[k] = T[:3, 3]
    return out


def test_regressor_reproduces_the_simulator_torque() -> None:
    rng = np.random.default_rng(1)
    q, qd, qdd = rng.uniform(-2, 2, (3, 20, 6))
    b, c = rng.uniform(0.1, 2, 6), rng.uniform(0.5, 5, 6)
    effects = {"viscous_friction": {"b": b}, "coulomb_friction": {"c": c}}
    tau = motor_response(ROBOT, q, qd, qdd, effects).tau
    theta = np.concatenate([nominal_parameters(ROBOT), b, c])
    np.testing.assert_allclose(regressor_rows(ROBOT, q, qd, qdd) @ theta, tau.reshape(-1), atol=1e-9)


def test_base_columns_are_the_independent_ones() -> None:
    ranges = np.array([[-3.0, 3.0]] * 6)
    cols = base_columns(ROBOT, ranges)
    assert len(cols) == 36 + 12  # rigid-body base parameters of a UR + viscous and Coulomb per joint
    assert 0 not in cols  # the mass of the base-rotating link never acts
    rng = np.random.default_rng(7)
    w = regressor_rows(ROBOT, rng.uniform(-3, 3, (300, 6)), rng.uniform(-1, 1, (300, 6)),
                       rng.uniform(-3, 3, (300, 6)))
    w = w[:, np.linalg.norm(w, axis=0) > 1e-9]
    w = w / np.linalg.norm(w, axis=0)
    assert np.linalg.matrix_rank(w, tol=1e-7) == len(cols)  # on other random states


@pytest.fixture(scope="module")
def dsg():
    return design(ROBOT, ExciteConfig(duration=60.0, block_s=10.0, seed=3))


def test_path_is_c2_rest_to_rest_at_the_start_pose(dsg) -> None:
    ex = dsg.excitation
    assert ex.duration == pytest.approx(60.0)
    kinds = [p.kind for p in ex.pieces]
    assert kinds[0] == kinds[-1] == "ramp" and "fourier" in kinds and "ptp" in kinds
    for t in (0.0, ex.duration):
        q, qd, qdd = ex.evaluate(np.array([t]))
        np.testing.assert_allclose(q[0], dsg.start, atol=1e-12)
        np.testing.assert_allclose(qd[0], 0, atol=1e-12)
        np.testing.assert_allclose(qdd[0], 0, atol=1e-9)
    rate = 1000.0
    t, q, qd, qdd = ex.sample(rate)
    # derivatives are consistent with the positions (central differences), boundaries included
    np.testing.assert_allclose((q[2:] - q[:-2]) * rate / 2, qd[1:-1], atol=2e-5)
    np.testing.assert_allclose((qd[2:] - qd[:-2]) * rate / 2, qdd[1:-1], atol=2e-3)  # jerk may jump
    assert np.abs(np.diff(qdd, axis=0)).max() < 0.05  # no acceleration jump anywhere
    ramps = [p for p in ex.pieces if p.kind == "ramp"]
    for piece in ramps:  # the slow start and stop
        _, qd_r, _ = piece.segment.evaluate(np.linspace(0, piece.duration, 200))
        assert np.abs(qd_r).max() <= 0.25 + 1e-9


def test_condition_number_sees_a_poor_excitation(dsg) -> None:
    good = report_condition(ROBOT, dsg)["condition_number"]
    t = np.linspace(0, 20, 400)
    q = np.tile(dsg.start, (400, 1))
    q[:, 0] += 0.5 * np.sin(t)  # only the base joint moves
    qd = np.zeros_like(q)
    qd[:, 0] = 0.5 * np.cos(t)
    qdd = np.zeros_like(q)
    qdd[:, 0] = -0.5 * np.sin(t)
    poor, _ = condition_number(ROBOT, q, qd, qdd, dsg.columns)
    assert good < 30 and poor > 1e6


def test_files_parse_back_inside_the_limits_and_keepout(tmp_path: Path) -> None:
    out = tmp_path / "ex"
    code = main(["excite", "--robot", "ur10e", "--duration", "40", "--block", "8", "--seed", "2",
                 "--table-z", "0.35", "--joint-range", "shoulder_pan_joint=-0.6:0.8",
                 "--joint-range", "3=1.0:2.2", "--out", str(out), "--no-progress"])
    assert code == 0
    summary = json.loads((out / O.SUMMARY_FILE).read_text())
    assert summary["condition_number"] > 1 and summary["base_parameters"] == 48
    assert (out / O.PLOT_FILE).stat().st_size > 10_000
    ranges = np.array(summary["limits"]["joint_ranges_rad"])
    np.testing.assert_allclose(ranges[0], [-0.6, 0.8])
    np.testing.assert_allclose(ranges[2], [1.0, 2.2])
    vel = np.array(summary["limits"]["velocity_rad_s"])
    acc = np.array(summary["limits"]["acceleration_rad_s2"])
    start, dt, targets = parse_urscript((out / O.SCRIPT_FILE).read_text())
    assert dt == pytest.approx(0.002) and len(targets) == 40 * 500 + 1
    np.testing.assert_allclose(start, summary["start_pose_rad"], atol=1e-6)
    np.testing.assert_allclose(targets[0], start, atol=1e-6)
    np.testing.assert_allclose(targets[-1], start, atol=1e-6)
    assert np.all(targets >= ranges[:, 0] - 1e-6) and np.all(targets <= ranges[:, 1] + 1e-6)
    speed = np.diff(targets, axis=0) / dt
    assert np.all(np.abs(speed) <= vel + 1e-3)
    assert np.all(np.abs(np.diff(speed, axis=0) / dt) <= acc + 0.6)  # 1e-6 rad rounding / dt^2
    assert dh_tool0(targets[::5])[:, 2].min() >= 0.35 + 0.05 - 1e-6  # tool0 above table + clearance
    names, t, q, qd, qdd = O.read_joint_trajectory(out / O.TRAJECTORY_FILE)
    assert names == list(ROBOT.joint_names) and len(t) == 401
    np.testing.assert_allclose(np.diff(t), 0.1, atol=1e-9)
    played = O.interpolate(t, q, qd, qdd, np.arange(len(targets)) * dt)
    np.testing.assert_allclose(played[0], targets, atol=5e-5)  # as the trajectory controller plays it
    trajectory_msgs = pytest.importorskip("trajectory_msgs.msg")
    import yaml
    from builtin_interfaces.msg import Duration

    raw = yaml.safe_load((out / O.TRAJECTORY_FILE).read_text())
    msg = trajectory_msgs.JointTrajectory(joint_names=raw["joint_names"])
    for point in raw["points"][:50]:  # every key is a field of the real message types
        p = trajectory_msgs.JointTrajectoryPoint(**{k: v for k, v in point.items()
                                                   if k != "time_from_start"})
        p.time_from_start = Duration(**point["time_from_start"])
        msg.points.append(p)
    assert msg.points[10].time_from_start.nanosec == 0 and msg.points[10].time_from_start.sec == 1


def test_check_path_catches_a_violation(dsg) -> None:
    _, q, qd, qdd = dsg.excitation.sample(50.0)
    assert check_path(ROBOT, dsg, q, qd, qdd)["ok"]
    fast = check_path(ROBOT, dsg, q, qd * 3, qdd)
    assert not fast["ok"] and min(fast["velocity_rad_s"]) < 0
    low = check_path(ROBOT, dsg, q + np.array([0, 0.9, 0, 0, 0, 0]), qd, qdd)  # arm down to the table
    assert not low["ok"]


def test_parse_urscript_refuses_broken_programs(tmp_path: Path) -> None:
    good = "def p():\n  movej([0,0,0,0,0,0], a=1, v=1)\n  def s(q):\n    servoj(q, t=0.002)\n  end\n" \
           "  s([0,0,0,0,0,0])\nend\n"
    assert len(parse_urscript(good)[2]) == 1
    with pytest.raises(ValueError, match="unbalanced"):
        parse_urscript(good.replace("  end\n", "", 1))
    with pytest.raises(ValueError, match="servoj target of 5"):
        parse_urscript(good.replace("s([0,0,0,0,0,0])", "s([0,0,0,0,0])"))
    with pytest.raises(ValueError, match="not a call"):
        parse_urscript(good + "x = = 1\n")


@pytest.mark.parametrize("argv, message", [
    (["--duration", "5"], "too short"),
    (["--joint-range", "knee=0:1"], "unknown joint"),
    (["--joint-range", "2=0:1"], "start pose outside"),
    (["--table-z", "0.8"], "start pose itself violates the keep-out"),
    (["--ramp-speed", "2"], "ramp speed"),
])
def test_bad_settings_give_one_error_line_and_write_nothing(tmp_path: Path, capsys, argv,
                                                            message) -> None:
    out = tmp_path / "ex"
    assert main(["excite", "--robot", "ur10e", "--out", str(out), "--no-progress", *argv]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ERROR:") and message in err[0]
    assert not out.exists()


def test_limits_stay_inside_the_robot_limits() -> None:
    limits, _ = limits_for(ROBOT, ExciteConfig(joint_ranges=((-10.0, 10.0),) + (None,) * 5))
    np.testing.assert_allclose(limits.ranges[0], [-ROBOT.params.position_limit[0],
                                                  ROBOT.params.position_limit[0]])
    np.testing.assert_allclose(limits.velocity, ROBOT.params.max_velocity * 0.5)


@pytest.fixture(scope="module")
def excite14(tmp_path_factory) -> Path:
    """The folder of ``delan excite`` for 14 s (the own-arm chain's CI size), written once and
    read by the tests below."""
    out = tmp_path_factory.mktemp("excite14") / "ex"
    assert main(["excite", "--robot", "ur10e", "--duration", "14", "--block", "5", "--ramp-speed",
                 "0.5", "--out", str(out), "--no-progress"]) == 0
    return out


def test_fixture_source_plays_the_trajectory_as_a_simulated_unit(excite14: Path, tmp_path: Path) -> None:
    from delan_ros.rtde.source import StreamSource

    path = excite14 / O.TRAJECTORY_FILE
    b = [0.9, 1.2, 0.6, 0.25, 0.25, 0.2]
    src = StreamSource.from_trajectory(path, "ur10e", preset_name="ideal", noise=False,
                                       effects={"viscous_friction": {"b": b}})
    assert src.rate_hz == 500 and len(src) == 14 * 500
    q, qd = src.columns["actual_q"], src.columns["actual_qd"]
    _, target_q, target_qd, target_qdd = design(
        ROBOT, ExciteConfig(duration=14, block_s=5, ramp_speed=0.5)).excitation.sample(500.0)
    np.testing.assert_allclose(q, target_q[:len(q)], atol=5e-5)  # the excitation itself
    torque = src.columns["actual_current"] * ROBOT.drive_gain
    rigid = np.array([pin.rnea(ROBOT.model, ROBOT.data, q[k], qd[k], src.columns["target_qdd"][k])
                      for k in range(len(q))])
    np.testing.assert_allclose(torque - rigid, qd * b, atol=1e-6)  # the unit's own friction
    bad = tmp_path / "bad.yaml"
    bad.write_text(path.read_text().replace("shoulder_pan_joint", "ur_shoulder_pan_joint"))
    with pytest.raises(ValueError, match="joint names"):
        StreamSource.from_trajectory(bad, "ur10e")


@pytest.mark.realtime
def test_rtde_serve_plays_a_trajectory_file(excite14: Path, capsys) -> None:
    from delan_ros.rtde.fixture import free_loopback_host

    path = str(excite14 / O.TRAJECTORY_FILE)
    assert main(["rtde-serve", "--trajectory", path, "--bag", path]) == 1
    assert "not both" in capsys.readouterr().err
    try:
        host = free_loopback_host()
    except OSError as error:
        pytest.skip(str(error))
    assert main(["rtde-serve", "--trajectory", path, "--robot", "ur10e", "--host", host,
                 "--duration", "0.5", "--effect", "viscous_friction:b=1"]) == 0
    assert "7000 samples" in capsys.readouterr().out


def test_every_ur_type_gets_a_well_conditioned_run_inside_its_limits() -> None:
    from delan_ros.robot.params import KNOWN_ROBOTS

    for name in KNOWN_ROBOTS:
        robot = load_robot(name)
        plan = design(robot, ExciteConfig(duration=40.0, block_s=8.0, candidates=3))
        _, q, qd, qdd = plan.excitation.sample(50.0)
        assert check_path(robot, plan, q, qd, qdd)["ok"], name
        report = report_condition(robot, plan)
        assert report["base_parameters"] == 48 and report["condition_number"] < 60, (name, report)
