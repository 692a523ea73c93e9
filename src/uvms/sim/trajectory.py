"""The run log: named channels sampled at the control rate, written as a CSV with units in the header.

A log keeps its newest rows in memory, at most :data:`RAM_ROWS` of them; beyond that it spills them, block by
block, to a file of raw float64 rows (an anonymous temporary file in the run folder, or in the temp dir), so a
run of any duration needs the same memory. Everything that reads a whole log reads it block by block
(:meth:`Trajectory.chunks`: the summaries' maxima, the CSV, the figures' samples), or maps the file
(:meth:`Trajectory.array`, paged by the OS).
"""

from __future__ import annotations

import csv
import io
import math
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TextIO

import numpy as np

from uvms.atomic import write_text_atomic_with
from uvms.errors import LogStorageError

RAM_ROWS = 2**16
"""Rows a log holds in memory at most before it spills them to its file (read when a log is created)."""
READ_ROWS = 4096
"""Rows per block when a log is read back block by block (at most its in-memory bound)."""
CSV_ROWS = 64
"""Rows formatted at a time when the CSV is written (their text is the largest temporary)."""
_FIRST_RAM_ROWS = 1024  # the in-memory block starts this small and doubles up to RAM_ROWS (a short run stays small)


class Trajectory:
    """Named scalar columns (``base_x_m``, ``thrust_3_N`` …), appended one sample (or a block of samples) at a time.

    Columns are declared once, in order; :meth:`append` takes a mapping with every column. Vectors are split
    into numbered columns by :meth:`expand`. Column names carry their units (``_m``, ``_rad``, ``_N``, ``_s``).

    At most ``ram_rows`` rows (default :data:`RAM_ROWS`) are held in memory; older ones go, block by block, to an
    anonymous temporary file in ``spill_dir`` (default: the temp dir, which may be memory-backed: give the run
    folder) that disappears with the log. A disk that refuses a block raises :class:`~uvms.errors.LogStorageError`
    after the rows have been kept in memory, so that nothing logged is lost.
    """

    def __init__(self, columns: Sequence[str], *, ram_rows: int | None = None, spill_dir: str | Path | None = None):
        if len(set(columns)) != len(columns):
            raise ValueError("duplicate column names")
        self.columns = tuple(columns)
        self._index = {c: i for i, c in enumerate(self.columns)}
        self.ram_rows = max(1, int(RAM_ROWS if ram_rows is None else ram_rows))
        self.spill_dir = spill_dir
        self._ram = np.empty((0, len(self.columns)))  # rows [rows_on_disk, len) in [0, _n_ram)
        self._n_ram = 0
        self._file = None  # the spill file (opened at the first spill)
        self.rows_on_disk = 0
        self._array: np.ndarray | None = None  # cache of array(), dropped on append

    @staticmethod
    def expand(prefix: str, n: int, unit: str = "") -> list[str]:
        """[prefix_1_unit, …, prefix_n_unit]."""
        suffix = f"_{unit}" if unit else ""
        return [f"{prefix}_{i + 1}{suffix}" for i in range(n)]

    # --- writing ------------------------------------------------------------------------------------------------
    def append(self, row: dict[str, float]) -> None:
        missing = set(self.columns) - row.keys()
        if missing:
            raise KeyError(f"missing log channels: {sorted(missing)}")
        self._store(np.array([[row[c] for c in self.columns]], dtype=float))

    def append_array(self, row: np.ndarray) -> None:
        """Append one sample given as values in column order (the fast path of a simulation loop)."""
        row = np.asarray(row, dtype=float)
        if row.shape != (len(self.columns),):
            raise ValueError(f"a row has {len(self.columns)} values, got {row.shape}")
        if self._n_ram < len(self._ram):  # room in the block: the Python loop's every period, kept cheap
            self._ram[self._n_ram] = row
            self._n_ram += 1
            self._array = None
        else:
            self._store(row[None, :])

    def extend(self, rows: np.ndarray) -> None:
        """Append the rows of an (n, n_columns) array (copied: the caller may reuse it)."""
        rows = np.asarray(rows, dtype=float)
        if rows.ndim != 2 or rows.shape[1] != len(self.columns):
            raise ValueError(f"rows must have shape (n, {len(self.columns)}), got {rows.shape}")
        self._store(rows)

    def _store(self, rows: np.ndarray) -> None:
        """Copy ``rows`` into the in-memory block, spilling it whenever it holds ``ram_rows``. If the file refuses
        a block, the block grows instead (every row is kept) and the error is raised once all rows are in."""
        self._array = None
        refused: LogStorageError | None = None
        done = 0
        while done < len(rows):
            if self._n_ram == len(self._ram):
                if self._n_ram >= self.ram_rows and refused is None:
                    try:
                        self._spill()
                    except LogStorageError as exc:
                        refused = exc
                if self._n_ram == len(self._ram):
                    self._grow()
            n = min(len(rows) - done, len(self._ram) - self._n_ram)
            self._ram[self._n_ram:self._n_ram + n] = rows[done:done + n]
            self._n_ram += n
            done += n
        if refused is not None:
            raise refused

    def _grow(self) -> None:
        """A larger in-memory block: doubled up to ``ram_rows``, then by ``ram_rows`` (when the file refuses).
        Always a new array, so that views handed out by :meth:`array` keep their rows."""
        size = len(self._ram)
        size = min(max(2 * size, _FIRST_RAM_ROWS), self.ram_rows) if size < self.ram_rows else size + self.ram_rows
        ram = np.empty((size, len(self.columns)))
        ram[:self._n_ram] = self._ram[:self._n_ram]
        self._ram = ram

    def _spill(self) -> None:
        """Append the in-memory rows to the file and start a new block; on an OSError (a full disk), cut the file
        back to its whole rows and raise LogStorageError, the rows staying in memory."""
        if self._n_ram == 0:
            return
        try:
            if self._file is None:
                # owned by the log (no name on disk: it goes when the log goes, even if the process is killed)
                self._file = tempfile.TemporaryFile(prefix=".uvms-log-", dir=self.spill_dir, buffering=0)  # noqa: SIM115
            data = memoryview(self._ram[:self._n_ram]).cast("B")
            self._file.seek(self.rows_on_disk * self._row_bytes)
            written = 0
            while written < len(data):
                written += self._file.write(data[written:])
            self._file.flush()
        except OSError as exc:
            self._cut_back()
            where = self.spill_dir if self.spill_dir is not None else tempfile.gettempdir()
            raise LogStorageError(
                f"cannot store the log beyond {len(self) - self._n_ram} rows in memory and on disk: writing its file "
                f"in {where} failed: {exc.strerror or exc}; free space there, or give the run another folder"
            ) from exc
        self.rows_on_disk += self._n_ram
        self._n_ram = 0
        self._ram = np.empty((self.ram_rows, len(self.columns)))

    def _cut_back(self) -> None:
        """Drop what a failed spill wrote past the last whole block (frees the space it took)."""
        if self._file is None:
            return
        try:
            self._file.truncate(self.rows_on_disk * self._row_bytes)
        except OSError:
            pass

    @property
    def _row_bytes(self) -> int:
        return 8 * len(self.columns)

    # --- reading ------------------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return self.rows_on_disk + self._n_ram

    def index(self, column: str) -> int:
        """The position of ``column`` in a row."""
        return self._index[column]

    def last(self) -> np.ndarray | None:
        """The most recent sample (a copy; None before the first)."""
        if len(self) == 0:
            return None
        return self._read(len(self) - 1, len(self))[0]

    def chunks(self, columns: Sequence[str] | None = None, rows: int | None = None) -> Iterator[np.ndarray]:
        """The log in order, as blocks of at most ``rows`` rows (default: :data:`READ_ROWS`, at most the in-memory
        bound) of ``columns`` (default: all): (m, k) arrays of their own, so a whole log is read in bounded
        memory."""
        rows = min(READ_ROWS, self.ram_rows) if rows is None else max(1, int(rows))
        picks = None if columns is None else [self._index[c] for c in columns]
        for start in range(0, len(self), rows):
            block = self._read(start, min(start + rows, len(self)))
            yield block if picks is None else block[:, picks]

    def take_columns(self, columns: Sequence[str]) -> np.ndarray:
        """Every row of the named columns, in that order (rows × len(columns)), read block by block."""
        blocks = list(self.chunks(list(columns)))
        return np.vstack(blocks) if blocks else np.empty((0, len(columns)))

    def take(self, rows: np.ndarray) -> np.ndarray:
        """The rows at the sorted indices ``rows``, as one (len(rows), n_columns) array, read block by block."""
        rows = np.asarray(rows, dtype=np.int64)
        out = np.empty((len(rows), len(self.columns)))
        step = min(READ_ROWS, self.ram_rows)
        for start in range(0, len(self), step):
            stop = min(start + step, len(self))
            lo, hi = np.searchsorted(rows, [start, stop])
            if hi > lo:
                out[lo:hi] = self._read(start, stop)[rows[lo:hi] - start]
        return out

    def maxima(self, columns: Sequence[str], *, absolute: bool = False, since_t_s: float | None = None) -> np.ndarray:
        """The largest value (``absolute``: magnitude) of each of ``columns`` over the log, or over its rows with
        ``t_s >= since_t_s``; read block by block. NaN for a column without such rows, or with a NaN among them."""
        found = np.full(len(columns), -math.inf)
        seen = False
        picks = list(columns) + (["t_s"] if since_t_s is not None else [])
        for block in self.chunks(picks):
            values = block[:, :len(columns)]
            if since_t_s is not None:
                values = values[block[:, -1] >= since_t_s]
            if len(values):
                found = np.maximum(found, (np.abs(values) if absolute else values).max(axis=0))
                seen = True
        return found if seen else np.full(len(columns), math.nan)

    def array(self) -> np.ndarray:
        """(n_samples, n_columns), read-only: the in-memory rows, or, once the log has spilled, its file mapped
        into memory (``np.memmap``: the OS pages it in and out, so even a log larger than the memory can be
        indexed). Prefer :meth:`chunks` to read a long log whole."""
        if self._array is None:
            if self.rows_on_disk == 0:
                self._array = self._ram[:self._n_ram]
            else:
                self._spill()  # every row to the file: one mapping covers them all
                self._array = np.memmap(self._file, dtype=float, mode="r", shape=(self.rows_on_disk, len(self.columns)))
            self._array.setflags(write=False)
        return self._array

    def __getitem__(self, column: str) -> np.ndarray:
        """One column, (n_samples,): a view of the in-memory rows, or read from the file into an array of its own
        (one float per row)."""
        if self.rows_on_disk == 0:
            return self.array()[:, self._index[column]]
        return self._gather([self._index[column]])[:, 0]

    def group_columns(self, prefix: str) -> list[str]:
        """The numbered columns of a prefix (``thrust`` → thrust_1_N … thrust_7_N), in the log's order."""
        return [c for c in self.columns
                if c.startswith(prefix + "_") and c[len(prefix) + 1:].split("_")[0].isdigit()]

    def group(self, prefix: str) -> np.ndarray:
        """All numbered columns of a prefix as (n_samples, k), an array of its own."""
        return self._gather([self._index[c] for c in self.group_columns(prefix)])

    def _gather(self, picks: list[int]) -> np.ndarray:
        out = np.empty((len(self), len(picks)))
        start = 0
        for block in self.chunks([self.columns[i] for i in picks]):
            out[start:start + len(block)] = block
            start += len(block)
        return out

    def _read(self, start: int, stop: int) -> np.ndarray:
        """Rows [start, stop) as an array of their own: from the file (read, not mapped) and from memory."""
        out = np.empty((stop - start, len(self.columns)))
        on_disk = max(0, min(stop, self.rows_on_disk) - start)
        if on_disk:
            buffer = memoryview(out[:on_disk]).cast("B")
            self._file.seek(start * self._row_bytes)
            got = 0
            while got < len(buffer):
                n = self._file.readinto(buffer[got:])
                if not n:
                    raise OSError(f"the log's file ended after {start + got // self._row_bytes} of "
                                  f"{self.rows_on_disk} rows")
                got += n
        ram_start, ram_stop = max(start - self.rows_on_disk, 0), stop - self.rows_on_disk
        if ram_stop > ram_start:
            out[on_disk:] = self._ram[ram_start:ram_stop]
        return out

    # --- CSV ----------------------------------------------------------------------------------------------------
    def write_csv(self, f: TextIO) -> None:
        """Write the log as CSV into the text file ``f`` (opened with ``newline=""``, or a StringIO): a header of
        the column names, then one row per sample (``\\r\\n`` line ends, as :mod:`csv`), each float as its
        shortest repr, which reads back to the same float, so that a rerun can be compared byte for byte.
        Written block by block: memory stays bounded whatever the length of the log."""
        csv.writer(f).writerow(self.columns)
        for block in self.chunks():
            f.writelines(_csv_lines(block[start:start + CSV_ROWS]) for start in range(0, len(block), CSV_ROWS))

    def csv_text(self) -> str:
        """The CSV file of :meth:`write_csv` as one string (for short logs)."""
        buffer = io.StringIO(newline="")
        self.write_csv(buffer)
        return buffer.getvalue()

    def to_csv(self, path: str | Path) -> None:
        """Write the CSV of :meth:`write_csv` to ``path`` through a temporary file and a rename: a reader (or a
        run that is cut short) sees the old file or the whole new one, never a part."""
        write_text_atomic_with(path, self.write_csv)

    @classmethod
    def from_csv(cls, path: str | Path, *, spill_dir: str | Path | None = None) -> Trajectory:
        """The log of a CSV file of :meth:`write_csv`, read block by block (a long one spills to ``spill_dir``)."""
        with open(path, newline="") as f:
            reader = csv.reader(f)
            traj = cls(next(reader), spill_dir=spill_dir)
            block: list[list[str]] = []
            for row in reader:
                block.append(row)
                if len(block) == READ_ROWS:
                    traj.extend(np.array(block, dtype=float))
                    block.clear()
            if block:
                traj.extend(np.array(block, dtype=float))
        return traj

    def __repr__(self) -> str:
        return (f"Trajectory({len(self.columns)} columns, {len(self)} rows, {self.rows_on_disk} on disk, "
                f"at most {self.ram_rows} in memory)")


def _csv_lines(rows: np.ndarray) -> str:
    """The CSV lines of a few rows (floats need no quoting: joined directly, 1.5x faster than :mod:`csv`)."""
    return "".join(",".join(map(repr, row)) + "\r\n" for row in rows.tolist())
