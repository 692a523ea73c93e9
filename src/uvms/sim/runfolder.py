"""Run folders: one run's files, checked before the run starts, written whole, never mixed with another run's.

A run folder holds the files of one run and a marker, ``.uvms-run`` (JSON: the format version and the names of
the files the run wrote; plain names, or names in the run's own subfolders, :data:`SUBFOLDERS`, which a rendered
camera's frames go into). :func:`prepare_run_folder` takes a new or empty folder, or an earlier run folder (whose
listed files it removes first, so that no stale figure stays beside the new ones), and refuses anything else
unless forced. While a run writes, it holds ``.uvms-run.lock``: an advisory ``flock``, which the kernel drops
when its process ends, in a file that names the holder (pid, host, start time). A second run into the same
folder is refused at once; the lock file of a process that died is taken over, with a notice. Every file goes
through a temporary file and a rename (:mod:`uvms.atomic`), so a reader never sees half of one.

:func:`write_run` writes a run's results in the order that loses least when the run is cut short: its files and
``summary.json`` first, with SIGINT and SIGTERM held (:func:`~uvms.interrupts.hold_interrupts`), then the figures
one by one; an interrupt there stops them, and ``summary.json`` is rewritten to say which are missing. A large
file is written piece by piece (:class:`TextStream`); a file that a full disk refuses makes the run failed, with
the reason in its summary. :func:`~uvms.interrupts.terminate_as_interrupt` (here for the command, as
:func:`~uvms.interrupts.hold_interrupts`) makes SIGTERM (``kill``) end a command as Ctrl-C does.

This module knows nothing of scenarios or figures: it takes the contents as data and callables from above.
"""

from __future__ import annotations

import json
import math
import os
import socket
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Self, TextIO

import numpy as np

from uvms.atomic import write_bytes_atomic, write_text_atomic, write_text_atomic_with
from uvms.errors import ConfigError, RunFolderError
from uvms.interrupts import InterruptSignals, hold_interrupts, interrupt_of, terminate_as_interrupt

__all__ = ["FORMAT_VERSION", "LOCK_NAME", "MARKER_NAME", "SUMMARY_NAME", "InterruptSignals", "RunFolder", "TextStream",
           "hold_interrupts", "jsonable", "prepare_run_folder", "terminate_as_interrupt", "write_run"]

try:
    import fcntl
except ImportError:  # Windows: no flock (the folder is then not protected against a second run)
    fcntl = None

MARKER_NAME = ".uvms-run"
"""The marker of a run folder: JSON ``{"format": FORMAT_VERSION, "files": [names]}``."""
LOCK_NAME = ".uvms-run.lock"
"""Held (``flock``) by the run that writes the folder; its text names the holder."""
FORMAT_VERSION = 1
SUMMARY_NAME = "summary.json"
SUBFOLDERS = ("camera",)
"""The subfolders a run may write files into (a rendered camera's frames); any other name is a plain file name."""

Render = Callable[[], Mapping[str, bytes]]
"""Draws one figure and returns its files: {file name: content}."""

_ALLOWED = f"a new or empty folder, or an earlier run folder of uvms (marked by {MARKER_NAME})"


@dataclass(frozen=True)
class TextStream:
    """The text of a result file given as ``write(f)``, which writes it into the open text file ``f`` (UTF-8,
    ``newline=""``) piece by piece: for a file too large to build as one string (``trajectory.csv`` of a long
    run)."""

    write: Callable[[TextIO], object]


Content = Callable[[], str | bytes] | TextStream
"""A result file for :func:`write_run`: a function giving its text, or a :class:`TextStream`."""


