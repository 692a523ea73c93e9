"""Where numba caches the compiled kernels: one directory per version of the uvms sources.

numba invalidates a cached function only when its own source file changes, not when a function it calls (and
inlines) in another module does, so a cache can silently run old code after an edit. Keying the cache directory
by a hash of the kernels' sources makes any edit of them start a fresh cache. The kernels' sources are every
module except the Python-only ones of :data:`PYTHON_ONLY` (the command line, the scenarios, the engine's Python
loop, the figures, the sweeps): no kernel imports them, so their edits cannot change a compiled kernel, and they
keep the cache (``tests/test_numba_cache.py`` checks that no module of the kernels imports one of them). The
root is ``$NUMBA_CACHE_DIR`` if set, else the user's cache directory (``$XDG_CACHE_HOME`` or ``~/.cache``).

The root may be shared with other folders (``$NUMBA_CACHE_DIR`` often is), so uvms marks each cache folder it
creates with a file :data:`MARKER` and prunes old caches among the marked folders only: a folder of the user's,
even one named ``uvms-...``, is never touched. (Caches written before the marker existed are not pruned either;
delete them by hand.)
"""

from __future__ import annotations

import hashlib
import os
import shutil
import time
from pathlib import Path

import numba
from numba.core import event

from uvms.atomic import write_text_atomic

MARKER = ".uvms-numba-cache"  # in every cache folder that uvms created: only such folders are ever pruned
PYTHON_ONLY = ("analysis/", "batch/", "envs/", "export/", "scenarios/", "viz/", "cli.py", "conventions.py",
               "model/describe.py", "model/pinocchio.py", "sim/compiling.py", "sim/engine.py", "sim/plugins.py",
               "sim/runfolder.py", "sim/trajectory.py", "warmup.py")
"""The modules (paths under ``src/uvms``; a trailing ``/``: the whole package) that define no kernel and that no
kernel's module imports: their edits leave the cache as it is."""


def kernel_sources() -> list[Path]:
    """The source files whose edits start a fresh cache: every uvms module outside :data:`PYTHON_ONLY`."""
    root = Path(__file__).resolve().parent
    return [path for path in sorted(root.rglob("*.py"))
            if not path.relative_to(root).as_posix().startswith(PYTHON_ONLY)]


def source_hash() -> str:
    """SHA-1 of the kernels' source files (their relative paths and contents)."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for path in kernel_sources():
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


def load_without_refresh() -> bool:
    """Let numba load a cached compile without first loading every registry of its compiler; True if installed.

    numba's ``Cache.load_overload`` refreshes the target context before it looks in the cache: it imports and
    installs all of numba's typing and lowering registries (numpy's linear algebra among them, and through it
    scipy.linalg), 0.3–0.5 s of a warm run that compiles nothing. A cached compile needs none of them to be
    loaded and run; its code needs numba's runtime (NRT), which is initialized here instead. A cache miss costs
    nothing more: numba's compiler refreshes the context itself before it compiles. A numba whose cache lacks
    the methods used here keeps its own way (slower to load, never wrong).
    """
    from numba.core import caching
    from numba.core.runtime import rtsys

    cache = caching.Cache
    if getattr(cache.load_overload, "_uvms", False):
        return True
    if not (hasattr(cache, "_guard_against_spurious_io_errors") and hasattr(cache, "_load_overload")
            and hasattr(rtsys, "initialize")):
        return False

    def load_overload(self, sig, target_context):
        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)
        return None  # (the guard swallowed an I/O error: a miss, as in numba's)

    load_overload._uvms = True
    cache.load_overload = load_overload
    return True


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


class CompileClock(event.Listener):
    """numba's compiles while it is open (a context manager): ``signatures`` compiled (every kernel and
    specialization, the ones compiled inside others included, and those a helper process compiled for this one:
    :func:`count_elsewhere`) and ``seconds`` spent compiling in this process (the outermost compiles' wall time,
    so nested ones are not counted twice)."""

    def __init__(self):
        self.signatures, self.seconds, self._depth, self._t0 = 0, 0.0, 0, 0.0

    def on_start(self, ev) -> None:
        if self._depth == 0:
            self._t0 = time.perf_counter()
        self._depth += 1

    def on_end(self, ev) -> None:
        self._depth -= 1
        self.signatures += 1
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._t0

    def __enter__(self) -> CompileClock:
        event.register("numba:compile", self)
        _OPEN_CLOCKS.append(self)
        return self

    def __exit__(self, *exc) -> None:
        event.unregister("numba:compile", self)
        _OPEN_CLOCKS.remove(self)


_OPEN_CLOCKS: list[CompileClock] = []


def count_elsewhere(signatures: int) -> None:
    """Add the signatures that another process compiled for this one to the open clocks."""
    for clock in _OPEN_CLOCKS:
        clock.signatures += signatures


def argument_types(args: tuple) -> tuple:
    """numba's types of the arguments ``args`` (as a dispatcher types those of a call from Python)."""
    from numba.core.typing.typeof import Purpose, typeof

    return tuple(typeof(a, Purpose.argument) for a in args)


def is_cached(dispatcher, args: tuple) -> bool:
    """Whether ``dispatcher`` has its compile for the arguments ``args`` in this process or in the cache (True
    also when numba's cache cannot be read here: then nothing is done ahead of the compile)."""
    try:
        signature = argument_types(args)
        if signature in dispatcher.overloads:
            return True
        cache = dispatcher._cache
        return cache._index_key(signature, dispatcher.targetctx.codegen()) in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba's cache internals differ (another version): assume it is cached
        return True


def type_only(py_func, signature: tuple) -> None:
    """Type the Python function ``py_func`` for ``signature`` as a kernel would be, without compiling it:
    every kernel it calls is compiled (and cached) as its call types it, but its own code is not optimized nor
    made into machine code (the caller of those kernels that will run does that)."""
    from numba.core import compiler
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.registry import cpu_target

    flags = compiler.Flags()
    flags.no_compile = flags.no_cpython_wrapper = flags.no_cfunc_wrapper = flags.nrt = True
    with global_compiler_lock:
        cpu_target.target_context.refresh()
        compiler.compile_extra(cpu_target.typing_context, cpu_target.target_context, py_func, signature, None,
                               flags, {})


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
