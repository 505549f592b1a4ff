"""The one trajectory currency: a piecewise polynomial in time, per joint.

Every solver's answer becomes a :class:`PiecewisePolynomial` and the exact
certificate (:mod:`delta_ocp.check.certificate`) takes nothing else. Piece k
covers [b_k, b_{k+1}] and is stored in its normalised time s = (t - b_k) / h_k in
[0, 1], ``q_k(s) = sum_m c_km s^m``, so that d^r q / dt^r = q_k^(r)(s) / h_k^r.
That storage makes the exact peaks a property of the normalised coefficients
and the durations alone (which is what the time-scaling certificate uses);
producers that think in local time tau = t - b_k (Ruckig's phases, an optimal
control transcription, a retimed path) use :meth:`PiecewisePolynomial.from_local`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import DeltaOCPError
from .polynomial import derivative, horner, polynomial_extremes

__all__ = ["PiecewisePolynomial"]


def _frozen(array) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class PiecewisePolynomial:
    """Joint trajectory q(t) (J joints) as polynomial pieces, read-only.

    Attributes
    ----------
    breakpoints_s : ndarray (P + 1,), strictly increasing, starting at 0
    coefficients : ndarray (P, D + 1, J), normalised per piece, lowest power first
        (pieces of lower degree are zero-padded)
    key_point_breaks : tuple of int, optional
        Indices into ``breakpoints_s`` where the motion must pass the task's key points,
        in order; None if the producer does not say (then only the end points are known).
    """

    breakpoints_s: np.ndarray
    coefficients: np.ndarray
    key_point_breaks: tuple[int, ...] | None = None
    _durations: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        breaks = _frozen(self.breakpoints_s)
        coefficients = _frozen(self.coefficients)
        if breaks.ndim != 1 or breaks.size < 2:
            raise DeltaOCPError(f"breakpoints_s must have shape (P + 1,), got {breaks.shape}")
        if coefficients.ndim != 3 or coefficients.shape[0] != breaks.size - 1:
            raise DeltaOCPError(
                f"coefficients must have shape ({breaks.size - 1}, D + 1, J), "
                f"got {coefficients.shape}"
            )
        durations = np.diff(breaks)
        if not (np.all(np.isfinite(breaks)) and np.all(durations > 0.0)):
            raise DeltaOCPError("breakpoints_s must be finite and strictly increasing")
        if not np.all(np.isfinite(coefficients)):
            raise DeltaOCPError("coefficients contain NaN or inf")
        if self.key_point_breaks is not None:
            indices = tuple(int(i) for i in self.key_point_breaks)
            if any(i < 0 or i >= breaks.size for i in indices) or list(indices) != sorted(indices):
                raise DeltaOCPError(f"key_point_breaks must be increasing indices, got {indices}")
            object.__setattr__(self, "key_point_breaks", indices)
        durations.setflags(write=False)
        object.__setattr__(self, "breakpoints_s", breaks)
        object.__setattr__(self, "coefficients", coefficients)
        object.__setattr__(self, "_durations", durations)

    @classmethod
    def from_local(cls, breakpoints_s, local_coefficients, key_point_breaks=None):
        """Build from per-piece coefficients in local time tau = t - b_k, seconds.

        ``local_coefficients`` is a sequence of P arrays (d_k + 1, J), lowest power
        first: ``q_k(tau) = sum_m a_m tau^m``. They are rescaled to normalised time.
        """
        breaks = np.asarray(breakpoints_s, dtype=float)
        durations = np.diff(breaks)
        pieces = [np.atleast_2d(np.asarray(a, dtype=float)) for a in local_coefficients]
        if len(pieces) != durations.size:
            raise DeltaOCPError(f"{durations.size} pieces expected, got {len(pieces)}")
        size = max(a.shape[0] for a in pieces)
        joints = pieces[0].shape[1]
        coefficients = np.zeros((len(pieces), size, joints))
        for k, (local, h) in enumerate(zip(pieces, durations, strict=True)):
            coefficients[k, : local.shape[0]] = local * (h ** np.arange(local.shape[0]))[:, None]
        return cls(breaks, coefficients, key_point_breaks)

    @property
    def n_pieces(self) -> int:
        """Number of polynomial pieces P."""
        return self.coefficients.shape[0]

    @property
    def n_joints(self) -> int:
        """Number of joints J."""
        return self.coefficients.shape[2]

    @property
    def durations_s(self) -> np.ndarray:
        """Duration of each piece, shape (P,), s (read-only)."""
        return self._durations

    @property
    def duration_s(self) -> float:
        """Total time of the motion, s."""
        return float(self.breakpoints_s[-1] - self.breakpoints_s[0])

    def evaluate(self, times_s, order: int = 0) -> np.ndarray:
        """Return d^order q/dt^order at ``times_s`` (M,), shape (M, J) (rad/s^order).

        Times outside [b_0, b_P] are an error; a breakpoint belongs to the piece that
        starts there (the last one to the last piece).
        """
        if order not in (0, 1, 2, 3, 4):
            raise DeltaOCPError(f"order must be 0..4, got {order!r}")
        t = np.atleast_1d(np.asarray(times_s, dtype=float))
        start, end = self.breakpoints_s[0], self.breakpoints_s[-1]
        tolerance = 1e-12 * max(1.0, abs(end))
        if np.any(~np.isfinite(t)) or np.any(t < start - tolerance) or np.any(t > end + tolerance):
            raise DeltaOCPError(
                f"times_s must lie in [{start:g}, {end:g}] s, got range "
                f"[{np.min(t):g}, {np.max(t):g}]"
            )
        breaks = self.breakpoints_s
        piece = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, self.n_pieces - 1)
        if t.size > self.n_pieces and np.all(piece[1:] >= piece[:-1]):
            return self._evaluate_by_piece(t, piece, order)
        durations = self.durations_s[piece]
        s = np.clip((t - breaks[piece]) / durations, 0.0, 1.0)
        coeffs = np.swapaxes(self.coefficients, -1, -2)[piece]  # (M, J, D+1)
        values = horner(derivative(coeffs, order) if order else coeffs, s[:, None, None])[..., 0]
        return values / durations[:, None] ** order

    def _evaluate_by_piece(self, t: np.ndarray, piece: np.ndarray, order: int) -> np.ndarray:
        """:meth:`evaluate` for times grouped by piece (e.g. sorted samples): each piece's
        polynomial on its slice, without gathering a copy of it per time.

        The same operations on the same numbers as the gathered form, so the same bits.
        """
        coefficients = np.swapaxes(self.coefficients, -1, -2)  # (P, J, D+1)
        if order:
            coefficients = derivative(coefficients, order)
        scale = self.durations_s**order
        bounds = np.searchsorted(piece, np.arange(self.n_pieces + 1))
        values = np.empty((self.n_joints, t.size))  # joints first: contiguous rows
        for k in range(self.n_pieces):
            rows = slice(bounds[k], bounds[k + 1])
            if rows.start == rows.stop:
                continue
            s = np.clip((t[rows] - self.breakpoints_s[k]) / self.durations_s[k], 0.0, 1.0)
            local = coefficients[k]  # (J, D+1)
            value = local[:, -1:] * np.ones_like(s)
            for m in range(local.shape[1] - 2, -1, -1):
                value = value * s + local[:, m : m + 1]
            values[:, rows] = value / scale[k]
        return np.ascontiguousarray(values.T)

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
        t = np.linspace(self.breakpoints_s[0], self.breakpoints_s[-1], num)
        return {
            "time_s": t,
            "position_rad": self.position(t),
            "velocity_rad_s": self.velocity(t),
            "acceleration_rad_s2": self.acceleration(t),
            "jerk_rad_s3": self.jerk(t),
        }

    def angle_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact (min, max) joint angle over the whole motion, each shape (J,), rad.

        From the end points and the real roots of q' in every piece, no sampling: the
        knots may lie in the joint range while a polynomial overshoots between them.
        """
        low, high = polynomial_extremes(np.swapaxes(self.coefficients, -1, -2))  # (P, J)
        return low.min(axis=0), high.max(axis=0)

    def key_point_positions(self) -> np.ndarray | None:
        """Joint angles at the key-point breakpoints, shape (K, J), or None if unknown."""
        if self.key_point_breaks is None:
            return None
        return self.position(self.breakpoints_s[list(self.key_point_breaks)])

    def retimed(self, scale: float) -> PiecewisePolynomial:
        """Return the same path run ``scale`` times slower (every duration times scale).

        Normalised coefficients are unchanged; derivative r is divided by scale^r.
        """
        return PiecewisePolynomial(
            self.breakpoints_s * float(scale), self.coefficients, self.key_point_breaks
        )
