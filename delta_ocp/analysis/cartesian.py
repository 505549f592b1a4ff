"""Cartesian metrics of a joint motion, by densely sampled forward kinematics.

The joint limits are judged exactly by the certificate; these Cartesian quantities are
not polynomial in time (forward kinematics is not), so they are measured on a dense
sample: every :data:`SAMPLE_PERIOD_S` (0.1 ms, i.e. 10 kHz, at least
:data:`MIN_SAMPLES` points) plus every breakpoint. For a 0.25 s motion that is 2,500
points; the effector moves at most a few mm/ms, so a sampled extreme is within
~1e-3 mm of the true one (the error of a sampled maximum is second order in the step).

- ``peak_height_mm``: the largest height above the pick point along the lift
  direction u = (key point 1 - key point 0) / |...|, i.e. max (p - p_pick) . u.
- ``gate_deviation_mm``: the largest distance from the gate polyline through the key
  points in path order (pick -> lift -> [mid] -> lift -> place).
- ``path_length_mm``: the sum of the chords between consecutive samples.
- ``peak_speed_mm_s``: the largest |J(q) q'| over the samples (J the analytic Jacobian).
- ``clearance_margin_mm``: for a :class:`~delta_ocp.tasks.clearance.ClearancePlane`,
  the least signed distance to the plane over the pieces it covers (NaN without one).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from ..robot.kinematics import cartesian_velocity, forward_kinematics

__all__ = [
    "MIN_SAMPLES",
    "SAMPLE_PERIOD_S",
    "CartesianMetrics",
    "cartesian_metrics",
    "distance_to_polyline_mm",
    "sample_times_s",
]

#: Sampling period of the Cartesian metrics, s (10 kHz).
SAMPLE_PERIOD_S = 1e-4
#: Fewest samples over a motion, whatever its duration.
MIN_SAMPLES = 2001


@dataclass(frozen=True)
class CartesianMetrics:
    """Sampled Cartesian metrics of one motion (mm, mm/s); see the module doc."""

    peak_height_mm: float
    gate_deviation_mm: float
    path_length_mm: float
    peak_speed_mm_s: float
    clearance_margin_mm: float
    n_samples: int


def sample_times_s(trajectory) -> np.ndarray:
    """Uniform times every SAMPLE_PERIOD_S (at least MIN_SAMPLES) plus every breakpoint."""
    duration = trajectory.duration_s
    count = max(MIN_SAMPLES, int(np.ceil(duration / SAMPLE_PERIOD_S)) + 1)
    times = np.linspace(0.0, duration, count)
    return np.unique(np.concatenate([times, trajectory.breakpoints_s]))


def distance_to_polyline_mm(points_mm, vertices_mm) -> np.ndarray:
    """Distance of each point (N, 3) to the polyline through ``vertices_mm`` (V, 3), (N,).

    One edge at a time on the points' coordinate columns: a few vector operations of
    length N per edge instead of (N, E, 3) temporaries (8x faster on a run's samples).
    """
    x, y, z = np.asarray(points_mm, dtype=float).T
    vertices = np.asarray(vertices_mm, dtype=float)
    nearest_sq = np.full(x.shape, np.inf)
    for (x0, y0, z0), (x1, y1, z1) in pairwise(vertices):
        ex, ey, ez = x1 - x0, y1 - y0, z1 - z0
        length_sq = ex * ex + ey * ey + ez * ez
        along = ((x - x0) * ex + (y - y0) * ey + (z - z0) * ez) / (length_sq or 1.0)
        along = np.clip(along, 0.0, 1.0)  # the foot of the perpendicular, kept on the edge
        dx, dy, dz = x - (x0 + along * ex), y - (y0 + along * ey), z - (z0 + along * ez)
        np.minimum(nearest_sq, dx * dx + dy * dy + dz * dz, out=nearest_sq)
    return np.sqrt(nearest_sq)


def _clearance_margin(trajectory, times, points, clearance, n_key_points) -> float:
    """Least signed distance over the covered pieces; NaN if unknown where they are."""
    if clearance is None:
        return float("nan")
    breaks = trajectory.key_point_breaks
    if breaks is None and n_key_points == 2:
        breaks = (0, trajectory.n_pieces)
    if breaks is None or len(breaks) != n_key_points:
        return float("nan")
    span = clearance.segments(n_key_points - 1)
    start = trajectory.breakpoints_s[breaks[span.start]]
    stop = trajectory.breakpoints_s[breaks[span.stop]]
    inside = (times >= start) & (times <= stop)
    return float(np.min(clearance.signed_distance_mm(points[inside])))


def cartesian_metrics(trajectory, key_points_mm, geometry, clearance=None) -> CartesianMetrics:
    """Return the sampled :class:`CartesianMetrics` of a joint ``trajectory``.

    ``key_points_mm`` (n + 1, 3) give the lift direction (first two points) and the gate
    polyline; ``clearance`` is an optional ClearancePlane.
    """
    key_points = np.asarray(key_points_mm, dtype=float)
    times = sample_times_s(trajectory)
    angles = trajectory.position(times)
    points = forward_kinematics(angles, geometry)
    lift = key_points[1] - key_points[0]
    lift = lift / np.linalg.norm(lift)
    heights = (points - key_points[0]) @ lift
    deviation = distance_to_polyline_mm(points, key_points)
    velocity = cartesian_velocity(angles, trajectory.velocity(times), geometry, points_mm=points)
    chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return CartesianMetrics(
        peak_height_mm=float(np.max(heights)),
        gate_deviation_mm=float(np.max(deviation)),
        path_length_mm=float(np.sum(chords)),
        peak_speed_mm_s=float(np.max(np.linalg.norm(velocity, axis=1))),
        clearance_margin_mm=_clearance_margin(
            trajectory, times, points, clearance, key_points.shape[0]
        ),
        n_samples=int(times.size),
    )
