"""Comparison specs: YAML -> a validated :class:`CompareSpec`, checked like a config.

A spec names a base config and the axes to sweep; every combination of axis values is a
*cell*, run ``repeats`` times. Example (``experiments/paper_tables.yaml`` is a full one)::

    base: case_study_2.yaml            # relative to this file
    set: {controller.gain: 1.0}        # applied to every cell
    repeats: 10
    jobs: 1                            # runs at once (default: the number of cores)
    budget_s: 60                       # per-run wall-time budget -> controller.max_wall_time_s
    axes:
      d0:                              # a plain axis: one key, a list of values
        key: scene.obstacle_influence
        values: [0.01, 0.02]
        labels: [10 mm, 20 mm]         # optional, default: the values
      controller.method: [fps, wln]    # shorthand: the axis is named by its key
      arm:                             # named bundles of overrides ("zipped" keys)
        5 links: {robot.urdf: ../urdf/planar_5link.urdf, robot.initial_q_deg: [0, 0, 0, 0, 0]}
        20 links: {robot.urdf: ../urdf/planar_20link.urdf}
    exclude:                           # cells to leave out: every listed axis matches
      - {controller.method: wln, d0: 20 mm}
    controls:                          # constant-weight controls of FPS cells (see below)
      - name: const
    limit_excess_fails: true           # a reached run past a joint limit counts as failed
    tables:                            # summary.md: one table per remaining axis combination
      - {title: "Table {n}: d0 = {d0}", rows: controller.method, columns: arm, baseline: wln}

A *control* re-runs an FPS cell as ``controller.method: wln`` with the weights of the tasks
FPS scheduled (``fps.tasks``) fixed at ``base weight x final scale``, the scale FPS ended
with (``fps.final_scale`` of the FPS runs' ``result.json``, the median over repeats). If the
control is as fast as FPS, the speed-up comes from the final weights, not from adapting them.

A run *reached within limits* when it reached the goal and its largest joint-limit excess
(``max_joint_limit_excess_rad``) is at most :data:`LIMIT_TOLERANCE_RAD`; ``summary.md``
counts both in every table. With ``limit_excess_fails: true`` a reached run past that
tolerance counts as failed (status ``failed``, reason code ``joint_limit_excess``) in the
spec's ``runs.csv`` and tables; the run's own ``result.json`` and ``row.json`` keep its
status, so that the setting can be turned off again without re-running.

The precedence of overrides, last wins: base file, ``set``, the axes in order, the
command line's ``--set``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..config import MAX_ITEMS, read_yaml_file, short_repr
from ..errors import ConfigError
from ..methods.solvers import available_solvers
from ..results import is_folder_name
from .spec_values import (as_bool, as_choice, as_int, as_list, as_number, as_string, check_known,
                          check_override_key, label_of, overrides_of, resolve_path)

__all__ = ["AxisValue", "Axis", "ControlSpec", "TableSpec", "ReferenceSpec", "CompareSpec",
           "load_spec", "spec_from_dict", "check_override_key", "METRICS", "Metric", "RESERVED_COLUMNS",
           "MAX_CELLS", "MAX_REPEATS", "MAX_JOBS", "LIMIT_TOLERANCE_RAD"]

MAX_CELLS = 10_000
"""Most cells (combinations of axis values) a spec may sweep."""
MAX_REPEATS = 1000
"""Most repeats of a cell."""
MAX_JOBS = 1024
"""Most runs at once."""
LIMIT_TOLERANCE_RAD = 1e-3
"""Largest joint-limit excess of a run that counts as within limits [rad] (0.057 deg): far
above the solvers' tolerance under hard bounds (<= 1e-12 rad measured), far below the
closed form's excesses (0.3-19 deg)."""


@dataclass(frozen=True)
class Metric:
    """A per-run quantity a summary table can show.

    Attributes:
        column: Its column in ``runs.csv``.
        title: Table heading, with the unit.
        scale: Factor from the column's SI value to the unit of the heading.
    """

    column: str
    title: str
    scale: float = 1.0


