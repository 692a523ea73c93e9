"""The run log (issue #12, item 15, "nothing lost"): rows beyond the in-memory bound spill to a file and read back
exactly, by every reader; a long log costs bounded memory; a disk that refuses the log loses no row.

The disk limits are real (:func:`helpers.file_size_limit`: the kernel refuses writes past a file size).
"""

from __future__ import annotations

import errno
import tracemalloc

import numpy as np
import pytest
from helpers import file_size_limit

from uvms.errors import LogStorageError
from uvms.sim.trajectory import Trajectory

COLUMNS = ["t_s", "thrust_1_N", "thrust_2_N", "base_x_m", "saturated"]


def _rows(n: int, seed: int = 0) -> np.ndarray:
    rows = np.random.default_rng(seed).standard_normal((n, len(COLUMNS)))
    rows[:, 0] = 0.01 * np.arange(n)
    return rows


def _logged(rows: np.ndarray, **options) -> Trajectory:
    """A log of ``rows``, appended as a loop does: single rows and blocks of varying length."""
    traj = Trajectory(COLUMNS, **options)
    rng = np.random.default_rng(1)
    i = 0
    while i < len(rows):
        n = int(rng.integers(1, 130))
        if n == 1:
            traj.append_array(rows[i])
        else:
            traj.extend(rows[i:i + n])
        i += n
    return traj


def test_a_log_that_spills_reads_back_exactly_by_every_reader(tmp_path):
    rows = _rows(5003)
    traj = _logged(rows, ram_rows=1000, spill_dir=tmp_path)
    assert len(traj) == 5003 and traj.rows_on_disk == 5000
    assert list(tmp_path.iterdir()) == [], "the spill file has no name: nothing to clean up, even after a kill"
    for block_rows in (1, 999, 1000, 4096):
        np.testing.assert_array_equal(np.vstack(list(traj.chunks(rows=block_rows))), rows)
    np.testing.assert_array_equal(np.vstack(list(traj.chunks(["base_x_m", "t_s"]))), rows[:, [3, 0]])
    np.testing.assert_array_equal(traj["base_x_m"], rows[:, 3])
    np.testing.assert_array_equal(traj.group("thrust"), rows[:, 1:3])
    np.testing.assert_array_equal(traj.last(), rows[-1])
    picks = np.array([0, 999, 1000, 2500, 5002])
    np.testing.assert_array_equal(traj.take(picks), rows[picks])
    np.testing.assert_array_equal(traj.maxima(["thrust_1_N", "base_x_m"], absolute=True),
                                  np.abs(rows[:, [1, 3]]).max(axis=0))
    np.testing.assert_array_equal(traj.maxima(["thrust_2_N"], since_t_s=30.0), [rows[3000:, 2].max()])
    assert np.isnan(traj.maxima(["thrust_2_N"], since_t_s=1e9)).all()
    in_memory = Trajectory(COLUMNS)
    in_memory.extend(rows)
    assert in_memory.rows_on_disk == 0 and traj.csv_text() == in_memory.csv_text()
    whole = traj.array()
    assert isinstance(whole, np.memmap) and not whole.flags.writeable
    np.testing.assert_array_equal(whole, rows)
    traj.append_array(rows[0])  # appending goes on; what array() handed out stays as it was
    np.testing.assert_array_equal(whole, rows)
    np.testing.assert_array_equal(traj.last(), rows[0])
    traj.to_csv(tmp_path / "trajectory.csv")
    np.testing.assert_array_equal(Trajectory.from_csv(tmp_path / "trajectory.csv").array(), traj.array())


def test_a_long_log_costs_memory_for_its_in_memory_bound_only(tmp_path):
    """100 000 rows (4 MB) through a 1024-row log: appended, reduced, sampled and written as CSV with a peak of
    traced allocations (numpy's included) a small part of the log."""
    block = _rows(1000)
    tracemalloc.start()
    try:
        traj = Trajectory(COLUMNS, ram_rows=1024, spill_dir=tmp_path)
        for _ in range(100):
            traj.extend(block)
        traj.maxima(["thrust_1_N", "thrust_2_N"], absolute=True, since_t_s=1.0)
        traj.take(np.arange(0, 100_000, 997))
        traj.to_csv(tmp_path / "trajectory.csv")
        _, peak_bytes = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    log_bytes = 100_000 * len(COLUMNS) * 8
    assert traj.rows_on_disk >= 99_000
    assert peak_bytes < log_bytes / 8, f"peak {peak_bytes / 1e6:.2f} MB for a log of {log_bytes / 1e6:.1f} MB"


def test_a_disk_that_refuses_the_log_loses_no_row(tmp_path):
    """The spill file may not grow past 3 blocks: the 4th spill fails, the rows stay in memory, the error says
    where and why; the file is cut back to its whole blocks; a later spill may succeed again."""
    rows = _rows(6000)
    block_bytes = 1000 * len(COLUMNS) * 8
    traj = Trajectory(COLUMNS, ram_rows=1000, spill_dir=tmp_path)
    with file_size_limit(3 * block_bytes + block_bytes // 2):
        traj.extend(rows[:3000])
        traj.extend(rows[3000:4000])
        with pytest.raises(LogStorageError) as info:
            traj.extend(rows[4000:5000])
    message = str(info.value)
    assert f"writing its file in {tmp_path} failed: File too large" in message and "free space there" in message
    assert info.value.__cause__.errno == errno.EFBIG
    assert len(traj) == 5000 and traj.rows_on_disk == 3000
    np.testing.assert_array_equal(np.vstack(list(traj.chunks())), rows[:5000])
    traj.extend(rows[5000:])  # the limit is gone: the next spill takes every row held in memory
    assert traj.rows_on_disk == 5000
    np.testing.assert_array_equal(traj.array(), rows)
