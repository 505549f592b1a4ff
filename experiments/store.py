"""The run journal: ``runs.csv`` and ``histories.jsonl``, appended row by row, durably.

Each finished run appends its history line, then its CSV row; each is written
to the operating system at once (``flush``), and both files are ``fsync``'ed in
batches: at most every :data:`SYNC_INTERVAL_S` seconds or :data:`SYNC_EVERY_ROWS`
rows, at the end, and when the run is interrupted or fails. What is guaranteed:

- a killed process (SIGKILL, out of memory) loses at most the row being written:
  every earlier row is already in the operating system's hands;
- a crash of the machine (power loss, kernel panic) loses at most the rows
  appended since the last fsync: ``SYNC_EVERY_ROWS`` rows or ``SYNC_INTERVAL_S``
  seconds of work;
- neither corrupts the journal: reading drops a torn last line (no newline) and
  any row whose history line is missing (the history is written first), and a
  resume first rewrites both files to that clean state. (A machine crash is
  assumed to leave no garbage in a file's tail, as ext4's default ordered mode
  and other journalling file systems ensure.)

:meth:`RunStore.finalize` rewrites both files sorted by the stable run key
(unique temp file, fsync, ``os.replace``), so an interrupted and resumed run ends
byte-identical to an uninterrupted one, timing columns aside.
:func:`load_journal` reads and validates a folder's journal without writing, so
``--resume`` can refuse a foreign or damaged folder before touching it.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import secrets
import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "HISTORIES_FILE",
    "RUNS_FILE",
    "JournalError",
    "RunStore",
    "load_journal",
    "read_histories",
    "read_runs",
    "replacing",
]

RUNS_FILE = "runs.csv"
HISTORIES_FILE = "histories.jsonl"
SYNC_INTERVAL_S = 0.5
SYNC_EVERY_ROWS = 64

#: Columns measured rather than computed: they differ between otherwise identical runs.
TIMING_COLUMNS = ("wall_time_s",)

Key = tuple[str, str, int]


class JournalError(ValueError):
    """A journal file that cannot be resumed from (foreign, damaged); the message names it."""


def format_value(value) -> str:
    """CSV text of a value: repr for floats (exact round trip), '' for NaN/None."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, float | np.floating):
        value = float(value)
        return "" if math.isnan(value) else repr(value)
    return str(value)


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise JournalError(
            f"{path} is not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start})"
        ) from None


def _complete_lines(path: Path) -> list[str]:
    """Lines of ``path`` that end with a newline (a partial last line is a torn write)."""
    if not path.exists():
        return []
    text = _read_text(path)
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    return text.splitlines(keepends=True)


