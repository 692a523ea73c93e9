"""Run folders (issue #12, "nothing lost, nothing mixed"): files written whole, a folder checked and locked before
the run, an earlier run's files cleared, anything else refused, and interrupts that cost no results.

These tests drive :mod:`uvms.sim.runfolder` and :mod:`uvms.atomic` directly, without simulating; the command
(``uvms dock``, with real processes and signals) is tested in ``tests/scenarios/test_run_folders.py``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import file_size_limit

from uvms.atomic import write_bytes_atomic, write_text_atomic
from uvms.errors import ConfigError, RunFolderError
from uvms.sim.runfolder import (
    LOCK_NAME,
    MARKER_NAME,
    TextStream,
    hold_interrupts,
    prepare_run_folder,
    terminate_as_interrupt,
    write_run,
)
from uvms.sim.trajectory import Trajectory


def _names(folder) -> set[str]:
    return {p.name for p in folder.iterdir()}


def _marker(folder) -> dict:
    return json.loads((folder / MARKER_NAME).read_text())


def _wait_for_signal(timeout_s: float = 5.0) -> None:
    """Sleep until a signal handler raises (a signal sent to this process is handled between bytecodes)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        time.sleep(0.01)
    pytest.fail("the signal was not delivered")


# --- writing whole files ----------------------------------------------------------------------------------------
def test_atomic_writes_replace_the_file_and_leave_no_temporary_file(tmp_path):
    path = tmp_path / "summary.json"
    write_text_atomic(path, "first θ\n")
    write_text_atomic(path, "second\n")
    write_bytes_atomic(tmp_path / "fig.png", b"\x89PNG")
    assert path.read_text(encoding="utf-8") == "second\n"
    assert (tmp_path / "fig.png").read_bytes() == b"\x89PNG"
    assert _names(tmp_path) == {"summary.json", "fig.png"}
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask, "the file gets the usual mode, not mkstemp's 0600"


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt, OSError])
def test_an_interrupted_atomic_write_keeps_the_old_file(interrupt, tmp_path, monkeypatch):
    path = tmp_path / "trajectory.csv"
    path.write_text("old\n")

    def cut(*args):
        raise interrupt("cut short before the rename")

    monkeypatch.setattr("uvms.atomic.os.replace", cut)
    with pytest.raises(interrupt):
        write_text_atomic(path, "new\n")
    assert path.read_text() == "old\n"
    assert _names(tmp_path) == {"trajectory.csv"}, "the temporary file is removed"


def test_trajectory_csv_is_written_whole(tmp_path, monkeypatch):
    traj = Trajectory(["t_s", "base_x_m"])
    traj.extend(np.array([[0.0, 0.1], [0.01, 1.0 / 3.0]]))
    path = tmp_path / "trajectory.csv"
    traj.to_csv(path)
    assert path.read_bytes() == traj.csv_text().encode()
    assert path.read_bytes().splitlines()[0] == b"t_s,base_x_m"
    back = Trajectory.from_csv(path)
    np.testing.assert_array_equal(back.array(), traj.array())
    monkeypatch.setattr("uvms.atomic.os.replace", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt))
    longer = Trajectory(traj.columns)
    longer.extend(np.zeros((5, 2)))
    with pytest.raises(KeyboardInterrupt):
        longer.to_csv(path)
    assert len(Trajectory.from_csv(path)) == 2, "an interrupted write leaves the old file, not a mix"
    assert _names(tmp_path) == {"trajectory.csv"}


# --- checks before the run --------------------------------------------------------------------------------------
def test_a_new_folder_is_created_marked_and_locked(tmp_path):
    root = tmp_path / "runs" / "dock-1"
    with prepare_run_folder(root) as folder:
        assert folder.root == root and folder.notices == ()
        assert _names(root) == {MARKER_NAME, LOCK_NAME}
        lock = json.loads((root / LOCK_NAME).read_text())
        assert lock["pid"] == os.getpid() and lock["host"] == socket.gethostname()
        assert _marker(root) == {"format": 1, "files": []}
        folder.write_text("config.resolved.toml", "name = 'x'\n")
        assert _marker(root)["files"] == ["config.resolved.toml"], "listed in the marker as it is written"
    assert _names(root) == {MARKER_NAME, "config.resolved.toml"}, "closing releases (and removes) the lock"
    assert folder.files == ("config.resolved.toml",)


