"""DAQP's C solver called from the compiled kernel (``methods/daqp_direct.py``) is
``daqp.solve`` bit for bit.

The reference is ``daqp.solve`` with the arrays qpsolvers (and the warm backend's fallback
branch) build, then the projection the method applies (``np.minimum(np.maximum(x, lb), ub)``):
random problems with active boxes and rows, infinite and one-sided boxes, no box, infeasible
ones; the settings; the buffers kept across shape changes; the step through the method;
the fallback when the installed DAQP's struct layout is not a known one.
"""

from __future__ import annotations

import ctypes
import dataclasses
import inspect
from importlib.metadata import version

import numpy as np
import pytest

daqp = pytest.importorskip("daqp")

from fps_qp.compiled import COMPILED, interpreted  # noqa: E402
from fps_qp.controller import Controller  # noqa: E402
from fps_qp.errors import NoSolutionFound  # noqa: E402
from fps_qp.limits import JointPositionLimit, JointVelocityLimit, ObstacleDamper  # noqa: E402
from fps_qp.loop import LoopSettings, run_loop  # noqa: E402
from fps_qp.methods import daqp_direct  # noqa: E402
from fps_qp.methods.daqp_direct import LAYOUTS, DirectDaqp, load_direct_daqp  # noqa: E402
from fps_qp.methods.solvers import load_profile  # noqa: E402
from fps_qp.methods.warm import DaqpWarm  # noqa: E402
from fps_qp.methods.wln import WeightedLeastNorm  # noqa: E402
from fps_qp.scene import Obstacle, Scene  # noqa: E402
from fps_qp.tasks import DampingTask, EndEffectorTask, JointLimitTask, ObstacleTask  # noqa: E402

from ..conftest import make_step  # noqa: E402

INSTALLED = version("daqp")
PROFILE = dict(load_profile("daqp").settings)   # primal_tol 1e-12
INF = 1e30   # DAQP_INF: what qpsolvers and the fallback put where a bound is missing


def direct_daqp(settings: dict = PROFILE) -> DirectDaqp:
    """The direct path, or a skip when this DAQP (or this build) has none by design."""
    direct = load_direct_daqp(settings)
    if direct is None:
        if INSTALLED in LAYOUTS and COMPILED:
            pytest.fail(f"daqp {INSTALLED} is in LAYOUTS {LAYOUTS} but load_direct_daqp returned None")
        pytest.skip(f"no direct DAQP path (daqp {INSTALLED}, LAYOUTS {LAYOUTS}, compiled={COMPILED})")
    return direct


def reference(H, c, G, h, lb, ub, project=True, **settings):
    """``daqp.solve`` on the arrays of qpsolvers' DAQP interface (and of ``DaqpWarm``'s
    fallback), then the method's projection onto the box. Returns ``(x, exit flag)``."""
    n = c.size
    k = 0 if G is None else G.shape[0]
    ms = 0 if lb is None and ub is None else n
    m = ms + k
    if k == 0 and lb is not None and ub is not None:
        bupper, blower = np.array(ub, dtype=float), np.array(lb, dtype=float)
    else:
        bupper, blower = np.empty(m), np.full(m, -INF)
        if ms:
            bupper[:ms] = ub if ub is not None else INF
            if lb is not None:
                blower[:ms] = lb
        if k:
            bupper[ms:] = h
    A = np.ascontiguousarray(G, dtype=float) if k else np.zeros((0, n))
    x, _, flag, _ = daqp.solve(np.ascontiguousarray(H, dtype=float), np.negative(c), A, bupper, blower,
                               np.zeros(m, dtype=np.intc), **settings)
    x = np.array(x, dtype=float)
    if project and flag > 0 and ms and np.isfinite(x).all():
        x = np.minimum(np.maximum(x, blower[:ms]), bupper[:ms])
    return x, flag


