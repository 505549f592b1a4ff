"""The result tables: summary per case × solver, and the paper's Tables 2 and 3 side by side.

Written by :func:`write_tables` from ``runs.csv`` alone (plus the config), so they
can be regenerated without re-running:

- ``summary.csv``: per case × solver, statistics of the total time over the seeds
  whose result is *certified* (exactly feasible): best, median, worst, std; the
  feasible fraction, the worst max_violation over all seeds, median wall time and
  evaluations, and the gap of the median to the best certified time of the case
  over all solvers, %.
- ``table2_joint_angles.csv``: IK of every key point against the paper's Table 2.
- ``table3_segment_times.csv``: the paper's Table 3 rows re-checked exactly under
  the case's limits, beside each solver's certified best and median run.
- ``reduction.csv``: reduction of the total time against every segment at 0.1 s
  (the paper's 34.23 %).
- ``report.md``: all of the above as Markdown, with the figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from delta_ocp import inverse_kinematics
from delta_ocp._logging import get_logger
from delta_ocp.check.lower_bound import per_joint_lower_bound

from . import paper
from .config import Case, ExperimentConfig
from .methods import has_methods, write_methods
from .store import RUNS_FILE

__all__ = [
    "load_runs",
    "markdown_table",
    "reduction_table",
    "summary_table",
    "table2",
    "table3",
    "write_tables",
]

logger = get_logger(__name__)

SUMMARY_FILE = "summary.csv"
TABLE2_FILE = "table2_joint_angles.csv"
TABLE3_FILE = "table3_segment_times.csv"
REDUCTION_FILE = "reduction.csv"
REPORT_FILE = "report.md"


def load_runs(out_dir: str | Path) -> pd.DataFrame:
    """Return runs.csv as a DataFrame with ``feasible`` as bool."""
    runs = pd.read_csv(Path(out_dir) / RUNS_FILE, dtype={"case": str, "solver": str})
    runs["feasible"] = runs["feasible"].astype(str).str.lower() == "true"
    return runs


def _gap_pct(value, best):
    return 100.0 * (value - best) / best if np.isfinite(best) and best > 0 else np.nan


def _median_certified(group: pd.DataFrame, feasible, column: str) -> float:
    """Median of ``column`` over the certified runs (NaN if none, or no such column)."""
    if column not in group or not feasible.any():
        return np.nan
    return float(group.loc[feasible, column].astype(float).median())


def _case_references(runs, case: str, ocp_labels, other_labels=()) -> dict[str, float]:
    """Best certified spline answer (rows with t_1) and best certified OCP bound of a case.

    ``other_labels`` (``ipopt_free`` runs: another family or moved key points) have
    segment times but are not the task's spline, so they are not the spline reference.
    """
    certified = runs[(runs["case"] == case) & runs["feasible"]]
    spline = certified.dropna(subset=["t_1"]) if "t_1" in certified else certified
    spline = spline[~spline["solver"].isin(other_labels)]
    ocp = certified[certified["solver"].isin(ocp_labels)]
    best = lambda frame: float(frame["total_time_s"].min()) if len(frame) else np.nan  # noqa: E731
    return {"spline": best(spline), "ocp": best(ocp)}


def summary_table(runs: pd.DataFrame, config: ExperimentConfig | None = None) -> pd.DataFrame:
    """Return one row per case × solver (in runs.csv order) of the statistics above.

    The gap compares like with like: a solver's median against the best certified
    *spline* answer of the case (rows with segment times), so the optimal control bound
    and retimed motions, which are other families, do not shift it. With ``config``, the
    median's ratio to the optimal control bound (solver ``ocp``, when run) and to the
    per-joint lower bound is added.
    """
    ocp_labels = [s.name for s in config.solvers if s.solver == "ocp"] if config else []
    other = [s.name for s in config.solvers if s.solver == "ipopt_free"] if config else []
    bounds = {}
    if config is not None:
        for case in config.cases:
            problem = config.problem(case)
            bounds[case.id] = per_joint_lower_bound(problem.knots_rad, problem.limits).bound_s
    rows = []
    for (case, solver), group in runs.groupby(["case", "solver"], sort=False):
        feasible = group["feasible"]
        # Statistics of the motion time count certified runs only: an infeasible run's
        # shorter time is not an achievement (its share shows in feasible_fraction).
        total = group.loc[feasible, "total_time_s"].astype(float)
        reference = _case_references(runs, case, ocp_labels, other)
        median = float(total.median()) if len(total) else np.nan
        row = {
            "case": case,
            "solver": solver,
            "runs": len(group),
            "feasible_fraction": float(feasible.mean()),
            "best_certified_total_time_s": float(total.min()) if len(total) else np.nan,
            "median_certified_total_time_s": median,
            "worst_certified_total_time_s": float(total.max()) if len(total) else np.nan,
            "std_certified_total_time_s": float(total.std(ddof=0)) if len(total) else np.nan,
            "max_violation_worst": float(group["max_violation"].max()),
            "median_peak_jerk_rad_s3": _median_certified(group, feasible, "max_jerk_rad_s3"),
            "median_wall_time_s": float(group["wall_time_s"].median()),
            "median_n_evaluations": float(group["n_evaluations"].median()),
            "gap_median_to_best_certified_pct": _gap_pct(median, reference["spline"]),
        }
        if config is not None:
            row["median_over_ocp_bound"] = median / reference["ocp"]
            row["median_over_joint_lower_bound"] = median / bounds.get(case, np.nan)
        rows.append(row)
    return pd.DataFrame(rows)


def table2(config: ExperimentConfig) -> pd.DataFrame:
    """Return the key points' joint angles (deg), beside Table 2 where a point is the paper's."""
    geometry = config.robot.geometry()
    reference = {p: (label, angles) for label, p, angles in paper.TABLE2}
    rows = []
    for task in config.tasks:
        angles = np.degrees(inverse_kinematics(np.array(task.points_mm), geometry))
        for i, point in enumerate(task.points_mm):
            label, paper_angles = reference.get(tuple(point), (f"p{i}", (np.nan,) * 3))
            row = {"task": task.name, "point": label, "x_mm": point[0], "y_mm": point[1]}
            row["z_mm"] = point[2]
            for j in range(3):
                row[f"theta_{j + 1}_deg"] = float(angles[i, j])
            for j in range(3):
                row[f"paper_theta_{j + 1}_deg"] = paper_angles[j]
            row["max_abs_diff_deg"] = float(np.max(np.abs(angles[i] - np.array(paper_angles))))
            rows.append(row)
    return pd.DataFrame(rows)


def _exact_row(problem, times, source: str, **extra) -> dict:
    evaluation = problem.evaluate(np.asarray(times, dtype=float)[None])
    check, peaks = evaluation.check, evaluation.peaks
    row = {"source": source}
    row.update({f"t_{k + 1}": float(t) for k, t in enumerate(times)})
    row["total_time_s"] = float(np.sum(times))
    row.update(extra)
    row.update(
        max_velocity_rad_s=float(np.max(peaks.velocity_rad_s)),
        max_acceleration_rad_s2=float(np.max(peaks.acceleration_rad_s2)),
        velocity_ratio=float(check.velocity_ratio[0]),
        acceleration_ratio=float(check.acceleration_ratio[0]),
        max_violation=float(check.max_violation[0]),
        feasible=bool(check.feasible[0]),
    )
    return row


def _median_run(group: pd.DataFrame) -> pd.Series:
    """The run whose total time is the (lower) median of the group."""
    ordered = group.sort_values(["total_time_s", "seed"], kind="stable")
    return ordered.iloc[(len(ordered) - 1) // 2]


def table3(config: ExperimentConfig, runs: pd.DataFrame) -> pd.DataFrame:
    """Return, per paper-task case, Table 3's rows checked exactly beside our best/median runs."""
    rows = []
    for case in config.cases:
        if not paper.is_paper_task(case.task.points_mm):
            continue
        problem = config.problem(case)
        t_columns = [f"t_{k + 1}" for k in range(problem.n_segments)]
        for i, (times, printed) in enumerate(paper.TABLE3):
            rows.append(
                {"case": case.id}
                | _exact_row(problem, times, f"paper run {i + 1}", printed_total_s=printed)
            )
        case_runs = runs[runs["case"] == case.id]
        for solver, group in case_runs.groupby("solver", sort=False):
            feasible = group[group["feasible"]].dropna(subset=t_columns)  # spline answers
            if len(feasible):
                best = feasible.sort_values(["total_time_s", "seed"], kind="stable").iloc[0]
                times = best[t_columns].to_numpy(float)
                rows.append(
                    {"case": case.id}
                    | _exact_row(problem, times, f"{solver} best (seed {int(best['seed'])})")
                )
            solved = group.dropna(subset=t_columns)
            if solved.empty:  # every run of this solver failed: nothing to check
                continue
            median = _median_run(solved)
            times = median[t_columns].to_numpy(float)
            rows.append(
                {"case": case.id}
                | _exact_row(problem, times, f"{solver} median (seed {int(median['seed'])})")
            )
    return pd.DataFrame(rows)


