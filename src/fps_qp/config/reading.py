"""Reading YAML that a user wrote: one loader for experiment configs, ``--set`` values,
comparison specs and ``rig.yaml``, with caps on what it accepts.

A YAML document can ask for far more than its size suggests: nested anchors (an "alias
bomb") expand geometrically, thousands of nested brackets exhaust the stack, a 400-digit
integer overflows a float. The loader refuses each before it costs memory or time:

* a file of more than :data:`MAX_FILE_BYTES`;
* nesting deeper than :data:`MAX_DEPTH` levels;
* a document that expands to more than :data:`MAX_NODES` values, every use of an alias
  counting the whole of what it names (an alias inside its own anchor is refused);
* a scalar longer than :data:`MAX_SCALAR_CHARS` characters, an integer of more than
  :data:`MAX_INT_CHARS`;
* a mapping that gives one key twice (YAML 1.1 lets the last win silently).

It reads ``1e5`` as a float, as YAML 1.2 does (1.1 wants ``1.0e+5``). Error messages quote
values through :func:`short_repr`, never the unbounded ``repr``.
"""

from __future__ import annotations

import re
import reprlib
from pathlib import Path
from typing import Any

import yaml

from ..errors import ConfigError

__all__ = ["MAX_FILE_BYTES", "MAX_DEPTH", "MAX_NODES", "MAX_SCALAR_CHARS", "MAX_INT_CHARS",
           "yaml_load", "parse_yaml", "describe_yaml_error", "read_yaml_file", "short_repr"]

MAX_FILE_BYTES = 1_000_000
"""Largest YAML file read [bytes]; a config, a spec or rig.yaml is a few kB."""
MAX_DEPTH = 20
"""Deepest nesting of lists and mappings (a config needs 4 levels, a spec 6)."""
MAX_NODES = 100_000
"""Most values a document may expand to, aliases expanded."""
MAX_SCALAR_CHARS = 10_000
"""Longest single scalar (a string or a number) [characters]."""
MAX_INT_CHARS = 20
"""Longest integer literal [characters]: 19 digits and a sign hold any 64-bit integer."""


class _Refused(yaml.MarkedYAMLError):
    """A document the loader will not read (a cap or a duplicate key), with its position."""

    def __init__(self, problem: str, mark: Any) -> None:
        super().__init__(problem=problem, problem_mark=mark)


class _Loader(yaml.SafeLoader):
    """SafeLoader with the caps of the module docstring and YAML 1.2's floats."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._sizes: dict[int, int] = {}   # id(node) -> values it expands to, once composed

    def compose_node(self, parent: Any, index: Any) -> Any:
        mark = self.peek_event().start_mark
        if self.check_event(yaml.AliasEvent):
            node = super().compose_node(parent, index)
            if id(node) not in self._sizes:
                raise _Refused("an alias inside the anchor it names (a recursive structure)", mark)
            return node
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels", mark)
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if isinstance(node, yaml.ScalarNode):
            if len(node.value) > MAX_SCALAR_CHARS:
                raise _Refused(f"a value of {len(node.value):,} characters; at most {MAX_SCALAR_CHARS:,} "
                               "are accepted", mark)
            size = 1
        elif isinstance(node, yaml.MappingNode):
            size = 1 + sum(self._sizes[id(k)] + self._sizes[id(v)] for k, v in node.value)
        else:
            size = 1 + sum(self._sizes[id(child)] for child in node.value)
        if size > MAX_NODES:
            raise _Refused(f"expands to more than {MAX_NODES:,} values (each use of an alias counts all "
                           "it names)", mark)
        self._sizes[id(node)] = size
        return node

    def construct_mapping(self, node: Any, deep: bool = False) -> dict:
        if isinstance(node, yaml.MappingNode):
            first: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue    # '<<': merged keys may be overridden, as YAML defines
                key = self.construct_object(key_node, deep=deep)
                try:
                    line = first.get(key)
                except TypeError:
                    continue    # unhashable: the base class says so
                if line is not None:
                    raise _Refused(f"duplicate key {short_repr(key)} (first given at line {line})",
                                   key_node.start_mark)
                first[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep)

    def construct_yaml_int(self, node: Any) -> int:
        digits = node.value.replace("_", "")
        if len(digits) > MAX_INT_CHARS:
            raise _Refused(f"an integer of {len(digits)} characters; at most {MAX_INT_CHARS} are accepted",
                           node.start_mark)
        return super().construct_yaml_int(node)


_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                   |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                   |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                   |[-+]?\.(?:inf|Inf|INF)
                   |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def yaml_load(text: str) -> Any:
    """Parse YAML text with fps-qp's loader (the caps of the module docstring).

    Raises:
        yaml.YAMLError: Malformed, or refused by a cap.
    """
    return yaml.load(text, Loader=_Loader)


def describe_yaml_error(err: yaml.YAMLError) -> str:
    """``YAML syntax error at line L, column C: problem`` (or ``YAML refused at ...`` for a cap)."""
    mark = getattr(err, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    problem = str(getattr(err, "problem", None) or str(err).splitlines()[0])[:200]
    return f"{'YAML refused' if isinstance(err, _Refused) else 'YAML syntax error'}{where}: {problem}"


def parse_yaml(text: str, file: str | Path | None) -> Any:
    """:func:`yaml_load`, a syntax error or a refusal raised as a :class:`ConfigError` with
    its line and column."""
    try:
        return yaml_load(text)
    except yaml.YAMLError as err:
        raise ConfigError("", describe_yaml_error(err), file) from err


def read_yaml_file(path: str | Path, what: str = "config file") -> Any:
    """Read and parse a YAML file (at most :data:`MAX_FILE_BYTES`, UTF-8).

    Args:
        path: The file.
        what: Its kind, in messages (``config file``, ``spec file``, ``rig config``).

    Raises:
        ConfigError: Missing, a directory, unreadable, too large, not UTF-8, or not YAML
            the loader accepts; the message names the file.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError("", f"is a directory, not a {what}", path)
    if not path.exists():
        raise ConfigError("", f"{what} not found", path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as err:
        raise ConfigError("", f"cannot be read ({err.strerror or err})", path) from err
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError("", f"is larger than {MAX_FILE_BYTES:,} bytes; a {what} takes a few kB", path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError("", f"is not UTF-8 text (byte 0x{err.object[err.start]:02X} at offset {err.start})",
                          path) from err
    return parse_yaml(text, path)


class _ShortRepr(reprlib.Repr):
    """``reprlib`` bounds containers and strings; integers too large to print stay unprinted."""

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() > 200:
            return f"<an integer of {x.bit_length()} bits>"
        return super().repr_int(x, level)


_SHORT = _ShortRepr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxtuple, _SHORT.maxdict = 3, 8, 8, 6
_SHORT.maxstring, _SHORT.maxother, _SHORT.maxlong = 60, 60, 40


def short_repr(value: Any, limit: int = 120) -> str:
    """``repr(value)`` bounded in time and length: at most ``limit`` characters, nested
    containers cut (``[1, 2, ...]``) without walking what is left out."""
    text = repr(value) if isinstance(value, str) and len(value) < limit - 2 else _SHORT.repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."
