"""The sweep's four figures: performance profiles, wall-time ECDFs, gap and feasible rate
against the number of segments. Reads only the report's tables (:mod:`.profiles`)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from .profiles import TAUS, performance_profile

__all__ = ["write_sweep_plots"]


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _profile_figure(config, runs, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for solver in config.solvers:
        if solver.solver == "ocp":  # a bound on every spline, not a competitor in the profile
            continue
        ratios = runs.loc[runs["solver"] == solver.name, "ratio"].to_numpy()
        ax.step(TAUS, performance_profile(ratios), where="post", label=solver.label)
    ax.set_xlabel("τ (time within τ × the best certified time of the task)")
    ax.set_ylabel("share of runs ρ(τ)")
    ax.set_ylim(0.0, 1.02)
    ax.set_xlim(TAUS[0], TAUS[-1])
    ax.set_title("Performance profiles (failures count as never)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    _save(fig, path)


def _wall_ecdf_figure(config, runs, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for solver in config.solvers:
        wall = np.sort(runs.loc[runs["solver"] == solver.name, "wall_time_s"].dropna().to_numpy())
        if wall.size:
            ax.step(wall, np.arange(1, wall.size + 1) / wall.size, where="post", label=solver.label)
    ax.set_xscale("log")
    ax.set_xlabel("wall time per run (s, log scale)")
    ax.set_ylabel("share of runs")
    ax.set_title("ECDF of wall time")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="lower right")
    _save(fig, path)


def _by_segments_figure(
    config, by_segments, column: str, ylabel: str, title: str, path: Path, *, ylim=None
):
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    markers = "osD^vx+*"
    for index, solver in enumerate(config.solvers):
        part = by_segments[by_segments["solver"] == solver.name]
        ax.plot(  # distinct markers and widths: coinciding curves stay visible
            part["n_segments"],
            part[column],
            marker=markers[index % len(markers)],
            ms=7 - index,
            lw=2.5 - 0.4 * index,
            label=solver.label,
        )
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.set_xlabel("number of segments")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


def write_sweep_plots(config, runs, by_segments, folder: Path) -> list[Path]:
    """Write the four figures into ``folder``; return their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = [
        folder / name
        for name in (
            "performance_profile.png",
            "wall_time_ecdf.png",
            "gap_vs_segments.png",
            "feasible_rate_vs_segments.png",
        )
    ]
    _profile_figure(config, runs, paths[0])
    _wall_ecdf_figure(config, runs, paths[1])
    _by_segments_figure(
        config,
        by_segments,
        "gap_median_pct",
        "median gap to the best (%)",
        "Median gap of certified runs against the number of segments",
        paths[2],
    )
    _by_segments_figure(
        config,
        by_segments,
        "certified_rate",
        "certified-feasible rate",
        "Certified-feasible rate against the number of segments",
        paths[3],
        ylim=(0.0, 1.05),
    )
    return paths
