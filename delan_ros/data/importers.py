"""CSV logs -> Recordings / bags: the identification logs (31 or 19 columns, no header) of
shared/data/ur10e_real and ur_rtde recorder CSVs with a header row (shared/data/ur5e_ft_real).

Corrupt rows are dropped, never kept, and reported by 1-based line number and reason:

- ``wrong column count``: a row with another number of fields (e.g. a truncated last line);
- ``not a number``: a field that does not parse, or NaN / inf;
- ``absurd magnitude``: a value outside what the robot can do (|q| > position limit + 0.1 rad,
  |qd| > 1.5 max velocity + 0.1 rad/s, |current| > 3 max torque / drive gain, |moment| > 3 max
  torque, TCP position > 5 m, |wrench| > 1e4, time outside [0, 1e7) s);
- ``duplicate time`` / ``time going backwards``: controller time not strictly increasing;
- ``discontinuous``: a plausible-looking row whose positions jump further than the joints could move
  since the neighbouring rows (rows of another RTDE field layout mixed into the log); found by
  splitting the remaining rows into runs where each row follows from the previous one (time step in
  [0, 0.5] s, every |dq| <= 1.5 max velocity * max(dt, median dt) + 0.02 rad); rows of runs shorter
  than 10 rows are kept only if they follow from the kept row before and lead to the kept row after.

Stamps are the controller time of each row in ns (the 100 Hz logs jitter; the stamps are kept).
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from delan_ros.data.frames import (estimate_tcp_offset, matrix_to_quaternion, rotvec_to_matrix,
                                   rtde_pose_to_pose7, shift_twist_point, shift_wrench_point,
                                   tcp_to_tool0, wrench_base_to_tool0)
from delan_ros.data.recording import Recording, RecordingError
from delan_ros.robot.params import RobotParams, load_robot_params

log = logging.getLogger(__name__)

REASONS = ("wrong column count", "not a number", "absurd magnitude", "duplicate time",
           "time going backwards", "discontinuous")
IDENT_COLUMNS = (31, 19)
MAX_GAP_S = 0.5
MIN_RUN = 10
# RTDE outputs kept as Recording extras (and /rtde/<name> topics) when a recorder CSV has them.
RTDE_EXTRAS = ("target_q", "target_qd", "target_qdd", "target_current", "target_moment",
               "joint_control_output", "joint_temperatures", "ft_raw_wrench",
               "actual_tool_accelerometer")


@dataclass
class ImportReport:
    """What an import kept and dropped (line numbers are 1-based lines of the file)."""

    source: str
    format: str
    rows: int = 0
    kept: int = 0
    dropped: dict[str, list[int]] = field(default_factory=dict)
    out: str | None = None
    selected: tuple[int, int, int] | None = None  # (first line, last line, samples) written
    tcp_offset: list[float] | None = None  # TCP in tool0 used to recover the flange pose/wrench
    duration_s: float = 0.0
    rate_hz: float = float("nan")

    @property
    def dropped_count(self) -> int:
        return sum(len(v) for v in self.dropped.values())

    def summary(self) -> str:
        """Human-readable report: counts, then every dropped line by reason."""
        head = (f"{self.source}: {self.format}, {self.rows} rows, kept {self.kept}, dropped "
                f"{self.dropped_count}; {self.duration_s:.2f} s at {self.rate_hz:.1f} Hz")
        lines = [head]
        for reason in REASONS:
            rows = self.dropped.get(reason)
            if rows:
                lines.append(f"  dropped {len(rows)} row(s), {reason}: lines {_ranges(rows)}")
        if self.tcp_offset is not None:
            lines.append("  TCP offset in tool0 [x, y, z, rx, ry, rz]: "
                         + ", ".join(f"{x:.4f}" for x in self.tcp_offset))
        if self.selected:
            lines.append(f"  selected lines {self.selected[0]}-{self.selected[1]}: "
                         f"{self.selected[2]} samples")
        if self.out:
            lines.append(f"  wrote {self.out}")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form (also stored in ``Recording.meta['import']``)."""
        return {"source": self.source, "format": self.format, "rows": self.rows, "kept": self.kept,
                "dropped": {k: list(v) for k, v in self.dropped.items()}, "out": self.out}


