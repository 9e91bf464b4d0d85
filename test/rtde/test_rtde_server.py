"""The protocol server against the real ur_rtde client (RTDEReceiveInterface, default recipe)."""

from __future__ import annotations

import socket
import struct
import time

import numpy as np
import pytest

rtde_receive = pytest.importorskip("rtde_receive")

from delan_ros.rtde import protocol as P  # noqa: E402
from delan_ros.rtde.fixture import ServerProcess, free_loopback_host  # noqa: E402
from delan_ros.rtde.probe import probe  # noqa: E402


def text_message(message: str, source: str = "delan_rtde", level: int = 3) -> bytes:
    """Payload of a protocol-v2 text message (levels: 0 exception, 1 error, 2 warning, 3 info)."""
    msg, src = message.encode()[:255], source.encode()[:255]
    return bytes([len(msg)]) + msg + bytes([len(src)]) + src + bytes([level])
from delan_ros.rtde.server import CB3_VERSION  # noqa: E402

from rtde_testutil import START_TIME, row_index  # noqa: E402


def _consistent_read(iface: object) -> tuple[float, dict[str, list[float]]]:
    for _ in range(10):
        ts = iface.getTimestamp()
        values = {"actual_q": iface.getActualQ(), "actual_qd": iface.getActualQd(),
                  "actual_current": iface.getActualCurrent(),
                  "actual_TCP_pose": iface.getActualTCPPose(),
                  "actual_TCP_force": iface.getActualTCPForce(),
                  "joint_temperatures": iface.getJointTemperatures()}
        if iface.getTimestamp() == ts:
            return ts, values
    raise AssertionError("state kept changing")


def test_default_receive_interface_gets_exact_values(server, source) -> None:
    iface = rtde_receive.RTDEReceiveInterface(server.host)  # ur_rtde's full default recipe
    try:
        assert iface.isConnected()
        recipe = server.stats()["recipes"][-1]
        assert recipe[0] == "timestamp" and "actual_current" in recipe and "payload_inertia" in recipe
        stamps = set()
        for _ in range(20):
            ts, values = _consistent_read(iface)
            stamps.add(ts)
            k = row_index(ts, source)
            for name, got in values.items():
                np.testing.assert_array_equal(np.asarray(got), source.column(name)[k])
            assert iface.getRobotMode() == 7 and iface.getSafetyMode() == 1
            assert iface.getJointMode() == [253] * 6  # VECTOR6INT32 after all the doubles
            time.sleep(0.01)
        assert len(stamps) > 10  # it streams
        assert min(stamps) >= START_TIME
    finally:
        iface.disconnect()


def test_explicit_recipe_and_rate(server, source) -> None:
    iface = rtde_receive.RTDEReceiveInterface(server.host, 250.0, ["timestamp", "actual_q"])
    try:
        seen = []
        t_end = time.monotonic() + 0.6
        while time.monotonic() < t_end:
            seen.append(iface.getTimestamp())
            time.sleep(0.0005)
        steps = np.diff(np.unique(seen)) * 250.0
        assert np.median(steps) == pytest.approx(1.0)  # 250 Hz = every second controller tick
    finally:
        iface.disconnect()


def test_unknown_output_is_not_found(server) -> None:
    result = probe(server.host, ["timestamp", "actual_q", "no_such_output"], timeout=3.0)
    assert result.types["actual_q"] == "VECTOR6D" and result.types["timestamp"] == "DOUBLE"
    assert result.missing == ["no_such_output"] and result.recipe_id == 0
    with pytest.raises(RuntimeError, match="no_such_output"):
        rtde_receive.RTDEReceiveInterface(server.host, -1.0, ["timestamp", "no_such_output"])


def test_cb3_version_gives_125_hz(source) -> None:
    host = free_loopback_host()
    with ServerProcess(source, host, version=CB3_VERSION, start_time=START_TIME) as server:
        assert probe(server.host, ["timestamp"]).version[0] == 3
        iface = rtde_receive.RTDEReceiveInterface(server.host)  # picks 125 Hz for a CB3
        try:
            seen = []
            t_end = time.monotonic() + 0.5
            while time.monotonic() < t_end:
                seen.append(iface.getTimestamp())
                time.sleep(0.001)
            assert np.median(np.diff(np.unique(seen))) == pytest.approx(4 / 500)
        finally:
            iface.disconnect()


def _exchange(sock, kind: int, payload: bytes = b"") -> tuple[int, bytes]:
    sock.sendall(P.pack(kind, payload))
    return P.recv_package(sock)


def test_protocol_packages_on_the_wire(server) -> None:
    with socket.create_connection((server.host, P.DEFAULT_PORT), timeout=3.0) as sock:
        assert _exchange(sock, P.REQUEST_PROTOCOL_VERSION, struct.pack(">H", 1)) == (ord("V"), b"\x00")
        assert _exchange(sock, P.REQUEST_PROTOCOL_VERSION, struct.pack(">H", 2)) == (ord("V"), b"\x01")
        kind, body = _exchange(sock, P.GET_URCONTROL_VERSION)
        assert kind == ord("v") and struct.unpack(">IIII", body)[0] == 5
        assert _exchange(sock, P.START) == (ord("S"), b"\x00")  # no output recipe yet
        kind, body = _exchange(sock, P.SETUP_INPUTS, b"input_int_register_24,speed_slider_fraction")
        assert kind == ord("I") and body[0] > 0 and body[1:] == b"INT32,DOUBLE"
        kind, body = _exchange(sock, P.SETUP_INPUTS, b"input_int_register_24,bogus")
        assert body == b"\x00INT32,NOT_FOUND"
        kind, body = _exchange(sock, P.SETUP_OUTPUTS, struct.pack(">d", 500.0)
                               + b"timestamp,joint_mode,actual_digital_input_bits,runtime_state,")
        assert kind == ord("O") and body[1:] == b"DOUBLE,VECTOR6INT32,UINT64,UINT32"
        recipe = P.Recipe(body[0], ("timestamp", "joint_mode", "actual_digital_input_bits",
                                    "runtime_state"), ("DOUBLE", "VECTOR6INT32", "UINT64", "UINT32"))
        sock.sendall(P.pack(P.TEXT_MESSAGE, text_message("hello", "test", 3)))
        assert _exchange(sock, P.START) == (ord("S"), b"\x01")
        kind, body = P.recv_package(sock)
        assert kind == ord("U") and len(body) == recipe.dtype.itemsize and body[0] == recipe.recipe_id
        values = recipe.decode(body)
        assert list(values["joint_mode"]) == [253] * 6 and values["runtime_state"] == 2
        sock.sendall(P.pack(P.PAUSE))
        while True:  # data packages already on their way, then the pause reply
            kind, body = P.recv_package(sock)
            if kind != ord("U"):
                break
        assert (kind, body) == (ord("P"), b"\x01")
        sock.settimeout(0.1)
        with pytest.raises(socket.timeout):
            sock.recv(1)  # paused: nothing more
