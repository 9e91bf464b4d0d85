"""Reading bags of CONTRACT section 2 (rosbag2 MCAP / sqlite3 directories, bare .mcap files).

:func:`read_bag` streams the messages once through rosbags' reader, decodes the fixed layouts of
JointState / WrenchStamped / PoseStamped / TwistStamped with :mod:`delan_ros.data.cdr` into
preallocated :class:`~.alignment.Columns` (message counts from the bag index) and aligns the topics
by ``header.stamp`` (:func:`~.alignment.assemble`). :func:`read_bag_metadata` returns the bag
metadata written by :class:`~.bagwriter.BagWriter` (the ``delan_ros`` MCAP metadata record, or
``custom_data`` of a rosbag2 directory's metadata.yaml). :func:`iter_messages` yields rosbags
message objects of any type.
"""

from __future__ import annotations

import logging
import struct
from pathlib import Path
from typing import Any, Callable, Generator, Iterator, Mapping, Sequence

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from delan_ros import topics as T
from delan_ros.data import cdr
from delan_ros.data.alignment import Columns, assemble, match_joint_names
from delan_ros.data.bagstorage import METADATA_RECORD
from delan_ros.data.recording import Recording, RecordingError
from delan_ros.data.typestore import typestore
from delan_ros.joint_names import joint_prefix
from delan_ros.robot.params import JOINT_NAMES, KNOWN_ROBOTS, RobotParams, as_robot_params

log = logging.getLogger(__name__)


def _open_reader(path: Path) -> Any:
    from rosbags.rosbag2 import Reader

    if not path.exists():
        raise FileNotFoundError(f"no such bag: {path}")
    if path.is_file() and path.suffix != ".mcap":
        raise RecordingError(f"{path}: not a bag (expected a .mcap file or a rosbag2 directory)")
    try:
        reader = Reader(path)
        reader.open()
    except FileNotFoundError as error:
        raise RecordingError(f"{path}: not a rosbag2 directory ({error})") from None
    except Exception as error:  # noqa: BLE001 - rosbags raises several unrelated types
        raise RecordingError(f"{path}: truncated or corrupt bag ({error})") from None
    return reader


def _messages(reader: Any, path: Path, connections: list[Any]) -> Iterator[tuple[Any, int, bytes]]:
    if not connections:  # rosbags reads every connection when given none
        return
    try:
        yield from reader.messages(connections=connections)
    except RecordingError:
        raise
    except Exception as error:  # noqa: BLE001
        raise RecordingError(f"{path}: truncated or corrupt bag ({type(error).__name__}: "
                             f"{error})") from None


_JOINT_NAMES: dict[str, tuple[str, ...]] = {}  # robot name -> joint names (YAML parsed once)


def _robot_joint_names(robot: RobotParams | str | Path | None) -> tuple[str, ...]:
    if robot is None:
        return JOINT_NAMES
    if isinstance(robot, RobotParams):  # resolved at the edge: nothing to load
        return robot.joint_names
    if isinstance(robot, str) and robot in KNOWN_ROBOTS:
        if robot not in _JOINT_NAMES:
            _JOINT_NAMES[robot] = as_robot_params(robot).joint_names
        return _JOINT_NAMES[robot]
    return as_robot_params(robot).joint_names


def preload(robot: RobotParams | str | Path | None = None) -> None:
    """Import the bag libraries and parse the robot's joint names now (start-up, not I/O time)."""
    import rosbags.rosbag2  # noqa: F401 - the import is the point (ruamel.yaml etc., ~0.1 s)

    _robot_joint_names(robot)


