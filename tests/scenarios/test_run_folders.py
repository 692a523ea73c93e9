"""Run folders through the command (issue #12, "nothing lost, nothing mixed"), with real processes and signals
where it matters: two ``uvms dock`` into one folder, SIGTERM and Ctrl-C during the simulation (also with a tiny
``dt_s`` on the Python loop) and during the figures, an ``--out`` that cannot be used, a folder that holds something
else, a disk that refuses the run's files.

The runs are short (a few tenths of a simulated second up to a few seconds of wall time); the building blocks
are tested in ``tests/sim/test_runfolder.py``.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import interruptible_child

from uvms.cli import main
from uvms.scenarios import load_scenario, packaged_path
from uvms.scenarios.run import simulate
from uvms.sim.trajectory import Trajectory

RESULTS = ("config.resolved.toml", "summary.json", "trajectory.csv")
MARKER, LOCK = ".uvms-run", ".uvms-run.lock"


@pytest.fixture
def one_figure(monkeypatch):
    """Only fig3 in the figure phase (the in-process runs test the folder, not the figures)."""
    from uvms.scenarios import DockingScenario
    from uvms.viz import export

    monkeypatch.setattr(export, "FIGURES", {"fig3_feature_error": export.FIGURES["fig3_feature_error"]})
    monkeypatch.setattr(DockingScenario, "figures", ("fig3_feature_error",))


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if a run is simulated at all."""

    def simulate(*args, **kwargs):
        raise AssertionError("the run was simulated before its --out folder was checked")

    monkeypatch.setattr("uvms.scenarios.run.simulate", simulate)


def _dock(tmp_path: Path, out: Path, *args: str, duration_s: float = 1.0, quiet: bool = True) -> subprocess.Popen:
    """``uvms dock`` in a process of its own (the environment's PYTHONPATH and NUMBA_CACHE_DIR included); its
    stderr goes to a file beside ``out``, read by :func:`_stderr`."""
    return _uvms(tmp_path, out, ["-m", "uvms.cli", "dock", "--out", str(out), "--set",
                                 f"simulation.duration_s={duration_s}", *args] + (["--quiet"] if quiet else []))


def _uvms(tmp_path: Path, out: Path, python_args: list[str], *, preexec_fn=None, **popen) -> subprocess.Popen:
    """``python *python_args`` in a process of its own, as :func:`_dock` (``popen``: more Popen arguments), with
    Ctrl-C's default disposition whatever this process has (:func:`helpers.interruptible_child`)."""
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONIOENCODING="utf-8")
    err_path = tmp_path / f"{out.name}-{time.monotonic_ns()}.err"
    with open(err_path, "w") as err:
        proc = subprocess.Popen([sys.executable, *python_args], env=env, stdout=subprocess.DEVNULL, stderr=err,
                                preexec_fn=interruptible_child(preexec_fn), **popen)
    proc.err_path = err_path
    return proc


def _stderr(proc: subprocess.Popen) -> str:
    return proc.err_path.read_text(encoding="utf-8", errors="replace")


