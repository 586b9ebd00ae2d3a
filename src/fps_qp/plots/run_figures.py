"""The figures of one run folder: :func:`plot_run` and the ``fps-qp plot`` command.

A run folder is read by :func:`fps_qp.results.read_run` (the one reader); the robot and
the scene are rebuilt from the config stored in ``result.json`` (the arm is drawn from the
joint angles through the robot model, so any arm works), and each figure is a pure function
of the arrays (:mod:`fps_qp.plots.arm`, :mod:`~fps_qp.plots.field`, :mod:`~fps_qp.plots.series`).
A planar run gets :data:`~fps_qp.results.RUN_FIGURES`, a 3-D run
:data:`~fps_qp.results.RUN_FIGURES_3D`.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import FpsQpError
from ..results import RUN_FIGURES, RUN_FIGURES_3D, RunRecord, check_output_dir, read_run, write_files
from .style import save, snapshot_picks

__all__ = ["plot_run", "add_subcommands", "robot_root"]

_SNAPSHOTS = 8


@dataclass(frozen=True)
class _Run:
    """A run record with what its figures need besides: its config, robot and scene."""

    record: RunRecord
    config: Any
    robot: Any
    scene: Any

    @classmethod
    def read(cls, run_dir: Path) -> _Run:
        from ..config import config_from_dict
        from ..build import build_robot, build_scene

        record = read_run(run_dir)
        config = config_from_dict(record.doc["config"], None)
        return cls(record, config, build_robot(config), build_scene(config))

    @property
    def label(self) -> str:
        """``FPS / daqp, 5 joints: reached (reason)``: the second line of every title."""
        doc = self.record.doc
        reason = f" ({doc['reason_code']})" if doc["reason_code"] else ""
        return f"{doc['method'].upper()} / {doc['solver']}, {self.robot.n} joints: {doc['status']}{reason}"

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.config.scene.goal, dtype=float)

    def title(self, head: str, clearance: bool = False) -> str:
        """``head``, then :attr:`label` (and the run's minimum clearance) on a second line."""
        value = self.record.doc.get("min_clearance_m") if clearance else None
        return f"{head}\n{self.label}" + (f", min clearance {value * 1000:.1f} mm" if value is not None else "")

    @property
    def root(self) -> np.ndarray:
        """Where the base is drawn: :func:`robot_root`."""
        return robot_root(self.robot, self.record.q[0])

    def snapshots(self) -> tuple[list[np.ndarray], np.ndarray]:
        """The arm's joint points [m] at up to 8 instants, first and last included, and their times [s]."""
        picks = snapshot_picks(len(self.record.t), _SNAPSHOTS)
        return [self.robot.state(self.record.q[k]).joint_points for k in picks], self.record.t[picks]


def robot_root(robot, q: np.ndarray) -> np.ndarray:
    """The robot's root [m], where its base stands: the origin of the first joint's parent
    frame (the chain's world origin; the floor under a Panda), not the first joint (a
    Panda's is 0.333 m above its base).

    Args:
        robot: A :class:`fps_qp.robot.Robot`.
        q: A joint configuration [rad], shape (n,) (the root does not move with it).
    """
    robot.state(q)   # forward kinematics: fills data.oMi
    return np.array(robot.data.oMi[robot.model.parents[1]].translation, dtype=float)


def _field(run: _Run):
    from ..planning import plan_field
    from .field import potential_field_figure

    settings = run.config.planner
    if settings.max_reach is None:
        settings = dataclasses.replace(settings, max_reach=run.robot.reach)
    start, path = run.record.tip_position[0], run.record.path_position
    base = run.robot.state(run.record.q[0]).joint_points[0, :2]
    try:
        field, note = plan_field(start, run.goal, run.scene.obstacles, settings, base=base), None
    except (FpsQpError, ValueError) as err:
        field, note = None, f"no field: {err}"
    arrays = (field.x, field.y, field.potential, field.blocked) if field is not None else (None,) * 4
    return potential_field_figure(
        *arrays, obstacles=run.scene, path=path, start=start, goal=run.goal, note=note,
        blocked_label=f"blocked (clearance {settings.clearance * 1000:g} mm, outside reach)",
        path_label=f"planned path ({settings.algorithm}, {len(path)} waypoints)",
        title=run.title("Potential field and planned tip path"))


def _arm_2d(run: _Run):
    from .arm import arm_figure_2d

    frames, times = run.snapshots()
    return arm_figure_2d(frames, run.scene, path=run.record.path_position, goal=run.goal, base=run.root,
                         trajectory_tip=run.record.tip_position, times=times,
                         influence=run.scene.obstacle_influence, reach=run.robot.reach,
                         link_radii=run.robot.link_radii,
                         title=run.title("Arm configurations along the motion", clearance=True))


def _arm_3d(run: _Run):
    from .arm import arm_figure_3d

    frames, times = run.snapshots()
    return arm_figure_3d(frames, run.scene, path=run.record.path_position, goal=run.goal,
                         link_radii=run.robot.link_radii, base=run.root, trajectory_tip=run.record.tip_position,
                         times=times, influence=run.scene.obstacle_influence,
                         title=run.title("Arm snapshots", clearance=True))


def _joints(run: _Run):
    from .series import joint_angles_figure

    return joint_angles_figure(run.record.t, run.record.q, run.record.joint_names, lower_rad=run.robot.lower,
                               upper_rad=run.robot.upper,
                               title=run.title("Joint angles (degrees on the axis; radians inside)"))


def _error(run: _Run):
    from .series import ScaleTrace, tip_error_figure

    record, tip = run.record, run.record.tip_position
    waypoint = None
    if len(record.path):
        at = record.path_position[np.clip(record.waypoint, 0, len(record.path) - 1)]
        waypoint = np.linalg.norm(tip - at, axis=1)
        waypoint[waypoint < 1e-6] = np.nan   # on the log axis: the start is waypoint 1, at distance 0
    fps = None
    if record.fps_weights is not None:
        settings = run.config.fps
        fps = ScaleTrace(record.fps_weights[:, 0] * run.config.controller.dt, record.fps_weights[:, 2],
                         (settings.scale_min, settings.scale_max), _fps_note(settings), _fps_rule(settings))
    return tip_error_figure(record.t, np.linalg.norm(tip - run.goal, axis=1),
                            tolerance_m=run.config.controller.tolerance, waypoint_error_m=waypoint, fps=fps, log=True,
                            title=run.title("End-effector error"))


def _fps_rule(settings) -> str:
    """The direction of the configured rule: ``literal rule: down when slow, up when fast``."""
    if settings.when_slow == "decrease":
        return "literal rule: down when slow, up when fast"
    return "raise-W rule: up when slow, down when fast"


def _fps_note(settings) -> str:
    """The FPS panel's title: what the scale multiplies, and when a waypoint counts as slow or fast."""
    return (f"FPS: weight of {', '.join(settings.tasks)} = base weight x scale (dotted: bounds); slow: "
            f"> {settings.max_count} iterations on a waypoint, fast: < {settings.min_count}")


_FIGURES: dict[str, Callable[[_Run], Any]] = {
    "potential_field.png": _field, "arm_snapshots.png": _arm_2d, "arm_3d.png": _arm_3d,
    "joint_angles.png": _joints, "tip_error.png": _error,
}


def plot_run(run_dir: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Write the figures of a run folder and return their paths.

    A planar run: ``potential_field.png`` (the planner's field, obstacles, path; Fig. 3-5),
    ``arm_snapshots.png`` (the arm at instants along its motion, to scale, with d0 dotted;
    Fig. 8-9), ``joint_angles.png`` (Fig. 10) and ``tip_error.png`` (the distance to the
    current waypoint and to the goal with the tolerance, and the FPS weight scale; Fig. 11).
    A 3-D run: ``arm_3d.png`` (3-D with top and side views), the joint angles and the error.

    Args:
        run_dir: A folder written by ``fps-qp run`` (result.json, trajectory.csv, path.csv).
        out_dir: Where the PNGs go; default ``run_dir``.

    Raises:
        FpsQpError: ``run_dir`` lacks result.json or trajectory.csv.
        OutputError: A PNG cannot be written (then none of this call's is put in place).
    """
    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir
    run = _Run.read(run_dir)
    names = RUN_FIGURES if run.record.dim == 2 else RUN_FIGURES_3D
    # Each PNG is drawn into a temporary file and renamed into place, and recorded in the
    # folder's manifest: a later run there may remove them (fps_qp.results.write_files).
    return write_files(out, {name: _writer(name, run) for name in names})


def _writer(name: str, run: _Run) -> Callable[[Path], Any]:
    return lambda path: save(_FIGURES[name](run), path)


def _cmd_plot(args: argparse.Namespace) -> int:
    if args.out is not None:
        check_output_dir(args.out, "--out")
    paths = plot_run(args.run_dir, args.out)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def add_subcommands(subparsers) -> None:
    """Register ``plot`` on the ``fps-qp`` parser."""
    p = subparsers.add_parser("plot", help="draw the figures of a run directory (field, arm, joints, error)")
    p.add_argument("run_dir", help="a directory written by fps-qp run")
    p.add_argument("--out", help="where the PNGs go (default: the run directory)")
    p.set_defaults(func=_cmd_plot)