class RunFolder:
    """An open run folder, from :func:`prepare_run_folder`: locked for this run, and every file written through it
    is listed in its marker (before it is written, so that even a killed run leaves a marker that covers its
    files). :meth:`close` it, or use it as a context manager, to release the lock.

    ``root``: the folder; ``notices``: what :func:`prepare_run_folder` wants the user told (a stale lock taken
    over, a file system without locks).
    """

    def __init__(self, root: Path, lock: _Lock, notices: list[str], created_dirs: list[Path]):
        self.root = root
        self.notices = tuple(notices)
        self._lock: _Lock | None = lock
        self._created_dirs = created_dirs  # deepest first: removed again if the run writes nothing
        self._files: list[str] = []

    @property
    def files(self) -> tuple[str, ...]:
        """The names of the files this run wrote (or began to write), in order."""
        return tuple(self._files)

    def path(self, name: str) -> Path:
        """The path of the file ``name`` in the folder, listed in the marker from now on (so a later run removes
        it). For a file the caller writes itself; :meth:`write_bytes` and :meth:`write_text` go through it.
        ``name`` is a plain file name, or one in a subfolder of :data:`SUBFOLDERS` (``camera/frame_00001.png``),
        made when needed."""
        if self._lock is None:
            raise ValueError(f"the run folder {self.root} is closed")
        if not _is_plain_name(name):
            raise ValueError(f"not a plain file name for a run folder: {name!r}")
        if name not in self._files:
            self._files.append(name)
            self._write_marker()
        path = self.root / name
        if "/" in name:
            path.parent.mkdir(parents=True, exist_ok=True)
        return path

    def write_bytes(self, name: str, data: bytes) -> Path:
        """Write the file ``name`` whole (temporary file and rename); return its path."""
        path = self.path(name)
        write_bytes_atomic(path, data)
        return path

    def write_text(self, name: str, text: str) -> Path:
        """Write the text file ``name`` (UTF-8) whole; return its path."""
        path = self.path(name)
        write_text_atomic(path, text)
        return path

    def write_stream(self, name: str, stream: TextStream) -> Path:
        """Write the text file ``name`` (UTF-8) whole from ``stream``, never holding all of it in memory; return
        its path."""
        path = self.path(name)
        write_text_atomic_with(path, stream.write)
        return path

    def write_json(self, name: str, value) -> Path:
        """Write ``value`` as indented JSON (through :func:`jsonable`: NaN and infinities as null); return the path."""
        return self.write_text(name, json.dumps(jsonable(value), indent=2) + "\n")

    def close(self) -> None:
        """Write the final marker (the files that exist) and release the lock; a second call does nothing.
        A run that wrote nothing leaves no marker, and no folder if this run created it."""
        if self._lock is None:
            return
        try:
            self._files = [n for n in self._files if os.path.lexists(self.root / n)]
            if self._files:
                self._write_marker()
            else:
                (self.root / MARKER_NAME).unlink(missing_ok=True)
        except OSError:  # a full disk: the marker written before each file lists them all already (and more)
            pass
        finally:
            self._lock.release()
            self._lock = None
        if not self._files:
            for folder in self._created_dirs:
                try:
                    folder.rmdir()
                except OSError:  # no longer empty
                    break

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._lock is None else "open"
        return f"RunFolder({str(self.root)!r}, {state}, files={self._files!r})"

    def _write_marker(self) -> None:
        marker = {"format": FORMAT_VERSION, "files": self._files}
        write_text_atomic(self.root / MARKER_NAME, json.dumps(marker, indent=1) + "\n")


