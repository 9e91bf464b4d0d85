"""Fast CDR encoding and bulk bag writing: message bytes equal rosbags', bags hold the same messages.

MCAP bags of the fast path are written by delan_ros.data.rawwrite (mcap records) and read back with
the mcap library (CRCs checked) and rosbags; sqlite3 bags stay byte-identical to rosbags' own.
"""

from __future__ import annotations

import filecmp
from pathlib import Path

import yaml
from mcap.reader import make_reader

import numpy as np
import pytest

from delan_ros import topics as T
from delan_ros.data import cdr, msgdefs
from delan_ros.data.bags import (BagWriter, bool_stream, int32_stream, iter_messages,
                                 joint_state_stream, pose_stream, read_bag, twist_stream,
                                 typestore, wrench_stream, write_recording)
from delan_ros.data.bagstorage import McapStorage, RosbagsStorage
from delan_ros.data.rawwrite import SqliteSink, WriterSink
from delan_ros.robot.params import JOINT_NAMES

FORMS = [("run.mcap", "mcap"), ("run_dir", "mcap"), ("run_db", "sqlite3")]


def _text(rng: np.random.Generator, longest: int) -> str:
    alphabet = "abcxyz_/0123456789äé"  # multi-byte UTF-8 too
    return "".join(rng.choice(list(alphabet), size=int(rng.integers(0, longest + 1))))


def _header(stamp: int, frame_id: str):
    types = typestore().types
    return types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9),
        frame_id=frame_id)


def _stamp(rng: np.random.Generator) -> int:
    return int(rng.choice([0, 1, 10**9 - 1, 10**9, (2**31 - 1) * 10**9 + 10**9 - 1,
                           int(rng.integers(0, 2**31 * 10**9))]))


def test_joint_state_bytes_equal_rosbags() -> None:
    store, rng = typestore(), np.random.default_rng(0)
    types = store.types
    for _ in range(600):
        names = [_text(rng, 13) for _ in range(int(rng.integers(0, 9)))]
        frame, stamp = _text(rng, 11), _stamp(rng)
        present = [bool(x) for x in rng.integers(0, 2, 3)]
        arrays = [rng.normal(size=len(names)) * 10.0 ** rng.integers(-5, 5) if p else np.zeros(0)
                  for p in present]
        msg = types["sensor_msgs/msg/JointState"](header=_header(stamp, frame), name=names,
                                                   position=arrays[0], velocity=arrays[1],
                                                   effort=arrays[2])
        ref = bytes(store.serialize_cdr(msg, cdr.JOINT_STATE))
        enc = cdr.JointStateEncoder(names, frame)
        given = [a if p else None for a, p in zip(arrays, present)]
        assert enc.encode(stamp, *given) == ref, (names, frame, present)
        many = enc.encode_many(np.array([stamp, stamp]),
                               *[None if a is None else np.stack([a, a]) for a in given])
        assert many == [ref, ref]


@pytest.mark.parametrize("msgtype", sorted(cdr.FIXED_WIDTH))
def test_stamped_vectors_equal_rosbags(msgtype: str) -> None:
    store, rng = typestore(), np.random.default_rng(1)
    types = store.types
    v3, point, quat = (types[f"geometry_msgs/msg/{n}"] for n in ("Vector3", "Point", "Quaternion"))
    for _ in range(300):
        frame, stamp = _text(rng, 17), _stamp(rng)
        v = rng.normal(size=cdr.FIXED_WIDTH[msgtype]) * 100
        header = _header(stamp, frame)
        if msgtype == cdr.WRENCH:
            msg = types[msgtype](header=header, wrench=types["geometry_msgs/msg/Wrench"](
                force=v3(x=v[0], y=v[1], z=v[2]), torque=v3(x=v[3], y=v[4], z=v[5])))
        elif msgtype == cdr.TWIST:
            msg = types[msgtype](header=header, twist=types["geometry_msgs/msg/Twist"](
                linear=v3(x=v[0], y=v[1], z=v[2]), angular=v3(x=v[3], y=v[4], z=v[5])))
        else:
            msg = types[msgtype](header=header, pose=types["geometry_msgs/msg/Pose"](
                position=point(x=v[0], y=v[1], z=v[2]),
                orientation=quat(x=v[3], y=v[4], z=v[5], w=v[6])))
        ref = bytes(store.serialize_cdr(msg, msgtype))
        enc = cdr.FixedEncoder(msgtype, frame)
        assert enc.encode(stamp, v) == ref, frame
        assert enc.encode_many(np.array([stamp]), v[None]) == [ref]


