"""The figures as pure functions (fps_qp.plots): the 3-D arm figure and the error figure
draw, count their artists, keep an equal scale on x, y, z, and refuse inputs of the wrong
shape."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from fps_qp.plots import arm_figure_3d, tip_error_figure  # noqa: E402
from fps_qp.scene import Obstacle  # noqa: E402

PANDA = Path("/tmp/venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/"
             "panda_description/urdf/panda.urdf")


def _panda_frames() -> list[np.ndarray]:
    """Joint points of a Panda along a joint-space sweep, or a hand-made 7-joint chain (same
    shape, (8, 3), with a zero-length link) when the Panda's URDF is not installed."""
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    q1 = np.array([1.2, 0.4, 0.3, -1.5, 0.2, 2.0, 0.8])
    qs = [q0 + (q1 - q0) * s for s in np.linspace(0.0, 1.0, 12)]
    if PANDA.is_file():
        from fps_qp.robot import Robot
        robot = Robot.from_urdf(PANDA, "panda_hand_tcp")
        return [robot.state(np.clip(q, robot.lower, robot.upper)).joint_points for q in qs]
    out = []
    for q in qs:
        a = q[0]
        pts = [[0, 0, 0.333], [0, 0, 0.333], [0.15 * np.cos(a), 0.15 * np.sin(a), 0.6],
                [0.3 * np.cos(a), 0.3 * np.sin(a), 0.7], [0.3 * np.cos(a), 0.3 * np.sin(a), 0.7],
                [0.4 * np.cos(a), 0.4 * np.sin(a), 0.72], [0.42 * np.cos(a), 0.42 * np.sin(a), 0.55],
                [0.45 * np.cos(a), 0.45 * np.sin(a), 0.45]]
        out.append(np.array(pts, dtype=float))
    return out


@pytest.fixture(scope="module")
def frames() -> list[np.ndarray]:
    return _panda_frames()


@pytest.fixture
def obstacles() -> list[Obstacle]:
    return [Obstacle([0.35, 0.25, 0.55], 0.07, "sphere"), Obstacle([0.15, 0.45, 0.25], 0.05, "sphere"),
            Obstacle([0.55, 0.05], 0.04, "cylinder")]


def _gids(ax, gid: str) -> list:
    return [a for a in ax.get_children() if a.get_gid() == gid]


def _axes(fig):
    ax3d = [a for a in fig.axes if a.name == "3d"]
    flat = [a for a in fig.axes if a.name != "3d"]
    assert len(ax3d) == 1
    return ax3d[0], flat


def test_arm_figure_writes_png_and_draws_every_item(tmp_path, frames, obstacles):
    tip = np.array([f[-1] for f in frames])
    goal = tip[-1]
    path = np.linspace(tip[0], goal, 6)
    out = tmp_path / "sub" / "arm3d.png"
    fig = arm_figure_3d(frames, obstacles, path=path, goal=goal, link_radii=0.05, base=[0, 0, 0], out=out,
                        title="Panda", trajectory_tip=tip, influence=0.02, max_snapshots=5)
    assert out.is_file() and out.stat().st_size > 10_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ax, views = _axes(fig)
    assert len(views) == 2                               # top and side views
    assert len(_gids(ax, "obstacle-sphere")) == 2        # one surface per sphere
    assert len(_gids(ax, "obstacle-cylinder")) == 1
    assert len(_gids(ax, "snapshot")) == 5               # max_snapshots, first and last included
    for gid in ("path", "tip-trajectory", "goal", "start", "base"):
        assert len(_gids(ax, gid)) == 1, gid
    for view in views:
        assert len(_gids(view, "obstacle-sphere")) == 2
        assert len(_gids(view, "obstacle-cylinder")) == 1
        assert len(_gids(view, "influence")) == 3
        assert len(_gids(view, "snapshot")) == 5
        assert len(_gids(view, "path")) == 1 and len(_gids(view, "goal")) == 1
        assert view.get_aspect() == 1.0                  # equal aspect in the 2-D views too
    # snapshots in mm: the last one's tip is the goal, scaled by 1000
    last = _gids(ax, "snapshot")[-1]
    xs, ys, zs = last.get_data_3d()
    np.testing.assert_allclose([xs[-1], ys[-1], zs[-1]], goal * 1000)
    # first and last snapshots bold, the ones between faded
    alphas = [line.get_alpha() for line in _gids(ax, "snapshot")]
    assert alphas[0] == alphas[-1] == 1.0 and all(a < 1.0 for a in alphas[1:-1])


