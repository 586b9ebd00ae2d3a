"""The arms of example-robot-data that fps-qp loads by name, and where that package keeps them.

:meth:`fps_qp.robot.Robot.from_example_robot_data` loads one; :mod:`fps_qp.collision` reads
the meshes beside it.
"""

from __future__ import annotations

from pathlib import Path

from .errors import UrdfError

__all__ = ["EXAMPLE_ROBOTS", "example_robot_data_dir", "example_robot_urdf"]


#: Arms of example-robot-data that fps-qp loads by name: URDF (relative to its ``robots``
#: folder) and default end-effector frame. Each is loaded and checked in the tests.
EXAMPLE_ROBOTS: dict[str, tuple[str, str]] = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),
    "panda_collision": ("panda_description/urdf/panda_collision.urdf", "panda_hand_tcp"),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "ur5_limited": ("ur_description/urdf/ur5_joint_limited_robot.urdf", "tool0"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0"),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_eef"),
    "z1": ("z1_description/urdf/z1.urdf", "link06"),
    "so101": ("so_arm_description/urdf/so101.urdf", "gripper_frame_link"),
    "double_pendulum_continuous": ("double_pendulum_description/urdf/double_pendulum_continuous.urdf", "link2"),
}


def example_robot_data_dir() -> Path | None:
    """The folder that holds example-robot-data's ``robots`` (its package root), or None.

    example-robot-data 6 ships its files without a Python module, under
    ``cmeel.prefix/share/example-robot-data``; version 4 also had ``example_robot_data``
    with ``getModelPath``. Both are found through the installed distribution's files.
    """
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return None
    root = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
    if (root / "robots").is_dir():
        return root
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if "robots" in parts and parts[-1].endswith(".urdf"):
            path = Path(str(dist.locate_file(f)))
            return path.parents[len(parts) - parts.index("robots") - 1]
    return None


def example_robot_urdf(name: str) -> tuple[Path, str]:
    """``(URDF path, default end-effector frame)`` of an example-robot-data arm.

    Raises:
        UrdfError: Unknown name, or example-robot-data is not installed.
    """
    if name not in EXAMPLE_ROBOTS:
        import difflib

        hint = difflib.get_close_matches(name, list(EXAMPLE_ROBOTS), n=1)
        raise UrdfError(f"unknown example-robot-data arm {name!r}"
                        + (f" (did you mean {hint[0]!r}?)" if hint else "")
                        + f"; fps-qp knows: {', '.join(EXAMPLE_ROBOTS)}")
    root = example_robot_data_dir()
    if root is None:
        raise UrdfError("example-robot-data is not installed (pip install example-robot-data)")
    rel, frame = EXAMPLE_ROBOTS[name]
    path = root / "robots" / rel
    if not path.is_file():
        raise UrdfError(f"example-robot-data at {root} has no {rel} (arm {name!r})")
    return path, frame
