"""The side panel of ``fps-qp live``: what the Controller does, a few times a second.

* a readout: the tick, the error (and the rotation error of a pose task), the smallest
  clearance, a fault if the last tick had one, the hard constraints active at the solution
  (joint bounds, velocity bounds, obstacle dampers) and every task's weight (FPS retunes
  them);
* two rolling plots over the last :data:`WINDOW_S` seconds: the error and the clearance;
* buttons: the target to the config's goal, and (without a rig) back to the start.

The control thread only :meth:`LivePanel.record` s each tick; the display thread refreshes the
readout every :data:`TEXT_EVERY_S` and the plots every :data:`PLOT_EVERY_S`.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from .panels import TimePlot

__all__ = ["LivePanel", "WINDOW_S"]

WINDOW_S = 10.0
TEXT_EVERY_S = 0.1
PLOT_EVERY_S = 0.5


class LivePanel:
    """The panel of a :class:`~fps_qp.viz.live.LiveSession`."""

    def __init__(self, server, controller, session) -> None:
        gui = server.gui
        self.controller, self.session = controller, session
        rate = session.rate
        self.text_every = max(1, int(round(TEXT_EVERY_S * rate)))
        self.plot_every = max(1, int(round(PLOT_EVERY_S * rate)))
        window = max(2, int(WINDOW_S * rate))
        self.history: deque[tuple[float, float, float]] = deque(maxlen=window)
        self.active: tuple[str, ...] = ()
        self._text_at = self._plot_at = -10**9
        gui.add_markdown(f"**{session.title}**  \ndrag the gizmo: the arm follows at {rate:g} Hz"
                         + (" (ghost: the rig's measured arm)" if session.rig is not None else ""))
        self.readout = gui.add_markdown("waiting for the first tick")
        to_goal = gui.add_button("target to the config's goal")
        to_goal.on_click(lambda _: session.move_target(controller.scene.goal))
        if session.rig is None:
            restart = gui.add_button("back to the start")
            restart.on_click(lambda _: session.request_restart())
        zeros = np.zeros(2)
        self.error_plot = TimePlot(gui, "error [mm]", np.array([0.0, 1.0]), {"error": zeros}, marked=False)
        self.clearance_plot = (TimePlot(gui, "min clearance [mm]", np.array([0.0, 1.0]), {"clearance": zeros},
                                        marked=False)
                               if len(controller.scene.obstacles) else None)

    def record(self, step, tick: int) -> None:
        """Keep one tick's error and clearance for the plots (the control thread calls this)."""
        clearance = step.min_clearance_m
        self.history.append((tick / self.session.rate, step.error_m * 1e3,
                             math.nan if clearance is None else clearance * 1e3))

    def refresh(self, step, tick: int, active: tuple[str, ...] | None = None) -> None:
        """Redraw what is due after tick ``tick`` (the display thread calls this)."""
        if active is not None:
            self.active = active
        if tick - self._text_at >= self.text_every:
            self._text_at = tick
            self.readout.content = self.text(step, tick)
        if tick - self._plot_at >= self.plot_every and len(self.history) > 1:
            self._plot_at = tick
            t, error, clear = (np.array(c) for c in zip(*list(self.history)))
            self.error_plot.extend(t, [error])
            if self.clearance_plot is not None and np.all(np.isfinite(clear)):
                self.clearance_plot.extend(t, [clear])

    def text(self, step, tick: int) -> str:
        """The readout (markdown)."""
        lines = [f"tick {tick}, t = {tick / self.session.rate:.1f} s"]
        error = f"error {step.error_m * 1e3:.1f} mm"
        if step.orientation_error_rad is not None:
            error += f", {math.degrees(step.orientation_error_rad):.1f} deg"
        if step.min_clearance_m is not None:
            error += f", min clearance {step.min_clearance_m * 1e3:.1f} mm"
        lines.append(error)
        if step.fault:
            lines.append(f"**fault**: {step.fault[1]} (q kept)")
        active = self.active
        lines.append("active: " + (", ".join(active) if active else "none"))
        lines.append("weights: " + ", ".join(f"{task.name} {task.weight:.3g}" for task in self.controller.tasks))
        return "  \n".join(lines)