def read_bag(path: str | Path, robot: RobotParams | str | Path | None = None, *,
             require_current: bool = True, topics: Mapping[str, str] | None = None, extras: bool = True,
             kinematics: bool = True) -> Recording:
    """Read a bag of CONTRACT section 2 into a time-aligned :class:`Recording` (streaming).

    Args:
        path: bare .mcap file or rosbag2 directory (mcap or sqlite3 storage).
        robot: robot params (or name / params YAML) whose joint names the messages must carry
            (default UR).
        require_current: fail when neither /motor_currents nor /joint_states effort is present
            (False: currents are zeros and ``meta['current_source'] == 'none'``).
        topics: remapping ``{default topic: topic in the bag}`` (e.g. a namespaced driver).
        extras: also read the ``/rtde/<name>`` topics into ``Recording.extras`` (False: skip
            them, not even decoded).
        kinematics: also read /tcp_pose and /tcp_twist (False: skip them; ``tcp_pose`` and
            ``tcp_twist`` are None).
    Returns:
        The recording on the /joint_states stamps; other topics matched by header.stamp (exactly, or
        linearly interpolated inside their time span when stamps differ; see ``meta['alignment']``).
        ``meta['frame_ids']``: ``{CONTRACT topic: header.frame_ids seen}`` of the wrench and poses
        (the wrench is as recorded: :func:`delan_ros.data.bag_wrench.wrench_in_tool0` reads its
        frame); ``meta['tf_prefix']``: the joint-name prefix found on /joint_states.
    Raises:
        RecordingError: missing topics, wrong joint names, bad stamps, NaN/inf, truncated file.
    """
    path = Path(path)
    expected = _robot_joint_names(robot)
    reader = _open_reader(path)
    try:
        name_of, wanted, columns, decoders = _plan(reader, path, expected, topics, extras, kinematics)
        frame_ids: dict[str, list[str]] = {}
        for topic, conn, stamp, values in _decoded(reader, path, wanted, decoders, frame_ids):
            col = columns.get(topic)
            if col is None:  # an extra: width known from its first message
                width = len(decoders[topic].names or ())
                col = columns[topic] = Columns(getattr(conn, "msgcount", 0) or 1024,
                                                (width, width, width))
            col.append(stamp, values)
    finally:
        reader.close()
    return _recording(path, wanted, columns, decoders, expected, require_current, name_of,
                      read_bag_metadata(path), frame_ids)


#: how many pieces of /joint_states :func:`read_bag_chunks` holds while another topic has not yet
#: reached them (a bag whose topics are written far apart in bag time); then a piece goes anyway
LAG_CHUNKS = 16


