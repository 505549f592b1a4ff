"""Methods side by side, per case: the table and figures of a config that runs the OCP bound.

Written by ``write_tables`` for every config with an ``ocp`` solver (``beyond.toml``):

- ``methods.csv`` and ``methods.md``: one row per case and solver label, its best
  certified run: family, total time, its ratio to the case's OCP bound (the label
  ``ocp`` itself when configured, else the ``ocp`` variant with the most intervals), to
  the per-joint lower bound and to the best certified 4-3-3-4 (``ipopt``) time, the
  peaks, the joint-range margin (deg), the Cartesian metrics of runs.csv (10 kHz
  sampled FK), the max violation and the wall time;
- ``plots/<case>/ocp_vs_spline_joints.png``: joint position, velocity, acceleration and
  jerk of the OCP motion against the best 4-3-3-4 on shared axes;
- ``plots/<case>/cartesian_paths.png``: every method's best motion in x-z and x-y, the
  configured key points and the moved ones of a free via point;
- ``plots/ocp_convergence.png``: the OCP's certified time against its grid size N.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from delta_ocp._logging import get_logger
from delta_ocp.check.lower_bound import per_joint_lower_bound
from delta_ocp.trajectory.piecewise import PiecewisePolynomial

from .config import ExperimentConfig

__all__ = ["best_motion", "has_methods", "methods_table", "write_methods"]

logger = get_logger(__name__)

METHODS_CSV = "methods.csv"
METHODS_MD = "methods.md"

#: Solver families that are not a spline of the task's degrees.
_OTHER_FAMILIES = {
    "ocp": "piecewise cubic (OCP)",
    "toppra": "retimed path",
    "ruckig": "stops (Ruckig)",
}


def has_methods(config: ExperimentConfig) -> bool:
    """True when the config runs the OCP bound (the reference of the methods table)."""
    return any(solver.solver == "ocp" for solver in config.solvers)


def _family(config, solver_config, case) -> str:
    if solver_config.solver in _OTHER_FAMILIES:
        return _OTHER_FAMILIES[solver_config.solver]
    degrees = getattr(solver_config.options, "degrees", None) or case.task.degrees
    name = "-".join(map(str, degrees))
    options = solver_config.options
    if getattr(options, "via_box_mm", None) is not None:
        name += ", free via point"
    if getattr(options, "lift_range_mm", None) is not None:
        name += ", free lift heights"
    return name


def _reference_ocp_label(config) -> str | None:
    """The label ``ocp`` itself if configured, else the ``ocp`` variant with the finest grid."""
    ocps = [s for s in config.solvers if s.solver == "ocp"]
    if not ocps:
        return None
    return max(ocps, key=lambda s: (s.name == "ocp", s.options.n_intervals)).name


def _best(group: pd.DataFrame) -> pd.Series | None:
    certified = group[group["feasible"]]
    if certified.empty:
        return None
    return certified.sort_values(["total_time_s", "seed"], kind="stable").iloc[0]


def methods_table(config: ExperimentConfig, runs: pd.DataFrame) -> pd.DataFrame:
    """One row per case and solver label: its best certified run (see the module doc)."""
    ocp_label = _reference_ocp_label(config)
    low_deg, high_deg = config.robot.joint_limits_deg
    rows = []
    for case in config.cases:
        problem = config.problem(case)
        bound = per_joint_lower_bound(problem.knots_rad, problem.limits).bound_s
        case_runs = runs[runs["case"] == case.id]
        best = {label: _best(g) for label, g in case_runs.groupby("solver", sort=False)}
        ocp_time = best[ocp_label]["total_time_s"] if best.get(ocp_label) is not None else np.nan
        spline = best.get("ipopt")
        spline_time = spline["total_time_s"] if spline is not None else np.nan
        for solver_config in config.solvers:
            run = best.get(solver_config.name)
            group = case_runs[case_runs["solver"] == solver_config.name]
            if group.empty:
                continue
            row = {
                "case": case.id,
                "method": solver_config.label,
                "solver": solver_config.name,
                "family": _family(config, solver_config, case),
                "certified_runs": f"{int(group['feasible'].sum())}/{len(group)}",
            }
            if run is not None:
                total = float(run["total_time_s"])
                row |= {
                    "total_time_s": total,
                    "over_ocp": total / ocp_time,
                    "over_joint_lower_bound": total / bound,
                    "over_best_4334": total / spline_time,
                    "peak_velocity_rad_s": run["max_velocity_rad_s"],
                    "peak_acceleration_rad_s2": run["max_acceleration_rad_s2"],
                    "peak_jerk_rad_s3": run["max_jerk_rad_s3"],
                    "joint_range_margin_deg": min(
                        run["min_joint_angle_deg"] - low_deg, high_deg - run["max_joint_angle_deg"]
                    ),
                    "peak_height_mm": run.get("peak_height_mm", np.nan),
                    "gate_deviation_mm": run.get("gate_deviation_mm", np.nan),
                    "path_length_mm": run.get("path_length_mm", np.nan),
                    "peak_cartesian_speed_mm_s": run.get("peak_cartesian_speed_mm_s", np.nan),
                    "clearance_margin_mm": run.get("clearance_margin_mm", np.nan),
                    "max_violation": run["max_violation"],
                    "wall_time_s": run["wall_time_s"],
                }
            rows.append(row)
    return pd.DataFrame(rows)


def best_motion(problem, run: pd.Series, history: dict):
    """The motion of a run: its own (histories) when it has one, else the spline of its t_k."""
    if "motion_breakpoints_s" in history:
        n = history["motion_coefficients"].shape[0]
        breaks = tuple(range(n + 1)) if "key_points_mm" in history else None
        return PiecewisePolynomial(
            history["motion_breakpoints_s"], history["motion_coefficients"], breaks
        )
    times = run[[f"t_{k + 1}" for k in range(problem.n_segments)]].to_numpy(float)
    return problem.spline(times) if np.all(np.isfinite(times)) else None


def _markdown(frame: pd.DataFrame) -> str:
    from .tables import markdown_table

    lines = ["# Methods side by side (best certified run per label)", ""]
    for case, group in frame.groupby("case", sort=False):
        lines += [f"## {case}", "", markdown_table(group.drop(columns=["case"]), digits=4), ""]
    return "\n".join(lines)


def write_methods(config: ExperimentConfig, out_dir: Path, runs: pd.DataFrame, plots: bool) -> None:
    """Write methods.csv, methods.md and (``plots``) the figures of the module doc."""
    frame = methods_table(config, runs)
    frame.to_csv(out_dir / METHODS_CSV, index=False, float_format="%.10g")
    (out_dir / METHODS_MD).write_text(_markdown(frame), encoding="utf-8")
    if plots:
        from .methods_plots import write_method_plots

        write_method_plots(config, out_dir, runs)
    logger.info("methods table written to %s", out_dir / METHODS_CSV)