def test_bool_and_int32_equal_rosbags() -> None:
    store = typestore()
    types = store.types
    for value in (False, True):
        ref = bytes(store.serialize_cdr(types[cdr.BOOL](data=value), cdr.BOOL))
        assert cdr.encode_bool(value) == ref
    for value in (0, 1, -1, 7, 2**31 - 1, -2**31, 123456):
        assert cdr.encode_int32(value) == bytes(store.serialize_cdr(types[cdr.INT32](data=value),
                                                                    cdr.INT32))
    with pytest.raises(ValueError, match="Int32"):
        cdr.encode_int32(2**31)


def test_message_definitions_match_the_typestore() -> None:
    assert msgdefs.generate() == msgdefs.MSGDEFS


def test_bad_stamps_and_shapes_are_refused() -> None:
    enc = cdr.JointStateEncoder(JOINT_NAMES)
    with pytest.raises(ValueError, match="negative stamp"):
        enc.encode(-1, np.zeros(6), None, None)
    with pytest.raises(ValueError, match="builtin_interfaces/Time"):
        enc.encode_many(np.array([2**31 * 10**9]), np.zeros((1, 6)))
    with pytest.raises(ValueError, match="6 float64"):
        enc.encode(1, np.zeros(5), None, None)
    with pytest.raises(ValueError, match=r"\(2, 6\)"):
        enc.encode_many(np.array([1, 2]), np.zeros((3, 6)))
    with pytest.raises(ValueError, match="string"):
        cdr.JointStateEncoder(["a", 3])  # type: ignore[list-item]


def _messages(path: Path) -> list[tuple[str, int, bytes]]:
    store = typestore()
    return [(topic, stamp, bytes(store.serialize_cdr(msg, type(msg).__msgtype__)))
            for topic, stamp, msg in iter_messages(path)]


def _write_everything(path: Path, storage: str, fast: bool, n: int, seed: int) -> None:
    """Every writer method and every stream kind, odd frame ids and names, several chunks."""
    rng = np.random.default_rng(seed)
    stamps = 1_700_000_000_000_000_000 + np.cumsum(rng.integers(1, 5_000_000, size=n))
    names = [_text(rng, 9) + str(k) for k in range(int(rng.integers(1, 8)))]
    width = len(names)
    with BagWriter(path, storage, fast=fast) as bag:
        bag.write_streams(stamps, [
            joint_state_stream(T.JOINT_STATES, names, rng.normal(size=(n, width)),
                               rng.normal(size=(n, width)), frame_id="base_link"),
            joint_state_stream(T.MOTOR_CURRENTS, names, effort=rng.normal(size=(n, width))),
            wrench_stream(T.WRENCH, rng.normal(size=(n, 6)), frame_id=_text(rng, 7)),
            pose_stream(T.TCP_POSE, rng.normal(size=(n, 7))),
            twist_stream(T.TCP_TWIST, rng.normal(size=(n, 6)), frame_id="x"),
            bool_stream(T.COLLISION, rng.integers(0, 2, n)),
            int32_stream(T.RTDE_ROBOT_MODE, rng.integers(-2**31, 2**31, n)),
        ], log_ns=stamps + 7)
        t = int(stamps[-1])
        for k in range(50):  # per-message methods, names and frames changing between messages
            t += 1_000_000
            sub = names[: 1 + k % width]
            bag.write_joint_state("/misc/js", t, sub, None if k % 2 else rng.normal(size=len(sub)),
                                  rng.normal(size=len(sub)) if k % 3 else None,
                                  rng.normal(size=len(sub)), frame_id="f" * (k % 5))
            bag.write_joint_state("/misc/empty", t, [])
            bag.write_wrench("/misc/w", t, rng.normal(size=6), frame_id="ab"[: k % 3])
            bag.write_pose("/misc/p", t, rng.normal(size=7), log_ns=t - 5)
            bag.write_twist("/misc/t", t, rng.normal(size=6))
            bag.write_bool("/misc/b", t, bool(k % 2))
            bag.write_int32("/misc/i", t, k - 25)
            if k == 20:
                bag.flush()


def _mcap_file(path: Path) -> Path:
    return path if path.is_file() else path / f"{path.name}.mcap"


def _file_order(path: Path) -> tuple[list[tuple[str, int, int, bytes]], object]:
    """(topic, log time, publish time, bytes) in file order, and the summary (mcap library)."""
    with open(_mcap_file(path), "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        out = [(c.topic, m.log_time, m.publish_time, m.data)
               for _s, c, m in reader.iter_messages(log_time_order=False)]
        return out, reader.get_summary()


def _info(path: Path) -> dict:
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    info.pop("ros_distro")
    return info


