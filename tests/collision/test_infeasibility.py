"""Infeasibility explained: the deletion filter on constructed systems, and a run whose
first QP has no solution."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from qpsolvers import available_solvers

import fps_qp
from fps_qp.config import config_from_dict
from fps_qp.infeasibility import ConstraintGroups, _conflict, conflicting_constraints, CONFLICT_TOLERANCE


def _feasible(A: np.ndarray, b: np.ndarray) -> bool:
    return not _conflict(A, b, CONFLICT_TOLERANCE * max(1.0, float(np.max(np.abs(b)))))[0]


def test_two_bounds_that_cross():
    """x1 <= 1 and x1 >= 2 conflict; x2 <= 5 and the looser x1 <= 3 are bystanders."""
    A = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    b = np.array([1.0, -2.0, 5.0, 3.0])
    groups = ConstraintGroups(A, b, ["a", "b", "c", "d"])
    assert conflicting_constraints(groups) == [0, 1]


def test_feasible_system_has_no_conflict():
    groups = ConstraintGroups(np.array([[1.0, 1.0], [-1.0, 0.0]]), np.array([1.0, 0.0]), ["a", "b"])
    assert conflicting_constraints(groups) is None


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 4), st.integers(3, 9), st.integers(0, 2**31 - 1))
def test_the_set_is_infeasible_and_irreducible(n, rows, seed):
    """Random systems: when they conflict, the set found conflicts and any member removed
    leaves the rest feasible."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(rows, n))
    b = rng.normal(size=rows)
    found = conflicting_constraints(ConstraintGroups(A, b, [str(k) for k in range(rows)]))
    if found is None:
        assert _feasible(A, b)
        return
    assert not _feasible(A[found], b[found])
    for k in found:
        rest = [g for g in found if g != k]
        assert _feasible(A[rest], b[rest])


def _stuck_config(solver: str):
    """The 5-link arm with joint 1 at its upper limit (100 deg) and an obstacle 1 mm from
    link 1, inside the 2 mm safety distance, on the side only joint 1 moving up could leave."""
    angle = np.radians(100.0)
    along = np.array([np.cos(angle), np.sin(angle)])
    side = np.array([along[1], -along[0]])
    center = 0.03 * along + (0.012 + 0.001) * side
    return config_from_dict({
        "robot": {"planar_chain": {}, "initial_q_deg": [100, 0, 0, 0, 0]},
        "scene": {"goal": [-0.1, 0.2], "obstacles": [{"center": center.tolist(), "radius": 0.012}]},
        "controller": {"method": "wln", "solver": solver, "hard_joint_limits": True, "obstacle_dampers": True}})


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("solver", [s for s in ("daqp", "osqp", "proxqp", "quadprog") if s in available_solvers])
def test_a_stuck_link_names_its_damper_and_the_joint_bound(solver):
    result = fps_qp.run(_stuck_config(solver))
    assert result.reason_code == "solver_failed"
    assert result.reason.endswith("joint1 upper and damper link1 obstacle1 cannot both hold"), result.reason


def test_without_the_damper_the_same_start_runs():
    config = _stuck_config("daqp").replace({"controller.obstacle_dampers": False})
    assert fps_qp.run(config).reason_code != "solver_failed"


def test_a_search_out_of_time_names_the_set_as_not_reduced(monkeypatch):
    """With no time left the filter stops at once, names what it has and says it is not
    irreducible (a live loop is never held up by the explanation)."""
    import fps_qp.infeasibility as infeasibility

    monkeypatch.setattr(infeasibility, "FILTER_BUDGET_S", 0.0)
    result = fps_qp.run(_stuck_config("daqp"))
    assert result.reason_code == "solver_failed"
    assert "cannot all hold (not reduced further" in result.reason, result.reason
    # the groups the elastic optimum needed slack on come first
    named = result.reason.split("; ")[-1]
    assert named.startswith(("joint1 upper, ", "damper link1 obstacle1, ")), named
    assert "joint1 upper" in named and "damper link1 obstacle1" in named


def test_a_non_finite_row_is_a_non_finite_fault_naming_its_limit():
    """A limit whose row is NaN: a backend would drop the row silently (daqp does), so the
    step ends with a ``non_finite`` fault naming the limit, and never raises."""
    from fps_qp.build import build_controller
    from fps_qp.limits import Limit
    from fps_qp.limits.base import Constraint

    class Broken(Limit):
        name = "broken limit"

        def compute_qp_inequalities(self, tick):
            return Constraint(np.ones((1, tick.n)), np.array([np.nan]))

    controller = build_controller(_stuck_config("daqp").replace({"controller.obstacle_dampers": False}))
    controller.limits.append(Broken())
    controller.set_target(controller.scene.goal)
    step = controller.step(controller.q0, 0.01)
    assert step.fault is not None and step.fault[0] == "non_finite", step.fault
    assert "the hard constraints of broken limit are not finite" in step.fault[1], step.fault
