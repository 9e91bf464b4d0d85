"""The bulk MCAP writer: records of the ``mcap`` library, message records packed by numpy.

:class:`McapFile` writes a chunked, indexed MCAP file (profile ``ros2``) that ``ros2 bag``,
rosbags and the ``mcap`` readers open: the header, schemas, channels, chunks, chunk indexes,
metadata records and their index, statistics, summary offsets and footer are built from
``mcap.records`` (and ``mcap.data_stream.RecordBuilder``), CRCs included. The only records packed
here are the two per-message ones, the Message record (opcode 0x05: channel id, sequence, log and
publish time, data) and the per-chunk MessageIndex (0x07: (log time, offset) pairs), because a
Python object per message (``mcap.writer.Writer.add_message``, ~3.5 us) would make bulk writing
about five times slower: :meth:`McapFile.write_arrays` writes a whole (samples x topics) block as
one numpy record array. :class:`SqliteSink` appends to a rosbags sqlite3 bag with one
``executemany`` per block when the rosbags writer has the attributes it needs, else
``Writer.write`` (:class:`WriterSink`).
"""

from __future__ import annotations

import logging
import struct
import zlib
from typing import Any, BinaryIO, Mapping, Sequence

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.writer import MCAP0_MAGIC

from delan_ros.data.cdr import rows_to_bytes

log = logging.getLogger(__name__)

_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish time
_MESSAGE_HEAD = _MESSAGE.size  # 31 bytes
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode 0x07, record length, channel, pairs byte length
_CHUNK_SIZE = 2**20  # a chunk is closed after the first record that takes it past 1 MiB
_MAX_U64 = 2**64 - 1
_SQL = "INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)"


def check_log_times(logs: Sequence[int]) -> None:
    """Raise ValueError for log times [ns] outside uint64."""
    if len(logs) and (min(logs) < 0 or max(logs) > _MAX_U64):
        bad = min(logs) if min(logs) < 0 else max(logs)
        raise ValueError(f"bag time {bad} ns is outside 0 .. 2^64-1")


def _compressor(compression: str) -> Any:
    if compression == "":
        return lambda data: data
    if compression == "zstd":
        import zstandard  # a dependency of mcap

        return zstandard.ZstdCompressor().compress
    raise ValueError(f"unknown MCAP chunk compression '{compression}': expected '' or 'zstd'")


