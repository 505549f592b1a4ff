"""Figures of an experiment (PNG files), from runs.csv and histories.jsonl alone.

Importing this module selects no matplotlib backend (a library must not); the
``delta-ocp`` command and the plotting workers select Agg (files only, no display).

Each ``plot_*`` function draws on ``ax`` (a new figure if None) and returns the
Axes; :func:`write_plots` composes them into the paper's figures:

- ``fig06-08_joints_equal_0.5s.png`` / ``fig06-08_joints_optimised.png``: joint
  angle, velocity and acceleration against time with the limits dashed (Figs. 6–8),
  for every segment at 0.5 s (Section 3.2) and for the certified best times;
- ``fig09_path_434_vs_4334.png``: the Cartesian paths of 4–3–4 (h0, h1, h2, h3)
  and 4–3–3–4 at 0.5 s per segment, peak height (max z) marked (Fig. 9);
- ``fig10_convergence.png``: best total time against iteration for each PSO
  variant, median with IQR and min–max bands over seeds (Fig. 10);
- ``fig11_path_before_after.png``: the path and the Cartesian speed for every
  segment at 0.1 s and for the optimised times (Fig. 11);
- ``solvers_time_and_runtime.png``: total time and wall time per solver;
- ``methods_joint_velocity.png`` (cases with motions of their own, e.g. the OCP bound
  or a peer): every method's certified best motion, joint velocity on shared axes.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from delta_ocp import cartesian_velocity, forward_kinematics
from delta_ocp._logging import get_logger
from delta_ocp.problem import SegmentTimeProblem
from delta_ocp.trajectory.piecewise import PiecewisePolynomial
from delta_ocp.trajectory.spline import JointSpline

from . import paper
from .config import Case, ExperimentConfig
from .store import HISTORIES_FILE, read_histories

__all__ = [
    "plot_cartesian_path",
    "plot_cartesian_speed",
    "plot_convergence",
    "plot_joint_quantity",
    "plot_solver_boxes",
    "write_plots",
]

logger = get_logger(__name__)

JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:green")
_QUANTITIES = {
    "position": ("position_rad", "joint angle (deg)", 1),
    "velocity": ("velocity_rad_s", "joint velocity (rad/s)", 1),
    "acceleration": ("acceleration_rad_s2", "joint acceleration (rad/s²)", 1),
}


def _fixed_layout(figure, **margins) -> None:
    """Place the axes with fixed margins (fractions of the figure).

    Margins chosen once per figure type instead of constrained layout, which draws every
    figure a second time to measure it (a third of the plotting time of a run).
    """
    figure.subplots_adjust(**margins)


def _axes(ax, projection=None):
    if ax is not None:
        return ax
    figure = plt.figure(figsize=(7, 4.5))
    return figure.add_subplot(projection=projection)


def plot_joint_quantity(
    spline: JointSpline,
    quantity: str,
    *,
    limit: float | None = None,
    ax=None,
    title: str | None = None,
    num: int = 801,
):
    """Return Axes of one joint quantity against time, s; ``limit`` drawn dashed at ±limit.

    ``quantity`` is "position" (shown in degrees), "velocity" (rad/s) or
    "acceleration" (rad/s²). Segment boundaries are dotted verticals.
    """
    key, ylabel, _ = _QUANTITIES[quantity]
    ax = _axes(ax)
    samples = spline.sample(num)
    values = samples[key]
    if quantity == "position":
        values = np.degrees(values)
    for joint in range(values.shape[1]):
        ax.plot(
            samples["time_s"],
            values[:, joint],
            color=JOINT_COLOURS[joint],
            label=f"joint {joint + 1}",
        )
    if limit is not None:
        for sign in (1.0, -1.0):
            ax.axhline(
                sign * limit,
                color="tab:red",
                linestyle="--",
                linewidth=1.0,
                label=f"limit ±{limit:g}" if sign > 0 else None,
            )
    for boundary in spline.breakpoints_s[1:-1]:
        ax.axvline(boundary, color="0.6", linestyle=":", linewidth=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if title:
        ax.set_title(title)
    return ax


def _joint_figure(problem: SegmentTimeProblem, times_s, title: str, path: Path) -> None:
    spline = problem.spline(times_s)
    limits = problem.limits
    figure, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    _fixed_layout(figure, left=0.1, right=0.97, bottom=0.06, top=0.9, hspace=0.22)
    panels = (
        ("position", "joint angle (Fig. 6)", None),
        ("velocity", "joint velocity (Fig. 7)", limits.max_velocity_rad_s),
        ("acceleration", "joint acceleration (Fig. 8)", limits.max_acceleration_rad_s2),
    )
    for ax, (quantity, panel_title, limit) in zip(axes, panels, strict=True):
        plot_joint_quantity(
            spline,
            quantity,
            ax=ax,
            title=panel_title,
            limit=None if limit is None else float(np.max(limit)),
        )
    axes[0].set_xlabel("")
    axes[1].set_xlabel("")
    times = ", ".join(f"{t:.4f}" for t in np.asarray(times_s))
    figure.suptitle(f"{title}\nt = ({times}) s, total {np.sum(times_s):.4f} s")
    figure.savefig(path, dpi=120)
    plt.close(figure)


def _cartesian_samples(problem: SegmentTimeProblem, spline: JointSpline, num: int = 801):
    samples = spline.sample(num)
    points = forward_kinematics(samples["position_rad"], problem.geometry)
    velocity = cartesian_velocity(
        samples["position_rad"], samples["velocity_rad_s"], problem.geometry, points_mm=points
    )
    return samples["time_s"], points, np.linalg.norm(velocity, axis=1)


def plot_cartesian_path(paths, *, key_points_mm=None, ax=None, title=None, mark_peak=True):
    """Return 3-D Axes of Cartesian paths; ``paths`` is a list of (label, points (M, 3) mm).

    With ``mark_peak`` the highest point (max z, the obstacle-avoidance height) of
    each path is marked and labelled.
    """
    ax = _axes(ax, projection="3d")
    for index, (label, points) in enumerate(paths):
        colour = f"C{index}"
        ax.plot(points[:, 0], points[:, 1], points[:, 2], color=colour, label=label)
        if mark_peak:
            top = int(np.argmax(points[:, 2]))
            ax.scatter(
                *points[top],
                color=colour,
                marker="^",
                s=50,
                label=f"{label}: max z = {points[top, 2]:.1f} mm",
            )
    if key_points_mm is not None:
        key = np.asarray(key_points_mm)
        ax.scatter(key[:, 0], key[:, 1], key[:, 2], color="k", s=18, label="key points")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.legend(fontsize=7, loc="upper left")
    if title:
        ax.set_title(title)
    return ax


def plot_cartesian_speed(curves, *, ax=None, title=None):
    """Return Axes of effector speed (m/s) against time (s); ``curves``: (label, t, speed mm/s)."""
    ax = _axes(ax)
    for label, time_s, speed_mm_s in curves:
        ax.plot(time_s, speed_mm_s / 1000.0, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("effector speed (m/s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return ax


def convergence_bands(histories: list[dict]) -> dict[str, np.ndarray]:
    """Return per-iteration quantiles over seeds of the best *feasible* total time, s.

    An iteration whose best is still infeasible counts as +inf, so a band is
    drawn only where enough seeds have a feasible best; ``inverted_cdf`` picks
    order statistics instead of interpolating towards inf.
    """
    length = min(len(h["best_fitness"]) for h in histories)
    fitness = np.array([h["best_fitness"][:length] for h in histories], dtype=float)
    violation = np.array(
        [h.get("best_violation", np.zeros(length))[:length] for h in histories], dtype=float
    )
    fitness = np.where(violation > 0.0, np.inf, fitness)
    quantiles = np.quantile(fitness, [0.0, 0.25, 0.5, 0.75, 1.0], axis=0, method="inverted_cdf")
    quantiles = np.where(np.isfinite(quantiles), quantiles, np.nan)
    return dict(zip(("min", "q25", "median", "q75", "max"), quantiles, strict=True)) | {
        "iteration": np.arange(length)
    }


def plot_convergence(histories: list[dict], *, label: str, ax=None, colour=None):
    """Return Axes of best feasible total time (s) vs iteration: median, IQR and min–max bands."""
    ax = _axes(ax)
    bands = convergence_bands(histories)
    it = bands["iteration"]
    line = ax.plot(
        it, bands["median"], color=colour, label=f"{label}: median of {len(histories)} seeds"
    )[0]
    colour = line.get_color()
    ax.fill_between(it, bands["q25"], bands["q75"], color=colour, alpha=0.3, label=f"{label}: IQR")
    ax.fill_between(
        it, bands["min"], bands["max"], color=colour, alpha=0.12, label=f"{label}: min–max"
    )
    ax.set_xlabel("iteration")
    ax.set_ylabel("best feasible total time (s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def plot_solver_boxes(
    runs, column: str, *, ax=None, ylabel: str, log: bool = False, labels: dict | None = None
):
    """Return Axes of a box per solver of ``column`` over seeds, seeds as points (× infeasible).

    ``labels`` maps the runs.csv solver names to display labels (default: the names).
    """
    labels = labels or {}
    ax = _axes(ax)
    solvers = list(dict.fromkeys(runs["solver"]))
    data = [
        runs.loc[runs["solver"] == s, column].astype(float).dropna().to_numpy() for s in solvers
    ]
    ax.boxplot(data, showfliers=False)
    ax.set_xticks(range(1, len(solvers) + 1), [labels.get(s, s) for s in solvers])
    rng = np.random.default_rng(0)  # jitter only, fixed so the figure is reproducible
    for index, solver in enumerate(solvers, start=1):
        group = runs[runs["solver"] == solver]
        jitter = index + rng.uniform(-0.12, 0.12, len(group))
        feasible = group["feasible"].to_numpy(bool)
        values = group[column].astype(float).to_numpy()
        ax.scatter(
            jitter[feasible],
            values[feasible],
            s=10,
            color="tab:green",
            alpha=0.7,
            label="feasible run" if index == 1 else None,
        )
        if np.any(~feasible):
            ax.scatter(
                jitter[~feasible],
                values[~feasible],
                s=18,
                color="tab:red",
                marker="x",
                label="infeasible run",
            )
    if log:
        ax.set_yscale("log")
    ax.set_ylabel(ylabel)
    ax.grid(True, axis="y", alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    ax.legend(unique.values(), unique.keys(), fontsize=8)
    return ax


def _best_times(case_runs, n: int) -> np.ndarray | None:
    """The certified best spline answer's times (rows without t_k are motions of their own)."""
    columns = [f"t_{k + 1}" for k in range(n)]
    feasible = case_runs[case_runs["feasible"]].dropna(subset=columns)
    if feasible.empty:
        return None
    best = feasible.sort_values(["total_time_s", "seed"], kind="stable").iloc[0]
    return best[columns].to_numpy(float)


