"""The virtual AX-12 chain, driven through pyserial like a real bus."""

from __future__ import annotations

import time

import pytest
import serial

from fps_qp.errors import ServoError, ServoErrorBits
from fps_qp.rig.bus import SerialBus
from fps_qp.rig.driver import Ax12Driver
from fps_qp.rig.errors import ChecksumError, NoStatusError
from fps_qp.rig.protocol import (
    BROADCAST_ID,
    Register,
    StreamParser,
    encode_packet,
    from_hex,
    parse_status,
    ping_packet,
)
from fps_qp.rig.virtual import VirtualRig


def open_bus(rig: VirtualRig, baud: int = 1_000_000, timeout_s: float = 0.02,
             retries: int = 0) -> SerialBus:
    return SerialBus.open(rig.device_path, baud, timeout_s=timeout_s, retries=retries)


def test_raw_pyserial_ping(virtual_rig: VirtualRig) -> None:
    with serial.Serial(virtual_rig.device_path, 1_000_000, timeout=0.2) as port:
        port.write(from_hex("FF FF 01 02 01 FB"))
        assert port.read(6) == from_hex("FF FF 01 02 00 FC")
    assert virtual_rig.received == [ping_packet(1)]


def test_registers_and_motion(virtual_rig: VirtualRig) -> None:
    bus = open_bus(virtual_rig)
    driver = Ax12Driver(bus)
    try:
        assert driver.read(1, Register.MODEL_NUMBER, 2) == 12
        assert driver.read_present_position(3) == 512
        driver.set_return_delay(3, 0)
        assert virtual_rig.register(3, Register.RETURN_DELAY_TIME) == 0
        driver.set_moving_speed(3, 1023)  # ~11.9 rad/s ~ 2300 ticks/s
        driver.set_torque(3, True)
        driver.set_goal_positions({3: 600})
        time.sleep(0.06)  # 88 ticks at 2300 ticks/s take ~38 ms
        assert driver.read_present_position(3) == 600
        assert driver.read_present_position(2) == 512  # torque off, not addressed
    finally:
        bus.close()


def test_moves_at_moving_speed_in_real_time(virtual_rig: VirtualRig) -> None:
    bus = open_bus(virtual_rig)
    driver = Ax12Driver(bus)
    try:
        driver.set_moving_speed(1, 100)  # 100 * 0.111 rpm = 1.16 rad/s = 227 ticks/s
        driver.set_torque(1, True)
        driver.set_goal_positions({1: 1000})
        start = time.perf_counter()
        time.sleep(0.1)
        moved = (driver.read_present_position(1) or 0) - 512
        elapsed = time.perf_counter() - start
        assert moved == pytest.approx(227 * elapsed, abs=6)
    finally:
        bus.close()


def test_bad_checksum_from_host_gets_checksum_bit(virtual_rig: VirtualRig) -> None:
    bus = open_bus(virtual_rig)
    try:
        bad = bytearray(ping_packet(2))
        bad[-1] ^= 0x01
        status = bus.request(bytes(bad), 2)
        assert status.error == ServoErrorBits.CHECKSUM
    finally:
        bus.close()


def test_unknown_instruction_and_range(virtual_rig: VirtualRig) -> None:
    bus = open_bus(virtual_rig)
    driver = Ax12Driver(bus)
    try:
        assert bus.request(encode_packet(1, 0x42), 1).error == ServoErrorBits.INSTRUCTION
        with pytest.raises(ServoError) as err:
            driver.write(1, Register.GOAL_POSITION, 2000, 2)
        assert err.value.bits == ServoErrorBits.RANGE
    finally:
        bus.close()


def test_broadcast_gets_no_reply(virtual_rig: VirtualRig) -> None:
    bus = open_bus(virtual_rig)
    try:
        with pytest.raises(NoStatusError):
            bus.request(ping_packet(BROADCAST_ID), BROADCAST_ID)
        Ax12Driver(bus).set_torque(BROADCAST_ID, True)
        assert virtual_rig.drain()
        assert all(virtual_rig.register(i, Register.TORQUE_ENABLE) == 1 for i in range(1, 6))
    finally:
        bus.close()


