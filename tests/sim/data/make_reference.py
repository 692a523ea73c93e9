"""Generate the reference of the default docking run, ``docking_default_reference.json.gz`` beside this file.

    python tests/sim/data/make_reference.py            # compare today's run with the stored reference
    python tests/sim/data/make_reference.py --write    # store today's run as the reference

The reference holds what ``tests/sim/test_engine.py`` compares a run of the packaged default scenario with:

* the *decisions* of the run, period by period: every change of each set task's activity and of the excluded
  joints (as the period index and the new value), the docking time, the number of rows;
* every 50th row of the log (and the last) at full precision, and the summary's main figures;
* how it was made: the commit, the versions of numpy and numba, the machine, the OpenBLAS kernel.

A run on another machine takes the same decisions and lands within the reference's tolerance on the numbers
(``tests/README.md`` says why, and which comparisons are bit for bit). Regenerate it only after a deliberate
change of the default run's numbers (a model, a gain, a law), never to make a failing test pass; the commit that
does so says what changed, and shows, from this script's comparison before ``--write``:

* the decisions that moved (which activations, switches and the docking time), or that none did;
* the largest change per column group (state, actuators, set tasks), and why it is the expected one.
"""

from __future__ import annotations

import argparse
import datetime
import gzip
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "docking_default_reference.json.gz"
EVERY = 50  # rows sampled: every 50th (0.5 s) and the last
SUMMARY = ("docking_time_s", "final_feature_error", "final_position_error_m", "final_attitude_error_deg",
           "min_obstacle_distance_m", "d_min_m", "obstacle_activations", "excluded_joint_switches", "max_thrust_N",
           "max_joint_torque_Nm", "saturated_fraction", "sim_time_s")


def decision_columns(columns) -> list[str]:
    """The logged columns that are decisions of the loop: each set task's activity and the excluded joints."""
    return [c for c in columns if c.endswith("_task_active") or c.startswith("excluded_joint")]


def changes(values: np.ndarray) -> list[list[float]]:
    """[[period, new value], …] wherever ``values`` changes (the first period included)."""
    at = np.flatnonzero(np.diff(values, prepend=np.nan) != 0.0)
    return [[int(k), float(values[k])] for k in at]


def reference_of(run, summary: dict) -> dict:
    """The reference record of a run of the default scenario."""
    traj = run.trajectory
    a = traj.array()
    columns = list(traj.columns)
    rows = sorted(set(range(0, len(a), EVERY)) | {len(a) - 1})
    return {
        "about": "the default docking run (uvms dock): its decisions period by period, every 50th row and the "
                 "last, the summary; made by tests/sim/data/make_reference.py",
        "generated": provenance(),
        "columns": columns,
        "n_rows": len(a),
        "decisions": {c: changes(a[:, columns.index(c)]) for c in decision_columns(columns)},
        "row_index": rows,
        "rows": a[rows].tolist(),
        "summary": {k: summary[k] for k in SUMMARY},
    }


def provenance() -> dict:
    import numba

    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=HERE, capture_output=True, text=True,
                                check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {"commit": commit, "date": datetime.date.today().isoformat(), "numpy": np.__version__,
            "numba": numba.__version__, "python": platform.python_version(), "machine": platform.machine(),
            "processor": _cpu_model(), "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE", "(default)")}


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def load() -> dict:
    with gzip.open(REFERENCE, "rt") as f:
        return json.load(f)


def compare(new: dict, old: dict) -> list[str]:
    """What moved from ``old`` to ``new``: the decisions, the rows' largest change per column, the summary."""
    lines = []
    for column in sorted(set(new["decisions"]) | set(old.get("decisions", {}))):
        a, b = new["decisions"].get(column), old.get("decisions", {}).get(column)
        if a != b:
            first = next((i for i, (x, y) in enumerate(zip(a or [], b or [])) if x != y), min(len(a or []),
                                                                                               len(b or [])))
            lines.append(f"decisions of {column}: {len(b or [])} -> {len(a or [])} changes, the first that "
                         f"differs is change {first}")
    if not lines:
        lines.append("decisions: all the same")
    shared = [c for c in new["columns"] if c in old["columns"]]
    if new["row_index"] == old["row_index"]:
        x = np.array(new["rows"])[:, [new["columns"].index(c) for c in shared]]
        y = np.array(old["rows"])[:, [old["columns"].index(c) for c in shared]]
        d = np.abs(x - y)
        worst = np.argsort(-d.max(axis=0))[:5]
        lines += [f"largest change: {shared[j]} by {d[:, j].max():.3e}" for j in worst]
    else:
        lines.append("rows: sampled at other periods (the run's length changed)")
    lines += [f"summary {k}: {old['summary'].get(k)} -> {v}" for k, v in new["summary"].items()
              if old["summary"].get(k) != v]
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help="store today's run as the reference")
    args = parser.parse_args(argv)
    from uvms.scenarios import load_scenario
    from uvms.scenarios.run import simulate, summarize

    run = simulate(load_scenario())
    new = reference_of(run, summarize(run))
    if REFERENCE.exists():
        print("\n".join(compare(new, load())))
    if args.write:
        with gzip.open(REFERENCE, "wt", compresslevel=9) as f:
            json.dump(new, f)
        print(f"wrote {REFERENCE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
