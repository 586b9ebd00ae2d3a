"""``fps-qp view RUN_DIR``: a run folder played back in the browser.

:class:`ReplayData` reads the folder through :func:`fps_qp.results.read_run` (the one
reader) and rebuilds the robot and the scene from the config stored in ``result.json``, as
the static figures do; it works out what the side panel plots, per stored iteration: the
joint angles, the tip's distance to the goal, the smallest link-obstacle clearance (the
config's own obstacle pairs, capsules or exact) and the FPS weight scale (the scale in
force at each iteration, from ``fps_weights.csv``).

:class:`Replay` serves it: the world and the arm (:mod:`fps_qp.viz.world`), a time slider,
play/pause and a speed, the plots with the slider's time marked (:mod:`fps_qp.viz.panels`).
:meth:`Replay.save` writes viser's recording of the whole replay (a ``.viser`` file), which
viser's static client plays back without Python.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FpsQpError
from ..results import RunRecord, read_run
from . import require_viser
from .bodies import arm_bodies
from .panels import TimePlot, thin_out
from .world import ArmNodes, WorldDrawing, draw_world, set_camera, update_trace

__all__ = ["ReplayData", "Replay", "SPEEDS"]

#: Arm poses a recording holds at most (a long run is recorded at a lower frame rate).
MAX_RECORDED_FRAMES = 3000
#: Playback speeds offered [x real time].
SPEEDS = ("0.25", "0.5", "1", "2", "4")


@dataclass(frozen=True)
class ReplayData:
    """A run folder and what its replay shows.

    Attributes:
        record: The run as read back.
        config, robot, scene: Rebuilt from ``result.json``'s config.
        root: Where the robot's base stands [m] (:func:`fps_qp.plots.run_figures.robot_root`).
        frames: The stored iterations the plots sample (at most
            :data:`~fps_qp.viz.panels.MAX_PLOT_POINTS`), indices into the record.
        goal_error_m: Tip distance to the goal at each sampled frame [m].
        clearance_m: Smallest link-obstacle clearance at each sampled frame [m] (NaN without obstacles).
        fps_scale: FPS weight scale in force at each sampled frame, or None for a run without FPS.
    """

    record: RunRecord
    config: Any
    robot: Any
    scene: Any
    root: np.ndarray
    frames: np.ndarray
    goal_error_m: np.ndarray
    clearance_m: np.ndarray
    fps_scale: np.ndarray | None

    @classmethod
    def read(cls, run_dir: str | Path) -> ReplayData:
        """Read a run folder.

        Raises:
            FpsQpError: Not a run folder (no ``result.json``, no ``trajectory.csv``, a schema
                this fps-qp does not read), or a run without a single iteration.
        """
        from ..build import build_obstacle_pairs, build_robot, build_scene
        from ..config import config_from_dict
        from ..plots.run_figures import robot_root

        run_dir = Path(run_dir)
        if not run_dir.is_dir():
            raise FpsQpError(f"{run_dir}: no such run folder (give a folder written by fps-qp run)")
        record = read_run(run_dir)
        if not len(record.t):
            raise FpsQpError(f"{run_dir}: trajectory.csv has no iteration to replay")
        config = config_from_dict(record.doc["config"], None)
        robot, scene = build_robot(config), build_scene(config)
        pairs = build_obstacle_pairs(config, robot, scene)
        frames = thin_out(len(record.t))
        goal = np.asarray(config.scene.goal, dtype=float)
        error = np.linalg.norm(record.tip_position[frames] - goal, axis=1)
        clearance = np.array([_min_clearance(pairs(robot.state(record.q[k]))) for k in frames])
        scale = None
        if record.fps_weights is not None:
            iteration = np.rint(record.t[frames] / config.controller.dt)
            changes = record.fps_weights
            picks = np.searchsorted(changes[:, 0], iteration, side="right") - 1
            scale = np.where(picks >= 0, changes[np.maximum(picks, 0), 2], 1.0)
        return cls(record, config, robot, scene, robot_root(robot, record.q[0]), frames, error, clearance, scale)

    @property
    def t(self) -> np.ndarray:
        """Time of each sampled frame [s]."""
        return self.record.t[self.frames]

    @property
    def title(self) -> str:
        """``case_study_2: FPS / daqp, 5 joints, reached``."""
        doc = self.record.doc
        return (f"{self.record.directory.resolve().name}: {doc['method'].upper()} / {doc['solver']}, "
                f"{self.robot.n} joints, {doc['status']}")

    def world(self) -> WorldDrawing:
        """What :func:`~fps_qp.viz.world.draw_world` draws for this run."""
        record = self.record
        ends = np.vstack([self.robot.state(record.q[k]).joint_points for k in (0, len(record.t) - 1)])
        return WorldDrawing.of(self.scene, self.root, ends, record.path_position, self.config.scene.goal,
                               planar=record.dim == 2, reach=self.robot.reach if record.dim == 2 else 0.0)

    def index_at(self, t: float) -> int:
        """The stored iteration shown at time ``t`` [s]: the last one at or before it."""
        return int(np.clip(np.searchsorted(self.record.t, t + 1e-9, side="right") - 1, 0, len(self.record.t) - 1))


def _min_clearance(pairs) -> float:
    return float(pairs.clearance.min()) if len(pairs) else np.nan


class Replay:
    """A run served in the browser (module docstring).

    Args:
        run_dir: A folder written by ``fps-qp run``.
        port: TCP port to serve on (0: any free one).
        host: Address to listen on (default: this machine only).
        meshes: Draw the URDF's visual meshes when it has them (else capsules).

    Raises:
        FpsQpError: viser is missing, or the folder is not a run (:meth:`ReplayData.read`).
    """

    def __init__(self, run_dir: str | Path, *, port: int = 8080, host: str = "127.0.0.1", meshes: bool = True) -> None:
        viser = require_viser("view")
        self.data = data = ReplayData.read(run_dir)
        self.server = viser.ViserServer(host=host, port=port, label=f"fps-qp view: {data.title}", verbose=False)
        self.world = world = data.world()
        self.handles = draw_world(self.server, world)
        self.trace = update_trace(self.server, data.record.tip_position, world.size)
        self.arm = ArmNodes(self.server, arm_bodies(data.robot, data.root, data.record.q[0], meshes=meshes))
        set_camera(self.server, world)
        self._playing = threading.Event()
        self._closed = threading.Event()
        self._lock = threading.Lock()
        self.index = -1
        self._build_panel()
        self.show(0)
        self._player = threading.Thread(target=self._play_loop, name="fps-qp-replay", daemon=True)
        self._player.start()

    # -- the panel ---------------------------------------------------------------------
    def _build_panel(self) -> None:
        data, gui = self.data, self.server.gui
        record = data.record
        t_end = float(record.t[-1])
        step = float(np.min(np.diff(record.t))) if len(record.t) > 1 else 1.0
        gui.add_markdown(f"**{data.title}**  \n{record.doc.get('reason') or ''}")
        self.slider = gui.add_slider("time [s]", min=float(record.t[0]), max=max(t_end, float(record.t[0]) + step),
                                     step=max(step, 1e-6), initial_value=float(record.t[0]))
        self.play_button = gui.add_button("Play", icon=None)
        self.speed = gui.add_dropdown("speed [x]", SPEEDS, initial_value="1")
        self.readout = gui.add_markdown("")
        self.slider.on_update(lambda _: self.show(data.index_at(float(self.slider.value))))
        self.play_button.on_click(lambda _: self.pause() if self._playing.is_set() else self.play())
        t = data.t
        q_deg = np.degrees(record.q[data.frames])
        self.plots = [
            TimePlot(gui, "joint angles [deg]", t, {name: q_deg[:, j] for j, name in enumerate(record.joint_names)},
                     legend=record.q.shape[1] <= 7),
            TimePlot(gui, "tip error to the goal [mm]", t, {"error": data.goal_error_m * 1000}),
        ]
        if np.all(np.isfinite(data.clearance_m)):     # a run with obstacles
            self.plots.append(TimePlot(gui, "min clearance [mm]", t, {"clearance": data.clearance_m * 1000}))
        if data.fps_scale is not None:
            tasks = ", ".join(data.config.fps.tasks)
            self.plots.append(TimePlot(gui, f"FPS weight scale ({tasks} = base x scale)", t, {"scale": data.fps_scale}))

    # -- showing a frame ---------------------------------------------------------------
    def show(self, index: int) -> None:
        """Put the arm at stored iteration ``index`` and mark its time on the plots."""
        record = self.data.record
        index = int(np.clip(index, 0, len(record.t) - 1))
        with self._lock:
            if index == self.index:
                return
            self.index = index
            with self.server.atomic():
                self.arm.show(record.q[index])
            t = float(record.t[index])
            self.readout.content = self._readout(index)
            for plot in self.plots:
                plot.mark(t)

    def _readout(self, index: int) -> str:
        record, data = self.data.record, self.data
        k = int(np.searchsorted(data.frames, index, side="right") - 1)
        clearance = data.clearance_m[max(k, 0)]
        text = f"t = {record.t[index]:.3f} s, iteration {index + 1}/{len(record.t)}, waypoint {record.waypoint[index] + 1}"
        text += f"  \nerror {data.goal_error_m[max(k, 0)] * 1000:.1f} mm"
        return text + (f", min clearance {clearance * 1000:.1f} mm" if np.isfinite(clearance) else "")

    # -- playing -----------------------------------------------------------------------
    def play(self) -> None:
        """Play from the slider's time (from the start when at the end)."""
        if self.index >= len(self.data.record.t) - 1:
            self.slider.value = float(self.data.record.t[0])
        self.play_button.label = "Pause"
        self._playing.set()

    def pause(self) -> None:
        """Stop playing where the slider is."""
        self._playing.clear()
        self.play_button.label = "Play"

    def _play_loop(self, period: float = 1 / 30) -> None:
        record = self.data.record
        last = time.perf_counter()
        while not self._closed.wait(period):
            now = time.perf_counter()
            elapsed, last = now - last, now
            if not self._playing.is_set():
                continue
            t = float(self.slider.value) + elapsed * float(self.speed.value)
            if t >= record.t[-1]:
                t = float(record.t[-1])
                self.pause()
            self.slider.value = t

    # -- recording, serving ------------------------------------------------------------
    def save(self, path: str | Path, fps: float = 30.0, duration_s: float | None = None) -> Path:
        """Write viser's recording of the replay: the scene, then the arm at ``fps`` frames
        per second of the run's time (or spread over ``duration_s`` of playback), at most
        :data:`MAX_RECORDED_FRAMES` poses.

        Raises:
            FpsQpError: The file cannot be written.
        """
        record = self.data.record
        span = float(record.t[-1] - record.t[0])
        count = min(max(2, int(round((duration_s or span) * fps)) + 1), MAX_RECORDED_FRAMES)
        picks = np.unique(np.clip(np.searchsorted(record.t, np.linspace(record.t[0], record.t[-1], count)),
                                  0, len(record.t) - 1))
        serializer = self.server.get_scene_serializer()
        pause = (duration_s or span) / max(len(picks) - 1, 1)
        for k in picks:
            with self.server.atomic():
                self.arm.show(record.q[k])
            serializer.insert_sleep(pause)
        path = Path(path)
        try:
            path.write_bytes(serializer.serialize())
        except OSError as err:
            raise FpsQpError(f"--save {path}: cannot be written ({err.strerror or err})") from err
        self.index = -1
        self.show(0)
        return path

    @property
    def url(self) -> str:
        """Where a browser opens the replay."""
        host = self.server.get_host()
        return f"http://{'localhost' if host in ('0.0.0.0', '127.0.0.1') else host}:{self.server.get_port()}"

    def close(self) -> None:
        """Stop playing and serving."""
        self._closed.set()
        self._player.join(timeout=2.0)
        self.server.stop()