class McapFile:
    """Write one MCAP file; schemas and channels first, then messages, then :meth:`finish`.

    Args:
        stream: a binary file open for writing (closed by :meth:`finish` / :meth:`abort`).
        compression: ``""`` or ``"zstd"`` (per chunk).
        library: the header's library string.
        chunk_size: uncompressed chunk size [bytes] after which a chunk is closed.
    """

    def __init__(self, stream: BinaryIO, *, compression: str = "", library: str = "delan_ros",
                 chunk_size: int = _CHUNK_SIZE) -> None:
        self._out = stream
        self._pos = 0  # bytes written
        self._compress = _compressor(compression)
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.counts: dict[int, int] = {}
        self.start_time = 2**63 - 1  # of all messages [ns]
        self.end_time = 0
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._new_chunk()
        self._emit(MCAP0_MAGIC)
        self._emit_records([Header(profile="ros2", library=library)])

    # -- low level ------------------------------------------------------------------------------
    def _emit(self, data: bytes) -> None:
        self._out.write(data)
        self._pos += len(data)

    def _emit_records(self, records: Sequence[Any]) -> int:
        """Write records outside a chunk; returns the offset of the first."""
        builder = RecordBuilder()
        for rec in records:
            rec.write(builder)
        start = self._pos
        self._emit(builder.end())
        return start

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._n_chunk = 0  # messages in the pending chunk
        self._lo, self._hi = 2**63 - 1, 0
        self._singles: dict[int, list[tuple[int, int]]] = {}  # channel -> (log, offset) pairs
        self._pieces: dict[int, list[np.ndarray]] = {}  # channel -> (k, 2) uint64 pairs

    def _index_pieces(self, cid: int) -> list[np.ndarray]:
        pieces = self._pieces.setdefault(cid, [])
        singles = self._singles.get(cid)
        if singles:
            pieces.append(np.array(singles, dtype=np.uint64).reshape(-1, 2))
            singles.clear()
        return pieces

    def _close_chunk(self) -> None:
        if self._n_chunk == 0:
            if self._chunk:  # schemas / channels only: they may stand outside a chunk
                self._emit(bytes(self._chunk))
                self._chunk = bytearray()
            return
        data = bytes(self._chunk)
        packed = self._compress(data)
        chunk = Chunk(compression=self.compression, data=packed, message_start_time=self._lo,
                      message_end_time=self._hi, uncompressed_crc=zlib.crc32(data),
                      uncompressed_size=len(data))
        chunk_start = self._emit_records([chunk])
        index_start = self._pos
        offsets: dict[int, int] = {}
        blobs: list[bytes] = []
        pos = index_start
        for cid in list(self._pieces) + [c for c in self._singles if c not in self._pieces]:
            pairs = np.concatenate(self._index_pieces(cid)).astype("<u8").tobytes()
            if not pairs:
                continue
            offsets[cid] = pos
            blob = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(pairs), cid, len(pairs)) + pairs
            blobs.append(blob)
            pos += len(blob)
        self._emit(b"".join(blobs))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._lo, message_end_time=self._hi, chunk_start_offset=chunk_start,
            chunk_length=index_start - chunk_start, message_index_offsets=offsets,
            message_index_length=pos - index_start, compression=self.compression,
            compressed_size=len(packed), uncompressed_size=len(data)))
        self._new_chunk()

    def _chunk_records(self, records: Sequence[Any]) -> None:
        builder = RecordBuilder()
        for rec in records:
            rec.write(builder)
        self._chunk += builder.end()

    # -- public ---------------------------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: str) -> int:
        """Register a schema (e.g. ``ros2msg`` text); returns its id."""
        sid = len(self.schemas) + 1
        self.schemas[sid] = Schema(id=sid, name=name, encoding=encoding, data=data.encode())
        self._chunk_records([self.schemas[sid]])
        return sid

    def add_channel(self, topic: str, message_encoding: str, schema_id: int,
                    metadata: Mapping[str, str]) -> int:
        """Register a channel (topic); returns its id."""
        cid = len(self.channels) + 1
        self.channels[cid] = Channel(id=cid, topic=topic, message_encoding=message_encoding,
                                     schema_id=schema_id, metadata=dict(metadata))
        self.counts[cid] = 0
        self._chunk_records([self.channels[cid]])
        return cid

    def write(self, cid: int, log_ns: int, data: bytes | memoryview) -> None:
        """One message of channel ``cid`` at log (and publish) time ``log_ns``."""
        if not 0 <= log_ns <= _MAX_U64:
            check_log_times((log_ns,))  # raises
        chunk = self._chunk
        self._singles.setdefault(cid, []).append((log_ns, len(chunk)))
        chunk += _MESSAGE.pack(Opcode.MESSAGE, 22 + len(data), cid, 0, log_ns, log_ns)
        chunk += data
        self._n_chunk += 1
        self.counts[cid] += 1
        if log_ns < self._lo:
            self._lo = log_ns
        if log_ns > self._hi:
            self._hi = log_ns
        if log_ns < self.start_time:
            self.start_time = log_ns
        if log_ns > self.end_time:
            self.end_time = log_ns
        if len(chunk) > self.chunk_size:
            self._close_chunk()

    def write_arrays(self, cids: Sequence[int], logs: np.ndarray, rows: Sequence[np.ndarray]
                     ) -> None:
        """m samples: message k of channel ``cids[j]`` is row k of ``rows[j]`` ((m, size) uint8).

        The records are interleaved by sample (k major, then j), as m x len(cids) calls of
        :meth:`write` would write them, chunks closed at the same records.
        """
        m = int(np.asarray(logs).shape[0])
        if m == 0 or not cids:
            return
        t64 = np.asarray(logs).astype(np.uint64)
        check_log_times([int(np.asarray(logs).min()), int(np.asarray(logs).max())])
        if len(set(cids)) != len(cids):  # one channel twice per sample: one at a time
            datas = [rows_to_bytes(r) for r in rows]
            for k, t in enumerate(t64.tolist()):
                for j, cid in enumerate(cids):
                    self.write(cid, t, datas[j][k])
            return
        n_ch = len(cids)
        sizes = [int(r.shape[1]) for r in rows]
        starts = np.cumsum([0] + [_MESSAGE_HEAD + s for s in sizes])  # record offsets in a sample
        width = int(starts[-1])
        buf = np.empty((m, width), np.uint8)
        for j, (cid, size, rec) in enumerate(zip(cids, sizes, rows)):
            o = int(starts[j])
            buf[:, o:o + 15] = np.frombuffer(struct.pack("<BQHI", Opcode.MESSAGE, 22 + size, cid, 0),
                                             np.uint8)
            np.ndarray((m,), "<u8", buf, o + 15, (width,))[:] = t64
            np.ndarray((m,), "<u8", buf, o + 23, (width,))[:] = t64
            buf[:, o + _MESSAGE_HEAD:o + _MESSAGE_HEAD + size] = rec
        flat = buf.reshape(-1)
        n_msg = m * n_ch
        rec_start = (np.arange(m)[:, None] * width + starts[None, :-1]).reshape(-1)
        rec_end = rec_start + np.tile(np.asarray(sizes) + _MESSAGE_HEAD, m)
        a = 0  # first record not written yet
        while a < n_msg:
            pos0 = len(self._chunk) - int(rec_start[a])  # chunk offset of block byte 0
            over = int(np.searchsorted(rec_end[a:] + pos0, self.chunk_size, side="right"))
            b = min(a + over + 1, n_msg)  # records a .. b-1 go into this chunk
            self._chunk += flat[int(rec_start[a]):int(rec_end[b - 1])].tobytes()
            for step in range(n_ch):  # channels enter the index in order of appearance
                j = (a + step) % n_ch
                idx = np.arange(a + step, b, n_ch)
                if idx.size:
                    pairs = np.empty((idx.size, 2), np.uint64)
                    pairs[:, 0] = t64[idx // n_ch]
                    pairs[:, 1] = rec_start[idx] + pos0
                    self._index_pieces(cids[j]).append(pairs)
                    self.counts[cids[j]] += int(idx.size)
            k0, k1 = a // n_ch, (b - 1) // n_ch + 1
            lo, hi = int(t64[k0:k1].min()), int(t64[k0:k1].max())
            self._lo, self._hi = min(self._lo, lo), max(self._hi, hi)
            self._n_chunk += b - a
            if len(self._chunk) > self.chunk_size:
                self._close_chunk()
            a = b
        self.start_time = min(self.start_time, int(t64.min()))
        self.end_time = max(self.end_time, int(t64.max()))

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """A metadata record (name and string pairs), indexed in the summary."""
        self._close_chunk()
        builder = RecordBuilder()
        Metadata(name=name, metadata=dict(data)).write(builder)
        blob = builder.end()
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(blob), name=name))
        self._emit(blob)

    def flush(self) -> None:
        """Close the pending chunk and flush the file (a crash then loses nothing before)."""
        self._close_chunk()
        self._out.flush()

    def finish(self) -> None:
        """Write the summary (schemas, channels, statistics, indexes, offsets) and the footer."""
        self._close_chunk()
        self._emit_records([DataEnd(data_section_crc=0)])
        summary_start = self._pos
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []
        n = sum(self.counts.values())
        groups: list[tuple[int, list[Any]]] = [
            (Opcode.SCHEMA, list(self.schemas.values())),
            (Opcode.CHANNEL, list(self.channels.values())),
            (Opcode.STATISTICS, [Statistics(
                message_count=n, schema_count=len(self.schemas), channel_count=len(self.channels),
                attachment_count=0, metadata_count=len(self._metadata_indexes),
                chunk_count=len(self._chunk_indexes),
                message_start_time=self.start_time if n else 0,
                message_end_time=self.end_time if n else 0,
                channel_message_counts=dict(sorted(self.counts.items())))]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes)]
        for opcode, records in groups:
            if not records:
                continue
            start = builder.count
            for rec in records:
                rec.write(builder)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=builder.count - start))
        offset_start = summary_start + builder.count
        for off in offsets:
            off.write(builder)
        summary = builder.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start),
                         zlib.crc32(summary))
        self._emit(summary)
        self._emit_records([Footer(summary_start=summary_start, summary_offset_start=offset_start,
                                   summary_crc=crc)])
        self._emit(MCAP0_MAGIC)
        self._out.close()

    def abort(self) -> None:
        """Stop writing (the file is left incomplete)."""
        self._out.close()


