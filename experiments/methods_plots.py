"""Figures of the methods table (:mod:`.methods`): OCP against 4-3-3-4, paths, convergence."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from delta_ocp import forward_kinematics

from .config import ExperimentConfig
from .methods import best_motion
from .store import HISTORIES_FILE, read_histories

__all__ = ["write_method_plots"]

_ROWS = (
    ("position", 0, "angle (deg)", np.degrees),
    ("velocity", 1, "velocity (rad/s)", None),
    ("acceleration", 2, "acceleration (rad/s²)", None),
    ("jerk", 3, "jerk (rad/s³)", None),
)
_JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:green")


def _best_runs(case_runs):
    out = {}
    for label, group in case_runs[case_runs["feasible"]].groupby("solver", sort=False):
        out[label] = group.sort_values(["total_time_s", "seed"], kind="stable").iloc[0]
    return out


def _motions(config, case, case_runs, histories) -> dict:
    problem = config.problem(case)
    motions = {}
    for label, run in _best_runs(case_runs).items():
        history = histories.get((case.id, label, int(run["seed"])), {})
        motion = best_motion(problem, run, history)
        if motion is not None:
            motions[label] = (motion, history.get("key_points_mm"))
    return motions


def _joints_figure(motions, ocp_label, limits, title, path: Path) -> None:
    """OCP (dashed) against the best 4-3-3-4 (solid), per joint, on shared axes."""
    if ocp_label not in motions or "ipopt" not in motions:
        return
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for label, style in (("ipopt", "-"), (ocp_label, "--")):
        motion = motions[label][0]
        t = np.linspace(0.0, motion.duration_s, 4001)
        for ax, (_, order, ylabel, convert) in zip(axes, _ROWS, strict=True):
            values = motion.evaluate(t, order)
            values = convert(values) if convert else values
            for j in range(values.shape[1]):
                name = "best 4-3-3-4" if label == "ipopt" else "OCP"
                ax.plot(
                    t,
                    values[:, j],
                    style,
                    color=_JOINT_COLOURS[j],
                    lw=1.2,
                    label=f"{name}, joint {j + 1}",
                )
            ax.set_ylabel(ylabel)
    for ax, (_, order, _, _) in zip(axes, _ROWS, strict=True):
        bound = limits.by_order(order) if order else None
        if bound is not None:
            for sign in (1, -1):
                ax.axhline(sign * float(np.max(bound)), color="grey", ls=":", lw=1)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _paths_figure(problem, motions, labels, title, path: Path) -> None:
    """Every method's best motion in x-z and x-y; configured and moved key points marked."""
    fig, (side, top) = plt.subplots(1, 2, figsize=(13, 5.5))
    for label, (motion, moved) in motions.items():
        t = np.linspace(0.0, motion.duration_s, 1501)
        points = forward_kinematics(motion.position(t), problem.geometry)
        line = side.plot(points[:, 0], points[:, 2], lw=1.2, label=labels.get(label, label))[0]
        top.plot(points[:, 0], points[:, 1], lw=1.2, color=line.get_color())
        if moved is not None:
            moved = np.asarray(moved)
            side.plot(moved[:, 0], moved[:, 2], "o", mfc="none", color=line.get_color(), ms=7)
            top.plot(moved[:, 0], moved[:, 1], "o", mfc="none", color=line.get_color(), ms=7)
    keys = problem.key_points_mm
    for ax, (a, b) in ((side, (0, 2)), (top, (0, 1))):
        ax.plot(keys[:, a], keys[:, b], "k.:", ms=9, lw=0.8, label="configured key points")
        ax.set_xlabel("x (mm)")
        ax.grid(alpha=0.3)
    if problem.clearance is not None and abs(problem.clearance.normal[2]) > 0.99:
        side.axhline(
            problem.clearance.point_mm[2], color="red", ls="--", lw=1, label="clearance plane"
        )
    side.set_ylabel("z (mm), +z away from the base")
    top.set_ylabel("y (mm)")
    side.set_title("x-z (moved key points: circles)")
    top.set_title("x-y")
    side.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _convergence_figure(config, runs, path: Path) -> None:
    """Certified OCP time against the grid size N, one line per case."""
    grid = {s.name: s.options.n_intervals for s in config.solvers if s.solver == "ocp"}
    if len(grid) < 2:
        return
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for case in config.cases:
        rows = runs[(runs["case"] == case.id) & runs["solver"].isin(grid) & runs["feasible"]]
        if rows.empty:
            continue
        sizes = rows["solver"].map(grid).to_numpy()
        order = np.argsort(sizes)
        ax.plot(sizes[order], rows["total_time_s"].to_numpy(float)[order], "o-", label=case.id)
    ax.set_xscale("log", base=2)
    ax.set_xlabel("intervals per phase N")
    ax.set_ylabel("certified OCP time (s)")
    ax.set_title("OCP bound against the grid (an upper bound of the optimum, falling with N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_method_plots(config: ExperimentConfig, out_dir: Path, runs) -> None:
    """Draw the methods figures into ``out_dir/plots`` (see :mod:`.methods`)."""
    from .methods import _reference_ocp_label

    histories = read_histories(out_dir / HISTORIES_FILE)
    labels = {s.name: s.label for s in config.solvers}
    ocp_label = _reference_ocp_label(config)
    plots = out_dir / "plots"
    for case in config.cases:
        folder = plots / (case.id if len(config.cases) > 1 else "")
        folder.mkdir(parents=True, exist_ok=True)
        problem = config.problem(case)
        motions = _motions(config, case, runs[runs["case"] == case.id], histories)
        _joints_figure(
            motions,
            ocp_label,
            problem.limits,
            f"{case.id}: OCP against the best 4-3-3-4",
            folder / "ocp_vs_spline_joints.png",
        )
        _paths_figure(
            problem,
            motions,
            labels,
            f"{case.id}: Cartesian paths of the methods",
            folder / "cartesian_paths.png",
        )
    plots.mkdir(parents=True, exist_ok=True)
    _convergence_figure(config, runs, plots / "ocp_convergence.png")
