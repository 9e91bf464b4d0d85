"""An RTDE protocol-2 server that behaves like a UR controller's port 30004, fed by a StreamSource.

The server owns a controller clock that starts when the server is built and keeps ticking at the
stream rate whether clients are connected or not: sample k has the controller ``timestamp``
``start_time + k / rate`` and the source row ``k % len(source)`` (with ``play_on_first_client``:
``(k - k0) % len(source)``, k0 the tick the first client starts streaming at, so that a recording
of a served trajectory begins at its start, as the arm starts moving when the run is played).
Like the real controller it always sends the newest sample, so a client (or a stopped server) that
misses ticks sees a timestamp gap.
Every loop is bounded by the server's stop event; it binds loopback by default.

Usage as a fixture::

    with RtdeServer(StreamSource.synthetic(), port=0) as server:
        ...  # server.host, server.port
"""

from __future__ import annotations

import logging
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from delan_ros.rtde import protocol as P
from delan_ros.rtde.source import StreamSource

log = logging.getLogger(__name__)

E_SERIES_VERSION = (5, 15, 0, 0)
CB3_VERSION = (3, 15, 0, 0)


@dataclass
class ServerStats:
    """Counters of one server (all connections together)."""

    connections: int = 0
    packages_sent: int = 0
    ticks_skipped: int = 0  # ticks the server itself was too late to send (host load)
    recipes: list[tuple[str, ...]] = field(default_factory=list)
    rejected: list[str] = field(default_factory=list)