METRICS: dict[str, Metric] = {m.column: m for m in (
    Metric("wall_time_s", "time of the IK loop [s]"),
    Metric("iterations", "iterations"),
    Metric("cpu_time_s", "CPU time of the run (planning + IK loop) [s]"),
    Metric("time_per_iteration_s", "time per iteration [ms]", 1000.0),
    Metric("final_error_m", "final distance to the goal [mm]", 1000.0),
    Metric("min_clearance_m", "minimum clearance [mm]", 1000.0),
    Metric("max_joint_limit_excess_rad", "largest joint-limit excess [deg]", 180.0 / math.pi),
    Metric("iterations_per_waypoint_median", "median iterations per waypoint"),
    Metric("fps_weight_changes", "FPS weight changes"),
    Metric("fps_final_scale", "FPS final scale"),
    Metric("q_deviation_rad", "max abs(q_final - q_final of the reference) [rad]"),
)}

# runs.csv columns an axis may not be named after.
RESERVED_COLUMNS = frozenset({
    "cell", "control", "control_scale", "repeat", "status", "reason_code", "reason", "iterations",
    "waypoints", "waypoints_reached", "wall_time_s", "time_per_iteration_s", "final_error_m",
    "min_clearance_m", "max_joint_limit_excess_rad", "iterations_per_waypoint_median",
    "iterations_per_waypoint_max", "fps_weight_changes", "fps_final_scale", "q_final_rad",
    "process_time_s", "cpu_time_s", "run_key", "run_dir", "session", "q_deviation_rad",
})

_TOP_KEYS = ("name", "description", "base", "set", "repeats", "jobs", "budget_s", "kill_margin_s",
             "keep_trajectories", "axes", "exclude", "controls", "tables", "reference", "spread", "notes",
             "limit_excess_fails")
_TABLE_KEYS = ("title", "rows", "columns", "where", "metrics", "baseline")
_CONTROL_KEYS = ("name", "from", "set")


@dataclass(frozen=True)
class AxisValue:
    """One value of an axis: its label and the config overrides it stands for."""

    label: str
    overrides: Mapping[str, Any]


@dataclass(frozen=True)
class Axis:
    """A swept dimension.

    Attributes:
        name: Column name in ``runs.csv`` and the tables.
        values: The values, in order.
        key: The one config key of a plain axis; None for named bundles.
    """

    name: str
    values: tuple[AxisValue, ...]
    key: str | None = None

    @property
    def labels(self) -> list[str]:
        return [v.label for v in self.values]


@dataclass(frozen=True)
class ControlSpec:
    """Constant-weight controls of FPS cells (module docstring).

    Attributes:
        name: The control's label (runs.csv column ``control``).
        match: Axis -> labels an FPS cell must have to get this control; empty: every FPS cell.
        overrides: Applied to the FPS cell's config besides the fixed weights.
    """

    name: str
    match: Mapping[str, tuple[str, ...]]
    overrides: Mapping[str, Any]


@dataclass(frozen=True)
class TableSpec:
    """One table of ``summary.md`` (repeated for every combination of the other axes).

    Attributes:
        title: Heading; ``{axis name}`` and ``{n}`` (1-based table number) are filled in.
        rows: Axis whose values are the rows (controls follow their FPS row).
        columns: Axis whose values are the columns; None: one column.
        where: Axis -> labels the table keeps.
        metrics: Metric columns of runs.csv, one table each.
        baseline: A row label; adds a table of the median time relative to that row.
    """

    title: str
    rows: str
    columns: str | None
    where: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    metrics: tuple[str, ...] = ("wall_time_s", "iterations")
    baseline: str | None = None


@dataclass(frozen=True)
class ReferenceSpec:
    """The run every other is compared with for ``q_deviation_rad``: same cell but this axis value."""

    axis: str
    label: str


