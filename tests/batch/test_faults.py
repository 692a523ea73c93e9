"""Fault tests against a real distributed engine: nothing lost, nothing mixed (issue #12).

A Dask scheduler and workers run as separate processes on 127.0.0.1 (``dask_processes.py``); the sweeps run in
this process (threads, when two must run at once, or a sweep must be disturbed while it runs). Every wait is
bounded and every process is killed at the end. The runs are short (20 s simulated at dt = 0.01 s, about 0.25 s
of wall time each, so that a sweep of 6 runs on one worker lasts long enough to be disturbed in its middle).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from dask_processes import DaskProcesses, wait_for, wait_until
from helpers import interruptible_child

from uvms.batch import ClusterError, SweepSpec, run_sweep
from uvms.cli import main

SHORT = ("simulation.duration_s=20", "simulation.dt_s=0.01")
VARY = ("obstacle.radius_m=uniform(0.2,0.4)", "obstacle.center_m[1]=uniform(-0.8,-0.3)")
SPEC = SweepSpec(runs=6, variations=VARY, overrides=SHORT, seed=5)
OTHER = SweepSpec(runs=6, variations=VARY, overrides=SHORT, seed=6)
TIMING = ("wall_time_s", "setup_time_s", "real_time_factor")  # differ from run to run
JOIN_TIMEOUT_S = 120.0  # a whole sweep of this module, on a loaded 2-core machine


def _cli_args(spec: SweepSpec, out: Path) -> list[str]:
    argv = ["sweep", "--runs", str(spec.runs), "--seed", str(spec.seed), "--out", str(out)]
    for item in spec.variations:
        argv += ["--vary", item]
    for item in spec.overrides:
        argv += ["--set", item]
    return argv


def _results(rows: list[dict]) -> list[dict]:
    """The rows by index, without the timing fields (which differ from run to run)."""
    return [{k: v for k, v in r.items() if k not in TIMING} for r in sorted(rows, key=lambda r: r["index"])]


def _csv_results(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in TIMING} for r in csv.DictReader(f)]


def _row_files(out: Path) -> list[Path]:
    return sorted((out / "rows").glob("*.json")) if (out / "rows").is_dir() else []


class Background(threading.Thread):
    """Call ``function(*args, **kwargs)`` in a thread; ``result()`` joins (bounded) and returns or raises."""

    def __init__(self, function, *args, **kwargs):
        super().__init__(daemon=True)
        self._call = (function, args, kwargs)
        self._value = self._error = None

    def run(self):
        function, args, kwargs = self._call
        try:
            self._value = function(*args, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            self._error = exc

    def result(self, timeout_s: float = JOIN_TIMEOUT_S):
        self.join(timeout_s)
        assert not self.is_alive(), f"still running after {timeout_s} s"
        if self._error is not None:
            raise self._error
        return self._value


@pytest.fixture
def dask_processes(tmp_path):
    """Dask processes of one test, all killed at its end."""
    processes = DaskProcesses(tmp_path)
    yield processes
    processes.close()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two workers (``w0``, ``w1``) for this module, and an observer client on the scheduler."""
    from dask.distributed import Client

    processes = DaskProcesses(tmp_path_factory.mktemp("dask"))
    try:
        scheduler = processes.scheduler()
        for name in ("w0", "w1"):
            processes.worker(scheduler, name)
        with Client(scheduler.address, timeout=10, set_as_default=False) as observer:
            wait_for(observer, ["w0", "w1"])
            yield processes, scheduler, observer
    finally:
        processes.close()


@pytest.fixture(scope="module")
def alone(cluster, tmp_path_factory):
    """SPEC and OTHER, each run alone on the module's cluster: the undisturbed results."""
    _, scheduler, _ = cluster
    out = tmp_path_factory.mktemp("alone")
    return {spec.seed: run_sweep(spec, out / str(spec.seed), scheduler=scheduler.address, progress=False,
                                 figures=False) for spec in (SPEC, OTHER)}


def test_the_undisturbed_sweeps_differ(alone):
    for result in alone.values():
        assert result.complete and len(result.rows) == 6
        assert all(r["status"] == "ok" for r in result.rows), [r["reason"] for r in result.rows]
    assert _results(alone[5].rows) != _results(alone[6].rows)  # else the next test could not tell them apart