class WriterSink:
    """The plain path into a rosbags ``Writer``: ``Writer.write`` for every message."""

    def __init__(self, writer: Any) -> None:
        self.writer = writer

    def write(self, conn: Any, log_ns: int, data: bytes | memoryview) -> None:
        """One message."""
        check_log_times((log_ns,))
        self.writer.write(conn, log_ns, data)

    def write_arrays(self, conns: Sequence[Any], logs: np.ndarray, rows: Sequence[np.ndarray]
                     ) -> None:
        """Message k of every connection at log time ``logs[k]``, interleaved in sample order."""
        times = np.asarray(logs).tolist()
        check_log_times(times)
        datas = [rows_to_bytes(r) for r in rows]
        write = self.writer.write
        for k, t in enumerate(times):
            for conn, series in zip(conns, datas):
                write(conn, t, series[k])


class SqliteSink(WriterSink):
    """One ``executemany`` per block into rosbags' sqlite3 storage (counters kept as rosbags')."""

    @classmethod
    def fits(cls, writer: Any) -> bool:
        """True when ``writer`` has a rosbags Sqlite3Writer storage with a cursor."""
        storage = getattr(writer, "storage", None)
        return (type(storage).__name__ == "Sqlite3Writer" and hasattr(storage, "cursor")
                and all(hasattr(writer, a) for a in ("counts", "min_timestamp", "max_timestamp"))
                and str(getattr(writer.compression_mode, "name", "")) != "MESSAGE")

    def write_arrays(self, conns: Sequence[Any], logs: np.ndarray, rows: Sequence[np.ndarray]
                     ) -> None:
        """Message k of every connection at log time ``logs[k]``, interleaved in sample order."""
        times = np.asarray(logs).tolist()
        if not times:
            return
        check_log_times(times)
        datas = [rows_to_bytes(r) for r in rows]
        ids = [c.id for c in conns]
        items = [(cid, t, datas[j][k]) for k, t in enumerate(times) for j, cid in enumerate(ids)]
        self.writer.storage.cursor.executemany(_SQL, items)
        w = self.writer
        w.min_timestamp = min(min(times), w.min_timestamp)
        w.max_timestamp = max(max(times), w.max_timestamp)
        for conn in conns:
            w.counts[conn.id] += len(times)


def rosbags_sink(writer: Any, bulk: bool = True) -> WriterSink:
    """The sink for an open rosbags ``Writer`` (``bulk=False``: ``Writer.write`` always)."""
    if bulk and SqliteSink.fits(writer):
        return SqliteSink(writer)
    return WriterSink(writer)
