"""Commanded against measured joint angles (the paper's Fig. 10), as a PNG.

Built like every figure of fps-qp (:mod:`fps_qp.plots.style`): matplotlib's object API
without pyplot, imported only when the figure is drawn, so that neither importing this module
nor drawing switches the process-wide pyplot backend.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..plots.style import new_figure, save

__all__ = ["plot_commanded_vs_measured"]


def plot_commanded_vs_measured(
    t: np.ndarray,
    commanded: np.ndarray,
    measured: np.ndarray,
    joint_names: Sequence[str],
    path: str | Path,
    title: str = "",
) -> Path:
    """One panel per joint: commanded line, measured samples.

    Args:
        t: Frame times [s], shape (k,).
        commanded: Commanded joint angles [rad], shape (k, n).
        measured: Measured joint angles [rad], shape (k, n), NaN where not read.
        joint_names: Panel titles, length n.
        path: Output PNG.
        title: Figure title.

    Returns:
        ``path``.
    """
    n = len(joint_names)
    fig = new_figure(8.0, 1.8 * max(n, 1) + 0.8)
    axes = fig.subplots(max(n, 1), 1, sharex=True, squeeze=False)[:, 0]
    cmd_deg = np.degrees(commanded)
    meas_deg = np.degrees(measured)
    for j, ax in enumerate(axes[:n]):
        ax.plot(t, cmd_deg[:, j], color="C0", lw=1.5, label="commanded")
        have = np.isfinite(meas_deg[:, j])
        if have.any():
            ax.plot(t[have], meas_deg[have, j], color="C3", lw=0.8, marker=".", ms=3,
                    label="measured")
        ax.set_ylabel(f"{joint_names[j]} [deg]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or "AX-12 rig: commanded vs measured joint angles")
    return save(fig, path, dpi=100)
