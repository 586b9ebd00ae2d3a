"""The key table of ``fps-qp config-keys`` and ``experiments/README.md``: every key with its
default, unit and documentation, read from the schema."""

from __future__ import annotations

import dataclasses
import re
import typing
from typing import Callable

from .schema import FOREIGN_META, SECTIONS

__all__ = ["describe_keys"]


def _docstring_attributes(cls: type) -> dict[str, str]:
    """``{name: text}`` from the ``Attributes:`` section of a Google-style class docstring."""
    lines = (cls.__doc__ or "").splitlines()
    out: dict[str, str] = {}
    inside, name = False, None
    for line in lines:
        stripped = line.strip()
        if stripped == "Attributes:":
            inside = True
            continue
        if not inside:
            continue
        if not stripped:
            continue
        indent = len(line) - len(line.lstrip())
        if ":" in stripped and indent <= 8 and not stripped.startswith(("``", "-")):
            head, _, rest = stripped.partition(":")
            if head.isidentifier():
                name = head
                out[name] = rest.strip()
                continue
        if indent <= 4:
            break
        if name:
            out[name] += " " + stripped
    # Markdown, not reStructuredText: ``x`` -> `x`, :func:`~a.b` -> `a.b`.
    def markdown(text: str) -> str:
        text = re.sub(r":\w+:`~?([^`]+)`", r"`\1`", " ".join(text.split()))
        return text.replace("``", "`")
    return {k: markdown(v) for k, v in out.items()}


def _choices_text(choices: tuple | Callable[[], list[str]] | None) -> str:
    """`` One of: `a`, `b`.`` for a key with choices (a function is called now), else ``""``."""
    if choices is None:
        return ""
    names = choices() if callable(choices) else choices
    return " One of: " + ", ".join(f"`{name}`" for name in names) + "."


def describe_keys() -> list[tuple[str, str, str, str]]:
    """``(dotted key, default, unit, doc)`` for every key, for the docs.

    The unit is the key's metadata (``FOREIGN_META`` for the planner's and FPS's keys), never
    guessed from the doc's brackets; the doc ends with the key's choices, if it has any.
    """
    rows = []

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            key = f"{prefix}.{f.name}"
            hint = hints[f.name]
            inner = [a for a in typing.get_args(hint) if a is not type(None)]
            nested = hint if dataclasses.is_dataclass(hint) else (inner[0] if inner and dataclasses.is_dataclass(inner[0]) else None)
            default = f.default if f.default is not dataclasses.MISSING else (
                f.default_factory() if f.default_factory is not dataclasses.MISSING else "")
            if nested is not None and key != "scene.obstacles":
                walk(nested, key)
                continue
            meta = f.metadata or FOREIGN_META.get(cls, {}).get(f.name, {})
            doc = (meta.get("doc") or _docstring_attributes(cls).get(f.name, "")) + _choices_text(meta.get("choices"))
            shown = meta.get("shown_default") or (repr(default) if not isinstance(default, str) else default)
            rows.append((key, shown, meta.get("unit", ""), doc))

    for name, cls in SECTIONS.items():
        walk(cls, name)
    return rows
