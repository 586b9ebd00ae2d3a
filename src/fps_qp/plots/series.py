"""Time series of a run: joint angles (the paper's Fig. 10) and the end-effector error (Fig. 11).

* :func:`joint_angles_figure`: each joint's angle against time, in degrees, with the joint
  limits when every joint shares them;
* :func:`tip_error_figure`: the tip's distance to its goal (and to the current waypoint)
  against time with the tolerance, the orientation error of a pose on a twin axis, and,
  for a run with an FPS scheduler, the weight scale below (:class:`ScaleTrace`).

Inputs are in seconds, metres and radians; the figures show millimetres and degrees. Series
longer than 20,000 samples are decimated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from .style import colormap, decimate, new_figure, save

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["joint_angles_figure", "tip_error_figure", "ScaleTrace"]


@dataclass(frozen=True)
class ScaleTrace:
    """The FPS weight scale over a run (Alg. 5), for the panel under the error.

    Attributes:
        time_s: When the scale changed [s], shape (c,); the scale is 1 before the first.
        scale: The scale from then on, shape (c,).
        bounds: ``(scale_min, scale_max)``: dotted lines.
        note: What the scale multiplies and the scheduler's settings: the panel's title.
        rule: The direction of the configured rule (``literal rule: down when slow, up when
            fast``): the legend of the scale, so that a reader knows which way it moves.
    """

    time_s: np.ndarray
    scale: np.ndarray
    bounds: tuple[float, float]
    note: str = ""
    rule: str = ""


def joint_angles_figure(time_s: np.ndarray, q_rad: np.ndarray, joint_names: Sequence[str], *,
                        lower_rad: np.ndarray | None = None, upper_rad: np.ndarray | None = None,
                        title: str | None = None, out: str | Path | None = None) -> Figure:
    """Joint angles against time: one line per joint (a colour bar past 8 joints).

    Args:
        time_s: Times [s], shape (t,).
        q_rad: Joint angles [rad], shape (t, n).
        joint_names: The legend's names, length n.
        lower_rad, upper_rad: Joint limits [rad], shape (n,): drawn when every joint has
            the same finite limits.
        title: Title of the figure.
        out: Where to write the PNG; None: do not write.
    """
    from matplotlib import cm
    from matplotlib.colors import Normalize

    t = _times(time_s)
    q = np.asarray(q_rad, dtype=float)
    if q.ndim != 2 or q.shape != (t.size, len(joint_names)):
        raise ValueError(f"q_rad must have shape ({t.size}, {len(joint_names)}), got {q.shape}")
    fig = new_figure(8, 4.6)
    ax = fig.add_subplot()
    s = decimate(t.size)
    n = q.shape[1]
    cmap = colormap("viridis")
    for j in range(n):
        line = ax.plot(t[s], np.degrees(q[s, j]), lw=1.3, color=cmap(j / max(n - 1, 1)),
                       label=joint_names[j] if n <= 8 else None)[0]
        line.set_gid("joint")
    if lower_rad is not None and upper_rad is not None:
        lo, hi = np.degrees(lower_rad), np.degrees(upper_rad)
        if np.all(np.isfinite(lo)) and np.ptp(lo) == 0 and np.ptp(hi) == 0:
            for v in (lo[0], hi[0]):
                ax.axhline(v, color="tab:red", ls=":", lw=1)
            ax.plot([], [], color="tab:red", ls=":", label=f"joint limits +/-{hi[0]:g} deg")
    if n > 8:
        bar = fig.colorbar(cm.ScalarMappable(Normalize(1, n), cmap), ax=ax, label="joint number (base = 1)")
        bar.set_ticks(sorted({1, *range(5, n + 1, 5), n}))  # whole joint numbers only
    ax.set_xlabel("time t [s] (iteration x dt)")
    ax.set_ylabel("joint angle [deg]")
    ax.set_title(title or "Joint angles (degrees on the axis; radians inside)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncols=3 if n > 3 else 1, loc="best")
    ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1)
    if out is not None:
        save(fig, out)
    return fig


def tip_error_figure(time_s: np.ndarray, position_error_m: np.ndarray,
                     orientation_error_rad: np.ndarray | None = None, tolerance_m: float | None = None,
                     out: str | Path | None = None, *, title: str | None = None,
                     orientation_tolerance_rad: float | None = None, log: bool | None = None,
                     waypoint_error_m: np.ndarray | None = None, fps: ScaleTrace | None = None) -> Figure:
    """End-effector error against time: position [mm], orientation [deg] on a twin axis.

    Args:
        time_s: Times [s], shape (t,).
        position_error_m: Distance of the tip from its goal [m], shape (t,).
        orientation_error_rad: Angle between the end-effector's orientation and its goal
            [rad], shape (t,), or None.
        tolerance_m: Position tolerance [m]: a dashed red line.
        out: Where to write the PNG; None: do not write.
        title: Title of the figure.
        orientation_tolerance_rad: Orientation tolerance [rad]: a dotted orange line.
        log: Log scale on the error axes; None: when the errors span more than a factor of 20
            (zeros are then not drawn: they have no place on a log axis).
        waypoint_error_m: Distance of the tip from the waypoint it tracks [m], shape (t,),
            or None; NaN where not drawn.
        fps: The FPS weight scale: a panel under the error.

    Returns:
        The :class:`matplotlib.figure.Figure`.

    Raises:
        ValueError: Series of different lengths or not one-dimensional.
    """
    t = _times(time_s)
    pos = _series("position_error_m", position_error_m, t.size) * 1000
    waypoint = _series("waypoint_error_m", waypoint_error_m, t.size) * 1000 if waypoint_error_m is not None else None
    ori = (np.degrees(_series("orientation_error_rad", orientation_error_rad, t.size))
           if orientation_error_rad is not None else None)
    fig = new_figure(8, 5.6 if fps is not None else 4.4)
    axes = fig.subplots(2 if fps is not None else 1, 1, sharex=True, squeeze=False,
                        height_ratios=[3, 1] if fps is not None else None)[:, 0]
    ax = axes[0]
    s = decimate(t.size)
    pos_log = _use_log(pos) if log is None else log
    handles = []
    if waypoint is not None:
        handles.append(_error_line(ax, t[s], waypoint[s], pos_log, "tab:blue", "distance to the current waypoint",
                                   "waypoint-error", lw=1.0))
    handles.append(_error_line(ax, t[s], pos[s], pos_log, "tab:purple", "distance to the goal" +
                               (" (left axis)" if ori is not None else ""), "position-error"))
    if tolerance_m is not None:
        handles.append(_level(ax, tolerance_m * 1000, "tab:red", "--", f"position tolerance {tolerance_m * 1000:g} mm",
                              "tolerance"))
    _scale(ax, pos_log)
    ax.set_ylabel("tip error [mm]" + (" (log scale)" if pos_log else ""))
    ax.grid(alpha=0.3, which="both")
    if fps is not None:
        _scale_panel(axes[1], t, fps)
    if ori is not None:
        bx = ax.twinx()
        ori_log = _use_log(ori) if log is None else log
        handles.append(_error_line(bx, t[s], ori[s], ori_log, "tab:orange", "orientation error (right axis)",
                                   "orientation-error", lw=1.3))
        if orientation_tolerance_rad is not None:
            tol_deg = math.degrees(orientation_tolerance_rad)
            handles.append(_level(bx, tol_deg, "tab:orange", ":", f"orientation tolerance {tol_deg:g} deg",
                                  "orientation-tolerance"))
        _scale(bx, ori_log)
        bx.set_ylabel("orientation error [deg]" + (" (log scale)" if ori_log else ""), color="tab:orange")
        bx.tick_params(axis="y", colors="tab:orange")
    ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1)
    ax.legend(handles, [h.get_label() for h in handles], fontsize=8, loc="upper right", framealpha=0.9)
    ax.set_title(title or "End-effector error", fontsize=10)
    axes[-1].set_xlabel("time t [s] (iteration x dt)")
    if out is not None:
        save(fig, out)
    return fig


def _error_line(ax, t: np.ndarray, values: np.ndarray, log: bool, color: str, label: str, gid: str,
                lw: float = 1.6):
    """One error series; on a log axis its zeros are left out (NaN)."""
    line = ax.plot(t, np.where(values > 0, values, np.nan) if log else values, color=color, lw=lw, label=label)[0]
    line.set_gid(gid)
    return line


def _level(ax, value: float, color: str, ls: str, label: str, gid: str):
    """A horizontal line at a tolerance."""
    line = ax.axhline(value, color=color, ls=ls, lw=1, label=label)
    line.set_gid(gid)
    return line


def _scale(ax, log: bool) -> None:
    if log:
        ax.set_yscale("log")
    else:
        ax.set_ylim(bottom=0)


def _scale_panel(ax, t: np.ndarray, fps: ScaleTrace) -> None:
    """The FPS scale as a step line from 1, with its bounds dotted, on a log axis."""
    change_t, scale = np.asarray(fps.time_s, dtype=float), np.asarray(fps.scale, dtype=float)
    times = np.concatenate([[t[0]], change_t, [t[-1]]])
    scales = np.concatenate([[1.0], scale, [scale[-1] if scale.size else 1.0]])
    line = ax.step(times, scales, where="post", color="tab:green",
                   label="FPS scale" + (f" ({fps.rule})" if fps.rule else ""))[0]
    line.set_gid("fps-scale")
    low, high = fps.bounds
    for bound in (low, high):
        ax.axhline(bound, color="0.5", ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_ylim(low / 1.5, high * 1.5)
    ax.set_ylabel("FPS scale (log)")
    ax.set_title(fps.note, fontsize=9)
    ax.legend(handles=[line], fontsize=8, loc="best", framealpha=0.9)
    ax.grid(alpha=0.3)


def _times(time_s: Any) -> np.ndarray:
    t = np.asarray(time_s, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"time_s must be a non-empty 1-D array, got shape {t.shape}")
    return t


def _series(name: str, value: Any, length: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1 or arr.size != length:
        raise ValueError(f"{name} must have shape ({length},) like time_s, got shape {arr.shape}")
    return arr


def _use_log(values: np.ndarray) -> bool:
    positive = values[np.isfinite(values) & (values > 0)]
    return positive.size > 1 and float(positive.max()) > 20 * float(positive.min())
