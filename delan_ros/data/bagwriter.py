"""Writing bags of CONTRACT section 2: :class:`BagWriter` and :func:`write_recording`.

The types the project writes are serialised by the hand-written encoders of
:mod:`delan_ros.data.cdr` (same bytes as rosbags' serialiser, constant parts cached per topic) and,
for MCAP, written by :mod:`delan_ros.data.rawwrite` through :mod:`~.bagstorage` (sqlite3 through
rosbags); other types go through rosbags. :meth:`BagWriter.write_streams` writes whole arrays
(N samples x several topics, built by :mod:`~.streams`) at once. The output is written under a
temporary sibling and moved into place on ``close()``, so a failed write never destroys an
existing bag.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path
from types import TracebackType
from typing import Any, Mapping, Sequence

import numpy as np

from delan_ros import topics as T
from delan_ros.data import cdr
from delan_ros.data.bagstorage import McapStorage, RosbagsStorage
from delan_ros.data.msgdefs import MSGDEFS
from delan_ros.data.outputs import check_writable, is_stream, publish, temporary_folder
from delan_ros.data.recording import Recording
from delan_ros.data.streams import (Stream, joint_state_stream, pose_stream, twist_stream,
                                    wrench_stream)
from delan_ros.data.typestore import typestore

log = logging.getLogger(__name__)

STORAGES = ("mcap", "sqlite3")


def _check_metadata(metadata: Mapping[str, str]) -> None:
    for key, value in metadata.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise ValueError(f"bag metadata must map strings to strings, got {key!r}: {value!r}")


class BagWriter:
    """Write standard messages into a bare .mcap (path ends in .mcap) or a rosbag2 directory.

    Args:
        path: output; ``*.mcap`` gives a bare MCAP file, anything else a rosbag2 directory.
        storage: ``mcap`` or ``sqlite3`` (rosbag2 directory only; a bare file is always MCAP).
        overwrite: replace an existing output on a successful ``close()`` (never before).
        compress: zstd-compress MCAP chunks.
        fast: serialise with :mod:`delan_ros.data.cdr` and write MCAP with
            :mod:`~.rawwrite` (False: the reference path, rosbags' ``serialize_cdr`` +
            ``Writer.write`` for every message; the same bytes per message, slower).
        metadata: bag metadata (string keys and values; more can be set in :attr:`metadata`
            before ``close()``): an MCAP metadata record named ``delan_ros`` and, in a rosbag2
            directory, ``custom_data`` of metadata.yaml; :func:`~.bagreader.read_bag` returns it
            as ``Recording.bag_metadata``.

    Every ``write_*`` takes the header stamp [ns]; it is also used as the bag (log) time unless
    ``log_ns`` is given. Topics are registered on first use.
    """

    def __init__(self, path: str | Path, storage: str = "mcap", *, overwrite: bool = True,
                 compress: bool = False, fast: bool = True,
                 metadata: Mapping[str, str] | None = None) -> None:
        self.path = Path(path)
        self.bare = self.path.suffix == ".mcap" or is_stream(self.path)  # a stream holds one file
        if storage not in STORAGES:
            raise ValueError(f"unknown bag storage '{storage}': expected one of {', '.join(STORAGES)}")
        if self.bare and storage != "mcap":
            raise ValueError(f"{self.path}: a .mcap file must use mcap storage, not {storage}")
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path} exists already (overwrite=False)")
        self.metadata: dict[str, str] = dict(metadata or {})
        _check_metadata(self.metadata)
        check_writable(self.path)
        self._tmp = temporary_folder(self.path)
        self._connections: dict[str, Any] = {}
        self.count = 0
        self.fast = fast
        self._closed = False
        self._js: dict[tuple[tuple[str, ...], str], cdr.JointStateEncoder] = {}
        self._fixed: dict[tuple[str, str], cdr.FixedEncoder] = {}
        inner = self._tmp / (self.path.stem if self.bare and not fast else self.path.name)
        self._inner = inner
        try:
            if fast and storage == "mcap":
                if not self.bare:
                    inner.mkdir()
                self._produced = inner if self.bare else inner / f"{inner.name}.mcap"
                self._storage: Any = McapStorage(self._produced, None if self.bare else inner,
                                                 compress)
            else:
                self._produced = inner / f"{inner.name}.mcap" if self.bare else inner
                self._storage = RosbagsStorage(inner, storage, compress, bulk=fast)
        except Exception:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        if not fast:
            # the slow path builds rosbags messages: load the typestore now (~0.1 s) rather than
            # stall the first write of a live stream
            typestore()

    # context manager: close on success, abort (keep nothing, touch nothing) on error
    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    @property
    def _store(self) -> Any:
        """rosbags' typestore (imported on first use: the fast path does not need it)."""
        return typestore()

    @property
    def _types(self) -> Any:
        return typestore().types

    def _connection(self, topic: str, msgtype: str) -> Any:
        conn = self._connections.get(topic)
        if conn is None:
            expected = T.MSG_TYPES.get(topic)
            if expected is not None and expected != msgtype:
                raise ValueError(f"topic {topic} carries {expected}, not {msgtype}")
            known = MSGDEFS.get(msgtype) if self.fast else None
            if known is None:
                known = (self._store.generate_msgdef(msgtype, ros_version=2)[0],
                         self._store.hash_rihs01(msgtype))
            conn = self._storage.add_connection(topic, msgtype, known[0], known[1])
            self._connections[topic] = conn
        elif conn.msgtype != msgtype:
            raise ValueError(f"topic {topic} was opened as {conn.msgtype}, not {msgtype}")
        return conn

    def _header(self, stamp_ns: int, frame_id: str) -> Any:
        stamp_ns = int(stamp_ns)
        if stamp_ns < 0:
            raise ValueError(f"negative stamp {stamp_ns} ns")
        time = self._types["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000,
                                                         nanosec=stamp_ns % 1_000_000_000)
        return self._types["std_msgs/msg/Header"](stamp=time, frame_id=frame_id)

    def _write(self, topic: str, msgtype: str, msg: Any, log_ns: int) -> None:
        """Write a rosbags message object (Bool / Int32 encoded directly, others by rosbags)."""
        if self.fast and msgtype == cdr.INT32:
            data = cdr.encode_int32(msg.data)
        elif self.fast and msgtype == cdr.BOOL:
            data = cdr.encode_bool(msg.data)
        else:
            data = self._store.serialize_cdr(msg, msgtype)
        self.write_raw(topic, msgtype, log_ns, data)

    def write_raw(self, topic: str, msgtype: str, log_ns: int, data: bytes | memoryview) -> None:
        """Write one message already serialised as CDR (with its 4-byte encapsulation header)."""
        if self._closed:
            raise ValueError(f"{self.path}: writer is closed")
        conn = self._connection(topic, msgtype)
        self._storage.write(conn, int(log_ns), data)
        self.count += 1

    def _write_fast(self, topic: str, msgtype: str, log_ns: int, data: bytes) -> None:
        conn = self._connections.get(topic)
        if conn is None or conn.msgtype != msgtype or self._closed:
            self.write_raw(topic, msgtype, log_ns, data)  # first message, or an error to raise
            return
        self._storage.write(conn, int(log_ns), data)
        self.count += 1

    def _js_encoder(self, names: Sequence[str], frame_id: str) -> cdr.JointStateEncoder:
        key = (tuple(names), frame_id)
        enc = self._js.get(key)
        if enc is None:
            if len(self._js) > 64:  # names / frames that keep changing: do not grow without bound
                self._js.clear()
            enc = self._js[key] = cdr.JointStateEncoder(*key)
        return enc

    def _fixed_encoder(self, msgtype: str, frame_id: str) -> cdr.FixedEncoder:
        key = (msgtype, frame_id)
        enc = self._fixed.get(key)
        if enc is None:
            if len(self._fixed) > 64:
                self._fixed.clear()
            enc = self._fixed[key] = cdr.FixedEncoder(msgtype, frame_id)
        return enc

    def write_streams(self, stamps_ns: Sequence[int] | np.ndarray, streams: Sequence["Stream"], *,
                      log_ns: Sequence[int] | np.ndarray | None = None, block: int = 4096) -> None:
        """Write N samples of several topics: message k of every stream at stamp k, in stream order.

        Args:
            stamps_ns: (N,) header stamps [ns].
            streams: from :func:`joint_state_stream`, :func:`wrench_stream`, :func:`pose_stream`,
                :func:`twist_stream`, :func:`bool_stream`, :func:`int32_stream` (N values each).
            log_ns: (N,) bag times [ns] (default: the stamps).
            block: samples encoded at a time (bounds the memory of the encoded bytes).
        """
        if self._closed:
            raise ValueError(f"{self.path}: writer is closed")
        stamps = np.asarray(stamps_ns).reshape(-1)
        if stamps.dtype.kind not in "iu":
            raise ValueError(f"stamps must be integers [ns], got {stamps.dtype}")
        logs = stamps if log_ns is None else np.asarray(log_ns).reshape(-1)
        if logs.shape != stamps.shape or logs.dtype.kind not in "iu":
            raise ValueError(f"log_ns must be {stamps.shape[0]} integers [ns]")
        n = stamps.shape[0]
        for s in streams:
            if s.length != n:
                raise ValueError(f"{s.topic}: {s.length} values for {n} stamps")
        conns = [self._connection(s.topic, s.msgtype) for s in streams]
        for start in range(0, n, max(int(block), 1)):
            sl = slice(start, min(start + block, n))
            if self.fast:
                rows = [s.encode(stamps[sl], sl) for s in streams]
                self._storage.write_arrays(conns, logs[sl], rows)
            else:
                for k, t in zip(range(sl.start, sl.stop), logs[sl].tolist()):
                    for s in streams:
                        s.write_one(self, int(stamps[k]), k, t)
            self.count += (sl.stop - sl.start) * len(streams)

    def write_joint_state(self, topic: str, stamp_ns: int, names: Sequence[str],
                          position: Sequence[float] | np.ndarray | None = None,
                          velocity: Sequence[float] | np.ndarray | None = None,
                          effort: Sequence[float] | np.ndarray | None = None, *,
                          log_ns: int | None = None, frame_id: str = "") -> None:
        """Write a sensor_msgs/JointState (unset arrays stay empty, as ROS allows)."""
        def arr(value: Any, what: str) -> np.ndarray:
            if value is None:
                return np.zeros(0, dtype=np.float64)
            out = np.ascontiguousarray(value, dtype=np.float64).reshape(-1)
            if out.shape[0] != len(names):
                raise ValueError(f"{topic}: {what} has {out.shape[0]} values for {len(names)} names")
            return out
        if self.fast:
            blocks = [arr(v, w) for v, w in ((position, "position"), (velocity, "velocity"),
                                             (effort, "effort")) if v is not None]
            lay = self._js_encoder(names, frame_id).layout(
                (position is not None, velocity is not None, effort is not None))
            data = lay.pack(int(stamp_ns), blocks if names else [])
            self._write_fast(topic, cdr.JOINT_STATE, stamp_ns if log_ns is None else log_ns, data)
            return
        msg = self._types["sensor_msgs/msg/JointState"](
            header=self._header(stamp_ns, frame_id), name=list(names),
            position=arr(position, "position"), velocity=arr(velocity, "velocity"),
            effort=arr(effort, "effort"))
        self._write(topic, "sensor_msgs/msg/JointState", msg, stamp_ns if log_ns is None else log_ns)

    def write_wrench(self, topic: str, stamp_ns: int, wrench6: Sequence[float] | np.ndarray,
                     frame_id: str = T.TOOL_FRAME, *, log_ns: int | None = None) -> None:
        """Write a geometry_msgs/WrenchStamped [fx, fy, fz, tx, ty, tz] ([N], [N m])."""
        if self.fast:
            values = _array(wrench6, 6, topic)
            data = self._fixed_encoder(cdr.WRENCH, frame_id).layout.pack(int(stamp_ns), [values])
            self._write_fast(topic, cdr.WRENCH, stamp_ns if log_ns is None else log_ns, data)
            return
        w = _vector(wrench6, 6, topic)
        v3 = self._types["geometry_msgs/msg/Vector3"]
        msg = self._types["geometry_msgs/msg/WrenchStamped"](
            header=self._header(stamp_ns, frame_id),
            wrench=self._types["geometry_msgs/msg/Wrench"](force=v3(x=w[0], y=w[1], z=w[2]),
                                                           torque=v3(x=w[3], y=w[4], z=w[5])))
        self._write(topic, "geometry_msgs/msg/WrenchStamped", msg,
                    stamp_ns if log_ns is None else log_ns)

    def write_pose(self, topic: str, stamp_ns: int, pose7: Sequence[float] | np.ndarray,
                   frame_id: str = T.BASE_FRAME, *, log_ns: int | None = None) -> None:
        """Write a geometry_msgs/PoseStamped [x, y, z, qx, qy, qz, qw] ([m])."""
        if self.fast:
            values = _array(pose7, 7, topic)
            data = self._fixed_encoder(cdr.POSE, frame_id).layout.pack(int(stamp_ns), [values])
            self._write_fast(topic, cdr.POSE, stamp_ns if log_ns is None else log_ns, data)
            return
        p = _vector(pose7, 7, topic)
        msg = self._types["geometry_msgs/msg/PoseStamped"](
            header=self._header(stamp_ns, frame_id),
            pose=self._types["geometry_msgs/msg/Pose"](
                position=self._types["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                orientation=self._types["geometry_msgs/msg/Quaternion"](x=p[3], y=p[4], z=p[5],
                                                                        w=p[6])))
        self._write(topic, "geometry_msgs/msg/PoseStamped", msg,
                    stamp_ns if log_ns is None else log_ns)

    def write_twist(self, topic: str, stamp_ns: int, twist6: Sequence[float] | np.ndarray,
                    frame_id: str = T.BASE_FRAME, *, log_ns: int | None = None) -> None:
        """Write a geometry_msgs/TwistStamped [vx, vy, vz, wx, wy, wz] ([m/s], [rad/s])."""
        if self.fast:
            values = _array(twist6, 6, topic)
            data = self._fixed_encoder(cdr.TWIST, frame_id).layout.pack(int(stamp_ns), [values])
            self._write_fast(topic, cdr.TWIST, stamp_ns if log_ns is None else log_ns, data)
            return
        v = _vector(twist6, 6, topic)
        v3 = self._types["geometry_msgs/msg/Vector3"]
        msg = self._types["geometry_msgs/msg/TwistStamped"](
            header=self._header(stamp_ns, frame_id),
            twist=self._types["geometry_msgs/msg/Twist"](linear=v3(x=v[0], y=v[1], z=v[2]),
                                                         angular=v3(x=v[3], y=v[4], z=v[5])))
        self._write(topic, "geometry_msgs/msg/TwistStamped", msg,
                    stamp_ns if log_ns is None else log_ns)

    def write_bool(self, topic: str, stamp_ns: int, value: bool, *, log_ns: int | None = None) -> None:
        """Write a std_msgs/Bool (it has no header: the stamp is the bag time)."""
        if self.fast:
            self._write_fast(topic, cdr.BOOL, stamp_ns if log_ns is None else log_ns,
                             cdr.encode_bool(value))
            return
        msg = self._types["std_msgs/msg/Bool"](data=bool(value))
        self._write(topic, "std_msgs/msg/Bool", msg, stamp_ns if log_ns is None else log_ns)

    def write_int32(self, topic: str, stamp_ns: int, value: int, *,
                    log_ns: int | None = None) -> None:
        """Write a std_msgs/Int32 (no header: the stamp is the bag time)."""
        if self.fast:
            self._write_fast(topic, cdr.INT32, stamp_ns if log_ns is None else log_ns,
                             cdr.encode_int32(value))
            return
        msg = self._types["std_msgs/msg/Int32"](data=int(value))
        self._write(topic, "std_msgs/msg/Int32", msg, stamp_ns if log_ns is None else log_ns)

    def flush(self) -> None:
        """Push buffered messages to the (temporary) file so a crash loses as little as possible."""
        if not self._closed:
            self._storage.flush()

    def close(self) -> None:
        """Finish the bag and move it to ``path`` (replacing an older one only now)."""
        if self._closed:
            return
        try:
            _check_metadata(self.metadata)
        except ValueError:
            self.abort()
            raise
        self._closed = True
        try:
            self._storage.close(self.metadata)
            publish(self._produced if self.bare else self._inner, self.path)
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
        log.info("wrote %d messages to %s", self.count, self.path)

    def abort(self) -> None:
        """Drop everything written so far; ``path`` is left as it was."""
        if self._closed:
            return
        self._closed = True
        try:
            self._storage.abort()
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)


