"""``rig_log.csv``: the commanded and measured joint angles of a stream, one row per frame.

Columns ``t`` [s], then per joint ``cmd_<name>`` and ``meas_<name>`` [rad]; a measured cell
is empty where the frame was not read back.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import IO

import numpy as np

from fps_qp.results import RIG_LOG_CSV

__all__ = ["LOG_NAME", "RigLog"]

LOG_NAME = RIG_LOG_CSV


class RigLog:
    """``rig_log.csv`` rows as they happen, plus arrays for the plot."""

    def __init__(self, path: Path, names: Sequence[str]) -> None:
        self.path = path
        self.n = len(names)
        self._fh: IO[str] = path.open("w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._fh)
        header = ["t"]
        for name in names:
            header += [f"cmd_{name}", f"meas_{name}"]
        self._writer.writerow(header)
        self.t: list[float] = []
        self.cmd: list[np.ndarray] = []
        self.meas: list[np.ndarray] = []

    def row(self, t: float, cmd: np.ndarray, meas: np.ndarray | None) -> None:
        """One row: time [s], commanded angles [rad], measured angles [rad] (None: not read)."""
        cells = [f"{t:.6f}"]
        for j in range(self.n):
            cells.append(f"{cmd[j]:.6f}")
            cells.append("" if meas is None else f"{meas[j]:.6f}")
        self._writer.writerow(cells)
        self.t.append(t)
        self.cmd.append(np.array(cmd, dtype=float))
        self.meas.append(np.full(self.n, np.nan) if meas is None else np.array(meas, dtype=float))

    def close(self) -> None:
        self._fh.flush()
        self._fh.close()

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t, commanded, measured)`` of the rows so far: shapes (k,), (k, n), (k, n); NaN where not read."""
        if not self.t:
            empty = np.zeros((0, self.n))
            return np.zeros(0), empty, empty.copy()
        return np.array(self.t), np.vstack(self.cmd), np.vstack(self.meas)