def test_arm_figure_equal_aspect_and_obstacles_inside(frames, obstacles):
    fig = arm_figure_3d(frames, obstacles, side_views=False)
    ax, views = _axes(fig)
    assert views == []
    ranges = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    aspect = np.asarray(ax.get_box_aspect(), dtype=float)
    np.testing.assert_allclose(aspect / aspect.max(), ranges / ranges.max(), rtol=1e-6)
    # every obstacle lies inside the box (nothing clipped), in mm; the floor z = 0 is shown
    lo = np.array([ax.get_xlim()[0], ax.get_ylim()[0], ax.get_zlim()[0]])
    hi = np.array([ax.get_xlim()[1], ax.get_ylim()[1], ax.get_zlim()[1]])
    for o in obstacles:
        c, r = o.center * 1000, o.radius * 1000
        d = c.size
        assert np.all(c - r >= lo[:d]) and np.all(c + r <= hi[:d])
    assert lo[2] <= 0.0
    assert hi[2] >= max(f[:, 2].max() for f in frames) * 1000
    # the cylinder spans the box's full height: its rims are on the floor and the top
    rims = sorted(float(line.get_data_3d()[2][0]) for line in _gids(ax, "obstacle-rim"))
    assert rims == pytest.approx([lo[2], hi[2]])


def test_arm_figure_single_frame_and_no_obstacles():
    pts = np.array([[0, 0, 0.1], [0, 0, 0.4], [0.3, 0, 0.4], [0.3, 0, 0.4], [0.5, 0.1, 0.2]])
    fig = arm_figure_3d(pts, [], link_radii=[0.04, 0.04, 0.0, 0.03])
    ax, views = _axes(fig)
    assert len(_gids(ax, "snapshot")) == 1
    assert _gids(ax, "obstacle-sphere") == [] and _gids(ax, "obstacle-cylinder") == []
    assert len(_gids(views[0], "capsule")) == 3          # the zero-radius link has no outline


def test_arm_figure_rejects_mismatched_frames(frames):
    bad = [frames[0], frames[1][:-1]]
    with pytest.raises(ValueError, match=r"frames\[1\] has 7 points but frames\[0\] has 8"):
        arm_figure_3d(bad, [])
    with pytest.raises(ValueError, match=r"frames\[0\] must have shape \(p, 3\)"):
        arm_figure_3d([frames[0][:, :2]], [])
    with pytest.raises(ValueError, match="frames is empty"):
        arm_figure_3d([], [])
    with pytest.raises(ValueError, match="link_radii must be one value or one per link"):
        arm_figure_3d(frames[:2], [], link_radii=[0.05, 0.05])
    with pytest.raises(ValueError, match=r"path must have shape \(p, 3\)"):
        arm_figure_3d(frames[:2], [], path=np.zeros((4, 2)))
    with pytest.raises(ValueError, match="goal must be 3 finite values"):
        arm_figure_3d(frames[:2], [], goal=[0.1, 0.2])
    with pytest.raises(ValueError, match="times has 3 values but there are 2 frames"):
        arm_figure_3d(frames[:2], [], times=[0, 1, 2])
    with pytest.raises(ValueError, match="non-finite"):
        arm_figure_3d([np.full((8, 3), np.nan)], [])


def test_tip_error_figure(tmp_path):
    t = np.linspace(0.0, 2.0, 200)
    pos = 0.3 * np.exp(-3 * t)
    pos[-1] = 0.0                                           # a zero has no place on a log axis
    ori = 0.4 * np.exp(-2 * t)
    out = tmp_path / "err.png"
    fig = tip_error_figure(t, pos, ori, tolerance_m=1e-3, out=out, orientation_tolerance_rad=np.radians(1))
    assert out.is_file() and out.stat().st_size > 5_000
    ax, twin = fig.axes
    assert ax.get_yscale() == "log" and twin.get_yscale() == "log"
    line = _gids(ax, "position-error")[0]
    np.testing.assert_allclose(line.get_ydata()[:-1], pos[:-1] * 1000)   # mm
    assert np.isnan(line.get_ydata()[-1])
    np.testing.assert_allclose(_gids(twin, "orientation-error")[0].get_ydata(), np.degrees(ori))
    assert _gids(ax, "tolerance")[0].get_ydata()[0] == pytest.approx(1.0)
    # without orientation: one axis, linear when the error stays within a factor of 20
    fig = tip_error_figure(t, 0.01 + 0.005 * np.cos(t))
    assert len(fig.axes) == 1 and fig.axes[0].get_yscale() == "linear"


