"""Where numba caches the compiled kernels: one directory per version of the uvms sources.

numba invalidates a cached function only when its own source file changes, not when a function it calls (and
inlines) in another module does, so a cache can silently run old code after an edit. Keying the cache directory
by a hash of every uvms source file makes any edit start a fresh cache. The root is ``$NUMBA_CACHE_DIR`` if set,
else the user's cache directory (``$XDG_CACHE_HOME`` or ``~/.cache``).

The root may be shared with other folders (``$NUMBA_CACHE_DIR`` often is), so uvms marks each cache folder it
creates with a file :data:`MARKER` and prunes old caches among the marked folders only: a folder of the user's,
even one named ``uvms-...``, is never touched. (Caches written before the marker existed are not pruned either;
delete them by hand.)
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numba

from uvms.atomic import write_text_atomic

MARKER = ".uvms-numba-cache"  # in every cache folder that uvms created: only such folders are ever pruned


def source_hash() -> str:
    """SHA-1 of the uvms source files (their relative paths and contents)."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def configure_cache() -> Path:
    """Point numba's cache at the directory of this version of the sources (before any kernel is defined)."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "uvms", "numba")
    path = Path(base) / f"uvms-{source_hash()}"
    _create(path)
    numba.config.CACHE_DIR = str(path)
    _prune(Path(base), keep=path)
    return path


def _create(path: Path) -> None:
    """Create the cache folder of this version, marked as uvms's; an existing folder is left as it is (it may
    not be ours), and a root we cannot write to is numba's problem to report, not an import error."""
    try:
        path.mkdir(parents=True)
    except OSError:  # exists already, or cannot be created
        return
    try:
        write_text_atomic(path / MARKER, "numba kernel cache of uvms; uvms deletes old folders that hold this file\n")
    except OSError:
        pass


def cache_dir() -> Path:
    """The cache directory in use (set by :func:`configure_cache` when uvms is imported)."""
    return Path(numba.config.CACHE_DIR)


def cache_is_empty() -> bool:
    """Whether no kernel of this version of the sources is cached yet: the next run compiles them all (a cold
    start, about three minutes on a 2-core machine; ``bench/coldstart.py``)."""
    return not any(cache_dir().rglob("*.nbi"))


def _prune(base: Path, keep: Path, n_keep: int = 4) -> None:
    """Remove the caches of older source versions, keeping the ``n_keep`` most recently used (never ``keep``).

    Only folders that hold the :data:`MARKER` of a cache that uvms created are candidates."""
    try:
        others = sorted((p for p in base.glob("uvms-*") if p != keep and _is_ours(p)),
                        key=lambda p: p.stat().st_mtime)
    except OSError:
        return
    for old in others[:max(0, len(others) - (n_keep - 1))]:
        shutil.rmtree(old, ignore_errors=True)


def _is_ours(folder: Path) -> bool:
    """Whether ``folder`` is a cache folder that uvms created (a real folder, not a link, holding the marker)."""
    return folder.is_dir() and not folder.is_symlink() and (folder / MARKER).is_file()