def reduction_table(config: ExperimentConfig, runs: pd.DataFrame) -> pd.DataFrame:
    """Return the reduction (%) of the total time against every segment at 0.1 s, per case."""
    rows = []
    for case in config.cases:
        n = len(case.task.degrees)
        baseline = n * paper.BASELINE_SEGMENT_TIME_S
        case_runs = runs[runs["case"] == case.id]

        def add(source, total, case=case, baseline=baseline):
            rows.append(
                {
                    "case": case.id,
                    "source": source,
                    "total_time_s": total,
                    "baseline_total_time_s": baseline,
                    "reduction_pct": 100.0 * (baseline - total) / baseline,
                }
            )

        if paper.is_paper_task(case.task.points_mm):
            add("paper best (Table 3, reported 34.23 %)", paper.TABLE3[0][1])
        feasible = case_runs[case_runs["feasible"]]
        if len(feasible):
            best = feasible.sort_values(["total_time_s", "seed"], kind="stable").iloc[0]
            add(
                f"certified best ({best['solver']}, seed {int(best['seed'])})", best["total_time_s"]
            )
        for solver, group in case_runs.groupby("solver", sort=False):
            add(f"{solver} median", float(group["total_time_s"].median()))
    return pd.DataFrame(rows)


def _format_cell(value, digits: int) -> str:
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, float | np.floating):
        if np.isnan(value):
            return "–"
        return (
            f"{value:.{digits}g}"
            if abs(value) >= 1e4 or 0 < abs(value) < 1e-3
            else (f"{value:.{digits}f}".rstrip("0").rstrip(".") if digits else f"{value:.0f}")
        )
    return str(value)


