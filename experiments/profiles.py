"""A sweep's report, read the way optimisation benchmarks are read.

For each case (task × geometry × limit set) the reference is the best certified total
time over every solver and seed of the sweep. Per solver:

- the certified-feasible rate (the certificate's verdict; every task is solvable: the
  generator keeps only tasks feasible at their upper time bounds);
- the gap of each certified run to its case's best, (t - t_best) / t_best;
- wall time per run;
- the Dolan–Moré performance profile rho_s(tau) = share of runs with t <= tau t_best, a
  failed run counting as never (Dolan & Moré, Math. Program. 91 (2002) 201–213).

Files: ``summary.csv`` (one row per solver), ``by_segments.csv`` (solver × number of
segments), ``report.md`` and, with plots, ``plots/performance_profile.png``,
``plots/wall_time_ecdf.png``, ``plots/gap_vs_segments.png``,
``plots/feasible_rate_vs_segments.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .store import RUNS_FILE
from .sweep_config import SweepConfig

__all__ = [
    "TAUS",
    "bound_solver_names",
    "load_runs",
    "performance_profile",
    "summary_tables",
    "write_report",
]

SUMMARY_FILE = "summary.csv"
BY_SEGMENTS_FILE = "by_segments.csv"
REPORT_FILE = "report.md"
#: The profile's factors: 1 (the best) to 1.1 (10 % above it).
TAUS = np.linspace(1.0, 1.1, 201)
_COLUMNS = [
    "case",
    "solver",
    "seed",
    "task",
    "geometry",
    "n_segments",
    "total_time_s",
    "feasible",
    "status",
    "wall_time_s",
    "attempts",
    "redraws_key_points",
    "redraws_joint_range",
    "redraws_limits",
]


def load_runs(out_dir: Path, bound_solvers: frozenset[str] = frozenset()) -> pd.DataFrame:
    """runs.csv's report columns; ``ratio`` = t / the case's best certified t (inf: failed).

    ``bound_solvers`` name the sweep's free-time optimal-control runs (registry ``ocp``):
    they answer another question (any motion, not a spline through the key points), so
    the best is taken over the other solvers, and ``over_ocp`` = t / the case's certified
    OCP time (NaN without one) says how far each answer is from that bound.
    """
    runs = pd.read_csv(Path(out_dir) / RUNS_FILE, usecols=_COLUMNS)
    runs["feasible"] = runs["feasible"].astype(str).str.lower() == "true"
    certified = runs["total_time_s"].where(runs["feasible"])
    is_bound = runs["solver"].isin(bound_solvers)
    runs["best_s"] = certified.where(~is_bound).groupby(runs["case"]).transform("min")
    ratio = certified / runs["best_s"]
    runs["ratio"] = ratio.where(runs["feasible"], np.inf)
    runs["gap"] = runs["ratio"] - 1.0
    ocp_s = certified.where(is_bound).groupby(runs["case"]).transform("min")
    runs["over_ocp"] = certified / ocp_s
    return runs


def bound_solver_names(config: SweepConfig) -> frozenset[str]:
    """The names of the sweep's solvers that compute the free-time OCP bound."""
    return frozenset(s.name for s in config.solvers if s.solver == "ocp")


def performance_profile(ratios: np.ndarray, taus: np.ndarray = TAUS) -> np.ndarray:
    """rho(tau): share of ``ratios`` <= tau for each tau (inf never counts)."""
    ratios = np.sort(np.asarray(ratios, dtype=float))
    return np.searchsorted(ratios, taus, side="right") / max(len(ratios), 1)


def _quantile(values: pd.Series, q: float) -> float:
    return float(values.quantile(q)) if len(values) else float("nan")


