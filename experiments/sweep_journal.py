"""The sweep's runs.csv: rows appended in the stable unit order, in flat memory.

A sweep writes unit ``k`` only after units ``0 .. k - 1`` (the dispatcher holds the few
rows that finish early), so the file is always a prefix of the finished sweep, sorted
as it will end. That is why it needs neither the in-memory rows nor the final sort of
:class:`experiments.store.RunStore` (which holds every row to sort them at the end, fine
for a few thousand rows, not for a million), and why ``--resume`` needs only the
number of rows: it checks each one's key against the unit it must be, streaming, and
continues from there. Its guarantees are the store's, through the same pieces (the CSV
text of a value, the fsync policy, the atomic header write): a killed sweep loses at
most the row being written, a torn last line is dropped.

CSV rather than Parquet partitions: appending one row is one ``write`` that survives a
kill (a Parquet file is valid only once closed, so a partition per chunk would be
needed, and many small files for a 100,000-task sweep), the prefix check streams, and
no pyarrow is needed; 100,000 tasks × 4 solvers of about 600 bytes each is 240 MB,
which pandas reads column by column (``usecols``) for the report.
"""

from __future__ import annotations

import csv
import io
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from .store import (
    RUNS_FILE,
    SYNC_EVERY_ROWS,
    SYNC_INTERVAL_S,
    JournalError,
    _check_header,
    _replace,
    format_value,
)

__all__ = ["SweepJournal", "journal_prefix_length"]


def _lines(path: Path):
    """Complete lines of ``path`` with their end offsets (a torn last line is left out)."""
    offset = 0
    with open(path, encoding="utf-8", newline="") as handle:
        for line in handle:
            if not line.endswith("\n"):
                return
            offset += len(line.encode("utf-8"))
            yield line, offset


def journal_prefix_length(
    path: Path, columns: Sequence[str], key_of: Callable[[int], tuple], n_units: int
) -> tuple[int, int]:
    """Return (rows, byte length of header + rows) of a sweep's runs.csv, validated.

    Raises
    ------
    JournalError
        A header other than ``columns``, bytes that are not UTF-8, a row that is not
        the unit it stands for (another config's sweep) or more rows than units.
    """
    rows, end = 0, 0
    try:
        for number, (line, offset) in enumerate(_lines(path)):
            fields = next(csv.reader([line]))
            if number == 0:
                _check_header(path, fields, list(columns))
                end = offset
                continue
            unit = number - 1
            if unit >= n_units:
                raise JournalError(f"{path} has more rows than the sweep's {n_units} units")
            if len(fields) != len(columns):
                raise JournalError(f"{path} line {number + 1} does not have {len(columns)} columns")
            case, solver, seed = fields[0], fields[1], fields[2]
            if (case, solver, seed) != tuple(map(str, key_of(unit))):
                raise JournalError(
                    f"{path} line {number + 1} ({case}, {solver}, seed {seed}) is not unit "
                    f"{unit} of this sweep {key_of(unit)}"
                )
            rows, end = unit + 1, offset
    except UnicodeDecodeError as exc:
        raise JournalError(f"{path} is not UTF-8 text (offset {exc.start})") from None
    return rows, end


class SweepJournal:
    """Append-only, ordered runs.csv of a sweep (use as a context manager)."""

    def __init__(
        self,
        out_dir: Path,
        columns: Sequence[str],
        key_of: Callable[[int], tuple],
        n_units: int,
        *,
        resume: bool,
    ) -> None:
        self.path = Path(out_dir) / RUNS_FILE
        self.columns = list(columns)
        self.n_rows = 0
        if resume and self.path.exists():
            self.n_rows, end = journal_prefix_length(self.path, columns, key_of, n_units)
            if end == 0:  # not even a header: start the file afresh
                self._write_header()
            else:
                os.truncate(self.path, end)  # drops a torn last line
        else:
            self._write_header()
        self._handle = open(self.path, "a", encoding="utf-8", newline="")  # closed in close()
        self._writer = csv.writer(self._handle, lineterminator="\n")
        self._unsynced = 0
        self._last_sync = time.monotonic()

    def _write_header(self) -> None:
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow(self.columns)
        _replace(self.path, buffer.getvalue())

    def append(self, row: dict) -> None:
        """Write one row now (flushed to the operating system; fsync'ed in batches)."""
        self._writer.writerow([format_value(row.get(c)) for c in self.columns])
        self._handle.flush()
        self.n_rows += 1
        self._unsynced += 1
        if (
            self._unsynced >= SYNC_EVERY_ROWS
            or time.monotonic() - self._last_sync >= SYNC_INTERVAL_S
        ):
            self.sync()

    def sync(self) -> None:
        """fsync the file."""
        if self._unsynced:
            os.fsync(self._handle.fileno())
        self._unsynced = 0
        self._last_sync = time.monotonic()

    def close(self) -> None:
        """Sync and close (idempotent)."""
        if self._handle.closed:
            return
        try:
            self.sync()
        finally:
            self._handle.close()

    def __enter__(self) -> SweepJournal:
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.close()
        except OSError:
            if exc[0] is None:
                raise
