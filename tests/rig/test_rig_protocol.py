"""Protocol 1.0: golden packets, status parsing, and a stream parser that never crashes."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fps_qp.errors import CommError, ServoErrorBits
from fps_qp.rig.errors import ChecksumError, PacketError
from fps_qp.rig.protocol import (
    BROADCAST_ID,
    Instruction,
    Register,
    StreamParser,
    checksum,
    encode_packet,
    encode_u16,
    from_hex,
    parse_status,
    ping_packet,
    read_packet,
    status_packet,
    sync_write_packet,
    to_hex,
    write_packet,
)


# --- golden packets ------------------------------------------------------------------
# Each checksum below was computed by hand: ~(sum of ID..last param) & 0xFF.

def test_ping_id1() -> None:
    # 01 + 02 + 01 = 0x04 -> ~0x04 & 0xFF = 0xFB
    assert to_hex(ping_packet(1)) == "FF FF 01 02 01 FB"


def test_read_present_position() -> None:
    # READ id 1, address 36 (0x24), 2 bytes: 01+04+02+24+02 = 0x2D -> 0xD2
    assert to_hex(read_packet(1, Register.PRESENT_POSITION, 2)) == "FF FF 01 04 02 24 02 D2"


def test_read_temperature_emanual_example() -> None:
    # The AX-12 e-manual's example: read the internal temperature of ID 1.
    assert to_hex(read_packet(1, 0x2B, 1)) == "FF FF 01 04 02 2B 01 CC"


def test_write_goal_position() -> None:
    # WRITE id 1, address 30 (0x1E), 512 = 00 02 LE: LENGTH 5;
    # 01+05+03+1E+00+02 = 0x29 -> 0xD6
    assert to_hex(write_packet(1, Register.GOAL_POSITION, encode_u16(512))) == \
        "FF FF 01 05 03 1E 00 02 D6"


def test_write_moving_speed() -> None:
    # WRITE id 3, address 32 (0x20), 507 = FB 01: 03+05+03+20+FB+01 = 0x127 -> low 0x27 -> 0xD8
    assert to_hex(write_packet(3, Register.MOVING_SPEED, encode_u16(507))) == \
        "FF FF 03 05 03 20 FB 01 D8"


def test_broadcast_torque_off() -> None:
    # FE+04+03+18+00 = 0x11D -> low 0x1D -> 0xE2
    assert to_hex(write_packet(BROADCAST_ID, Register.TORQUE_ENABLE, b"\x00")) == \
        "FF FF FE 04 03 18 00 E2"


def test_set_id_emanual_example() -> None:
    # e-manual: set the ID of every servo on the bus to 1: FE+04+03+03+01 = 0x109 -> 0xF6
    assert to_hex(write_packet(BROADCAST_ID, Register.ID, b"\x01")) == "FF FF FE 04 03 03 01 F6"


def test_sync_write_goals() -> None:
    # SYNC WRITE address 0x1E, 2 bytes each: id 1 <- 512 (00 02), id 2 <- 1023 (FF 03).
    # LENGTH = (2 + 1) * 2 + 4 = 0x0A.
    # FE+0A+83+1E+02+01+00+02+02+FF+03 = 0x2B2 -> low 0xB2 -> ~ = 0x4D
    packet = sync_write_packet(Register.GOAL_POSITION, 2, {1: encode_u16(512), 2: encode_u16(1023)})
    assert to_hex(packet) == "FF FF FE 0A 83 1E 02 01 00 02 02 FF 03 4D"


def test_sync_write_emanual_example() -> None:
    # e-manual: goal position and speed of IDs 0..3 in one packet; checksum 0x12
    # (sum 0x3ED, low byte 0xED, inverted 0x12).
    data = {
        0: bytes.fromhex("1000 5001"),
        1: bytes.fromhex("2002 6003"),
        2: bytes.fromhex("3000 7001"),
        3: bytes.fromhex("2002 8003"),
    }
    expected = "FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03 12"
    assert to_hex(sync_write_packet(0x1E, 4, data)) == expected


def test_status_packets() -> None:
    assert to_hex(status_packet(1)) == "FF FF 01 02 00 FC"  # 01+02+00 = 3 -> FC
    assert to_hex(status_packet(1, ServoErrorBits.OVERLOAD)) == "FF FF 01 02 20 DC"
    assert to_hex(status_packet(1, 0, encode_u16(512))) == "FF FF 01 04 00 00 02 F8"
    assert to_hex(status_packet(1, 0, b"\x20")) == "FF FF 01 03 00 20 DB"  # e-manual: 32 deg C


def test_hex_round_trip() -> None:
    assert from_hex("FF FF 01 02 01 FB") == ping_packet(1)


def test_encode_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError):
        encode_packet(0xFF, Instruction.PING)
    with pytest.raises(ValueError):
        encode_packet(1, Instruction.WRITE, bytes(254))
    with pytest.raises(ValueError):
        sync_write_packet(30, 2, {1: b"\x00"})
    with pytest.raises(ValueError):
        sync_write_packet(30, 2, {})
    with pytest.raises(ValueError):
        encode_u16(70000)


# --- status parsing ------------------------------------------------------------------

def test_parse_status_decodes_error_byte() -> None:
    status = parse_status(from_hex("FF FF 03 02 24 D6"))  # 03+02+24 = 0x29 -> D6
    assert status.servo_id == 3
    assert status.error == ServoErrorBits.OVERLOAD | ServoErrorBits.OVERHEATING
    assert status.params == b""


def test_parse_status_bad_checksum() -> None:
    with pytest.raises(ChecksumError) as err:
        parse_status(from_hex("FF FF 01 02 00 FD"))
    assert "FF FF 01 02 00 FD" in str(err.value)
    assert isinstance(err.value, CommError)


@pytest.mark.parametrize("raw", ["", "FF", "FF FF 01", "00 FF 01 02 00 FC", "FF FF 01 01 00 FD",
                                 "FF FF 01 03 00 FC", "FF FF FF 02 00 FC"])
def test_parse_status_rejects_malformed(raw: str) -> None:
    with pytest.raises(PacketError):
        parse_status(from_hex(raw))


def test_checksum_is_complement() -> None:
    assert checksum([1, 2, 1]) == 0xFB
    assert checksum([]) == 0xFF


# --- the stream parser ---------------------------------------------------------------

def test_stream_parser_resyncs_on_garbage() -> None:
    parser = StreamParser()
    good = status_packet(1, 0, encode_u16(512))
    frames = parser.feed(b"\x00\x13\xff\x42" + good[:3])
    assert frames == []
    frames = parser.feed(good[3:] + b"\xff\xff\xff" + status_packet(2))
    assert [(f.servo_id, f.checksum_ok) for f in frames] == [(1, True), (2, True)]
    assert frames[0].params == b"\x00\x02"
    assert parser.pending == 0


def test_stream_parser_reports_bad_checksum_and_recovers() -> None:
    parser = StreamParser()
    bad = bytearray(status_packet(1))
    bad[-1] ^= 0x55
    frames = parser.feed(bytes(bad) + status_packet(2))
    assert [(f.servo_id, f.checksum_ok) for f in frames] == [(1, False), (2, True)]


def test_stream_parser_corrupt_length_does_not_swallow_following_packet() -> None:
    parser = StreamParser()
    # A frame claiming LENGTH 0x08 that is really garbage, followed by a valid packet:
    # once enough bytes arrived the fake frame fails its checksum and scanning resumes.
    frames = parser.feed(b"\xff\xff\x01\x08\x00" + status_packet(4) + bytes(8))
    assert [(f.servo_id, f.checksum_ok) for f in frames if f.checksum_ok] == [(4, True)]


valid_packets = st.builds(
    lambda i, c, p: encode_packet(i, c, p),
    st.integers(0, 0xFE), st.integers(0, 0xFF), st.binary(max_size=20),
)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600), st.lists(st.integers(1, 64), max_size=20))
def test_stream_parser_never_raises(data: bytes, cuts: list[int]) -> None:
    parser = StreamParser()
    pos = 0
    frames = []
    for cut in cuts + [len(data)]:
        frames += parser.feed(data[pos:pos + cut])
        pos += cut
    frames += parser.feed(data[pos:])
    for f in frames:
        assert f.raw[:2] == b"\xff\xff" and len(f.raw) == f.raw[3] + 4
    assert parser.pending <= 259


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300))
def test_parse_status_only_raises_comm_errors(data: bytes) -> None:
    try:
        parse_status(data)
    except CommError:
        pass


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=50).map(lambda b: b.replace(b"\xff", b"")),
       st.lists(valid_packets, min_size=1, max_size=5), st.integers(1, 17))
def test_stream_parser_recovers_packets_after_garbage(garbage: bytes, packets: list[bytes],
                                                      chunk: int) -> None:
    stream = garbage + b"".join(packets)
    parser = StreamParser()
    frames = []
    for i in range(0, len(stream), chunk):
        frames += parser.feed(stream[i:i + chunk])
    assert [f.raw for f in frames] == packets
    assert all(f.checksum_ok for f in frames)


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=400), st.integers(1, 50))
def test_stream_parser_chunking_does_not_matter(data: bytes, chunk: int) -> None:
    whole = StreamParser().feed(data)
    parser = StreamParser()
    pieces = []
    for i in range(0, len(data), chunk):
        pieces += parser.feed(data[i:i + chunk])
    assert pieces == whole
