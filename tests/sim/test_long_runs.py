"""Long runs (issue #12, item 15): ``duration_s`` of any length needs bounded memory. The log spills to the run
folder beyond its in-memory bound; the summary, ``trajectory.csv`` and the figures read it block by block, and what
they give is exactly what a run held in memory gives.

The in-memory bound is lowered to 256 rows here so that a run of half a second spills 39 times.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from uvms.scenarios import load_scenario, packaged_path
from uvms.scenarios.run import TRAJECTORY_NAME, simulate, summarize, write_run_folder
from uvms.sim import trajectory
from uvms.sim.runfolder import prepare_run_folder
from uvms.viz import context, figure_files

TIMES = ("wall_time_s", "setup_time_s", "real_time_factor")


def test_a_long_run_logs_in_bounded_memory_and_reads_back_exactly(tmp_path, monkeypatch):
    """Station keeping for 100 s (10 000 control periods, 4.5 MB of log, 0.5 s compiled): simulated, summarized
    and written (trajectory.csv streamed) with a peak of traced allocations (numpy's included) far below the log,
    which the RAM-only version of the code kept twice (the rows, then stacked). The log, the summary and the CSV
    equal those of the same run held in memory."""
    config = load_scenario(packaged_path("station-keeping.toml"), ["simulation.duration_s=100"])
    in_memory = simulate(config)  # 10 000 rows < RAM_ROWS: never spilled (and every kernel is loaded now)
    assert in_memory.trajectory.rows_on_disk == 0
    monkeypatch.setattr(trajectory, "RAM_ROWS", 256)
    tracemalloc.start()
    try:
        run = simulate(config, log_dir=tmp_path)
        with prepare_run_folder(tmp_path / "run") as folder:
            summary = write_run_folder(run, folder, figures=False, replay=False)  # (the page is bounded by MAX_FRAMES)
        _, peak_bytes = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    traj = run.trajectory
    log_bytes = len(traj) * len(traj.columns) * 8
    assert len(traj) == 10_000 and traj.rows_on_disk >= 39 * 256
    assert peak_bytes < log_bytes / 4, f"peak {peak_bytes / 1e6:.1f} MB for a log of {log_bytes / 1e6:.1f} MB"
    np.testing.assert_array_equal(traj.array(), in_memory.trajectory.array())
    reference = summarize(in_memory)
    assert {k: v for k, v in summary.items() if k not in TIMES} == {k: v for k, v in reference.items()
                                                                     if k not in TIMES}
    assert (tmp_path / "run" / TRAJECTORY_NAME).read_bytes() == in_memory.trajectory.csv_text().encode()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"], "the spilled log leaves no file behind"


def test_the_figures_of_a_long_log_draw_evenly_spaced_rows(monkeypatch):
    """Beyond MAX_PLOT_ROWS a figure draws that many rows, evenly spaced, first and last included, read from the
    spilled log (not its whole array)."""
    config = load_scenario(packaged_path("station-keeping.toml"), ["simulation.duration_s=30"])
    monkeypatch.setattr(trajectory, "RAM_ROWS", 512)
    run = simulate(config)
    monkeypatch.setattr(context, "MAX_PLOT_ROWS", 700)
    log = context.Log(run.trajectory)
    assert (log.n_logged, len(log)) == (3000, 700)
    rows = context.evenly_spaced_rows(3000, 700)
    np.testing.assert_array_equal(log.data, run.trajectory.array()[rows])
    assert log.t[0] == 0.0 and log.t[-1] == pytest.approx(29.99)
    files = figure_files(run, animation=False, names=("fig6_actuators",), formats=("png",))["fig6_actuators"]()
    assert files["fig6_actuators.png"].startswith(b"\x89PNG")
