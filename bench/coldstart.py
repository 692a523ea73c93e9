"""Benchmark of a cold start: the default docking run in a fresh process with an empty numba cache (not a test;
always exits 0).

Each probe is a new Python process that imports uvms and simulates the default scenario (60 s, figures
excluded). The cold probes start with an empty ``NUMBA_CACHE_DIR``, so every kernel is compiled (and cached);
the baseline, in the same run, is a warm probe on the cache the first cold probe left, which only loads it.
The cold probes alternate between one process (``UVMS_COMPILE_PROCESSES=1``) and the parallel compile of the
loop (2: a helper process compiles half of the loop's kernels, ``uvms.sim.compiling.compile_loop``).
numba's compile events give the number of compiled signatures, the time spent in LLVM (optimization and
machine code) and the functions with the largest exclusive compile times; ``--signatures`` lists every compiled
signature's function (how many of each).

``--against SRC`` runs a cold probe of another version in the same run, for a ratio that holds on a busy
machine: SRC is the root of its source tree (``git worktree add /tmp/uvms-a12f434 a12f434``), imported in place
of this one.

    python bench/coldstart.py [--quick] [--signatures] [--against SRC]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

try:
    from _common import environment, fmt, other_version, print_table, run_main
except ImportError:  # imported as bench.coldstart
    from bench._common import environment, fmt, other_version, print_table, run_main

TARGET_S = 40.0  # a cold start of the default run on the 2-core machine, in one process
TARGET_PARALLEL_S = 25.0  # the same with the parallel compile
TOP = int(os.environ.get("UVMS_COLDSTART_TOP", "8"))


def probe() -> dict:
    """In this process: import uvms, run the default scenario, and account numba's compile events."""
    t0 = time.perf_counter()
    from numba.core import event

    events: list[tuple[str, str | None, float]] = []
    names: dict[str, int] = {}

    class Recorder(event.Listener):
        def on_start(self, ev):
            name = None
            if ev.kind == "numba:compile":
                fn = ev.data["dispatcher"].py_func
                name = f"{fn.__module__}.{fn.__qualname__}"
                names[name] = names.get(name, 0) + 1
            events.append((ev.kind, name, time.perf_counter()))

        def on_end(self, ev):
            events.append((ev.kind + ":end", None, time.perf_counter()))

    for kind in ("numba:compile", "numba:llvm_lock"):
        event.register(kind, Recorder())
    from uvms._numba_cache import CompileClock
    from uvms.scenarios.config import load_scenario
    from uvms.scenarios.run import simulate, summarize

    t1 = time.perf_counter()
    with CompileClock() as clock:  # (it counts the helper process's signatures too)
        run = simulate(load_scenario())
        summarize(run)
    t2 = time.perf_counter()
    exclusive: dict[str, float] = {}
    stack: list[str] = []
    llvm_s, llvm_depth, llvm_start, last, compiles = 0.0, 0, 0.0, 0.0, 0
    for kind, name, t in events:
        if kind == "numba:llvm_lock":
            llvm_depth += 1
            llvm_start = t if llvm_depth == 1 else llvm_start
        elif kind == "numba:llvm_lock:end":
            llvm_depth -= 1
            llvm_s += (t - llvm_start) if llvm_depth == 0 else 0.0
        elif kind == "numba:compile":
            if stack:
                exclusive[stack[-1]] = exclusive.get(stack[-1], 0.0) + t - last
            stack.append(name)
            compiles += 1
            last = t
        else:
            done = stack.pop()
            exclusive[done] = exclusive.get(done, 0.0) + t - last
            last = t
    top = sorted(exclusive.items(), key=lambda kv: -kv[1])[:TOP]
    return {"import_s": t1 - t0, "simulate_s": t2 - t1, "total_s": t2 - t0, "compiles": compiles, "llvm_s": llvm_s,
            "compile_s": sum(exclusive.values()), "top": top, "status": run.status, "simulated_s": run.t_end_s,
            "helper_signatures": clock.signatures - compiles,
            "signatures": sorted(names.items())}