def prepare_run_folder(path: str | Path, *, force: bool = False, field: str = "--out") -> RunFolder:
    """Check, lock and clear the run folder ``path`` before a run starts; return it open.

    Creates ``path`` (and its parents) if needed. Accepts a new or empty folder, or an earlier run folder of uvms,
    whose listed files are removed (other files stay). Anything else (a folder with other files: a home folder,
    a sweep folder, a run folder of an older uvms without a marker) is refused unless ``force``, which writes
    into it anyway (files of the same names are replaced, nothing else is touched).

    Raises :class:`~uvms.errors.ConfigError` naming ``field`` (the option that gave the path) when the folder
    cannot be created or written, when it is a file, when another run holds it, or when it is refused.
    """
    root = Path(path)
    if root.exists() and not root.is_dir():
        raise ConfigError(field, f"{root} is a file, not a folder", _ALLOWED)
    created_dirs = [p for p in (root, *root.parents) if not p.exists() and not p.is_symlink()]
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(field, f"cannot create the folder {root}: {exc.strerror or exc}", _ALLOWED) from None
    lock, notices = _Lock.acquire(root, field)
    try:
        entries = [name for name in os.listdir(root) if name != LOCK_NAME]
        previous = _marker_files(root)
        if previous is not None:
            _remove_files(root, previous)
        elif entries and not force:
            force_option = "--force" if field.startswith("--") else "force=True"
            raise ConfigError(field, f"{root} is neither empty nor a run folder of uvms: it holds {_some(entries)}",
                              f"{_ALLOWED}; or {force_option} to write into it anyway (files of the same names "
                              "are replaced)")
        folder = RunFolder(root, lock, notices, created_dirs)
        folder._write_marker()
        return folder
    except BaseException:
        lock.release()
        raise


def write_run(folder: RunFolder, *, files: Mapping[str, Content], summary: dict,
              figures: Callable[[], Mapping[str, Render]] | None = None) -> dict:
    """Write a run's results into ``folder``; return ``summary``, with the figure fields added.

    First, with SIGINT and SIGTERM held (:func:`hold_interrupts`): the plan of the figures, ``figures()`` = {figure
    name: render} (made first, so that figures drawn elsewhere, :mod:`uvms.viz.workers`, are drawn while the results
    are written), then each of ``files`` ({name: a function giving its text, called here so that building a large
    text is covered too, or a :class:`TextStream` that writes it piece by piece}), then ``summary.json``. Then
    each ``render()`` draws a figure (or waits for it), whose files are written at once. A figure that raises is skipped (the others
    are still drawn); an interrupt (``KeyboardInterrupt``: Ctrl-C, or SIGTERM under
    :func:`terminate_as_interrupt`) stops the figures. With ``figures``, ``summary.json`` is then rewritten with

    * ``figures``: {name: [paths]} of the figures written whole,
    * ``figures_missing``: [names] of the planned figures that were not,
    * ``figures_interrupted``: whether an interrupt stopped them,
    * ``figures_error``: the errors of the figures that failed (only if one did).

    A result file that cannot be written (``OSError``: a full disk, a quota, an I/O error) is left out, and the
    summary says so: ``status`` "failed", its ``reason`` names the file and the error (then the run's own
    reason), ``files_missing`` lists it. Only a ``summary.json`` that cannot be written either raises
    :class:`~uvms.errors.RunFolderError`.

    An interrupt after the results are written is not raised again: the folder is complete, and the summary
    (or, for a command, the record of :func:`terminate_as_interrupt`) says what happened. One that is not a
    signal (a ``KeyboardInterrupt`` raised by code) while the results are written is raised.
    """
    plan: dict[str, Render] = {}
    written: dict[str, list[str]] = {}
    errors: list[str] = []
    results_written = interrupted = False
    try:
        with hold_interrupts():  # one that comes meanwhile is raised when the block ends: figures not begun
            if figures is not None:
                try:
                    plan = dict(figures())
                except Exception as exc:  # noqa: BLE001 - e.g. matplotlib missing: the results stand without figures
                    errors.append(f"{type(exc).__name__}: {exc}")
            _write_results(folder, files, summary)
            results_written = True
        for name, render in plan.items():
            try:
                contents = render()
                with hold_interrupts():  # a figure's files (PNG and PDF) are written all or none
                    written[name] = _write_figure(folder, contents)
            except Exception as exc:  # noqa: BLE001 - a figure must never cost the run its results, nor the others
                interrupt = interrupt_of(exc)  # Ctrl-C that came inside a compiled kernel: an interrupt all the same
                if interrupt is not None:
                    raise interrupt from None
                errors.append(f"{name}: {type(exc).__name__}: {exc}")
    except KeyboardInterrupt:
        if not results_written:
            raise
        interrupted = True
    if figures is None:
        return summary
    summary["figures"] = written
    summary["figures_missing"] = [name for name in plan if name not in written]
    summary["figures_interrupted"] = interrupted
    if errors:
        summary["figures_error"] = "; ".join(errors)
    try:
        with hold_interrupts():
            folder.write_json(SUMMARY_NAME, summary)
    except KeyboardInterrupt:  # it came while the summary was rewritten, the last thing there was to do
        pass
    except OSError as exc:  # the summary of the results stands, without the figure fields
        summary["figures_error"] = "; ".join(errors + [f"{SUMMARY_NAME} not rewritten: {_describe(exc)}"])
    return summary


