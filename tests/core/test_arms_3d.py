"""The 3-D core on real arms: kinematics, pose task, capsule distances, QP = closed form,
continuous joints, refused models, result files and scene checks.

Every check compares with something computed independently here: central differences,
Pinocchio transforms of points held fixed in a joint frame, the URDF's own XML, brute-force
distances, or Pinocchio's own ``integrate``.
"""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ElementTree

import numpy as np
import pinocchio as pin
import pytest

import fps_qp
from fps_qp.config import config_from_dict
from fps_qp.errors import ConfigError, UrdfError
from fps_qp.geometry import link_obstacle_pairs
from fps_qp.methods.solvers import available_solvers
from fps_qp.methods.wln import solve_closed_form
from fps_qp.example_robots import EXAMPLE_ROBOTS, example_robot_urdf
from fps_qp.robot import Robot
from fps_qp.build import build_robot
from fps_qp.scene import Obstacle, Scene
from fps_qp.task_space import TaskSpace, quaternion_of, rotation_of
from fps_qp.tasks import EndEffectorTask, Tick

from ..reference_objective import objective_reference

from ..conftest import EXPERIMENTS

PANDA_SPHERES = EXPERIMENTS / "panda_spheres.yaml"
EPS = 1e-6


# -- independent helpers ------------------------------------------------------------------

_ROBOTS: dict[str, Robot] = {}


def arm(name: str) -> Robot:
    """An example-robot-data arm, loaded once per session (never mutated by the tests)."""
    if name not in _ROBOTS:
        _ROBOTS[name] = Robot.from_example_robot_data(name)
    return _ROBOTS[name]