def test_a_run_that_writes_nothing_leaves_no_folder_behind(tmp_path):
    prepare_run_folder(tmp_path / "a" / "b").close()
    assert _names(tmp_path) == set()
    with prepare_run_folder(tmp_path):  # an existing empty folder stays, without a marker
        pass
    assert tmp_path.is_dir() and _names(tmp_path) == set()


@pytest.mark.parametrize("case", ["file", "below_a_file", "proc"])
def test_an_unusable_folder_is_a_config_error_naming_the_option(case, tmp_path):
    (tmp_path / "a_file").write_text("x")
    path = {"file": tmp_path / "a_file", "below_a_file": tmp_path / "a_file" / "run",
            "proc": "/proc/uvms-run-folder"}[case]
    if case == "proc" and not os.path.isdir("/proc/self"):
        pytest.skip("no /proc here")
    with pytest.raises(ConfigError) as info:
        prepare_run_folder(path)
    assert info.value.field == "--out"
    assert str(path) in str(info.value) and "a new or empty folder" in str(info.value)
    assert _names(tmp_path) == {"a_file"}


def test_a_folder_with_other_files_is_refused_naming_them_and_force(tmp_path):
    for name in ("sweep.json", "summary.json", "runs.csv", "notes.txt"):
        (tmp_path / name).write_text(name)
    with pytest.raises(ConfigError) as info:
        prepare_run_folder(tmp_path)
    message = str(info.value)
    assert info.value.field == "--out"
    assert "neither empty nor a run folder of uvms" in message
    assert "it holds notes.txt, runs.csv, summary.json and 1 more" in message
    assert "--force" in message and MARKER_NAME in message
    assert _names(tmp_path) == {"sweep.json", "summary.json", "runs.csv", "notes.txt"}, "nothing is touched"
    with pytest.raises(ConfigError, match="force=True"):  # the library's own name for the option
        prepare_run_folder(tmp_path, field="out_dir")


def test_force_writes_into_a_foreign_folder_and_replaces_only_its_own_files(tmp_path):
    (tmp_path / "summary.json").write_text("a sweep's summary")
    (tmp_path / "notes.txt").write_text("mine")
    with prepare_run_folder(tmp_path, force=True) as folder:
        folder.write_json("summary.json", {"status": "ok"})
    assert json.loads((tmp_path / "summary.json").read_text()) == {"status": "ok"}
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert _marker(tmp_path)["files"] == ["summary.json"]


def test_an_earlier_run_folder_is_cleared_of_its_own_files_only(tmp_path):
    with prepare_run_folder(tmp_path) as folder:
        for name in ("summary.json", "trajectory.csv", "animation.gif"):
            folder.write_text(name, "old run")
    (tmp_path / "notes.txt").write_text("the user's")
    with prepare_run_folder(tmp_path) as folder:
        assert _names(tmp_path) == {MARKER_NAME, LOCK_NAME, "notes.txt"}, "the earlier run's files are gone"
        folder.write_text("summary.json", "new run")
    assert _names(tmp_path) == {MARKER_NAME, "notes.txt", "summary.json"}
    assert _marker(tmp_path)["files"] == ["summary.json"]


def test_a_marker_never_removes_anything_outside_its_folder_or_a_folder(tmp_path):
    run = tmp_path / "run"
    (run / "figures").mkdir(parents=True)
    (tmp_path / "outside.txt").write_text("keep")
    (run / "figures" / "x.png").write_text("keep")
    (run / MARKER_NAME).write_text(json.dumps({"format": 1, "files": ["../outside.txt", "figures", "figures/x.png",
                                                                      str(tmp_path / "outside.txt"), "gone.csv"]}))
    prepare_run_folder(run).close()
    assert (tmp_path / "outside.txt").read_text() == "keep"
    assert (run / "figures" / "x.png").read_text() == "keep"


