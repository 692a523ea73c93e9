"""The run log: named channels sampled at the control rate, written as a CSV with units in the header."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

import numpy as np

from uvms.atomic import write_text_atomic


class Trajectory:
    """Named scalar columns (``base_x_m``, ``thrust_3_N`` …), appended one sample at a time.

    Columns are declared once, in order; :meth:`append` takes a mapping with every column. Vectors are split
    into numbered columns by :meth:`expand`. Column names carry their units (``_m``, ``_rad``, ``_N``, ``_s``).
    """

    def __init__(self, columns: Sequence[str]):
        if len(set(columns)) != len(columns):
            raise ValueError("duplicate column names")
        self.columns = tuple(columns)
        self._index = {c: i for i, c in enumerate(self.columns)}
        self._rows: list[np.ndarray] = []
        self._array: np.ndarray | None = None  # cache of array(), dropped on append

    @staticmethod
    def expand(prefix: str, n: int, unit: str = "") -> list[str]:
        """[prefix_1_unit, …, prefix_n_unit]."""
        suffix = f"_{unit}" if unit else ""
        return [f"{prefix}_{i + 1}{suffix}" for i in range(n)]

    def append(self, row: dict[str, float]) -> None:
        missing = set(self.columns) - row.keys()
        if missing:
            raise KeyError(f"missing log channels: {sorted(missing)}")
        self._rows.append(np.array([row[c] for c in self.columns], dtype=float))
        self._array = None

    def append_array(self, row: np.ndarray) -> None:
        """Append one sample given as values in column order (the fast path of a simulation loop)."""
        row = np.asarray(row, dtype=float)
        if row.shape != (len(self.columns),):
            raise ValueError(f"a row has {len(self.columns)} values, got {row.shape}")
        self._rows.append(row)
        self._array = None

    def extend(self, rows: np.ndarray) -> None:
        """Append the rows of an (n, n_columns) array (kept as views of it: pass an array nobody reuses)."""
        rows = np.asarray(rows, dtype=float)
        if rows.ndim != 2 or rows.shape[1] != len(self.columns):
            raise ValueError(f"rows must have shape (n, {len(self.columns)}), got {rows.shape}")
        self._rows.extend(rows)
        self._array = None

    def last(self) -> np.ndarray | None:
        """The most recent sample (None before the first)."""
        return self._rows[-1] if self._rows else None

    def __len__(self) -> int:
        return len(self._rows)

    def array(self) -> np.ndarray:
        """(n_samples, n_columns)."""
        if self._array is None:
            self._array = np.vstack(self._rows) if self._rows else np.zeros((0, len(self.columns)))
            self._array.setflags(write=False)
        return self._array

    def __getitem__(self, column: str) -> np.ndarray:
        data = self.array()
        return data[:, self._index[column]] if len(data) else np.zeros(0)

    def group(self, prefix: str) -> np.ndarray:
        """All numbered columns of a prefix (``thrust`` → thrust_1_N … thrust_7_N) as (n_samples, k)."""
        cols = [c for c in self.columns if c.startswith(prefix + "_") and c[len(prefix) + 1:].split("_")[0].isdigit()]
        data = self.array()
        return data[:, [self._index[c] for c in cols]] if len(data) else np.zeros((0, len(cols)))

    def write_csv(self, f: TextIO) -> None:
        """Write the log as CSV into the text file ``f`` (opened with ``newline=""``, or a StringIO): a header of
        the column names, then one row per sample, floats with 17 significant digits so that a rerun can be
        compared byte for byte."""
        writer = csv.writer(f)
        writer.writerow(self.columns)
        for row in self._rows:
            writer.writerow([repr(float(x)) for x in row])

    def csv_text(self) -> str:
        """The CSV file of :meth:`write_csv` as one string."""
        buffer = io.StringIO(newline="")
        self.write_csv(buffer)
        return buffer.getvalue()

    def to_csv(self, path: str | Path) -> None:
        """Write the CSV of :meth:`write_csv` to ``path`` through a temporary file and a rename: a reader (or a
        run that is cut short) sees the old file or the whole new one, never a part."""
        write_text_atomic(path, self.csv_text())

    @classmethod
    def from_csv(cls, path: str | Path) -> Trajectory:
        with open(path, newline="") as f:
            reader = csv.reader(f)
            columns = next(reader)
            traj = cls(columns)
            traj._rows = [np.array([float(x) for x in row]) for row in reader]
            traj._array = None
        return traj
