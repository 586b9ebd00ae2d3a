"""From a spec to cells and runs: resolve every cell's config, check it, key it.

A run is keyed by a hash of its cell's resolved config plus the repeat number. The hash
covers what changes the run and nothing else: the URDF by its content (not its path), the
``fps`` section only for ``fps`` cells and the ``gradient`` section only for ``ggpm`` and
``clik`` cells. So cells whose resolved configs are equivalent (a WLN cell on every row of
an FPS-parameter axis, say) share their runs, and a moved checkout still finds its results.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..config import COMMAND_LINE, Config, config_to_dict, load_config
from ..errors import ConfigError
from ..methods.registry import get_method
from ..robot import bundled_urdf
from .spec import CompareSpec, ControlSpec, check_override_key

__all__ = ["Cell", "RunTask", "build_cells", "control_cell", "run_key", "tasks_for", "WEIGHT_OF_TASK"]

# FPS task name -> the weights key that sets its base weight.
WEIGHT_OF_TASK = {"primary": "primary", "obstacle": "obstacle", "joint_limit": "joint_limit",
                  "damping": "damping"}


@dataclass(frozen=True)
class Cell:
    """One combination of axis values (or a control of one).

    Attributes:
        labels: Axis name -> value label, in axis order.
        config: The resolved config.
        key: Hash of the resolved config (module docstring).
        control: Control name, "" for an ordinary cell.
        control_scale: The FPS final scale a control fixes its weights at.
        source_key: Key of the FPS cell a control comes from.
    """

    labels: Mapping[str, str]
    config: Config
    key: str
    control: str = ""
    control_scale: float | None = None
    source_key: str | None = None

    @property
    def title(self) -> str:
        text = ", ".join(f"{k}={v}" for k, v in self.labels.items())
        return f"{text} [{self.control}]" if self.control else text


@dataclass(frozen=True)
class RunTask:
    """One run to execute, picklable and JSON-able (for processes and Dask workers).

    Attributes:
        key: The cell key.
        repeat: 1-based repeat number.
        run_dir: Where the run's files go.
        config: ``config_to_dict`` of the resolved config.
        source: The base config file (relative paths in ``config`` resolve against it).
        deadline_s: The process is killed after this long [s].
        keep_trajectories: Write ``trajectory.csv`` too.
    """

    key: str
    repeat: int
    run_dir: str
    config: dict = field(repr=False)
    source: str = ""
    deadline_s: float = 660.0
    keep_trajectories: bool = False

    @property
    def run_id(self) -> str:
        return f"{self.key}/{self.repeat}"

    def to_dict(self) -> dict[str, Any]:
        return {"key": self.key, "repeat": self.repeat, "run_dir": self.run_dir, "config": self.config,
                "source": self.source, "deadline_s": self.deadline_s,
                "keep_trajectories": self.keep_trajectories}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "RunTask":
        return cls(**data)


def run_key(config: Config) -> str:
    """The hash of a resolved config that keys its runs (module docstring), 16 hex digits."""
    data = config_to_dict(config)
    urdf = data["robot"].get("urdf")
    if urdf is not None:
        path = Path(urdf)
        if not path.is_file():
            path = bundled_urdf(urdf) or path
        if path.is_file():
            data["robot"]["urdf"] = "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()
    reads = get_method(data["controller"]["method"]).config_sections
    for section in ("fps", "gradient"):    # the sections only some methods read
        if section not in reads:
            data.pop(section, None)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _cell_config(spec: CompareSpec, overrides: Mapping[str, Any], cli: Mapping[str, Any], title: str) -> Config:
    merged = dict(spec.overrides)
    if spec.budget_s is not None:
        merged["controller.max_wall_time_s"] = spec.budget_s
    merged.update(overrides)
    merged.update(cli)
    try:
        return load_config(spec.base, merged, command_line=tuple(cli))
    except ConfigError as err:
        where = err.file if err.file == COMMAND_LINE else spec.source   # a --set value names the command line
        raise ConfigError(err.key, f"{err.why} (in cell {title} of {spec.source.name})", where) from err


def _excluded(spec: CompareSpec, labels: Mapping[str, str]) -> bool:
    return any(all(labels[axis] in allowed for axis, allowed in rule.items()) for rule in spec.exclude)


def build_cells(spec: CompareSpec, cli_overrides: Mapping[str, Any] | None = None) -> list[Cell]:
    """Every cell of the spec (controls excluded), its config resolved and checked.

    Raises:
        ConfigError: A cell's config is invalid or cannot run (bad URDF, joint count,
            solver...); the message names the cell.
    """
    cli = dict(cli_overrides or {})
    for key in cli:
        check_override_key(key, f"--set {key}", None)
        for axis in spec.axes:
            if any(key in v.overrides for v in axis.values):
                raise ConfigError(key, f"--set would override axis {axis.name!r}, which sweeps it", spec.source)
    cells = []
    for combo in itertools.product(*(axis.values for axis in spec.axes)):
        labels = {axis.name: value.label for axis, value in zip(spec.axes, combo)}
        if _excluded(spec, labels):
            continue
        title = ", ".join(f"{k}={v}" for k, v in labels.items())
        overrides: dict[str, Any] = {}
        for value in combo:
            overrides.update(value.overrides)
        config = _cell_config(spec, overrides, cli, title)
        _preflight(config, spec, title)
        cells.append(Cell(labels, config, run_key(config)))
    if not cells:
        raise ConfigError("exclude", "excludes every cell", spec.source)
    return cells


def _preflight(config: Config, spec: CompareSpec, title: str) -> None:
    """What ``fps_qp.run`` would reject as ConfigError, found before anything runs: the
    run's own builder (robot, start configuration, tasks, method, limits)."""
    from ..build import build_controller

    try:
        build_controller(config)
    except ConfigError as err:
        raise ConfigError(err.key, f"{err.why} (in cell {title} of {spec.source.name})", spec.source) from err


