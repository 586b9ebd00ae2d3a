"""``rig_log.csv``: the commanded and measured joint angles of a stream, one row per frame.

Columns ``t`` [s], then per joint ``cmd_<name>`` and ``meas_<name>`` [rad]; a measured cell
is empty where the frame was not read back.

The file is opened (and its header written through to the disk) before the player sends
its first packet, so a run directory that cannot be written stops ``play`` before anything
moves. Each row goes to the file as it is logged (unbuffered): whatever ends the process,
the rows logged so far are on disk. A write that fails (a full disk) cuts the file back to
its last whole row and raises :class:`~fps_qp.rig.errors.RigLogError` once; the log then
stays closed.
"""

from __future__ import annotations

import csv
import errno
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import IO

import numpy as np

from fps_qp.results import RIG_LOG_CSV
from fps_qp.rig.errors import RigLogError

__all__ = ["LOG_NAME", "RigLog"]

LOG_NAME = RIG_LOG_CSV


class RigLog:
    """``rig_log.csv`` rows as they happen, plus arrays for the plot.

    Raises:
        RigLogError: The file cannot be created or its header written.
    """

    def __init__(self, path: Path, names: Sequence[str]) -> None:
        self.path = path
        self.n = len(names)
        self.failed: RigLogError | None = None
        try:
            self._fh: IO[bytes] | None = path.open("wb", buffering=0)
        except OSError as err:
            raise RigLogError(path, err) from err
        self._size = 0   # bytes of whole rows in the file
        self._line = io.StringIO()
        self._writer = csv.writer(self._line)
        header = ["t"]
        for name in names:
            header += [f"cmd_{name}", f"meas_{name}"]
        self._write(header)
        if self.failed is not None:
            raise self.failed
        self.t: list[float] = []
        self.cmd: list[np.ndarray] = []
        self.meas: list[np.ndarray] = []

    def _write(self, cells: list[str]) -> None:
        if self._fh is None:
            return
        self._line.seek(0)
        self._line.truncate()
        self._writer.writerow(cells)
        encoded = self._line.getvalue().encode("utf-8")
        view = memoryview(encoded)
        try:
            while view:
                written = self._fh.write(view)
                if not written:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                view = view[written:]
        except OSError as err:
            self.failed = RigLogError(self.path, err)
            try:
                self._fh.truncate(self._size)   # no half row at the end
            except OSError:
                pass
            self._close_quietly()
            return
        self._size += len(encoded)

    def row(self, t: float, cmd: np.ndarray, meas: np.ndarray | None) -> None:
        """One row: time [s], commanded angles [rad], measured angles [rad] (None: not read).

        Raises:
            RigLogError: The row could not be written (a full disk); the log is closed.
        """
        cells = [f"{t:.6f}"]
        for j in range(self.n):
            cells.append(f"{cmd[j]:.6f}")
            cells.append("" if meas is None else f"{meas[j]:.6f}")
        self.t.append(t)
        self.cmd.append(np.array(cmd, dtype=float))
        self.meas.append(np.full(self.n, np.nan) if meas is None else np.array(meas, dtype=float))
        had_failed = self.failed is not None
        self._write(cells)
        if self.failed is not None and not had_failed:
            raise self.failed

    def finish(self, last: tuple[float, np.ndarray] | None = None) -> RigLogError | None:
        """Write ``last`` (a frame sent but not logged: time, commanded) and close; never raises.

        Returns:
            The write error, if the log could not be written in full.
        """
        if last is not None and self._fh is not None:
            try:
                self.row(*last, None)
            except RigLogError:
                pass
        if self._fh is not None:
            try:
                self._fh.close()
            except OSError as err:
                self.failed = self.failed or RigLogError(self.path, err)
            self._fh = None
        return self.failed

    def close(self) -> None:
        """Close the log.

        Raises:
            RigLogError: The last rows could not be written.
        """
        error = self.finish()
        if error is not None:
            raise error

    def discard(self) -> None:
        """Close and remove the file: nothing was streamed (the preparation failed)."""
        self.finish()
        try:
            self.path.unlink()
        except OSError:
            pass

    def _close_quietly(self) -> None:
        fh, self._fh = self._fh, None
        if fh is not None:
            try:
                fh.close()
            except OSError:
                pass

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t, commanded, measured)`` of the rows so far: shapes (k,), (k, n), (k, n); NaN where not read."""
        if not self.t:
            empty = np.zeros((0, self.n))
            return np.zeros(0), empty, empty.copy()
        return np.array(self.t), np.vstack(self.cmd), np.vstack(self.meas)
