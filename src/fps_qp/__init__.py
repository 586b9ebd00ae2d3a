"""fps-qp: inverse kinematics of redundant manipulators with weighted tasks as a QP.

The one-call API runs a whole planned path::

    import fps_qp
    config = fps_qp.load_config("experiments/case_study_2.yaml", ["controller.solver=osqp"])
    result = fps_qp.run(config, out_dir="runs/cs2")
    print(result.summary())

The per-tick API follows a moving target, one control tick at a time::

    ctrl = fps_qp.Controller.from_config(config)
    ctrl.set_target([0.10, 0.15])
    step = ctrl.step(ctrl.q0, dt=0.01)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .lazy import lazy_names

#: Where each public name lives. ``import fps_qp`` imports none of them: a name's module
#: (and with it Pinocchio, numba, the QP backends) is imported on first use (PEP 562), so
#: ``import fps_qp`` and ``fps-qp --help`` start in milliseconds.
_LAZY = {
    "Config": "config", "config_from_dict": "config", "load_config": "config",
    "Controller": "controller", "Step": "controller",
    "ConfigError": "errors", "FpsQpError": "errors", "NoSolutionFound": "errors",
    "Limit": "limits",
    "Method": "methods", "register_method": "methods",
    "RunResult": "results",
    "KinematicState": "robot", "Robot": "robot",
    "run": "runner",
    "Obstacle": "scene", "Scene": "scene",
    "Objective": "tasks", "Task": "tasks", "Tick": "tasks",
}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .config import Config, config_from_dict, load_config
    from .controller import Controller, Step
    from .errors import ConfigError, FpsQpError, NoSolutionFound
    from .limits import Limit
    from .methods import Method, register_method
    from .results import RunResult
    from .robot import KinematicState, Robot
    from .runner import run
    from .scene import Obstacle, Scene
    from .tasks import Objective, Task, Tick


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())

__version__ = "0.1.0"

__all__ = [
    "Config",
    "ConfigError",
    "Controller",
    "FpsQpError",
    "KinematicState",
    "Limit",
    "Method",
    "NoSolutionFound",
    "Objective",
    "Obstacle",
    "Robot",
    "RunResult",
    "Scene",
    "Step",
    "Task",
    "Tick",
    "config_from_dict",
    "load_config",
    "register_method",
    "run",
    "__version__",
]
