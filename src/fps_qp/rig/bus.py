"""The servo bus as the host sees it: send a packet, wait for one status packet.

Two implementations of the :class:`Bus` protocol:

- :class:`SerialBus` wraps a pyserial port. A request clears stale input, writes the
  instruction and frames the reply with :class:`~fps_qp.rig.protocol.StreamParser`; a lost
  reply is re-sent ``retries`` times, a damaged one (bad checksum) fails at once. USB
  adapters (U2D2, USB2Dynamixel) do not echo what the host sends; a half-duplex adapter
  that does is tolerated, since the first frame identical to the sent packet is skipped.
- :class:`HexDumpBus` (``--dry-run``) writes every packet as one hex line to a file and
  answers nothing: requests return None.
"""

from __future__ import annotations

import time
from typing import IO, Protocol, runtime_checkable

import serial

from fps_qp.errors import CommError
from fps_qp.rig.errors import ChecksumError, NoStatusError, PacketError, PortError
from fps_qp.rig.protocol import StatusPacket, StreamParser, decode_error, to_hex

__all__ = ["Bus", "SerialBus", "HexDumpBus", "SerialLike"]


@runtime_checkable
class Bus(Protocol):
    """What the driver needs from a bus."""

    def send(self, packet: bytes) -> None:
        """Send a packet that no servo answers (broadcast, SYNC WRITE)."""

    def request(self, packet: bytes, servo_id: int, n_params: int = 0,
                retries: int | None = None) -> StatusPacket | None:
        """Send a packet and return ``servo_id``'s status (None when nothing listens)."""

    def close(self) -> None:
        """Release the port or file."""


class SerialLike(Protocol):
    """The part of :class:`serial.Serial` the bus uses (lets tests pass a fake port)."""

    baudrate: int

    def write(self, data: bytes) -> int | None: ...

    def read(self, size: int = 1) -> bytes: ...

    def reset_input_buffer(self) -> None: ...

    def close(self) -> None: ...

    @property
    def in_waiting(self) -> int: ...