def test_tip_error_figure_rejects_mismatched_lengths():
    t = np.linspace(0.0, 1.0, 10)
    with pytest.raises(ValueError, match=r"position_error_m must have shape \(10,\)"):
        tip_error_figure(t, np.zeros(9))
    with pytest.raises(ValueError, match=r"orientation_error_rad must have shape \(10,\)"):
        tip_error_figure(t, np.zeros(10), np.zeros((10, 1)))


def test_planar_figure_draws_what_a_top_view_draws(frames):
    """The planar arm figure and the top view of the 3-D figure are one drawing: same items,
    same coordinates (a planar input is the 3-D one in the plane z = 0)."""
    from fps_qp.plots import arm_figure_2d

    planar = [f[:, :2] for f in frames]
    tip = np.array([f[-1, :2] for f in frames])
    cylinders = [Obstacle([0.35, 0.25], 0.05), Obstacle([0.1, 0.4], 0.03)]
    kwargs = dict(path=tip, goal=tip[-1], trajectory_tip=tip, influence=0.02, times=np.arange(len(frames)) * 0.5)
    fig2d = arm_figure_2d(planar, cylinders, base=[0, 0], reach=0.9, **kwargs)
    [ax] = [a for a in fig2d.axes if a.get_label() != "<colorbar>"]
    lifted = {k: np.column_stack([v, np.zeros(len(v))]) if k in ("path", "trajectory_tip") else v
              for k, v in kwargs.items()}
    lifted["goal"] = [*tip[-1], 0.0]
    fig3d = arm_figure_3d([np.column_stack([f, np.zeros(len(f))]) for f in planar], cylinders, base=[0, 0, 0],
                          **lifted)
    top = _axes(fig3d)[1][0]
    for gid, count in [("obstacle-cylinder", 2), ("influence", 2), ("snapshot", 8), ("joints", 8), ("path", 1),
                       ("tip-trajectory", 1), ("start", 1), ("goal", 1), ("base", 1)]:
        assert len(_gids(ax, gid)) == len(_gids(top, gid)) == count, gid
    for mine, theirs in zip(_gids(ax, "snapshot"), _gids(top, "snapshot")):
        np.testing.assert_allclose(mine.get_xydata(), theirs.get_xydata())
    np.testing.assert_allclose(_gids(ax, "snapshot")[-1].get_xydata()[-1], tip[-1] * 1000)   # mm
    assert ax.get_aspect() == 1.0
    np.testing.assert_allclose(ax.get_xlim(), [-0.25 * 900, 1.08 * 900])   # the workspace around the base
    with pytest.raises(ValueError, match=r"frames\[0\] must have shape \(p, 3\)"):
        arm_figure_2d([np.zeros((4, 4))])


def test_potential_field_figure(tmp_path):
    from fps_qp.plots import potential_field_figure

    x, y = np.linspace(-0.2, 0.2, 41), np.linspace(-0.1, 0.3, 41)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    u = 0.5 * ((gx - 0.1) ** 2 + (gy - 0.2) ** 2) + 1e-3
    inside = np.hypot(gx, gy - 0.1) < 0.03
    u[inside] = np.inf
    path = np.column_stack([np.linspace(-0.15, 0.1, 10), np.linspace(0.0, 0.2, 10)])
    out = tmp_path / "field.png"
    fig = potential_field_figure(x, y, u, inside | (gx > 0.18), obstacles=[Obstacle([0.0, 0.1], 0.03)], path=path,
                                 start=path[0], goal=path[-1], out=out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ax = fig.axes[0]
    assert len(ax.collections) == 2                                   # the field and the blocked cells
    for gid in ("obstacle-cylinder", "path", "start", "goal"):
        assert len(_gids(ax, gid)) == 1, gid
    assert _gids(ax, "influence") == []                               # the field shows no d0
    fig = potential_field_figure(None, None, None, None, start=path[0], goal=path[-1], note="no field: why")
    assert any(t.get_text() == "no field: why" for t in fig.axes[0].texts)