def _ranges(rows: list[int]) -> str:
    parts: list[str] = []
    start = prev = rows[0]
    for r in rows[1:] + [None]:  # type: ignore[list-item]
        if r is not None and r == prev + 1:
            prev = r
            continue
        parts.append(str(start) if start == prev else f"{start}-{prev}")
        if r is not None:
            start = prev = r
    return ", ".join(parts)


@dataclass
class _Layout:
    """Where each signal sits in a row and its sanity bound (absolute value)."""

    ncols: int
    time: int
    blocks: dict[str, tuple[int, int]]  # name -> (first column, width)
    bounds: dict[str, np.ndarray]


def _bounds(params: RobotParams) -> dict[str, np.ndarray]:
    imax = 3.0 * params.max_torque / params.drive_gain
    return {
        "q": params.position_limit + 0.1, "qd": 1.5 * params.max_velocity + 0.1,
        "current": imax, "target_current": imax, "target_moment": 3.0 * params.max_torque,
        "target_q": params.position_limit + 0.1, "target_qd": 1.5 * params.max_velocity + 0.1,
        "tcp_pose": np.array([5, 5, 5, 2 * math.pi + 0.1, 2 * math.pi + 0.1, 2 * math.pi + 0.1]),
        "tcp_twist": np.full(6, 50.0), "wrench": np.full(6, 1e4),
    }


def physical_bounds(params: RobotParams) -> dict[str, np.ndarray]:
    """Absolute-value bounds of what the robot can do (the ``absurd magnitude`` check; also the
    estimator's input range check): keys ``q``, ``qd``, ``current``, ...."""
    return _bounds(params)


def _ident_layout(ncols: int, params: RobotParams) -> _Layout:
    blocks = {"q": (1, 6), "qd": (7, 6), "current": (13, 6)}
    if ncols == 31:
        blocks.update({"target_current": (19, 6), "target_moment": (25, 6)})
    return _Layout(ncols, 0, blocks, _bounds(params))


def _rtde_layout(header: list[str], params: RobotParams, path: Path) -> _Layout:
    index = {name.strip(): i for i, name in enumerate(header)}

    def block(prefix: str, width: int, required: bool) -> tuple[int, int] | None:
        names = [f"{prefix}_{k}" for k in range(width)]
        if all(n in index for n in names):
            first = index[names[0]]
            if [index[n] for n in names] == list(range(first, first + width)):
                return first, width
        if required:
            raise RecordingError(f"{path}: ur_rtde recorder CSV lacks columns {prefix}_0..{width - 1}")
        return None

    if "timestamp" not in index:
        raise RecordingError(f"{path}: ur_rtde recorder CSV has no 'timestamp' column")
    blocks: dict[str, tuple[int, int]] = {}
    for key, prefix in (("q", "actual_q"), ("qd", "actual_qd"), ("current", "actual_current")):
        blocks[key] = block(prefix, 6, True)  # type: ignore[assignment]
    for key, prefix in (("tcp_pose", "actual_TCP_pose"), ("tcp_twist", "actual_TCP_speed"),
                        ("wrench", "actual_TCP_force")):
        found = block(prefix, 6, False)
        if found:
            blocks[key] = found
    for name in RTDE_EXTRAS:
        width = 3 if name == "actual_tool_accelerometer" else 6
        found = block(name, width, False)
        if found:
            blocks["extra:" + name] = found
    return _Layout(len(header), index["timestamp"], blocks, _bounds(params))