def run_probe(cache_dir: str, source: str | None = None, processes: int = 1) -> dict:
    """One probe in a new process on ``cache_dir`` (of the version at ``source``, else this one), compiling in
    ``processes`` processes; its wall time includes the interpreter start."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, UVMS_COMPILE_PROCESSES=str(processes))
    if source is not None:
        env = other_version(source, cache_dir, env)
    start = time.perf_counter()
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--probe"], env=env, check=True,
                         capture_output=True, text=True).stdout
    result = json.loads(out.strip().splitlines()[-1])
    result["process_s"] = time.perf_counter() - start
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one cold probe instead of two")
    parser.add_argument("--signatures", action="store_true", help="list every compiled signature's function")
    parser.add_argument("--against", metavar="SRC", help="also a cold probe of the version at this source tree")
    parser.add_argument("--probe", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.probe:
        print(json.dumps(probe()))
        return 0
    import numba

    print("# uvms cold-start benchmark: the default docking run in a new process, empty numba cache vs its cache\n")
    print(environment(numba=numba.__version__))
    cold, parallel = [], []
    with tempfile.TemporaryDirectory(prefix="uvms-coldstart-") as root:
        for k in range(1 if args.quick else 2):  # alternated: the machine's speed drifts
            cold.append(run_probe(os.path.join(root, f"cold{k}")))
            parallel.append(run_probe(os.path.join(root, f"parallel{k}"), processes=2))
        warm = run_probe(os.path.join(root, "cold0"))  # the baseline: the first cold probe's cache, loaded
        other = run_probe(os.path.join(root, "against"), args.against) if args.against else None
    first = cold[0]

    def row(name, c):
        helper = c.get("helper_signatures", 0)
        return (name, fmt(c["process_s"], 1), fmt(c["simulate_s"], 1), c["compiles"], helper or "",
                fmt(c["compile_s"], 1), fmt(c["llvm_s"], 1))

    rows = [row(f"cold (empty cache), one process, probe {k + 1}", c) for k, c in enumerate(cold)]
    rows += [row(f"cold, the loop compiled in 2 processes, probe {k + 1}", c) for k, c in enumerate(parallel)]
    if other is not None:
        rows.append(row(f"cold, the version at {args.against}", other))
    rows.append(row("baseline: warm (the cache loaded)", warm))
    print()
    print_table(["process", "wall [s]", "simulate() [s]", "compiled signatures", "of them by the helper",
                 "compiling here [s]", "of it LLVM [s]"], rows)
    print("\nLargest exclusive compile times (cold probe 1; LLVM work of a kernel includes the callees it links):\n")
    print_table(["function", "[s]"], [(name.removeprefix("uvms."), fmt(t, 2)) for name, t in first["top"]])
    if args.signatures:
        print(f"\nThe {first['compiles']} signatures compiled by cold probe 1, by function:\n")
        print_table(["function", "signatures"], [(n.removeprefix("uvms."), k) for n, k in first["signatures"]])
    median_cold = statistics.median(c["process_s"] for c in cold)
    median_parallel = statistics.median(c["process_s"] for c in parallel)
    ok = "met" if median_cold < TARGET_S else "MISSED"
    ok_parallel = "met" if median_parallel < TARGET_PARALLEL_S else "MISSED"
    ratio = median_parallel / median_cold
    print(f"\nCold start (process wall time, median): {median_cold:.1f} s in one process (target < {TARGET_S:g} s, "
          f"{ok}); {median_parallel:.1f} s with the loop compiled in 2 processes (target < {TARGET_PARALLEL_S:g} "
          f"s, {ok_parallel}), {ratio:.2f}× the one process's; {median_cold / warm['process_s']:.0f}× the warm "
          f"start ({warm['process_s']:.1f} s). Each run: {first['status']}, {first['simulated_s']:.0f} s simulated.")
    if other is not None:
        print(f"Against the version at {args.against} in the same run: {median_cold / other['process_s']:.2f}× its "
              f"cold start ({other['process_s']:.1f} s).")
    return 0


if __name__ == "__main__":
    run_main(main)