def markdown_table(frame: pd.DataFrame, digits: int = 4) -> str:
    """Return ``frame`` as a GitHub Markdown table, floats to ``digits`` decimals."""
    if frame.empty:
        return "_(none)_\n"
    header = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    lines = [header, rule]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(_format_cell(v, digits) for v in row) + " |")
    return "\n".join(lines) + "\n"


def write_tables(config: ExperimentConfig, out_dir: str | Path) -> dict[str, pd.DataFrame]:
    """Write summary.csv, the paper tables and report.md into ``out_dir``; return the frames."""
    out_dir = Path(out_dir)
    runs = load_runs(out_dir)
    frames = {
        SUMMARY_FILE: summary_table(runs, config),
        TABLE2_FILE: table2(config),
        TABLE3_FILE: table3(config, runs),
        REDUCTION_FILE: reduction_table(config, runs),
    }
    for name, frame in frames.items():
        frame.to_csv(out_dir / name, index=False, float_format="%.10g")
    (out_dir / REPORT_FILE).write_text(report_markdown(config, frames, out_dir), encoding="utf-8")
    if has_methods(config):  # the OCP bound was run: the methods side by side
        write_methods(config, out_dir, runs, plots=config.plots)
    logger.info("tables written to %s", out_dir)
    return frames


