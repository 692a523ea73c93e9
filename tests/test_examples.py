"""Every script in examples/ runs headless (MPLBACKEND=Agg, from an empty folder) and prints what it promises.

Each script is run as a user would run it, in a fresh interpreter; the checks below are on its output, so an
example that silently stops converging, or stops docking, fails here.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))
TIMEOUT_S = 180  # each takes well under 20 s alone; generous for a loaded 2-core machine

# lines (regular expressions, searched in stdout) that each example must print
EXPECTED = {
    "01_build_a_model.py": [
        r"9 bodies, 8 joints, 7 thrusters, nq = 15, nv = 14",
        r"symmetric: True, eigenvalues in \[\d\S*, \d\S*\] \(all > 0",
        r"diag M_dry\[0:3\]  = \[87\.99 87\.99 87\.99\]",
        r"rest for 5 s: base moved \d\.\d\de[-+]\d\d m",
        r"free fall with added mass +: initial sink acceleration +0\.\d+ m/s²",
        r"free fall without added mass : initial sink acceleration +0\.\d+ m/s²",
    ],
    "02_custom_hierarchy.py": [
        r"the joint task gives up joint [1-8]",
        r"after 12 s: distance error 0\.3 → \S+ m, camera position 0\.2 → \S+ m, camera angle 10 → \S+ deg",
        r"the joint task, lowest in priority, gave way",
    ],
    "03_run_docking_from_code.py": [
        r"activation 'robust'",
        r"status ok \(completed the configured duration\), docked: True at t = \d+\.\d s",
        r"obstacle: closest approach \d\.\d{3} m \(radius 0\.3 m",
        r"trajectory\.csv: 4500 rows x \d+ columns",
        r"run folder \(temporary\) .*config\.resolved\.toml.*summary\.json.*trajectory\.csv",
    ],
    "04_hull_clearance.py": [
        r"run  0: radius 0\.\d\d m, hull clearance [+-]\d\.\d{3} m without contact; with contact +\d+\.\d N",
        r"10 runs: the base origin entered the obstacle in 0 \(the paper's measure\), the hull in \d+, at most",
        r"with contact on, the hull touched the obstacle in \d+ runs, at most \d+\.\d N",
    ],
    "05_insertion_study.py": [
        r"run  0: offset +\d\.\d cm, current 0\.\d\d m/s, K_c +\d+ N/m: (not )?latched",
        r"8 runs: \d latched; peak force",
    ],
    "06_safety_placements.py": [
        r"the hull swept 600 sampled poses over 59\.9 s of the obstacle-free run",
        r"200 centres from \d+ draws in the box \(rejected: \d+ not swept, \d+ near the start, \d+ near the docked",
        r"they span x [+-]\d\.\d\d … [+-]\d\.\d\d m, y",
    ],
}


def run_example(script: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONIOENCODING="utf-8")
    env.pop("DISPLAY", None)
    return subprocess.run([sys.executable, str(script), *args], check=False, cwd=cwd, env=env, capture_output=True,
                          text=True, encoding="utf-8", timeout=TIMEOUT_S)


def test_every_example_has_expectations():
    assert SCRIPTS, f"no examples in {EXAMPLES}"
    assert {s.name for s in SCRIPTS} == set(EXPECTED)


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_example_runs_headless(script, tmp_path):
    proc = run_example(script, tmp_path)
    assert proc.returncode == 0, f"{script.name} exited with {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    for pattern in EXPECTED.get(script.name, []):
        assert re.search(pattern, proc.stdout), f"{script.name}: no line matches {pattern!r} in\n{proc.stdout}"
    assert len(proc.stdout.strip().splitlines()) >= 3, "an example prints a few lines"
    assert list(tmp_path.iterdir()) == [], "an example leaves nothing behind in the working folder"


def test_docking_example_writes_a_given_folder(tmp_path):
    """The docking example's --out option keeps the run folder (the default is a temporary one, removed)."""
    out = tmp_path / "run"
    proc = run_example(EXAMPLES / "03_run_docking_from_code.py", tmp_path, "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    for name in ("config.resolved.toml", "summary.json", "trajectory.csv"):
        assert (out / name).is_file(), name
    assert "(temporary)" not in proc.stdout
