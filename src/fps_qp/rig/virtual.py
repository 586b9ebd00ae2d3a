"""A virtual chain of AX-12 servos behind a pseudo-terminal, for tests and rehearsals.

:class:`VirtualRig` opens a pty pair (``os.openpty``, both ends in raw mode) and serves the
master end from a background thread. Point pyserial (or ``fps-qp play --port``) at
:attr:`VirtualRig.device_path`. Each servo has a control table; a position moves toward its
goal at the moving speed in real time (computed from the clock whenever a packet arrives);
status packets follow the status return level and the return delay time. A host packet
with a bad checksum is answered with the CHECKSUM bit, an unknown instruction with the
INSTRUCTION bit, a value out of range with the RANGE bit.

The rig reads the bit rate the host set on the pty (``TCGETS2`` on Linux) and a servo only
hears packets sent at its own rate, as on a real bus; ``rig scan`` relies on it.

Injected faults:

- ``missing_ids``: IDs that stay silent (the servo is not on the bus).
- ``corrupt_after=N``: the first reply sent after N packets were received has a damaged
  checksum byte (once).
- ``overload_after=N``: after N packets were received, servo ``overload_id`` reports the
  OVERLOAD bit in every status and drops its torque, like the AX-12's alarm shutdown.
- ``drop_after=N`` (with ``drop_count=M``): the first M replies due after N received
  packets are not sent (lost status packets).

Every packet received (valid or not) is kept in :attr:`VirtualRig.received`, and every
reply in :attr:`VirtualRig.replies`.
"""

from __future__ import annotations

import array
import fcntl
import os
import select
import struct
import termios
import threading
import time
import tty
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from fps_qp.errors import ServoErrorBits
from fps_qp.rig.config import baud_register_value
from fps_qp.rig.protocol import MAX_SERVO_ID, Frame, Register, StreamParser
from fps_qp.rig.servo_model import VirtualServo, execute, factory_table
from fps_qp.rig.units import TICK_CENTRE

__all__ = ["VirtualRig", "VirtualServo", "Reply", "host_baud_rate"]

_TCGETS2 = 0x802C542A  # Linux x86/arm: _IOR('T', 0x2A, struct termios2)


def host_baud_rate(fd: int) -> int | None:
    """The bit rate [bit/s] configured on a tty (None if it cannot be told)."""
    try:
        buf = array.array("B", bytes(44))
        fcntl.ioctl(fd, _TCGETS2, buf, True)
        speed = struct.unpack_from("I", buf, 40)[0]
        if speed:
            return int(speed)
    except OSError:
        pass
    try:
        code = termios.tcgetattr(fd)[5]
    except termios.error:
        return None
    for name in dir(termios):
        if name.startswith("B") and name[1:].isdigit() and getattr(termios, name) == code:
            return int(name[1:])
    return None


@dataclass(frozen=True)
class Reply:
    """A status packet the rig sent.

    Attributes:
        request_index: Index in :attr:`VirtualRig.received` of the packet it answers.
        packet: The bytes sent (after any injected corruption).
        corrupted: Whether a fault damaged it.
    """

    request_index: int
    packet: bytes
    corrupted: bool = False


@dataclass
class _Faults:
    corrupt_after: int | None = None
    overload_after: int | None = None
    overload_id: int | None = None
    drop_after: int | None = None
    drop_count: int = 1
    dropped: int = 0
    corrupted: bool = False
    overloaded: bool = False
    log: list[str] = field(default_factory=list)