def _write_results(folder: RunFolder, files: Mapping[str, Content], summary: dict) -> None:
    """The result files, then ``summary.json``; a file that cannot be written makes the run failed (in
    ``summary``, updated in place) rather than ending the writing with a traceback."""
    unwritten: dict[str, str] = {}
    for name, content in files.items():
        try:
            if isinstance(content, TextStream):
                folder.write_stream(name, content)
            else:
                value = content()
                if isinstance(value, bytes):
                    folder.write_bytes(name, value)
                else:
                    folder.write_text(name, value)
        except OSError as exc:
            unwritten[name] = _describe(exc)
    if unwritten:
        problem = "; ".join(f"{name} could not be written: {error}" for name, error in unwritten.items())
        earlier = summary.get("reason")
        summary["status"] = "failed"
        summary["reason"] = f"{problem} (the run: {earlier})" if earlier else problem
        summary["files_missing"] = list(unwritten)
    try:
        folder.write_json(SUMMARY_NAME, summary)
    except OSError as exc:
        lost = f" (nor {', '.join(unwritten)})" if unwritten else ""
        raise RunFolderError(f"cannot write {SUMMARY_NAME} into {folder.root}: {_describe(exc)}{lost}; free space "
                             "there or choose another folder") from exc


def _write_figure(folder: RunFolder, contents: Mapping[str, bytes]) -> list[str]:
    """Write one figure's files ({file name: content}); return their paths. All or none: if one cannot be
    written, those written already are removed and the error raised."""
    paths: list[Path] = []
    try:
        for file_name, data in contents.items():
            paths.append(folder.write_bytes(file_name, data))
    except BaseException:
        for path in paths:
            path.unlink(missing_ok=True)
        raise
    return [str(path) for path in paths]


def _describe(exc: OSError) -> str:
    """'No space left on device' (the system's words for an OSError, without the file name)."""
    return exc.strerror or str(exc)


