"""Dynamixel Protocol 1.0 as pure functions: framing, checksum, instructions, status parsing.

Every packet on the bus, in both directions, has the same frame::

    0xFF 0xFF ID LENGTH CODE PARAM_1 ... PARAM_N CHECKSUM

with ``LENGTH = N + 2`` and ``CHECKSUM = ~(ID + LENGTH + CODE + sum(PARAM)) & 0xFF``. From the
host ``CODE`` is the instruction; from a servo it is the error byte (decoded as
:class:`~fps_qp.errors.ServoErrorBits`). Nothing here touches a port, a clock or a global:
the functions map bytes to bytes, which is what the golden tests pin down.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from fps_qp.errors import ServoErrorBits
from fps_qp.rig.errors import ChecksumError, PacketError

__all__ = [
    "HEADER",
    "BROADCAST_ID",
    "MAX_SERVO_ID",
    "MAX_LENGTH",
    "Instruction",
    "Register",
    "REGISTER_SIZE",
    "Frame",
    "StatusPacket",
    "checksum",
    "encode_packet",
    "ping_packet",
    "read_packet",
    "write_packet",
    "sync_write_packet",
    "status_packet",
    "encode_u16",
    "decode_unsigned",
    "decode_error",
    "parse_packet",
    "parse_status",
    "StreamParser",
    "to_hex",
    "from_hex",
]

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
"""Packets to this ID reach every servo; none of them answers."""
MAX_SERVO_ID = 0xFD
"""Highest ID a single servo can have (253)."""
MAX_LENGTH = 0xFF
"""Largest value of the LENGTH byte; a frame is at most ``MAX_LENGTH + 4`` bytes."""


class Instruction(enum.IntEnum):
    """Protocol 1.0 instruction codes."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    RESET = 0x06
    SYNC_WRITE = 0x83


class Register(enum.IntEnum):
    """AX-12 control-table addresses used by fps-qp (EEPROM below 24, RAM from 24)."""

    MODEL_NUMBER = 0
    FIRMWARE_VERSION = 2
    ID = 3
    BAUD_RATE = 4
    RETURN_DELAY_TIME = 5
    CW_ANGLE_LIMIT = 6
    CCW_ANGLE_LIMIT = 8
    STATUS_RETURN_LEVEL = 16
    ALARM_SHUTDOWN = 18
    TORQUE_ENABLE = 24
    GOAL_POSITION = 30
    MOVING_SPEED = 32
    TORQUE_LIMIT = 34
    PRESENT_POSITION = 36
    PRESENT_SPEED = 38
    PRESENT_LOAD = 40
    PRESENT_VOLTAGE = 42
    PRESENT_TEMPERATURE = 43
    MOVING = 46


REGISTER_SIZE: dict[Register, int] = {
    Register.MODEL_NUMBER: 2,
    Register.FIRMWARE_VERSION: 1,
    Register.ID: 1,
    Register.BAUD_RATE: 1,
    Register.RETURN_DELAY_TIME: 1,
    Register.CW_ANGLE_LIMIT: 2,
    Register.CCW_ANGLE_LIMIT: 2,
    Register.STATUS_RETURN_LEVEL: 1,
    Register.ALARM_SHUTDOWN: 1,
    Register.TORQUE_ENABLE: 1,
    Register.GOAL_POSITION: 2,
    Register.MOVING_SPEED: 2,
    Register.TORQUE_LIMIT: 2,
    Register.PRESENT_POSITION: 2,
    Register.PRESENT_SPEED: 2,
    Register.PRESENT_LOAD: 2,
    Register.PRESENT_VOLTAGE: 1,
    Register.PRESENT_TEMPERATURE: 1,
    Register.MOVING: 1,
}
"""Width of each register [bytes]; two-byte registers are little-endian."""


@dataclass(frozen=True)
class Frame:
    """One framed packet as the stream parser found it, valid or not.

    Attributes:
        servo_id: The ID byte.
        code: Instruction (host to servo) or error byte (servo to host).
        params: The parameter bytes.
        checksum_ok: Whether the checksum byte matched.
        raw: The complete frame, header and checksum included.
    """

    servo_id: int
    code: int
    params: bytes
    checksum_ok: bool
    raw: bytes


