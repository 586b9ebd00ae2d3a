"""Figures of a run (the paper's Fig. 3-5, 8-11) and bar charts of a comparison.

``fps-qp plot RUN_DIR`` (and ``fps-qp run CONFIG --plots``) writes into the run directory:

* ``potential_field.png``: the planner's field ``U = U_att + U_rep`` (Alg. 1) on a log colour
  scale, the cells the tip may not enter, the obstacles, start, goal and planned path (Fig. 3-5);
* ``arm_snapshots.png``: the arm drawn at instants along its motion over the obstacles, drawn
  to scale with their influence distance ``d0`` dotted (Fig. 8-9);
* ``joint_angles.png``: joint angles against time, in degrees (Fig. 10);
* ``tip_error.png``: the tip's distance to the current waypoint and to the goal against
  time, with the tolerance (Fig. 11), and FPS's weight scale for FPS runs.

The arm is drawn from ``trajectory.csv``'s joint angles through the robot model, so any
arm works. Workspace plots are in millimetres (the paper's unit), equal aspect.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import textwrap
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .errors import FpsQpError

__all__ = ["plot_run", "plot_comparison", "add_subcommands", "RUN_FIGURES", "RUN_FIGURES_3D"]

RUN_FIGURES = ("potential_field.png", "arm_snapshots.png", "joint_angles.png", "tip_error.png")
#: The figures of a 3-D run (position or pose task).
RUN_FIGURES_3D = ("arm_3d.png", "joint_angles.png", "tip_error.png")
_MAX_POINTS = 20000   # time series are decimated to at most this many samples


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        data = [[float(v) for v in row] for row in reader if row]
    return header, np.array(data, dtype=float).reshape(-1, len(header))


class _Run:
    """A run directory's files, read once."""

    def __init__(self, run_dir: Path) -> None:
        from .config import config_from_dict
        from .runner import build_robot, build_scene

        result_path = run_dir / "result.json"
        traj_path = run_dir / "trajectory.csv"
        if not result_path.is_file():
            raise FpsQpError(f"{run_dir}: no result.json (is this a run directory?)")
        if not traj_path.is_file():
            raise FpsQpError(f"{run_dir}: no trajectory.csv (a compare run without --keep-trajectories?)")
        self.dir = run_dir
        self.doc = json.loads(result_path.read_text())
        self.config = config_from_dict(self.doc["config"], None)
        self.robot = build_robot(self.config)
        self.scene = build_scene(self.config)
        header, data = _read_csv(traj_path)
        self.joint_names = list(self.doc["joint_names"])
        cols = {name: i for i, name in enumerate(header)}
        self.t = data[:, cols["t"]]
        self.waypoint = data[:, cols["waypoint"]].astype(int)
        self.q = data[:, [cols[n] for n in self.joint_names]]
        self.task_space = self.doc.get("task_space", "planar")
        position = ["ee_x", "ee_y"] if self.task_space == "planar" else ["ee_x", "ee_y", "ee_z"]
        self.tip = data[:, [cols[c] for c in position]]
        path_file = run_dir / "path.csv"
        # A pose path's quaternion columns are not drawn: keep the position.
        self.path = (_read_csv(path_file)[1][:, :len(position)] if path_file.is_file()
                     else np.zeros((0, len(position))))
        fps_file = run_dir / "fps_weights.csv"
        self.fps = _read_csv(fps_file)[1] if fps_file.is_file() else None
        self.label = (f"{self.doc['method'].upper()} / {self.doc['solver']}, {self.robot.n} links: "
                      f"{self.doc['status']}" + (f" ({self.doc['reason_code']})" if self.doc["reason_code"] else ""))


def _obstacles(ax, scene, influence: bool = True, filled: bool = True) -> None:
    from matplotlib.patches import Circle
    for k, obstacle in enumerate(scene.obstacles):
        cx, cy = obstacle.center * 1000
        r = obstacle.radius * 1000
        ax.add_patch(Circle((cx, cy), r, facecolor="0.45" if filled else "none", edgecolor="black", lw=1.0,
                            zorder=3, label="obstacle" if k == 0 else None))
        if influence and scene.obstacle_influence > 0:
            ax.add_patch(Circle((cx, cy), r + scene.obstacle_influence * 1000, facecolor="none", edgecolor="0.3",
                                lw=0.9, ls=":", zorder=3,
                                label=f"influence d0 = {scene.obstacle_influence * 1000:g} mm" if k == 0 else None))


