"""Methods by name: ``wln``, ``fps``, ``ggpm``, ``clik`` and whatever a user registers.

Like qpsolvers' backend table: one place maps a name to a method class, and an unknown
name raises an error that lists the valid ones. The built-in methods' modules are imported
on the first look-up. A user's method is one class::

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


def register_method(cls: type[Method] | None = None, *, replace: bool = False):
    """Register a method class under its own ``name`` (usable as ``@register_method`` or
    ``@register_method(replace=True)``).

    Raises:
        TypeError: Not a :class:`Method` subclass.
        ValueError: The class does not set ``name`` itself, or the name is taken (and
            ``replace`` is False).
    """
    def register(cls: type[Method]) -> type[Method]:
        if not isinstance(cls, type) or not issubclass(cls, Method):
            raise TypeError(f"register_method takes a Method subclass, got {cls!r}")
        name = cls.__dict__.get("name")
        if not isinstance(name, str) or not name:
            raise ValueError(f"{cls.__name__} needs its own class attribute name (the config's controller.method)")
        if cls.__module__ not in _BUILTIN_MODULES:
            _load_builtins()   # so that a built-in never silently replaces a user's method later
        if name in _METHODS and _METHODS[name] is not cls and not replace:
            raise ValueError(f"a method named {name!r} is registered already ({_METHODS[name].__qualname__}); "
                             "pass replace=True to replace it")
        _METHODS[name] = cls
        return cls
    return register if cls is None else register(cls)


def _load_builtins() -> None:
    global _loaded
    if not _loaded:
        _loaded = True
        for module in _BUILTIN_MODULES:
            importlib.import_module(module)


def method_names() -> list[str]:
    """The registered method names, sorted."""
    _load_builtins()
    return sorted(_METHODS)


def get_method(name: str) -> type[Method]:
    """The method class registered as ``name``.

    Raises:
        KeyError: No such method; the message lists the registered ones.
    """
    _load_builtins()
    try:
        return _METHODS[name]
    except KeyError:
        raise KeyError(f"unknown method {name!r}; methods: {', '.join(sorted(_METHODS))}") from None