def random_problem(rng: np.random.Generator, n: int, k: int, box: str, infeasible: bool = False):
    """A strictly convex QP with ``k`` rows and a box of kind ``box`` (``both``, ``lower``,
    ``upper``, ``none``); large ``c`` and small bounds make boxes and rows active."""
    A = rng.normal(size=(n, n))
    H = A @ A.T + rng.choice([1e-3, 0.1, 1.0]) * np.eye(n)
    c = rng.choice([0.1, 10.0, 100.0]) * rng.normal(size=n)
    lb, ub = -np.abs(rng.normal(size=n)), np.abs(rng.normal(size=n))
    at_zero = rng.random(n) < 0.1              # a joint at a position limit: a bound of 0
    lb[at_zero & (rng.random(n) < 0.5)] = 0.0
    ub[at_zero & (lb < 0)] = 0.0
    free = rng.random(n) < 0.2                 # continuous joints
    lb[free], ub[free] = -np.inf, np.inf
    G = h = None
    if k:
        G = rng.normal(size=(k, n))
        h = rng.choice([0.01, 1.0]) * np.abs(rng.normal(size=k))
        if k > 1 and rng.random() < 0.2:
            h[0] = np.inf                      # a row that never binds
    if infeasible:
        kind = rng.integers(3) if box == "both" else 1
        if kind == 0 or k < 2:                 # an inverted box (or contradictory rows below)
            if box == "none" or k < 2:
                lb, ub = -np.ones(n), np.ones(n)
                box = "both"
            j = rng.integers(n)
            lb[j], ub[j] = 1.0, -1.0
        elif kind == 1:                        # g x <= -1 and -g x <= -1
            G[1], h[0], h[1] = -G[0], -1.0, -1.0
        else:                                  # a row the box cannot meet: x_0 >= 2 with x_0 <= ub_0 < 2
            G[0] = 0.0
            G[0, 0], h[0] = -1.0, -2.0
            lb[0], ub[0] = -1.0, 1.0
    if box in ("none", "upper"):
        lb = None
    if box in ("none", "lower"):
        ub = None
    return H, c, G, h, lb, ub


def problems(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for i in range(count):
        n = int(rng.integers(1, 31))
        k = int(rng.integers(0, 6))
        box = ("both", "both", "lower", "upper", "none")[i % 5]
        if box == "none" and k == 0:
            k = int(rng.integers(1, 6))       # no box with rows (one case without either below)
        yield random_problem(rng, n, k, box, infeasible=i % 7 == 3)


def assert_same(got, expected, problem) -> None:
    """The same exit flag and, when solved, the same x bit for bit (a zero's sign included)."""
    (x, flag), (x_ref, flag_ref) = got, expected
    assert flag == flag_ref, (flag, flag_ref, problem)
    if flag_ref > 0:
        x, x_ref = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(x_ref, dtype=float)
        assert x.shape == x_ref.shape and np.array_equal(x.view(np.int64), x_ref.view(np.int64)), \
            (x, x_ref, x - x_ref, problem)


# -- bit identity ----------------------------------------------------------------------------

def test_assert_same_tells_the_sign_of_zero() -> None:
    assert_same((np.array([0.0, -0.0]), 1), (np.array([0.0, -0.0]), 1), None)
    with pytest.raises(AssertionError):
        assert_same((np.array([0.0, 0.0]), 1), (np.array([0.0, -0.0]), 1), None)
    with pytest.raises(AssertionError):
        assert_same((np.array([np.nan]), 1), (np.array([1.0]), 1), None)


def test_random_problems_match_daqp_solve() -> None:
    direct = direct_daqp()
    seen = {"box active": 0, "row active": 0, "infeasible": 0, "optimal": 0}
    for problem in problems(seed=1, count=420):
        H, c, G, h, lb, ub = problem
        before = [None if a is None else a.copy() for a in problem]
        expected = reference(*problem, **PROFILE)
        got = direct.solve(*problem)
        assert_same(got, expected, problem)
        for a, b in zip(problem, before):         # the inputs are only read
            assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True)
        x, flag = expected
        if flag <= 0:
            seen["infeasible"] += 1
            continue
        seen["optimal"] += 1
        seen["box active"] += bool(lb is not None and np.any(x == lb)) or bool(ub is not None and np.any(x == ub))
        seen["row active"] += bool(G is not None and np.any(np.abs(G @ x - h) <= 1e-9 * (1 + np.abs(h))))
    # The generator exercises what it claims to (else this test would pass vacuously).
    assert seen["infeasible"] >= 30 and seen["box active"] >= 100 and seen["row active"] >= 50, seen


@pytest.mark.parametrize("box", ["both", "lower", "upper", "none"])
def test_each_box_kind_matches_daqp_solve(box: str) -> None:
    direct = direct_daqp()
    rng = np.random.default_rng(7)
    for n, k in [(1, 0), (1, 2), (7, 0), (7, 3), (30, 5)]:
        if box == "none" and k == 0:
            k = 1
        problem = random_problem(rng, n, k, box)
        assert_same(direct.solve(*problem), reference(*problem, **PROFILE), problem)


