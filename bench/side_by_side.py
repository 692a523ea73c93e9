"""Benchmark of whole runs against another version, both at once, one on each core (not a test; always exits 0).

This machine switches between two speeds about 1.45× apart, within a run, so a ratio of whole runs timed one after
the other is loose even when they alternate. Here each round starts this version's run and the other version's run
of the same scenario at the same moment, in two processes, one per core: both see the same speed, and the ratio
of their real-time factors (simulated time over the wall time of the loop, the summary's ``real_time_factor``)
holds. SRC is the root of the other version's source tree (``git worktree add /tmp/uvms-b630d46 b630d46``),
imported in place of this one, with a numba cache of its own (``--cache DIR`` keeps it between runs of this
script); one untimed run of each version and scenario fills the caches first (minutes when cold). Figures are
excluded, as in ``bench/docking.py``.

    /work/venv/bin/python bench/side_by_side.py --against SRC [--cache DIR] [--rounds N] [SCENARIO ...]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

try:
    from _common import environment, fmt, other_version, print_table, run_main
except ImportError:  # imported as bench.side_by_side
    from bench._common import environment, fmt, other_version, print_table, run_main

DEFAULT = ("docking", "station-keeping", "docking-safety")
PROBE = ("import json, sys; from uvms.scenarios import load_scenario, simulate; from uvms.scenarios.run import "
         "summarize; print(json.dumps(summarize(simulate(load_scenario(sys.argv[1])))['real_time_factor']))")


def environments(against: str, cache: str) -> dict[str, dict[str, str]]:
    """{version: environment} of this version and of the one at ``against`` (its sources, its cache)."""
    return {"this version": dict(os.environ), "the other": other_version(against, cache)}


def side_by_side(scenario: str, envs: dict[str, dict[str, str]]) -> dict[str, float]:
    """{version: real-time factor} of one run of ``scenario`` per version, started together."""
    runs = {name: subprocess.Popen([sys.executable, "-c", PROBE, scenario], env=env, stdout=subprocess.PIPE,
                                   text=True) for name, env in envs.items()}
    out = {}
    for name, process in runs.items():
        stdout, _ = process.communicate()
        if process.returncode != 0:
            raise RuntimeError(f"{scenario} failed in {name} (status {process.returncode})")
        out[name] = float(json.loads(stdout))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", metavar="SRC", required=True, help="the other version's source tree")
    parser.add_argument("--cache", metavar="DIR", help="the other version's numba cache (default: a new one)")
    parser.add_argument("--rounds", type=int, default=5, help="rounds per scenario (default 5)")
    parser.add_argument("scenarios", nargs="*", default=DEFAULT, help="packaged scenarios to run")
    args = parser.parse_args(argv)
    print("# uvms: whole runs side by side with another version, one process per core\n")
    print(environment() + f" {os.cpu_count()} cores; the other version: {args.against}.")
    rows = []
    with tempfile.TemporaryDirectory(prefix="uvms-side-by-side-") as fresh:
        envs = environments(args.against, args.cache or fresh)
        for scenario in args.scenarios:
            side_by_side(scenario, envs)  # (fills both caches)
            rounds = [side_by_side(scenario, envs) for _ in range(args.rounds)]
            ratios = [r["this version"] / r["the other"] for r in rounds]
            rows.append((scenario, ", ".join(fmt(r["this version"], 1) for r in rounds),
                         ", ".join(fmt(r["the other"], 1) for r in rounds),
                         ", ".join(f"{x:.3f}" for x in ratios), f"{statistics.median(ratios):.3f}"))
    print(f"\nReal-time factor of each round ({args.rounds} rounds, both versions at once):\n")
    print_table(["scenario", "this version", "the other", "ratio", "median ratio"], rows)
    return 0


if __name__ == "__main__":
    run_main(main)
