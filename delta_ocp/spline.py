"""Fitted joint-space splines: evaluation, sampling and exact peaks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import DeltaOCPError
from .peaks import SplinePeaks, critical_points, derivative, exact_peaks, horner
from .spline_system import DEFAULT_DEGREES, solve_coefficients, spline_structure

__all__ = ["JointSpline", "fit_spline", "validate_segment_times"]


def validate_segment_times(segment_times_s, n_segments: int) -> np.ndarray:
    """Return the times as a float array of shape (B, n); raise naming the bad value."""
    times = np.atleast_2d(np.asarray(segment_times_s, dtype=float))
    if times.ndim != 2 or times.shape[1] != n_segments:
        raise DeltaOCPError(
            f"segment_times_s must have shape ({n_segments},) or (B, {n_segments}), "
            f"got {np.shape(segment_times_s)}"
        )
    bad = ~(np.isfinite(times) & (times > 0.0))
    if np.any(bad):
        row, col = np.argwhere(bad)[0]
        raise DeltaOCPError(
            f"segment_times_s[{col}] must be finite and > 0, got {times[row, col]!r}"
        )
    return times


def _validate_knots(knots_rad, n_segments: int) -> np.ndarray:
    knots = np.asarray(knots_rad, dtype=float)
    if knots.ndim != 2 or knots.shape[0] != n_segments + 1:
        raise DeltaOCPError(
            f"knots_rad must have shape ({n_segments + 1}, J) for {n_segments} segments, "
            f"got {knots.shape}"
        )
    if not np.all(np.isfinite(knots)):
        raise DeltaOCPError("knots_rad contains NaN or inf")
    return knots


@dataclass(frozen=True)
class JointSpline:
    """A C2 piecewise polynomial through joint-space knots, read-only.

    Attributes
    ----------
    knots_rad : ndarray (n + 1, J)
    segment_times_s : ndarray (n,)
    degrees : tuple of int (n,)
    coefficients : ndarray (n, D + 1, J), normalised: segment k is
        ``sum_m coefficients[k, m] * s**m`` with s = (t - t_start_k) / t_k in [0, 1].
    """

    knots_rad: np.ndarray
    segment_times_s: np.ndarray
    degrees: tuple[int, ...]
    coefficients: np.ndarray

    @property
    def duration_s(self) -> float:
        """Total time of the motion, s."""
        return float(np.sum(self.segment_times_s))

    @property
    def breakpoints_s(self) -> np.ndarray:
        """Segment start times and the end time, shape (n + 1,), s."""
        return np.concatenate([[0.0], np.cumsum(self.segment_times_s)])

    def evaluate(self, times_s, order: int = 0) -> np.ndarray:
        """Return d^order q/dt^order at ``times_s`` (M,), shape (M, J) (rad/s^order).

        Times outside [0, duration] are an error; each knot belongs to the segment
        that starts there (both sides agree up to acceleration).
        """
        if order not in (0, 1, 2, 3, 4):
            raise DeltaOCPError(f"order must be 0..4, got {order!r}")
        t = np.atleast_1d(np.asarray(times_s, dtype=float))
        tolerance = 1e-12 * max(1.0, self.duration_s)
        if (
            np.any(~np.isfinite(t))
            or np.any(t < -tolerance)
            or np.any(t > self.duration_s + tolerance)
        ):
            raise DeltaOCPError(
                f"times_s must lie in [0, {self.duration_s:g}] s, got range "
                f"[{np.min(t):g}, {np.max(t):g}]"
            )
        breaks = self.breakpoints_s
        segment = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(self.degrees) - 1)
        durations = self.segment_times_s[segment]
        s = np.clip((t - breaks[segment]) / durations, 0.0, 1.0)
        coeffs = np.swapaxes(self.coefficients, -1, -2)[segment]  # (M, J, D+1)
        values = horner(derivative(coeffs, order) if order else coeffs, s[:, None, None])[..., 0]
        return values / durations[:, None] ** order

    def position(self, times_s) -> np.ndarray:
        """Joint angles at ``times_s``, shape (M, J), rad."""
        return self.evaluate(times_s, 0)

    def velocity(self, times_s) -> np.ndarray:
        """Joint rates at ``times_s``, shape (M, J), rad/s."""
        return self.evaluate(times_s, 1)

    def acceleration(self, times_s) -> np.ndarray:
        """Joint accelerations at ``times_s``, shape (M, J), rad/s^2."""
        return self.evaluate(times_s, 2)

    def jerk(self, times_s) -> np.ndarray:
        """Joint jerks at ``times_s``, shape (M, J), rad/s^3."""
        return self.evaluate(times_s, 3)

    def sample(self, num: int = 501) -> dict[str, np.ndarray]:
        """Return ``num`` evenly spaced samples: time_s (M,), position_rad..jerk_rad_s3 (M, J)."""
        if num < 2:
            raise DeltaOCPError(f"num must be >= 2, got {num!r}")
        t = np.linspace(0.0, self.duration_s, num)
        return {
            "time_s": t,
            "position_rad": self.position(t),
            "velocity_rad_s": self.velocity(t),
            "acceleration_rad_s2": self.acceleration(t),
            "jerk_rad_s3": self.jerk(t),
        }

    def peaks(self) -> SplinePeaks:
        """Exact per-segment, per-joint maxima of |q'|, |q''|, |q'''|, shape (n, J) each."""
        return exact_peaks(self.coefficients[None], self.segment_times_s[None]).squeeze()

    def angle_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact (min, max) joint angle over the whole motion, each shape (J,), rad.

        From the end points and the real roots of q' in every segment, no sampling: the
        knots lie in the joint range, but a polynomial can overshoot between them.
        """
        coeffs = np.swapaxes(self.coefficients, -1, -2)  # (n, J, D + 1)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            candidates = critical_points(derivative(coeffs))
        values = horner(coeffs, candidates)  # (n, J, K)
        return values.min(axis=(0, 2)), values.max(axis=(0, 2))

    def local_coefficients(self) -> list[np.ndarray]:
        """Per segment, the paper's a_jkm in local time tau (s): list of (d_k + 1, J) arrays.

        ``q_k(tau) = sum_m a[m] tau**m`` for tau in [0, t_k], lowest power first.
        """
        out = []
        for k, degree in enumerate(self.degrees):
            powers = self.segment_times_s[k] ** -np.arange(degree + 1.0)
            out.append(self.coefficients[k, : degree + 1] * powers[:, None])
        return out


def fit_spline(knots_rad, segment_times_s, degrees=DEFAULT_DEGREES) -> JointSpline:
    """Return the spline through ``knots_rad`` (n + 1, J) with segment durations (n,) s.

    Zero velocity and acceleration at both ends, C2 at interior knots; ``degrees``
    is any sequence whose unknowns equal those conditions (4-3-3-4, 4-3-4, 3-5-3...).
    """
    structure = spline_structure(tuple(degrees))
    knots = _validate_knots(knots_rad, structure.n_segments)
    times = validate_segment_times(segment_times_s, structure.n_segments)
    if times.shape[0] != 1:
        raise DeltaOCPError("fit_spline takes one time vector; use solve_coefficients for a batch")
    coefficients = solve_coefficients(times, knots, structure.degrees)[0]
    for array in (knots, coefficients):
        array.setflags(write=False)
    segment_times = times[0].copy()
    segment_times.setflags(write=False)
    return JointSpline(knots, segment_times, structure.degrees, coefficients)