def test_no_constraints_at_all_is_the_unconstrained_minimum() -> None:
    direct = direct_daqp()
    rng = np.random.default_rng(3)
    H, c, *_ = random_problem(rng, 6, 0, "none")
    x, flag = direct.solve(H, c, None, None, None, None)
    assert flag == 1
    assert_same((x, flag), reference(H, c, None, None, None, None, **PROFILE), None)
    np.testing.assert_allclose(x, np.linalg.solve(H, c), rtol=1e-9)


def test_infinite_bounds_are_free_joints() -> None:
    # DAQP takes inf itself (as the fallback and qpsolvers pass it): the free joint goes to
    # its unconstrained value, the bounded one to its bound.
    direct = direct_daqp()
    H, c = np.eye(2), np.array([-3.0, 2.0])
    lb, ub = np.array([-np.inf, 0.0]), np.array([np.inf, 0.5])
    x, flag = direct.solve(H, c, None, None, lb, ub)
    assert flag == 1 and np.array_equal(x, [-3.0, 0.5])
    assert_same((x, flag), reference(H, c, None, None, lb, ub, **PROFILE), None)


def test_input_layouts_and_dtypes() -> None:
    # Fortran-order H and G, integer h: converted, never misread.
    direct = direct_daqp()
    rng = np.random.default_rng(11)
    H, c, G, h, lb, ub = random_problem(rng, 9, 4, "both")
    expected = reference(H, c, G, h, lb, ub, **PROFILE)
    assert_same(direct.solve(np.asfortranarray(H), c, np.asfortranarray(G), h, lb, ub), expected, None)
    h_int = np.ceil(np.abs(h)).astype(np.int64)
    assert_same(direct.solve(H, c, G, h_int, lb, ub), reference(H, c, G, h_int.astype(float), lb, ub, **PROFILE), None)


def test_projection_keeps_the_sign_of_zero_as_numpy_does() -> None:
    # The method's projection is np.minimum(np.maximum(x, lb), ub); on a tie numpy returns
    # the bound (its second argument), so a bound of -0.0 gives -0.0 (DAQP's x here is +0.0).
    direct = direct_daqp()
    H, c = np.eye(2), np.array([-1.0, 1.0])
    lb, ub = np.array([-0.0, -1.0]), np.array([1.0, -0.0])
    x, flag = direct.solve(H, c, None, None, lb, ub)
    x_ref, flag_ref = reference(H, c, None, None, lb, ub, **PROFILE)
    assert flag == flag_ref == 1 and np.array_equal(x, x_ref)
    assert np.array_equal(np.signbit(x), np.signbit(x_ref)), (x, x_ref)


def _ctypes_call3(address, a, b, c) -> None:
    """``void f(void*, void*, void*)`` at ``address``, through ctypes (as the interpreted kernel calls it)."""
    ctypes.CFUNCTYPE(None, ctypes.c_int64, ctypes.c_int64, ctypes.c_int64)(address)(a, b, c)


def test_interpreted_kernel_matches_daqp_solve(monkeypatch) -> None:
    # The kernel's own Python source, calling daqp_quadprog through ctypes: the same answers
    # (and the path a build without numba would take if it loaded the direct solver).
    if INSTALLED not in LAYOUTS:
        pytest.skip(f"daqp {INSTALLED} has no known struct layout")
    monkeypatch.setattr(daqp_direct, "daqp_kernel", interpreted(daqp_direct.daqp_kernel))
    monkeypatch.setattr(daqp_direct, "call3", _ctypes_call3)
    direct = DirectDaqp(ctypes.CDLL(daqp.__file__), PROFILE)
    for problem in problems(seed=2, count=40):
        assert_same(direct.solve(*problem), reference(*problem, **PROFILE), problem)


def test_interpreted_build_uses_daqp_solve() -> None:
    if COMPILED:
        pytest.skip("numba is on")
    assert load_direct_daqp(PROFILE) is None and not DaqpWarm(PROFILE).projects


# -- settings --------------------------------------------------------------------------------