def _start_goal(ax, start: np.ndarray, goal: np.ndarray) -> None:
    ax.plot(*(start * 1000), "o", color="tab:green", ms=8, mec="black", zorder=6, label="start")
    ax.plot(*(goal * 1000), "*", color="gold", ms=15, mec="black", zorder=6, label="goal")


def _plot_field(run: _Run, out: Path) -> None:
    import dataclasses

    from matplotlib.colors import LogNorm

    from .planning import plan_field

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.2, 6.4), layout="constrained")
    settings = run.config.planner
    if settings.max_reach is None:
        settings = dataclasses.replace(settings, max_reach=run.robot.reach)
    start = run.tip[0]
    goal = np.asarray(run.config.scene.goal, dtype=float)
    try:
        field = plan_field(start, goal, run.scene.obstacles, settings)
    except (FpsQpError, ValueError) as err:
        field = None
        ax.text(0.5, 0.5, f"no field: {err}", transform=ax.transAxes, ha="center", wrap=True)
    if field is not None:
        u = np.array(field.potential, dtype=float)
        finite = u[np.isfinite(u) & (u > 0)]
        vmin = max(float(np.percentile(finite, 0.5)), 1e-4)
        vmax = float(np.percentile(finite, 99.5))
        shown = np.where(np.isfinite(u), np.clip(u, vmin, vmax), vmax)
        mesh = ax.pcolormesh(field.x * 1000, field.y * 1000, shown.T, norm=LogNorm(vmin, vmax), cmap="viridis",
                             shading="nearest", rasterized=True)
        fig.colorbar(mesh, ax=ax, shrink=0.85,
                     label="U = U_att + U_rep (dimensionless; log scale, clipped to its 0.5-99.5 % range)")
        blocked = np.ma.masked_where(~np.asarray(field.blocked).T, np.ones(field.grid.shape).T)
        ax.pcolormesh(field.x * 1000, field.y * 1000, blocked, cmap="Greys", vmin=0, vmax=1.6, alpha=0.45,
                      shading="nearest", rasterized=True)
        ax.plot([], [], "s", color="0.7", alpha=0.8, label=f"blocked (clearance {settings.clearance * 1000:g} mm, "
                "outside reach)")
    _obstacles(ax, run.scene, influence=False)
    if len(run.path):
        ax.plot(run.path[:, 0] * 1000, run.path[:, 1] * 1000, color="white", lw=2.2, zorder=4)
        ax.plot(run.path[:, 0] * 1000, run.path[:, 1] * 1000, color="tab:red", lw=1.2, zorder=5,
                label=f"planned path ({settings.algorithm}, {len(run.path)} waypoints)")
    _start_goal(ax, start, goal)
    ax.set_aspect("equal")
    ax.use_sticky_edges = False  # pcolormesh pins the limits to the grid edge, where the
    ax.margins(0.03)             # stretched start lies: leave room to draw its marker whole
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"Potential field and planned tip path\n{run.label}", fontsize=10)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _snapshot_indices(n: int, count: int = 8) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(count, n)).round().astype(int))