def test_two_concurrent_sweeps_on_one_scheduler_give_what_each_gives_alone(cluster, alone, tmp_path):
    """Tasks were submitted under fixed keys (``uvms-run-N``): a seed-6 sweep started while a seed-5 sweep ran
    got the seed-5 rows. The keys now derive from the sweep's identity."""
    _, scheduler, _ = cluster
    sweeps = [Background(run_sweep, spec, tmp_path / str(spec.seed), scheduler=scheduler.address, progress=False,
                         figures=False) for spec in (SPEC, OTHER)]
    for sweep in sweeps:
        sweep.start()
    for spec, sweep in zip((SPEC, OTHER), sweeps, strict=True):
        result = sweep.result()
        assert result.complete
        assert _results(result.rows) == _results(alone[spec.seed].rows), f"seed {spec.seed}"
        assert _csv_results(tmp_path / str(spec.seed) / "runs.csv") == _csv_results(
            alone[spec.seed].out_dir / "runs.csv")


def test_killing_a_worker_mid_sweep_still_completes_the_sweep(cluster, alone, tmp_path):
    """A third worker joins, takes runs, and is killed (SIGKILL) while it holds one: Dask gives its runs to the
    others, and the sweep is identical to the undisturbed one."""
    processes, scheduler, observer = cluster
    victim = processes.worker(scheduler, "victim")
    address = wait_for(observer, ["victim"])["victim"]
    sweep = Background(run_sweep, SPEC, tmp_path / "sweep", scheduler=scheduler.address, progress=False,
                       figures=False)
    sweep.start()
    wait_until(lambda: observer.processing(workers=[address]).get(address), 60, "the victim to take a run")
    processes.kill(victim)
    result = sweep.result()
    assert result.complete, result.undone
    assert _results(result.rows) == _results(alone[5].rows)
    assert len(_row_files(tmp_path / "sweep")) == 6


def test_a_lost_scheduler_leaves_runs_undone_and_the_resume_does_them(dask_processes, alone, tmp_path, capsys):
    """Killing the scheduler mid-sweep saved the runs in flight as failed rows (``scheduler-connection-lost``) and
    exited 0; the resume said "resumed: 10" and never did them. Now they are left undone (exit 1), and after a
    restart the resume does exactly them: the rows are the undisturbed sweep's."""
    out = tmp_path / "sweep"
    first = dask_processes.scheduler()
    worker = dask_processes.worker(first, "only")
    sweep = Background(main, [*_cli_args(SPEC, out), "--scheduler", first.address, "--connect-timeout-s", "2"])
    sweep.start()
    wait_until(lambda: _row_files(out), 60, "the first row")
    dask_processes.kill(first)
    assert sweep.result() == 1
    err = capsys.readouterr().err
    kept = _row_files(out)
    assert 1 <= len(kept) < SPEC.runs, "the scheduler was killed after the sweep (make the runs longer)"
    assert f"{SPEC.runs - len(kept)} of {SPEC.runs} runs left undone" in err
    assert "scheduler-connection-lost" in err and "run the same command again" in err
    for path in kept:  # only real results were written, no failure of the infrastructure
        row = json.loads(path.read_text())
        assert row["status"] == "ok", row["reason"]
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["runs"], summary["undone"]) == (len(kept), SPEC.runs - len(kept))
    dask_processes.kill(worker)

    second = dask_processes.scheduler()  # restarted (on a new port)
    dask_processes.worker(second, "again")
    assert main([*_cli_args(SPEC, out), "--scheduler", second.address]) == 0
    captured = capsys.readouterr()
    assert f"resumed: {len(kept)} runs were already finished" in captured.out
    assert "undone" not in captured.err
    assert _csv_results(out / "runs.csv") == _csv_results(alone[5].out_dir / "runs.csv")
    assert len(_row_files(out)) == SPEC.runs