def test_c_defaults_are_daqp_solves_defaults() -> None:
    # A shifted or missing field of the settings struct reads as a wrong default.
    direct_daqp({})
    library = ctypes.CDLL(daqp.__file__)
    settings = daqp_direct._Settings()
    library.daqp_default_settings(ctypes.byref(settings))
    defaults = inspect.signature(daqp.solve).parameters
    names = [name for name, _ in daqp_direct._Settings._fields_]
    for name in names:
        assert getattr(settings, name) == defaults[name].default, name
    assert set(names) == {name for name, p in defaults.items() if isinstance(p.default, (int, float))
                          and not isinstance(p.default, bool)}


# Settings that change this problem's answer or exit flag under daqp.solve (checked below).
OBSERVABLE = [("primal_tol", 1e-12), ("pivot_tol", 10.0), ("iter_limit", 1), ("iter_limit", 3),
              ("fval_bound", -1e3), ("eps_prox", 1e-2), ("sing_tol", 0.1), ("refactor_tol", 1e3)]


def settings_problem():
    rng = np.random.default_rng(0)
    n = 12
    A = rng.normal(size=(n, n))
    H, c = A @ A.T + 0.1 * np.eye(n), 30 * rng.normal(size=n)
    return H, c, rng.normal(size=(4, n)), 0.1 * np.abs(rng.normal(size=4)), -np.ones(n), np.ones(n)


@pytest.mark.parametrize("name, value", OBSERVABLE)
def test_a_setting_reaches_daqp(name: str, value) -> None:
    problem = settings_problem()
    default = reference(*problem, project=False)
    changed = reference(*problem, project=False, **{name: value})
    assert changed[1] != default[1] or not np.array_equal(changed[0], default[0])   # it matters here
    direct = direct_daqp({name: value})
    assert_same(direct.solve(*problem), reference(*problem, **{name: value}), name)


def test_iter_limit_stops_the_active_set() -> None:
    problem = settings_problem()
    _, _, _, info = daqp.solve(problem[0], -problem[1], problem[2], np.r_[problem[5], problem[3]],
                               np.r_[problem[4], np.full(4, -INF)])
    assert info["iterations"] > 3                      # the problem needs several iterations
    x, flag = direct_daqp({**PROFILE, "iter_limit": 1}).solve(*problem)
    assert flag == reference(*problem, **PROFILE, iter_limit=1)[1] < 0
    with pytest.raises(NoSolutionFound, match="exit flag"):
        DaqpWarm({**PROFILE, "iter_limit": 1}).solve(*problem)


def test_unknown_or_bad_setting_is_a_value_error() -> None:
    direct_daqp({})
    with pytest.raises(ValueError, match="primal_tolerance"):
        load_direct_daqp({"primal_tolerance": 1e-12})
    with pytest.raises(ValueError, match="iter_limit"):
        load_direct_daqp({"iter_limit": "many"})
    with pytest.raises(ValueError, match="bogus"):
        DaqpWarm({"bogus": 1})


# -- buffers ---------------------------------------------------------------------------------

def test_buffers_follow_shape_changes_and_answers_are_new_arrays() -> None:
    direct = direct_daqp()
    rng = np.random.default_rng(5)
    shapes = [(5, 2, "both"), (5, 2, "both"), (5, 0, "both"), (8, 3, "both"), (8, 3, "none"),
              (3, 5, "lower"), (5, 2, "both"), (30, 5, "both"), (1, 0, "both"), (5, 2, "both")]
    answers = []
    for n, k, box in shapes:
        problem = random_problem(rng, n, k, box)
        expected = reference(*problem, **PROFILE)
        got = direct.solve(*problem)
        assert_same(got, expected, (n, k, box))
        answers.append((got[0], expected[0]))
    for i, (x, x_ref) in enumerate(answers):        # no later solve wrote into an earlier answer
        assert np.array_equal(x, x_ref), i
        assert all(not np.shares_memory(x, y) for y, _ in answers[i + 1:])


# -- through the method ----------------------------------------------------------------------

def paper_tasks(arm, scene):
    return [EndEffectorTask(1e5), ObstacleTask(2e7, scene.obstacle_influence),
            JointLimitTask(50, arm.lower, arm.upper, np.radians(10)), DampingTask(50)]


