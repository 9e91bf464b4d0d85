"""Hand-written little-endian CDR codec of the message types the project writes and reads in bags.

The bytes equal rosbags' ``Typestore.serialize_cdr`` exactly (test/data/test_cdr.py): a 4-byte
encapsulation header ``00 01 00 00`` (CDR little endian), then the fields with every primitive
aligned to its size relative to the start of the payload (after the header); a string is a uint32
length including the NUL, the bytes and the NUL; a sequence a uint32 count, then (only when it is
not empty) padding to its element size and the elements; builtin_interfaces/Time is int32 sec +
uint32 nanosec. A :class:`Layout` is one message shape with its constant bytes (frame_id, joint
names, counts, padding) laid out once; encoding one message then only fills the stamp and the
float64 blocks. ``encode_array`` fills N messages at once with numpy ((N, size) uint8, one message
per row); ``encode_many`` returns them as bytes.

Types: sensor_msgs/JointState (any joint names, each of position / velocity / effort empty or one
value per name), geometry_msgs/WrenchStamped, PoseStamped, TwistStamped, std_msgs/Bool, Int32.

Decoding (:func:`decode_header`, :func:`decode_fixed`, :class:`JointStateDecoder`) reads the same
layouts back from plain little-endian CDR bytes (:func:`is_plain_le` says which bytes it can read);
the reader (:mod:`delan_ros.data.bagreader`) hands other encodings to rosbags first.
"""

from __future__ import annotations

import struct
from typing import Callable, Sequence

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"
_TIME = struct.Struct("<iI")
_HEAD = struct.Struct("<iII")  # stamp.sec, stamp.nanosec, frame_id length
_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
_NS = 1_000_000_000
_MAX_NS = (2**31 - 1) * _NS + _NS - 1  # int32 seconds

JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH = "geometry_msgs/msg/WrenchStamped"
POSE = "geometry_msgs/msg/PoseStamped"
TWIST = "geometry_msgs/msg/TwistStamped"
BOOL = "std_msgs/msg/Bool"
INT32 = "std_msgs/msg/Int32"
FIXED_WIDTH = {WRENCH: 6, POSE: 7, TWIST: 6}  # float64 values after the header
BOOL_BYTES = (ENCAPSULATION + b"\x00", ENCAPSULATION + b"\x01")


def _pad(pos: int, size: int) -> bytes:
    return b"\x00" * (-pos % size)


def _string(text: str, pos: int) -> bytes:
    """A CDR string at payload offset ``pos`` (with its leading alignment)."""
    if not isinstance(text, str):
        raise ValueError(f"expected a string, got {type(text).__name__} {text!r}")
    raw = text.encode()
    return _pad(pos, 4) + _U32.pack(len(raw) + 1) + raw + b"\x00"


