"""Importers: synthetic logs with every kind of corrupt row, ur_rtde CSVs, every file of shared/data."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from delan_ros.cli import main
from delan_ros.data.bags import read_bag
from delan_ros.data.frames import rotvec_to_matrix
from delan_ros.data.importers import import_csv, import_csv_to_bag
from delan_ros.data.recording import RecordingError
from delan_ros.robot.params import load_robot_params

def _ident_rows(n: int = 300, ncols: int = 31, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = 100.0 + np.cumsum(rng.choice([0.008, 0.01, 0.012], size=n))
    w = 2 * np.pi * 0.5
    q = 0.3 * np.sin(w * t[:, None] + np.arange(6)) + np.array([0, -1.57, 0, -1.57, 0, 0])
    qd = 0.3 * w * np.cos(w * t[:, None] + np.arange(6))
    cur = rng.normal(size=(n, 6))
    cols = [t[:, None], q, qd, cur]
    if ncols == 31:
        cols += [cur * 0.9, cur * 10]
    return np.round(np.hstack(cols), 4)

def _write(path: Path, rows: list[str], end: str = "\n") -> Path:
    path.write_text("\n".join(rows) + end)
    return path

def _fmt(row: np.ndarray) -> str:
    return ",".join(f"{v:.4f}" for v in row)

def test_every_kind_of_corrupt_row_is_dropped_and_named(tmp_path: Path) -> None:
    data = _ident_rows()
    rows = [_fmt(r) for r in data]
    rows[4] = ",".join(rows[4].split(",")[:-3])                    # line 5: wrong column count
    rows[9] = rows[9].replace(rows[9].split(",")[14], "nan", 1)    # line 10: NaN
    bad = data[14].copy(); bad[8] = 1e200; rows[14] = _fmt(bad)    # line 15: absurd qd
    dup = data[19].copy(); dup[0] = data[18][0]; rows[19] = _fmt(dup)          # line 20: duplicate time
    back = data[24].copy(); back[0] = data[23][0] - 0.5; rows[24] = _fmt(back)  # line 25: backwards
    jump = data[29].copy(); jump[1:7] = [-1.57, 0, 0, 0, 0, 0]; rows[29] = _fmt(jump)  # line 30
    rows[39] = rows[39].replace(rows[39].split(",")[3], "abc", 1)  # line 40: not a number
    rows[-1] = ",".join(rows[-1].split(",")[:12])                  # truncated last line, no newline
    rec, report = import_csv(_write(tmp_path / "log.csv", rows, end=""), "ur10e")
    assert report.dropped == {"wrong column count": [5, 300], "not a number": [10, 40],
                              "absurd magnitude": [15], "duplicate time": [20],
                              "time going backwards": [25], "discontinuous": [30]}
    assert report.rows == 300 and report.kept == 292 == len(rec)
    kept = np.delete(data, [4, 9, 14, 19, 24, 29, 39, 299], axis=0)
    assert np.array_equal(rec.stamps, np.round(kept[:, 0] * 1e9).astype(np.int64))
    assert np.array_equal(rec.q, kept[:, 1:7]) and np.array_equal(rec.current, kept[:, 13:19])
    assert np.array_equal(rec.extras["target_moment"], kept[:, 25:31])
    text = report.summary()
    assert "dropped 2 row(s), wrong column count: lines 5, 300" in text
    assert "dropped 1 row(s), discontinuous: lines 30" in text

def test_nineteen_columns_and_clean_file(tmp_path: Path) -> None:
    data = _ident_rows(50, ncols=19)
    rec, report = import_csv(_write(tmp_path / "a.csv", [_fmt(r) for r in data]), "ur10e")
    assert report.dropped == {} and report.kept == 50 and rec.extras == {}
    assert report.format == "identification log (19 columns)"

def test_garbage_files_fail_clearly(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="expected 31 or 19"):
        import_csv(_write(tmp_path / "a.csv", ["1,2,3", "4,5,6"]), "ur10e")
    with pytest.raises(RecordingError, match="only 0 usable rows"):
        import_csv(_write(tmp_path / "b.csv", [",".join(["1e300"] * 31)] * 3), "ur10e")
    with pytest.raises(RecordingError, match="lacks columns actual_q_0..5"):
        import_csv(_write(tmp_path / "c.csv", ["timestamp,actual_q_0", "1,2"]), "ur10e")

def _rtde_csv(path: Path, n: int = 40) -> tuple[Path, dict[str, np.ndarray]]:
    rng = np.random.default_rng(5)
    sig = {"timestamp": 10 + 0.002 * np.arange(n)[:, None],
           "actual_q": 0.01 * np.arange(n)[:, None] + np.linspace(-1, 1, 6),
           "actual_qd": np.full((n, 6), 0.5), "actual_current": rng.normal(size=(n, 6)),
           "actual_TCP_pose": np.hstack([rng.normal(size=(n, 3)) * 0.3, rng.normal(size=(n, 3))]),
           "actual_TCP_speed": rng.normal(size=(n, 6)) * 0.1,
           "actual_TCP_force": rng.normal(size=(n, 6)) * 10, "target_current": rng.normal(size=(n, 6)),
           "robot_mode": np.full((n, 1), 7.0)}
    header, cols = [], []
    for name, value in sig.items():
        header += [name] if value.shape[1] == 1 and name in ("timestamp", "robot_mode") else \
            [f"{name}_{k}" for k in range(value.shape[1])]
        cols.append(value)
    table = np.hstack(cols)
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(repr(float(v)) for v in r)
                                                      for r in table) + "\n")
    return path, sig

def test_rtde_recorder_csv_wrench_in_tool0(tmp_path: Path) -> None:
    path, sig = _rtde_csv(tmp_path / "rec.csv")
    rec, report = import_csv(path, "ur5")
    assert report.format == "ur_rtde recorder CSV" and report.dropped == {}
    rot = rotvec_to_matrix(sig["actual_TCP_pose"][:, 3:])
    # rotating the tool0 wrench back into base gives the logged base-frame wrench
    assert np.allclose(np.einsum("nij,nj->ni", rot, rec.wrench[:, :3]), sig["actual_TCP_force"][:, :3])
    assert np.allclose(np.einsum("nij,nj->ni", rot, rec.wrench[:, 3:]), sig["actual_TCP_force"][:, 3:])
    assert np.array_equal(rec.tcp_twist, sig["actual_TCP_speed"])
    assert np.array_equal(rec.tcp_pose[:, :3], sig["actual_TCP_pose"][:, :3])
    assert np.array_equal(rec.extras["target_current"], sig["target_current"])
    assert np.array_equal(rec.q, sig["actual_q"])

def test_cli_import_writes_a_bag(tmp_path: Path, capsys) -> None:
    data = _ident_rows(80)
    rows = [_fmt(r) for r in data]
    rows[10] = ",".join(rows[10].split(",")[:5])
    csv = _write(tmp_path / "run.csv", rows)
    assert main(["import", str(csv), "--robot", "ur10e", "--out", str(tmp_path / "run.mcap")]) == 0
    out = capsys.readouterr().out
    assert "kept 79, dropped 1" in out and "wrong column count: lines 11" in out
    rec = read_bag(tmp_path / "run.mcap", "ur10e")
    assert len(rec) == 79 and np.array_equal(rec.q, np.delete(data, 10, axis=0)[:, 1:7])
    assert set(rec.extras) == {"target_current", "target_moment"}
    report = import_csv_to_bag(csv, "ur10e", tmp_path / "run_db", storage="sqlite3")
    assert report.out == str(tmp_path / "run_db") and len(read_bag(tmp_path / "run_db")) == 79
    (tmp_path / "bad.csv").write_text("1,2\n")
    assert main(["import", str(tmp_path / "bad.csv"), "--robot", "ur10e", "--out",
                 str(tmp_path / "x.mcap")]) == 1
    assert "ERROR:" in capsys.readouterr().err and not (tmp_path / "x.mcap").exists()

# -- every CSV of shared/data -------------------------------------------------------------------
def _raw_rows(path: Path) -> tuple[dict[int, list[str]], int]:
    lines = path.read_text().split("\n")
    header = 1 if lines[0][:1].isalpha() else 0
    ncols = len(lines[0].split(",")) if header else max(
        (31, 19), key=lambda c: sum(1 for l in lines if l.count(",") + 1 == c))
    return {i + 1: l.split(",") for i, l in enumerate(lines) if l.strip() and i >= header}, ncols

def _floats(fields: list[str]) -> np.ndarray | None:
    try:
        return np.array([float(x) for x in fields])
    except ValueError:
        return None

def test_every_shared_csv_imports_and_drops_only_corrupt_rows(shared_dir: Path) -> None:
    files = sorted((shared_dir / "data").glob("*/*/*.csv")) + sorted((shared_dir / "data").glob("*/*.csv"))
    assert len(files) >= 40
    total_dropped = 0
    for path in files:
        robot = "ur5" if "ur5e" in str(path) else "ur10e"
        p = load_robot_params(robot)
        rec, report = import_csv(path, robot)
        raw, ncols = _raw_rows(path)
        assert report.rows == len(raw) and report.kept + report.dropped_count == report.rows
        assert len(rec) == report.kept
        first = path.read_text().split("\n", 1)[0].split(",")
        qcol, tcol = (first.index("actual_q_0"), first.index("timestamp")) if first[0][:1].isalpha() \
            else (1, 0)
        kept_lines = np.asarray(rec.meta["lines"])
        kept = {int(l): _floats(raw[int(l)]) for l in kept_lines}
        # kept rows are exactly the file's values, in strictly increasing time, continuous in q
        assert np.array_equal(rec.q, np.array([kept[l][qcol:qcol + 6] for l in kept_lines]))
        assert np.all(np.diff(rec.stamps) > 0)
        t = rec.stamps * 1e-9
        dq = np.abs(np.diff(rec.q, axis=0))
        dt = np.diff(t)
        near = dt <= 0.5
        assert np.all(dq[near] <= 1.5 * p.max_velocity * np.maximum(dt[near, None], 0.01) + 0.02), path
        # every dropped row is really corrupt for its reason
        for reason, lines in report.dropped.items():
            for line in lines:
                fields = raw[line]
                values = _floats(fields)
                before = kept_lines[kept_lines < line]
                after = kept_lines[kept_lines > line]
                prev = kept[int(before[-1])] if before.size else None
                if reason == "wrong column count":
                    assert len(fields) != ncols, (path, line)
                    continue
                if reason == "not a number":
                    assert values is None or not np.isfinite(values).all(), (path, line)
                    continue
                assert values is not None and len(values) == ncols
                q = values[qcol:qcol + 6]
                if reason == "absurd magnitude":
                    qd, cur = values[qcol + 6:qcol + 12], values[qcol + 12:qcol + 18]
                    big = (np.abs(q) > p.position_limit + 0.1).any() or \
                        (np.abs(qd) > 1.5 * p.max_velocity + 0.1).any() or \
                        (np.abs(cur) > 3 * p.max_torque / p.drive_gain).any() or \
                        np.abs(values).max() > 1e4 or not 0 <= values[tcol] < 1e7
                    assert big, (path, line)
                elif reason == "duplicate time":
                    assert prev is not None and values[tcol] == prev[tcol], (path, line)
                elif reason == "time going backwards":
                    assert prev is not None and values[tcol] < prev[tcol], (path, line)
                elif reason == "discontinuous":
                    def jumps(a: np.ndarray, b: np.ndarray) -> bool:
                        step = abs(b[tcol] - a[tcol])
                        return bool((np.abs(b[qcol:qcol + 6] - a[qcol:qcol + 6])
                                     > 1.5 * p.max_velocity * max(step, 0.002) + 0.02).any()) or step > 0.5
                    nxt = kept[int(after[0])] if after.size else None
                    assert (prev is not None and jumps(prev, values)) or \
                        (nxt is not None and jumps(values, nxt)), (path, line)
                else:
                    raise AssertionError(reason)
        total_dropped += report.dropped_count
    assert total_dropped > 0

def test_known_corrupt_shared_rows(ur10e_real: Path) -> None:
    path = ur10e_real / "identification_data" / "ur-20_02_19_15harm50secLoad.csv"
    _, report = import_csv(path, "ur10e")
    n_lines = len([l for l in path.read_text().split("\n") if l.strip()])
    assert report.dropped["wrong column count"] == [n_lines]  # the truncated last line
    assert report.dropped["absurd magnitude"] == [2, 3, 4, 5, 6, 7, 8, 10]
    clean = ur10e_real / "identification_data" / "ur-20_02_12-50sec_12harm.csv"
    assert import_csv(clean, "ur10e")[1].dropped == {}
    assert not math.isnan(report.rate_hz) and abs(report.rate_hz - 100) < 1


def _offset_csv(path: Path, offset: np.ndarray, n: int = 60, wobble: float = 0.0
                ) -> tuple[Path, dict[str, np.ndarray]]:
    """A recorder CSV made with the UR5 model and a TCP offset (its rotation about the TCP's z off by
    +-``wobble`` rad, alternating, as a sensor's noise); returns the flange truth."""
    from delan_ros.data.frames import matrix_to_quaternion
    from delan_ros.robot import load_robot

    robot = load_robot("ur5")
    t = 0.002 * np.arange(n)
    q = np.array([0.3, -1.2, 1.1, -1.5, -1.4, 0.2]) + 0.2 * np.sin(2 * t[:, None] + np.arange(6))
    qd = 0.4 * np.cos(2 * t[:, None] + np.arange(6))
    tool0 = robot.pose_batch(q)
    p0, r0 = tool0.position, tool0.rotation
    r_off = rotvec_to_matrix(offset[3:])
    p_tcp = p0 + r0 @ offset[:3]
    r_tcp = r0 @ r_off @ rotvec_to_matrix(np.outer(wobble * (-1.0) ** np.arange(n), [0, 0, 1]))
    import pinocchio as pin
    rv = np.array([pin.log3(r) for r in r_tcp])
    twist0 = np.einsum("nij,nj->ni", robot.jacobian_batch(q), qd)
    twist_tcp = twist0.copy()
    twist_tcp[:, :3] += np.cross(twist0[:, 3:], p_tcp - p0)
    f_tool = np.tile([3.0, -4.0, 12.0, 0.2, -0.1, 0.05], (n, 1))
    f_base = np.hstack([np.einsum("nij,nj->ni", r0, f_tool[:, :3]), np.einsum("nij,nj->ni", r0, f_tool[:, 3:])])
    f_base[:, 3:] += np.cross(p0 - p_tcp, f_base[:, :3])  # torque about the TCP
    cols = {"timestamp": t[:, None] + 5, "actual_q": q, "actual_qd": qd, "actual_current": np.ones((n, 6)),
            "actual_TCP_pose": np.hstack([p_tcp, rv]), "actual_TCP_speed": twist_tcp,
            "actual_TCP_force": f_base}
    header = ["timestamp"] + [f"{k}_{j}" for k in list(cols)[1:] for j in range(6)]
    table = np.hstack(list(cols.values()))
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(repr(float(v)) for v in r)
                                                      for r in table) + "\n")
    return path, {"p": p0, "quat": matrix_to_quaternion(r0), "twist": twist0, "wrench": f_tool}