def summary_tables(config: SweepConfig, runs: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per solver, per solver × number of segments) summaries."""
    labels = {s.name: s.label for s in config.solvers}
    rows = []
    for solver in config.solvers:
        part = runs[runs["solver"] == solver.name]
        gaps = part.loc[part["feasible"], "gap"] * 100.0
        rows.append(
            {
                "solver": solver.name,
                "label": labels[solver.name],
                "runs": len(part),
                "certified": int(part["feasible"].sum()),
                "certified_rate": float(part["feasible"].mean()) if len(part) else np.nan,
                "best_rate": float((part["ratio"] <= 1.0 + 1e-9).mean()) if len(part) else np.nan,
                "gap_median_pct": _quantile(gaps, 0.5),
                "gap_p90_pct": _quantile(gaps, 0.9),
                "gap_max_pct": float(gaps.max()) if len(gaps) else np.nan,
                "within_1pct_rate": float((part["ratio"] <= 1.01).mean()) if len(part) else np.nan,
                "median_over_ocp": _quantile(part.loc[part["feasible"], "over_ocp"].dropna(), 0.5),
                "max_over_ocp": float(part.loc[part["feasible"], "over_ocp"].max()),
                "median_wall_time_s": _quantile(part["wall_time_s"], 0.5),
                "p90_wall_time_s": _quantile(part["wall_time_s"], 0.9),
                "total_wall_time_s": float(part["wall_time_s"].sum()),
                "timeouts": int((part["status"] == "timeout").sum()),
                "worker_died": int((part["status"] == "worker_died").sum()),
                "retried": int((part["attempts"] > 1).sum()),
            }
        )
    summary = pd.DataFrame(rows)
    grouped = runs.groupby(["solver", "n_segments"])
    by_segments = grouped.agg(
        runs=("feasible", "size"),
        certified_rate=("feasible", "mean"),
        median_wall_time_s=("wall_time_s", "median"),
    ).reset_index()
    gap = runs[runs["feasible"]].groupby(["solver", "n_segments"])["gap"]
    by_segments = by_segments.merge(
        (gap.median() * 100).rename("gap_median_pct").reset_index(), how="left"
    ).merge((gap.quantile(0.9) * 100).rename("gap_p90_pct").reset_index(), how="left")
    order = {s.name: i for i, s in enumerate(config.solvers)}
    by_segments = by_segments.sort_values(
        ["solver", "n_segments"], key=lambda c: c.map(order) if c.name == "solver" else c
    )
    return summary, by_segments


def redraw_totals(runs: pd.DataFrame) -> dict[str, int]:
    """Rejected draws summed over the distinct tasks (task × geometry) of the sweep."""
    tasks = runs.drop_duplicates(["task", "geometry"])
    return {
        "tasks": len(tasks),
        **{
            reason: int(tasks[f"redraws_{reason}"].sum())
            for reason in ("key_points", "joint_range", "limits")
        },
    }


def _report_text(config: SweepConfig, summary: pd.DataFrame, redraws: dict) -> str:
    lines = [
        f"# Sweep `{config.name}`",
        "",
        f"{config.n_tasks} tasks per geometry (seed {config.seed}) × "
        f"{len(config.geometries)} geometr{'y' if len(config.geometries) == 1 else 'ies'} × "
        f"{len(config.limits)} limit set(s); {config.n_units} work units.",
        f"Rejected draws over the {redraws['tasks']} tasks: {redraws['key_points']} key points "
        f"out of reach or range, {redraws['joint_range']} motions leaving the joint range, "
        f"{redraws['limits']} over the limits at the upper time bounds.",
        "",
        "| solver | certified | gap median | gap p90 | gap max | within 1 % | median wall "
        "| median over OCP | max over OCP |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, row in summary.iterrows():
        lines.append(
            f"| {row['label']} | {row['certified']}/{row['runs']} | "
            f"{row['gap_median_pct']:.3f} % | {row['gap_p90_pct']:.3f} % | "
            f"{row['gap_max_pct']:.3f} % | {100 * row['within_1pct_rate']:.1f} % | "
            f"{row['median_wall_time_s']:.3f} s | {row['median_over_ocp']:.4f} | "
            f"{row['max_over_ocp']:.4f} |"
        )
    lines += [
        "",
        "Gap: certified total time over the best certified time of the case (every solver "
        "but the OCP bound, every seed). Over OCP: certified total time over the case's "
        "certified free-time optimal-control time (nan: no `ocp` solver in the sweep). "
        "Plots in `plots/`.",
        "",
    ]
    return "\n".join(lines)


def write_report(config: SweepConfig, out_dir: Path, *, plots: bool = True) -> None:
    """Write summary.csv, by_segments.csv, report.md and (``plots``) the figures."""
    out_dir = Path(out_dir)
    runs = load_runs(out_dir, bound_solver_names(config))
    summary, by_segments = summary_tables(config, runs)
    summary.to_csv(out_dir / SUMMARY_FILE, index=False, float_format="%.6g")
    by_segments.to_csv(out_dir / BY_SEGMENTS_FILE, index=False, float_format="%.6g")
    redraws = redraw_totals(runs)
    (out_dir / REPORT_FILE).write_text(_report_text(config, summary, redraws), encoding="utf-8")
    if plots:
        from .sweep_plots import write_sweep_plots

        write_sweep_plots(config, runs, by_segments, out_dir / "plots")
