"""RTDE protocol version 2 (Universal Robots Real-Time Data Exchange): framing, types, recipes.

Every package is ``uint16 size`` (header included) + ``uint8 type`` + payload, big-endian. The package
types are single ASCII letters (``V`` protocol version, ``v`` URControl version, ``O``/``I`` output /
input setup, ``S`` start, ``P`` pause, ``U`` data, ``M`` text message). A recipe is the ordered list
of variable names of an ``O`` (or ``I``) setup; a data package is ``uint8 recipe id`` + the values in
recipe order. Shared by the protocol server and the pre-flight probe of the bridge.
"""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass

import numpy as np

PROTOCOL_VERSION = 2
DEFAULT_PORT = 30004
HEADER = struct.Struct(">HB")

REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")

NOT_FOUND = "NOT_FOUND"
IN_USE = "IN_USE"

# RTDE type name -> numpy big-endian (dtype, count) of its wire layout.
TYPE_LAYOUT: dict[str, tuple[str, int]] = {
    "BOOL": (">u1", 1), "UINT8": (">u1", 1), "UINT32": (">u4", 1), "UINT64": (">u8", 1),
    "INT32": (">i4", 1), "DOUBLE": (">f8", 1), "VECTOR3D": (">f8", 3), "VECTOR6D": (">f8", 6),
    "VECTOR6INT32": (">i4", 6), "VECTOR6UINT32": (">u4", 6),
}

_V6 = "VECTOR6D"
# Controller outputs (UR RTDE guide, e-Series / PolyScope 5) and their types.
OUTPUT_TYPES: dict[str, str] = {
    "timestamp": "DOUBLE",
    "target_q": _V6, "target_qd": _V6, "target_qdd": _V6, "target_current": _V6,
    "target_moment": _V6, "actual_q": _V6, "actual_qd": _V6, "actual_current": _V6,
    "actual_current_window": _V6, "joint_control_output": _V6, "actual_TCP_pose": _V6,
    "actual_TCP_speed": _V6, "actual_TCP_force": _V6, "target_TCP_pose": _V6,
    "target_TCP_speed": _V6, "actual_digital_input_bits": "UINT64", "joint_temperatures": _V6,
    "actual_execution_time": "DOUBLE", "robot_mode": "INT32", "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32", "safety_status": "INT32", "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE", "target_speed_fraction": "DOUBLE", "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE", "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE", "actual_joint_voltage": _V6,
    "actual_digital_output_bits": "UINT64", "runtime_state": "UINT32",
    "elbow_position": "VECTOR3D", "elbow_velocity": "VECTOR3D", "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32", "analog_io_types": "UINT32",
    "standard_analog_input0": "DOUBLE", "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE", "standard_analog_output1": "DOUBLE",
    "io_current": "DOUBLE", "tool_mode": "UINT32", "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE", "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32", "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE", "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32", "output_bit_registers32_to_63": "UINT32",
    "ft_raw_wrench": _V6, "payload": "DOUBLE", "payload_cog": "VECTOR3D",
    "payload_inertia": _V6, "script_control_line": "UINT32",
}
for _i in range(48):
    OUTPUT_TYPES[f"output_int_register_{_i}"] = "INT32"
    OUTPUT_TYPES[f"output_double_register_{_i}"] = "DOUBLE"
for _i in range(64, 128):
    OUTPUT_TYPES[f"output_bit_register_{_i}"] = "BOOL"

INPUT_TYPES: dict[str, str] = {
    "speed_slider_mask": "UINT32", "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8", "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8", "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8", "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8", "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE", "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32", "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": _V6,
}
for _i in range(48):
    INPUT_TYPES[f"input_int_register_{_i}"] = "INT32"
    INPUT_TYPES[f"input_double_register_{_i}"] = "DOUBLE"
for _i in range(64, 128):
    INPUT_TYPES[f"input_bit_register_{_i}"] = "BOOL"


class RtdeProtocolError(RuntimeError):
    """The peer broke the RTDE protocol (bad header, unexpected reply, truncated package)."""


def pack(kind: int, payload: bytes = b"") -> bytes:
    """One package: header (size incl. header, type) + payload."""
    size = HEADER.size + len(payload)
    if size > 0xFFFF:
        raise ValueError(f"RTDE package of {size} bytes exceeds the 65535-byte limit")
    return HEADER.pack(size, kind) + payload


def recv_exact(sock: socket.socket, n: int) -> bytes:
    """Read exactly ``n`` bytes; ``ConnectionError`` when the peer closes first."""
    chunks = []
    while n:
        chunk = sock.recv(n)
        if not chunk:
            raise ConnectionError("connection closed by peer")
        chunks.append(chunk)
        n -= len(chunk)
    return b"".join(chunks)


def recv_package(sock: socket.socket) -> tuple[int, bytes]:
    """Read one package: (type, payload)."""
    size, kind = HEADER.unpack(recv_exact(sock, HEADER.size))
    if size < HEADER.size:
        raise RtdeProtocolError(f"bad RTDE header: size {size}")
    return kind, recv_exact(sock, size - HEADER.size)


def split_names(payload: bytes) -> list[str]:
    """Comma-separated variable names (ur_rtde sends a trailing comma; empty names are dropped)."""
    return [n.strip() for n in payload.decode("ascii", "replace").split(",") if n.strip()]


def parse_text_message(payload: bytes) -> tuple[str, str, int]:
    """(message, source, level) of a protocol-v2 text message."""
    n = payload[0]
    msg = payload[1:1 + n].decode("utf-8", "replace")
    m = payload[1 + n]
    src = payload[2 + n:2 + n + m].decode("utf-8", "replace")
    level = payload[2 + n + m] if len(payload) > 2 + n + m else 3
    return msg, src, level


@dataclass(frozen=True)
class Recipe:
    """An accepted output recipe: id, names, types and the numpy dtype of one data package."""

    recipe_id: int
    names: tuple[str, ...]
    types: tuple[str, ...]

    @property
    def dtype(self) -> np.dtype:
        """Big-endian structured dtype of a data package (recipe id byte first)."""
        fields: list[tuple[str, str] | tuple[str, str, tuple[int]]] = [("recipe_id", ">u1")]
        for name, kind in zip(self.names, self.types):
            base, count = TYPE_LAYOUT[kind]
            fields.append((name, base) if count == 1 else (name, base, (count,)))
        return np.dtype(fields)

    def decode(self, payload: bytes) -> dict[str, np.ndarray | float | int]:
        """Values of a data package payload by name (vectors as float64 / int arrays)."""
        row = np.frombuffer(payload, dtype=self.dtype, count=1)[0]
        return {name: row[name] for name in self.names}