def _detect(path: Path, lines: list[str], params: RobotParams) -> tuple[str, _Layout, int]:
    """(format name, layout, index of the first data line)."""
    first = next((i for i, l in enumerate(lines) if l.strip()), None)
    if first is None:
        raise RecordingError(f"{path}: empty file")
    head = lines[first].strip()
    if head[:1].isalpha():
        return "ur_rtde recorder CSV", _rtde_layout(head.split(","), params, path), first + 1
    counts = Counter(l.count(",") + 1 for l in lines if l.strip())
    ncols = max((c for c in counts if c in IDENT_COLUMNS), key=lambda c: counts[c], default=None)
    if ncols is None:
        raise RecordingError(f"{path}: not an identification log (rows have "
                             f"{sorted(counts)} columns, expected 31 or 19) and no header row")
    return f"identification log ({ncols} columns)", _ident_layout(ncols, params), 0


TcpOffset = Sequence[float] | str | None


def import_csv(path: str | Path, robot: str | Path | RobotParams, *,
               tcp_offset: TcpOffset = None) -> tuple[Recording, ImportReport]:
    """Read a CSV log into a :class:`Recording`, dropping corrupt rows.

    Args:
        path: identification log (31/19 columns) or ur_rtde recorder CSV (header row).
        robot: robot name / params YAML (joint names and the sanity bounds).
        tcp_offset: the controller's TCP in tool0 [x, y, z(, rx, ry, rz)] ([m], rotation vector) for
            recorder CSVs (actual_TCP_* refer to the TCP); ``"auto"`` estimates it from the robot
            model's forward kinematics; None: TCP = flange.
    Returns:
        (recording, report); ``recording.meta['import']`` holds the report.
    Raises:
        RecordingError: unknown format, missing columns, or fewer than 2 usable rows.
    """
    path = Path(path)
    params = robot if isinstance(robot, RobotParams) else load_robot_params(robot)
    with open(path, encoding="utf-8", errors="replace") as stream:
        lines = stream.read().split("\n")
    fmt, layout, start = _detect(path, lines, params)
    report = ImportReport(source=str(path), format=fmt)
    dropped: dict[str, list[int]] = {r: [] for r in REASONS}
    rows: list[list[float]] = []
    line_no: list[int] = []
    for i in range(start, len(lines)):
        text = lines[i].strip()
        if not text:
            continue
        report.rows += 1
        fields = text.split(",")
        if len(fields) != layout.ncols:
            dropped["wrong column count"].append(i + 1)
            continue
        try:
            values = [float(x) for x in fields]
        except ValueError:
            dropped["not a number"].append(i + 1)
            continue
        rows.append(values)
        line_no.append(i + 1)
    data = np.array(rows, dtype=np.float64).reshape(-1, layout.ncols)
    lines_arr = np.array(line_no, dtype=np.int64)
    keep = _screen(data, lines_arr, layout, params, dropped)
    data, lines_arr = data[keep], lines_arr[keep]
    report.dropped = {k: sorted(v) for k, v in dropped.items() if v}
    report.kept = int(data.shape[0])
    if report.kept < 2:
        raise RecordingError(f"{path}: only {report.kept} usable rows of {report.rows}\n"
                             + report.summary())
    rec = _recording(path, data, layout, params, tcp_offset)
    if "tcp_offset" in rec.meta:
        report.tcp_offset = [float(x) for x in rec.meta["tcp_offset"]]
    report.duration_s = float(rec.t[-1])
    report.rate_hz = rec.rate_hz
    rec.meta["import"] = report.as_dict()
    rec.meta["dropped"] = {k: len(v) for k, v in report.dropped.items()}
    rec.meta["lines"] = lines_arr
    log.info("%s", report.summary())
    return rec, report


