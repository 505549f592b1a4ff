"""The paper's joint-space spline through the knots (4-3-3-4 and kin), fitted from A(t) a = b."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..check.peaks import SplinePeaks, exact_peaks
from ..errors import DeltaOCPError
from .family import spline_family
from .piecewise import PiecewisePolynomial
from .spline_system import DEFAULT_DEGREES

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


@dataclass(frozen=True, kw_only=True)
class JointSpline(PiecewisePolynomial):
    """A C2 piecewise polynomial through joint-space knots: one producer of the currency.

    Its pieces are the segments, every breakpoint is a key point, and the normalised
    coefficients (n, D + 1, J) are those of A(t) a = b.

    Attributes (beyond :class:`PiecewisePolynomial`)
    ----------
    knots_rad : ndarray (n + 1, J)
    degrees : tuple of int (n,)
    """

    knots_rad: np.ndarray
    degrees: tuple[int, ...]

    @property
    def segment_times_s(self) -> np.ndarray:
        """Duration of each segment, shape (n,), s."""
        return self.durations_s

    def peaks(self) -> SplinePeaks:
        """Exact per-segment, per-joint maxima of |q'|, |q''|, |q'''|, shape (n, J) each."""
        return exact_peaks(self.coefficients[None], self.segment_times_s[None]).squeeze()

    def local_coefficients(self) -> list[np.ndarray]:
        """Per segment, the paper's a_jkm in local time tau (s): list of (d_k + 1, J) arrays.

        ``q_k(tau) = sum_m a[m] tau**m`` for tau in [0, t_k], lowest power first.
        """
        out = []
        for k, degree in enumerate(self.degrees):
            powers = self.segment_times_s[k] ** -np.arange(degree + 1.0)
            out.append(self.coefficients[k, : degree + 1] * powers[:, None])
        return out


def fit_spline(knots_rad, segment_times_s, degrees=DEFAULT_DEGREES, free=None) -> JointSpline:
    """Return the spline through ``knots_rad`` (n + 1, J) with segment durations (n,) s.

    Zero velocity and acceleration at both ends, C2 at interior knots. ``degrees`` is
    any family of :mod:`delta_ocp.trajectory.family`: square ones (4-3-3-4, 4-3-4,
    3-5-3) are fully determined; richer ones (4-4-4-4, ...) take their null-space
    coordinates ``free`` (n_free, J) (None: the minimum-norm member).
    """
    family = spline_family(degrees)
    knots = _validate_knots(knots_rad, family.n_segments)
    times = validate_segment_times(segment_times_s, family.n_segments)
    if times.shape[0] != 1:
        raise DeltaOCPError("fit_spline takes one time vector; use solve_coefficients for a batch")
    batch_free = None if free is None else np.asarray(free, dtype=float)[None]
    coefficients = family.coefficients(times, knots, batch_free)[0]
    for array in (knots, coefficients):
        array.setflags(write=False)
    return JointSpline(
        breakpoints_s=np.concatenate([[0.0], np.cumsum(times[0])]),
        coefficients=coefficients,
        key_point_breaks=tuple(range(family.n_segments + 1)),
        knots_rad=knots,
        degrees=family.degrees,
    )