class RtdeServer:
    """Serve ``source`` over RTDE protocol version 2 on ``host:port`` (TCP).

    Args:
        source: values to stream (looped).
        host: bind address (default loopback).
        port: TCP port (30004 is the controller's; 0 picks a free one).
        version: URControl version answered to ``v`` (major, minor, bugfix, build); e-Series by
            default, which makes ur_rtde pick 500 Hz.
        start_time: controller ``timestamp`` of the first tick [s] (time since controller boot).
        send_timeout: a client that stops reading for this long is disconnected [s].
        hide: outputs answered as NOT_FOUND (an older controller, or a refused recipe).
        play_on_first_client: serve source row 0 at the tick the first client starts streaming
            (default: at the server's first tick).
    """

    def __init__(self, source: StreamSource, host: str = "127.0.0.1", port: int = P.DEFAULT_PORT,
                 *, version: tuple[int, int, int, int] = E_SERIES_VERSION, start_time: float = 1000.0,
                 send_timeout: float = 1.0, hide: tuple[str, ...] = (),
                 play_on_first_client: bool = False) -> None:
        self.source = source
        self.host = host
        self.port = int(port)
        self.version = tuple(int(v) for v in version)
        self.rate_hz = float(source.rate_hz)
        self.start_time = float(start_time)
        self.send_timeout = float(send_timeout)
        self.hide = frozenset(hide)
        self.stats = ServerStats()
        self._t0 = time.monotonic()
        self._stop = threading.Event()
        self._listener: socket.socket | None = None
        self._accept_thread: threading.Thread | None = None
        self._clients: dict[socket.socket, threading.Thread] = {}
        self._lock = threading.Lock()
        self._tables: dict[tuple[str, ...], np.ndarray] = {}
        self._frozen_until = 0.0
        self._row0: int | None = None if play_on_first_client else 0

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> "RtdeServer":
        """Listen (again, after :meth:`stop`) on host:port; the controller clock keeps running."""
        if self._listener is not None:
            return self
        self._stop.clear()
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((self.host, self.port))
        except OSError as error:
            sock.close()
            raise OSError(f"cannot serve RTDE on {self.host}:{self.port}: {error.strerror}") from None
        sock.listen(4)
        self.port = sock.getsockname()[1]
        self._listener = sock
        self._accept_thread = threading.Thread(target=self._accept_loop, name="rtde-accept",
                                               daemon=True)
        self._accept_thread.start()
        log.info("RTDE server on %s:%d streaming %s at %.0f Hz", self.host, self.port,
                 self.source.name, self.rate_hz)
        return self

    def stop(self) -> None:
        """Stop listening and close every connection (a controller going away)."""
        self._stop.set()
        listener, self._listener = self._listener, None
        if listener is not None:
            listener.close()
        if self._accept_thread is not None:
            self._accept_thread.join(timeout=2.0)
            self._accept_thread = None
        self.drop_clients()

    def drop_clients(self) -> None:
        """Close every client connection (a network drop); the server keeps listening."""
        with self._lock:
            clients = list(self._clients.items())
        for sock, _thread in clients:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        for sock, thread in clients:
            thread.join(timeout=2.0)

    def freeze(self, seconds: float) -> None:
        """Send nothing for ``seconds`` while keeping every connection open (a silent network)."""
        self._frozen_until = time.monotonic() + float(seconds)

    def reboot(self) -> None:
        """Drop everything and start the controller clock again at timestamp 0 (a controller restart)."""
        self.stop()
        self._t0 = time.monotonic()
        self.start_time = 0.0
        self.start()

    def __enter__(self) -> "RtdeServer":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def client_count(self) -> int:
        with self._lock:
            return len(self._clients)

    # -- controller clock -----------------------------------------------------------------------
    def tick_now(self) -> int:
        """Index of the current controller tick."""
        return int((time.monotonic() - self._t0) * self.rate_hz)

    def row(self, k: int, rows: int) -> int:
        """Source row served at tick k (the first streaming client fixes row 0 when playing on it)."""
        if self._row0 is None:
            with self._lock:
                if self._row0 is None:
                    self._row0 = k
        return (k - self._row0) % rows

    def timestamp(self, k: int) -> float:
        """Controller ``timestamp`` [s] of tick k."""
        return self.start_time + k / self.rate_hz

    # -- connections ----------------------------------------------------------------------------
    def _accept_loop(self) -> None:
        listener = self._listener
        while not self._stop.is_set() and listener is not None:
            try:
                ready, _, _ = select.select([listener], [], [], 0.1)
                if not ready:
                    continue
                conn, peer = listener.accept()
            except (OSError, ValueError):
                break
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            thread = threading.Thread(target=self._serve, args=(conn, peer), name="rtde-client",
                                      daemon=True)
            with self._lock:
                self._clients[conn] = thread
                self.stats.connections += 1
            thread.start()

    def _serve(self, conn: socket.socket, peer: tuple[str, int]) -> None:
        log.info("RTDE client %s:%d connected", *peer)
        session = _Session(self, conn)
        try:
            session.run()
        except (ConnectionError, OSError, P.RtdeProtocolError) as error:
            log.info("RTDE client %s:%d gone: %s", peer[0], peer[1], error)
        finally:
            with self._lock:
                self._clients.pop(conn, None)
            conn.close()

    def table(self, recipe: P.Recipe) -> np.ndarray:
        """All source rows packed as data packages of ``recipe`` (built once per recipe)."""
        with self._lock:
            cached = self._tables.get(recipe.names)
        if cached is not None and cached.dtype == recipe.dtype:
            return cached
        table = np.zeros(len(self.source), dtype=recipe.dtype)
        for name in recipe.names:
            if name != "timestamp":
                column = self.source.column(name)
                table[name] = column if table.dtype[name].shape else column[:, 0]
        with self._lock:
            self._tables[recipe.names] = table
        return table