@pytest.mark.parametrize("marker", ['{"format": 99, "files": []}', "not json", '["a list"]'])
def test_a_folder_with_an_unknown_marker_is_refused(marker, tmp_path):
    (tmp_path / MARKER_NAME).write_text(marker)
    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(ConfigError, match="neither empty nor a run folder"):
        prepare_run_folder(tmp_path)
    assert (tmp_path / "summary.json").exists()


def test_the_camera_subfolder_is_the_runs_own(tmp_path):
    """A run may write into ``camera/``; the next run into the folder removes those files and the folder, but
    never a file of the user's there, nor anything behind a linked ``camera``."""
    with prepare_run_folder(tmp_path) as folder:
        folder.write_bytes("camera/frame_00000.png", b"png")
        folder.write_text("camera/frames.csv", "t_s,file\n")
    assert (tmp_path / "camera" / "frame_00000.png").read_bytes() == b"png"
    prepare_run_folder(tmp_path).close()
    assert not (tmp_path / "camera").exists()
    with prepare_run_folder(tmp_path) as folder:
        folder.write_text("camera/frames.csv", "t_s,file\n")
    (tmp_path / "camera" / "mine.txt").write_text("keep")
    prepare_run_folder(tmp_path).close()
    assert (tmp_path / "camera" / "mine.txt").read_text() == "keep"
    elsewhere = tmp_path.parent / f"{tmp_path.name}-elsewhere"
    elsewhere.mkdir()
    (elsewhere / "frames.csv").write_text("keep")
    (tmp_path / "camera" / "mine.txt").unlink()
    (tmp_path / "camera").rmdir()
    (tmp_path / "camera").symlink_to(elsewhere)
    (tmp_path / MARKER_NAME).write_text(json.dumps({"format": 1, "files": ["camera/frames.csv"]}))
    prepare_run_folder(tmp_path, force=True).close()
    assert (elsewhere / "frames.csv").read_text() == "keep"


def test_a_file_name_with_a_folder_part_is_rejected(tmp_path):
    with prepare_run_folder(tmp_path) as folder:
        for name in ("../x", "a/b", "camera/../x", "camera/", "", MARKER_NAME, LOCK_NAME):
            with pytest.raises(ValueError, match="plain file name"):
                folder.path(name)
    with pytest.raises(ValueError, match="closed"):
        folder.write_text("late.txt", "")


# --- the lock ---------------------------------------------------------------------------------------------------
def test_a_folder_another_run_holds_is_refused_naming_it(tmp_path):
    with prepare_run_folder(tmp_path) as first:
        first.write_text("trajectory.csv", "first run")
        with pytest.raises(ConfigError) as info:
            prepare_run_folder(tmp_path)
        assert info.value.field == "--out"
        assert f"in use by another uvms run (pid {os.getpid()} on host {socket.gethostname()}, since " in str(info.value)
        assert "wait for that run to end, or choose another folder" in str(info.value)
        assert (tmp_path / "trajectory.csv").read_text() == "first run", "the refused run touched nothing"
        assert (tmp_path / LOCK_NAME).exists(), "and left the holder's lock alone"
    with prepare_run_folder(tmp_path) as second:  # free again once the first run is done
        assert second.notices == ()