def split_stamp(stamp_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a stamp [ns] (0 <= stamp, sec fits int32)."""
    stamp_ns = int(stamp_ns)
    if stamp_ns < 0:
        raise ValueError(f"negative stamp {stamp_ns} ns")
    if stamp_ns > _MAX_NS:
        raise ValueError(f"stamp {stamp_ns} ns is outside builtin_interfaces/Time (int32 seconds)")
    return divmod(stamp_ns, _NS)


class Layout:
    """One message shape: constant bytes with holes for the stamp and float64 blocks.

    Args:
        pieces: alternating constant bytes and block widths: ``[c0, w1, c1, w2, c2, ...]``;
            ``c0`` includes the encapsulation header and, with ``stamped``, the stamp follows it.
        stamped: the message starts with a std_msgs/Header (stamp right after the 4-byte header).
    """

    def __init__(self, pieces: Sequence[bytes | int], stamped: bool = True) -> None:
        self.consts: list[bytes] = [bytes(p) for p in pieces[0::2]]  # type: ignore[arg-type]
        self.widths: list[int] = [int(w) for w in pieces[1::2]]  # type: ignore[call-overload]
        if len(self.consts) != len(self.widths) + 1:
            raise ValueError("a layout alternates constants and widths, first and last bytes")
        if not self.consts[0].startswith(ENCAPSULATION) or (stamped and len(self.consts[0]) < 12):
            raise ValueError("a layout starts with the CDR encapsulation header (and the stamp)")
        self.stamped = stamped
        self.offsets: list[int] = []  # byte offset of each float64 block in the message
        pos = len(self.consts[0])
        for w, c in zip(self.widths, self.consts[1:]):
            self.offsets.append(pos)
            pos += 8 * w + len(c)
        self.size = pos
        self._tail0 = self.consts[0][12:] if stamped else self.consts[0]
        self._rest = self.consts[1:]
        self.template = np.frombuffer(b"".join(
            [self.consts[0]] + [b"\x00" * 8 * w + c for w, c in zip(self.widths, self.consts[1:])]),
            np.uint8)

    def pack(self, stamp_ns: int, blocks: Sequence[np.ndarray]) -> bytes:
        """One message without checking the blocks (contiguous float64 of the layout's widths)."""
        if self.stamped:
            if not 0 <= stamp_ns <= _MAX_NS:
                split_stamp(stamp_ns)  # raises
            sec, nsec = divmod(stamp_ns, _NS)
            parts = [ENCAPSULATION, _TIME.pack(sec, nsec), self._tail0]
        else:
            parts = [self._tail0]
        for block, const in zip(blocks, self._rest):
            parts.append(block.tobytes())
            parts.append(const)
        return b"".join(parts)

    def encode(self, stamp_ns: int, blocks: Sequence[np.ndarray]) -> bytes:
        """One message; ``blocks`` are contiguous float64 arrays of the layout's widths."""
        for block, w in zip(blocks, self.widths):
            if block.shape != (w,) or block.dtype != np.float64:
                raise ValueError(f"expected {w} float64 values, got {block.dtype} {block.shape}")
        return self.pack(int(stamp_ns), blocks)

    def encode_many(self, stamps_ns: np.ndarray | None, blocks: Sequence[np.ndarray]
                    ) -> list[bytes]:
        """N messages at once: stamps (N,) int [ns] (None for an unstamped type), blocks (N, w)."""
        return rows_to_bytes(self.encode_array(stamps_ns, blocks))

    def encode_array(self, stamps_ns: np.ndarray | None, blocks: Sequence[np.ndarray]
                     ) -> np.ndarray:
        """N messages as an (N, size) uint8 array (arguments as :meth:`encode_many`)."""
        n = len(stamps_ns) if stamps_ns is not None else (blocks[0].shape[0] if blocks else 0)
        size = self.size
        buf = np.empty((n, size), np.uint8)
        buf[:] = self.template
        if self.stamped:
            stamps = np.asarray(stamps_ns)
            if stamps.shape != (n,) or stamps.dtype.kind not in "iu":
                raise ValueError(f"stamps must be N integers [ns], got {stamps.dtype} "
                                 f"{stamps.shape}")
            if n and (int(stamps.min()) < 0 or int(stamps.max()) > _MAX_NS):
                bad = int(stamps.min()) if int(stamps.min()) < 0 else int(stamps.max())
                split_stamp(bad)  # raises with the message of the one-message path
            stamps = stamps.astype(np.int64)
            sec, nsec = np.divmod(stamps, _NS)
            np.ndarray((n,), "<i4", buf, 4, (size,))[:] = sec
            np.ndarray((n,), "<u4", buf, 8, (size,))[:] = nsec
        for block, w, off in zip(blocks, self.widths, self.offsets):
            block = np.asarray(block)
            if block.shape != (n, w):
                raise ValueError(f"expected ({n}, {w}) values, got {block.shape}")
            np.ndarray((n, w), "<f8", buf, off, (size, 8))[:] = block
        return buf


def rows_to_bytes(rows: np.ndarray) -> list[bytes]:
    """The rows of an (N, size) uint8 array as N bytes objects."""
    size = rows.shape[1]
    blob = rows.tobytes()
    return [blob[i:i + size] for i in range(0, len(blob), size)] if size else [b""] * len(rows)


def header_bytes(frame_id: str) -> bytes:
    """Encapsulation + a zero stamp + frame_id: the start of every stamped message."""
    return ENCAPSULATION + b"\x00" * 8 + _string(frame_id, 8)


class JointStateEncoder:
    """sensor_msgs/JointState with fixed joint names and frame_id; one layout per set of fields.

    Args:
        names: joint names.
        frame_id: header.frame_id.
    """

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        self.names = tuple(names)
        self.frame_id = frame_id
        head = header_bytes(frame_id)
        pos = len(head) - 4  # payload offset
        block = [head, _pad(pos, 4), _U32.pack(len(self.names))]
        pos += len(block[1]) + 4
        for name in self.names:
            item = _string(name, pos)
            block.append(item)
            pos += len(item)
        self._head = b"".join(block)  # header (zero stamp) + names
        self._names_end = pos
        self._layouts: dict[tuple[bool, bool, bool], Layout] = {}

    def layout(self, present: tuple[bool, bool, bool]) -> Layout:
        """The layout with position / velocity / effort present (True) or empty (False)."""
        out = self._layouts.get(present)
        if out is None:
            n = len(self.names)
            pieces: list[bytes | int] = []
            const = bytearray(self._head)
            pos = self._names_end
            for has in present:
                pad = _pad(pos, 4)
                const += pad + _U32.pack(n if has else 0)
                pos += len(pad) + 4
                if has and n:
                    pad = _pad(pos, 8)
                    const += pad
                    pieces += [bytes(const), n]
                    const = bytearray()
                    pos += len(pad) + 8 * n
            pieces.append(bytes(const))
            out = self._layouts[present] = Layout(pieces)
        return out

    def encode(self, stamp_ns: int, position: np.ndarray | None, velocity: np.ndarray | None,
               effort: np.ndarray | None) -> bytes:
        """One message; each array None (empty) or len(names) float64 values."""
        arrays = [a for a in (position, velocity, effort) if a is not None and len(self.names)]
        lay = self.layout((position is not None, velocity is not None, effort is not None))
        return lay.encode(stamp_ns, arrays)

    def encode_many(self, stamps_ns: np.ndarray, position: np.ndarray | None = None,
                    velocity: np.ndarray | None = None, effort: np.ndarray | None = None
                    ) -> list[bytes]:
        """N messages: arrays (N, len(names)) or None."""
        return rows_to_bytes(self.encode_array(stamps_ns, position, velocity, effort))

    def encode_array(self, stamps_ns: np.ndarray, position: np.ndarray | None = None,
                     velocity: np.ndarray | None = None, effort: np.ndarray | None = None
                     ) -> np.ndarray:
        """N messages as an (N, size) uint8 array."""
        arrays = [a for a in (position, velocity, effort) if a is not None and len(self.names)]
        lay = self.layout((position is not None, velocity is not None, effort is not None))
        return lay.encode_array(stamps_ns, arrays)


class FixedEncoder:
    """WrenchStamped / PoseStamped / TwistStamped: a header and N float64 values (fixed frame_id).

    Args:
        msgtype: one of :data:`FIXED_WIDTH`.
        frame_id: header.frame_id.
    """

    def __init__(self, msgtype: str, frame_id: str) -> None:
        if msgtype not in FIXED_WIDTH:
            raise ValueError(f"no fixed layout for {msgtype}")
        self.msgtype = msgtype
        self.frame_id = frame_id
        self.width = FIXED_WIDTH[msgtype]
        head = header_bytes(frame_id)
        self.layout = Layout([head + _pad(len(head) - 4, 8), self.width, b""])

    def encode(self, stamp_ns: int, values: np.ndarray) -> bytes:
        """One message from ``width`` float64 values."""
        return self.layout.encode(stamp_ns, [values])

    def encode_many(self, stamps_ns: np.ndarray, values: np.ndarray) -> list[bytes]:
        """N messages from (N, width) values."""
        return self.layout.encode_many(stamps_ns, [values])

    def encode_array(self, stamps_ns: np.ndarray, values: np.ndarray) -> np.ndarray:
        """N messages as an (N, size) uint8 array."""
        return self.layout.encode_array(stamps_ns, [values])


def encode_bool(value: bool) -> bytes:
    """std_msgs/Bool."""
    return BOOL_BYTES[1 if value else 0]


def encode_bools_array(values: np.ndarray) -> np.ndarray:
    """N std_msgs/Bool as an (N, 5) uint8 array."""
    flags = np.asarray(values).reshape(-1).astype(bool)
    out = np.empty((flags.shape[0], 5), np.uint8)
    out[:, :4] = np.frombuffer(ENCAPSULATION, np.uint8)
    out[:, 4] = flags
    return out


def encode_int32_array(values: np.ndarray) -> np.ndarray:
    """N std_msgs/Int32 as an (N, 8) uint8 array (values must fit int32)."""
    ints = np.asarray(values).reshape(-1)
    if ints.size and (ints.min() < -2**31 or ints.max() >= 2**31):
        raise ValueError("values do not fit std_msgs/Int32")
    out = np.empty((ints.shape[0], 8), np.uint8)
    out[:, :4] = np.frombuffer(ENCAPSULATION, np.uint8)
    out[:, 4:] = ints.astype("<i4").view(np.uint8).reshape(-1, 4)
    return out


def encode_int32(value: int) -> bytes:
    """std_msgs/Int32."""
    value = int(value)
    if not -2**31 <= value < 2**31:
        raise ValueError(f"{value} does not fit std_msgs/Int32")
    return ENCAPSULATION + _I32.pack(value)


# -- decoding -------------------------------------------------------------------------------------
def is_plain_le(raw: bytes) -> bool:
    """True for plain little-endian CDR with at least a header (what rosbags and rmw write)."""
    return raw[:2] == ENCAPSULATION[:2] and len(raw) >= 16


def align(pos: int, size: int) -> int:
    """CDR alignment of a message offset ``pos`` (relative to the end of the 4-byte header)."""
    return pos + (-(pos - 4) % size)


def decode_header(raw: bytes) -> tuple[int, int]:
    """(stamp [ns], offset after header.frame_id) of a CDR-LE message starting with a Header."""
    sec, nsec, flen = _HEAD.unpack_from(raw, 4)
    return sec * _NS + nsec, 16 + flen


def header_frame_id(raw: bytes) -> str:
    """``header.frame_id`` of a CDR-LE message starting with a Header."""
    _sec, _nsec, flen = _HEAD.unpack_from(raw, 4)
    return raw[16:16 + max(flen - 1, 0)].decode("utf8")


def decode_fixed(raw: bytes, width: int) -> tuple[int, np.ndarray]:
    """(stamp [ns], ``width`` float64 values) of a WrenchStamped / PoseStamped / TwistStamped."""
    stamp, pos = decode_header(raw)
    return stamp, np.frombuffer(raw, "<f8", width, align(pos, 8))


class JointStateDecoder:
    """Decode sensor_msgs/JointState CDR bytes; the name block is parsed once and then compared.

    Args:
        topic: for error messages.
        on_names: called with the joint names whenever they change; returns an index array that
            reorders the values (``values[perm]``) or None to keep the message order.
    """

    def __init__(self, topic: str,
                 on_names: Callable[[tuple[str, ...]], np.ndarray | None] | None = None) -> None:
        self.topic = topic
        self.on_names = on_names
        self._blob = b""
        self._perm: np.ndarray | None = None
        self.names: tuple[str, ...] | None = None

    def _names(self, raw: bytes, pos: int) -> int:
        pos = align(pos, 4)
        if self._blob and raw[pos:pos + len(self._blob)] == self._blob:
            return pos + len(self._blob)
        start = pos
        (count,) = _U32.unpack_from(raw, pos)
        pos += 4
        names = []
        for _ in range(count):
            pos = align(pos, 4)
            (length,) = _U32.unpack_from(raw, pos)
            names.append(raw[pos + 4:pos + 3 + length].decode())
            pos += 4 + length
        self.names = tuple(names)
        self._perm = None if self.on_names is None else self.on_names(self.names)
        self._blob = bytes(raw[start:pos])
        return pos

    def decode(self, raw: bytes) -> tuple[int, np.ndarray | None, np.ndarray | None,
                                          np.ndarray | None]:
        """(stamp [ns], position, velocity, effort) with None for an empty array.

        Raises:
            ValueError: an array whose length differs from the number of names.
        """
        stamp, pos = decode_header(raw)
        pos = self._names(raw, pos)
        n = len(self.names or ())
        out: list[np.ndarray | None] = []
        for _ in range(3):
            pos = align(pos, 4)
            (count,) = _U32.unpack_from(raw, pos)
            pos += 4
            if count == 0:
                out.append(None)
                continue
            if count != n:
                raise ValueError(f"{self.topic}: message at stamp {stamp} has {count} values "
                                 f"for {n} joint names")
            pos = align(pos, 8)
            values = np.frombuffer(raw, "<f8", count, pos)
            pos += 8 * count
            out.append(values if self._perm is None else values[self._perm])
        return stamp, out[0], out[1], out[2]
