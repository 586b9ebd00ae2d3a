"""Public names imported on first use (PEP 562): how ``import fps_qp`` stays instant.

A package lists where each of its public names lives; :func:`lazy_names` gives it the
module-level ``__getattr__`` and ``__dir__`` that import a name's module the first time
the name is asked for (and bind it, so later lookups are plain attribute reads). Pinocchio,
numba, the QP backends and matplotlib are then imported by the code that needs them, not by
``import fps_qp`` or ``fps-qp --help``.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_names"]


def lazy_names(package: str, names: Mapping[str, str],
               namespace: dict[str, Any]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose public names load lazily.

    A name that is none of ``names`` but one of the package's submodules is imported as that
    submodule; anything else is an ``AttributeError``.

    Args:
        package: the package's ``__name__``.
        names: public name -> the submodule (relative to ``package``) that defines it.
        namespace: the package's ``globals()``; a name, once imported, is bound here.
    """

    def __getattr__(name: str) -> Any:
        module = names.get(name)
        if module is not None:
            value = getattr(importlib.import_module(f".{module}", package), name)
        elif not name.startswith("_") and importlib.util.find_spec(f"{package}.{name}") is not None:
            # A submodule read as an attribute (``fps_qp.config.load_config`` after a bare
            # ``import fps_qp``), as it worked when the package imported everything.
            value = importlib.import_module(f".{name}", package)
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(names))

    return __getattr__, __dir__