def test_auto_tcp_offset_of_a_tool_turned_half_a_turn(tmp_path: Path) -> None:
    """rz = pi +- 1e-4: the poses' rotation vectors flip between about +pi z and -pi z; the offset is
    their mean rotation (a median of the vector components would be about no rotation)."""
    offset = np.array([0.01, -0.02, 0.17, 0.0, 0.0, np.pi])
    path, truth = _offset_csv(tmp_path / "tcp.csv", offset, wobble=1e-4)
    rec, report = import_csv(path, "ur5", tcp_offset="auto")
    np.testing.assert_allclose(rotvec_to_matrix(report.tcp_offset[3:]), rotvec_to_matrix(offset[3:]),
                               atol=1e-6)
    np.testing.assert_allclose(report.tcp_offset[:3], offset[:3], atol=1e-9)
    assert np.allclose(rec.tcp_pose[:, :3], truth["p"], atol=1e-6)


@pytest.mark.parametrize("how", ["given", "auto"])
def test_tcp_offset_is_moved_to_the_flange(tmp_path: Path, how: str) -> None:
    offset = np.array([0.01, -0.02, 0.17, 0.0, 0.0, 0.3])
    path, truth = _offset_csv(tmp_path / "tcp.csv", offset)
    rec, report = import_csv(path, "ur5", tcp_offset=offset if how == "given" else "auto")
    assert np.allclose(report.tcp_offset, offset, atol=1e-6)
    assert np.allclose(rec.tcp_pose[:, :3], truth["p"], atol=1e-9)
    assert np.allclose(rec.tcp_pose[:, 3:], truth["quat"], atol=1e-9)
    assert np.allclose(rec.tcp_twist, truth["twist"], atol=1e-9)
    assert np.allclose(rec.wrench, truth["wrench"], atol=1e-9)
    plain, _ = import_csv(path, "ur5")  # TCP = flange: the torque is left about the TCP
    assert not np.allclose(plain.wrench[:, 3:], truth["wrench"][:, 3:], atol=1e-3)
    with pytest.raises(RecordingError, match="does not follow the ur10e model"):
        import_csv(path, "ur10e", tcp_offset="auto")
    assert main(["import", str(path), "--robot", "ur5", "--tcp-offset", "0.01,-0.02,0.17,0,0,0.3",
                 "--out", str(tmp_path / "o.mcap")]) == 0
    assert np.allclose(read_bag(tmp_path / "o.mcap", "ur5").wrench, truth["wrench"], atol=1e-9)
