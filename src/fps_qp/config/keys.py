"""The key table of ``fps-qp config-keys`` and ``experiments/README.md``: every key with its
default, unit and documentation, read from the schema."""

from __future__ import annotations

import dataclasses
import re
import typing

from .schema import SECTIONS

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


def describe_keys() -> list[tuple[str, str, str, str]]:
    """``(dotted key, default, unit, doc)`` for every key, for the docs."""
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
            doc = f.metadata.get("doc") or _docstring_attributes(cls).get(f.name, "")
            unit = f.metadata.get("unit", "")
            if not unit and "[" in doc and "]" in doc.split("[", 1)[1]:
                unit = doc.split("[", 1)[1].split("]", 1)[0]
                unit = "" if "," in unit else unit    # "(x, y[, z])" is not a unit
            rows.append((key, repr(default) if not isinstance(default, str) else default, unit, doc))

    for name, cls in SECTIONS.items():
        walk(cls, name)
    return rows
