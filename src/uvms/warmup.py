"""Fill numba's cache ahead of a first run: ``uvms warmup [--jobs N] [SCENARIO ...]``.

Warming a scenario runs it for a few control periods and summarizes it, which compiles every kernel its runs
use: the loop of its parts (one entry point, :func:`uvms.sim.loop.run_chunk`) and the kernels of its setup and
its summary. Several scenarios warm in parallel processes (``--jobs``): each compiles its own entry points into
the one cache directory (numba writes each index atomically; two processes that compile a shared kernel at
once only cost a recompile). A Dockerfile or a CI job runs it once, after installing.

A scenario's run compiles its loop on two cores (:func:`uvms.sim.compiling.compile_loop`), when the cache does
not hold it yet; with several scenarios and ``jobs`` above 1, each compiles in its own process, without a helper.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from uvms.sim.compiling import PROCESSES_ENV

WARM_PERIODS = 3  # control periods: the first runs through the Python step, the others in a compiled chunk


@dataclass(frozen=True)
class Warmed:
    """What warming a scenario compiled: ``signatures`` (0: it was cached already) in ``compile_s`` seconds, of
    ``wall_s`` in all."""

    scenario: str
    signatures: int
    compile_s: float
    wall_s: float


def warm_scenario(name: str) -> Warmed:
    """Compile (or load) every kernel that a run of scenario ``name`` uses (a packaged name or a file)."""
    from uvms._numba_cache import CompileClock
    from uvms.scenarios import load_scenario
    from uvms.scenarios.run import simulate, summarize

    start = time.perf_counter()
    with CompileClock() as clock:
        config = load_scenario(name)
        periods = WARM_PERIODS / config.simulation.control_rate_hz
        config = load_scenario(name, [f"simulation.duration_s={periods!r}"])
        summarize(simulate(config))
    return Warmed(name, clock.signatures, clock.seconds, time.perf_counter() - start)


def warm(names: list[str], jobs: int = 1) -> list[Warmed]:
    """Warm each scenario of ``names``, ``jobs`` at a time in fresh processes (1: in this process). A name that
    is no scenario raises :class:`~uvms.errors.ConfigError` before anything compiles."""
    from uvms.scenarios import load_scenario

    for name in names:
        load_scenario(name)
    if jobs <= 1 or len(names) <= 1:
        return [warm_scenario(name) for name in names]
    with ProcessPoolExecutor(max_workers=min(jobs, len(names)), mp_context=multiprocessing.get_context("spawn"),
                             initializer=os.environ.__setitem__, initargs=(PROCESSES_ENV, "1")) as pool:
        return list(pool.map(warm_scenario, names))  # (the scenarios keep the cores busy: no helper each)