def _plot_arm(run: _Run, out: Path) -> None:
    from matplotlib import cm
    from matplotlib.colors import Normalize

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.6, 6.4), layout="constrained")
    _obstacles(ax, run.scene)
    from matplotlib.colors import ListedColormap

    ax.plot(run.tip[:, 0] * 1000, run.tip[:, 1] * 1000, color="0.25", lw=0.8, zorder=2, label="tip trace")
    if len(run.path):
        ax.plot(run.path[:, 0] * 1000, run.path[:, 1] * 1000, "--", color="tab:red", lw=1.2, zorder=6,
                label="planned path")
    picks = _snapshot_indices(len(run.t))
    norm = Normalize(run.t[0], max(run.t[-1], run.t[0] + 1e-9))
    # plasma without its palest yellow, so that the first snapshot shows on white
    cmap = ListedColormap(plt.get_cmap("plasma_r")(np.linspace(0.15, 1.0, 256)))
    for k in picks:
        points = run.robot.state(run.q[k]).joint_points[:, :2] * 1000
        color = cmap(norm(run.t[k]))
        ax.plot(points[:, 0], points[:, 1], "-", color=color, lw=2.0, zorder=4, solid_capstyle="round")
        ax.plot(points[:-1, 0], points[:-1, 1], "o", color=color, ms=3 if run.robot.n > 8 else 5, zorder=5)
    ax.plot(0, 0, "ks", ms=8, zorder=6, label="base")
    _start_goal(ax, run.tip[0], np.asarray(run.config.scene.goal))
    sm = cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, shrink=0.85, label=f"time of the snapshot [s] ({len(picks)} snapshots)")
    ax.set_aspect("equal")
    reach = run.robot.reach * 1000
    ax.set_xlim(-0.25 * reach, 1.08 * reach)
    ax.set_ylim(-0.45 * reach, 0.85 * reach)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    clearance = run.doc.get("min_clearance_m")
    extra = f", min clearance {clearance * 1000:.1f} mm" if clearance is not None else ""
    ax.set_title(f"Arm configurations along the motion\n{run.label}{extra}", fontsize=10)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)
    ax.grid(alpha=0.3)
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _decimate(n: int) -> slice:
    return slice(None, None, max(1, math.ceil(n / _MAX_POINTS)))