@dataclass(frozen=True)
class StatusPacket:
    """A decoded status packet (a servo's reply).

    Attributes:
        servo_id: The answering servo's ID.
        error: The decoded error byte; empty when all is well.
        params: Returned data (register contents for a READ, empty otherwise).
    """

    servo_id: int
    error: ServoErrorBits
    params: bytes


def checksum(body: Iterable[int]) -> int:
    """Protocol 1.0 checksum of ``ID, LENGTH, CODE, PARAM...``.

    Args:
        body: The frame without header and checksum.

    Returns:
        ``~sum(body) & 0xFF``.
    """
    return ~sum(body) & 0xFF


def _check_byte(name: str, value: int) -> None:
    if not 0 <= value <= 0xFF:
        raise ValueError(f"{name} must fit in one byte, got {value}")


def encode_packet(servo_id: int, code: int, params: bytes = b"") -> bytes:
    """Frame one packet.

    Args:
        servo_id: Target (or, for a status, source) ID, 0..254 (254 = broadcast).
        code: Instruction or error byte.
        params: Parameter bytes, at most ``MAX_LENGTH - 2``.

    Returns:
        ``FF FF ID LENGTH CODE PARAM... CHECKSUM``.

    Raises:
        ValueError: An argument does not fit the frame (a programming error).
    """
    if not 0 <= servo_id <= BROADCAST_ID:
        raise ValueError(f"servo ID must be 0..{BROADCAST_ID}, got {servo_id}")
    _check_byte("code", code)
    params = bytes(params)
    if len(params) > MAX_LENGTH - 2:
        raise ValueError(f"at most {MAX_LENGTH - 2} parameter bytes, got {len(params)}")
    body = bytes((servo_id, len(params) + 2, code)) + params
    return HEADER + body + bytes((checksum(body),))


def ping_packet(servo_id: int) -> bytes:
    """PING: ask one servo for an empty status packet."""
    return encode_packet(servo_id, Instruction.PING)


def read_packet(servo_id: int, address: int, length: int) -> bytes:
    """READ DATA: ask for ``length`` bytes of the control table from ``address``."""
    _check_byte("address", address)
    _check_byte("length", length)
    return encode_packet(servo_id, Instruction.READ, bytes((address, length)))


def write_packet(servo_id: int, address: int, data: bytes) -> bytes:
    """WRITE DATA: write ``data`` into the control table from ``address``."""
    _check_byte("address", address)
    if not data:
        raise ValueError("WRITE needs at least one data byte")
    return encode_packet(servo_id, Instruction.WRITE, bytes((address,)) + bytes(data))


def sync_write_packet(
    address: int, data_length: int, data: Mapping[int, bytes] | Sequence[tuple[int, bytes]]
) -> bytes:
    """SYNC WRITE (0x83): the same registers of several servos in one broadcast packet.

    Args:
        address: First control-table address written in every servo.
        data_length: Bytes written per servo.
        data: ``servo_id -> bytes`` (each exactly ``data_length`` long), in bus order.

    Returns:
        The broadcast packet; no servo answers it.
    """
    _check_byte("address", address)
    _check_byte("data_length", data_length)
    items = list(data.items()) if isinstance(data, Mapping) else list(data)
    if not items:
        raise ValueError("SYNC WRITE needs at least one servo")
    params = bytearray((address, data_length))
    for servo_id, chunk in items:
        if not 0 <= servo_id <= MAX_SERVO_ID:
            raise ValueError(f"servo ID must be 0..{MAX_SERVO_ID}, got {servo_id}")
        if len(chunk) != data_length:
            raise ValueError(f"servo {servo_id}: {len(chunk)} data bytes, expected {data_length}")
        params.append(servo_id)
        params += chunk
    return encode_packet(BROADCAST_ID, Instruction.SYNC_WRITE, bytes(params))


def status_packet(servo_id: int, error: int = 0, params: bytes = b"") -> bytes:
    """A servo's status packet (what the virtual rig sends back)."""
    return encode_packet(servo_id, int(error), params)


