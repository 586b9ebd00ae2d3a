"""A task and a method written outside fps-qp run through its loop, as a user would write them."""

from __future__ import annotations

import numpy as np
import pytest

import fps_qp

from ..conftest import EXPERIMENTS


class PostureTask(fps_qp.Task):
    """``w ||qdot - K (q_ref - q)||^2``: pull the joints toward a reference posture (Pink's
    PostureTask), written only against fps-qp's public Task protocol."""

    name = "posture"

    def __init__(self, weight: float, reference: np.ndarray, gain: float = 1.0) -> None:
        super().__init__(weight)
        self.reference = np.asarray(reference, dtype=float)
        self.gain = gain

    def compute_qp_objective(self, tick: fps_qp.Tick) -> fps_qp.Objective:
        error = self.reference - tick.state.q
        return fps_qp.Objective(self.weight * np.eye(tick.n), self.weight * self.gain * error)


def _case_study_2(*overrides: str) -> fps_qp.Config:
    return fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", list(overrides))


def test_a_posture_task_from_outside_runs_through_the_loop(tmp_path) -> None:
    # The 5-link arm in free space, so that the posture alone shapes the redundancy.
    config = _case_study_2("scene.obstacles=[]", "scene.goal=[0.15, 0.2]")
    plain = fps_qp.run(config)
    reference = np.radians([90.0, 0.0, 0.0, 0.0, 0.0])
    controller = fps_qp.Controller.from_config(config)
    controller.tasks.append(PostureTask(20.0, reference))
    with_posture = fps_qp.run(config, out_dir=tmp_path, controller=controller)
    assert plain.reached and with_posture.reached
    # The posture task shapes the redundant motion: the arm ends nearer the reference posture,
    # and the trajectory differs from the plain run's.
    far = np.linalg.norm(plain.trajectory_q[-1] - reference)
    near = np.linalg.norm(with_posture.trajectory_q[-1] - reference)
    assert near < far - 0.5, (near, far)
    assert (tmp_path / "result.json").is_file() and (tmp_path / "trajectory.csv").is_file()


def test_the_fps_scheduler_retunes_a_task_from_outside() -> None:
    # A config names only the built-in tasks; in code, FPS can retune any task by name.
    from fps_qp.methods.fps import FlexiblePrioritySolution
    from fps_qp.methods.solvers import load_profile
    from fps_qp.scheduling import FpsScheduler, FpsSettings

    config = _case_study_2("fps.when_slow=increase", "controller.gain=1")
    base = fps_qp.Controller.from_config(config)
    posture = PostureTask(0.5, np.zeros(5))
    tasks = [*base.tasks, posture]
    scheduler = FpsScheduler(FpsSettings(max_count=40, when_slow="increase", tasks=("primary", "posture")), tasks)
    controller = fps_qp.Controller(base.robot, base.scene, tasks, base.limits,
                                   FlexiblePrioritySolution(scheduler, load_profile("daqp")), q0=base.q0)
    result = fps_qp.run(config, controller=controller)
    assert result.reached
    assert result.fps_weight_changes, "the slow paper profile must make FPS change the weights"
    assert posture.weight == posture.base_weight * scheduler.scale != posture.base_weight


def test_a_method_registered_from_outside_is_used_by_name(monkeypatch) -> None:
    from fps_qp.methods import registry

    registry.method_names()                                          # the built-ins, loaded
    monkeypatch.setattr(registry, "_METHODS", dict(registry._METHODS))   # this test's registration only

    @fps_qp.register_method
    class HalfSpeed(fps_qp.methods.get_method("wln")):
        """WLN at half the speed: a user's method in a few lines."""

        name = "half_speed_wln"

        def step(self, tick, tasks, limits):
            return 0.5 * super().step(tick, tasks, limits)

    assert "half_speed_wln" in fps_qp.methods.method_names()
    controller = fps_qp.Controller.from_config(_case_study_2().replace({"controller.method": "half_speed_wln"}))
    assert isinstance(controller.method, HalfSpeed)
    full = fps_qp.Controller.from_config(_case_study_2().replace({"controller.method": "wln"}))
    np.testing.assert_allclose(controller.step(controller.q0, 0.01).qdot, 0.5 * full.step(full.q0, 0.01).qdot,
                               rtol=1e-12)


def test_a_subclass_of_a_built_in_task_is_evaluated_from_its_own_objective() -> None:
    from fps_qp.tasks import DampingTask

    class Heavier(DampingTask):
        def compute_qp_objective(self, tick):
            H, c = super().compute_qp_objective(tick)
            return fps_qp.Objective(10 * H, c)

    config = _case_study_2("controller.solver=closed-form", "controller.hard_joint_limits=false")
    plain = fps_qp.Controller.from_config(config)
    heavier = fps_qp.Controller.from_config(config)
    heavier.tasks[-1] = Heavier(heavier.tasks[-1].weight)
    tick = fps_qp.Tick(plain.evaluate(plain.q0).state, plain.evaluate(plain.q0).pairs, 0.01)
    H_plain, _ = fps_qp.tasks.assemble_objective(plain.tasks, tick)
    H_heavier, _ = fps_qp.tasks.assemble_objective(heavier.tasks, tick)
    np.testing.assert_allclose(H_heavier - H_plain, 9 * plain.tasks[-1].weight * np.eye(5), rtol=1e-12)


def test_a_task_returning_the_wrong_shapes_is_named() -> None:
    class Broken(fps_qp.Task):
        def compute_qp_objective(self, tick):
            return fps_qp.Objective(np.eye(tick.n - 1), np.zeros(tick.n))

    ctrl = fps_qp.Controller.from_config(_case_study_2())
    ctrl.tasks.append(Broken(1.0))
    with pytest.raises(ValueError, match="Broken.compute_qp_objective returned H of shape"):
        ctrl.step(ctrl.q0, 0.01)


def test_a_method_name_is_taken_once(monkeypatch) -> None:
    from fps_qp.methods import registry

    registry.method_names()
    monkeypatch.setattr(registry, "_METHODS", dict(registry._METHODS))
    wln = fps_qp.methods.get_method("wln")

    class Mine(wln):
        name = "wln"

    with pytest.raises(ValueError, match="registered already"):
        fps_qp.register_method(Mine)
    assert fps_qp.register_method(replace=True)(Mine) is Mine and fps_qp.methods.get_method("wln") is Mine

    class Nameless(wln):
        pass

    with pytest.raises(ValueError, match="needs its own class attribute name"):
        fps_qp.register_method(Nameless)
