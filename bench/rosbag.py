"""Benchmark of ``uvms export --ros2-bag``: exporting the default run (60 s, 6000 rows) as a ROS 2 bag, against
reading its run folder and writing its ``trajectory.csv`` in the same process (not a test; always exits 0).

The run folder is the default docking run, simulated once without figures (or ``--run DIR``, any run folder).
After one untimed export (numba's cached kernels and the imports load), each candidate runs in turn (A B C A B C
...), so a slow phase of a shared machine hits each alike; the table has the median and the best. The target: a
warm export of the default run in ≤ 3 s.

* **read the run folder**: ``trajectory.csv`` and ``scene.json`` into memory, as the exporter does first;
* **write trajectory.csv**: the log written again, as every run writes it;
* **export the ROS 2 bag**: :func:`uvms.export.write_ros2_bag`, the Foxglove layout included.

    /work/venv/bin/python bench/rosbag.py [--run DIR] [--passes N] [--quick]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

try:
    from _common import environment, fmt, print_table, run_main
except ImportError:  # imported as bench.rosbag
    from bench._common import environment, fmt, print_table, run_main

TARGET_S = 3.0


def _default_run(folder: Path) -> Path:
    from uvms.scenarios import load_scenario, run_scenario

    out = folder / "run"
    run_scenario(load_scenario(), out, figures=False, replay=False)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, help="a run folder (default: the default docking run, simulated once)")
    parser.add_argument("--passes", type=int, default=3, help="rounds of the three candidates (default 3)")
    parser.add_argument("--quick", action="store_true", help="one pass")
    args = parser.parse_args(argv)
    if args.quick:
        args.passes = 1

    from importlib.metadata import version

    from uvms.export import write_ros2_bag
    from uvms.export.runfolder import RunFolder
    from uvms.sim.trajectory import Trajectory

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run = args.run or _default_run(tmp)
        bag = tmp / "bag"

        def export():
            shutil.rmtree(bag, ignore_errors=True)
            return write_ros2_bag(run, bag)

        traj = Trajectory.from_csv(run / "trajectory.csv")
        candidates = {
            "read the run folder (trajectory.csv, scene.json)": lambda: RunFolder.read(run),
            "write trajectory.csv": lambda: traj.to_csv(tmp / "trajectory.csv"),
            "export the ROS 2 bag": export,
        }
        report = export()  # untimed: the kernels and imports load
        times: dict[str, list[float]] = {name: [] for name in candidates}
        for _ in range(args.passes):
            for name, fn in candidates.items():
                start = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - start)
        size = sum(f.stat().st_size for f in bag.iterdir())

    base = statistics.median(times["read the run folder (trajectory.csv, scene.json)"])
    print(f"Run: {report.rows} rows, {report.messages} messages on {len(report.counts)} topics, "
          f"{size / 1e6:.1f} MB of bag; {args.passes} passes.\n")
    print_table(["", "median [s]", "best [s]", "× reading the folder"],
                [[name, fmt(statistics.median(t)), fmt(min(t)), fmt(statistics.median(t) / base, 1)]
                 for name, t in times.items()])
    export_s = statistics.median(times["export the ROS 2 bag"])
    verdict = "meets" if export_s <= TARGET_S else "misses"
    print(f"\nA warm export takes {export_s:.2f} s: {verdict} the target of ≤ {TARGET_S:g} s "
          f"({export_s / report.rows * 1e6:.0f} µs a row).")
    print(environment(rosbags=version("rosbags")))


if __name__ == "__main__":
    run_main(main)
