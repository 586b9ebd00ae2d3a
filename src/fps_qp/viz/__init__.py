"""See a run and drive the arm in the browser, through viser (the optional extra ``fps-qp[viz]``).

* ``fps-qp view RUN_DIR``: :class:`~fps_qp.viz.replay.Replay` plays a run folder back: the
  robot (its URDF meshes, or capsules for a chain without them), the obstacles to scale,
  the planned path, the tip trace and the goal, a time slider with play/pause, and the joint
  angles, tip error, minimum clearance and FPS weight scale against time in the side panel.
* ``fps-qp live CONFIG``: :class:`~fps_qp.viz.live.LiveSession` runs the
  :class:`~fps_qp.Controller` in real time toward a target the user drags, optionally
  streaming every tick to the AX-12 rig in closed loop (:mod:`~fps_qp.viz.rig_stream`).

The modules:

* :mod:`~fps_qp.viz.bodies`: the arm's shapes and their world poses at ``q`` (no viser);
* :mod:`~fps_qp.viz.world`: obstacles, path, goal, floor and arms as viser scene nodes;
* :mod:`~fps_qp.viz.panels`: time plots with the slider's position marked;
* :mod:`~fps_qp.viz.replay`, :mod:`~fps_qp.viz.live`, :mod:`~fps_qp.viz.rig_stream`;
* :mod:`~fps_qp.viz.cli`: the two subcommands.

Importing this package (or :mod:`~fps_qp.viz.cli`) does not import viser: the commands do,
through :func:`require_viser`, so that ``fps-qp --help`` works without the extra.
"""

from __future__ import annotations

from types import ModuleType

from ..errors import FpsQpError

__all__ = ["VIZ_INSTALL", "require_viser"]

#: How to install what the viewer needs.
VIZ_INSTALL = "pip install 'fps-qp[viz]'"


def require_viser(command: str = "view") -> ModuleType:
    """The ``viser`` module, or a one-line error saying how to install the extra.

    Args:
        command: The subcommand that needs it, for the message (``view``, ``live``).

    Raises:
        FpsQpError: viser (or trimesh, which loads the meshes) is not installed.
    """
    try:
        import trimesh  # noqa: F401  (the meshes and the obstacle shapes)
        import viser
    except ImportError as err:
        raise FpsQpError(f"fps-qp {command} needs the viz extra: {VIZ_INSTALL}") from err
    return viser
