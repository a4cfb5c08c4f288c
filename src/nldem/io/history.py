"""The history CSV: one row per observation (time, strain, stress, ...), fixed columns.

Rows are buffered in memory (a growing float64 array, plus their formatted CSV lines, so a
flush formats only new rows); ``flush()`` rewrites the whole file atomically, so the CSV on
disk is always complete and readable while a run is in progress.

Cell format (:func:`format_value`): integers (and bools, as 0/1) as integers, floats as their
shortest round-trip ``repr`` (always with a ``.``, an exponent, ``nan`` or ``inf``).
:func:`parse_value` inverts it exactly (an integer cell comes back as ``int``), so a history
saved as text (in a checkpoint) and read back writes the same bytes again.
"""
from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from numbers import Integral
from pathlib import Path
from typing import Any

import numpy as np

from nldem.io.atomic import atomic_write_text

__all__ = ["HistoryWriter", "read_history", "format_value", "format_row", "parse_value", "parse_row"]


def format_value(v: Any) -> str:
    """One CSV cell: ``1``/``0`` for bools, integers as integers, floats at full precision."""
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, Integral):
        return str(int(v))
    f = float(v)
    if math.isnan(f):
        return "nan"
    if math.isinf(f):
        return "inf" if f > 0 else "-inf"
    return repr(f)


def format_row(values: Sequence[Any]) -> str:
    """One CSV line (no newline) of the given cells, in column order."""
    return ",".join(format_value(v) for v in values)


_INT = re.compile(r"[+-]?[0-9]+")


def parse_value(cell: str) -> int | float:
    """The value of a cell written by :func:`format_value`: ``int`` for an integer cell, else
    ``float`` (exact: a float is written as its round-trip ``repr``)."""
    cell = cell.strip()
    return int(cell) if _INT.fullmatch(cell) else float(cell)


def parse_row(line: str, ncols: int) -> list[int | float]:
    """The values of one CSV line of ``ncols`` cells (:func:`format_row` inverted)."""
    cells = line.rstrip("\n").split(",")
    if len(cells) != ncols:
        raise ValueError(f"history row has {len(cells)} cells, expected {ncols}: {line!r}")
    return [parse_value(c) for c in cells]


class HistoryWriter:
    """``w = HistoryWriter(path, ["time", "strain", "stress"])``; ``w.append({...})`` per row;
    ``w.flush()`` writes ``header + rows`` atomically; ``w.close()`` flushes.

    A row may omit columns (written as ``nan``); an unknown column is a ``KeyError``.
    Values must be numbers (ints are written as ints, floats with full precision).
    Also a context manager (``with HistoryWriter(...) as w:`` closes on exit).
    """

    def __init__(self, path: str | os.PathLike, columns: Sequence[str], flush_every: int = 0):
        self.path = Path(path)
        self.columns = [str(c) for c in columns]
        if len(set(self.columns)) != len(self.columns) or not self.columns:
            raise ValueError(f"HistoryWriter: columns must be unique and non-empty, got {self.columns}")
        for c in self.columns:
            if "," in c or "\n" in c:
                raise ValueError(f"HistoryWriter: bad column name {c!r}")
        self._index = {c: i for i, c in enumerate(self.columns)}
        self._data = np.empty((64, len(self.columns)), dtype=np.float64)
        self._n = 0
        self._lines: list[str] = []
        self.flush_every = int(flush_every)
        self._closed = False

    def __len__(self) -> int:
        return self._n

    def append(self, row: Mapping[str, Any]) -> None:
        if self._closed:
            raise ValueError("HistoryWriter: append after close")
        unknown = [k for k in row if k not in self._index]
        if unknown:
            raise KeyError(f"HistoryWriter: unknown column(s) {unknown}; columns are {self.columns}")
        if self._n == self._data.shape[0]:
            grown = np.empty((2 * self._n, len(self.columns)), dtype=np.float64)
            grown[: self._n] = self._data[: self._n]
            self._data = grown
        vals = [row.get(c, math.nan) for c in self.columns]
        self._data[self._n] = [float(v) for v in vals]
        self._lines.append(format_row(vals))
        self._n += 1
        if self.flush_every and self._n % self.flush_every == 0:
            self.flush()

    def text(self) -> str:
        return ",".join(self.columns) + "\n" + "".join(line + "\n" for line in self._lines)

    def flush(self) -> Path:
        """Write the whole CSV (header + all rows so far) atomically."""
        return atomic_write_text(self.path, self.text())

    def close(self) -> Path:
        """Flush; further appends are an error. Idempotent."""
        p = self.flush()
        self._closed = True
        return p

    def as_arrays(self) -> dict[str, np.ndarray]:
        """``{column: float64 array of length len(self)}`` (copies)."""
        d = self._data[: self._n]
        return {c: d[:, i].copy() for i, c in enumerate(self.columns)}

    def __enter__(self) -> "HistoryWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        if not self._closed:
            self.close()


def read_history(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a history CSV back as ``{column: float64 array}``."""
    path = Path(path)
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip()
        rows = [line.strip().split(",") for line in f if line.strip()]
    cols = header.split(",") if header else []
    if not rows:
        return {c: np.empty(0) for c in cols}
    a = np.array(rows, dtype=np.float64).reshape(len(rows), len(cols))
    return {c: a[:, i].copy() for i, c in enumerate(cols)}
