"""TOPP-RA time-optimal retiming of a fixed joint path, as a registry entry.

The path (``path`` option): ``"spline_optimum"``, the joint path of the certified best
4-3-3-4 spline (``delta_ocp.solve(problem, "ipopt")``, or ``problem.spline`` of the
``segment_times_s`` given), parametrised by that spline's own time; or ``"cubic"``, a
clamped cubic spline (zero path velocity at both ends) through the joint key points,
parametrised by cumulative joint-space chord length (``cubic_parameter = "chord"``) or
uniformly. TOPP-RA retimes it under the problem's velocity and acceleration limits
(TOPP-RA has no jerk limit: a jerk limit is only checked, by the certificate).

Grid: ``n_grid_intervals`` equal steps in the path parameter (0: TOPP-RA's own
``propose_gridpoints``, max interpolation error 1e-4), plus the key points' parameters,
so the output passes each key point at a breakpoint. Parametrisation (``parametrizer``):
``"spline"`` (TOPP-RA's default ``ParametrizeSpline``), a C² cubic spline in time through
the path at the grid times, whose SciPy ``CubicSpline`` coefficients are the
:class:`PiecewisePolynomial` exactly (``key_point_breaks`` = the key points' grid indices,
or None if TOPP-RA dropped a grid point: then the certificate checks only the ends); or
``"const_accel"`` (``ParametrizeConstAccel``), the path itself with s(t) quadratic
between grid points (constant path acceleration), converted exactly by composing each
path piece (degree d in s) with s(t): a polynomial of degree 2d in t per grid interval
(every grid interval lies inside one path piece because the key points are grid points).

That spline is only as feasible as the grid is fine: between grid points its
acceleration exceeds the limit. The exact excess is in ``info`` (``unscaled_*``) and,
with ``scale_to_feasible = true`` (default), the motion returned is the exact uniform
time-scaling lambda (:func:`delta_ocp.check.scaling.scaling_factor`) of TOPP-RA's that
meets every rate limit; with false TOPP-RA's own motion is returned and certified as is.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np

from ..check.scaling import scaling_factor
from ..problem import SegmentTimeProblem
from ..result import RawSolution
from ..trajectory.piecewise import PiecewisePolynomial
from ._peers import check_choice
from .options import OptionsError, check_bool, check_int
from .registry import SolverSpec

__all__ = [
    "SPEC",
    "TOPPRAOptions",
    "const_accel_to_piecewise",
    "cubic_spline_to_piecewise",
    "tight_scale",
]


@dataclass(frozen=True)
class TOPPRAOptions:
    """Options of the TOPP-RA retiming.

    Attributes
    ----------
    path : str, "spline_optimum" (the certified IPOPT spline's path) or "cubic"
    segment_times_s : tuple or None, the spline to retime (None: solve IPOPT for it)
    cubic_parameter : str, "chord" or "uniform" path parameter of the cubic
    n_grid_intervals : int, equal steps of the path parameter, 0 = TOPP-RA's proposal
        (key points are added either way)
    discretization : str, "interpolation" or "collocation" (TOPP-RA's constraint scheme)
    parametrizer : str, "spline" (ParametrizeSpline) or "const_accel" (ParametrizeConstAccel)
    scale_to_feasible : bool, return the exactly time-scaled motion (see the module)
    """

    path: str = "spline_optimum"
    segment_times_s: tuple[float, ...] | None = None
    cubic_parameter: str = "chord"
    n_grid_intervals: int = 100
    discretization: str = "interpolation"
    parametrizer: str = "spline"
    scale_to_feasible: bool = True

    def __post_init__(self) -> None:
        check_choice("path", self.path, ("spline_optimum", "cubic"))
        check_choice("cubic_parameter", self.cubic_parameter, ("chord", "uniform"))
        check_choice("discretization", self.discretization, ("interpolation", "collocation"))
        check_choice("parametrizer", self.parametrizer, ("spline", "const_accel"))
        object.__setattr__(
            self,
            "n_grid_intervals",
            check_int("n_grid_intervals", self.n_grid_intervals, minimum=0, maximum=100_000),
        )
        object.__setattr__(
            self, "scale_to_feasible", check_bool("scale_to_feasible", self.scale_to_feasible)
        )
        if self.segment_times_s is not None:
            times = np.asarray(self.segment_times_s, dtype=float)
            if times.ndim != 1 or not np.all(np.isfinite(times) & (times > 0.0)):
                raise OptionsError(
                    "segment_times_s must be a list of positive times, "
                    f"got {self.segment_times_s!r}"
                )
            object.__setattr__(self, "segment_times_s", tuple(float(t) for t in times))


def cubic_spline_to_piecewise(spline, key_point_breaks=None) -> PiecewisePolynomial:
    """Return SciPy ``CubicSpline`` / ``PPoly`` ``spline`` (x, c: highest power first) exactly."""
    local = [spline.c[::-1, k, :] for k in range(spline.c.shape[1])]
    breaks = np.asarray(spline.x, dtype=float)
    return PiecewisePolynomial.from_local(breaks - breaks[0], local, key_point_breaks)


def _piecewise_path(trajectory: PiecewisePolynomial):
    """A TOPP-RA geometric path q(s) that is ``trajectory`` with s its time."""
    import toppra

    class PiecewisePath(toppra.interpolator.AbstractGeometricPath):
        def __call__(self, path_positions, order=0):
            s = np.clip(np.atleast_1d(path_positions), 0.0, trajectory.duration_s)
            values = trajectory.evaluate(s, order)
            return values[0] if np.isscalar(path_positions) else values

        @property
        def dof(self):
            return trajectory.n_joints

        @property
        def path_interval(self):
            return np.array([0.0, trajectory.duration_s])

        @property
        def waypoints(self):
            return trajectory.breakpoints_s, trajectory.position(trajectory.breakpoints_s)

    return PiecewisePath()


def _path(problem: SegmentTimeProblem, options: TOPPRAOptions, seed: int):
    """Return (toppra path, key-point parameters (K,), the path as a timed motion, info)."""
    import toppra

    if options.path == "spline_optimum":
        if options.segment_times_s is not None:
            times = np.asarray(options.segment_times_s)
        else:
            from .registry import solve

            optimum = solve(problem, "ipopt", seed=seed)
            if not optimum.success:
                raise RuntimeError(f"no certified IPOPT spline to retime: {optimum.message}")
            times = optimum.x
        spline = problem.spline(times)
        return _piecewise_path(spline), spline.breakpoints_s, spline, {"path_times_s": list(times)}
    knots = problem.knots_rad
    steps = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    steps = steps if options.cubic_parameter == "chord" else np.ones_like(steps)
    ss = np.concatenate([[0.0], np.cumsum(steps)])
    path = toppra.SplineInterpolator(ss, knots, bc_type="clamped")
    return path, ss, cubic_spline_to_piecewise(path.cspl, tuple(range(len(ss)))), {}


def _grid(path, key_parameters: np.ndarray, n_intervals: int):
    """Equal steps (or TOPP-RA's proposal) plus the key points' parameters.

    Returns (grid, the key points' indices in it).
    """
    if n_intervals == 0:
        import toppra

        uniform = np.asarray(toppra.interpolator.propose_gridpoints(path, max_err_threshold=1e-4))
    else:
        uniform = np.linspace(key_parameters[0], key_parameters[-1], n_intervals + 1)
    span = key_parameters[-1] - key_parameters[0]
    keep = np.min(np.abs(uniform[:, None] - key_parameters[None, :]), axis=1) > 1e-9 * span
    grid = np.union1d(uniform[keep], key_parameters)
    return grid, tuple(int(np.argmin(np.abs(grid - s))) for s in key_parameters)


def const_accel_to_piecewise(path_motion: PiecewisePolynomial, output, key_point_breaks=None):
    """Return TOPP-RA's ``ParametrizeConstAccel`` output q(s(t)) exactly, per grid interval.

    ``path_motion`` is the path q(s) as a PiecewisePolynomial in s. On grid interval i,
    s(tau) = s_i + sd_i tau + sdd_i tau^2 / 2 (TOPP-RA's ``_ss``, ``_velocities``, ``_us``).
    """
    from numpy.polynomial import polynomial as poly

    ss, sd, sdd = output._ss, output._velocities, output._us
    path_breaks = path_motion.breakpoints_s
    pieces = []
    for i in range(ss.size - 1):
        k = int(np.searchsorted(path_breaks, 0.5 * (ss[i] + ss[i + 1]), side="right") - 1)
        k = min(max(k, 0), path_motion.n_pieces - 1)
        h = path_motion.durations_s[k]
        sigma = np.array([(ss[i] - path_breaks[k]) / h, sd[i] / h, 0.5 * sdd[i] / h])
        coefficients = path_motion.coefficients[k]  # (D + 1, J), in normalised s
        local = np.zeros((2 * (coefficients.shape[0] - 1) + 1, coefficients.shape[1]))
        for j in range(coefficients.shape[1]):
            composed = np.array([coefficients[-1, j]])
            for c in coefficients[-2::-1, j]:  # Horner in sigma(tau)
                composed = poly.polyadd(poly.polymul(composed, sigma), [c])
            local[: composed.size, j] = composed
        pieces.append(local)
    return PiecewisePolynomial.from_local(output._ts - output._ts[0], pieces, key_point_breaks)


def _retime(problem, path, grid, discretization, parametrizer="spline") -> object:
    import toppra
    import toppra.algorithm
    import toppra.constraint as constraint

    logging.getLogger("toppra").setLevel(logging.WARNING)  # it logs every solve at INFO

    joints = problem.limits.n_joints
    v = problem.limits.max_velocity_rad_s
    constraints = [constraint.JointVelocityConstraint(np.stack([-v, v], axis=1))]
    a = problem.limits.max_acceleration_rad_s2
    if a is not None:
        scheme = getattr(constraint.DiscretizationType, discretization.capitalize())
        constraints.append(
            constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1), scheme)
        )
    instance = toppra.algorithm.TOPPRA(
        constraints,
        path,
        gridpoints=grid,
        parametrizer="ParametrizeSpline" if parametrizer == "spline" else "ParametrizeConstAccel",
    )
    output = instance.compute_trajectory(0.0, 0.0)
    if output is None:
        raise RuntimeError(f"toppra found no parametrisation ({joints} joints, grid {grid.size})")
    return output


def _ratios(problem, trajectory) -> tuple[float, float, float, object]:
    certificate = problem.certify(trajectory)
    ratios = (certificate.velocity_ratio, certificate.acceleration_ratio, certificate.jerk_ratio)
    return (*ratios, certificate)


def tight_scale(velocity_ratio, acceleration_ratio, jerk_ratio) -> float:
    """Return the uniform time scale (< 1 speeds up) that makes the largest rate ratio 1."""
    ratios = (velocity_ratio, acceleration_ratio, jerk_ratio)
    return max(r ** (1.0 / k) for k, r in enumerate(ratios, 1) if np.isfinite(r))


def solve(problem: SegmentTimeProblem, options: TOPPRAOptions, seed: int) -> RawSolution:
    """Retime the path with TOPP-RA and return its (optionally time-scaled) motion."""
    path, key_parameters, path_motion, info = _path(problem, options, seed)
    grid, key_indices = _grid(
        path, np.asarray(key_parameters, dtype=float), options.n_grid_intervals
    )
    output = _retime(problem, path, grid, options.discretization, options.parametrizer)
    if options.parametrizer == "spline":
        kept_every_grid_point = output.cspl.x.size == grid.size  # TOPP-RA drops tiny steps
        keys = key_indices if kept_every_grid_point else None
        raw = cubic_spline_to_piecewise(output.cspl, keys)
    else:
        kept_every_grid_point = True
        raw = const_accel_to_piecewise(path_motion, output, key_indices)
    *raw_ratios, raw_certificate = _ratios(problem, raw)
    scale = scaling_factor(*raw_ratios)
    *path_ratios, _ = _ratios(problem, path_motion)
    path_scale = tight_scale(*path_ratios)
    info |= {
        "options": asdict(options),
        "grid_points": int(grid.size),
        "key_point_breaks_known": kept_every_grid_point,
        "unscaled_duration_s": raw.duration_s,
        "unscaled_max_violation": raw_certificate.max_violation,
        "unscaled_velocity_ratio": raw_ratios[0],
        "unscaled_acceleration_ratio": raw_ratios[1],
        "unscaled_jerk_ratio": raw_ratios[2],
        "scale": scale,
        "scaled_duration_s": raw.duration_s * scale,
        # the path it retimes, run in its own parameter uniformly scaled to just feasible
        "path_duration_s": path_motion.duration_s * path_scale,
        "jerk_limit_enforced": False,
    }
    trajectory = raw.retimed(scale) if options.scale_to_feasible else raw
    message = (
        f"TOPP-RA x {scale:.6f} (exact scaling to feasibility)"
        if options.scale_to_feasible and scale > 1.0
        else "TOPP-RA as computed (grid-feasible only)"
    )
    return RawSolution(
        trajectory=trajectory,
        x=np.array([trajectory.duration_s]),
        nit=1,
        nfev=int(grid.size),
        message=message,
        info=info,
    )


SPEC = SolverSpec(
    name="toppra",
    label="TOPP-RA retiming, scaled to feasibility",
    options_type=TOPPRAOptions,
    solve=solve,
    requires=("toppra",),
    extra="peers",
)
