"""A run folder on disk: the names of its files, how they are written, what may be removed,
and where a folder may be.

* :func:`write_files` writes files so that a reader never sees one half-written: each goes
  to a temporary name and is renamed into place once all are written (``result.json``
  last); a file that cannot be written (a full disk, a read-only folder) leaves the folder
  as it was and raises :class:`OutputError`.
* :data:`MANIFEST` (``.fps-qp-files``) lists what fps-qp wrote into a folder: a new run
  removes the files of that list it does not write again, and nothing else
  (:func:`written_files`); :func:`record_files` adds files written by other means (the
  rig's streamed log).
* :func:`check_output_dir` refuses, before anything runs, a folder that cannot (or should
  not) be written; :func:`named_folder` keeps a folder named after a file under its parent.

:mod:`fps_qp.results` (the result schema) writes through here and re-exports the names.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

from .errors import FpsQpError

__all__ = [
    "RESULT_JSON", "TRAJECTORY_CSV", "PATH_CSV", "FPS_WEIGHTS_CSV", "RUN_FIGURES", "RUN_FIGURES_3D",
    "RIG_LOG_CSV", "RIG_PLOT_PNG", "DERIVED_FILES", "RUN_FILES", "MANIFEST", "OutputError",
    "write_files", "record_files", "written_files", "check_output_dir", "named_folder", "is_folder_name",
]

RESULT_JSON = "result.json"
TRAJECTORY_CSV = "trajectory.csv"
PATH_CSV = "path.csv"
FPS_WEIGHTS_CSV = "fps_weights.csv"
#: The figures of a planar run (:func:`fps_qp.plots.plot_run`).
RUN_FIGURES = ("potential_field.png", "arm_snapshots.png", "joint_angles.png", "tip_error.png")
#: The figures of a 3-D run (position or pose task).
RUN_FIGURES_3D = ("arm_3d.png", "joint_angles.png", "tip_error.png")
#: What the rig's player writes into a run folder (:mod:`fps_qp.rig.player`).
RIG_LOG_CSV = "rig_log.csv"
RIG_PLOT_PNG = "rig_commanded_vs_measured.png"
#: Files that describe a run, besides result.json and path.csv: a new run in the same folder
#: removes those of them that an earlier fps-qp run wrote (:data:`MANIFEST`) and it does not.
DERIVED_FILES = tuple(dict.fromkeys((TRAJECTORY_CSV, FPS_WEIGHTS_CSV, *RUN_FIGURES, *RUN_FIGURES_3D,
                                     RIG_LOG_CSV, RIG_PLOT_PNG)))
#: What :meth:`fps_qp.results.RunResult.write` may write.
RUN_FILES = (RESULT_JSON, TRAJECTORY_CSV, PATH_CSV, FPS_WEIGHTS_CSV)
#: The list of what fps-qp wrote into a folder, one file name a line.
MANIFEST = ".fps-qp-files"
_KNOWN_FILES = frozenset((*RUN_FILES, *DERIVED_FILES))


class OutputError(FpsQpError):
    """A folder or a file fps-qp was asked to write cannot be written.

    Attributes:
        path: The folder (or file).
        why: What is wrong, in words.
    """

    def __init__(self, path: str | Path, why: str, option: str = "") -> None:
        self.path = str(path)
        self.why = why
        super().__init__(f"{option + ' ' if option else ''}{self.path}: {why}")


def write_files(directory: str | Path, writers: Mapping[str, Callable[[Path], None]], *,
                new_run: bool = False) -> list[Path]:
    """Write files into a folder so that a reader never sees one half-written.

    Each writer writes its file at the temporary path it is given; when all have, they are
    renamed into place in order, :data:`MANIFEST` listing them before the last (put
    ``result.json`` last) is renamed.

    Args:
        directory: The folder; created when missing.
        writers: File name -> ``writer(path)``, in the order they are renamed into place.
        new_run: The files are a new run: the old ``result.json`` goes first (no reader pairs
            it with new files), and the files that the manifest says an earlier fps-qp run
            wrote and these do not are removed. Otherwise the files are added to the
            folder's (figures, a rig log).

    Returns:
        The paths written.

    Raises:
        OutputError: The folder cannot be created, or a file cannot be written (a full
            disk, a read-only file system): nothing is renamed, nothing removed.
    """
    out = Path(directory)
    created = [p for p in (out, *out.parents) if not p.exists()]   # to remove again on failure
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(out, _cannot("be created as a folder", err)) from err
    earlier = written_files(out)
    listed = set(writers) if new_run else earlier | set(writers)
    ordered = list(writers.items())
    # The manifest is staged too, so that putting the files in place takes no space.
    ordered.insert(max(len(ordered) - 1, 0), (MANIFEST, lambda path: path.write_text(_listing(listed), "utf-8")))
    staged: list[tuple[Path, Path]] = []
    placed = False
    try:
        for name, writer in ordered:
            staged.append((_temporary(out, name), out / name))
            try:
                writer(staged[-1][0])
            except OSError as err:
                raise OutputError(out, _cannot(f"hold {name}", err)) from err
        if new_run:
            (out / RESULT_JSON).unlink(missing_ok=True)
        for temp, final in staged[:-1]:
            os.replace(temp, final)
        for name in earlier - listed:
            (out / name).unlink(missing_ok=True)
        os.replace(*staged[-1])     # the last (result.json) once all it describes is in place
        placed = True
    except OSError as err:
        raise OutputError(out, _cannot("be written", err)) from err
    finally:
        for temp, _ in staged:
            temp.unlink(missing_ok=True)
        for folder in created if not placed else ():
            with contextlib.suppress(OSError):
                folder.rmdir()      # only when empty: what this call created, nothing else
    return [final for _, final in staged if final.name != MANIFEST]


def _temporary(out: Path, name: str) -> Path:
    """A fresh hidden name beside ``out / name``, with its suffix (matplotlib reads it)."""
    return out / f".{name}.{os.getpid()}-{secrets.token_hex(4)}.tmp{Path(name).suffix}"


def record_files(directory: str | Path, names: Iterable[str]) -> None:
    """Add files written into ``directory`` by other means (the rig's streamed log) to its
    :data:`MANIFEST`, so that a later run may remove them.

    Raises:
        OutputError: The manifest cannot be written.
    """
    out = Path(directory)
    try:
        _write_manifest(out, written_files(out) | set(names))
    except OSError as err:
        raise OutputError(out, _cannot(f"hold {MANIFEST}", err)) from err


def written_files(directory: str | Path) -> set[str]:
    """The files of ``directory`` that an earlier fps-qp run wrote: those its :data:`MANIFEST`
    lists (only names fps-qp writes), or for a run folder of an fps-qp without a manifest
    (a ``result.json`` with a schema version), its data files."""
    out = Path(directory)
    try:
        listed = (out / MANIFEST).read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        try:
            legacy = "schema_version" in json.loads((out / RESULT_JSON).read_text())
        except (OSError, ValueError, AttributeError):
            legacy = False
        listed = list(RUN_FILES) if legacy else []
    return {name for name in listed if name in _KNOWN_FILES and (out / name).is_file()}


def _write_manifest(out: Path, names: set[str]) -> None:
    temp = _temporary(out, MANIFEST)
    try:
        temp.write_text(_listing(names), "utf-8")
        os.replace(temp, out / MANIFEST)
    finally:
        temp.unlink(missing_ok=True)


def _listing(names: set[str]) -> str:
    return "".join(f"{name}\n" for name in sorted(names))


def _cannot(what: str, err: OSError) -> str:
    return f"cannot {what} ({err.strerror or err})"


def check_output_dir(path: str | Path, option: str = "--out") -> Path:
    """Refuse, before anything runs, a folder that fps-qp could not (or should not) write.

    Args:
        path: The output folder, existing or not.
        option: How the user gave it, for the message.

    Raises:
        OutputError: Empty, the root of the file system or the home directory, a file, under
            a file, on a read-only file system, or in a folder this user cannot write.
    """
    out = Path(path)

    def fail(why: str) -> OutputError:
        return OutputError(path, why, option)

    if not str(path).strip():
        raise fail("is empty; name a folder for the run")
    try:
        resolved = out.resolve()
        home = Path.home().resolve()
    except (OSError, RuntimeError, KeyError) as err:
        raise fail(f"cannot be resolved ({err})") from err
    if resolved == Path(resolved.anchor) or resolved == home:
        place = "the root of the file system" if resolved == Path(resolved.anchor) else "your home directory"
        raise fail(f"is {place}; name a folder for the run's files")
    existing = next(p for p in (resolved, *resolved.parents) if p.exists())
    if not existing.is_dir():
        raise fail("is a file, not a folder" if existing == resolved else f"{existing} is a file, not a folder")
    try:
        read_only = bool(os.statvfs(existing).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        read_only = False
    if read_only or not os.access(existing, os.W_OK | os.X_OK):
        where = "" if existing == resolved else f"{existing} "
        raise fail(f"{where}is on a read-only file system" if read_only else f"{where}is not writable")
    return out


def is_folder_name(name: str) -> bool:
    """One plain folder name: not empty, ``.`` or ``..``, without a path separator or NUL."""
    return name not in ("", ".", "..") and not any(c in name for c in "/\\\0")


def named_folder(parent: str | Path, name: str, what: str) -> Path:
    """``parent / name`` for a name taken from a file (a config's, a spec's ``name``): one
    plain folder name (:func:`is_folder_name`), so that the output stays under ``parent``.

    Raises:
        OutputError: ``name`` is not a plain folder name.
    """
    if not is_folder_name(name):
        raise OutputError(what, f"{name[:60]!r} is not a folder name, so the output folder cannot be named "
                          f"after it under {parent}/; give --out")
    return Path(parent) / name
