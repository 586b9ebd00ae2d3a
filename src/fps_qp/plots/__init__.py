"""Figures: of a run folder (the paper's Fig. 3-5, 8-11) and of a comparison.

``fps-qp plot RUN_DIR`` (and ``fps-qp run CONFIG --plots``) writes into the run folder
(:func:`plot_run`):

* ``potential_field.png``: the planner's field ``U = U_att + U_rep`` (Alg. 1) on a log colour
  scale, the cells the tip may not enter, the obstacles, start, goal and planned path (Fig. 3-5);
* ``arm_snapshots.png``: the arm drawn at instants along its motion over the obstacles, drawn
  to scale with their influence distance ``d0`` dotted (Fig. 8-9);
* ``arm_3d.png`` (a 3-D run, instead of the two above): the same in 3-D with top and side views;
* ``joint_angles.png``: joint angles against time, in degrees (Fig. 10);
* ``tip_error.png``: the tip's distance to the current waypoint and to the goal against
  time, with the tolerance (Fig. 11), and FPS's weight scale for a run with an FPS scheduler.

The modules:

* :mod:`~fps_qp.plots.run_figures`: :func:`plot_run` reads a run folder through
  :func:`fps_qp.results.read_run` and calls the figure functions below;
* :mod:`~fps_qp.plots.arm`, :mod:`~fps_qp.plots.field`, :mod:`~fps_qp.plots.series`: pure
  figure functions, arrays (metres, radians, seconds) in, a matplotlib Figure out;
* :mod:`~fps_qp.plots.views`: the drawing of obstacles, paths and arms, once for 2-D and
  3-D axes; :mod:`~fps_qp.plots.drawing` checks what an arm view draws;
* :mod:`~fps_qp.plots.comparison`: the charts of ``fps-qp compare`` (bars from 0, or dots on a log axis).

matplotlib is imported when a figure is drawn, not when this package is.
"""

from ..results import RUN_FIGURES, RUN_FIGURES_3D
from .arm import arm_figure_2d, arm_figure_3d
from .comparison import plot_comparison
from .field import potential_field_figure
from .run_figures import add_subcommands, plot_run
from .series import ScaleTrace, joint_angles_figure, tip_error_figure

__all__ = [
    "RUN_FIGURES",
    "RUN_FIGURES_3D",
    "ScaleTrace",
    "add_subcommands",
    "arm_figure_2d",
    "arm_figure_3d",
    "joint_angles_figure",
    "plot_comparison",
    "plot_run",
    "potential_field_figure",
    "tip_error_figure",
]
