"""One planned motion as a figure: joint angle, velocity, acceleration, jerk, with limits.

Drawn for ``delta-ocp plan --trajectory DIR --plots`` (``DIR/<case>.png``). The curves are
dense samples, for the eye; the verdict is the certificate's, printed beside it. The
limits (and the joint range on the angle panel) are dashed red, the key points' times
dotted grey.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["SAMPLES", "motion_figure", "write_motion_png"]

#: Samples per curve: smooth at the figure's width, cheap to draw.
SAMPLES = 2001
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")
_PANELS = (
    (0, "angle (deg)"),
    (1, "velocity (rad/s)"),
    (2, "acceleration (rad/s²)"),
    (3, "jerk (rad/s³)"),
)


def motion_figure(problem, trajectory, title: str):
    """Return the matplotlib Figure of ``trajectory`` (a PiecewisePolynomial) for ``problem``."""
    import matplotlib.pyplot as plt

    start, end = (float(t) for t in trajectory.breakpoints_s[[0, -1]])
    times = np.linspace(start, end, SAMPLES)
    figure, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    figure.subplots_adjust(left=0.11, right=0.97, bottom=0.05, top=0.93, hspace=0.12)
    for ax, (order, label) in zip(axes, _PANELS, strict=True):
        values = trajectory.evaluate(times, order)
        values = np.degrees(values) if order == 0 else values
        for joint in range(values.shape[1]):
            colour = _COLOURS[joint % len(_COLOURS)]
            ax.plot(times, values[:, joint], color=colour, lw=1.2, label=f"joint {joint + 1}")
        for bound in _bounds(problem, order):
            ax.axhline(bound, color="tab:red", ls="--", lw=1.0)
        for moment in _key_point_times(trajectory):
            ax.axvline(moment, color="0.6", ls=":", lw=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(start, end)
    figure.suptitle(title)
    return figure


def _bounds(problem, order: int) -> list[float]:
    """The dashed lines of a panel: the joint range (degrees) or ± the limit, if any."""
    if order == 0:
        return [float(np.degrees(v)) for v in problem.geometry.joint_limits_rad]
    limit = problem.limits.by_order(order)
    if limit is None:
        return []
    return [float(np.max(limit)), -float(np.max(limit))]


def _key_point_times(trajectory) -> np.ndarray:
    """Times of the interior key points (all breakpoints if the motion does not say)."""
    breaks = trajectory.key_point_breaks
    indices = np.arange(trajectory.breakpoints_s.size) if breaks is None else np.asarray(breaks)
    return trajectory.breakpoints_s[indices[1:-1]]


def write_motion_png(folder: Path, case_id: str, problem, result, title: str) -> Path:
    """Write ``folder/<case_id>.png`` whole (a temp file renamed); return its path."""
    import matplotlib.pyplot as plt

    from .store import replacing

    figure = motion_figure(problem, result.trajectory, title)
    path = folder / f"{case_id}.png"
    try:
        with replacing(path, binary=True) as handle:
            figure.savefig(handle, dpi=110, format="png")
    finally:
        plt.close(figure)
    return path