class VirtualRig:
    """A chain of virtual AX-12 servos on a pty.

    Args:
        ids: IDs on the chain.
        baud_rate: Rate of every servo [bit/s] (an AX-12 rate).
        missing_ids: IDs to leave off the chain (they never answer).
        corrupt_after: Damage the first reply sent after this many received packets.
        overload_after: Raise OVERLOAD on ``overload_id`` after this many received packets.
        overload_id: The servo that overloads (default: the first present ID).
        drop_after: Swallow replies due after this many received packets.
        drop_count: How many replies to swallow.
        initial_ticks: Start position [ticks], one value or ``id -> ticks``.
        check_baud: Only answer packets sent at the servos' rate.
        clock: Monotonic clock [s].

    Use as a context manager, or call :meth:`start` and :meth:`stop`.
    """

    def __init__(
        self,
        ids: Iterable[int] = (1, 2, 3, 4, 5),
        baud_rate: int = 1_000_000,
        *,
        missing_ids: Iterable[int] = (),
        corrupt_after: int | None = None,
        overload_after: int | None = None,
        overload_id: int | None = None,
        drop_after: int | None = None,
        drop_count: int = 1,
        initial_ticks: int | Mapping[int, int] = TICK_CENTRE,
        check_baud: bool = True,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if baud_register_value(baud_rate) is None:
            raise ValueError(f"{baud_rate} bit/s is not an AX-12 rate")
        missing = set(missing_ids)
        chain = [i for i in ids if i not in missing]
        for servo_id in chain:
            if not 0 <= servo_id <= MAX_SERVO_ID:
                raise ValueError(f"servo ID must be 0..{MAX_SERVO_ID}, got {servo_id}")
        self._clock = clock
        now = clock()
        self._servos: list[VirtualServo] = []
        for servo_id in chain:
            if isinstance(initial_ticks, Mapping):
                ticks = int(initial_ticks.get(servo_id, TICK_CENTRE))
            else:
                ticks = int(initial_ticks)
            table = factory_table(servo_id, baud_rate, ticks)
            self._servos.append(VirtualServo(table, float(ticks), now))
        if overload_id is None and chain:
            overload_id = chain[0]
        self._faults = _Faults(corrupt_after, overload_after, overload_id, drop_after, drop_count)
        self.check_baud = check_baud
        self._lock = threading.Lock()
        self._received: list[bytes] = []
        self._received_baud: list[int | None] = []
        self._replies: list[Reply] = []
        self._thread: threading.Thread | None = None
        self._idle = threading.Event()
        self._master = self._slave = -1
        self._wake_r = self._wake_w = -1
        self.device_path = ""

    # --- lifecycle -------------------------------------------------------------------
    def start(self) -> str:
        """Open the pty and start serving; returns the device path (``/dev/pts/N``)."""
        if self._thread is not None:
            return self.device_path
        self._master, self._slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(self._slave)
        self.device_path = os.ttyname(self._slave)
        self._wake_r, self._wake_w = os.pipe()
        self._thread = threading.Thread(target=self._serve, name="virtual-ax12", daemon=True)
        self._thread.start()
        return self.device_path

    def stop(self) -> None:
        """Stop serving and close the pty (idempotent)."""
        if self._thread is None:
            return
        os.write(self._wake_w, b"x")
        self._thread.join(timeout=2.0)
        self._thread = None
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = self._wake_r = self._wake_w = -1

    def __enter__(self) -> VirtualRig:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- inspection ------------------------------------------------------------------
    @property
    def received(self) -> list[bytes]:
        """Every packet received so far, as framed (bad checksums included)."""
        with self._lock:
            return list(self._received)

    @property
    def replies(self) -> list[Reply]:
        """Every status packet sent so far."""
        with self._lock:
            return list(self._replies)

    @property
    def fault_log(self) -> list[str]:
        """What the injected faults did, in order."""
        with self._lock:
            return list(self._faults.log)

    @property
    def ids(self) -> list[int]:
        """IDs currently on the chain (they change with ``set-id``)."""
        with self._lock:
            return [s.servo_id for s in self._servos]

    def drain(self, quiet_s: float = 0.005, timeout_s: float = 2.0, packets: int = 0) -> bool:
        """Wait until every byte the host wrote has been handled.

        Returns True once the server has been idle with nothing to read for ``quiet_s``
        [s] (the kernel hands pty data over asynchronously, hence the quiet period) and,
        when the caller knows how many it sent, has received at least ``packets`` packets
        (a loaded machine may hand data over later than the quiet period); False after
        ``timeout_s`` [s].
        """
        deadline = time.perf_counter() + timeout_s
        quiet_since: float | None = None
        while time.perf_counter() < deadline:
            readable = self._master >= 0 and bool(select.select([self._master], [], [], 0)[0])
            with self._lock:
                short = len(self._received) < packets
            if self._idle.is_set() and not readable and not short:
                now = time.perf_counter()
                quiet_since = now if quiet_since is None else quiet_since
                if now - quiet_since >= quiet_s:
                    return True
            else:
                quiet_since = None
            time.sleep(0.0005)
        return False

    def clear_log(self) -> None:
        """Forget received packets and replies; packet indices (fault triggers) restart at 0."""
        with self._lock:
            self._received.clear()
            self._received_baud.clear()
            self._replies.clear()

    def present_ticks(self, servo_id: int) -> int:
        """Present position [ticks] of a servo, now."""
        with self._lock:
            servo = self._find(servo_id)
            if servo is None:
                raise KeyError(servo_id)
            servo.advance(self._clock())
            return servo.word(Register.PRESENT_POSITION)

    def register(self, servo_id: int, address: int, length: int = 1) -> int:
        """A register of a servo (little-endian for ``length`` 2)."""
        with self._lock:
            servo = self._find(servo_id)
            if servo is None:
                raise KeyError(servo_id)
            servo.advance(self._clock())
            return int.from_bytes(servo.table[address:address + length], "little")

    # --- serving ---------------------------------------------------------------------
    def _find(self, servo_id: int) -> VirtualServo | None:
        for servo in self._servos:
            if servo.servo_id == servo_id:
                return servo
        return None

    def _serve(self) -> None:
        parser = StreamParser()
        while True:
            self._idle.set()
            try:
                ready, _, _ = select.select([self._master, self._wake_r], [], [])
            except (OSError, ValueError):
                return
            self._idle.clear()
            if self._wake_r in ready:
                return
            try:
                data = os.read(self._master, 4096)
            except OSError:
                return
            if not data:
                return
            baud = host_baud_rate(self._slave) if self.check_baud else None
            for frame in parser.feed(data):
                for packet in self._handle(frame, baud):
                    try:
                        os.write(self._master, packet)
                    except OSError:
                        return

    def _handle(self, frame: Frame, baud: int | None) -> list[bytes]:
        with self._lock:
            index = len(self._received)
            self._received.append(frame.raw)
            self._received_baud.append(baud)
            now = self._clock()
            for servo in self._servos:
                servo.advance(now)
            faults = self._faults
            if (faults.overload_after is not None and not faults.overloaded
                    and index >= faults.overload_after):
                victim = self._find(faults.overload_id) if faults.overload_id is not None else None
                if victim is not None:
                    faults.overloaded = True
                    victim.latched_error |= ServoErrorBits.OVERLOAD
                    victim.table[Register.TORQUE_ENABLE] = 0  # alarm shutdown
                    faults.log.append(f"overload on servo {faults.overload_id} at packet {index}")
            hearing = [s for s in self._servos
                       if baud is None or abs(baud - s.baud_rate) / s.baud_rate <= 0.03]
            replies = execute(frame, hearing)
            out: list[bytes] = []
            kept: list[tuple[VirtualServo, bytes]] = []
            for servo, packet in replies:
                if (faults.drop_after is not None and index >= faults.drop_after
                        and faults.dropped < faults.drop_count):
                    faults.dropped += 1
                    faults.log.append(f"dropped reply to packet {index}")
                    continue
                kept.append((servo, packet))
            replies = kept
            for servo, packet in replies:
                corrupted = False
                if (faults.corrupt_after is not None and not faults.corrupted
                        and index >= faults.corrupt_after):
                    faults.corrupted = corrupted = True
                    packet = packet[:-1] + bytes((packet[-1] ^ 0xFF,))
                    faults.log.append(f"corrupted reply to packet {index}")
                self._replies.append(Reply(index, packet, corrupted))
                out.append(packet)
            if replies:
                delay = 2e-6 * replies[0][0].table[Register.RETURN_DELAY_TIME]
                if delay > 0:
                    time.sleep(delay)  # held under the lock: the bus is busy meanwhile
            return out
