"""Aligning the decoded topics of a bag into one :class:`~delan_ros.data.recording.Recording`.

:class:`Columns` collects one topic's stamps and values (preallocated from the bag index);
:func:`assemble` checks stamps and values, puts every stream on the /joint_states stamps (exact
header match, else linear interpolation inside the stream's time span), trims to the samples
where all streams overlap and picks the current source (/motor_currents, else the effort of
/joint_states). :func:`match_joint_names` maps a message's joint order onto the robot's.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from delan_ros import topics as T
from delan_ros.data import cdr
from delan_ros.data.recording import Recording, RecordingError
from delan_ros.joint_names import joint_prefix, strip_prefix

log = logging.getLogger(__name__)


def match_joint_names(names: Sequence[str], expected: Sequence[str], where: str) -> np.ndarray:
    """Index array p with ``names[p[j]] == expected[j]`` (a common tf prefix is allowed).

    Raises:
        RecordingError: names missing, unexpected or duplicated, naming them.
    """
    names = list(names)
    if len(set(names)) != len(names):
        dup = sorted({x for x in names if names.count(x) > 1})
        raise RecordingError(f"{where}: duplicate joint names {dup}")
    prefix = joint_prefix(names, expected)
    lookup = {x: i for i, x in enumerate(strip_prefix(names, prefix or ""))}
    missing = [e for e in expected if e not in lookup]
    unexpected = sorted(set(lookup) - set(expected))
    if missing or unexpected:
        raise RecordingError(f"{where}: joint names do not match the robot: missing {missing}, "
                             f"unexpected {unexpected} (robot joints: {list(expected)})")
    return np.array([lookup[e] for e in expected], dtype=np.intp)


class Columns:
    """Growable (n, width) float64 columns + int64 stamps, preallocated from the bag index.

    A column is allocated on its first value, so unused JointState fields cost nothing.
    """

    def __init__(self, capacity: int, widths: Sequence[int]) -> None:
        self.n = 0
        self.capacity = max(int(capacity), 16)
        self.stamps = np.empty(self.capacity, dtype=np.int64)
        self.widths = list(widths)
        self.cols: list[np.ndarray | None] = [None] * len(self.widths)
        self.empty = [0] * len(widths)  # messages without this field
        self.missing = np.zeros((self.capacity, len(self.widths)), dtype=bool)  # which ones

    def _grow(self) -> None:
        self.capacity *= 2
        self.stamps = np.resize(self.stamps, self.capacity)
        self.missing = np.concatenate([self.missing, np.zeros_like(self.missing)])
        self.cols = [None if c is None else np.concatenate([c, np.full_like(c, np.nan)])
                     for c in self.cols]

    def split(self, k: int) -> "Columns":
        """Remove the first ``k`` messages and return them as new Columns (a streamed read)."""
        k = min(max(int(k), 0), self.n)
        head = Columns(k, self.widths)
        head.n = k
        head.stamps[:k] = self.stamps[:k]
        head.missing[:k] = self.missing[:k]
        head.cols = [None if c is None else c[:k].copy() for c in self.cols]
        head.empty = [int(x) for x in head.missing[:k].sum(axis=0)]
        rest = self.n - k
        self.stamps[:rest] = self.stamps[k:self.n]
        self.missing[:rest] = self.missing[k:self.n]
        self.missing[rest:] = False
        for c in self.cols:
            if c is not None:
                c[:rest] = c[k:self.n]
                c[rest:] = np.nan
        self.n = rest
        self.empty = [int(x) for x in self.missing[:rest].sum(axis=0)]
        return head

    def append(self, stamp: int, values: Sequence[np.ndarray | Sequence[float] | None]) -> None:
        if self.n == self.capacity:
            self._grow()
        i = self.n
        self.stamps[i] = stamp
        for k, v in enumerate(values):
            if v is None:
                self.empty[k] += 1
                self.missing[i, k] = True
                continue
            col = self.cols[k]
            if col is None:
                col = self.cols[k] = np.full((self.capacity, self.widths[k]), np.nan)
            col[i] = v
        self.n = i + 1

    def arrays(self) -> tuple[np.ndarray, list[np.ndarray]]:
        """Stamps and columns of the messages read (views; an unused column is all NaN)."""
        n = self.n
        return self.stamps[:n], [np.full((n, w), np.nan) if c is None else c[:n]
                                 for c, w in zip(self.cols, self.widths)]

    def column(self, k: int) -> np.ndarray:
        """One column (views), all NaN if no message had it."""
        c = self.cols[k]
        return np.full((self.n, self.widths[k]), np.nan) if c is None else c[:self.n]


def check_stamps(path: Path, topic: str, stamps: np.ndarray) -> None:
    if stamps.shape[0] > 1:
        steps = np.diff(stamps)
        bad = np.flatnonzero(steps <= 0)
        if bad.size:
            k = int(bad[0])
            kind = "duplicate" if steps[k] == 0 else "non-monotonic"
            raise RecordingError(f"{path}: {kind} header stamps on {topic} at message {k + 1} "
                                 f"({stamps[k]} -> {stamps[k + 1]} ns; {bad.size} such steps)")


def check_finite(path: Path, topic: str, what: str, values: np.ndarray, stamps: np.ndarray) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        row = int(np.argwhere(bad)[0][0])
        raise RecordingError(f"{path}: {topic} {what} has NaN/inf values ({int(bad.any(axis=1).sum())}"
                             f" messages, first at message {row}, stamp {stamps[row]} ns)")


def align_stream(base: np.ndarray, stamps: np.ndarray, values: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, str]:
    """Values of a stream at the base stamps: exact header match, else linear interpolation.

    Returns (values on base (N, k), valid mask (N,), method).
    """
    idx = np.searchsorted(stamps, base)
    inside = idx < stamps.shape[0]
    exact = np.zeros(base.shape[0], dtype=bool)
    exact[inside] = stamps[idx[inside]] == base[inside]
    if exact.all():
        same = idx.shape[0] == stamps.shape[0]  # one message per base stamp, in order: no copy
        return (values if same else values[idx]), exact, "exact"
    valid = (base >= stamps[0]) & (base <= stamps[-1])
    out = np.full((base.shape[0], values.shape[1]), np.nan)
    if stamps.shape[0] >= 2:
        x = (stamps - stamps[0]).astype(np.float64)
        xb = (base - stamps[0]).astype(np.float64)
        for k in range(values.shape[1]):
            out[:, k] = np.interp(xb, x, values[:, k])
    else:
        valid &= exact
        out[exact] = values[idx[exact]]
    return out, valid, "interpolated"


def assemble(path: Path, wanted: dict[str, tuple[str, Any]], columns: dict[str, Columns],
              decoders: dict[str, cdr.JointStateDecoder], expected: tuple[str, ...],
              require_current: bool, name_of: dict[str, str]) -> Recording:
    js_topic = name_of[T.JOINT_STATES]
    js = columns[js_topic]
    stamps = js.stamps[:js.n]
    q, qd = js.column(0), js.column(1)
    n = stamps.shape[0]
    if n == 0:
        raise RecordingError(f"{path}: {js_topic} has no messages")
    check_stamps(path, js_topic, stamps)
    col = columns[js_topic]
    for k, what in ((0, "position"), (1, "velocity")):
        if col.empty[k]:
            raise RecordingError(f"{path}: {js_topic}: {col.empty[k]} of {n} messages have no {what}")
        check_finite(path, js_topic, what, (q, qd)[k], stamps)
    meta: dict[str, Any] = {"source": str(path), "alignment": {}}
    valid = np.ones(n, dtype=bool)
    streams: dict[str, np.ndarray] = {}

    def take(topic: str, values: np.ndarray, what: str, key: str) -> None:
        nonlocal valid
        st = columns[topic].stamps[:columns[topic].n]
        check_stamps(path, topic, st)
        check_finite(path, topic, what, values, st)
        out, ok, method = align_stream(stamps, st, values)
        if not ok.any():
            raise RecordingError(f"{path}: {topic} does not overlap {js_topic} in time")
        meta["alignment"][topic] = method
        streams[key] = out
        valid &= ok

    mc_topic = name_of[T.MOTOR_CURRENTS]
    if mc_topic in columns and columns[mc_topic].n and columns[mc_topic].empty[2] == 0:
        take(mc_topic, columns[mc_topic].column(2), "effort", "current")
        meta["current_source"] = mc_topic
    elif mc_topic in columns and columns[mc_topic].n and columns[mc_topic].empty[2] < columns[mc_topic].n:
        raise RecordingError(f"{path}: {mc_topic}: {columns[mc_topic].empty[2]} of "
                             f"{columns[mc_topic].n} messages have no effort")
    elif col.empty[2] == 0:
        js_effort = js.column(2)
        check_finite(path, js_topic, "effort", js_effort, stamps)
        streams["current"] = js_effort
        meta["current_source"] = js_topic
    elif require_current:
        why = "has no effort" if col.empty[2] == n else f"lacks effort in {col.empty[2]} of {n} messages"
        raise RecordingError(f"{path}: no motor currents: {mc_topic} is missing and {js_topic} {why}")
    else:
        streams["current"] = np.zeros((n, len(expected)))
        meta["current_source"] = "none"
    for role, key in ((T.WRENCH, "wrench"), (T.TCP_POSE, "tcp_pose"), (T.TCP_TWIST, "tcp_twist")):
        topic = name_of[role]
        if topic in columns and columns[topic].n:
            take(topic, columns[topic].column(0), "values", key)
    for topic, (role, _conn) in wanted.items():
        if role.startswith("extra:") and topic in columns and columns[topic].n:
            c = columns[topic]
            values = c.column(2)
            if c.empty[2]:
                raise RecordingError(f"{path}: {topic}: {c.empty[2]} of {c.n} messages have no effort")
            names = decoders[topic].names or ()
            if len(names) == len(expected):
                try:
                    values = values[:, match_joint_names(names, expected, topic)]
                except RecordingError:
                    pass
            take(topic, values, "effort", "extra:" + role[6:])
    if not valid.all():
        keep = np.flatnonzero(valid)
        first, last = int(keep[0]), int(keep[-1]) + 1
        meta["trimmed"] = {"start": first, "stop": last, "of": n}
        log.info("%s: kept samples [%d, %d) of %d where every stream overlaps", path, first, last, n)
    else:
        first, last = 0, n
    sl = slice(first, last)
    whole = first == 0 and last == n

    def cut(a: np.ndarray) -> np.ndarray:
        return a if whole else a[sl].copy()

    if "tcp_pose" in streams and meta["alignment"].get(name_of[T.TCP_POSE]) == "interpolated":
        quat = streams["tcp_pose"][:, 3:]
        streams["tcp_pose"][:, 3:] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    try:
        return Recording(
            stamps=cut(stamps), q=cut(q), qd=cut(qd), current=cut(streams["current"]),
            wrench=cut(streams["wrench"]) if "wrench" in streams else None,
            tcp_pose=cut(streams["tcp_pose"]) if "tcp_pose" in streams else None,
            tcp_twist=cut(streams["tcp_twist"]) if "tcp_twist" in streams else None,
            joint_names=expected,
            extras={k[6:]: cut(v) for k, v in streams.items() if k.startswith("extra:")},
            meta=meta)
    except RecordingError as error:
        raise RecordingError(f"{path}: {error}") from None