def _array(value: Sequence[float] | np.ndarray, n: int, topic: str) -> np.ndarray:
    out = np.ascontiguousarray(value, dtype=np.float64).reshape(-1)
    if out.shape[0] != n:
        raise ValueError(f"{topic}: expected {n} values, got {out.shape[0]}")
    return out


def _vector(value: Sequence[float] | np.ndarray, n: int, topic: str) -> list[float]:
    out = np.asarray(value, dtype=np.float64).reshape(-1)
    if out.shape[0] != n:
        raise ValueError(f"{topic}: expected {n} values, got {out.shape[0]}")
    return [float(x) for x in out]


def extra_topic(name: str) -> str:
    """Topic of a Recording extra (RTDE name, e.g. ``target_current`` -> ``/rtde/target_current``)."""
    return T.extra_topic(name)


def write_recording(path: str | Path, rec: Recording, storage: str = "mcap", *,
                    compress: bool = False, fast: bool = True,
                    metadata: Mapping[str, str] | None = None) -> Path:
    """Write a :class:`Recording` as a bag of CONTRACT section 2 (+ extras as /rtde/<name>).

    Args:
        path: ``*.mcap`` for a bare MCAP file, otherwise a rosbag2 directory.
        rec: the recording; /joint_states carries q, qd and the current as effort, /motor_currents
            the current again, optional streams their own topics, extras JointState effort.
        storage: ``mcap`` or ``sqlite3`` (directories only).
        compress: zstd-compress MCAP chunks.
        fast: the fast serialisation path (False: rosbags' serialiser; same bytes).
        metadata: bag metadata (default: ``rec.bag_metadata``; given keys replace those).
    Returns:
        The path written.
    """
    rec.validate()
    names = list(rec.joint_names)
    extra_names = {k: _extra_names(k, v, names) for k, v in rec.extras.items()}
    n = len(rec)
    streams = [joint_state_stream(T.JOINT_STATES, names, rec.q, rec.qd, rec.current),
               joint_state_stream(T.MOTOR_CURRENTS, names, effort=rec.current)]
    if rec.wrench is not None:
        streams.append(wrench_stream(T.WRENCH, rec.wrench))
    if rec.tcp_pose is not None:
        streams.append(pose_stream(T.TCP_POSE, rec.tcp_pose))
    if rec.tcp_twist is not None:
        streams.append(twist_stream(T.TCP_TWIST, rec.tcp_twist))
    for key, value in rec.extras.items():
        streams.append(joint_state_stream(extra_topic(key), extra_names[key],
                                          effort=value.reshape(n, -1)))
    meta = {**rec.bag_metadata, **(metadata or {})}
    with BagWriter(path, storage, compress=compress, fast=fast, metadata=meta) as bag:
        bag.write_streams(rec.stamps, streams)
    return Path(path)


def _extra_names(key: str, value: np.ndarray, joint_names: list[str]) -> list[str]:
    width = int(np.prod(value.shape[1:])) if value.ndim > 1 else 1
    return joint_names if width == len(joint_names) else [f"{key}_{j}" for j in range(width)]