def jsonable(value):
    """``value`` with numpy scalars as Python numbers, tuples as lists and non-finite floats as None (JSON has no
    NaN: a missing value is written as null)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


# --- the lock ---------------------------------------------------------------------------------------------------
class _Lock:
    """The exclusive ``flock`` on ``folder/.uvms-run.lock`` and the open file that holds it."""

    def __init__(self, path: Path, fd: int):
        self.path = path
        self._fd: int | None = fd

    @classmethod
    def acquire(cls, root: Path, field: str) -> tuple[_Lock, list[str]]:
        """Lock ``root`` for this process; return the lock and the notices for the user. Raises ConfigError if
        another process holds it or the folder cannot be written."""
        path = root / LOCK_NAME
        notices: list[str] = []
        while True:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise ConfigError(field, f"cannot write into the folder {root}: {exc.strerror or exc}",
                                  _ALLOWED) from None
            try:
                if not _flock(fd, path, notices):
                    holder = _describe_holder(_read_fd(fd))
                    raise ConfigError(field, f"{root} is in use by another uvms run ({holder})",
                                      "a folder that no other run is writing: wait for that run to end, or "
                                      "choose another folder")
                if _same_file(fd, path):
                    break
            except BaseException:
                os.close(fd)
                raise
            os.close(fd)  # the holder released (and removed) the file between our open and our lock: again
        previous = _read_fd(fd)
        if previous.strip():
            notices.append(f"took over the stale lock {path} of {_describe_holder(previous)}: that run ended "
                           "without releasing it")
        holder = {"pid": os.getpid(), "host": socket.gethostname(), "since": datetime.now().isoformat("T", "seconds")}
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, (json.dumps(holder) + "\n").encode())
        os.fsync(fd)
        return cls(path, fd), notices

    def release(self) -> None:
        """Remove the lock file and drop the lock (in that order, so nobody locks a file that is then removed)."""
        if self._fd is None:
            return
        try:
            if _same_file(self._fd, self.path):
                self.path.unlink()
        except OSError:
            pass
        finally:
            os.close(self._fd)
            self._fd = None


def _flock(fd: int, path: Path, notices: list[str]) -> bool:
    """Take the exclusive lock without waiting; False if another process holds it. Where the platform or the
    file system has no locks, say so in ``notices`` and go on unlocked."""
    if fcntl is None:
        notices.append(f"cannot lock {path} on this platform: a second run into this folder would not be stopped")
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    except OSError as exc:  # ENOLCK, EOPNOTSUPP: a file system without locks
        notices.append(f"cannot lock {path} ({exc.strerror}): a second run into this folder would not be stopped")
    return True


def _same_file(fd: int, path: Path) -> bool:
    try:
        on_disk = os.stat(path)
    except FileNotFoundError:
        return False
    mine = os.fstat(fd)
    return (mine.st_dev, mine.st_ino) == (on_disk.st_dev, on_disk.st_ino)


def _read_fd(fd: int) -> str:
    os.lseek(fd, 0, os.SEEK_SET)
    return os.read(fd, 4096).decode("utf-8", errors="replace")


def _describe_holder(text: str) -> str:
    """'pid 123 on host h, since 2025-01-01T12:00:00' from the text of a lock file."""
    try:
        holder = json.loads(text)
        return f"pid {holder['pid']} on host {holder['host']}, since {holder['since']}"
    except (ValueError, KeyError, TypeError):
        return f"a holder that left no readable name: {text.strip()[:80]!r}"


# --- the marker -------------------------------------------------------------------------------------------------
def _marker_files(root: Path) -> list[str] | None:
    """The files listed by the marker of an earlier run in ``root``, or None if there is no valid marker."""
    try:
        marker = json.loads((root / MARKER_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(marker, dict) or marker.get("format") != FORMAT_VERSION or not isinstance(marker.get("files"),
                                                                                                list):
        return None
    return [name for name in marker["files"] if isinstance(name, str) and _is_plain_name(name)]


def _remove_files(root: Path, names: list[str]) -> None:
    """Remove the listed files of an earlier run (plain files and links only: never outside root), then the
    subfolders they leave empty."""
    folders = set()
    for name in names:
        path = root / name
        if "/" in name and (path.parent.is_symlink() or not path.parent.is_dir()):  # (a linked folder: not ours)
            continue
        if path.is_symlink() or path.is_file():
            path.unlink(missing_ok=True)
        if "/" in name:
            folders.add(path.parent)
    for folder in sorted(folders, key=lambda f: len(f.parts), reverse=True):
        try:
            folder.rmdir()
        except OSError:  # not empty (a file of the user's), or gone
            pass


def _is_plain_name(name: str) -> bool:
    """A file name without a folder part, or one in a subfolder of :data:`SUBFOLDERS` (``camera/frame_00001.png``),
    and not one of the run folder's own files."""
    folder, _, base = name.rpartition("/")
    if folder and folder not in SUBFOLDERS:
        return False
    return (bool(base) and base not in (".", "..") and (folder or base not in (MARKER_NAME, LOCK_NAME))
            and "\\" not in name and "\0" not in name)


def _some(names: list[str], n_shown: int = 3) -> str:
    """'a, b, c and 4 more'."""
    shown = sorted(names)[:n_shown]
    rest = len(names) - len(shown)
    return ", ".join(shown) + (f" and {rest} more" if rest else "")