def _wait_until(condition, proc: subprocess.Popen, what: str, timeout_s: float = 180.0) -> None:
    """Poll ``condition()`` every 10 ms until it holds; fail if ``proc`` ends first or time runs out."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if proc.poll() is not None:
            pytest.fail(f"the run ended (exit {proc.returncode}) before {what}:\n{_stderr(proc)}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no {what} within {timeout_s} s")
        time.sleep(0.01)


def _check_marker_and_lock(out: Path, others: tuple[str, ...] = ()) -> None:
    """The marker lists every file of the run (all but ``others``), the lock is released, no temporary file is
    left."""
    names = {p.name for p in out.iterdir()} - set(others)
    assert LOCK not in names
    assert not [n for n in names if n.endswith(".tmp")], names
    assert set(json.loads((out / MARKER).read_text())["files"]) == names - {MARKER}


# --- item 6: two runs, one folder -------------------------------------------------------------------------------
def test_a_second_dock_into_a_folder_in_use_is_refused_at_once(tmp_path):
    out = tmp_path / "run"
    first = _dock(tmp_path, out, "--no-animation")
    try:
        _wait_until(lambda: (out / LOCK).is_file() and (out / LOCK).stat().st_size > 0, first, "the lock")
        first.send_signal(signal.SIGSTOP)  # the first run holds the folder for as long as the second one needs
        start = time.monotonic()
        second = _dock(tmp_path, out, "--no-animation")
        assert second.wait(timeout=120) == 2, _stderr(second)
        err = _stderr(second)
        assert len(err.strip().splitlines()) == 1, err
        assert f"configuration error: --out: {out} is in use by another uvms run (pid {first.pid} on host " in err
        assert not (out / "summary.json").exists(), "the refused run wrote nothing"
        refused_s = time.monotonic() - start
    finally:
        first.send_signal(signal.SIGCONT)
    assert first.wait(timeout=180) == 0, _stderr(first)
    assert refused_s < 60  # the start-up of a process, not a simulation
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["sim_time_s"] == pytest.approx(1.0)
    traj = Trajectory.from_csv(out / "trajectory.csv")
    assert len(traj) == 100 and len({len(r) for r in traj.array()}) == 1
    _check_marker_and_lock(out)


# --- item 7: interrupts -----------------------------------------------------------------------------------------
def test_sigterm_during_the_simulation_leaves_a_complete_failed_folder(tmp_path):
    out = tmp_path / "run"
    proc = _dock(tmp_path, out, "--no-animation", duration_s=3600.0, quiet=False)  # about 30 s: stopped long before
    _wait_until(lambda: "docking" in _stderr(proc), proc, "the progress bar (the simulation loop)")
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=180) == 130, _stderr(proc)
    assert "uvms dock: interrupted (SIGTERM)" in _stderr(proc)
    for name in RESULTS:
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "interrupted" in summary["reason"]
    n_rows = len(Trajectory.from_csv(out / "trajectory.csv"))
    assert 0 < n_rows < 360_000
    assert summary["sim_time_s"] == pytest.approx(n_rows * 0.01)
    assert summary["figures_interrupted"] is False and summary["figures_missing"] == []
    for paths in summary["figures"].values():
        assert all(Path(p).is_file() for p in paths)
    _check_marker_and_lock(out)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupt_during_the_figures_leaves_a_complete_folder_naming_the_missing_ones(signum, tmp_path):
    out = tmp_path / "run"
    proc = _dock(tmp_path, out, "--video", duration_s=1.0)  # with the animation, the slowest figure, last
    _wait_until(lambda: (out / "fig3_feature_error.png").exists(), proc, "the first figure")
    proc.send_signal(signum)
    assert proc.wait(timeout=180) == 130, _stderr(proc)
    assert f"uvms dock: interrupted ({signum.name})" in _stderr(proc)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok", "the simulation was complete"
    assert len(Trajectory.from_csv(out / "trajectory.csv")) == 100
    assert summary["figures_interrupted"] is True
    assert "animation" in summary["figures_missing"]
    assert "fig3_feature_error" not in summary["figures_missing"]
    assert not set(summary["figures"]) & set(summary["figures_missing"])
    for paths in summary["figures"].values():
        assert all(Path(p).is_file() for p in paths)
    assert not (out / "animation.gif").exists()
    _check_marker_and_lock(out)


def test_ctrl_c_during_the_setup_leaves_the_config_and_a_failed_summary(tmp_path, monkeypatch, capsys):
    def interrupted_build(config):
        raise KeyboardInterrupt

    monkeypatch.setattr("uvms.scenarios.run.build", interrupted_build)
    out = tmp_path / "run"
    try:
        code = main(["dock", "--out", str(out), "--quiet", "--no-animation"])
    except KeyboardInterrupt:
        pytest.fail("the interrupt escaped uvms dock, leaving no summary")
    assert code == 130
    assert "interrupted during the setup" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "during the setup" in summary["reason"]
    assert (out / "config.resolved.toml").is_file()
    _check_marker_and_lock(out)


# --- item 8: --out is checked before the run --------------------------------------------------------------------
@pytest.mark.parametrize("case", ["existing_file", "below_a_file", "proc"])
def test_an_unusable_out_is_one_line_and_exit_2_before_the_run(case, tmp_path, capsys, no_simulation):
    (tmp_path / "a_file").write_text("x")
    out = {"existing_file": tmp_path / "a_file", "below_a_file": tmp_path / "a_file" / "run",
           "proc": Path("/proc/uvms-x")}[case]
    if case == "proc" and not os.path.isdir("/proc/self"):
        pytest.skip("no /proc here")
    assert main(["dock", "--out", str(out), "--quiet", "--no-animation"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("uvms dock: configuration error: --out: ") and str(out) in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert (tmp_path / "a_file").read_text() == "x"


# --- item 9: what is in the folder already ----------------------------------------------------------------------
@pytest.mark.parametrize("content", [
    {".bashrc": "export A=1\n", "notes.txt": "mine"},  # a home folder
    {"sweep.json": "{}", "summary.json": '{"n_runs": 8}', "runs.csv": "index\n"},  # a sweep folder
    {"summary.json": "{}", "trajectory.csv": "t_s\n"},  # a run folder of uvms before the marker
], ids=["home", "sweep", "unmarked_run"])
def test_a_folder_with_other_files_is_refused_unless_forced(content, tmp_path, capsys, one_figure, monkeypatch):
    out = tmp_path / "folder"
    out.mkdir()
    for name, text in content.items():
        (out / name).write_text(text)
    with monkeypatch.context() as m:
        m.setattr("uvms.scenarios.run.simulate", lambda *a, **k: pytest.fail("simulated a refused run"))
        assert main(["dock", "--out", str(out), "--quiet", "--no-animation"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert f"--out: {out} is neither empty nor a run folder of uvms: it holds " in err
    assert "--force" in err
    assert {p.name: p.read_text() for p in out.iterdir()} == content, "nothing is touched"

    assert main(["dock", "--out", str(out), "--quiet", "--no-animation", "--force",
                 "--set", "simulation.duration_s=0.2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["sim_time_s"] == pytest.approx(0.2)
    for name, text in content.items():
        if name not in RESULTS:
            assert (out / name).read_text() == text, f"--force replaced {name}, which the run does not write"
    _check_marker_and_lock(out, others=tuple(set(content) - set(RESULTS)))


def test_dock_into_an_earlier_run_folder_replaces_that_run_and_nothing_else(tmp_path, one_figure):
    out = tmp_path / "run"
    assert main(["dock", "--out", str(out), "--quiet", "--video", "--set", "simulation.duration_s=0.1"]) == 0
    assert (out / "animation.gif").is_file()
    (out / "notes.txt").write_text("the user's notes")
    assert main(["dock", "--out", str(out), "--quiet", "--no-animation", "--set", "simulation.duration_s=0.2"]) == 0
    assert not (out / "animation.gif").exists(), "a stale animation of the earlier run stayed beside the new files"
    assert (out / "notes.txt").read_text() == "the user's notes"
    assert json.loads((out / "summary.json").read_text())["sim_time_s"] == pytest.approx(0.2)
    assert len(Trajectory.from_csv(out / "trajectory.csv")) == 20
    _check_marker_and_lock(out, others=("notes.txt",))


# --- item 15: interrupts with a tiny dt_s, a full disk ----------------------------------------------------------
OBSTACLE_AHEAD = ("--set", "obstacle.center_m=[-0.3,-0.3,0.4]", "--set", "obstacle.d_min_m=0.8",
                  "--set", "initial.velocity=[-0.2,0,0,0,0,0,0,0,0,0,0,0,0,0]")
"""Docking with the obstacle just ahead of a vehicle that already moves towards it: the obstacle task is active
from the first period on, so the periods run on the Python loop (the set-based layer decides each one)."""


def _periods_done(proc: subprocess.Popen) -> int:
    """The control periods the progress bar of ``proc`` shows last (0 before it shows)."""
    counts = re.findall(r"\| *(\d+)/\d+ \[", _stderr(proc))
    return int(counts[-1]) if counts else 0


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupt_with_a_tiny_dt_acts_at_once_and_leaves_a_complete_failed_folder(signum, tmp_path):
    """dt_s = 10 µs: 1000 RK4 substeps a period, so the Python loop spends its time inside the RK4 kernel of the
    plant step, where an interrupt used to come out as a SystemError traceback (exit 1, no folder). Now it is
    held there and delivered at the end of the slice: the results are written within a few seconds of the
    signal, the command exits 130, and the log has a row for every period the summary counts."""
    out = tmp_path / "run"
    proc = _dock(tmp_path, out, "--no-animation", "--set", "simulation.dt_s=1e-5", *OBSTACLE_AHEAD,
                 duration_s=1000.0, quiet=False)
    _wait_until(lambda: _periods_done(proc) >= 20, proc, "20 periods of the loop")
    sent = time.monotonic()
    proc.send_signal(signum)
    _wait_until(lambda: (out / "summary.json").exists(), proc, "the summary")
    assert time.monotonic() - sent < 5.0
    assert proc.wait(timeout=120) == 130, _stderr(proc)
    err = _stderr(proc)
    assert f"uvms dock: interrupted ({signum.name})" in err and "Traceback" not in err, err
    for name in RESULTS:
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed", summary
    assert summary["reason"].startswith(f"interrupted by {signum.name} at t = "), summary["reason"]
    n_rows = len(Trajectory.from_csv(out / "trajectory.csv"))
    assert n_rows >= 20 and summary["sim_time_s"] == pytest.approx(n_rows * 0.01)
    _check_marker_and_lock(out)


_SMALL_LOG_MEMORY = ("import sys; from uvms.sim import trajectory; trajectory.RAM_ROWS = 512; "
                     "from uvms.cli import main; sys.exit(main(sys.argv[1:]))")


def _files_up_to(limit_bytes: int):
    """A ``preexec_fn`` that lets the child write no file past ``limit_bytes`` (the kernel refuses: EFBIG)."""
    import resource  # (POSIX only, as preexec_fn)

    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))


def test_a_full_disk_ends_the_run_as_failed_with_its_reason(tmp_path):
    """No file may grow past 1 MB (RLIMIT_FSIZE: the kernel refuses the write with "File too large", as a full disk
    does with "No space left on device"). The log, spilling every 512 rows, is refused at its fifth block: the run
    ends failed, with that reason; trajectory.csv (3 MB) cannot be written either, and the summary says so. The
    command exits 1 with one line, not a traceback."""
    simulate(load_scenario(packaged_path("station-keeping.toml"), ["simulation.duration_s=0.1"]))  # the kernels
    out = tmp_path / "run"  # cached before the child runs (it could not write them)
    proc = _uvms(tmp_path, out, ["-c", _SMALL_LOG_MEMORY, "run", "station-keeping", "--out", str(out), "--quiet",
                                 "--no-animation", "--set", "simulation.duration_s=60"],
                 preexec_fn=_files_up_to(2**20))
    assert proc.wait(timeout=180) == 1, _stderr(proc)
    err = _stderr(proc)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["files_missing"] == ["trajectory.csv"]
    reason = summary["reason"]
    assert reason.startswith("trajectory.csv could not be written: File too large (the run: LogStorageError: "
                             "cannot store the log beyond "), reason
    assert f"writing its file in {out} failed: File too large" in reason
    assert err.startswith(f"uvms run: run failed: {reason}"), err
    assert 0.0 < summary["sim_time_s"] < 60.0
    assert not (out / "trajectory.csv").exists()
    _check_marker_and_lock(out)
