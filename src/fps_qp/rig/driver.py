"""AX-12 operations on a :class:`~fps_qp.rig.bus.Bus`: ping, registers, goals, torque.

Every status packet that comes back is checked: an error bit raises
:class:`~fps_qp.errors.ServoError` with the decoded byte. On a dry-run bus nothing comes
back, and reads return None.
"""

from __future__ import annotations

from collections.abc import Mapping

from fps_qp.errors import ServoError
from fps_qp.rig.bus import Bus
from fps_qp.rig.errors import NoStatusError
from fps_qp.rig.protocol import (
    BROADCAST_ID,
    MAX_SERVO_ID,
    Register,
    StatusPacket,
    decode_unsigned,
    ping_packet,
    read_packet,
    sync_write_packet,
    write_packet,
)
from fps_qp.rig.units import SPEED_TICK_MAX, TICK_MAX, TICK_MIN

__all__ = ["Ax12Driver"]


def _le(value: int, length: int) -> bytes:
    if not 0 <= value < 1 << (8 * length):
        raise ValueError(f"{value} does not fit in {length} byte(s)")
    return value.to_bytes(length, "little")


class Ax12Driver:
    """Dynamixel AX-12 commands.

    Args:
        bus: Where packets go.
    """

    def __init__(self, bus: Bus) -> None:
        self.bus = bus

    @staticmethod
    def _checked(status: StatusPacket | None) -> StatusPacket | None:
        if status is not None and status.error:
            raise ServoError(status.servo_id, status.error)
        return status

    def ping(self, servo_id: int, retries: int | None = None) -> StatusPacket | None:
        """PING one servo.

        Raises:
            NoStatusError: It does not answer.
            ServoError: It answers with error bits set.
        """
        return self._checked(self.bus.request(ping_packet(servo_id), servo_id, 0, retries))

    def is_present(self, servo_id: int, retries: int = 0) -> bool:
        """Whether ``servo_id`` answers a PING (error bits or not)."""
        try:
            self.bus.request(ping_packet(servo_id), servo_id, 0, retries)
        except NoStatusError:
            return False
        return True

    def read(self, servo_id: int, address: int, length: int) -> int | None:
        """Read a little-endian register of ``length`` bytes (None on a dry-run bus)."""
        status = self._checked(
            self.bus.request(read_packet(servo_id, address, length), servo_id, length)
        )
        return None if status is None else decode_unsigned(status.params)

    def write(self, servo_id: int, address: int, value: int, length: int) -> None:
        """Write a register; to :data:`BROADCAST_ID` it goes out without waiting for replies."""
        packet = write_packet(servo_id, address, _le(value, length))
        if servo_id == BROADCAST_ID:
            self.bus.send(packet)
        else:
            self._checked(self.bus.request(packet, servo_id, 0))

    def sync_write(self, address: int, length: int, values: Mapping[int, int]) -> None:
        """SYNC WRITE ``values`` (``servo_id -> value``) into the same register of each servo."""
        data = [(servo_id, _le(value, length)) for servo_id, value in values.items()]
        self.bus.send(sync_write_packet(address, length, data))

    def read_present_position(self, servo_id: int) -> int | None:
        """Present position [ticks] (None on a dry-run bus)."""
        return self.read(servo_id, Register.PRESENT_POSITION, 2)

    def set_goal_positions(self, ticks: Mapping[int, int]) -> None:
        """One SYNC WRITE of goal positions [ticks, 0..1023], ``servo_id -> ticks``."""
        for servo_id, value in ticks.items():
            if not TICK_MIN <= value <= TICK_MAX:
                raise ValueError(f"servo {servo_id}: goal {value} outside {TICK_MIN}..{TICK_MAX}")
        self.sync_write(Register.GOAL_POSITION, 2, ticks)

    def set_moving_speed(self, servo_id: int, ticks: int) -> None:
        """Moving speed [ticks of 0.111 rpm, 1..1023]; 0 ("no limit") is refused."""
        if not 1 <= ticks <= SPEED_TICK_MAX:
            raise ValueError(f"moving speed must be 1..{SPEED_TICK_MAX} ticks, got {ticks}")
        self.write(servo_id, Register.MOVING_SPEED, ticks, 2)

    def set_torque(self, servo_id: int, enabled: bool) -> None:
        """Torque enable (``BROADCAST_ID`` for every servo at once, unacknowledged)."""
        self.write(servo_id, Register.TORQUE_ENABLE, int(enabled), 1)

    def set_return_delay(self, servo_id: int, delay_us: int) -> None:
        """Return delay time [us, 0..508 in steps of 2] (EEPROM)."""
        if not 0 <= delay_us <= 508 or delay_us % 2:
            raise ValueError(f"return delay must be an even 0..508 us, got {delay_us}")
        self.write(servo_id, Register.RETURN_DELAY_TIME, delay_us // 2, 1)

    def send_set_id(self, old_id: int, new_id: int) -> None:
        """Write ``new_id`` into servo ``old_id``'s ID register without waiting for a reply.

        The status of that write may come from either ID, so the caller verifies by PING.
        """
        if not (0 <= old_id <= MAX_SERVO_ID and 0 <= new_id <= MAX_SERVO_ID):
            raise ValueError(f"IDs must be 0..{MAX_SERVO_ID}, got {old_id} -> {new_id}")
        self.bus.send(write_packet(old_id, Register.ID, bytes((new_id,))))