def read_bag_chunks(path: str | Path, robot: RobotParams | str | Path | None = None, *, chunk: int = 32768,
                    require_current: bool = True, topics: Mapping[str, str] | None = None
                    ) -> Iterator[Recording]:
    """:func:`read_bag` in consecutive pieces of about ``chunk`` /joint_states samples, read as the
    bag streams by: the memory is bounded by ``chunk``, not by the bag's length (``delan replay``).

    The same decoding and alignment as :func:`read_bag` (without the ``/rtde/*`` extras and the
    TCP pose / twist): every piece holds, of the other topics, the messages that enclose its
    samples, so the pieces put together are the recording :func:`read_bag` returns (with one
    exception: a topic that lags more than :data:`LAG_CHUNKS` pieces behind /joint_states in bag
    time).
    """
    path = Path(path)
    expected = _robot_joint_names(robot)
    chunk = max(int(chunk), 2)
    metadata = read_bag_metadata(path)
    reader = _open_reader(path)
    try:
        name_of, wanted, columns, decoders = _plan(reader, path, expected, topics, False, False)
        js_topic = name_of[T.JOINT_STATES]
        js = columns[js_topic] = Columns(min(chunk, columns[js_topic].capacity) + 1,
                                         columns[js_topic].widths)
        for topic, col in columns.items():
            if topic != js_topic:
                columns[topic] = Columns(1024, col.widths)
        # topics that have messages: the samples wait for their enclosing messages
        others = [t for t, (_, conn) in wanted.items()
                  if t != js_topic and (getattr(conn, "msgcount", 1) or 0) > 0]
        frame_ids: dict[str, list[str]] = {}
        last_stamp: int | None = None
        for topic, _conn, stamp, values in _decoded(reader, path, wanted, decoders, frame_ids):
            columns[topic].append(stamp, values)
            if js.n < chunk:
                continue
            if last_stamp is None:  # samples before another stream begins are trimmed (read_bag)
                begin = max((int(columns[t].stamps[0]) for t in others if columns[t].n),
                            default=None)
                if begin is not None:
                    js.split(int(np.searchsorted(js.stamps[:js.n], begin, side="left")))
                    if js.n < chunk:
                        continue
            limit = min((int(columns[t].stamps[columns[t].n - 1]) if columns[t].n else -1
                         for t in others), default=int(js.stamps[js.n - 1]))
            k = int(np.searchsorted(js.stamps[:js.n], limit, side="right"))
            if k < chunk and js.n < LAG_CHUNKS * chunk:  # another topic lags behind: wait
                continue
            k = max(k, chunk)
            piece = _piece(columns, js_topic, others, k)
            last_stamp = _check_continues(path, js_topic, piece[js_topic], last_stamp)
            yield _recording(path, wanted, piece, decoders, expected, require_current, name_of,
                             metadata, frame_ids)
        k = js.n
        if last_stamp is not None:  # samples after the other streams end are trimmed (read_bag)
            end: int | None = min((int(columns[t].stamps[columns[t].n - 1]) for t in others
                                   if columns[t].n), default=None)
            if end is not None:
                k = int(np.searchsorted(js.stamps[:js.n], end, side="right"))
        if k or last_stamp is None:
            piece = _piece(columns, js_topic, others, k)
            _check_continues(path, js_topic, piece[js_topic], last_stamp)
            yield _recording(path, wanted, piece, decoders, expected, require_current, name_of,
                             metadata, frame_ids)
    finally:
        reader.close()


def _piece(columns: dict[str, Columns], js_topic: str, others: list[str], k: int
           ) -> dict[str, Columns]:
    """Split off the first ``k`` /joint_states messages and, of the other topics, copies of the
    messages that enclose them; the messages no later sample needs are dropped."""
    piece = {js_topic: columns[js_topic].split(k)}
    end = int(piece[js_topic].stamps[k - 1]) if k else None
    for topic, col in columns.items():
        if topic == js_topic:
            continue
        n = col.n
        if end is None or topic not in others:
            piece[topic] = col.split(n)
            continue
        keep_from = max(int(np.searchsorted(col.stamps[:n], end, side="right")) - 1, 0)
        head = col.split(n)  # all of it for this piece ...
        piece[topic] = head
        for i in range(keep_from, n):  # ... and, for the next, from the last one at or before end
            col.append(int(head.stamps[i]), [None if head.missing[i, f] or c is None else c[i]
                                             for f, c in enumerate(head.cols)])
    return piece


def _check_continues(path: Path, topic: str, col: Columns, last: int | None) -> int | None:
    """The first stamp of a piece must follow the last of the previous one (as check_stamps)."""
    if col.n and last is not None and int(col.stamps[0]) <= last:
        kind = "duplicate" if int(col.stamps[0]) == last else "non-monotonic"
        raise RecordingError(f"{path}: {kind} header stamps on {topic} ({last} -> "
                             f"{int(col.stamps[0])} ns)")
    return int(col.stamps[col.n - 1]) if col.n else last


