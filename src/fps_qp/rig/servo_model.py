"""One simulated AX-12: its control table, its motion, and what it does with an instruction.

:func:`execute` runs a host packet on the servos that hear it and returns their status
packets; :class:`~fps_qp.rig.virtual.VirtualRig` puts a chain of them behind a pty.
"""

from __future__ import annotations

from dataclasses import dataclass

from fps_qp.errors import ServoErrorBits
from fps_qp.rig.config import baud_register_value
from fps_qp.rig.protocol import BROADCAST_ID, MAX_SERVO_ID, Frame, Instruction, Register, status_packet
from fps_qp.rig.units import SPEED_TICK_MAX, SPEED_TICK_RAD_S, TICK_MAX, TICK_RAD

__all__ = ["VirtualServo", "execute", "factory_table", "TABLE_SIZE"]

TABLE_SIZE = 50
_READ_ONLY = {0, 1, 2, *range(36, 47)}


def factory_table(servo_id: int, baud_rate: int, ticks: int) -> bytearray:
    """An AX-12's control table as shipped (ID, rate and position aside) [50 bytes]."""
    table = bytearray(TABLE_SIZE)
    table[0:2] = (12).to_bytes(2, "little")  # model number: AX-12
    table[2] = 24  # firmware version
    table[Register.ID] = servo_id
    table[Register.BAUD_RATE] = baud_register_value(baud_rate) or 1
    table[Register.RETURN_DELAY_TIME] = 250  # 500 us, the factory value
    table[6:8] = (0).to_bytes(2, "little")
    table[8:10] = (TICK_MAX).to_bytes(2, "little")
    table[11] = 70  # temperature limit [deg C]
    table[12] = 60  # lowest voltage [0.1 V]
    table[13] = 140  # highest voltage [0.1 V]
    table[14:16] = (1023).to_bytes(2, "little")  # max torque
    table[Register.STATUS_RETURN_LEVEL] = 2
    table[17] = 36  # alarm LED: overheating | overload
    table[Register.ALARM_SHUTDOWN] = 36
    table[26] = table[27] = 1  # compliance margins
    table[28] = table[29] = 32  # compliance slopes
    table[30:32] = ticks.to_bytes(2, "little")
    table[34:36] = (1023).to_bytes(2, "little")
    table[36:38] = ticks.to_bytes(2, "little")
    table[Register.PRESENT_VOLTAGE] = 120
    table[Register.PRESENT_TEMPERATURE] = 32
    table[48:50] = (32).to_bytes(2, "little")
    return table


