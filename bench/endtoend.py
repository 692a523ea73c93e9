"""Benchmark of a whole warm ``uvms dock``: the command's wall time against the simulation alone (not a test;
always exits 0).

Each probe is a new process on the warm numba cache (one untimed ``uvms dock`` fills it first), timed from its
start to its exit, as a user waits for it:

* **simulation alone**: import uvms, build and simulate the default scenario, write nothing;
* **uvms dock**: the default command: summary, trajectory, scene, the PNG figures and ``replay.html``, the figures
  drawn by two worker processes while the main one simulates and writes;
* **uvms dock, figures in one process**: the same files, ``--figure-workers 0`` (the figures one after another);
* **uvms dock --pdf --video**: everything the command wrote before issue 17 (PDF copies and ``animation.gif``).

The probes run in turn (A B C D A B C D ...), so a slow phase of a shared machine hits each alike; the table has
the median and the best of each, and the CPU time (user + system, the figure workers included). The target: a
warm ``uvms dock`` in ≤ 2 s on a 2-core machine.

``--against SRC`` adds a probe of ``uvms dock`` of another version, in turn with the others, for a ratio that
holds on a busy machine: SRC is the root of its source tree (``git worktree add /tmp/uvms-6929a77 6929a77``),
imported in place of this one, with a numba cache of its own (its first, untimed run compiles it: a few minutes).
The probes import from bytecode, as a user's commands do: ``PYTHONDONTWRITEBYTECODE`` is dropped from their
environment (a tree without bytecode would compile every module at every start).

    /work/venv/bin/python bench/endtoend.py [--quick] [--passes N] [--against SRC]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

try:
    from _common import environment, fmt, other_version, print_table, run_main
except ImportError:  # imported as bench.endtoend
    from bench._common import environment, fmt, other_version, print_table, run_main

TARGET_S = 2.0
SIMULATE = "from uvms.scenarios import load_scenario, simulate; simulate(load_scenario())"


def probes(out: str, against: str | None = None) -> dict[str, tuple[list[str], dict[str, str]]]:
    """{name: (command, environment)} of the probes; ``against``: also the other version's ``uvms dock``."""
    dock = [sys.executable, "-m", "uvms.cli", "dock", "--quiet", "--out"]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    commands = {
        "simulation alone": [sys.executable, "-c", SIMULATE],
        "uvms dock": dock + [f"{out}/a"],
        "uvms dock, figures in one process": dock + [f"{out}/b", "--figure-workers", "0"],
        "uvms dock --pdf --video": dock + [f"{out}/c", "--pdf", "--video"],
    }
    found = {name: (command, env) for name, command in commands.items()}
    if against is not None:
        found[against_name(against)] = (dock + [f"{out}/d"], other_version(against, f"{out}/against-cache", env))
    return found


def against_name(source: str) -> str:
    return f"uvms dock, the version at {source}"


def timed(command: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one run of ``command``, its children included."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env=env)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 passes instead of 5")
    parser.add_argument("--passes", type=int, help="passes over the probes (default 5, --quick 2)")
    parser.add_argument("--against", metavar="SRC", help="also `uvms dock` of the version at this source tree")
    args = parser.parse_args(argv)
    passes = args.passes or (2 if args.quick else 5)
    other_name = against_name(args.against) if args.against else None
    import numba

    print("# uvms end-to-end benchmark: a warm `uvms dock` (new process, warm numba cache) vs the simulation "
          "alone\n")
    print(environment(numba=numba.__version__) + f" {os.cpu_count()} cores; load average at the start "
          f"{os.getloadavg()[0]:.2f}.")
    with tempfile.TemporaryDirectory(prefix="uvms-endtoend-") as out:
        commands = probes(out, args.against)
        for name in ("uvms dock", *([other_name] if other_name else [])):
            command, env = commands[name]  # fills the cache if cold
            subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env=env)
        samples: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
        for _ in range(passes):
            for name, (command, env) in commands.items():
                samples[name].append(timed(command, env))
        sizes = {name: sum(f.stat().st_size for f in Path(out, key).iterdir() if not f.name.startswith("."))
                 for name, key in (("uvms dock", "a"), ("uvms dock --pdf --video", "c"))}
        page_kb = Path(out, "a", "replay.html").stat().st_size / 1024
    median = {name: statistics.median(w for w, _ in s) for name, s in samples.items()}
    alone = median["simulation alone"]
    rows = []
    for name, s in samples.items():
        walls = [w for w, _ in s]
        rows.append((name, fmt(median[name]), fmt(min(walls)), fmt(statistics.median(c for _, c in s)),
                     "—" if name in ("simulation alone", other_name) else f"+{median[name] - alone:.2f}",
                     f"{sizes[name] / 1e6:.1f}" if name in sizes else "—"))
    print(f"\n{passes} passes; wall and CPU time of the whole process, interpreter start included.\n")
    print_table(["probe", "wall, median [s]", "wall, best [s]", "CPU [s]", "over the simulation [s]",
                 "folder [MB]"], rows)
    dock = median["uvms dock"]
    ok = "met" if dock <= TARGET_S else "MISSED"
    print(f"\nA warm `uvms dock`: {dock:.2f} s (target ≤ {TARGET_S:g} s, {ok}): the simulation alone {alone:.2f} s, "
          f"writing the folder {dock - alone:.2f} s more (the figures in one process: "
          f"+{median['uvms dock, figures in one process'] - alone:.2f} s; with PDFs and the GIF: "
          f"+{median['uvms dock --pdf --video'] - alone:.2f} s). replay.html: {page_kb:.0f} kB. Load average at the "
          f"end {os.getloadavg()[0]:.2f} (other work on a shared machine shows in the wall times).")
    if other_name:
        other = median[other_name]
        print(f"Against the version at {args.against} in the same run: {dock / other:.2f}× its {other:.2f} s.")
    return 0


if __name__ == "__main__":
    run_main(main)
