"""Shared helpers of the benchmarks in ``bench/`` (not a benchmark itself).

* timing: :func:`median_call_us` (median of single calls), :func:`mean_per_call_us` (median over rounds of the
  mean time per call inside a round), :func:`median_round_us` (median over rounds of one long call, divided by
  the work it does, e.g. the steps of a rollout), their raw samples (:func:`call_samples_us`,
  :func:`round_samples_us`) and :func:`interleaved_medians` (candidates timed in turn, A B A B ...);
* reporting: :func:`markdown_table`, :func:`print_table`, :func:`environment`;
* :func:`other_version`: the environment of a process that imports another version's source tree;
* :func:`run_main`: the "a benchmark never fails the caller" entry point (always exits 0).

The scripts import it as ``_common`` (``python bench/x.py`` puts ``bench/`` on ``sys.path``) or as
``bench._common`` (``python -m bench.x`` from the repository root).
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

_clock = time.perf_counter_ns


def other_version(source: str, cache: str, env: Mapping[str, str] | None = None) -> dict[str, str]:
    """``env`` (default: this process's) for a process that imports the version whose source tree is at
    ``source`` (``git worktree add /tmp/uvms-REV REV``) in place of this one, with the numba cache ``cache`` (a
    version's compiles must never share another's cache)."""
    return dict(os.environ if env is None else env, PYTHONPATH=str(Path(source).resolve() / "src"),
                NUMBA_CACHE_DIR=str(cache))


def call_samples_us(fn: Callable, args_list: Sequence[tuple] = ((),), calls: int = 1000) -> list[float]:
    """The times (µs) of ``calls`` single calls of ``fn(*args)``, cycling through ``args_list``."""
    n_args = len(args_list)
    samples = []
    for k in range(calls):
        args = args_list[k % n_args]
        start = _clock()
        fn(*args)
        samples.append((_clock() - start) * 1e-3)
    return samples


def median_call_us(fn: Callable, args_list: Sequence[tuple] = ((),), calls: int = 1000) -> float:
    """Median over ``calls`` single calls (µs) of ``fn(*args)``, cycling through ``args_list``."""
    return statistics.median(call_samples_us(fn, args_list, calls))


def mean_per_call_us(fn: Callable, args_list: Sequence[tuple] = ((),), repetitions: int = 1000,
                     rounds: int = 5) -> float:
    """Median over ``rounds`` of the mean per-call time (µs) of ``fn(*args)`` over ``repetitions`` calls."""
    n_args = len(args_list)
    per_round = []
    for _ in range(rounds):
        start = _clock()
        for k in range(repetitions):
            fn(*args_list[k % n_args])
        per_round.append((_clock() - start) * 1e-3 / repetitions)
    return statistics.median(per_round)


def round_samples_us(fn: Callable, rounds: int, units: int = 1, setup: Callable | None = None) -> list[float]:
    """The times (µs) of ``rounds`` calls of ``fn()``, each divided by ``units`` (the work one call does, e.g.
    the number of steps of a rollout). ``setup()``, if given, runs before each round, outside the timing."""
    per_round = []
    for _ in range(rounds):
        if setup is not None:
            setup()
        start = _clock()
        fn()
        per_round.append((_clock() - start) * 1e-3 / units)
    return per_round


def median_round_us(fn: Callable, rounds: int, units: int = 1, setup: Callable | None = None) -> float:
    """Median over ``rounds`` of the time (µs) of one ``fn()`` divided by ``units`` (see
    :func:`round_samples_us`)."""
    return statistics.median(round_samples_us(fn, rounds, units, setup))


def interleaved_medians(samplers: Sequence[Callable[[], list[float]]], passes: int) -> list[float]:
    """Medians of the pooled samples of each sampler, the samplers run in turn ``passes`` times (A B A B ...),
    so that a slow phase of a shared, noisy machine hits every candidate alike."""
    pooled: list[list[float]] = [[] for _ in samplers]
    for _ in range(passes):
        for k, sampler in enumerate(samplers):
            pooled[k].extend(sampler())
    return [statistics.median(s) for s in pooled]


def fit_exponent(x: Sequence[float], y: Sequence[float]) -> float:
    """Least-squares slope p of log y = p log x + c (y ∝ x^p)."""
    lx, ly = np.log(np.asarray(x, dtype=float)), np.log(np.asarray(y, dtype=float))
    return float(np.polyfit(lx, ly, 1)[0])


def fmt(value: float | None, digits: int = 2) -> str:
    """A table cell: a number with ``digits`` decimals, "—" for None or a non-finite value."""
    if value is None or not math.isfinite(value):
        return "—"
    return f"{value:.{digits}f}"


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[object]], align: str | None = None) -> str:
    """A markdown table; ``align`` holds one letter per column: ``l`` (left), ``r`` (right) or ``c`` (centre);
    by default the first column left, the others right."""
    if align is None:
        align = "l" + "r" * (len(headers) - 1)
    rule = {"l": "---", "r": "---:", "c": ":---:"}
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(rule[a] for a in align) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def print_table(headers: Sequence[str], rows: Sequence[Sequence[object]], align: str | None = None) -> None:
    print(markdown_table(headers, rows, align))


def environment(**versions: str | None) -> str:
    """One line: Python, numpy, the given library versions ("not installed" for None), the machine."""
    parts = [f"Python {platform.python_version()}", f"numpy {np.__version__}"]
    parts += [f"{name} {version or 'not installed'}" for name, version in versions.items()]
    return ", ".join(parts) + f", {platform.machine()} ({platform.processor() or 'cpu'})."


def run_main(main: Callable[[], object]) -> None:
    """Run ``main()`` and exit 0 whatever happens: a benchmark never fails the caller (errors go to stderr).
    Bad command-line arguments still exit through argparse, as in the other benchmarks."""
    try:
        main()
    except Exception as exc:  # noqa: BLE001 (a benchmark never fails the caller)
        print(f"benchmark failed: {exc!r}", file=sys.stderr)
    sys.exit(0)
