"""Summary statistics and the run journal, against hand-built inputs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments.record import RunRecord
from experiments.store import RunStore, read_histories, read_runs
from experiments.tables import markdown_table, summary_table


def hand_runs() -> pd.DataFrame:
    # case A: solver p finds 0.30 (feasible), 0.20 (infeasible), 0.40 (feasible);
    # solver q finds 0.25 twice (feasible). Best certified of A over solvers = 0.25.
    return pd.DataFrame(
        {
            "case": ["A"] * 5,
            "solver": ["p", "p", "p", "q", "q"],
            "seed": [0, 1, 2, 0, 1],
            "total_time_s": [0.30, 0.20, 0.40, 0.25, 0.25],
            "feasible": [True, False, True, True, True],
            "max_violation": [-0.1, 0.5, -0.2, 0.0, -0.01],
            "wall_time_s": [1.0, 2.0, 3.0, 0.5, 0.7],
            "n_evaluations": [10, 20, 30, 5, 7],
        }
    )


def test_summary_statistics_by_hand():
    summary = summary_table(hand_runs()).set_index("solver")
    p, q = summary.loc["p"], summary.loc["q"]
    assert p["runs"] == 3 and p["feasible_fraction"] == pytest.approx(2 / 3)
    # Motion-time statistics count the certified runs only: p's 0.20 s run is infeasible.
    assert (
        p["best_certified_total_time_s"],
        p["median_certified_total_time_s"],
        p["worst_certified_total_time_s"],
    ) == (pytest.approx(0.30), pytest.approx(0.35), pytest.approx(0.40))
    assert p["std_certified_total_time_s"] == pytest.approx(0.05)
    assert p["median_wall_time_s"] == pytest.approx(2.0)
    assert p["median_n_evaluations"] == pytest.approx(20)
    assert p["max_violation_worst"] == pytest.approx(0.5)
    # (0.35 - 0.25) / 0.25 = 40 %; q's median is the best certified time itself.
    assert p["gap_median_to_best_certified_pct"] == pytest.approx(40.0)
    assert q["gap_median_to_best_certified_pct"] == pytest.approx(0.0)


def test_markdown_table_shape():
    text = markdown_table(pd.DataFrame({"a": [1.5, np.nan], "b": [True, False]}))
    lines = text.strip().splitlines()
    assert lines[0] == "| a | b |" and lines[1] == "|---|---|"
    assert lines[2] == "| 1.5 | yes |" and lines[3] == "| – | no |"


def test_store_appends_sorts_and_survives_a_torn_line(tmp_path):
    columns = RunRecord.columns(2)
    order = {"x": 0, "y": 1}
    store = RunStore(tmp_path, columns, lambda k: (order[k[1]], k[2]), resume=False)
    for solver, seed in (("y", 1), ("x", 2), ("x", 0)):
        row = {"case": "c", "solver": solver, "seed": seed, "t_1": 0.1 * seed, "feasible": True}
        store.append(("c", solver, seed), row, {"best_fitness": np.array([np.inf, 1.0])})
    # Appended in completion order until finalize.
    _, rows = read_runs(tmp_path / "runs.csv")
    assert [(r["solver"], r["seed"]) for r in rows] == [("y", "1"), ("x", "2"), ("x", "0")]
    store.finalize()
    header, rows = read_runs(tmp_path / "runs.csv")
    assert header == columns
    assert [(r["solver"], r["seed"]) for r in rows] == [("x", "0"), ("x", "2"), ("y", "1")]
    assert rows[1]["t_1"] == repr(0.2) and rows[1]["feasible"] == "true" and rows[1]["t_2"] == ""
    histories = read_histories(tmp_path / "histories.jsonl")
    np.testing.assert_array_equal(histories[("c", "x", 2)]["best_fitness"], [np.inf, 1.0])

    with open(tmp_path / "runs.csv", "a") as handle:
        handle.write("c,x,9,0.5")  # a kill mid-write: no newline
    resumed = RunStore(tmp_path, columns, lambda k: (order[k[1]], k[2]), resume=True)
    assert resumed.done == {("c", "x", 0), ("c", "x", 2), ("c", "y", 1)}
    assert (tmp_path / "runs.csv").read_text().endswith("\n")


@pytest.mark.slow
def test_default_run_from_any_directory(tmp_path):
    """`python -m experiments run` with no config runs the shipped paper config (~30 s).

    Its numbers must be those committed in results/paper/ (timing columns aside), so the
    committed reference run is what the code produces now.
    """
    completed = subprocess.run(
        [sys.executable, "-m", "experiments", "run", "--jobs", "2"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert completed.returncode == 0, completed.stderr
    out = tmp_path / "results" / "paper"
    _, rows = read_runs(out / "runs.csv")
    assert len(rows) == 4 * 6 * 30  # cases x labels (PSO x 2, graded PSO x 2, IPOPT, SQP) x seeds
    assert (out / "plots" / "paper-v10_t0.05" / "fig10_convergence.png").is_file()
    committed = Path(__file__).resolve().parents[1] / "results" / "paper" / "runs.csv"
    if not committed.is_file():
        pytest.skip("no committed results/paper/runs.csv beside the tests")
    _, reference = read_runs(committed)
    assert [(r["case"], r["solver"], r["seed"]) for r in rows] == [
        (r["case"], r["solver"], r["seed"]) for r in reference
    ]
    for new, old in zip(rows, reference, strict=True):
        assert new["feasible"] == old["feasible"], (new["case"], new["solver"], new["seed"])
        assert float(new["total_time_s"]) == pytest.approx(float(old["total_time_s"]), rel=1e-9)


def test_gap_compares_spline_answers_only():
    """A faster motion of another family (no t_k: e.g. the optimal control bound) must not
    become the reference of the optimisers' gap."""
    runs = hand_runs()
    runs["t_1"] = [0.1, 0.1, 0.1, 0.1, 0.1]
    extra = runs.iloc[:1].copy()
    extra[["solver", "total_time_s", "t_1"]] = ["ocp", 0.125, np.nan]
    summary = summary_table(pd.concat([runs, extra], ignore_index=True)).set_index("solver")
    # Best certified spline answer is q's 0.25: p's median 0.35 is 40 % above it.
    assert summary.loc["p", "gap_median_to_best_certified_pct"] == pytest.approx(40.0)
    assert summary.loc["q", "gap_median_to_best_certified_pct"] == pytest.approx(0.0)