@dataclass
class VirtualServo:
    """One simulated AX-12.

    Attributes:
        table: The control table (50 bytes).
        position: Continuous position [ticks].
        updated: Clock time of ``position`` [s].
        latched_error: Error bits reported in every status (set by an injected fault).
        pending: A REG_WRITE waiting for ACTION, as (address, data).
    """

    table: bytearray
    position: float
    updated: float
    latched_error: ServoErrorBits = ServoErrorBits(0)
    pending: tuple[int, bytes] | None = None

    @property
    def servo_id(self) -> int:
        """Current ID (the ID register)."""
        return self.table[Register.ID]

    def word(self, address: int) -> int:
        """Two-byte register value."""
        return int.from_bytes(self.table[address:address + 2], "little")

    @property
    def baud_rate(self) -> float:
        """The rate set by the baud register [bit/s]."""
        return 2_000_000 / (self.table[Register.BAUD_RATE] + 1)

    def advance(self, now: float) -> None:
        """Move toward the goal at the moving speed up to time ``now`` [s]."""
        dt = max(0.0, now - self.updated)
        self.updated = now
        goal = float(self.word(Register.GOAL_POSITION))
        speed_reg = self.word(Register.MOVING_SPEED) or SPEED_TICK_MAX
        if self.table[Register.TORQUE_ENABLE]:
            step = speed_reg * SPEED_TICK_RAD_S / TICK_RAD * dt
            gap = goal - self.position
            if abs(gap) <= step:
                self.position = goal
            else:
                self.position += step if gap > 0 else -step
            moving = abs(goal - self.position) > 0.5
        else:
            moving = False
        tick = int(min(TICK_MAX, max(0, round(self.position))))
        self.table[36:38] = tick.to_bytes(2, "little")
        self.table[38:40] = (speed_reg if moving else 0).to_bytes(2, "little")
        self.table[Register.MOVING] = int(moving)

    def status(self, error: ServoErrorBits, data: bytes = b"") -> bytes:
        """A status packet from this servo: ``error`` plus the latched bits, then ``data``."""
        return status_packet(self.servo_id, int(error | self.latched_error), data)

    def run(self, code: int, params: bytes) -> tuple[ServoErrorBits, bytes, int]:
        """Execute one instruction. Returns (error bits, reply data, status level needed)."""
        ok = ServoErrorBits(0)
        if code == Instruction.PING:
            return ok, b"", 0
        if code == Instruction.READ:
            if len(params) != 2:
                return ServoErrorBits.INSTRUCTION, b"", 1
            address, length = params
            if address + length > TABLE_SIZE:
                return ServoErrorBits.RANGE, b"", 1
            return ok, bytes(self.table[address:address + length]), 1
        if code in (Instruction.WRITE, Instruction.REG_WRITE):
            if len(params) < 2:
                return ServoErrorBits.INSTRUCTION, b"", 2
            address, data = params[0], bytes(params[1:])
            if code == Instruction.REG_WRITE:
                self.pending = (address, data)
                self.table[44] = 1
                return ok, b"", 2
            return self.write(address, data), b"", 2
        if code == Instruction.ACTION:
            if self.pending is not None:
                address, data = self.pending
                self.pending = None
                self.table[44] = 0
                self.write(address, data)
            return ok, b"", 2
        if code == Instruction.RESET:
            self.table[:] = factory_table(1, 1_000_000, int(round(self.position)))
            return ok, b"", 2
        return ServoErrorBits.INSTRUCTION, b"", 2

    def write(self, address: int, data: bytes) -> ServoErrorBits:
        """WRITE ``data`` at ``address``, all or nothing: RANGE for a read-only or out-of-range value."""
        end = address + len(data)
        if end > TABLE_SIZE or any(a in _READ_ONLY for a in range(address, end)):
            return ServoErrorBits.RANGE
        new = bytearray(self.table)
        new[address:end] = data
        words = {Register.GOAL_POSITION: TICK_MAX, Register.MOVING_SPEED: SPEED_TICK_MAX,
                 Register.TORQUE_LIMIT: 1023, Register.CW_ANGLE_LIMIT: TICK_MAX,
                 Register.CCW_ANGLE_LIMIT: TICK_MAX}
        for reg, top in words.items():
            if int.from_bytes(new[reg:reg + 2], "little") > top:
                return ServoErrorBits.RANGE
        if new[Register.ID] > MAX_SERVO_ID or new[Register.TORQUE_ENABLE] > 1:
            return ServoErrorBits.RANGE
        if new[Register.BAUD_RATE] == 0 or new[Register.STATUS_RETURN_LEVEL] > 2:
            return ServoErrorBits.RANGE
        if new[Register.TORQUE_ENABLE] and self.latched_error & ServoErrorBits.OVERLOAD:
            new[Register.TORQUE_ENABLE] = 0  # stays off until the overload is cleared
        self.table[:] = new
        return ServoErrorBits(0)


def execute(frame: Frame, hearing: list[VirtualServo]) -> list[tuple[VirtualServo, bytes]]:
    """Run one packet on the servos that hear it; return (servo, status) to send."""
    broadcast = frame.servo_id == BROADCAST_ID
    targets = hearing if broadcast else [s for s in hearing if s.servo_id == frame.servo_id]
    if not targets:
        return []
    if not frame.checksum_ok:
        if broadcast:
            return []
        servo = targets[0]
        return [(servo, servo.status(ServoErrorBits.CHECKSUM))]
    code, params = frame.code, frame.params
    if code == Instruction.SYNC_WRITE:
        if broadcast:
            _sync_write(params, targets)
        return []
    replies: list[tuple[VirtualServo, bytes]] = []
    for servo in targets:
        error, data, level = servo.run(code, params)
        if broadcast:
            continue
        status_level = servo.table[Register.STATUS_RETURN_LEVEL]
        if status_level >= level:
            replies.append((servo, servo.status(error, data)))
    return replies


def _sync_write(params: bytes, servos: list[VirtualServo]) -> None:
    """SYNC WRITE: each listed servo among ``servos`` writes its slice (no status)."""
    if len(params) < 2:
        return
    address, length = params[0], params[1]
    body = params[2:]
    if length == 0 or len(body) % (length + 1):
        return
    by_id = {s.servo_id: s for s in servos}
    for i in range(0, len(body), length + 1):
        servo = by_id.get(body[i])
        if servo is not None:
            servo.write(address, bytes(body[i + 1:i + 1 + length]))
