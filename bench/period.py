"""Where a compiled control period's time goes, stage by stage (not a test; always exits 0).

Each scenario is run to a moment of interest, then its period is timed inside the compiled chunk
(:func:`uvms.sim.loop.run_chunk`), without leaving compiled code:

* each stage alone (SENSE, REFERENCES, CONTROL, ACTUATE, PLANT, COMMIT), repeated on the period's own inputs;
* the whole period, from the same state (the baseline the stages are compared with, in the same run): what the
  whole costs beyond the sum of its stages is the price of running them in sequence (caches, branch history).

``--refcounts`` also counts numba's reference-count operations (an atomic increment or decrement of an array's
reference count) per period and per stage. perf cannot see into JIT-compiled code, and these operations, which
numba emits whenever compiled code takes an array out of a record or passes a view to another kernel, are a
cost that no profile of the Python side shows. The count patches numba's runtime before anything is compiled or
loaded, so it is a diagnostic for this script only: its kernels are compiled into a cache of their own (code
compiled with the count calls the counter, and must never be loaded by a process without it), and the times it
prints then include the counting's own small cost.

    /work/venv/bin/python bench/period.py [--quick] [--refcounts] [SCENARIO@T_S ...]
"""

from __future__ import annotations

import argparse
import ctypes
import os
import sys
import tempfile
import time
from pathlib import Path

try:
    from _common import environment, fmt, print_table, run_main
except ImportError:  # imported as bench.period
    from bench._common import environment, fmt, print_table, run_main

DEFAULT = ("docking@20", "station-keeping@10", "docking-safety@5", "intervention@4", "intervention@11")
REFCOUNT_CACHE = Path(tempfile.gettempdir()) / "uvms-bench-period-refcounts"
"""The numba cache of ``--refcounts`` runs (their code calls the counter: no other process may load it)."""
STAGES = ("SENSE", "REFERENCES", "CONTROL", "ACTUATE", "PLANT", "COMMIT")


def count_reference_operations() -> ctypes.c_int64:
    """Make numba's runtime count its atomic reference-count operations into the returned counter (before any
    kernel is compiled or loaded: every compiled module calls the runtime's atomic add and subtract), with the
    kernels compiled into a cache of their own (:data:`REFCOUNT_CACHE`)."""
    if "numba" in sys.modules:
        raise RuntimeError("count the reference operations before numba is imported")
    os.environ["NUMBA_CACHE_DIR"] = str(REFCOUNT_CACHE)
    os.environ["UVMS_COMPILE_PROCESSES"] = "1"  # (a helper process would compile without the counter, or abort)
    import llvmlite.binding as llvm
    from llvmlite import ir
    from numba.core.runtime import nrtdynmod

    counter = ctypes.c_int64(0)
    llvm.add_symbol("uvms_bench_refcount_ops", ctypes.addressof(counter))
    word = nrtdynmod._word_type

    def define_atomic(module, op, ordering):
        fn = ir.Function(module, ir.FunctionType(word, [word.as_pointer()]), name=f"nrt_atomic_{op}")
        builder = ir.IRBuilder(fn.append_basic_block())
        total = module.globals.get("uvms_bench_refcount_ops")
        if total is None:
            total = ir.GlobalVariable(module, word, name="uvms_bench_refcount_ops")
            total.linkage = "external"
        builder.store(builder.add(builder.load(total), ir.Constant(word, 1)), total)
        old = builder.atomic_rmw(op, fn.args[0], ir.Constant(word, 1), ordering=ordering)
        builder.ret(getattr(builder, op)(old, ir.Constant(word, 1)))
        return fn

    nrtdynmod._define_atomic_inc_dec = define_atomic
    from uvms import _refcounts

    _refcounts.COUNT_INTO = "uvms_bench_refcount_ops"  # the loop's plain counts (uvms._refcounts) count too
    return counter


def profile(spec: str, periods: int, rounds: int, counter):
    """(µs per stage alone, µs per whole period, reference-count operations per stage and per period, the
    control period [s])."""
    import numpy as np

    import uvms
    from uvms.records import copy_record, restore_record
    from uvms.sim import loop as L

    name, t_s = spec.split("@")
    sim = uvms.Simulation.from_scenario(name)
    sim.run_for(float(t_s))
    if sim.camera is not None:  # the camera's pixel noise of the periods to come, as a compiled chunk gets it
        sim._camera_noise(sim.k, periods)
    rows = np.empty((periods, len(sim.columns)))
    snap = copy_record(sim.state)

    def chunk(first, last, n):
        return L.run_chunk(sim.params, sim.state, sim._io, sim.k, n, rows, first, last)[0]

    def timed(first, last, n):
        best = float("inf")
        for _ in range(rounds):
            restore_record(sim.state, snap)
            start = time.perf_counter()
            done = chunk(first, last, n)
            best = min(best, (time.perf_counter() - start) / max(done, 1))
        return best * 1e6

    def counted(first, last, n):
        if counter is None:
            return float("nan")
        restore_record(sim.state, snap)
        before = counter.value
        done = chunk(first, last, n)
        return (counter.value - before) / max(done, 1)

    stage_us, stage_ops = [], []
    for s in range(len(STAGES)):
        restore_record(sim.state, snap)
        if s > 0:  # the period's inputs of stage s: the stages before it, once
            chunk(L.SENSE, s - 1, 1)
        stage_us.append(timed(s, s, periods))
        stage_ops.append(counted(s, s, periods))
    whole_us = timed(L.SENSE, L.COMMIT, periods)
    whole_ops = counted(L.SENSE, L.COMMIT, periods)
    return stage_us, whole_us, stage_ops, whole_ops, sim.period_s


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer timing rounds")
    parser.add_argument("--refcounts", action="store_true", help="count numba's reference-count operations too")
    parser.add_argument("specs", nargs="*", default=DEFAULT, help="SCENARIO@T_S: the scenario and the time to profile")
    args = parser.parse_args(argv)
    counter = count_reference_operations() if args.refcounts else None
    rounds = 5 if args.quick else 20
    print("# uvms: a compiled control period, stage by stage (best of "
          f"{rounds} rounds of 100 periods from one state)\n")
    print(environment())
    print()
    header = ("scenario @ t [s]",) + tuple(s.lower() for s in STAGES) + ("Σ stages", "whole period", "real-time factor")
    rows, op_rows = [], []
    for spec in args.specs:
        stage_us, whole_us, stage_ops, whole_ops, period_s = profile(spec, 100, rounds, counter)
        rows.append((spec,) + tuple(fmt(u, 1) for u in stage_us) + (fmt(sum(stage_us), 1), fmt(whole_us, 1),
                                                                       fmt(period_s * 1e6 / whole_us, 0)))
        op_rows.append((spec,) + tuple(fmt(o, 0) for o in stage_ops) + (fmt(whole_ops, 0),))
    print("µs per period, and the real-time factor of the whole period alone:\n")
    print_table(header, rows)
    if counter is not None:
        print("\nnumba reference-count operations per period:\n")
        print_table(("scenario @ t [s]",) + tuple(s.lower() for s in STAGES) + ("whole period",), op_rows)
    return 0


if __name__ == "__main__":
    run_main(main)