@pytest.mark.parametrize("name,storage", FORMS)
def test_fast_bag_equals_rosbags_bag(tmp_path: Path, name: str, storage: str) -> None:
    n = 3000 if storage == "mcap" else 400  # mcap: 3000 samples x 7 topics fill 4 chunks of 1 MiB
    fast, slow = tmp_path / "fast" / name, tmp_path / "slow" / name
    _write_everything(fast, storage, True, n, seed=2)
    _write_everything(slow, storage, False, n, seed=2)
    if storage == "sqlite3":  # the same rosbags storage: byte for byte, metadata.yaml included
        for f in sorted(fast.iterdir()):
            assert filecmp.cmp(f, slow / f.name, shallow=False), f.name
    else:  # another MCAP writer: the same message records in the same order, the same summary
        (ours, summary), (theirs, ref) = _file_order(fast), _file_order(slow)
        assert ours == theirs and len(ours) == 7 * n + 7 * 50
        assert summary.statistics.message_count == ref.statistics.message_count
        assert (summary.statistics.message_start_time, summary.statistics.message_end_time) == (
            ref.statistics.message_start_time, ref.statistics.message_end_time)
        assert [(c.topic, c.message_encoding) for c in summary.channels.values()] == [
            (c.topic, c.message_encoding) for c in ref.channels.values()]
        assert {s.name: s.data for s in summary.schemas.values()} == {
            s.name: s.data for s in ref.schemas.values()}
        assert len(summary.chunk_indexes) >= 4  # bulk blocks split across chunks, and a flush
        if fast.is_dir():
            assert _info(fast) == _info(slow)
    back = _messages(fast)
    assert back == _messages(slow) and len(back) == 7 * n + 7 * 50


@pytest.mark.parametrize("name,storage", FORMS)
def test_recordings_written_both_ways_read_back_identically(tmp_path: Path, make_recording,
                                                            name: str, storage: str) -> None:
    rec = make_recording(500, seed=4)
    fast = write_recording(tmp_path / "f" / name, rec, storage)
    slow = write_recording(tmp_path / "s" / name, rec, storage, fast=False)
    a, b = read_bag(fast), read_bag(slow)
    for key in ("stamps", "q", "qd", "current", "wrench", "tcp_pose", "tcp_twist"):
        assert np.array_equal(getattr(a, key), getattr(rec, key)), key
        assert np.array_equal(getattr(b, key), getattr(rec, key)), key
    assert all(np.array_equal(a.extras[k], rec.extras[k]) for k in rec.extras)
    assert _messages(fast) == _messages(slow)


def test_fast_storages_are_used(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "a.mcap") as bag:
        assert isinstance(bag._storage, McapStorage)
    with BagWriter(tmp_path / "b", "sqlite3") as bag:
        assert isinstance(bag._storage, RosbagsStorage)
        assert isinstance(bag._storage.sink, SqliteSink)
    with BagWriter(tmp_path / "c.mcap", fast=False) as bag:
        assert type(bag._storage.sink) is WriterSink


def test_compressed_fast_bag_equals_rosbags_bag(tmp_path: Path, make_recording) -> None:
    rec = make_recording(3000, seed=5)
    a = write_recording(tmp_path / "f" / "z.mcap", rec, compress=True)
    b = write_recording(tmp_path / "s" / "z.mcap", rec, compress=True, fast=False)
    (ours, summary), (theirs, _ref) = _file_order(a), _file_order(b)
    assert ours == theirs and len(ours) == 7 * 3000
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert a.stat().st_size < 0.9 * sum(c.uncompressed_size for c in summary.chunk_indexes)


def test_streams_refuse_bad_input_and_keep_the_old_bag(tmp_path: Path) -> None:
    path = tmp_path / "keep.mcap"
    path.write_bytes(b"old")
    stamps = np.arange(1, 11, dtype=np.int64)
    with pytest.raises(ValueError, match="9 values for 10 stamps"):
        with BagWriter(path) as bag:
            bag.write_streams(stamps, [joint_state_stream("/a", ["j"], np.zeros((9, 1)))])
    with pytest.raises(ValueError, match="expected \\(N, 2\\)"):
        joint_state_stream("/a", ["j", "k"], np.zeros((10, 3)))
    with pytest.raises(ValueError, match="negative stamp"):
        with BagWriter(path) as bag:
            bag.write_streams(stamps - 5, [wrench_stream("/w", np.zeros((10, 6)))])
    with pytest.raises(ValueError, match="integers"):
        with BagWriter(path) as bag:
            bag.write_streams(stamps * 1.0, [bool_stream("/b", np.zeros(10))])
    with pytest.raises(ValueError, match="carries"):
        with BagWriter(path) as bag:
            bag.write_streams(stamps, [bool_stream(T.JOINT_STATES, np.zeros(10))])
    assert path.read_bytes() == b"old"


def test_read_bag_can_skip_extras_and_kinematics(tmp_path: Path, make_recording) -> None:
    rec = make_recording(100, seed=6)
    path = write_recording(tmp_path / "x.mcap", rec)
    back = read_bag(path, extras=False, kinematics=False)
    assert back.extras == {} and np.array_equal(back.current, rec.current)
    assert back.tcp_pose is None and back.tcp_twist is None and back.wrench is not None
    assert set(read_bag(path).extras) == set(rec.extras)