def _case_plots(config: ExperimentConfig, case: Case, case_runs, histories, folder: Path):
    """Every figure of one case, each from its own named step."""
    problem = config.problem(case)
    label = f"case {case.id}"
    labels = {solver.name: solver.label for solver in config.solvers}
    equal = np.full(problem.n_segments, paper.EXAMPLE_SEGMENT_TIME_S)
    _joint_figure(
        problem,
        equal,
        f"{label}: every segment {equal[0]:g} s (Section 3.2)",
        folder / "fig06-08_joints_equal_0.5s.png",
    )
    best = _best_times(case_runs, problem.n_segments)
    if best is not None:
        _joint_figure(
            problem,
            best,
            f"{label}: certified best times",
            folder / "fig06-08_joints_optimised.png",
        )
        _before_after_figure(problem, best, label, folder)
    if paper.is_paper_task(problem.key_points_mm):
        _path_434_figure(problem, equal, label, folder)
    _convergence_figure(config, case, case_runs, histories, labels, label, folder)
    _solvers_figure(problem, case_runs, labels, label, folder)
    _methods_figure(problem, case_runs, histories, labels, label, folder)


def _best_motions(problem, case_runs, histories) -> dict:
    """{solver label: certified best motion}: splines from t_k, other motions from histories."""
    columns = [f"t_{k + 1}" for k in range(problem.n_segments)]
    motions = {}
    for solver, group in case_runs[case_runs["feasible"]].groupby("solver", sort=False):
        best = group.sort_values(["total_time_s", "seed"], kind="stable").iloc[0]
        times = best[columns].to_numpy(float)
        if np.all(np.isfinite(times)):
            motions[solver] = problem.spline(times)
            continue
        history = histories.get((best["case"], solver, int(best["seed"])), {})
        if "motion_breakpoints_s" in history:
            motions[solver] = PiecewisePolynomial(
                history["motion_breakpoints_s"], history["motion_coefficients"]
            )
    return motions