def read_runs(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """Return (header, rows as dicts of strings) of a runs.csv, torn last line dropped."""
    lines = _complete_lines(Path(path))
    if not lines:
        return [], []
    reader = csv.DictReader(io.StringIO("".join(lines)))
    rows = list(reader)
    return list(reader.fieldnames or []), rows


def _seed(path: Path, where: str, value) -> int:
    try:
        return int(value)
    except (TypeError, ValueError):
        raise JournalError(f"{path} {where}: seed {value!r} is not an integer") from None


def _history_record(path: Path, number: int, line: str) -> tuple[Key, dict]:
    try:
        record = json.loads(line)
    except json.JSONDecodeError as exc:
        raise JournalError(f"{path} line {number} is not valid JSON ({exc.msg})") from None
    if not isinstance(record, dict) or not {"case", "solver", "seed"} <= set(record):
        raise JournalError(f"{path} line {number} is not a history record (case, solver, seed)")
    seed = _seed(path, f"line {number}", record.pop("seed"))
    return (str(record.pop("case")), str(record.pop("solver")), seed), record


def read_histories(path: Path) -> dict[Key, dict[str, np.ndarray]]:
    """Return {(case, solver, seed): {history key: array}} from a histories.jsonl."""
    out = {}
    for number, line in enumerate(_complete_lines(Path(path)), start=1):
        key, record = _history_record(Path(path), number, line)
        out[key] = {k: np.asarray(v, dtype=float) for k, v in record.items()}
    return out


def _history_line(key, history: dict) -> str:
    record = {"case": key[0], "solver": key[1], "seed": key[2]}
    record.update({k: np.asarray(v, dtype=float).tolist() for k, v in sorted(history.items())})
    # allow_nan: histories hold inf (no feasible best yet) and NaN; Python's json reads them back.
    return json.dumps(record, allow_nan=True, separators=(",", ":")) + "\n"


@dataclass
class Journal:
    """The validated content of a folder's journal: rows and history lines by key."""

    rows: dict[Key, dict[str, str]] = field(default_factory=dict)
    history_lines: dict[Key, str] = field(default_factory=dict)


def _check_header(path: Path, header: list[str], columns: list[str]) -> None:
    if header == columns:
        return
    for index, (found, expected) in enumerate(zip(header, columns, strict=False), start=1):
        if found != expected:
            raise JournalError(
                f"{path} has a different header: column {index} is {found!r}, expected {expected!r}"
            )
    raise JournalError(
        f"{path} has a different header: {len(header)} columns, expected {len(columns)}"
    )


def load_journal(
    out_dir: Path, columns: Sequence[str], valid_keys: Collection[Key] | None = None
) -> Journal:
    """Read and validate the journal in ``out_dir`` (nothing is written).

    Raises
    ------
    JournalError
        On bytes that are not UTF-8, a header other than ``columns``, a non-integer
        seed, a history line that is not JSON, or (``valid_keys`` given) a row that is
        not a run of the config.
    """
    runs_path, histories_path = Path(out_dir) / RUNS_FILE, Path(out_dir) / HISTORIES_FILE
    header, rows = read_runs(runs_path)
    if rows:
        _check_header(runs_path, header, list(columns))
    journal = Journal()
    for number, row in enumerate(rows, start=2):  # line 1 is the header
        if None in row or None in row.values():  # DictReader's marks of extra/missing fields
            raise JournalError(f"{runs_path} line {number} does not have {len(header)} columns")
        key = (row["case"], row["solver"], _seed(runs_path, f"line {number}", row["seed"]))
        if valid_keys is not None and key not in valid_keys:
            raise JournalError(
                f"{runs_path} line {number} (case {key[0]!r}, solver {key[1]!r}, seed {key[2]}) "
                "is not a run of this config"
            )
        journal.rows[key] = row
    for number, line in enumerate(_complete_lines(histories_path), start=1):
        key, _ = _history_record(histories_path, number, line)
        journal.history_lines[key] = line
    return journal


def _write_and_flush(handle, text: str) -> None:
    """Hand ``text`` to the operating system now (survives a kill of this process)."""
    handle.write(text)
    handle.flush()


def _fsync_folder(folder: Path) -> None:
    # The rename in _replace is durable only once the folder's entry is on disk.
    with contextlib.suppress(OSError):  # not every platform/file system can open a folder
        descriptor = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


@contextlib.contextmanager
def replacing(path: Path, *, binary: bool = False):
    """Yield a new file that replaces ``path`` whole when the block ends without error.

    It is a unique temp file beside ``path``, fsync'ed and renamed onto it at the end
    (and the folder fsync'ed); on an error or an interrupt it is removed and ``path``
    is left as it was.
    """
    # A unique temp name: two writers (should the folder lock be bypassed) never share one.
    # os.open with 0o666, not mkstemp: the file gets the umask's permissions, not 0600.
    temp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    descriptor = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    text_mode = {} if binary else {"encoding": "utf-8", "newline": ""}
    try:
        with open(descriptor, "wb" if binary else "w", **text_mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise
    _fsync_folder(path.parent)


def _replace(path: Path, text: str) -> None:
    with replacing(path) as handle:
        handle.write(text)


class RunStore:
    """Append-only journal of finished runs in one output folder.

    Parameters
    ----------
    out_dir : Path
    columns : list of str
        The runs.csv header.
    sort_key : callable
        ``sort_key((case, solver, seed)) -> comparable``: the stable final row order.
    resume : bool
        Keep the rows already in the folder (their keys are :attr:`done`); otherwise
        start the journal afresh.
    valid_keys : collection of keys, optional
        With ``resume``: the config's runs; a recorded row outside it is a JournalError.
    sync_interval_s, sync_every_rows : float, int
        fsync both files once this much time has passed or this many rows are unsynced.

    Use it as a context manager (or call :meth:`close`): leaving syncs what was appended.
    """

    def __init__(
        self,
        out_dir: Path,
        columns: Sequence[str],
        sort_key: Callable[[Key], object],
        *,
        resume: bool,
        valid_keys: Collection[Key] | None = None,
        sync_interval_s: float = SYNC_INTERVAL_S,
        sync_every_rows: int = SYNC_EVERY_ROWS,
    ) -> None:
        self.out_dir = Path(out_dir)
        self.columns = list(columns)
        self.sort_key = sort_key
        self.runs_path = self.out_dir / RUNS_FILE
        self.histories_path = self.out_dir / HISTORIES_FILE
        self.sync_interval_s = sync_interval_s
        self.sync_every_rows = sync_every_rows
        self.n_syncs = 0
        journal = load_journal(out_dir, columns, valid_keys) if resume else Journal()
        # Only rows with their history line count: the history is written first.
        self.rows = {k: r for k, r in journal.rows.items() if k in journal.history_lines}
        self.histories = {k: journal.history_lines[k] for k in self.rows}
        self._handles: tuple | None = None
        self._unsynced_rows = 0
        self._last_sync = time.monotonic()
        # Rewrite now: drops torn lines and rows whose history line was lost, so appends
        # below start from a clean journal.
        self._rewrite(sort=False)

    @property
    def done(self) -> set[Key]:
        """Keys (case, solver, seed) already recorded."""
        return set(self.rows)

    def append(self, key: Key, row: dict, history: dict) -> None:
        """Record one finished run: its history line first, then its CSV row."""
        text_row = {c: format_value(row.get(c)) for c in self.columns}
        history_line = _history_line(key, history)
        histories, runs = self._open()
        _write_and_flush(histories, history_line)
        _write_and_flush(runs, self._csv_lines([text_row], header=False))
        self.rows[key] = text_row
        self.histories[key] = history_line
        self._unsynced_rows += 1
        if (
            self._unsynced_rows >= self.sync_every_rows
            or time.monotonic() - self._last_sync >= self.sync_interval_s
        ):
            self.sync()

    def sync(self) -> None:
        """fsync both files (histories first, like the appends)."""
        if self._handles is not None and self._unsynced_rows:
            for handle in self._handles:
                handle.flush()
                os.fsync(handle.fileno())
            self.n_syncs += 1
        self._unsynced_rows = 0
        self._last_sync = time.monotonic()

    def close(self) -> None:
        """Sync and close the append handles (idempotent)."""
        if self._handles is None:
            return
        try:
            self.sync()
        finally:
            handles, self._handles = self._handles, None
            for handle in handles:
                with contextlib.suppress(OSError):  # a failed flush was reported by sync
                    handle.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
            return
        # Already failing (interrupt, full disk): keep what can be kept, report the first error.
        with contextlib.suppress(OSError):
            self.close()

    def finalize(self) -> None:
        """Close the journal and rewrite both files sorted by the stable key."""
        self.close()
        self._rewrite(sort=True)

    def _open(self) -> tuple:
        if self._handles is None:
            self._handles = tuple(
                open(path, "a", encoding="utf-8", newline="")  # closed in close()
                for path in (self.histories_path, self.runs_path)
            )
        return self._handles

    def _keys(self, sort: bool) -> list:
        keys = list(self.rows)
        return sorted(keys, key=self.sort_key) if sort else keys

    def _csv_lines(self, rows, *, header: bool) -> str:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=self.columns, lineterminator="\n")
        if header:
            writer.writeheader()
        writer.writerows(rows)
        return buffer.getvalue()

    def _rewrite(self, *, sort: bool) -> None:
        keys = [k for k in self._keys(sort) if k in self.histories]
        self.rows = {k: self.rows[k] for k in keys}
        self.histories = {k: self.histories[k] for k in keys}
        _replace(self.histories_path, "".join(self.histories[k] for k in keys))
        _replace(self.runs_path, self._csv_lines([self.rows[k] for k in keys], header=True))
