"""fps-qp: inverse kinematics of redundant manipulators with weighted tasks as a QP.

The one-call API::

    import fps_qp
    config = fps_qp.load_config("experiments/case_study_2.yaml", ["controller.solver=osqp"])
    result = fps_qp.run(config, out_dir="runs/cs2")
    print(result.summary())
"""

from .config import Config, config_from_dict, load_config
from .errors import ConfigError, FpsQpError, NoSolutionFound
from .robot import KinematicState, Robot
from .results import RunResult
from .runner import run
from .scene import Obstacle, Scene

__version__ = "0.1.0"

__all__ = [
    "Config",
    "ConfigError",
    "FpsQpError",
    "KinematicState",
    "NoSolutionFound",
    "Obstacle",
    "Robot",
    "RunResult",
    "Scene",
    "config_from_dict",
    "load_config",
    "run",
    "__version__",
]