def _limits_text(case: Case) -> str:
    limits = case.limits
    parts = [f"|q'| ≤ {limits.max_velocity_rad_s:g} rad/s"]
    if limits.max_acceleration_rad_s2 is not None:
        parts.append(f"|q''| ≤ {limits.max_acceleration_rad_s2:g} rad/s²")
    if limits.max_jerk_rad_s3 is not None:
        parts.append(f"|q'''| ≤ {limits.max_jerk_rad_s3:g} rad/s³")
    low, high = limits.segment_time_bounds_s
    parts.append(f"t_i ∈ [{low:g}, {high:g}] s")
    return ", ".join(parts)


def _headline(config: ExperimentConfig, frames: dict) -> list[str]:
    """One bullet per case: certified optimum, the paper's best row's verdict, solver medians."""
    summary, table3_frame = frames[SUMMARY_FILE], frames[TABLE3_FILE]
    lines = []
    for case in config.cases:
        rows = summary[summary["case"] == case.id]
        certified = rows["best_certified_total_time_s"].min()
        text = (
            f"- `{case.id}`: certified optimum {certified:.7f} s"
            if np.isfinite(certified)
            else (f"- `{case.id}`: no certified-feasible run")
        )
        if not table3_frame.empty:
            paper_best = table3_frame[
                (table3_frame["case"] == case.id) & (table3_frame["source"] == "paper run 1")
            ]
            if len(paper_best):
                row = paper_best.iloc[0]
                verdict = "satisfies" if row["feasible"] else "violates"
                text += (
                    f"; the paper's best row ({row['total_time_s']:.4f} s) {verdict} these "
                    f"limits under the exact check (max_violation {row['max_violation']:+.3%})"
                )
        medians = ", ".join(
            f"{r.solver} median {r.median_certified_total_time_s:.7f} s "
            f"({r.feasible_fraction:.0%} feasible, {r.median_wall_time_s:.3f} s per run)"
            for r in rows.itertuples()
        )
        lines.append(f"{text}; {medians}.")
    return lines


def report_markdown(config: ExperimentConfig, frames: dict, out_dir: Path) -> str:
    """Return report.md: the cases, the summary, Tables 2 and 3, the reduction and figures."""
    summary = frames[SUMMARY_FILE]
    lines = [f"# Results: {config.name}", ""]
    lines += [
        "Generated by `delta-ocp run`; config in `config.toml`, provenance in `meta.json`.",
        "",
    ]
    lines += ["## Cases", ""]
    for case in config.cases:
        degrees = "-".join(map(str, case.task.degrees))
        lines.append(f"- `{case.id}`: {degrees} spline, {_limits_text(case)}")
    lines += ["", "## Headline", ""]
    lines += _headline(config, frames)
    lines += ["", "## Solvers (per case; time statistics over the certified seeds)", ""]
    shown = summary[
        [
            "case",
            "solver",
            "runs",
            "feasible_fraction",
            "best_certified_total_time_s",
            "median_certified_total_time_s",
            "worst_certified_total_time_s",
            "std_certified_total_time_s",
            "max_violation_worst",
            "median_wall_time_s",
            "median_n_evaluations",
            "gap_median_to_best_certified_pct",
        ]
    ]
    lines += [markdown_table(shown, 7)]
    lines += [
        "Times in s. `gap` is the median's excess over the best certified time of the case "
        "(all solvers), %. `max_violation` is max(peak/limit) − 1 under the exact check "
        "(≤ 0 is feasible).",
        "",
        "## Table 2: key-point joint angles (deg)",
        "",
        markdown_table(frames[TABLE2_FILE], 3),
        "## Table 3: optimised segment times, checked exactly",
        "",
        "The paper's rows are re-evaluated under each case's limits with the exact peak check.",
        "",
        markdown_table(frames[TABLE3_FILE], 7),
        "## Reduction against every segment at 0.1 s",
        "",
        markdown_table(frames[REDUCTION_FILE], 6),
    ]
    figures = sorted((out_dir / "plots").rglob("*.png")) if (out_dir / "plots").exists() else []
    if figures:
        lines += ["## Figures", ""]
        for figure in figures:
            relative = figure.relative_to(out_dir).as_posix()
            lines.append(f"![{figure.stem}]({relative})")
            lines.append("")
    return "\n".join(lines)