def _plan(reader: Any, path: Path, expected: tuple[str, ...], topics: Mapping[str, str] | None,
          extras: bool, kinematics: bool) -> tuple[dict[str, str], dict[str, tuple[str, Any]],
                                                   dict[str, Columns],
                                                   dict[str, cdr.JointStateDecoder]]:
    """Which connections to read, as which role, into which columns, with which decoders."""
    remap = dict(topics or {})
    name_of = {t: remap.get(t, t) for t in T.INPUT_TOPICS}
    role_of = {v: k for k, v in name_of.items()}
    dof = len(expected)
    by_topic = {c.topic: c for c in reader.connections}
    if name_of[T.JOINT_STATES] not in by_topic:
        raise RecordingError(f"{path}: required topic {name_of[T.JOINT_STATES]} is missing "
                             f"(topics: {sorted(by_topic) or 'none'})")
    wanted: dict[str, tuple[str, Any]] = {}
    for topic, conn in by_topic.items():
        role = role_of.get(topic)
        extra = T.extra_name(topic)
        if role is not None and not kinematics and role in (T.TCP_POSE, T.TCP_TWIST):
            continue
        if role is not None:
            want_type = T.MSG_TYPES[role]
            if conn.msgtype != want_type:
                raise RecordingError(f"{path}: topic {topic} has type {conn.msgtype}, "
                                     f"expected {want_type}")
            wanted[topic] = (role, conn)
        elif extras and extra is not None and conn.msgtype == "sensor_msgs/msg/JointState":
            wanted[topic] = ("extra:" + extra, conn)
    columns: dict[str, Columns] = {}
    decoders: dict[str, cdr.JointStateDecoder] = {}
    for topic, (role, conn) in wanted.items():
        count = getattr(conn, "msgcount", 0) or 1024
        if conn.msgtype == "sensor_msgs/msg/JointState":
            extra_role = role.startswith("extra:")
            decoders[topic] = cdr.JointStateDecoder(
                topic, None if extra_role else _matcher(topic, expected))
            if not extra_role:  # an extra's width is known from its first message
                columns[topic] = Columns(count, (dof, dof, dof))
        else:
            columns[topic] = Columns(count, (cdr.FIXED_WIDTH[conn.msgtype],))
    return name_of, wanted, columns, decoders


def _recording(path: Path, wanted: dict[str, tuple[str, Any]], columns: dict[str, Columns],
               decoders: dict[str, cdr.JointStateDecoder], expected: tuple[str, ...],
               require_current: bool, name_of: dict[str, str], metadata: dict[str, str],
               frame_ids: dict[str, list[str]]) -> Recording:
    rec = assemble(path, wanted, columns, decoders, expected, require_current, name_of)
    rec.bag_metadata = metadata
    rec.meta["frame_ids"] = {wanted[t][0]: list(ids) for t, ids in frame_ids.items()}
    names = decoders[name_of[T.JOINT_STATES]].names
    rec.meta["tf_prefix"] = (joint_prefix(names, expected) or "") if names else ""
    return rec


def _matcher(topic: str, expected: tuple[str, ...]) -> Callable[[tuple[str, ...]], np.ndarray]:
    def match(names: tuple[str, ...]) -> np.ndarray:
        return match_joint_names(names, expected, topic)
    return match


def _decoded(reader: Any, path: Path, wanted: dict[str, tuple[str, Any]],
             decoders: dict[str, cdr.JointStateDecoder], frame_ids: dict[str, list[str]]
             ) -> Iterator[tuple[str, Any, int, tuple]]:
    """Decode the messages in bag order: (topic, connection, header stamp, values); JointState
    values are (position, velocity, effort), fixed layouts (values,). ``frame_ids`` collects the
    header.frame_ids seen on each topic of a fixed layout (wrench, poses, twists), in order."""
    store = None
    heads: dict[str, bytes] = {}  # topic -> frame_id length and bytes of its first message
    conns = [c for _, c in wanted.values()]
    for conn, _log_ns, raw in _messages(reader, path, conns):
        topic = conn.topic
        if not isinstance(raw, bytes):
            raw = bytes(raw)
        if not cdr.is_plain_le(raw):  # another encoding: let rosbags decode it
            store = store or typestore()
            try:
                raw = bytes(store.serialize_cdr(store.deserialize_cdr(raw, conn.msgtype),
                                                conn.msgtype))
            except Exception as error:  # noqa: BLE001 - rosbags raises several types
                raise RecordingError(f"{path}: cannot decode {conn.msgtype} on {topic} "
                                     f"({error})") from None
        try:
            decoder = decoders.get(topic)
            if decoder is not None:
                stamp, position, velocity, effort = decoder.decode(raw)
                item: tuple = (topic, conn, stamp, (position, velocity, effort))
            else:
                stamp, values = cdr.decode_fixed(raw, cdr.FIXED_WIDTH[conn.msgtype])
                item = (topic, conn, stamp, (values,))
                head = heads.get(topic)
                if head is None or not raw.startswith(head, 12):  # a frame_id not seen first
                    frame = cdr.header_frame_id(raw)
                    ids = frame_ids.setdefault(topic, [])
                    if frame not in ids:
                        ids.append(frame)
                    if head is None:
                        heads[topic] = raw[12:16 + len(frame.encode("utf8")) + 1]
        except (struct.error, ValueError, UnicodeDecodeError) as error:
            if isinstance(error, RecordingError):
                raise RecordingError(f"{path}: {error}") from None
            raise RecordingError(f"{path}: corrupt {conn.msgtype} message on {topic} "
                                 f"({error})") from None
        yield item


