"""The run journal: ``runs.csv`` and ``histories.jsonl``, appended row by row, durably.

Each finished run appends its history line, then its CSV row, each flushed and
fsync'ed, so a killed run loses at most the row being written. A trailing
partial line (a kill mid-write) is dropped on reading. :meth:`RunStore.finalize`
rewrites both files sorted by the stable run key (temp file + ``os.replace``),
so an interrupted and resumed run ends byte-identical to an uninterrupted one,
timing columns aside.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

__all__ = ["HISTORIES_FILE", "RUNS_FILE", "RunStore", "read_histories", "read_runs"]

RUNS_FILE = "runs.csv"
HISTORIES_FILE = "histories.jsonl"

#: Columns measured rather than computed: they differ between otherwise identical runs.
TIMING_COLUMNS = ("wall_time_s",)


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


def _complete_lines(path: Path) -> list[str]:
    """Lines of ``path`` that end with a newline (a partial last line is a torn write)."""
    if not path.exists():
        return []
    text = path.read_text(encoding="utf-8")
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


def read_histories(path: Path) -> dict[tuple[str, str, int], dict[str, np.ndarray]]:
    """Return {(case, solver, seed): {history key: array}} from a histories.jsonl."""
    out = {}
    for line in _complete_lines(Path(path)):
        record = json.loads(line)
        key = (record.pop("case"), record.pop("solver"), int(record.pop("seed")))
        out[key] = {k: np.asarray(v, dtype=float) for k, v in record.items()}
    return out


def _history_line(key, history: dict) -> str:
    record = {"case": key[0], "solver": key[1], "seed": key[2]}
    record.update({k: np.asarray(v, dtype=float).tolist() for k, v in sorted(history.items())})
    # allow_nan: histories hold inf (no feasible best yet) and NaN; Python's json reads them back.
    return json.dumps(record, allow_nan=True, separators=(",", ":")) + "\n"


def _append(path: Path, text: str) -> None:
    with open(path, "a", encoding="utf-8", newline="") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())


def _replace(path: Path, text: str) -> None:
    temp = path.with_name(path.name + ".tmp")
    with open(temp, "w", encoding="utf-8", newline="") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temp, path)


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
    """

    def __init__(
        self,
        out_dir: Path,
        columns: Sequence[str],
        sort_key: Callable[[tuple[str, str, int]], object],
        *,
        resume: bool,
    ) -> None:
        self.out_dir = Path(out_dir)
        self.columns = list(columns)
        self.sort_key = sort_key
        self.runs_path = self.out_dir / RUNS_FILE
        self.histories_path = self.out_dir / HISTORIES_FILE
        self.rows: dict[tuple[str, str, int], dict[str, str]] = {}
        self.histories: dict[tuple[str, str, int], str] = {}
        if resume:
            header, rows = read_runs(self.runs_path)
            if rows and header != self.columns:
                raise ValueError(
                    f"--resume: {self.runs_path} has columns {header}, expected {self.columns}"
                )
            history_lines = {}
            for line in _complete_lines(self.histories_path):
                record = json.loads(line)
                history_lines[(record["case"], record["solver"], int(record["seed"]))] = line
            for row in rows:
                key = (row["case"], row["solver"], int(row["seed"]))
                self.rows[key] = row
                if key in history_lines:
                    self.histories[key] = history_lines[key]
        # Rewrite now: drops torn lines and rows whose history line was lost, so appends
        # below start from a clean journal.
        self._rewrite(sort=False)

    @property
    def done(self) -> set[tuple[str, str, int]]:
        """Keys (case, solver, seed) already recorded."""
        return set(self.rows)

    def append(self, key: tuple[str, str, int], row: dict, history: dict) -> None:
        """Record one finished run: its history line first, then its CSV row."""
        text_row = {c: format_value(row.get(c)) for c in self.columns}
        history_line = _history_line(key, history)
        _append(self.histories_path, history_line)
        _append(self.runs_path, self._csv_lines([text_row], header=False))
        self.rows[key] = text_row
        self.histories[key] = history_line

    def finalize(self) -> None:
        """Rewrite both files sorted by the stable key."""
        self._rewrite(sort=True)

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
        _replace(self.runs_path, self._csv_lines([self.rows[k] for k in keys], header=True))
        _replace(self.histories_path, "".join(self.histories[k] for k in keys))
