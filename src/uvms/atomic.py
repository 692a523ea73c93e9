"""Atomic file writes: a reader sees the old file or the new one, never a part of the new one.

The data go to a temporary file in the same folder (so the rename stays on one file system), which is flushed to
disk and then renamed over the target (``os.replace``, atomic on POSIX and Windows). If anything fails or the
process is interrupted before the rename, the target is untouched and the temporary file is removed; only a hard
crash (power loss, ``SIGKILL``) can leave one behind: a hidden file ``.NAME.<random>.tmp`` beside the target, which
readers of a folder should skip (every name that starts with a dot).

The new file gets the permissions of a file created with ``open`` (``0o666`` less the umask), not the ``0o600``
of :func:`tempfile.mkstemp`. Contents written piece by piece (the ``trajectory.csv`` of a long run) go through
:func:`write_atomic_with` and are never held in memory whole.
"""

from __future__ import annotations

import io
import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO, TextIO

__all__ = ["write_atomic_with", "write_bytes_atomic", "write_text_atomic", "write_text_atomic_with"]


def write_atomic_with(path: str | Path, write: Callable[[BinaryIO], object]) -> Path:
    """Replace the file ``path`` by what ``write(f)`` writes into the open binary file ``f``, in one step
    (temporary file in the same folder, fsync, rename); return the path. The folder must exist."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:  # also on Ctrl-C: never leave the temporary file behind
        tmp.unlink(missing_ok=True)
        raise
    _fsync_folder(path.parent)
    return path


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`write_atomic_with`); return the path."""
    return write_atomic_with(path, lambda f: f.write(data))


def write_text_atomic(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (newlines as given); return the path."""
    return write_bytes_atomic(path, text.encode(encoding))


def write_text_atomic_with(path: str | Path, write: Callable[[TextIO], object]) -> Path:
    """Replace the text file ``path`` (UTF-8, newlines as written) by what ``write(f)`` writes into the open text
    file ``f``, in one step, as :func:`write_atomic_with`; return the path."""

    def text(f: BinaryIO) -> None:
        wrapper = io.TextIOWrapper(f, encoding="utf-8", newline="")
        try:
            write(wrapper)
            wrapper.flush()
        finally:
            wrapper.detach()  # the binary file stays open for the fsync

    return write_atomic_with(path, text)


def _fsync_folder(folder: Path) -> None:
    """Make the rename itself durable (POSIX); a no-op where folders cannot be opened (Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