def _plot_joints(run: _Run, out: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.6), layout="constrained")
    s = _decimate(len(run.t))
    n = run.q.shape[1]
    cmap = plt.get_cmap("viridis")
    for j in range(n):
        ax.plot(run.t[s], np.degrees(run.q[s, j]), lw=1.3, color=cmap(j / max(n - 1, 1)),
                label=run.joint_names[j] if n <= 8 else None)
    lo, hi = np.degrees(run.robot.lower), np.degrees(run.robot.upper)
    if np.all(np.isfinite(lo)) and np.ptp(lo) == 0 and np.ptp(hi) == 0:
        for v in (lo[0], hi[0]):
            ax.axhline(v, color="tab:red", ls=":", lw=1)
        ax.plot([], [], color="tab:red", ls=":", label=f"joint limits +/-{hi[0]:g} deg")
    if n > 8:
        from matplotlib import cm
        from matplotlib.colors import Normalize
        bar = fig.colorbar(cm.ScalarMappable(Normalize(1, n), cmap), ax=ax, label="joint number (base = 1)")
        bar.set_ticks(sorted({1, *range(5, n + 1, 5), n}))  # whole joint numbers only
    ax.set_xlabel("time t [s] (iteration x dt)")
    ax.set_ylabel("joint angle [deg]")
    ax.set_title(f"Joint angles (degrees on the axis; radians inside)\n{run.label}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncols=3 if n > 3 else 1, loc="best")
    ax.set_xlim(run.t[0], run.t[-1] if run.t[-1] > run.t[0] else run.t[0] + 1)
    fig.savefig(out, dpi=130)
    plt.close(fig)


def _plot_error(run: _Run, out: Path) -> None:
    plt = _pyplot()
    has_fps = run.fps is not None
    fig, axes = plt.subplots(2 if has_fps else 1, 1, figsize=(8, 5.6 if has_fps else 4.4), sharex=True,
                             layout="constrained", height_ratios=[3, 1] if has_fps else None, squeeze=False)
    ax = axes[0, 0]
    s = _decimate(len(run.t))
    goal = np.asarray(run.config.scene.goal)
    to_goal = np.linalg.norm(run.tip - goal, axis=1) * 1000
    if len(run.path):
        wp = np.clip(run.waypoint, 0, len(run.path) - 1)
        to_wp = np.linalg.norm(run.tip - run.path[wp], axis=1) * 1000
        to_wp[to_wp < 1e-3] = np.nan   # on the log axis: the start is waypoint 1, at distance 0
        ax.plot(run.t[s], to_wp[s], color="tab:blue", lw=1.0, label="distance to the current waypoint")
    ax.plot(run.t[s], to_goal[s], color="tab:purple", lw=1.6, label="distance to the goal")
    tol = run.config.controller.tolerance * 1000
    ax.axhline(tol, color="tab:red", ls="--", lw=1, label=f"tolerance {tol:g} mm")
    ax.set_yscale("log")
    ax.set_ylabel("tip error [mm] (log scale)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"End-effector error\n{run.label}", fontsize=10)
    if has_fps:
        bx = axes[1, 0]
        dt = run.config.controller.dt
        times = np.concatenate([[run.t[0]], run.fps[:, 0] * dt, [run.t[-1]]]) if len(run.fps) else run.t[[0, -1]]
        scales = np.concatenate([[1.0], run.fps[:, 2], [run.fps[-1, 2]]]) if len(run.fps) else np.ones(2)
        bx.step(times, scales, where="post", color="tab:green")
        fps = run.config.fps
        for bound in (fps.scale_min, fps.scale_max):
            bx.axhline(bound, color="0.5", ls=":", lw=1)
        bx.set_yscale("log")
        bx.set_ylim(fps.scale_min / 1.5, fps.scale_max * 1.5)
        bx.set_ylabel("FPS scale (log)")
        tasks = ", ".join(run.config.fps.tasks)
        bx.set_title(f"FPS: weight of {tasks} = base weight x scale (dotted: its bounds); "
                     f"when slow: {fps.when_slow}, max_count {fps.max_count}, min_count {fps.min_count}",
                     fontsize=9)
        bx.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time t [s] (iteration x dt)")
    fig.savefig(out, dpi=130)
    plt.close(fig)


def plot_run(run_dir: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Write the four figures of a run (module docstring) and return their paths.

    Args:
        run_dir: A directory written by ``fps-qp run`` (result.json, trajectory.csv, path.csv).
        out_dir: Where the PNGs go; default ``run_dir``.

    Raises:
        FpsQpError: ``run_dir`` lacks result.json or trajectory.csv.
    """
    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir
    out.mkdir(parents=True, exist_ok=True)
    run = _Run(run_dir)
    if run.task_space == "planar":
        names, draws = RUN_FIGURES, (_plot_field, _plot_arm, _plot_joints, _plot_error)
    else:
        names, draws = RUN_FIGURES_3D, (_plot_arm_3d, _plot_joints, _plot_error)
    paths = [out / name for name in names]
    for draw, path in zip(draws, paths):
        draw(run, path)
    return paths


def _plot_arm_3d(run: _Run, out: Path) -> None:
    """The arm at snapshots among the obstacles, in 3-D with top and side views."""
    from .plots3d import arm_figure_3d

    picks = _snapshot_indices(len(run.q))
    frames = [run.robot.state(run.q[i]).joint_points for i in picks]
    arm_figure_3d(frames, run.scene.obstacles, path=run.path if len(run.path) else None,
                  goal=np.asarray(run.config.scene.goal), link_radii=run.robot.link_radii,
                  base=frames[0][0], trajectory_tip=run.tip[_decimate(len(run.tip))],
                  times=run.t[picks], influence=run.scene.obstacle_influence,
                  max_snapshots=len(frames), title=f"Arm snapshots\n{run.label}", out=out)


# -- comparison charts --------------------------------------------------------------------

_CHART_METRICS = ("wall_time_s", "iterations", "time_per_iteration_s")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_").lower() or "table"


def plot_comparison(spec, rows: list[Mapping[str, Any]], out_dir: str | Path) -> list[Path]:
    """Bar charts of a comparison: per table, one figure per time/iteration metric.

    One panel per column value (an arm, say: their times differ by orders of magnitude), the
    other axes' combinations (d0) along x, one bar per row (method); the bar is the median
    over the runs that reached the goal, the whisker the spread of the summary, a red cross
    marks a cell where every run failed.
    """
    from matplotlib.patches import Patch

    from .harness.spec import METRICS
    from .harness.summary import metric_values, row_label, statistics, table_blocks

    plt = _pyplot()
    out = Path(out_dir)
    paths = []
    for t_index, table in enumerate(spec.tables, start=1):
        blocks = table_blocks(spec, table, list(rows))
        if not blocks:
            continue
        row_keys = list(dict.fromkeys(rk for b in blocks for rk in b.rows))
        columns = blocks[0].columns
        group_names = ["\n".join(textwrap.fill(v, 18) for v in b.split.values()) or "all" for b in blocks]
        for metric in [m for m in table.metrics if m in _CHART_METRICS]:
            panel_in = max(4.0, 1.0 + 0.3 * len(row_keys) * len(blocks), 1.3 * len(blocks))
            fig, axes = plt.subplots(1, len(columns), figsize=(min(panel_in * len(columns) + 3.0, 18), 5.0),
                                     layout="constrained",
                                     squeeze=False)
            cmap = plt.get_cmap("tab10")
            base_labels = list(dict.fromkeys(rk[0] for rk in row_keys))
            width = 0.8 / len(row_keys)
            legend: dict[str, Any] = {}
            for c_index, column in enumerate(columns):
                ax = axes[0, c_index]
                heights: list[float] = []
                for r_index, rk in enumerate(row_keys):
                    # A control shares its FPS row's colour, hatched.
                    color = cmap(base_labels.index(rk[0]) % 10)
                    hatch = "///" if rk[1] else None
                    for g_index, block in enumerate(blocks):
                        runs = block.cells.get((rk, column), [])
                        if not runs:
                            continue
                        x = g_index - 0.4 + width * (r_index + 0.5)
                        reached = sum(r["status"] == "reached" for r in runs)
                        stats = statistics(metric_values(runs, metric), reached, len(runs), spread=spec.spread)
                        if stats is None:
                            ax.plot(x, 0, "x", color=color, ms=10, mew=3, clip_on=False, zorder=5)
                            legend.setdefault(row_label(rk), Patch(facecolor=color, hatch=hatch, edgecolor="white"))
                            legend.setdefault("x = every run failed", ax.plot([], [], "x", color="black", ms=9,
                                                                              mew=2.5, ls="none")[0])
                            continue
                        heights.append(stats.median)
                        bar = ax.bar(x, stats.median, width, color=color, hatch=hatch, edgecolor="white", lw=0.5)
                        legend.setdefault(row_label(rk), bar)
                        ax.errorbar(x, stats.median, yerr=[[stats.median - stats.low], [stats.high - stats.median]],
                                    color="black", lw=1, capsize=2)
                        if reached < len(runs):
                            ax.text(x, stats.high, f"{reached}/{len(runs)}", ha="center", va="bottom", fontsize=7)
                ax.set_xticks(range(len(blocks)), group_names, fontsize=8 if len(blocks) > 2 else 10)
                split_names = ", ".join(k for k in blocks[0].split) or ""
                if split_names:
                    ax.set_xlabel(split_names)
                ax.set_ylabel(METRICS[metric].title)
                ax.set_title(f"{table.columns} = {column}" if column is not None else "", fontsize=10)
                ax.grid(axis="y", alpha=0.3)
                positive = [h for h in heights if h > 0]
                if positive and max(positive) > 10 * min(positive):
                    # bars that differ by orders of magnitude: a log axis keeps the small ones readable
                    ax.set_yscale("log")
                    ax.set_ylabel(METRICS[metric].title + " (log scale)")
                else:
                    ax.set_ylim(bottom=0)
            order = [row_label(rk) for rk in row_keys if row_label(rk) in legend]
            order += [k for k in legend if k not in order]
            fig.legend([legend[k] for k in order], order, loc="outside right center", fontsize=8)
            fig.suptitle(f"{spec.name}: {METRICS[metric].title} (median, whisker = "
                         f"{'quartiles' if spec.spread == 'iqr' else 'min-max'})", fontsize=11)
            name = f"{_slug(spec.name)}_{t_index}_{metric}.png" if len(spec.tables) > 1 else \
                f"{_slug(spec.name)}_{metric}.png"
            fig.savefig(out / name, dpi=120)
            plt.close(fig)
            paths.append(out / name)
    return paths


# -- command line -------------------------------------------------------------------------

def _cmd_plot(args: argparse.Namespace) -> int:
    paths = plot_run(args.run_dir, args.out)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def add_subcommands(subparsers) -> None:
    """Register ``plot`` on the ``fps-qp`` parser."""
    p = subparsers.add_parser("plot", help="draw the figures of a run directory (field, arm, joints, error)")
    p.add_argument("run_dir", help="a directory written by fps-qp run")
    p.add_argument("--out", help="where the PNGs go (default: the run directory)")
    p.set_defaults(func=_cmd_plot)