@dataclass(frozen=True)
class CompareSpec:
    """A validated comparison spec.

    Attributes:
        name: Results go to ``results/<name>`` beside the spec unless ``--out`` says otherwise.
        source: The spec file.
        base: The base config file (absolute).
        overrides: ``set``: dotted keys applied to every cell.
        repeats: Runs per cell (the paper averaged 10).
        jobs: Runs at once; None: the number of cores.
        budget_s: Per-run wall-time budget [s], sets ``controller.max_wall_time_s``; None
            keeps the configs' own.
        kill_margin_s: A run's process is killed ``budget + margin`` seconds after it started [s].
        keep_trajectories: Keep each run's ``trajectory.csv`` (large for long runs).
        spread: ``iqr`` (quartiles) or ``range`` (min-max) in the tables.
        limit_excess_fails: A reached run whose joint-limit excess exceeds
            :data:`LIMIT_TOLERANCE_RAD` counts as failed (module docstring).
    """

    name: str
    source: Path
    base: Path
    axes: tuple[Axis, ...]
    overrides: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    notes: str = ""
    repeats: int = 1
    jobs: int | None = None
    budget_s: float | None = None
    kill_margin_s: float = 30.0
    keep_trajectories: bool = False
    exclude: tuple[Mapping[str, tuple[str, ...]], ...] = ()
    controls: tuple[ControlSpec, ...] = ()
    tables: tuple[TableSpec, ...] = ()
    reference: ReferenceSpec | None = None
    spread: str = "iqr"
    limit_excess_fails: bool = False

    def axis(self, name: str) -> Axis:
        return next(a for a in self.axes if a.name == name)

    def replace(self, **changes: Any) -> "CompareSpec":
        return dataclasses.replace(self, **changes)


# -- loading ------------------------------------------------------------------------------

def load_spec(path: str | Path) -> CompareSpec:
    """Read and validate a comparison spec.

    Raises:
        ConfigError: The file is missing or malformed, or a key or value is invalid; the
            message names the key and the file.
    """
    return spec_from_dict(read_yaml_file(path, "spec file"), path)


def spec_from_dict(data: Any, path: str | Path) -> CompareSpec:
    """Validate spec data read from ``path`` (relative paths resolve against it)."""
    path = Path(path).resolve()
    if not isinstance(data, Mapping):
        raise ConfigError("", f"a spec must be a mapping, got {type(data).__name__}", path)
    check_known(data, _TOP_KEYS, "", path)
    if "base" not in data:
        raise ConfigError("base", "missing: name the base config file (relative to the spec)", path)
    base = as_string(data["base"], "base", path)
    base_path = (path.parent / base).resolve()
    if not base_path.is_file():
        raise ConfigError("base", f"config file {short_repr(base)} not found (looked for {short_repr(str(base_path))})", path)
    if "axes" not in data:
        raise ConfigError("axes", "missing: give at least one axis to sweep", path)
    axes = _axes(data["axes"], path)
    cells = math.prod(len(a.values) for a in axes)
    if cells > MAX_CELLS:
        raise ConfigError("axes", f"sweep {cells:,} cells (combinations of their values); at most {MAX_CELLS:,}", path)
    names = [a.name for a in axes]
    overrides = overrides_of(data.get("set") or {}, "set", path)
    name = as_string(data.get("name", path.stem), "name", path)
    if not is_folder_name(name):
        raise ConfigError("name", f"{short_repr(name)} is not a folder name (the results go to "
                          "runs/compare/<name> unless --out says otherwise): no '/', not '.' or '..'", path)
    spec = CompareSpec(
        name=name,
        source=path,
        base=base_path,
        axes=axes,
        overrides=overrides,
        description=as_string(data.get("description", ""), "description", path),
        notes=as_string(data.get("notes", ""), "notes", path),
        repeats=as_int(data.get("repeats", 1), "repeats", path, lo=1, hi=MAX_REPEATS),
        jobs=None if data.get("jobs") is None else as_int(data["jobs"], "jobs", path, lo=1, hi=MAX_JOBS),
        budget_s=None if data.get("budget_s") is None else as_number(data["budget_s"], "budget_s", path, positive=True),
        kill_margin_s=as_number(data.get("kill_margin_s", 30.0), "kill_margin_s", path),
        keep_trajectories=as_bool(data.get("keep_trajectories", False), "keep_trajectories", path),
        exclude=tuple(_selection(item, f"exclude[{i}]", axes, path)
                      for i, item in enumerate(as_list(data.get("exclude") or [], "exclude", path, MAX_ITEMS))),
        controls=tuple(_control(item, i, axes, path)
                       for i, item in enumerate(as_list(data.get("controls") or [], "controls", path, MAX_ITEMS))),
        tables=tuple(_table(item, i, axes, path)
                     for i, item in enumerate(as_list(data.get("tables") or [], "tables", path, MAX_ITEMS))),
        reference=_reference(data.get("reference"), axes, path),
        spread=as_choice(data.get("spread", "iqr"), "spread", ("iqr", "range"), path),
        limit_excess_fails=as_bool(data.get("limit_excess_fails", False), "limit_excess_fails", path),
    )
    if not spec.tables:
        columns = names[1] if len(names) > 1 else None
        spec = spec.replace(tables=(TableSpec(title=spec.name, rows=names[0], columns=columns),))
    for i, control in enumerate(spec.controls):
        if sum(c.name == control.name for c in spec.controls) > 1:
            raise ConfigError(f"controls[{i}].name", f"{short_repr(control.name)} is used twice", path)
    return spec