def ticks(arm5):
    """Ticks with the box active (a joint at its limit pulled past it) and damper rows."""
    scene = Scene(goal=np.zeros(2), obstacles=(Obstacle([0.17, 0.025], 0.01),), obstacle_influence=0.02)
    limits = [JointPositionLimit(arm5.lower, arm5.upper), JointVelocityLimit(6.0, 5),
              ObstacleDamper(1.0, 0.008, 0.03, 0.01)]
    for q, target, gain in [(np.radians([0, 99.5, 0, 0, 0]), [-0.05, 0.25], 50.0),
                            (np.zeros(5), [0.30, 0.15], 80.0),
                            (np.radians([10, 60, 40, -30, 50]), None, 10.0)]:
        step = make_step(arm5, q, scene, target=None if target is None else np.array(target), gain=gain)
        yield step, [step.primary, DampingTask(1e-3)], limits


def without_direct(monkeypatch) -> None:
    """Make load_direct_daqp find the installed DAQP's layout unknown."""
    monkeypatch.setattr(daqp_direct, "LAYOUTS", ("0.0.0-none",))
    monkeypatch.setattr(daqp_direct, "_library", [])


def test_wln_step_matches_solve_qp_and_the_fallback(arm5, monkeypatch) -> None:
    profile = load_profile("daqp")
    assert profile.warm
    cases = list(ticks(arm5))
    direct_steps, bounds_hit = [], 0
    for step, tasks, limits in cases:
        method = WeightedLeastNorm(profile)
        qdot = method.step(step.tick, tasks, limits)
        assert method._warm.direct is not None or not COMPILED or INSTALLED not in LAYOUTS
        cold = WeightedLeastNorm(dataclasses.replace(profile, warm=False)).step(step.tick, tasks, limits)
        assert np.linalg.norm(qdot - cold) <= profile.agreement_rtol * np.linalg.norm(cold), (qdot, cold)
        cons = method.last_constraints
        assert np.all(qdot >= cons.lb) and np.all(qdot <= cons.ub)
        bounds_hit += bool(np.any((qdot == cons.lb) | (qdot == cons.ub)))
        direct_steps.append(qdot)
    assert bounds_hit >= 1                      # the box is active on some tick
    without_direct(monkeypatch)
    for (step, tasks, limits), qdot in zip(cases, direct_steps):
        method = WeightedLeastNorm(profile)
        fallback = method.step(step.tick, tasks, limits)
        assert method._warm.direct is None and not method._warm.projects
        assert np.array_equal(fallback, qdot), (fallback, qdot)
        assert np.array_equal(np.signbit(fallback), np.signbit(qdot))


def test_wln_loop_is_the_fallbacks_bit_for_bit(arm5, monkeypatch) -> None:
    scene = Scene(goal=np.array([0.002, 0.14]), obstacles=(Obstacle([0.17, 0.085], 0.012),), obstacle_influence=0.02)
    path = np.array([[0.3, 0.08], [0.2, 0.15], [0.002, 0.14]])
    limits = [JointPositionLimit(arm5.lower, arm5.upper), JointVelocityLimit(2.0, 5),
              ObstacleDamper(1.0, 0.004, 0.02, 0.01)]

    def run():
        controller = Controller(arm5, scene, paper_tasks(arm5, scene), limits, WeightedLeastNorm(load_profile("daqp")))
        return run_loop(controller, path, LoopSettings(max_iterations=400))

    direct_daqp()
    direct = run()
    without_direct(monkeypatch)
    fallback = run()
    assert direct.iterations == fallback.iterations > 100
    assert np.array_equal(direct.trajectory_q, fallback.trajectory_q)


# -- fallback --------------------------------------------------------------------------------

def test_unknown_layout_falls_back_to_daqp_solve(monkeypatch) -> None:
    cached = list(daqp_direct._library)
    without_direct(monkeypatch)
    assert load_direct_daqp(PROFILE) is None
    warm = DaqpWarm(PROFILE)
    assert warm.direct is None and not warm.projects
    rng = np.random.default_rng(9)
    for n, k, box in [(5, 0, "both"), (5, 2, "both"), (6, 3, "none"), (4, 2, "upper"), (5, 0, "both")]:
        problem = random_problem(rng, n, k, box)
        x_ref, flag = reference(*problem, project=False, **PROFILE)
        assert flag == 1
        assert_same((warm.solve(*problem), 1), (x_ref, flag), problem)
    with pytest.raises(NoSolutionFound):
        warm.solve(*random_problem(rng, 4, 2, "both", infeasible=True))
    monkeypatch.undo()
    assert daqp_direct._library == cached      # the process-wide cache is left as it was
