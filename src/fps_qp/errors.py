"""The exceptions of fps-qp.

Everything the library raises on purpose derives from :class:`FpsQpError`; the CLI turns
it into exit code 2 and one line on stderr. Anything else escaping is a bug.
"""

from __future__ import annotations

import enum
from pathlib import Path

__all__ = [
    "FpsQpError",
    "ConfigError",
    "UrdfError",
    "NoSolutionFound",
    "PlanningError",
    "PlannerStalled",
    "NoPathFound",
    "CommError",
    "ServoError",
    "ServoErrorBits",
]


class FpsQpError(Exception):
    """Base class of every error fps-qp raises on purpose."""


class ConfigError(FpsQpError):
    """A configuration value is missing, of the wrong type or out of range.

    Attributes:
        key: Dotted key of the offending value (``controller.tolerance``), or "" for the file.
        file: The file the value came from, if any.
        why: What is wrong, in words.
    """

    def __init__(self, key: str, why: str, file: str | Path | None = None) -> None:
        self.key = key
        self.why = why
        self.file = None if file is None else str(file)
        where = f"{self.file}: " if self.file else ""
        what = f"{key}: " if key else ""
        super().__init__(f"{where}{what}{why}")


class UrdfError(FpsQpError):
    """A URDF does not load, or lacks what fps-qp needs (a tip frame, a serial chain)."""


class NoSolutionFound(FpsQpError):
    """A QP backend returned no solution, or raised.

    Attributes:
        solver: The qpsolvers backend name.
        detail: What the backend said.
    """

    def __init__(self, solver: str, detail: str) -> None:
        self.solver = solver
        self.detail = detail
        who = "the closed form (Eq. 22)" if solver == "closed-form" else f"QP solver {solver!r}"
        super().__init__(f"{who} found no solution: {detail}")


class PlanningError(FpsQpError):
    """The planner could not produce a path. ``reason_code`` is the result-file code."""

    reason_code = "no_path"


class PlannerStalled(PlanningError):
    """Greedy descent (Alg. 2) stopped in a local minimum or revisited a cell."""

    reason_code = "planner_stalled"


class NoPathFound(PlanningError):
    """No collision-free path exists on the grid between start and goal."""

    reason_code = "no_path"


class CommError(FpsQpError):
    """Serial communication with the servo bus failed (timeout, bad checksum, no port)."""


class ServoErrorBits(enum.IntFlag):
    """The AX-12 status packet's error byte (Protocol 1.0)."""

    INPUT_VOLTAGE = 0x01
    ANGLE_LIMIT = 0x02
    OVERHEATING = 0x04
    RANGE = 0x08
    CHECKSUM = 0x10
    OVERLOAD = 0x20
    INSTRUCTION = 0x40


class ServoError(FpsQpError):
    """A servo answered with error bits set.

    Attributes:
        servo_id: The servo's bus ID.
        bits: The decoded error byte.
    """

    def __init__(self, servo_id: int, bits: ServoErrorBits) -> None:
        self.servo_id = servo_id
        self.bits = ServoErrorBits(bits)
        names = ", ".join(b.name.lower() for b in ServoErrorBits if b in self.bits) or "none"
        super().__init__(f"servo {servo_id} reports error bits 0x{int(bits):02X} ({names})")