def test_when_every_worker_is_gone_the_wait_is_bounded_and_the_runs_left_are_undone(dask_processes, tmp_path):
    """The only worker is killed mid-sweep and none comes back: after --worker-timeout-s the sweep ends, with the
    rows it has and the other runs undone (not failed rows), instead of waiting forever."""
    scheduler = dask_processes.scheduler()
    worker = dask_processes.worker(scheduler, "only")
    out = tmp_path / "sweep"
    sweep = Background(run_sweep, SPEC, out, scheduler=scheduler.address, progress=False, figures=False,
                       worker_timeout_s=1.0)
    sweep.start()
    wait_until(lambda: _row_files(out), 60, "the first row")
    dask_processes.kill(worker)
    result = sweep.result()
    assert result.undone and len(result.rows) + len(result.undone) == SPEC.runs
    assert set(result.undone.values()) == {"no Dask worker for 1 s"}
    assert len(_row_files(out)) == len(result.rows) and all(r["status"] == "ok" for r in result.rows)


def test_a_scheduler_without_workers_times_out_with_one_line(dask_processes, tmp_path, capsys):
    """It waited forever, silently. Now: exit 1 after --worker-timeout-s, one line, and the folder unclaimed."""
    scheduler = dask_processes.scheduler()
    out = tmp_path / "sweep"
    start = time.monotonic()
    code = main([*_cli_args(SPEC, out), "--scheduler", scheduler.address, "--worker-timeout-s", "1"])
    assert code == 1 and time.monotonic() - start < 30
    err = capsys.readouterr().err
    assert err.startswith("uvms sweep: no Dask worker joined the scheduler at ") and "--worker-timeout-s" in err
    assert "Traceback" not in err and err.count("\n") == 1
    assert not (out / "sweep.json").exists() and not _row_files(out)
    with pytest.raises(ClusterError):  # the library says the same with an exception
        run_sweep(SPEC, out, scheduler=scheduler.address, progress=False, worker_timeout_s=0.5)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("address, words", [
    (None, "no Dask scheduler answered at tcp://127.0.0.1:"),
    ("not-an-address", "missing port number"),
    ("udp://127.0.0.1:8786", "unknown address scheme"),
], ids=["nobody-listens", "no-port", "bad-scheme"])
def test_a_wrong_scheduler_address_is_one_line_quickly_and_claims_nothing(address, words, tmp_path, capsys):
    """A traceback after 30 s, and a sweep.json that blocked a different sweep in that folder. Now one line
    (exit 2) after --connect-timeout-s, and nothing written."""
    address = address or f"tcp://127.0.0.1:{_free_port()}"
    out = tmp_path / "sweep"
    start = time.monotonic()
    assert main([*_cli_args(SPEC, out), "--scheduler", address, "--connect-timeout-s", "1"]) == 2
    assert time.monotonic() - start < 15
    err = capsys.readouterr().err
    assert err.startswith("uvms sweep: configuration error: --scheduler: ") and words in err, err
    assert "Traceback" not in err and err.count("\n") == 1
    assert not out.exists()  # so any sweep may use the folder


def test_ctrl_c_keeps_the_rows_says_how_to_resume_and_exits_130(tmp_path):
    """Ctrl-C printed a traceback (the rows were kept). Now one line: how many rows are kept, how to resume.

    The command runs in its own process group, and SIGINT goes to the whole group, as a terminal sends it (to the
    local cluster's workers as well)."""
    out = tmp_path / "sweep"
    # runs long enough (about 1 s each) that the interrupt, sent once the first row is there, finds some undone
    spec = SweepSpec(runs=SPEC.runs, variations=VARY, seed=SPEC.seed,
                     overrides=tuple(o for o in SHORT if not o.startswith("simulation.duration_s"))
                     + ("simulation.duration_s=120",))
    argv = [sys.executable, "-m", "uvms.cli", *_cli_args(spec, out), "--workers", "1"]
    env = DaskProcesses(tmp_path).env
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True, preexec_fn=interruptible_child())
    try:
        wait_until(lambda: _row_files(out) or proc.poll() is not None, 90, "the first row")
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
    kept = len(_row_files(out))
    assert proc.returncode == 130, err
    assert 1 <= kept < SPEC.runs, "interrupted after the sweep (make the runs longer)"
    assert f"uvms sweep: interrupted: {kept} of {SPEC.runs} rows are kept in {out}; run the same command again " \
           "to resume" in err
    assert "Traceback" not in err, err