def pin_config(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration of angles ``q`` (one per velocity), built here from the
    joint models: ``(cos, sin)`` for a joint with nq = 2, the value itself otherwise."""
    out = np.empty(model.nq)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        angle = q[joint.idx_v]
        if joint.nq == 2:
            out[joint.idx_q:joint.idx_q + 2] = np.cos(angle), np.sin(angle)
        else:
            assert joint.nq == 1
            out[joint.idx_q] = angle
    return out


def random_q(robot: Robot, rng: np.random.Generator, spread: float = 0.9, wide: float = np.pi) -> np.ndarray:
    """Inside ``spread`` of the limits; a continuous joint anywhere in [-wide, wide]."""
    lo = np.where(np.isfinite(robot.lower), robot.lower, -wide)
    hi = np.where(np.isfinite(robot.upper), robot.upper, wide)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    return mid + spread * half * rng.uniform(-1, 1, robot.n)


def urdf_chain(path, end_effector: str) -> tuple[list[str], dict[str, str], dict[str, tuple[float, float]]]:
    """From the URDF's XML alone: the movable joints from the root to ``end_effector`` (a
    link, or a joint's child), their types, and the limits of the revolute ones."""
    root = ElementTree.parse(path).getroot()
    joints = root.findall("joint")          # not the <joint> references inside <transmission>
    by_child = {j.find("child").get("link"): j for j in joints}
    link = end_effector
    named = [j for j in joints if j.get("name") == end_effector]
    if named and end_effector not in {l.get("name") for l in root.findall("link")}:
        link = named[0].find("child").get("link")
    chain = []
    while link in by_child:
        joint = by_child[link]
        chain.append(joint)
        link = joint.find("parent").get("link")
    chain.reverse()
    movable = [j for j in chain if j.get("type") != "fixed"]
    names = [j.get("name") for j in movable]
    kinds = {j.get("name"): j.get("type") for j in movable}
    limits = {}
    for j in movable:
        lim = j.find("limit")
        if j.get("type") == "revolute" and lim is not None:
            limits[j.get("name")] = (float(lim.get("lower", 0.0)), float(lim.get("upper", 0.0)))
    return names, kinds, limits


def attached_point(robot: Robot, data: pin.Data, q: np.ndarray, link: int, local: np.ndarray) -> np.ndarray:
    """World position at ``q`` of a point held fixed in the frame of the joint that starts
    ``link`` (joint ``link + 1`` of the reduced model)."""
    pin.forwardKinematics(robot.model, data, pin_config(robot.model, q))
    return data.oMi[int(link) + 1].act(local)


def end_effector_placement(robot: Robot, data: pin.Data, q: np.ndarray) -> pin.SE3:
    pin.framesForwardKinematics(robot.model, data, pin_config(robot.model, q))
    return data.oMf[robot.frame_id].copy()


# -- 1. every example arm loads -----------------------------------------------------------

@pytest.mark.parametrize("name", list(EXAMPLE_ROBOTS))
def test_every_example_robot_loads_as_its_urdf_chain(name: str) -> None:
    robot = arm(name)
    path, frame = example_robot_urdf(name)
    names, kinds, limits = urdf_chain(path, frame)
    assert robot.n == len(robot.joint_names) == robot.model.nv
    assert robot.joint_names == names                       # the chain, root to tip, as in the XML
    continuous = np.array([kinds[j] == "continuous" for j in robot.joint_names])
    np.testing.assert_array_equal(robot.continuous, continuous)
    np.testing.assert_array_equal(np.isfinite(robot.lower), ~continuous)
    np.testing.assert_array_equal(np.isfinite(robot.upper), ~continuous)
    for i, joint in enumerate(robot.joint_names):
        if joint in limits:
            np.testing.assert_allclose([robot.lower[i], robot.upper[i]], limits[joint], rtol=0, atol=1e-12)
            assert robot.lower[i] < robot.upper[i]
    assert robot.link_lengths.shape == (robot.n,) and np.all(np.isfinite(robot.link_lengths))
    assert robot.reach > 0
    if name.startswith("panda"):
        assert not any("finger" in j for j in robot.joint_names)
        assert robot.n == 7


# -- 2. point and tip Jacobians by finite differences ------------------------------------

FD_ARMS = ["panda", "ur5", "kinova", "xarm7", "double_pendulum_continuous"]


@pytest.mark.parametrize("name", FD_ARMS)
def test_point_jacobians_match_differences_of_attached_points(name: str) -> None:
    robot = arm(name)
    data = robot.model.createData()
    rng = np.random.default_rng(sum(map(ord, name)))
    for _ in range(3):
        q = random_q(robot, rng, wide=2 * np.pi)   # kinova: continuous angles past pi too
        state = robot.state(q)
        links = rng.integers(0, robot.n, size=8)
        frac = rng.uniform(0, 1, size=8)
        starts, ends = state.joint_points[links], state.joint_points[links + 1]
        # On the segment, and off it (a capsule surface): both rigidly attached to the link.
        points = starts + frac[:, None] * (ends - starts) + rng.normal(0, 0.03, (8, 3))
        J = state.point_jacobians(points, links)
        assert J.shape == (8, 3, robot.n)
        pin.forwardKinematics(robot.model, data, pin_config(robot.model, q))
        locals_ = [data.oMi[int(link) + 1].actInv(points[p]) for p, link in enumerate(links)]
        for p, link in enumerate(links):
            local = locals_[p]
            np.testing.assert_allclose(attached_point(robot, data, q, link, local), points[p], atol=1e-14)
            fd = np.empty((3, robot.n))
            for k in range(robot.n):
                dq = np.zeros(robot.n)
                dq[k] = EPS
                fd[:, k] = (attached_point(robot, data, q + dq, link, local)
                            - attached_point(robot, data, q - dq, link, local)) / (2 * EPS)
            np.testing.assert_allclose(J[p], fd, rtol=0, atol=1e-8, err_msg=f"{name} link {link}")
            # The joints past the link do not move it: exactly zero columns.
            assert np.all(J[p][:, link + 1:] == 0)


@pytest.mark.parametrize("name", FD_ARMS)
def test_tip_jacobian_matches_differences_and_state_matches_reference(name: str) -> None:
    robot = arm(name)
    data = robot.model.createData()
    rng = np.random.default_rng(7 + len(name))
    for _ in range(3):
        q = random_q(robot, rng, wide=2 * np.pi)
        state = robot.state(q)
        fd = np.empty((3, robot.n))
        for k in range(robot.n):
            dq = np.zeros(robot.n)
            dq[k] = EPS
            fd[:, k] = (robot.tip_position(q + dq) - robot.tip_position(q - dq)) / (2 * EPS)
        np.testing.assert_allclose(state.tip_jacobian, fd, rtol=0, atol=1e-8)
        # Against Pinocchio's own frame Jacobian and placement, on a configuration built here.
        qp = pin_config(robot.model, q)
        ref_J = pin.computeFrameJacobian(robot.model, data, qp, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(state.tip_jacobian, ref_J[:3], rtol=0, atol=1e-12)
        placement = end_effector_placement(robot, data, q)
        np.testing.assert_allclose(state.tip, placement.translation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(state.tip_rotation, placement.rotation, rtol=0, atol=1e-12)
        pin.forwardKinematics(robot.model, data, qp)
        origins = np.array([data.oMi[j].translation for j in range(1, robot.model.njoints)])
        np.testing.assert_allclose(state.joint_points[:-1], origins, rtol=0, atol=1e-12)
        ref = robot.state_reference(q)
        for attr in ("joint_points", "tip", "tip_jacobian", "tip_rotation", "jacobian_world"):
            np.testing.assert_allclose(getattr(state, attr), getattr(ref, attr), rtol=0, atol=1e-12,
                                       err_msg=attr)


# -- 3. the pose task ---------------------------------------------------------------------

@pytest.mark.parametrize("name", ["panda", "ur5", "kinova"])
def test_pose_jacobian_matches_differences_of_position_and_rotation(name: str) -> None:
    robot = arm(name)
    data = robot.model.createData()
    task = TaskSpace("pose")
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = random_q(robot, rng)
        J = task.jacobian(robot.state(q))
        assert J.shape == (6, robot.n)
        for k in range(robot.n):
            dq = np.zeros(robot.n)
            dq[k] = EPS
            plus, minus = end_effector_placement(robot, data, q + dq), end_effector_placement(robot, data, q - dq)
            lin = (plus.translation - minus.translation) / (2 * EPS)
            ang = pin.log3(plus.rotation @ minus.rotation.T) / (2 * EPS)   # world-frame angular velocity
            np.testing.assert_allclose(J[:3, k], lin, rtol=0, atol=1e-8)
            np.testing.assert_allclose(J[3:, k], ang, rtol=0, atol=1e-8)
            # One-sided, as the brief states it: log3(R(q + eps e_k) R(q)^T) / eps.
            here = end_effector_placement(robot, data, q)
            np.testing.assert_allclose(J[3:, k], pin.log3(plus.rotation @ here.rotation.T) / EPS,
                                       rtol=0, atol=1e-5)


@pytest.mark.parametrize("name", ["panda", "kinova"])
def test_pose_error_is_the_translation_and_the_rotation_vector(name: str) -> None:
    robot = arm(name)
    task = TaskSpace("pose")
    rng = np.random.default_rng(11)
    for _ in range(4):
        state = robot.state(random_q(robot, rng))
        measure = task.measure(state)
        assert measure.shape == (7,) and np.isclose(np.linalg.norm(measure[3:]), 1.0, atol=1e-12)
        np.testing.assert_allclose(task.error(state, measure), 0.0, atol=1e-12)
        for size in (1e-3, 0.3):
            omega = rng.normal(size=3)
            omega *= size / np.linalg.norm(omega)
            shift = rng.normal(0, 0.01, 3)
            R_d = pin.exp3(omega) @ state.tip_rotation          # rotated by omega, in world axes
            target = np.concatenate([state.tip + shift, quaternion_of(R_d)])
            np.testing.assert_allclose(rotation_of(target[3:]), R_d, atol=1e-12)
            error = task.error(state, target)
            np.testing.assert_allclose(error[:3], shift, rtol=0, atol=1e-14)
            np.testing.assert_allclose(error[3:], omega, rtol=0, atol=1e-10 * max(1.0, size / 1e-3))
        # And the error's rate is minus the Jacobian times qdot (the loop's sign convention).
        q = state.q
        qdot = rng.normal(size=robot.n)
        target = measure.copy()
        rate = (task.error(robot.state(q + EPS * qdot), target)
                - task.error(robot.state(q - EPS * qdot), target)) / (2 * EPS)
        np.testing.assert_allclose(rate, -task.jacobian(state) @ qdot, rtol=0, atol=1e-7)


def _turned_target(state, rng: np.random.Generator, angle: float) -> np.ndarray:
    """A pose target 1 cm from the tip, its orientation turned by ``angle`` [rad] about a random axis."""
    axis = rng.normal(size=3)
    R_d = pin.exp3(angle * axis / np.linalg.norm(axis)) @ state.tip_rotation
    return np.concatenate([state.tip + rng.normal(0, 0.01, 3), quaternion_of(R_d)])


@pytest.mark.parametrize("name", ["panda", "ur5", "kinova"])
def test_pose_task_jacobian_is_the_exact_derivative_of_the_log3_error(name: str) -> None:
    # -de/dq by central differences of the error itself, at rotation errors up to 2.5 rad:
    # the rotation rows are Jlog3(E) J_omega, not J_omega (exact only at E = I).
    robot = arm(name)
    task = EndEffectorTask(1.0, TaskSpace("pose"))
    rng = np.random.default_rng(7)
    for angle in (0.0, 0.3, 1.0, 2.0, 2.5):
        q = random_q(robot, rng)
        state = robot.state(q)
        task.set_target(_turned_target(state, rng, angle))
        J = task.jacobian(state)
        assert abs(np.linalg.norm(task.error(state)[3:]) - angle) < 1e-9
        fd = np.empty_like(J)
        for k in range(robot.n):
            dq = np.zeros(robot.n)
            dq[k] = EPS
            fd[:, k] = -(task.error(robot.state(q + dq)) - task.error(robot.state(q - dq))) / (2 * EPS)
        np.testing.assert_allclose(J, fd, rtol=0, atol=1e-7, err_msg=f"{angle} rad")
        frame = task.space.jacobian(state)          # J_omega alone: the frame's angular rows
        mismatch = np.linalg.norm(frame[3:] - fd[3:], 2) / np.linalg.norm(fd[3:], 2)
        assert mismatch > 0.1 * angle or angle == 0.0, (angle, mismatch)   # the test can tell them apart


def test_pose_rotation_rows_default_to_the_tolerances_ratio() -> None:
    # 5 mm of position error cost what 2 deg of rotation error does, by default; task_axes overrides.
    space = TaskSpace("pose", orientation_tolerance=np.radians(2.0))
    task = EndEffectorTask(1e5, space, tolerance=0.005)
    ratio = (0.005 / np.radians(2.0)) ** 2
    np.testing.assert_allclose(task.axes, [1, 1, 1, ratio, ratio, ratio], rtol=1e-15)
    error = np.array([0.005, 0, 0, 0, 0, 0]), np.array([0, 0, 0, 0, np.radians(2.0), 0])
    costs = [e @ (task.axes * e) for e in error]
    assert costs[0] == pytest.approx(costs[1], rel=1e-12)
    for kind in ("planar", "position"):
        np.testing.assert_array_equal(EndEffectorTask(1e5, TaskSpace(kind)).axes, 1.0)
    config = fps_qp.load_config(PANDA_SPHERES, ["controller.task=pose", "controller.tolerance=0.004",
                                                "controller.orientation_tolerance_deg=4"])
    built = fps_qp.Controller.from_config(config).target_task.axes
    np.testing.assert_allclose(built[3:], (0.004 / np.radians(4.0)) ** 2, rtol=1e-15)
    given = config.replace({"weights.task_axes": [1, 1, 1, 2, 2, 2]})
    np.testing.assert_array_equal(fps_qp.Controller.from_config(given).target_task.axes, [1, 1, 1, 2, 2, 2])


@pytest.mark.parametrize("name", ["panda", "ur5", "kinova"])
def test_the_ggpm_null_space_term_is_an_exact_projector_for_position_and_pose(name: str) -> None:
    # J N v = 0 to rounding with N from the SVD, for the position task and the pose task
    # (its Jlog3 rows, at a 1 rad rotation error), and a GGPM step with no primary error
    # moves neither the tip nor the hand's rotation error.
    from fps_qp.methods.gradient_projection import GradientProjection, null_space_projection
    from fps_qp.methods.potential import SecondaryPotential

    robot = arm(name)
    rng = np.random.default_rng(19)
    potential = SecondaryPotential(robot.lower, robot.upper, 1.0, 0.0, 1.0)
    for kind in ("position", "pose"):
        task = EndEffectorTask(1e5, TaskSpace(kind))
        for _ in range(4):
            state = robot.state(random_q(robot, rng))
            target = task.space.measure(state)
            task.set_target(_turned_target(state, rng, 1.0) if kind == "pose" else target)
            J = task.jacobian(state)
            for v in rng.normal(size=(4, robot.n)):
                Nv = null_space_projection(J, v)
                assert np.linalg.norm(J @ Nv) <= 1e-14 * np.linalg.norm(J, 2) * np.linalg.norm(v)
                np.testing.assert_allclose(null_space_projection(J, Nv), Nv, atol=1e-14 * np.linalg.norm(v))
            task.set_target(target)                                   # no primary error
            tick = Tick(state, link_obstacle_pairs(state, Scene(np.zeros(3))), 0.01)
            qdot = GradientProjection(potential, alpha=1.0, damping=np.sqrt(50 / 1e5)).step(tick, [task], [])
            # (the "zero" error is a quaternion round trip, ~1e-16, which the primary term maps too)
            assert np.linalg.norm(task.jacobian(state) @ qdot) <= 1e-13 + 1e-11 * np.linalg.norm(qdot)


# -- 4. capsule distances -----------------------------------------------------------------

def _scene_near(robot: Robot, state, rng: np.random.Generator,
                shapes: tuple[str, ...] = ("sphere", "sphere", "cylinder", "cylinder")) -> Scene:
    """Obstacles (two spheres and two vertical cylinders) 8-20 cm from random points of the arm."""
    obstacles = []
    solid = robot.solid_links
    for shape in shapes:
        link = int(rng.choice(solid))
        anchor = state.joint_points[link] + rng.uniform(0.2, 0.8) * (state.joint_points[link + 1]
                                                                     - state.joint_points[link])
        direction = rng.normal(size=3)
        if shape == "cylinder":
            direction[2] = 0.0
        direction /= np.linalg.norm(direction)
        centre = anchor + rng.uniform(0.08, 0.2) * direction
        radius = rng.uniform(0.02, 0.04)
        obstacles.append(Obstacle(centre if shape == "sphere" else centre[:2], radius, shape))
    return Scene(goal=np.zeros(3), obstacles=tuple(obstacles), obstacle_influence=0.05)


def _unclamped_t(state, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Projection parameter of each (link, obstacle) pair before clamping, and the weighted
    squared link length, link-major (computed here, not read from the pairs)."""
    n, k = state.q.size, len(scene.obstacles)
    t = np.empty((n, k))
    length2 = np.empty((n, k))
    for i in range(n):
        s, e = state.joint_points[i], state.joint_points[i + 1]
        for j, o in enumerate(scene.obstacles):
            d = o.center.size
            seg = (e - s)[:d]
            length2[i, j] = seg @ seg
            t[i, j] = (o.center - s[:d]) @ seg / length2[i, j] if length2[i, j] > 0 else 0.0
    return t.reshape(-1), length2.reshape(-1)


def _brute_clearance(state, scene: Scene, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clearance of each pair from 2001 samples along the segment, and the centre/axis distance."""
    u = np.linspace(0.0, 1.0, 2001)[:, None]
    out, dist = [], []
    for i in range(state.q.size):
        s, e = state.joint_points[i], state.joint_points[i + 1]
        samples = s + u * (e - s)
        for o in scene.obstacles:
            d = o.center.size   # sphere: 3-D distance to the centre; cylinder: x-y distance to the axis
            m = float(np.min(np.linalg.norm(samples[:, :d] - o.center, axis=1)))
            dist.append(m)
            out.append(m - o.radius - radii[i])
    return np.array(out), np.array(dist)


@pytest.mark.parametrize("name, model", [
    ("panda", "capsules"), ("ur5", "capsules"),
    ("panda", "segments"),             # no radii, spheres and cylinders: the 3-D path too
    ("ur5", "segments-cylinders"),     # no radii, cylinders only: the planar kernel, on a 3-D arm
])
def test_capsule_clearances_and_their_rows_match_differences_and_brute_force(name: str, model: str) -> None:
    robot = arm(name)
    radii = np.random.default_rng(1).uniform(0.02, 0.06, robot.n) if model == "capsules" else np.zeros(robot.n)
    shapes = ("cylinder",) * 4 if model == "segments-cylinders" else ("sphere", "sphere", "cylinder", "cylinder")
    rng = np.random.default_rng(sum(map(ord, name)) + 5)
    tested_rate = tested_value = 0
    for _ in range(4):
        q = random_q(robot, rng, spread=0.7)
        state = robot.state(q)
        scene = _scene_near(robot, state, rng, shapes)
        pairs = link_obstacle_pairs(state, scene, radii)
        k = len(scene.obstacles)
        assert len(pairs) == robot.n * k
        np.testing.assert_array_equal(pairs.link, np.repeat(np.arange(robot.n), k))
        np.testing.assert_array_equal(pairs.obstacle, np.tile(np.arange(k), robot.n))

        # The clearance itself, against brute force along the segment.
        brute, centre_dist = _brute_clearance(state, scene, radii)
        far = centre_dist > 0.01          # sampling error (h/2)^2 / (2 d) < 1e-6 m
        assert far.sum() >= len(pairs) - 2
        assert np.all(brute[far] >= pairs.clearance[far] - 1e-12)    # the true minimum is below every sample
        np.testing.assert_allclose(pairs.clearance[far], brute[far], rtol=0, atol=1e-6)
        tested_value += int(far.sum())

        # Its rate along a random qdot is -(rows @ qdot), where the closest point is stable.
        rows = pairs.rows(state)
        assert rows.shape == (len(pairs), robot.n)
        t, length2 = _unclamped_t(state, scene)
        degenerate = (length2 > 0) & (length2 < 1e-6)   # a link (nearly) along a cylinder's axis
        stable = ~degenerate & (np.abs(t) > 1e-3) & (np.abs(t - 1) > 1e-3) & far
        for _ in range(2):
            qdot = rng.normal(size=robot.n)
            h = 1e-6
            plus = link_obstacle_pairs(robot.state(q + h * qdot), scene, radii).clearance
            minus = link_obstacle_pairs(robot.state(q - h * qdot), scene, radii).clearance
            rate = (plus - minus) / (2 * h)
            np.testing.assert_allclose(rate[stable], -(rows @ qdot)[stable], rtol=0, atol=1e-7)
        tested_rate += int(stable.sum())
        interior = stable & (t > 0) & (t < 1)
        assert interior.any()             # some closest points strictly inside a segment
    assert tested_rate >= 40 and tested_value >= 60


# -- 5. the QP without hard constraints is the closed form --------------------------------

def _panda_config(solver: str, task: str = "auto") -> fps_qp.Config:
    return fps_qp.load_config(PANDA_SPHERES, [f"controller.solver={solver}", "controller.hard_joint_limits=false",
                                              f"controller.task={task}"])


def _near_sphere_tick(controller: fps_qp.Controller) -> Tick:
    """A tick, as the controller builds it, at a Panda configuration a few cm from a sphere,
    with the target a little away from the tip."""
    robot, scene = controller.robot, controller.scene
    rng = np.random.default_rng(2024)
    q0 = controller.q0
    for _ in range(5000):
        q = np.clip(q0 + rng.normal(0, 0.5, robot.n), robot.lower + 0.05, robot.upper - 0.05)
        here = controller.evaluate(q)
        if 0.005 < here.pairs.clearance.min() < 0.6 * scene.obstacle_influence:
            break
    else:  # pragma: no cover
        pytest.fail("no configuration near the spheres found")
    target = controller.space.measure(here.state)
    controller.set_target(target[:3] + np.array([0.01, -0.02, 0.015]),
                          target[3:] if controller.space.kind == "pose" else None)
    return Tick(here.state, here.pairs, 0.01)


@pytest.mark.parametrize("task", ["auto", "pose"])
@pytest.mark.parametrize("solver", available_solvers())
def test_unconstrained_qp_equals_the_closed_form_on_the_panda(solver: str, task: str) -> None:
    closed = fps_qp.Controller.from_config(_panda_config("closed-form", task))
    assert closed.robot.n == 7 and np.all(closed.robot.link_radii == 0.06)
    tick = _near_sphere_tick(closed)
    assert closed.target_task.jacobian(tick.state).shape == ((3 if task == "auto" else 6), 7)
    qp = fps_qp.Controller.from_config(_panda_config(solver, task))
    assert closed.method.solver_name == "closed-form" and qp.method.solver_name == solver
    assert qp.limits == []
    qp.target_task.set_target(closed.target_task.target)
    expected = closed.method.step(tick, closed.tasks, [])
    # The closed form is the minimiser of the objective the tasks define, written from the equations.
    H, c = objective_reference(closed.tasks, tick)
    np.testing.assert_allclose(H @ expected, c, rtol=0, atol=1e-9 * np.linalg.norm(c))
    np.testing.assert_allclose(expected, np.linalg.solve(H, c), rtol=1e-9, atol=0)
    assert np.linalg.norm(expected) > 0
    got = qp.method.step(tick, qp.tasks, [])
    rtol = 1e-4 if solver == "osqp" else 1e-7
    assert np.linalg.norm(got - expected) <= rtol * np.linalg.norm(expected), (got, expected)


def test_the_obstacle_task_is_active_at_the_qp_test_state() -> None:
    closed = fps_qp.Controller.from_config(_panda_config("closed-form"))
    tick = _near_sphere_tick(closed)
    far = Tick(tick.state, tick.pairs.select(np.zeros(len(tick.pairs), dtype=bool)), tick.dt)
    H_near, c_near = objective_reference(closed.tasks, tick)
    H_far, _ = objective_reference(closed.tasks, far)
    # The pairs within d0 add to H, and change the step: the QP comparison sees the obstacle rows.
    assert np.linalg.norm(H_near - H_far) > 1e-3 * np.linalg.norm(H_far)
    assert not np.allclose(solve_closed_form(H_near, c_near), closed.method.step(far, closed.tasks, []),
                           rtol=1e-3, atol=0)


# -- 6. continuous joints -----------------------------------------------------------------

def test_continuous_joints_integrate_as_pinocchio_and_wrap() -> None:
    robot = arm("kinova")
    assert robot.continuous.any() and robot.model.nq > robot.n
    rng = np.random.default_rng(99)
    cont = np.flatnonzero(robot.continuous)
    for _ in range(20):
        q = random_q(robot, rng, wide=3 * np.pi)
        q[cont[0]] = rng.choice([-1, 1]) * rng.uniform(np.pi + 0.1, 3 * np.pi)   # |q| > pi for sure
        v = rng.normal(0, 3, robot.n)
        dt = rng.uniform(0.001, 0.5)
        np.testing.assert_allclose(robot.pinocchio_q(q), pin_config(robot.model, q), rtol=0, atol=1e-15)
        after = robot.pinocchio_q(robot.integrate(q, v, dt))
        ref = pin.integrate(robot.model, robot.pinocchio_q(q), v * dt)
        np.testing.assert_allclose(after, ref, rtol=0, atol=1e-12)
        # The difference back is the velocity times dt, modulo a turn (pinocchio's on SO(2)).
        back = pin.difference(robot.model, robot.pinocchio_q(q), after) - v * dt
        np.testing.assert_allclose(np.angle(np.exp(1j * back)), 0.0, rtol=0, atol=1e-10)
        for j in cont:
            turned = q.copy()
            turned[j] += 2 * np.pi
            a, b = robot.state(q), robot.state(turned)
            np.testing.assert_allclose(b.tip, a.tip, rtol=0, atol=1e-12)
            np.testing.assert_allclose(b.joint_points, a.joint_points, rtol=0, atol=1e-12)
            np.testing.assert_allclose(b.tip_rotation, a.tip_rotation, rtol=0, atol=1e-12)
            np.testing.assert_allclose(robot.tip_position(turned), robot.tip_position(q), rtol=0, atol=1e-12)


# -- 7. a floating base is refused --------------------------------------------------------

FLOATING_URDF = """<?xml version="1.0"?>
<robot name="floaty">
  <link name="world"/>
  <link name="base"/>
  <joint name="base_float" type="floating">
    <parent link="world"/>
    <child link="base"/>
  </joint>
  <link name="link1"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_joint" type="fixed">
    <parent link="link1"/>
    <child link="tip"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
</robot>
"""


def test_a_floating_base_is_refused() -> None:
    with pytest.raises(UrdfError, match="floating"):
        Robot.from_urdf_string(FLOATING_URDF)


def test_a_floating_base_through_the_cli_is_one_line_and_exit_2(tmp_path, capfd) -> None:
    from fps_qp.cli import main

    (tmp_path / "floaty.urdf").write_text(FLOATING_URDF)
    cfg = tmp_path / "floaty.yaml"
    cfg.write_text("robot:\n  urdf: floaty.urdf\nscene:\n  goal: [0.1, 0.1, 0.1]\n")
    out = tmp_path / "never"
    code = main(["run", str(cfg), "--out", str(out), "--quiet"])
    captured = capfd.readouterr()
    assert code == 2
    err = captured.err
    assert err.count("\n") == 1 and err.startswith("fps-qp: error: "), err
    assert "floating" in err and "Traceback" not in err + captured.out
    assert not out.exists()


# -- 8. locked joints ---------------------------------------------------------------------

@pytest.mark.parametrize("locked, words", [
    ({"no_such_joint": 0.0}, "no_such_joint"),
    ({"panda_joint3": 0.1}, "panda_joint3"),
    ({"panda_finger_joint1": 0.5}, "outside its limits"),
    ({"panda_finger_joint1": -0.01}, "outside its limits"),
])
def test_bad_locked_joints_name_the_key(locked: dict, words: str) -> None:
    config = config_from_dict({"robot": {"example_robot_data": "panda", "locked_joints": locked},
                               "scene": {"goal": [0.4, 0.2, 0.4]}})
    with pytest.raises(ConfigError) as info:
        build_robot(config)
    assert info.value.key == "robot.locked_joints"
    assert words in str(info.value) and "robot.locked_joints" in str(info.value)


def test_good_locked_joints_build_the_same_chain() -> None:
    config = config_from_dict({"robot": {"example_robot_data": "panda",
                                         "locked_joints": {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.01}},
                               "scene": {"goal": [0.4, 0.2, 0.4]}})
    robot = build_robot(config)
    assert robot.joint_names == arm("panda").joint_names
    q = random_q(robot, np.random.default_rng(0))
    np.testing.assert_allclose(robot.tip_position(q), arm("panda").tip_position(q), rtol=0, atol=1e-14)


# -- 9. result files of a 3-D run ---------------------------------------------------------

def _read_csv(path) -> tuple[list[str], np.ndarray]:
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float).reshape(len(rows) - 1, len(rows[0]))


def test_trajectory_csv_of_a_3d_run(tmp_path) -> None:
    config = fps_qp.load_config(PANDA_SPHERES, ["controller.max_iterations=30"])
    result = fps_qp.run(config, out_dir=tmp_path)
    path, frame = example_robot_urdf("panda")
    names, _, _ = urdf_chain(path, frame)
    assert len(names) == 7
    header, data = _read_csv(tmp_path / "trajectory.csv")
    assert header == ["iteration", "t", "waypoint", *names, "ee_x", "ee_y", "ee_z"]
    doc = json.loads((tmp_path / "result.json").read_text())
    assert doc["task_space"] == "position" and doc["joint_names"] == names
    assert data.shape[0] == result.iterations + 1 >= 2
    np.testing.assert_allclose(data[0, 3:10], np.radians(config.robot.initial_q_deg), rtol=0, atol=1e-15)
    robot = arm("panda")
    for row in data[[0, len(data) // 2, -1]]:
        np.testing.assert_allclose(robot.tip_position(row[3:10]), row[10:13], rtol=0, atol=1e-13)
    path_header, path_rows = _read_csv(tmp_path / "path.csv")
    assert path_header == ["x", "y", "z"] and path_rows.shape == (doc["waypoints"], 3)
    np.testing.assert_allclose(path_rows[-1], config.scene.goal, atol=1e-12)


def test_trajectory_csv_of_a_3d_pose_run(tmp_path) -> None:
    robot = arm("panda")
    config = fps_qp.load_config(PANDA_SPHERES, ["controller.max_iterations=30"])
    start = robot.state(np.radians(config.robot.initial_q_deg)).tip_rotation
    goal_q = quaternion_of(pin.exp3(np.array([0.0, 0.0, 0.3])) @ start)
    config = config.replace({"controller.task": "pose", "scene.goal_orientation": [float(v) for v in goal_q]})
    fps_qp.run(config, out_dir=tmp_path)
    names = robot.joint_names
    header, data = _read_csv(tmp_path / "trajectory.csv")
    assert header == ["iteration", "t", "waypoint", *names, "ee_x", "ee_y", "ee_z",
                      "ee_qx", "ee_qy", "ee_qz", "ee_qw"]
    assert json.loads((tmp_path / "result.json").read_text())["task_space"] == "pose"
    np.testing.assert_allclose(np.linalg.norm(data[:, 13:17], axis=1), 1.0, rtol=0, atol=1e-12)
    for row in data[[0, -1]]:   # the stored orientation is the end-effector's, up to the sign of q
        np.testing.assert_allclose(rotation_of(row[13:17]), robot.state(row[3:10]).tip_rotation, atol=1e-12)
    path_header, path_rows = _read_csv(tmp_path / "path.csv")
    assert path_header == ["x", "y", "z", "qx", "qy", "qz", "qw"]
    np.testing.assert_allclose(np.linalg.norm(path_rows[:, 3:], axis=1), 1.0, rtol=0, atol=1e-12)
    assert abs(abs(path_rows[-1, 3:] @ goal_q) - 1.0) < 1e-12


# -- 10. scene checks in 3-D --------------------------------------------------------------

def _panda_run(overrides: dict) -> fps_qp.RunResult:
    config = fps_qp.load_config(PANDA_SPHERES, ["controller.max_iterations=5"]).replace(overrides)
    return fps_qp.run(config)


def test_goal_beyond_reach_is_unreachable() -> None:
    robot = arm("panda")
    config = fps_qp.load_config(PANDA_SPHERES)
    base = robot.state(np.radians(config.robot.initial_q_deg)).joint_points[0]
    direction = np.array([0.6, 0.5, 0.3]) / np.linalg.norm([0.6, 0.5, 0.3])
    goal = base + (robot.reach + 0.02) * direction
    result = _panda_run({"scene.goal": goal.tolist()})
    assert result.status == "failed" and result.reason_code == "goal_unreachable" and result.iterations == 0
    inside = base + (robot.reach - 0.3) * direction     # the same direction, within reach: not refused so
    assert _panda_run({"scene.goal": inside.tolist()}).reason_code != "goal_unreachable"


def test_goal_inside_a_sphere() -> None:
    spheres = [{"shape": "sphere", "center": [0.45, 0.36, 0.31], "radius": 0.05}]
    result = _panda_run({"scene.obstacles": spheres})
    assert result.status == "failed" and result.reason_code == "goal_in_obstacle" and result.iterations == 0


def test_start_with_a_sphere_on_a_link_is_in_collision() -> None:
    robot = arm("panda")
    config = fps_qp.load_config(PANDA_SPHERES)
    points = robot.state(np.radians(config.robot.initial_q_deg)).joint_points
    link = int(np.argmax(robot.link_lengths))
    centre = (points[link] + points[link + 1]) / 2 + np.array([0.0, 0.07, 0.0])   # outside the segment,
    spheres = [{"shape": "sphere", "center": centre.tolist(), "radius": 0.02}]    # inside the 6 cm capsule
    result = _panda_run({"scene.obstacles": spheres})
    assert result.status == "failed" and result.reason_code == "start_in_collision" and result.iterations == 0
    # Without the capsule radius the same sphere is clear of the segment: no collision at the start.
    thin = _panda_run({"scene.obstacles": spheres, "robot.link_radii": [0.0]})
    assert thin.reason_code != "start_in_collision"


def test_a_3d_goal_on_a_planar_chain_names_scene_goal() -> None:
    config = config_from_dict({"robot": {"planar_chain": {"links": 5, "link_length": 0.067}},
                               "scene": {"goal": [0.1, 0.1, 0.0]}})
    with pytest.raises(ConfigError) as info:
        fps_qp.run(config)
    assert info.value.key == "scene.goal" and "planar" in str(info.value)
