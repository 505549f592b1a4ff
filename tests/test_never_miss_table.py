"""The block-by-block never-miss table of ``benchmarks/README.md`` is the slow test's.

``benchmarks/never_miss_blocks.py`` tallies the tables of ``test_never_miss_varied``
(the known misses the slow run holds as strict expected failures); the README shows
its output between two markers. A block judged, a miss fixed or a table changed
without the README following fails here.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import test_never_miss_varied as varied

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "benchmarks" / "README.md"
BEGIN, END = "<!-- never-miss blocks: begin -->", "<!-- never-miss blocks: end -->"


def _script():
    spec = importlib.util.spec_from_file_location(
        "never_miss_blocks", ROOT / "benchmarks" / "never_miss_blocks.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _readme_rows() -> list[str]:
    text = README.read_text(encoding="utf-8")
    return text[text.index(BEGIN) + len(BEGIN) : text.index(END)].strip().splitlines()


def test_the_readme_table_is_the_scripts_output():
    assert _readme_rows() == _script().table(varied)


def test_the_table_has_a_row_per_judged_block_and_totals_that_add_up():
    rows = _readme_rows()[2:]
    blocks, total = rows[:-1], rows[-1]
    assert [int(row.split("|")[1]) for row in blocks] == list(varied.SLOW_BLOCKS)

    def count(row: str, column: int) -> int:
        return int(row.split("|")[column].split()[0].replace(",", ""))

    for column in range(2, 8):
        assert sum(count(row, column) for row in blocks) == count(total, column), column


def test_sqp_ipopt_misses_only_tasks_both_solvers_miss():
    """Its answer is the lower of the two, so a task one solver reaches is reached."""
    script = _script()
    ipopt = {seed for seed, name in varied.KNOWN_MISSES if name == "ipopt"}
    sqp = {seed for seed, name in varied.KNOWN_MISSES if name == "sqp"}
    assert script.sqp_ipopt_misses(varied) <= ipopt & sqp


def test_a_miss_on_another_cpu_only_is_not_its_blocks_but_is_shown():
    """``MISSED_ONLY_ON`` entries are left out of the block's counts and named in its
    last column, as are the known misses another CPU reaches and the seeds it builds
    otherwise; every such entry appears once."""
    script = _script()
    counted = script.block_misses(varied)
    assert counted == set(varied.KNOWN_MISSES) - set(varied.MISSED_ONLY_ON)
    assert set(varied.MISSED_ONLY_ON) <= set(varied.KNOWN_MISSES)
    last_column = " ".join(row.split("|")[8] for row in _readme_rows()[2:-1])
    entries = [
        f"{seed} {script.SOLVER_NAMES[solver]}"
        for seed, solver in [*varied.NOT_MISSED_ON, *varied.MISSED_ONLY_ON]
    ]
    for entry in entries:
        assert last_column.count(entry) == 1, entry
    for seed in varied.BUILT_OTHERWISE_ON:
        assert f"built otherwise {seed}" in last_column, seed
    for seed, solver in varied.CPU_TIED_MISSES:
        assert last_column.count(f"{seed} {script.SOLVER_NAMES[solver]}") == 1, seed