def _methods_figure(problem, case_runs, histories, labels, label: str, folder: Path) -> None:
    """Joint velocity of every method's certified best motion on shared axes, limits dashed.

    Drawn only where some answer is a motion of its own (the OCP bound, a retimed path, a
    stop-and-go plan): for spline answers alone the joint figures above say it all.
    """
    motions = _best_motions(problem, case_runs, histories)
    if all(isinstance(m, JointSpline) for m in motions.values()):
        return
    joints = problem.knots_rad.shape[1]
    figure, axes = plt.subplots(joints, 1, figsize=(9, 2.6 * joints), sharex=True)
    _fixed_layout(figure, left=0.09, right=0.98, bottom=0.07, top=0.93, hspace=0.12)
    limit = float(np.max(problem.limits.max_velocity_rad_s))
    for index, (solver, motion) in enumerate(motions.items()):
        samples = motion.sample(801)
        name = f"{labels.get(solver, solver)} ({motion.duration_s:.4f} s)"
        for joint, ax in enumerate(axes):
            velocity = samples["velocity_rad_s"][:, joint]
            ax.plot(samples["time_s"], velocity, color=f"C{index}", linewidth=1.2, label=name)
    for joint, ax in enumerate(axes):
        for sign in (1.0, -1.0):
            ax.axhline(sign * limit, color="k", linestyle="--", linewidth=0.8)
        ax.set_ylabel(f"joint {joint + 1} (rad/s)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("time (s)")
    figure.suptitle(f"{label}: joint velocity of each method's certified best motion")
    figure.savefig(folder / "methods_joint_velocity.png", dpi=120)
    plt.close(figure)


def _path_434_figure(problem, equal, label: str, folder: Path) -> None:
    """Fig. 9: the paper's 4-3-4 path (without h4) against its 4-3-3-4, 0.5 s per segment."""
    keep = list(paper.PATH_434_POINT_INDICES)
    baseline = SegmentTimeProblem(
        problem.key_points_mm[keep], problem.limits, problem.time_bounds_s, (4, 3, 4),
        problem.geometry,
    )  # fmt: skip
    _, path_434, _ = _cartesian_samples(baseline, baseline.spline(np.full(3, 0.5)))
    _, path_4334, _ = _cartesian_samples(problem, problem.spline(equal))
    figure = plt.figure(figsize=(8, 6.5))
    _fixed_layout(figure, left=0.02, right=0.98, bottom=0.03, top=0.93)
    ax = figure.add_subplot(projection="3d")
    plot_cartesian_path(
        [("4–3–4 (h0, h1, h2, h3)", path_434), ("4–3–3–4 (with h4)", path_4334)],
        key_points_mm=problem.key_points_mm,
        ax=ax,
        title=f"{label}: Cartesian path, 0.5 s per segment (Fig. 9; paper: 4–3–4 "
        f"peaks near {paper.REPORTED_434_PEAK_HEIGHT_MM:g} mm)",
    )
    figure.savefig(folder / "fig09_path_434_vs_4334.png", dpi=120)
    plt.close(figure)


def _convergence_figure(config, case, case_runs, histories, labels, label: str, folder: Path):
    """Fig. 10: best-so-far per iteration of every solver that records one."""
    iterative = [s.name for s in config.solvers if s.spec.convergence_key == "best_fitness"]
    groups = {
        solver: [
            histories[k]
            for k in sorted(histories)
            if k[0] == case.id and k[1] == solver and "best_fitness" in histories[k]
        ]
        for solver in iterative
    }
    groups = {s: h for s, h in groups.items() if h}
    if not groups:
        return
    figure, ax = plt.subplots(figsize=(8, 5))
    _fixed_layout(figure, left=0.1, right=0.97, bottom=0.1, top=0.93)
    for index, (solver, group) in enumerate(groups.items()):
        plot_convergence(group, label=labels[solver], ax=ax, colour=f"C{index}")
    feasible_best = case_runs.loc[case_runs["feasible"], "total_time_s"]
    if len(feasible_best):
        ax.axhline(
            float(feasible_best.min()),
            color="k",
            linestyle="--",
            linewidth=1.0,
            label=f"best certified (all solvers) {feasible_best.min():.5f} s",
        )
        ax.legend(fontsize=8)
    ax.set_title(f"{label}: PSO convergence (Fig. 10); infeasible bests are not drawn")
    figure.savefig(folder / "fig10_convergence.png", dpi=120)
    plt.close(figure)


def _before_after_figure(problem, best, label: str, folder: Path) -> None:
    """Fig. 11: path and effector speed at 0.1 s per segment and at the optimised times."""
    before = np.full(problem.n_segments, paper.BASELINE_SEGMENT_TIME_S)
    t_before, path_before, speed_before = _cartesian_samples(problem, problem.spline(before))
    t_after, path_after, speed_after = _cartesian_samples(problem, problem.spline(best))
    figure = plt.figure(figsize=(12, 5))
    _fixed_layout(figure, left=0.01, right=0.98, bottom=0.1, top=0.89, wspace=0.1)
    ax3d = figure.add_subplot(1, 2, 1, projection="3d")
    plot_cartesian_path(
        [
            (f"before: t_i = 0.1 s (total {before.sum():.4f} s)", path_before),
            (f"after: optimised (total {best.sum():.4f} s)", path_after),
        ],
        key_points_mm=problem.key_points_mm,
        ax=ax3d,
        mark_peak=False,
        title="path (a joint-space spline: its shape shifts a little with the times)",
    )
    plot_cartesian_speed(
        [
            ("before: t_i = 0.1 s", t_before, speed_before),
            ("after: optimised", t_after, speed_after),
        ],
        ax=figure.add_subplot(1, 2, 2),
        title="effector speed",
    )
    figure.suptitle(f"{label}: before and after optimisation (Fig. 11)")
    figure.savefig(folder / "fig11_path_before_after.png", dpi=120)
    plt.close(figure)


def _solvers_figure(problem, case_runs, labels, label: str, folder: Path) -> None:
    """Total time and wall time per solver, the paper's best row marked on its task."""
    figure, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    _fixed_layout(figure, left=0.07, right=0.98, bottom=0.1, top=0.87, wspace=0.22)
    plot_solver_boxes(case_runs, "total_time_s", ax=axes[0], ylabel="total time (s)", labels=labels)
    axes[0].set_title("total motion time per solver")
    if paper.is_paper_task(problem.key_points_mm):
        times, printed = paper.TABLE3[0]
        feasible = problem.evaluate(np.array([times])).check.feasible[0]
        axes[0].axhline(
            printed,
            color="tab:purple",
            linestyle="--",
            linewidth=1.0,
            label=f"paper's best {printed:.4f} s ({'feasible' if feasible else 'infeasible here'})",
        )
        axes[0].legend(fontsize=8)
    plot_solver_boxes(
        case_runs, "wall_time_s", ax=axes[1], ylabel="wall time per run (s)", log=True,
        labels=labels,
    )  # fmt: skip
    axes[1].set_title("solver runtime per run")
    figure.suptitle(f"{label}: {len(case_runs)} runs")
    figure.savefig(folder / "solvers_time_and_runtime.png", dpi=120)
    plt.close(figure)


def _plot_case(task) -> None:
    """Worker task: one case's figures (independent of every other case's)."""
    _case_plots(*task)


def write_plots(config: ExperimentConfig, out_dir: str | Path, *, jobs: int = 1) -> list[Path]:
    """Write every figure into ``out_dir/plots`` (``plots/<case>/`` for several cases).

    ``jobs`` > 1 draws the cases on that many worker processes (the same files).
    """
    from .tables import load_runs
    from .workers import completed, effective_jobs, worker_pool

    out_dir = Path(out_dir)
    runs = load_runs(out_dir)
    histories = read_histories(out_dir / HISTORIES_FILE)
    cases = config.cases
    folders = [out_dir / "plots" / (case.id if len(cases) > 1 else "") for case in cases]
    tasks = []
    for case, folder in zip(cases, folders, strict=True):
        folder.mkdir(parents=True, exist_ok=True)
        case_histories = {k: h for k, h in histories.items() if k[0] == case.id}
        tasks.append((config, case, runs[runs["case"] == case.id], case_histories, folder))
    n_jobs = effective_jobs(jobs, len(tasks), what="cases to plot")
    with worker_pool(n_jobs, plotting=True) as pool:
        for _ in completed(pool, _plot_case, tasks):
            pass
    logger.info("plots written to %s", out_dir / "plots")
    return [path for folder in folders for path in sorted(folder.glob("*.png"))]