def _axes(data: Any, path: Path) -> tuple[Axis, ...]:
    if not isinstance(data, Mapping) or not data:
        raise ConfigError("axes", "must be a non-empty mapping of axis name -> values", path)
    axes = []
    for name, value in data.items():
        name = str(name)
        where = f"axes.{name}"
        if name in RESERVED_COLUMNS:
            raise ConfigError(where, f"{name!r} is a runs.csv column; name the axis otherwise", path)
        if isinstance(value, list):
            if "." not in name:
                raise ConfigError(where, "a list of values needs the axis to be named by a dotted config key "
                                  "(controller.method: [fps, wln]), or use {key: ..., values: [...]}", path)
            axes.append(_plain_axis(name, name, value, None, where, path))
        elif isinstance(value, Mapping) and "key" in value:
            check_known(value, ("key", "values", "labels"), where, path)
            key = as_string(value["key"], f"{where}.key", path)
            if "values" not in value:
                raise ConfigError(f"{where}.values", "missing", path)
            labels = value.get("labels")
            axes.append(_plain_axis(name, key, value["values"], labels, where, path))
        elif isinstance(value, Mapping):
            if not value:
                raise ConfigError(where, "has no values", path)
            values = []
            for label, bundle in value.items():
                bundle = {} if bundle is None else bundle
                values.append(AxisValue(str(label), overrides_of(bundle, f"{where}.{label}", path)))
            axes.append(Axis(name, tuple(values)))
        else:
            raise ConfigError(where, "must be a list of values, {key: ..., values: [...]} or a mapping of "
                              f"named override bundles, got {type(value).__name__} {short_repr(value)}", path)
    return tuple(axes)


def _plain_axis(name: str, key: str, values: Any, labels: Any, where: str, path: Path) -> Axis:
    check_override_key(key, f"{where}.key" if key != name else where, path)
    if values == "installed" or (isinstance(values, list) and "installed" in values):
        if key != "controller.solver":
            raise ConfigError(f"{where}.values", "'installed' stands for the installed QP backends: "
                              "only for controller.solver", path)
        if labels is not None:
            raise ConfigError(f"{where}.labels", "cannot label 'installed': the backends name themselves", path)
        listed = values if isinstance(values, list) else ["installed"]
        values = [v for item in listed for v in (available_solvers() if item == "installed" else [item])]
    if not isinstance(values, list) or not values:
        raise ConfigError(f"{where}.values", f"must be a non-empty list, got {short_repr(values)}", path)
    if labels is None:
        labels = [label_of(v) for v in values]
    elif not isinstance(labels, list) or len(labels) != len(values):
        raise ConfigError(f"{where}.labels", f"must be a list of {len(values)} labels, one per value", path)
    labels = [str(label) for label in labels]
    if len(set(labels)) != len(labels):
        raise ConfigError(where, f"labels must be distinct, got {short_repr(labels)}", path)
    values = [resolve_path(key, v, f"{where}.values[{i}]", path) for i, v in enumerate(values)]
    return Axis(name, tuple(AxisValue(lab, {key: v}) for lab, v in zip(labels, values)), key)