def control_cell(spec: CompareSpec, control: ControlSpec, source: Cell, scale: float) -> Cell:
    """The constant-weight control of FPS cell ``source``: WLN with the weights of
    ``fps.tasks`` fixed at base weight x ``scale`` (module docstring of :mod:`.spec`)."""
    config = source.config
    overrides: dict[str, Any] = dict(control.overrides)
    for task in config.fps.tasks:
        name = WEIGHT_OF_TASK[task]
        overrides[f"weights.{name}"] = getattr(config.weights, name) * scale
    title = f"{source.title} [{control.name}]"
    try:
        controlled = config.replace(overrides)
    except ConfigError as err:
        raise ConfigError(err.key, f"{err.why} (in control {title})", spec.source) from err
    _preflight(controlled, spec, title)
    return Cell(source.labels, controlled, run_key(controlled), control.name, scale, source.key)


def control_sources(control: ControlSpec, cells: list[Cell]) -> list[Cell]:
    """The FPS cells a control applies to."""
    return [c for c in cells if not c.control and "fps" in get_method(c.config.controller.method).config_sections
            and all(c.labels[axis] in allowed for axis, allowed in control.match.items())]


def tasks_for(cells: list[Cell], spec: CompareSpec, out_dir: Path, repeats: int,
              keep_trajectories: bool) -> list[RunTask]:
    """The runs of ``cells``, one per (distinct key, repeat): every cell's first repeat, then
    every cell's second... so that a drift of the machine's load over the sweep spreads over
    all cells instead of biasing the ones that run last."""
    seen: set[tuple[str, int]] = set()
    tasks = []
    for repeat in range(1, repeats + 1):
        for cell in cells:
            if (cell.key, repeat) in seen:
                continue
            seen.add((cell.key, repeat))
            tasks.append(RunTask(
                key=cell.key, repeat=repeat, run_dir=str(out_dir / "runs" / cell.key / str(repeat)),
                config=config_to_dict(cell.config), source=cell.config.source,
                deadline_s=cell.config.controller.max_wall_time_s + spec.kill_margin_s,
                keep_trajectories=keep_trajectories))
    return tasks