class _Session:
    """One client connection: setup handshake, then streaming at the controller clock."""

    def __init__(self, server: RtdeServer, conn: socket.socket) -> None:
        self.server = server
        self.conn = conn
        self.output: P.Recipe | None = None
        self.inputs: dict[int, P.Recipe] = {}
        self.decimation = 1
        self.streaming = False
        self._next_id = 1
        conn.settimeout(server.send_timeout)

    def send(self, kind: int, payload: bytes = b"") -> None:
        self.conn.sendall(P.pack(kind, payload))

    def run(self) -> None:
        srv = self.server
        next_k = 0
        table: np.ndarray | None = None
        header = b""
        while not srv._stop.is_set():
            timeout = 0.1
            if self.streaming and table is not None:
                k = srv.tick_now()
                if time.monotonic() < srv._frozen_until:
                    next_k = k + 1
                elif k >= next_k:
                    if k > next_k:
                        srv.stats.ticks_skipped += (k - next_k) // self.decimation
                    row = table[srv.row(k, len(table))].copy()
                    row["recipe_id"] = self.output.recipe_id  # type: ignore[union-attr]
                    if "timestamp" in self.output.names:  # type: ignore[union-attr]
                        row["timestamp"] = srv.timestamp(k)
                    self.conn.sendall(header + row.tobytes())
                    srv.stats.packages_sent += 1
                    next_k = k + self.decimation
                timeout = max(0.0, srv._t0 + next_k / srv.rate_hz - time.monotonic())
            ready, _, _ = select.select([self.conn], [], [], min(timeout, 0.1))
            if ready:
                kind, payload = P.recv_package(self.conn)
                was_streaming = self.streaming
                self.handle(kind, payload)
                if self.streaming and not was_streaming:
                    table = srv.table(self.output)  # type: ignore[arg-type]
                    header = P.HEADER.pack(P.HEADER.size + table.dtype.itemsize, P.DATA_PACKAGE)
                    next_k = srv.tick_now() + 1

    def handle(self, kind: int, payload: bytes) -> None:
        srv = self.server
        if kind == P.REQUEST_PROTOCOL_VERSION:
            version = struct.unpack(">H", payload[:2])[0] if len(payload) >= 2 else 0
            self.send(kind, bytes([1 if version == P.PROTOCOL_VERSION else 0]))
        elif kind == P.GET_URCONTROL_VERSION:
            self.send(kind, struct.pack(">IIII", *srv.version))
        elif kind == P.SETUP_OUTPUTS:
            self.setup_outputs(payload)
        elif kind == P.SETUP_INPUTS:
            self.setup_inputs(payload)
        elif kind == P.START:
            ok = self.output is not None
            self.streaming = ok
            self.send(kind, bytes([1 if ok else 0]))
        elif kind == P.PAUSE:
            self.streaming = False
            self.send(kind, bytes([1]))
        elif kind == P.TEXT_MESSAGE:
            try:
                msg, source, level = P.parse_text_message(payload)
                log.info("RTDE client message [%s, level %d]: %s", source, level, msg)
            except (IndexError, UnicodeDecodeError):
                pass
        elif kind == P.DATA_PACKAGE:
            pass  # input values: this server never acts on them (read-only stream)
        else:
            log.warning("RTDE client sent unknown package type %d", kind)

    def setup_outputs(self, payload: bytes) -> None:
        srv = self.server
        if len(payload) < 8:
            raise P.RtdeProtocolError("output setup without frequency")
        frequency = struct.unpack(">d", payload[:8])[0]
        names = P.split_names(payload[8:])
        types = [P.NOT_FOUND if n in srv.hide else P.OUTPUT_TYPES.get(n, P.NOT_FOUND)
                 for n in names]
        bad = [n for n, t in zip(names, types) if t == P.NOT_FOUND]
        valid_frequency = 0 < frequency <= srv.rate_hz + 1e-9
        if bad or not names or not valid_frequency:
            srv.stats.rejected.append(",".join(bad) if bad else f"frequency {frequency}")
            self.send(P.SETUP_OUTPUTS, bytes([0]) + ",".join(types).encode())
            log.warning("RTDE output recipe refused (%s)",
                        f"unknown: {', '.join(bad)}" if bad else f"frequency {frequency} Hz")
            return
        self.decimation = max(1, int(round(srv.rate_hz / frequency)))
        recipe_id = self._next_id
        self._next_id += 1
        self.output = P.Recipe(recipe_id, tuple(names), tuple(types))
        srv.stats.recipes.append(tuple(names))
        self.send(P.SETUP_OUTPUTS, bytes([recipe_id]) + ",".join(types).encode())

    def setup_inputs(self, payload: bytes) -> None:
        names = P.split_names(payload)
        types = [P.INPUT_TYPES.get(n, P.NOT_FOUND) for n in names]
        if not names or P.NOT_FOUND in types:
            self.send(P.SETUP_INPUTS, bytes([0]) + ",".join(types).encode())
            return
        recipe_id = self._next_id
        self._next_id += 1
        self.inputs[recipe_id] = P.Recipe(recipe_id, tuple(names), tuple(types))
        self.send(P.SETUP_INPUTS, bytes([recipe_id]) + ",".join(types).encode())