def _selection(data: Any, where: str, axes: tuple[Axis, ...], path: Path) -> dict[str, tuple[str, ...]]:
    if not isinstance(data, Mapping) or not data:
        raise ConfigError(where, "must be a mapping of axis name -> label (or list of labels)", path)
    by_name = {a.name: a for a in axes}
    out = {}
    for name, labels in data.items():
        name = str(name)
        if name not in by_name:
            hint = difflib.get_close_matches(name, list(by_name), n=1)
            raise ConfigError(f"{where}.{name}", "unknown axis" + (f"; did you mean {hint[0]!r}?" if hint
                              else f"; axes: {_listing(by_name)}"), path)
        labels = labels if isinstance(labels, list) else [labels]
        labels = tuple(label_of(v) for v in labels)
        for label in labels:
            if label not in by_name[name].labels:
                raise ConfigError(f"{where}.{name}", f"{short_repr(label)} is not a value of axis {name!r} "
                                  f"({_listing(by_name[name].labels)})", path)
        out[name] = labels
    return out


def _control(data: Any, index: int, axes: tuple[Axis, ...], path: Path) -> ControlSpec:
    where = f"controls[{index}]"
    if not isinstance(data, Mapping):
        raise ConfigError(where, "must be a mapping with name (and optionally from, set)", path)
    check_known(data, _CONTROL_KEYS, where, path)
    name = as_string(data.get("name", "const"), f"{where}.name", path)
    match = _selection(data["from"], f"{where}.from", axes, path) if data.get("from") else {}
    overrides = {"controller.method": "wln"}
    overrides.update(overrides_of(data.get("set") or {}, f"{where}.set", path))
    return ControlSpec(name, match, overrides)


def _table(data: Any, index: int, axes: tuple[Axis, ...], path: Path) -> TableSpec:
    where = f"tables[{index}]"
    if not isinstance(data, Mapping):
        raise ConfigError(where, "must be a mapping with rows and columns", path)
    check_known(data, _TABLE_KEYS, where, path)
    names = [a.name for a in axes]
    if "rows" not in data:
        raise ConfigError(f"{where}.rows", "missing: name an axis", path)
    for k in ("rows", "columns"):
        if k not in data:
            continue
        if data[k] not in names:
            hint = difflib.get_close_matches(str(data[k]), names, n=1)
            raise ConfigError(f"{where}.{k}", f"{short_repr(data[k])} is not an axis" + (f"; did you mean {hint[0]!r}?"
                              if hint else f" ({_listing(names)})"), path)
    if data["rows"] == data.get("columns"):
        raise ConfigError(where, "rows and columns must be different axes", path)
    metrics = data.get("metrics", ["wall_time_s", "iterations"])
    if not isinstance(metrics, list) or not metrics:
        raise ConfigError(f"{where}.metrics", "must be a non-empty list", path)
    for m in metrics:
        if m not in METRICS:
            raise ConfigError(f"{where}.metrics", f"unknown metric {short_repr(m)}; valid: {', '.join(METRICS)}", path)
    baseline = data.get("baseline")
    if baseline is not None:
        baseline = label_of(baseline)
        rows_axis = next(a for a in axes if a.name == data["rows"])
        if baseline not in rows_axis.labels:
            raise ConfigError(f"{where}.baseline", f"{short_repr(baseline)} is not a value of axis {rows_axis.name!r} "
                              f"({_listing(rows_axis.labels)})", path)
    where_sel = _selection(data["where"], f"{where}.where", axes, path) if data.get("where") else {}
    title = as_string(data.get("title", path.stem), f"{where}.title", path)
    columns = None if data.get("columns") is None else str(data["columns"])
    return TableSpec(title, str(data["rows"]), columns, where_sel, tuple(metrics), baseline)


def _reference(data: Any, axes: tuple[Axis, ...], path: Path) -> ReferenceSpec | None:
    if data is None:
        return None
    sel = _selection(data, "reference", axes, path)
    if len(sel) != 1 or len(next(iter(sel.values()))) != 1:
        raise ConfigError("reference", "must name one axis and one of its values ({solver: daqp})", path)
    (axis, (label,)), = sel.items()
    return ReferenceSpec(axis, label)


def _listing(names, most: int = 12) -> str:
    """``a, b, c`` of the first ``most`` names (each cut to 40 characters), ``...`` for the rest."""
    names = [str(n)[:40] for n in names]
    return ", ".join(names[:most]) + (f", ... ({len(names)} in all)" if len(names) > most else "")
