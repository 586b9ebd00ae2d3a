"""Rig-specific refinements of the errors in :mod:`fps_qp.errors`.

They subclass the package's :class:`~fps_qp.errors.CommError` and
:class:`~fps_qp.errors.FpsQpError`, so callers that catch those keep working; the
refinements only let the player say *why* the bus failed.
"""

from __future__ import annotations

from pathlib import Path

from fps_qp.errors import CommError, FpsQpError

__all__ = [
    "PacketError",
    "ChecksumError",
    "NoStatusError",
    "PortError",
    "IdInUseError",
    "TrajectoryError",
    "RigLogError",
]


class PacketError(CommError):
    """Bytes that are not a well-formed Protocol 1.0 packet (framing, length)."""


class ChecksumError(PacketError):
    """A packet arrived whose checksum does not match its contents.

    Attributes:
        raw: The bytes of the damaged packet, as framed by the parser.
    """

    def __init__(self, raw: bytes, detail: str = "") -> None:
        self.raw = bytes(raw)
        hex_bytes = " ".join(f"{b:02X}" for b in self.raw)
        extra = f" ({detail})" if detail else ""
        super().__init__(f"bad checksum in status packet [{hex_bytes}]{extra}")


class NoStatusError(CommError):
    """A servo did not answer within the timeout, after every retry.

    Attributes:
        servo_id: The servo that stayed silent.
        attempts: How many times the instruction was sent.
    """

    def __init__(self, servo_id: int, attempts: int, detail: str = "") -> None:
        self.servo_id = servo_id
        self.attempts = attempts
        extra = f" {detail}" if detail else ""
        super().__init__(
            f"no status packet from servo {servo_id} after {attempts} attempt(s){extra}"
        )


class PortError(CommError):
    """The serial port does not open (missing device, permissions, busy)."""


class IdInUseError(FpsQpError):
    """``rig set-id`` refused: the new ID already answers on the bus."""


class TrajectoryError(FpsQpError):
    """``trajectory.csv`` is missing or malformed.

    Attributes:
        file: The trajectory file.
        why: What is wrong, in words.
    """

    def __init__(self, file: str | Path, why: str) -> None:
        self.file = str(file)
        self.why = why
        super().__init__(f"{self.file}: {why}")


class RigLogError(FpsQpError):
    """``rig_log.csv`` cannot be created or written (a read-only or full file system).

    Attributes:
        file: The log file.
        why: What the operating system said.
    """

    def __init__(self, file: str | Path, err: OSError) -> None:
        self.file = str(file)
        self.why = err.strerror or str(err)
        super().__init__(f"cannot write {self.file}: {self.why}")
