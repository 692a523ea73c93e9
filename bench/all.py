"""Every benchmark of ``bench/`` in one command, one after the other (not a test; always exits 0).

    /work/venv/bin/python bench/all.py [--quick]

Each prints its own tables: dynamics vs Pinocchio, the controller step vs the numpy textbook implementation, one
plant step vs MuJoCo, the hull's distance queries vs one plant step, the whole default docking run vs its Python
loop, a compiled period stage by stage, the cost growth with vehicle size, a cold start (empty numba cache) vs a warm one, a whole warm
``uvms dock`` vs the simulation alone, and the default run's ROS 2 bag vs reading its folder.
"""

from __future__ import annotations

import argparse
import importlib

try:
    from _common import run_main
except ImportError:  # imported as bench.all
    from bench._common import run_main

BENCHMARKS = ("dynamics", "controller", "integration", "contact", "docking", "period", "scaling", "coldstart",
              "endtoend", "rosbag")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="pass --quick to every benchmark")
    args = parser.parse_args(argv)
    package = __package__ or ""
    for name in BENCHMARKS:
        print(f"\n{'=' * 20} bench/{name}.py {'=' * 20}\n", flush=True)
        try:  # one failing benchmark does not stop the others
            importlib.import_module(f"{package}.{name}" if package else name).main(["--quick"] if args.quick else [])
        except Exception as exc:  # noqa: BLE001
            print(f"bench/{name}.py failed: {exc!r}", flush=True)
    return 0


if __name__ == "__main__":
    run_main(main)