def _screen(data: np.ndarray, lines: np.ndarray, layout: _Layout, params: RobotParams,
            dropped: dict[str, list[int]]) -> np.ndarray:
    """Mask of the rows that survive the NaN, magnitude, time and continuity checks."""
    n = data.shape[0]
    keep = np.ones(n, dtype=bool)
    finite = np.isfinite(data).all(axis=1)
    dropped["not a number"].extend(lines[~finite].tolist())
    keep &= finite
    t = data[:, layout.time]
    ok = (t >= 0) & (t < 1e7)
    for key, (first, width) in layout.blocks.items():
        bound = layout.bounds.get(key.removeprefix("extra:"))
        if bound is not None:
            with np.errstate(invalid="ignore"):
                ok &= (np.abs(data[:, first:first + width]) <= bound[:width]).all(axis=1)
    absurd = keep & ~ok
    dropped["absurd magnitude"].extend(lines[absurd].tolist())
    keep &= ok
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        return keep
    # continuity runs over the surviving rows (a repeated time does not break a run)
    q0, width = layout.blocks["q"]
    q = data[idx, q0:q0 + width]
    tt = t[idx]
    dt = np.diff(tt)
    nominal = float(np.median(dt[dt > 0])) if np.any(dt > 0) else 0.01
    limit = 1.5 * params.max_velocity

    def follows(a: int, b: int) -> bool:
        step = tt[b] - tt[a]
        jump = np.abs(q[b] - q[a]) <= limit * max(step, nominal) + 0.02
        return bool(0 <= step <= MAX_GAP_S and jump.all())

    jump_ok = (np.abs(np.diff(q, axis=0)) <= limit * np.maximum(dt, nominal)[:, None] + 0.02)
    linked = (dt >= 0) & (dt <= MAX_GAP_S) & jump_ok.all(axis=1)
    run_id = np.concatenate([[0], np.cumsum(~linked)])
    sizes = np.bincount(run_id)
    anchor = sizes[run_id] >= MIN_RUN
    if not anchor.any():  # no continuous run at all: trust the longest one
        anchor = run_id == int(np.argmax(sizes))
    anchors = np.flatnonzero(anchor)
    good = anchor.copy()
    prev = -1
    for k in range(idx.size):  # re-attach isolated rows that fit both kept neighbours
        if not anchor[k]:
            nxt_pos = np.searchsorted(anchors, k)
            nxt = int(anchors[nxt_pos]) if nxt_pos < anchors.size else -1
            good[k] = (prev < 0 or follows(prev, k)) and (nxt < 0 or follows(k, nxt))
        if good[k]:
            prev = k
    last_t = -math.inf
    for k, row in enumerate(idx):
        if good[k] and tt[k] > last_t:
            last_t = tt[k]
            continue
        if tt[k] == last_t:
            reason = "duplicate time"
        elif tt[k] < last_t:
            reason = "time going backwards"
        else:
            reason = "discontinuous"
        dropped[reason].append(int(lines[row]))
        keep[row] = False
    return keep


def _recording(path: Path, data: np.ndarray, layout: _Layout, params: RobotParams,
               tcp_offset: TcpOffset = None) -> Recording:
    def block(key: str) -> np.ndarray:
        first, width = layout.blocks[key]
        return np.ascontiguousarray(data[:, first:first + width])

    stamps = np.round(data[:, layout.time] * 1e9).astype(np.int64)
    meta: dict[str, Any] = {"source": str(path), "robot": params.name}
    tcp_pose = wrench = tcp_twist = None
    if "tcp_pose" in layout.blocks:
        pose6 = block("tcp_pose")
        rot_tcp = rotvec_to_matrix(pose6[:, 3:])
        offset = _tcp_offset(tcp_offset, params, block("q"), pose6[:, :3], rot_tcp, path)
        if offset is None:  # TCP = flange
            pos, rot, tcp_pose = pose6[:, :3], rot_tcp, rtde_pose_to_pose7(pose6)
        else:
            meta["tcp_offset"] = offset
            pos, rot = tcp_to_tool0(pose6[:, :3], rot_tcp, offset)
            tcp_pose = np.concatenate([pos, matrix_to_quaternion(rot)], axis=1)
        if "wrench" in layout.blocks:  # torque about the TCP -> about the flange origin, in tool0
            wrench = wrench_base_to_tool0(shift_wrench_point(block("wrench"), pose6[:, :3] - pos), rot)
        if "tcp_twist" in layout.blocks:
            tcp_twist = shift_twist_point(block("tcp_twist"), pos - pose6[:, :3])
    elif "wrench" in layout.blocks:
        log.warning("%s: actual_TCP_force without actual_TCP_pose cannot be put in tool0: dropped",
                    path)
    if tcp_twist is None and "tcp_twist" in layout.blocks:
        tcp_twist = block("tcp_twist")
    extras = {k.removeprefix("extra:"): block(k) for k in layout.blocks
              if k.startswith("extra:") or k in ("target_current", "target_moment")}
    return Recording(stamps=stamps, q=block("q"), qd=block("qd"), current=block("current"),
                     wrench=wrench, tcp_pose=tcp_pose, tcp_twist=tcp_twist,
                     joint_names=params.joint_names, extras=extras, meta=meta,
                     bag_metadata={"robot": params.name})  # written into the bag: its robot type