def test_the_lock_of_a_dead_process_is_taken_over_with_a_notice(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": dead.pid, "host": "elsewhere", "since": "2025-01-01T12:00:00"}))
    with prepare_run_folder(tmp_path) as folder:
        assert len(folder.notices) == 1
        assert f"took over the stale lock {tmp_path / LOCK_NAME} of pid {dead.pid} on host elsewhere" in folder.notices[0]
        assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
    assert not (tmp_path / LOCK_NAME).exists()


# --- writing a run: results first, then figures -----------------------------------------------------------------
def _figures(calls: list[str], fail: dict[str, BaseException] | None = None):
    """A plan of three figures, a PNG and a PDF each; ``fail`` makes a figure raise instead."""
    fail = fail or {}

    def render(name):
        def draw():
            calls.append(name)
            if name in fail:
                raise fail[name]
            return {f"{name}.png": b"png " + name.encode(), f"{name}.pdf": b"pdf " + name.encode()}
        return draw

    return lambda: {name: render(name) for name in ("fig_a", "fig_b", "fig_c")}


def test_write_run_writes_the_results_then_every_figure(tmp_path):
    calls = []
    with prepare_run_folder(tmp_path) as folder:
        summary = write_run(folder, files={"config.resolved.toml": lambda: "x = 1\n", "trajectory.csv": lambda: "t_s\n"},
                            summary={"status": "ok", "docking_time_s": math.nan, "n": np.int64(3)},
                            figures=_figures(calls))
    assert calls == ["fig_a", "fig_b", "fig_c"]
    assert summary["figures"] == {n: [str(tmp_path / f"{n}.png"), str(tmp_path / f"{n}.pdf")]
                                  for n in ("fig_a", "fig_b", "fig_c")}
    assert summary["figures_missing"] == [] and summary["figures_interrupted"] is False
    assert "figures_error" not in summary
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["docking_time_s"] is None and on_disk["n"] == 3, "NaN as null, numpy scalars as numbers"
    assert on_disk["figures"] == summary["figures"]
    assert _marker(tmp_path)["files"][:3] == ["config.resolved.toml", "trajectory.csv", "summary.json"]
    assert set(_marker(tmp_path)["files"]) == _names(tmp_path) - {MARKER_NAME}


def test_an_interrupt_in_the_figures_leaves_a_complete_folder_that_says_what_is_missing(tmp_path):
    calls = []
    with prepare_run_folder(tmp_path) as folder:
        summary = write_run(folder, files={"trajectory.csv": lambda: "t_s\n"}, summary={"status": "ok"},
                            figures=_figures(calls, fail={"fig_b": KeyboardInterrupt()}))
    assert calls == ["fig_a", "fig_b"], "the interrupt stops the figures"
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk == summary
    assert on_disk["status"] == "ok"
    assert list(on_disk["figures"]) == ["fig_a"]
    assert on_disk["figures_missing"] == ["fig_b", "fig_c"]
    assert on_disk["figures_interrupted"] is True
    assert _names(tmp_path) == {MARKER_NAME, "trajectory.csv", "summary.json", "fig_a.png", "fig_a.pdf"}


def test_a_failing_figure_is_named_and_the_others_are_still_drawn(tmp_path):
    calls = []
    with prepare_run_folder(tmp_path) as folder:
        summary = write_run(folder, files={}, summary={"status": "failed"},
                            figures=_figures(calls, fail={"fig_a": ValueError("empty log")}))
    assert calls == ["fig_a", "fig_b", "fig_c"]
    assert list(summary["figures"]) == ["fig_b", "fig_c"] and summary["figures_missing"] == ["fig_a"]
    assert summary["figures_error"] == "fig_a: ValueError: empty log"
    assert summary["figures_interrupted"] is False


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_results_are_written_waits_until_they_are_complete(signum, tmp_path):
    calls = []

    def trajectory_text():
        os.kill(os.getpid(), signum)  # Ctrl-C or kill while the (large) trajectory is being written
        time.sleep(0.05)
        return "t_s\n0.0\n"

    with terminate_as_interrupt() as signals, prepare_run_folder(tmp_path) as folder:
        summary = write_run(folder, files={"config.resolved.toml": lambda: "x = 1\n", "trajectory.csv": trajectory_text},
                            summary={"status": "ok"}, figures=_figures(calls))
    assert signals.received == [signum.name]
    assert (tmp_path / "trajectory.csv").read_text() == "t_s\n0.0\n"
    assert calls == [], "the interrupt, held until the results were written, stopped the figures before the first"
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["figures_interrupted"] is True and on_disk["figures_missing"] == ["fig_a", "fig_b", "fig_c"]
    assert summary == on_disk


def test_an_interrupt_raised_by_code_while_the_results_are_written_is_not_swallowed(tmp_path):
    def trajectory_text():
        raise KeyboardInterrupt  # not a signal: nothing holds it, and the results are incomplete

    calls = []
    with prepare_run_folder(tmp_path) as folder, pytest.raises(KeyboardInterrupt):
        write_run(folder, files={"trajectory.csv": trajectory_text}, summary={"status": "ok"}, figures=_figures(calls))
    assert calls == [] and not (tmp_path / "summary.json").exists()


def test_a_large_file_is_streamed_and_a_disk_that_refuses_files_fails_the_run_without_a_traceback(tmp_path):
    """No file may grow past 64 kB (a full disk, as far as the writer can tell): the streamed CSV of 100 kB and the
    figure whose PDF is 100 kB are left out, whole (no part, no temporary file), the summary says so; a summary
    that cannot be written either is a RunFolderError naming the folder."""
    def csv_of_100_kb(f):
        for _ in range(1000):
            f.write("0.1," * 25 + "\r\n")

    with file_size_limit(64 * 1024), prepare_run_folder(tmp_path / "run") as folder:
        summary = write_run(
            folder, files={"config.resolved.toml": lambda: "x = 1\n", "trajectory.csv": TextStream(csv_of_100_kb)},
            summary={"status": "ok", "reason": "completed the configured duration"},
            figures=lambda: {"fig_a": lambda: {"fig_a.png": b"png", "fig_a.pdf": bytes(100_000)},
                             "fig_b": lambda: {"fig_b.png": b"png"}})
    on_disk = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert on_disk == summary and summary["status"] == "failed" and summary["files_missing"] == ["trajectory.csv"]
    assert summary["reason"] == ("trajectory.csv could not be written: File too large "
                                 "(the run: completed the configured duration)")
    assert list(summary["figures"]) == ["fig_b"] and summary["figures_missing"] == ["fig_a"]
    assert summary["figures_error"] == "fig_a: OSError: [Errno 27] File too large"
    assert _names(tmp_path / "run") == {MARKER_NAME, "config.resolved.toml", "summary.json", "fig_b.png"}
    with file_size_limit(64), prepare_run_folder(tmp_path / "full") as folder, pytest.raises(RunFolderError) as info:
        write_run(folder, files={"trajectory.csv": TextStream(csv_of_100_kb)}, summary={"status": "ok"})
    assert str(info.value) == (f"cannot write summary.json into {tmp_path / 'full'}: File too large (nor "
                               "trajectory.csv); free space there or choose another folder")


def test_closing_a_run_folder_on_a_full_disk_still_releases_it(tmp_path):
    """The final marker cannot be written (the disk is full): the lock is released all the same, and the marker
    written before the last file stands."""
    long_name = "f" * 60 + ".png"
    with prepare_run_folder(tmp_path) as folder:
        folder.write_text("a.txt", "")
        with file_size_limit(80):
            with pytest.raises(OSError):
                folder.path(long_name)  # listed, but the marker that lists it is refused
            (tmp_path / long_name).touch()  # (an empty file fits)
            folder.close()
    assert not (tmp_path / LOCK_NAME).exists()
    assert _marker(tmp_path)["files"] == ["a.txt"]


def test_without_figures_write_run_writes_the_results_only(tmp_path):
    with prepare_run_folder(tmp_path) as folder:
        summary = write_run(folder, files={"trajectory.csv": lambda: "t_s\n"}, summary={"status": "ok"})
    assert summary == {"status": "ok"} == json.loads((tmp_path / "summary.json").read_text())


# --- signals ----------------------------------------------------------------------------------------------------
def test_terminate_as_interrupt_turns_sigterm_into_keyboardinterrupt_and_restores_the_handler():
    before = signal.getsignal(signal.SIGTERM)
    assert before is signal.SIG_DFL
    with terminate_as_interrupt() as signals, pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGTERM)
        _wait_for_signal()
    assert signals.received == ["SIGTERM"]
    assert signal.getsignal(signal.SIGTERM) is before
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_terminate_as_interrupt_leaves_an_ignored_sigterm_ignored():
    previous = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        with terminate_as_interrupt() as signals:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
        assert signals.received == []
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_hold_interrupts_delivers_a_held_ctrl_c_when_the_block_ends():
    done = []
    with pytest.raises(KeyboardInterrupt), hold_interrupts():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        done.append("the block ran to its end")
    assert done == ["the block ran to its end"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
