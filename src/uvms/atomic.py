"""Write a file so that readers see either its old content or its whole new content, never a part.

The data goes into a temporary file in the same folder (so the rename stays on one file system), is flushed to
disk (``fsync``), and then replaces the target with :func:`os.replace`, which is atomic on POSIX and Windows. An
error or an interrupt on the way removes the temporary file and leaves the target as it was. The temporary file
is created with mode 0o666 less the umask, as ``open(path, "w")`` would create the target.
"""

from __future__ import annotations

import io
import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO, TextIO


def write_atomic_with(path: str | Path, write: Callable[[BinaryIO], object]) -> None:
    """Replace the file ``path`` by what ``write(f)`` writes into the open binary file ``f``, in one step
    (temporary file in the same folder, fsync, rename): for contents written piece by piece, which need never be
    held in memory whole (the ``trajectory.csv`` of a long run)."""
    path = Path(path)
    while True:
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
            break
        except FileExistsError:  # another writer's temporary file: draw another name
            continue
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Replace the file ``path`` by ``data`` in one step (temporary file in the same folder, fsync, rename)."""
    write_atomic_with(path, lambda f: f.write(data))


def write_text_atomic(path: str | Path, text: str) -> None:
    """Replace the file ``path`` by ``text`` (UTF-8, newlines as given) in one step, as :func:`write_bytes_atomic`."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_text_atomic_with(path: str | Path, write: Callable[[TextIO], object]) -> None:
    """Replace the text file ``path`` (UTF-8, newlines as written) by what ``write(f)`` writes into the open text
    file ``f``, in one step, as :func:`write_atomic_with`."""

    def text(f: BinaryIO) -> None:
        wrapper = io.TextIOWrapper(f, encoding="utf-8", newline="")
        try:
            write(wrapper)
            wrapper.flush()
        finally:
            wrapper.detach()  # the binary file stays open for the fsync

    write_atomic_with(path, text)