def iter_messages(path: str | Path, topics: Sequence[str] | None = None
                  ) -> Generator[tuple[str, int, Any], None, None]:
    """Yield (topic, stamp [ns], message) in bag order; stamp = header.stamp, else the bag time.

    Args:
        path: bare .mcap or rosbag2 directory.
        topics: topics to read (None: all).
    """
    path = Path(path)
    reader = _open_reader(path)
    store = typestore()
    try:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if topics is not None:
            missing = sorted(set(topics) - {c.topic for c in conns})
            if missing:
                log.info("%s: topics not in the bag: %s", path, missing)
        for conn, log_ns, raw in _messages(reader, path, conns):
            try:
                msg = store.deserialize_cdr(raw, conn.msgtype)
            except Exception as error:  # noqa: BLE001
                raise RecordingError(f"{path}: cannot decode {conn.msgtype} on {conn.topic} "
                                     f"({error})") from None
            header = getattr(msg, "header", None)
            stamp = (header.stamp.sec * 1_000_000_000 + header.stamp.nanosec if header is not None
                     else int(log_ns))
            yield conn.topic, stamp, msg
    finally:
        reader.close()


def bag_topics(path: str | Path) -> dict[str, tuple[str, int]]:
    """{topic: (message type, message count)} of a bag."""
    reader = _open_reader(Path(path))
    try:
        return {c.topic: (c.msgtype, int(c.msgcount)) for c in reader.connections}
    finally:
        reader.close()


def read_bag_metadata(path: str | Path) -> dict[str, str]:
    """The bag metadata of a bag ({} when it has none).

    A rosbag2 directory: ``custom_data`` of metadata.yaml. A bare .mcap: the ``delan_ros``
    metadata record, else ``custom_data`` inside the ``rosbag2`` record (rosbags' writer).
    """
    path = Path(path)
    if path.is_dir():
        meta = path / "metadata.yaml"
        try:
            info = yaml.safe_load(meta.read_text("utf8"))["rosbag2_bagfile_information"]
        except (OSError, yaml.YAMLError, KeyError, TypeError) as error:
            raise RecordingError(f"{path}: unreadable metadata.yaml ({error})") from None
        return _strings(path, info.get("custom_data"))
    try:
        with open(path, "rb") as stream:
            records = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
    except (McapError, OSError, ValueError, EOFError) as error:
        raise RecordingError(f"{path}: truncated or corrupt bag ({error})") from None
    if METADATA_RECORD in records:
        return _strings(path, records[METADATA_RECORD])
    serialized = records.get("rosbag2", {}).get("serialized_metadata")
    if serialized:
        return _strings(path, (yaml.safe_load(serialized) or {}).get("custom_data"))
    return {}


def _strings(path: Path, value: Any) -> dict[str, str]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise RecordingError(f"{path}: bag metadata is not a mapping ({value!r})")
    return {str(k): str(v) for k, v in value.items()}
