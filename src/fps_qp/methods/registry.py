"""Methods by name: ``wln``, ``fps``, ``ggpm``, ``clik`` and whatever a user registers.

Like qpsolvers' backend table: one place maps a name to a method class, and an unknown
name raises an error that lists the valid ones. A user's method is one class::

    @fps_qp.register_method
    class MyMethod(fps_qp.Method):
        name = "mine"
        ...
"""

from __future__ import annotations

import importlib

from .base import Method

__all__ = ["register_method", "get_method", "method_names"]

#: Modules that define (and register) the built-in methods, imported on first use so that
#: ``import fps_qp`` stays light.
_BUILTIN_MODULES = ("fps_qp.methods.wln", "fps_qp.methods.fps", "fps_qp.methods.gradient_projection")
_METHODS: dict[str, type[Method]] = {}
_loaded = False


def register_method(cls: type[Method]) -> type[Method]:
    """Register ``cls`` under ``cls.name`` (usable as a decorator); replaces one of that name."""
    if not isinstance(cls, type) or not issubclass(cls, Method):
        raise TypeError(f"register_method takes a Method subclass, got {cls!r}")
    if not isinstance(cls.name, str) or not cls.name or cls.name == Method.name:
        raise ValueError(f"{cls.__name__} needs a class attribute name (the config's controller.method)")
    _METHODS[cls.name] = cls
    return cls


def _load_builtins() -> None:
    global _loaded
    if not _loaded:
        _loaded = True
        for module in _BUILTIN_MODULES:
            importlib.import_module(module)


def method_names() -> list[str]:
    """The registered method names, built-ins first."""
    _load_builtins()
    return list(_METHODS)


def get_method(name: str) -> type[Method]:
    """The method class registered as ``name``.

    Raises:
        KeyError: No such method; the message lists the registered ones.
    """
    _load_builtins()
    try:
        return _METHODS[name]
    except KeyError:
        raise KeyError(f"unknown method {name!r}; methods: {', '.join(_METHODS)}") from None
