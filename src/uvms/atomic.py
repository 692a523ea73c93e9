"""Atomic file writes: a reader sees the old file or the new one, never a part of the new one.

The data go to a temporary file in the same folder (so the rename stays on one file system), which is flushed to
disk and then renamed over the target (``os.replace``, atomic on POSIX and Windows). If anything fails or the
process is interrupted before the rename, the target is untouched and the temporary file is removed; only a hard
crash (power loss, ``SIGKILL``) can leave one behind: a hidden file ``.NAME.<random>.tmp`` beside the target, which
readers of a folder should skip (every name that starts with a dot).

The new file gets the permissions of a file created with ``open`` (``0o666`` less the umask), not the ``0o600``
of :func:`tempfile.mkstemp`.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

__all__ = ["write_bytes_atomic", "write_text_atomic"]


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, fsync, rename); return the path.

    The folder must exist. An existing file at ``path`` is replaced in one step."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:  # also on Ctrl-C: never leave the temporary file behind
        tmp.unlink(missing_ok=True)
        raise
    _fsync_folder(path.parent)
    return path


def write_text_atomic(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`write_bytes_atomic`); return the path."""
    return write_bytes_atomic(path, text.encode(encoding))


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