def test_missing_id_stays_silent(make_rig) -> None:  # type: ignore[no-untyped-def]
    rig = make_rig(missing_ids=[3])
    bus = open_bus(rig)
    driver = Ax12Driver(bus)
    try:
        assert [i for i in range(1, 6) if driver.is_present(i)] == [1, 2, 4, 5]
    finally:
        bus.close()


def test_answers_only_at_its_baud_rate(make_rig) -> None:  # type: ignore[no-untyped-def]
    rig = make_rig(ids=[1], baud_rate=57_600)
    for baud, expected in ((1_000_000, False), (57_600, True)):
        bus = open_bus(rig, baud)
        try:
            assert Ax12Driver(bus).is_present(1) is expected
        finally:
            bus.close()


def test_corrupt_and_overload_faults(make_rig) -> None:  # type: ignore[no-untyped-def]
    rig = make_rig(ids=[1, 2], corrupt_after=1, overload_after=3, overload_id=2)
    bus = open_bus(rig)
    driver = Ax12Driver(bus)
    try:
        driver.ping(1)  # packet 0: fine
        with pytest.raises(ChecksumError):
            driver.ping(1)  # packet 1: damaged reply
        driver.ping(2)  # packet 2: corruption was one-shot
        with pytest.raises(ServoError) as err:
            driver.ping(2)  # packet 3: overload from now on
        assert err.value.bits & ServoErrorBits.OVERLOAD and err.value.servo_id == 2
        driver.ping(1)
        assert rig.replies[1].corrupted and not rig.replies[2].corrupted
        assert len(rig.fault_log) == 2
    finally:
        bus.close()


def test_dropped_replies_are_retried(make_rig) -> None:  # type: ignore[no-untyped-def]
    rig = make_rig(ids=[1], drop_after=0, drop_count=2)
    bus = open_bus(rig, retries=2, timeout_s=0.01)
    try:
        assert bus.request(ping_packet(1), 1).servo_id == 1
        assert rig.received == [ping_packet(1)] * 3
    finally:
        bus.close()


def test_echo_is_skipped() -> None:
    # A half-duplex adapter that echoes the sent bytes: the echo must not pass as a status.
    class EchoPort:
        baudrate = 1_000_000
        in_waiting = 0

        def __init__(self) -> None:
            self.buffer = b""

        def write(self, data: bytes) -> int:
            self.buffer += data + parse_status_reply(data)
            return len(data)

        def read(self, size: int = 1) -> bytes:
            out, self.buffer = self.buffer[:size], self.buffer[size:]
            return out

        def reset_input_buffer(self) -> None:
            self.buffer = b""

        def close(self) -> None:
            pass

    def parse_status_reply(data: bytes) -> bytes:
        return from_hex("FF FF 01 02 00 FC")

    bus = SerialBus(EchoPort(), timeout_s=0.01, retries=0)
    assert bus.request(ping_packet(1), 1).error == ServoErrorBits(0)


def test_stream_of_replies_parses(virtual_rig: VirtualRig) -> None:
    with serial.Serial(virtual_rig.device_path, 1_000_000, timeout=0.2) as port:
        port.write(b"".join(ping_packet(i) for i in range(1, 6)))
        data = b""
        deadline = time.perf_counter() + 1.0
        while len(data) < 30 and time.perf_counter() < deadline:
            data += port.read(30 - len(data))
    frames = StreamParser().feed(data)
    assert [parse_status(f.raw).servo_id for f in frames] == [1, 2, 3, 4, 5]


def test_drain_waits_for_the_packets_it_is_told_of(virtual_rig: VirtualRig) -> None:
    """``drain(packets=k)`` returns True only once k packets came in: with two sent it
    says True for 2 and, after its timeout, False for 3."""
    with serial.Serial(virtual_rig.device_path, 1_000_000, timeout=0.2) as port:
        for _ in range(2):
            port.write(from_hex("FF FF 01 02 01 FB"))
            port.read(6)
    assert virtual_rig.drain(packets=2)
    start = time.perf_counter()
    assert not virtual_rig.drain(timeout_s=0.05, packets=3)
    assert time.perf_counter() - start >= 0.05