def encode_u16(value: int) -> bytes:
    """A two-byte register value, little-endian (``512 -> 00 02``)."""
    if not 0 <= value <= 0xFFFF:
        raise ValueError(f"value must be 0..65535, got {value}")
    return bytes((value & 0xFF, value >> 8))


def decode_unsigned(data: bytes) -> int:
    """Little-endian unsigned integer of one or more register bytes."""
    return int.from_bytes(data, "little", signed=False)


def decode_error(error_byte: int) -> ServoErrorBits:
    """Decode a status packet's error byte (bit 7 is reserved and kept as is)."""
    return ServoErrorBits(error_byte & 0xFF)


def parse_packet(data: bytes) -> Frame:
    """Parse exactly one complete packet.

    Args:
        data: The packet, header to checksum, nothing before or after.

    Returns:
        The frame; ``checksum_ok`` tells whether it is intact.

    Raises:
        PacketError: ``data`` is not exactly one frame.
    """
    data = bytes(data)
    if len(data) < 6:
        raise PacketError(f"packet too short ({len(data)} bytes, at least 6)")
    if data[:2] != HEADER:
        raise PacketError(f"packet does not start with FF FF: {to_hex(data[:2])}")
    if data[2] == 0xFF:
        raise PacketError("ID byte 0xFF is not a valid ID")
    length = data[3]
    if length < 2:
        raise PacketError(f"LENGTH byte {length} is below 2")
    if len(data) != length + 4:
        raise PacketError(f"LENGTH says {length + 4} bytes, got {len(data)}")
    ok = checksum(data[2:-1]) == data[-1]
    return Frame(data[2], data[4], data[5:-1], ok, data)


def parse_status(data: bytes) -> StatusPacket:
    """Parse one complete status packet and decode its error byte.

    Raises:
        PacketError: Not exactly one frame.
        ChecksumError: The checksum does not match.
    """
    frame = parse_packet(data)
    if not frame.checksum_ok:
        raise ChecksumError(frame.raw)
    return StatusPacket(frame.servo_id, decode_error(frame.code), frame.params)


class StreamParser:
    """Incremental framer for a byte stream that may hold garbage between packets.

    Feed it whatever the port returned; it hands back every frame it can complete and
    keeps the rest. Bytes that cannot start a frame are dropped. A frame whose checksum
    fails is reported (``checksum_ok=False``) and scanning resumes one byte after its
    start, so a damaged LENGTH byte cannot swallow the packets behind it. It never
    raises on any input; the buffer never holds more than one maximal frame.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()

    @property
    def pending(self) -> int:
        """Bytes held while waiting for the rest of a frame."""
        return len(self._buffer)

    def reset(self) -> None:
        """Forget any partial frame."""
        self._buffer.clear()

    def feed(self, data: bytes) -> list[Frame]:
        """Add bytes and return the frames completed by them, in arrival order."""
        self._buffer += data
        frames: list[Frame] = []
        buf = self._buffer
        while True:
            start = buf.find(HEADER)
            if start < 0:
                # Keep a trailing 0xFF: it may be the first half of a header.
                keep = 1 if buf[-1:] == b"\xff" else 0
                del buf[: len(buf) - keep]
                break
            if start:
                del buf[:start]
            if len(buf) < 4:
                break
            if buf[2] == 0xFF or buf[3] < 2:
                # FF FF FF ... (a longer preamble) or an impossible LENGTH: not a frame here.
                del buf[:1]
                continue
            size = buf[3] + 4
            if len(buf) < size:
                break
            raw = bytes(buf[:size])
            ok = checksum(raw[2:-1]) == raw[-1]
            frames.append(Frame(raw[2], raw[4], raw[5:-1], ok, raw))
            del buf[: size if ok else 1]
        return frames


def to_hex(packet: bytes) -> str:
    """Upper-case hex bytes separated by spaces: ``FF FF 01 02 01 FB``."""
    return " ".join(f"{b:02X}" for b in packet)


def from_hex(text: str) -> bytes:
    """Inverse of :func:`to_hex` (whitespace between bytes is optional)."""
    return bytes.fromhex(text)
