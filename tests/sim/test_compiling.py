"""The loop compiled in two processes on a cold cache (``uvms.sim.compiling.compile_loop``): how many processes,
when it runs at all, the helper's protocol, an interrupt, and (slow) a whole cold compile that gives the same bits."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from uvms import Simulation, _numba_cache
from uvms.errors import ConfigError
from uvms.sim import compiling
from uvms.sim import loop as L


@pytest.fixture(scope="module")
def docking():
    """The default docking loop, run for a few periods (so its loop is compiled, or loaded, in this process)."""
    sim = Simulation.from_scenario("docking")
    sim.run_periods(3)
    return sim


HELPER = "from uvms.sim.compiling import _helper; _helper()"


def _loop_args(sim):
    return sim.params, sim.state, sim._io, sim._rows


def test_the_number_of_processes_comes_from_the_environment_or_the_cores(monkeypatch):
    monkeypatch.setenv(compiling.PROCESSES_ENV, "1")
    assert compiling.compile_processes() == 1
    monkeypatch.setenv(compiling.PROCESSES_ENV, "3")
    assert compiling.compile_processes() == 3
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv(compiling.PROCESSES_ENV, bad)
        with pytest.raises(ConfigError, match=f"{compiling.PROCESSES_ENV}: got '{bad}'.*allowed: a number"):
            compiling.compile_processes()
    monkeypatch.delenv(compiling.PROCESSES_ENV)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    assert compiling.compile_processes() == 2
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})
    assert compiling.compile_processes() == 1


def test_a_loop_that_is_compiled_already_starts_no_helper(docking, monkeypatch):
    assert _numba_cache.is_cached(L.run_chunk.dispatcher, (*_loop_args(docking)[:3], 0, 1, docking._rows, 0, 0))

    def no_helper(job):
        raise AssertionError("a helper was started for a loop that is compiled")

    monkeypatch.setattr(compiling, "_start_helper", no_helper)
    assert compiling.compile_loop(*_loop_args(docking), processes=2) is None


def test_an_unknown_cache_counts_as_cached():
    """numba's cache internals of another version: nothing is done ahead of the compile (it happens as before)."""
    assert _numba_cache.is_cached(object(), (1.0,))


def test_the_helper_types_its_group_in_a_fresh_process(docking, tmp_path):
    """The helper's side of the protocol: it unpickles the group's types, finds the same cache folder, and types
    its group there without an error; every kernel is cached already in this session, so it compiles none."""
    signature = _numba_cache.argument_types((*_loop_args(docking), 0, 0.0))
    job = compiling.write_job(tmp_path / "job.pickle", L.COMPILE_GROUPS[0], signature, _numba_cache.cache_dir())
    env = dict(os.environ, NUMBA_CACHE_DIR=str(_numba_cache.cache_dir().parent))
    out = subprocess.run([sys.executable, "-c", HELPER, str(job)], env=env, capture_output=True, text=True,
                         check=True)
    report = json.loads(out.stdout)
    assert report["error"] is None and report["signatures"] == 0


def test_the_helper_refuses_another_cache_folder(docking, tmp_path):
    signature = _numba_cache.argument_types((*_loop_args(docking), 0, 0.0))
    job = compiling.write_job(tmp_path / "job.pickle", L.COMPILE_GROUPS[0], signature, tmp_path / "elsewhere")
    out = subprocess.run([sys.executable, "-c", HELPER, str(job)], capture_output=True, text=True, check=True)
    report = json.loads(out.stdout)
    assert report["signatures"] == 0 and "RuntimeError: the helper's cache is" in report["error"]


def test_both_groups_type_the_stages_of_the_loop(docking):
    """Each group types (here, with every kernel cached) for the loop's arguments; a stage whose call did not
    match run_chunk's would fail to type here or compile apart in run_chunk."""
    signature = _numba_cache.argument_types((*_loop_args(docking), 0, 0.0))
    with _numba_cache.CompileClock() as clock:
        for group in L.COMPILE_GROUPS:
            _numba_cache.type_only(group, signature)
    assert clock.signatures == 0  # every kernel they call is the one run_chunk compiled: loaded, not compiled


def test_an_interrupt_ends_the_helper_and_is_raised(docking, monkeypatch):
    helpers = []

    def sleeping_helper(job):
        helpers.append(subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                                        stdout=subprocess.PIPE, start_new_session=True))
        return helpers[-1]

    def interrupted(group, signature):
        raise KeyboardInterrupt

    monkeypatch.setattr(_numba_cache, "is_cached", lambda dispatcher, args: False)
    monkeypatch.setattr(compiling, "_start_helper", sleeping_helper)
    monkeypatch.setattr(_numba_cache, "type_only", interrupted)
    with pytest.raises(KeyboardInterrupt):
        compiling.compile_loop(*_loop_args(docking), processes=2)
    assert helpers[0].poll() is not None  # ended, and reaped


def test_a_helper_that_fails_costs_only_its_compile(docking, monkeypatch):
    monkeypatch.setattr(_numba_cache, "is_cached", lambda dispatcher, args: False)
    monkeypatch.setattr(compiling, "_start_helper", lambda job: subprocess.Popen(
        [sys.executable, "-c", "raise SystemExit(3)"], stdout=subprocess.PIPE))
    with pytest.warns(compiling.ParallelCompileWarning, match="ended with status 3.*UVMS_COMPILE_PROCESSES=1"):
        report = compiling.compile_loop(*_loop_args(docking), processes=2)
    assert report.signatures == 0 and report.error == "the helper process ended with status 3"


def test_the_command_line_shows_a_warning_as_one_line(monkeypatch, capsys):
    """A warning of a command (here the helper's failure, raised by the command itself) is one line of the
    command's, and the usual display is back afterwards."""
    import warnings

    from uvms import cli

    def warns(args):
        warnings.warn("the parallel compile of the loop's kernels failed (…)", compiling.ParallelCompileWarning)
        return 0

    shown = warnings.showwarning
    monkeypatch.setattr(cli, "_scenarios", warns)
    assert cli.main(["scenarios"]) == 0
    assert capsys.readouterr().err == "uvms scenarios: warning: the parallel compile of the loop's kernels failed (…)\n"
    assert warnings.showwarning is shown


COLD = """
import json, sys
import numpy as np
from uvms._numba_cache import CompileClock
from uvms.scenarios.config import load_scenario
from uvms.scenarios.run import simulate
with CompileClock() as clock:
    run = simulate(load_scenario(overrides=["simulation.duration_s=2"]))
np.save(sys.argv[1], run.trajectory.array())
print(json.dumps({"signatures": clock.signatures}))
"""


@pytest.mark.slow
def test_a_cold_compile_in_two_processes_gives_the_same_bits(tmp_path, docking):
    """On an empty cache, with the parallel compile: the helper compiles kernels for the run's process, which
    loads them, and the run's bits are this session's (a whole cold compile, about a minute on two cores)."""
    from uvms.scenarios.config import load_scenario
    from uvms.scenarios.run import simulate

    here = simulate(load_scenario(overrides=["simulation.duration_s=2"])).trajectory.array()
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), **{compiling.PROCESSES_ENV: "2"})
    out = subprocess.run([sys.executable, "-c", COLD, str(tmp_path / "cold.npy")], env=env, capture_output=True,
                         text=True, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1])["signatures"] > 300  # (this process's and the helper's)
    assert np.array_equal(here, np.load(tmp_path / "cold.npy"), equal_nan=True)
