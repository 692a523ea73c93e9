"""The compiled loop of a run, compiled in two processes when numba's cache does not hold it yet.

numba compiles under one lock per process, so threads cannot share a compile; processes can, through the cache.
Before the first call of :func:`uvms.sim.loop.run_chunk` for a loop's records, :func:`compile_loop` starts a
helper process that types one group of the loop's stages while this process types the other
(:data:`uvms.sim.loop.COMPILE_GROUPS`): typing a group compiles and caches every kernel it calls, for the types the
loop will use, and run_chunk's own compile then loads them. ``$UVMS_COMPILE_PROCESSES`` = 1 compiles in the run's
process only (the default on one core, and in a daemonic worker process, such as a Dask worker's). A helper that
fails costs time, never a result: what it did not compile compiles in the run's process, and
:class:`ParallelCompileWarning` says why.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import pickle
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from uvms import _numba_cache
from uvms.errors import ConfigError
from uvms.sim.loop import COMPILE_GROUPS, SENSE, run_chunk

PROCESSES_ENV = "UVMS_COMPILE_PROCESSES"


class ParallelCompileWarning(RuntimeWarning):
    """The helper process of a loop's parallel compile failed (the message says why): the run goes on, and the
    kernels the helper did not compile compile in the run's own process, after its own."""


@dataclass(frozen=True)
class LoopCompile:
    """What :func:`compile_loop` did: the ``signatures`` its helper process compiled (those of the first group of
    :data:`~uvms.sim.loop.COMPILE_GROUPS`) in ``helper_s`` seconds, and its wall time ``wall_s``; ``error``: why
    the helper compiled nothing (its kernels then compile in this process), or None."""

    signatures: int
    helper_s: float
    wall_s: float
    error: str | None = None


def compile_processes() -> int:
    """How many processes compile a loop that is not cached yet: ``$UVMS_COMPILE_PROCESSES``, else 2 where this
    process may run on two cores or more and start processes (not a daemonic worker), else 1."""
    value = os.environ.get(PROCESSES_ENV, "").strip()
    if value:
        if not value.isdigit() or int(value) < 1:
            raise ConfigError(PROCESSES_ENV, f"got {value!r}", "a number of processes >= 1 (1: compile in this "
                              "process only; the loop's kernels compile in at most 2)")
        return int(value)
    if multiprocessing.current_process().daemon:
        return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # (not Linux)
        cores = os.cpu_count() or 1
    return 2 if cores >= 2 else 1


def compile_loop(loop, state, io, rows, processes: int | None = None) -> LoopCompile | None:
    """Before the first call of :func:`uvms.sim.loop.run_chunk` for these records (its arguments: the loop's
    parameters, its state, the period's records and a block of rows): when that compile is not cached yet and
    ``processes`` (default :func:`compile_processes`) is 2 or more, compile the kernels of the loop's stages in two
    processes at once, the first group of :data:`~uvms.sim.loop.COMPILE_GROUPS` in a helper and the second here,
    so that run_chunk's own compile loads them. None when there is nothing to do. An interrupt (Ctrl-C, SIGTERM under
    :func:`~uvms.sim.runfolder.terminate_as_interrupt`) ends the helper and is raised; a helper that fails
    costs only its kernels' compile here, and a :class:`ParallelCompileWarning`."""
    processes = compile_processes() if processes is None else processes
    args = (loop, state, io, 0, 1, rows, SENSE, SENSE)
    if processes < 2 or _numba_cache.is_cached(run_chunk.dispatcher, args):
        return None
    start = time.perf_counter()
    signature = _numba_cache.argument_types((loop, state, io, rows, 0, 0.0))  # a group's arguments
    with tempfile.TemporaryDirectory(prefix="uvms-compile-") as tmp:
        job = write_job(Path(tmp) / "job.pickle", COMPILE_GROUPS[0], signature, _numba_cache.cache_dir())
        try:
            helper = _start_helper(job)
        except OSError as exc:  # no process to be had: all of it compiles here
            return _reported(LoopCompile(0, 0.0, time.perf_counter() - start, f"no helper process: {exc}"))
        try:
            try:
                _numba_cache.type_only(COMPILE_GROUPS[1], signature)
            except Exception:  # noqa: BLE001, S110 - a loop that does not compile: run_chunk's compile says why
                pass
            out, _ = helper.communicate()
        except BaseException:
            helper.kill()
            helper.wait()
            raise
    try:
        report = json.loads(out)
        signatures, seconds, error = int(report["signatures"]), float(report["seconds"]), report["error"]
    except (ValueError, KeyError, TypeError):
        signatures, seconds, error = 0, 0.0, f"the helper process ended with status {helper.returncode}"
    _numba_cache.count_elsewhere(signatures)
    return _reported(LoopCompile(signatures, seconds, time.perf_counter() - start, error))


def _reported(report: LoopCompile) -> LoopCompile:
    """``report``, after a :class:`ParallelCompileWarning` if its helper failed."""
    if report.error is not None:
        warnings.warn(f"the parallel compile of the loop's kernels failed ({report.error}); they compile in this "
                      f"process instead ({PROCESSES_ENV}=1 skips the helper)", ParallelCompileWarning, stacklevel=3)
    return report


def write_job(path: Path, group, signature: tuple, cache: Path) -> Path:
    """Write the helper's job into ``path``: the group (one of :data:`~uvms.sim.loop.COMPILE_GROUPS`), its
    argument types and the cache folder it must compile into (:func:`_helper` reads it); returns ``path``."""
    path.write_bytes(pickle.dumps((group.__name__, signature, str(cache))))
    return path


def _start_helper(job: Path) -> subprocess.Popen:
    """The helper process of :func:`compile_loop`, on the job in the file ``job``, in a session of its own (Ctrl-C
    at the terminal reaches only this process, which ends it), importing this uvms (the same sources, so the same
    cache folder)."""
    source_root = str(Path(__file__).resolve().parent.parent)
    paths = [source_root] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(_numba_cache.cache_dir().parent), PYTHONPATH=os.pathsep.join(paths))
    env[PROCESSES_ENV] = "1"
    return subprocess.Popen([sys.executable, "-c", "from uvms.sim.compiling import _helper; _helper()", str(job)],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)


def _helper() -> None:
    """The helper process of :func:`compile_loop`: reads (group, signature, cache folder) from the file its
    argument names, types the group, and writes {signatures, seconds, error} as JSON to stdout."""
    report = {"signatures": 0, "seconds": 0.0, "error": None}
    try:
        group, signature, cache = pickle.loads(Path(sys.argv[1]).read_bytes())
        if str(_numba_cache.cache_dir()) != cache:
            raise RuntimeError(f"the helper's cache is {_numba_cache.cache_dir()}, not {cache}")
        with _numba_cache.CompileClock() as clock:
            _numba_cache.type_only({g.__name__: g for g in COMPILE_GROUPS}[group], signature)
        report.update(signatures=clock.signatures, seconds=clock.seconds)
    except Exception as exc:  # noqa: BLE001 - reported: the run's process compiles what is missing
        report["error"] = f"{type(exc).__name__}: {exc}"
    sys.stdout.write(json.dumps(report))