AUTO_TCP_SPREAD_M = 0.005


def _tcp_offset(value: TcpOffset, params: RobotParams, q: np.ndarray, p_tcp: np.ndarray,
                rot_tcp: np.ndarray, path: Path) -> np.ndarray | None:
    """The TCP offset to undo (6,), or None for a TCP on the flange."""
    if value is None:
        return None
    if isinstance(value, str):
        if value != "auto":
            raise ValueError(f"tcp_offset must be 3 or 6 numbers or 'auto', got {value!r}")
        from delan_ros.robot import load_robot

        flange = load_robot(params).pose_batch(q)
        p_fk, rot_fk = flange.position, flange.rotation
        offset = estimate_tcp_offset(p_fk, rot_fk, p_tcp, rot_tcp)
        spread = float(np.abs(np.einsum("nji,nj->ni", rot_fk, p_tcp - p_fk) - offset[:3]).max())
        if spread > AUTO_TCP_SPREAD_M:
            raise RecordingError(f"{path}: actual_TCP_pose does not follow the {params.name} model's "
                                 f"kinematics (TCP offset varies by {spread:.3f} m): wrong robot? "
                                 "give the TCP offset instead of 'auto'")
        log.info("%s: estimated TCP offset %s", path, np.round(offset, 4))
        return offset
    off = np.asarray(value, dtype=np.float64).reshape(-1)
    if off.shape[0] not in (3, 6) or not np.all(np.isfinite(off)):
        raise ValueError(f"tcp_offset must be 3 or 6 finite numbers, got {list(value)}")
    off = np.concatenate([off, np.zeros(6 - off.shape[0])])
    return None if not off.any() else off


def select_lines(rec: Recording, first: int, last: int) -> Recording:
    """The samples imported from file lines ``first..last`` (1-based, inclusive)."""
    lines = np.asarray(rec.meta["lines"])
    start, stop = int(np.searchsorted(lines, first)), int(np.searchsorted(lines, last, side="right"))
    if stop - start < 2:
        raise RecordingError(f"lines {first}-{last} hold {stop - start} usable rows")
    out = rec.slice(start, stop)
    out.meta["lines"] = lines[start:stop]
    return out


def import_csv_to_bag(path: str | Path, robot: str | Path | RobotParams, out: str | Path,
                      storage: str = "mcap", *, lines: tuple[int, int] | None = None,
                      compress: bool = False, tcp_offset: TcpOffset = None) -> ImportReport:
    """Import a CSV log (:func:`import_csv`) and write it as a bag; returns the report.

    Args:
        tcp_offset: see :func:`import_csv`.
        lines: keep only the rows of file lines (first, last), 1-based inclusive.
        compress: zstd-compress the MCAP chunks.
    """
    from delan_ros.data.bags import write_recording

    rec, report = import_csv(path, robot, tcp_offset=tcp_offset)
    if lines is not None:
        rec = select_lines(rec, *lines)
        report.selected = (int(lines[0]), int(lines[1]), len(rec))
    write_recording(out, rec, storage, compress=compress)
    report.out = str(out)
    return report