class SerialBus:
    """A Protocol 1.0 bus behind a serial port.

    Args:
        port: An open pyserial port (or anything :class:`SerialLike`), whose ``timeout``
            is the per-read timeout.
        timeout_s: Time to wait for a status packet [s]; because pyserial's timeout applies
            per read call, a status is given up after at most about twice this.
        retries: How many times a request whose reply is lost is re-sent.
        name: Device name for messages.
    """

    def __init__(self, port: SerialLike, *, timeout_s: float = 0.05, retries: int = 3,
                 name: str = "") -> None:
        self._port = port
        self.timeout_s = timeout_s
        self.retries = retries
        self.name = name or getattr(port, "port", "") or "serial port"

    @classmethod
    def open(cls, device: str, baud_rate: int, *, timeout_s: float = 0.05,
             retries: int = 3) -> SerialBus:
        """Open ``device`` at ``baud_rate`` [bit/s], 8N1.

        Raises:
            PortError: The port does not open.
        """
        try:
            port = serial.Serial(device, baud_rate, timeout=timeout_s, write_timeout=1.0)
        except (serial.SerialException, OSError, ValueError) as err:
            raise PortError(
                f"cannot open serial port {device!r} at {baud_rate} bit/s: {err}"
            ) from err
        return cls(port, timeout_s=timeout_s, retries=retries, name=device)

    @property
    def baud_rate(self) -> int:
        """The port's rate [bit/s]; settable (``rig scan`` walks through rates)."""
        return int(self._port.baudrate)

    @baud_rate.setter
    def baud_rate(self, value: int) -> None:
        try:
            self._port.baudrate = value
        except (serial.SerialException, OSError, ValueError) as err:
            raise PortError(f"{self.name}: cannot set {value} bit/s: {err}") from err

    def send(self, packet: bytes) -> None:
        """Write a packet that gets no reply.

        Raises:
            CommError: The write failed.
        """
        try:
            self._port.write(packet)
        except (serial.SerialException, OSError) as err:
            raise CommError(f"{self.name}: write failed: {err}") from err

    def request(self, packet: bytes, servo_id: int, n_params: int = 0,
                retries: int | None = None) -> StatusPacket:
        """Send an instruction and return the addressed servo's status packet.

        Args:
            packet: The instruction packet.
            servo_id: The servo expected to answer.
            n_params: Parameter bytes expected in the status (the READ length, else 0).
            retries: Override of the bus's retry count for this request.

        Returns:
            The status packet; its error bits are the caller's to judge.

        Raises:
            NoStatusError: No reply after ``1 + retries`` attempts.
            ChecksumError: A reply arrived damaged (never retried: the bus is suspect).
            PacketError: A reply of the wrong length arrived.
            CommError: The port failed.
        """
        attempts = 1 + (self.retries if retries is None else retries)
        for _ in range(attempts):
            try:
                self._port.reset_input_buffer()
            except (serial.SerialException, OSError) as err:
                raise CommError(f"{self.name}: {err}") from err
            self.send(packet)
            status = self._read_status(packet, servo_id, n_params)
            if status is not None:
                return status
        raise NoStatusError(servo_id, attempts, f"on {self.name} at {self.baud_rate} bit/s")

    def _read_status(self, sent: bytes, servo_id: int, n_params: int) -> StatusPacket | None:
        parser = StreamParser()
        deadline = time.perf_counter() + self.timeout_s
        want = 6 + n_params
        skipped_echo = False
        first = True
        while first or time.perf_counter() < deadline:
            try:
                size = want - parser.pending if first else max(1, self._port.in_waiting)
                chunk = self._port.read(max(1, size))
            except (serial.SerialException, OSError) as err:
                raise CommError(f"{self.name}: read failed: {err}") from err
            first = False
            if not chunk:
                continue
            for frame in parser.feed(chunk):
                if not frame.checksum_ok:
                    raise ChecksumError(frame.raw, f"expected a reply from servo {servo_id}")
                if frame.raw == sent and not skipped_echo:
                    skipped_echo = True  # our own packet, echoed by a half-duplex adapter
                    continue
                if frame.servo_id != servo_id:
                    continue  # a late reply to an earlier request: not ours
                if len(frame.params) != n_params:
                    raise PacketError(
                        f"servo {servo_id} returned {len(frame.params)} data bytes, "
                        f"expected {n_params}: [{to_hex(frame.raw)}]"
                    )
                return StatusPacket(frame.servo_id, decode_error(frame.code), frame.params)
        return None

    def close(self) -> None:
        """Let pending output drain, then close the port (idempotent)."""
        try:
            flush = getattr(self._port, "flush", None)
            if flush is not None and getattr(self._port, "is_open", True):
                flush()
        except (serial.SerialException, OSError):
            pass
        try:
            self._port.close()
        except (serial.SerialException, OSError):
            pass


class HexDumpBus:
    """A bus that writes packets as hex lines (``FF FF 01 02 01 FB``) and answers nothing.

    Args:
        stream: A text stream; one packet per line is written to it.
    """

    def __init__(self, stream: IO[str]) -> None:
        self._stream = stream
        self.packets: list[bytes] = []

    def send(self, packet: bytes) -> None:
        """Record ``packet``.

        Raises:
            CommError: The dump cannot be written (a full disk).
        """
        self.packets.append(bytes(packet))
        try:
            self._stream.write(to_hex(packet) + "\n")
        except OSError as err:
            raise CommError(f"dry run: cannot write the packet dump: {err.strerror or err}") from err

    def request(self, packet: bytes, servo_id: int, n_params: int = 0,
                retries: int | None = None) -> None:
        """Record ``packet``; there is no reply in a dry run."""
        self.send(packet)
        return None

    def close(self) -> None:
        """Flush the stream (the caller owns and closes it); a failing flush is not raised
        here: the packets already failed to write, or the caller's close reports it."""
        try:
            self._stream.flush()
        except OSError:
            pass
