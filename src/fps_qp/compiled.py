"""The one switch for fps-qp's compiled kernels, and where their machine code is cached.

Every per-iteration kernel (kinematic state, link-obstacle pairs, obstacle rows, the tasks'
objective terms) is written once, as plain Python loops, and decorated with :func:`jit`.
With numba installed (and ``FPS_QP_NUMBA`` not set to 0) :func:`jit` compiles it; without,
it returns the function unchanged, so the same code runs interpreted. A test can run a
compiled kernel's own Python source through :func:`interpreted`.

The compiled kernels are cached on disk (``cache=True``), but not next to their source: an
editable install would otherwise fill ``src/fps_qp/__pycache__`` with ``*.nbi``/``*.nbc``
files. fps-qp's kernels go to :func:`cache_dir` (``$XDG_CACHE_HOME/fps-qp/numba``, by default
``~/.cache/fps-qp/numba``), one sub-folder per source folder as numba names them. Setting
``NUMBA_CACHE_DIR`` overrides it, as it does for every numba user; numba's own rules for
other packages' functions are unchanged: the locator below claims only files inside fps_qp.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, TypeVar

__all__ = ["COMPILED", "cache_dir", "jit", "interpreted"]

F = TypeVar("F", bound=Callable)

#: The fps_qp package folder: the kernels cached in :func:`cache_dir` are the files below it.
_PACKAGE = os.path.realpath(os.path.dirname(__file__))


def cache_dir() -> Path:
    """Where fps-qp's compiled kernels are cached when ``NUMBA_CACHE_DIR`` is not set."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "fps-qp" / "numba"


def _install_cache_locator(caching) -> None:
    """Put a locator for fps_qp's own files first in numba's list (once).

    numba tries ``CacheImpl._locator_classes`` in order and takes the first that accepts the
    function's source file; the first default one writes into the ``__pycache__`` beside the
    source. Ours accepts only files inside the fps_qp package, and declines when
    ``NUMBA_CACHE_DIR`` is set (numba's ``UserProvidedCacheLocator`` then takes them).
    """

    class FpsQpCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        """Cache fps_qp's kernels in the user cache folder (or the temporary one)."""

        def __init__(self, py_func, py_file: str, root: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = os.path.join(root, self.get_suitable_cache_subpath(py_file))

        def get_cache_path(self) -> str:
            return self._cache_path

        def get_source_stamp(self):
            # numba stamps a kernel with its own file only, but a kernel that calls kernels of
            # other files (the fused solve calls a dozen) holds their machine code too: an edit
            # there must invalidate it. The stamp is the whole package's.
            return _package_stamp()

        @classmethod
        def from_function(cls, py_func, py_file: str):
            if caching.config.CACHE_DIR or not os.path.exists(py_file):
                return None
            path = os.path.realpath(py_file)
            if os.path.commonpath([path, _PACKAGE]) != _PACKAGE:
                return None
            # An unwritable cache folder falls back to the temporary folder, never to the source tree.
            user = getattr(os, "getuid", lambda: "")()
            for root in (str(cache_dir()), os.path.join(tempfile.gettempdir(), f"fps-qp-numba-{user}")):
                self = cls(py_func, py_file, root)
                try:
                    self.ensure_cache_path()
                except OSError:
                    continue
                return self
            return None

    classes = caching.CacheImpl._locator_classes
    if not any(c.__name__ == FpsQpCacheLocator.__name__ for c in classes):
        classes.insert(0, FpsQpCacheLocator)


_STAMP: list = []


def _package_stamp() -> str:
    """A digest of every fps_qp source file's path, modification time and size (once per process)."""
    if not _STAMP:
        import hashlib

        digest = hashlib.sha1()
        for folder, _, files in sorted(os.walk(_PACKAGE)):
            for name in sorted(files):
                if name.endswith(".py"):
                    stat = os.stat(os.path.join(folder, name))
                    digest.update(f"{os.path.relpath(os.path.join(folder, name), _PACKAGE)}:{stat.st_mtime_ns}:"
                                  f"{stat.st_size};".encode())
        _STAMP.append(digest.hexdigest())
    return _STAMP[0]


def _numba_njit():
    """numba's ``njit`` with fps-qp's options, or None (not installed, or FPS_QP_NUMBA=0)."""
    if os.environ.get("FPS_QP_NUMBA", "1").strip().lower() in ("0", "false", "no", "off"):
        return None
    try:
        import numba
        from numba.core import caching
    except ImportError:
        return None
    _install_cache_locator(caching)
    return numba.njit(cache=True, error_model="numpy", nogil=True)


_njit = _numba_njit()
#: True when :func:`jit` compiles (numba installed and not disabled).
COMPILED = _njit is not None


def jit(function: F) -> F:
    """Compile ``function`` with numba when available, else return it unchanged."""
    return _njit(function) if _njit is not None else function


def interpreted(kernel: Callable) -> Callable:
    """The Python function behind a kernel (itself when it was not compiled)."""
    return getattr(kernel, "py_func", kernel)
