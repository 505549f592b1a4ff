"""IPOPT on the segment-time problem: exchange loop, exact certificate, multi-start.

Each start runs an exchange loop: solve the NLP of :mod:`delta_ocp.nlp_build`
with its slots at the critical points of the current iterate, recompute the
exact critical points of the solution, re-solve warm-started, until the exact
checker (``problem.evaluate``) reports max_violation <= tolerance or the round
cap is reached. Then a certificate that is exact by construction: scaling all
times by lambda >= 1 leaves the normalised coefficients unchanged and divides
the r-th derivative peaks by lambda^r, so

    lambda = max(1, v_ratio, a_ratio^(1/2), j_ratio^(1/3)) * (1 + 1e-12)

makes the point feasible at a cost of (lambda - 1) T. The scaled point is
re-checked by the exact checker and must stay inside the time bounds.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from ...check.scaling import certify_by_scaling
from ...errors import DeltaOCPError
from ...problem import SegmentTimeProblem
from ...result import OptimizationResult, SolverStatus
from ...trajectory.spline_system import solve_coefficients, spline_structure
from .build import (
    DEFAULT_GRID_INTERVALS,
    DEFAULT_SLOT_LAYERS,
    SegmentTimeNLP,
    cached_segment_time_nlp,
)

__all__ = ["StartOutcome", "certify_by_scaling", "solve_ipopt"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class StartOutcome:
    """What one start of the multi-start gave.

    Attributes
    ----------
    start_s : ndarray (n,), the initial times
    x : ndarray (n,), the certified times (or the last iterate if not certified)
    certified : bool
    scale : float, the lambda applied (1.0 if none)
    violation_before_scale : float, exact max_violation of the last IPOPT iterate
    return_status : str, IPOPT's status of the last round
    iterations : int, IPOPT iterations summed over the rounds
    objective_calls : int, IPOPT objective evaluations summed over the rounds
    rounds : int, exchange rounds (IPOPT solves)
    """

    start_s: np.ndarray
    x: np.ndarray
    certified: bool
    scale: float
    violation_before_scale: float
    return_status: str
    iterations: int
    objective_calls: int
    rounds: int


def _padded_coefficients(problem: SegmentTimeProblem, times: np.ndarray) -> np.ndarray:
    return solve_coefficients(times[None, :], problem.knots_rad, problem.degrees)[0]


def _stacked_coefficients(problem: SegmentTimeProblem, times: np.ndarray) -> np.ndarray:
    structure = spline_structure(problem.degrees)
    padded = _padded_coefficients(problem, times)
    return np.concatenate(
        [padded[k, : d + 1] for k, d in enumerate(structure.degrees)], axis=0
    )  # (N, J)


def _run_start(
    problem: SegmentTimeProblem,
    nlp_with_layers,
    start_s: np.ndarray,
    *,
    max_rounds: int,
    max_layers: int,
    tolerance: float,
    exchange_tolerance: float,
    warm_start: bool = True,
) -> StartOutcome:
    """Run the exchange loop from one start; ``nlp_with_layers(k)`` is the NLP with k layers.

    Round k solves the NLP whose slots hold the critical points of the start and of
    rounds 1..k-1 (at most ``max_layers``, the oldest dropped first). Its constraint
    rows extend those of round k - 1 by one block, so the multipliers carry over.
    """
    lower, upper = problem.time_bounds_s
    n = problem.n_segments
    times = np.clip(np.asarray(start_s, dtype=float), lower, upper)
    first = nlp_with_layers(1)
    lbx = np.concatenate([np.full(n, lower), np.full(first.n_equalities, -np.inf)])
    ubx = np.concatenate([np.full(n, upper), np.full(first.n_equalities, np.inf)])
    x0 = first.pack_x(times, _stacked_coefficients(problem, times))
    layers = [first.slot_values(_padded_coefficients(problem, times))]
    iterations = calls = rounds = 0
    status = "not_run"
    violation = np.inf
    warm: dict = {}
    best: tuple | None = None
    for _ in range(max_rounds):
        nlp = nlp_with_layers(len(layers))
        lbg, ubg = nlp.constraint_bounds(problem.limits)
        params = nlp.pack_parameters(problem.knots_rad, layers)
        solver = nlp.warm_solver if warm else nlp.solver
        solution = solver(x0=x0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **warm)
        stats = solver.stats()
        rounds += 1
        status = str(stats.get("return_status", "unknown"))
        iterations += int(stats.get("iter_count", 0))
        calls += int(stats.get("n_call_nlp_f", 0))
        x_opt = np.asarray(solution["x"], dtype=float).ravel()
        candidate = np.clip(nlp.unpack_times(x_opt), lower, upper)
        if not np.all(np.isfinite(candidate)):
            break
        times = candidate
        violation = float(problem.evaluate(times[None, :]).check.max_violation[0])
        # Below exchange_tolerance the exact time scaling certifies the iterate at a cost
        # of at most exchange_tolerance * T: cheaper than more rounds of slow exchange.
        if violation <= max(tolerance, exchange_tolerance) or status in _INFEASIBLE_STATUSES:
            break
        x0 = x_opt
        dropped = int(len(layers) >= max_layers)
        layers = [*layers[dropped:], nlp.slot_values(_padded_coefficients(problem, times))]
        if warm_start:
            lam_g = np.asarray(solution["lam_g"], dtype=float).ravel()
            fixed = nlp.n_constraints - nlp.n_slot_layers * nlp.n_slots
            lam_g = np.concatenate(
                [
                    lam_g[:fixed],
                    lam_g[fixed + dropped * nlp.n_slots :],
                    np.zeros(nlp.n_slots),  # the new layer's rows start inactive
                ]
            )
            warm = {"lam_x0": solution["lam_x"], "lam_g0": lam_g}
        # Every round's iterate is certified by scaling and the cheapest kept.
        best = _keep_cheaper(best, problem, times, violation, tolerance)
    best = _keep_cheaper(best, problem, times, violation, tolerance)
    certified_times, scale, certified, violation = best
    return StartOutcome(
        start_s=np.asarray(start_s, dtype=float),
        x=certified_times,
        certified=certified,
        scale=scale,
        violation_before_scale=violation,
        return_status=status,
        iterations=iterations,
        objective_calls=calls,
        rounds=rounds,
    )


def _keep_cheaper(best, problem, times, violation, tolerance):
    """Return the cheaper of ``best`` and the certificate of ``times`` (certified first)."""
    certified_times, scale, certified = certify_by_scaling(problem, times, tolerance=tolerance)
    candidate = (certified_times, scale, certified, violation)
    if best is None:
        return candidate
    key = lambda entry: (not entry[2], float(np.sum(entry[0])))  # noqa: E731
    return min(best, candidate, key=key)


_INFEASIBLE_STATUSES = frozenset({"Infeasible_Problem_Detected"})


def _starts(
    problem: SegmentTimeProblem, starts, n_random_starts: int, seed: int | None, include_upper: bool
) -> np.ndarray:
    n = problem.n_segments
    lower, upper = problem.time_bounds_s
    rows = []
    if include_upper:
        rows.append(np.full((1, n), upper))
    if n_random_starts > 0:
        rng = np.random.default_rng(seed)
        rows.append(rng.uniform(lower, upper, size=(int(n_random_starts), n)))
    if starts is not None:
        supplied = np.atleast_2d(np.asarray(starts, dtype=float))
        if supplied.shape[1] != n or not np.all(np.isfinite(supplied)):
            raise ValueError(f"starts must have shape (k, {n}) and be finite, got {supplied.shape}")
        rows.append(supplied)
    if not rows:
        raise ValueError("no start: include_upper_start=False, n_random_starts=0, starts=None")
    return np.concatenate(rows, axis=0)


def _check_options(**options) -> None:
    minimum = {"max_rounds": 1, "n_random_starts": 0, "n_grid_intervals": 1, "n_slot_layers": 1}
    for name, low in minimum.items():
        value = options[name]
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise DeltaOCPError(f"{name} must be an integer >= {low}, got {value!r}")
    for name in ("tolerance", "exchange_tolerance"):
        value = options[name]
        if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0.0):
            raise DeltaOCPError(f"{name} must be a finite number >= 0, got {value!r}")


def solve_ipopt(
    problem: SegmentTimeProblem,
    *,
    starts=None,
    n_random_starts: int = 3,
    seed: int | None = 0,
    include_upper_start: bool = True,
    max_rounds: int = DEFAULT_SLOT_LAYERS,
    tolerance: float = 1e-9,
    exchange_tolerance: float = 1e-8,
    n_grid_intervals: int = DEFAULT_GRID_INTERVALS,
    n_slot_layers: int = DEFAULT_SLOT_LAYERS,
) -> OptimizationResult:
    """Return the best certified IPOPT solution over the starts, as an OptimizationResult.

    Parameters
    ----------
    problem : SegmentTimeProblem
    starts : array_like (k, n) or (n,), optional
        Extra initial times (e.g. a PSO result), clipped into the bounds.
    n_random_starts : int
        Starts drawn uniformly in the time box with ``numpy.random.default_rng(seed)``.
    seed : int or None
    include_upper_start : bool
        Also start from every t_k at its upper bound.
    max_rounds : int
        Cap on exchange rounds (IPOPT solves) per start.
    tolerance : float
        Exact max_violation accepted as feasible.
    exchange_tolerance : float
        The exchange loop stops once the exact violation is below this; the exact time
        scaling then certifies the point at a relative cost of at most this much.
    n_slot_layers : int
        Rounds of critical points kept as constraints. Keeping every round's points
        (``n_slot_layers >= max_rounds``) makes the exchange a cutting-plane method whose
        constraint set only grows, so it cannot cycle.
    n_grid_intervals : int
        Fixed grid s = i / n_grid_intervals per segment.

    Returns
    -------
    OptimizationResult
        ``success`` only if the exact checker certifies ``x`` (max_violation <= tolerance)
        and ``x`` lies inside the bounds. ``info`` holds IPOPT's return statuses, the
        scale factor lambda, per-start outcomes and ``build_time_s`` (the one-time cost of
        building the solver; ``built_now`` says whether this call paid it). ``history``
        holds ``start_s`` (k, n) and, per outcome (IPOPT runs, then any start the checker
        already certifies), ``outcome_total_s`` (NaN if not certified) and
        ``outcome_certified``. ``nit`` and ``nfev`` are IPOPT iterations and objective
        calls summed over starts and exchange rounds. A failed solve is returned with a
        status and a message, never raised. INFEASIBLE is sound when IPOPT reports the NLP
        infeasible: its finitely many points relax the continuous constraints.
    """
    _check_options(
        max_rounds=max_rounds,
        n_random_starts=n_random_starts,
        n_grid_intervals=n_grid_intervals,
        n_slot_layers=n_slot_layers,
        tolerance=tolerance,
        exchange_tolerance=exchange_tolerance,
    )
    wall_start = time.perf_counter()
    key = (problem.degrees, problem.limits.active_orders, problem.knots_rad.shape[1])
    misses_before = cached_segment_time_nlp.cache_info().misses
    built: dict[int, SegmentTimeNLP] = {}

    def nlp_with_layers(count: int) -> SegmentTimeNLP:
        if count not in built:
            built[count] = cached_segment_time_nlp(*key, int(n_grid_intervals), count)
        return built[count]

    start_rows = _starts(problem, starts, n_random_starts, seed, include_upper_start)
    outcomes: list[StartOutcome] = []
    errors: list[str] = []
    for row in start_rows:
        try:
            outcomes.append(
                _run_start(
                    problem,
                    nlp_with_layers,
                    row,
                    max_rounds=max_rounds,
                    max_layers=n_slot_layers,
                    tolerance=tolerance,
                    exchange_tolerance=exchange_tolerance,
                )
            )
        except RuntimeError as exc:  # CasADi/IPOPT failures surface as RuntimeError
            logger.warning("IPOPT start %s failed: %s", row.tolist(), exc)
            errors.append(str(exc))
    # A start the exact checker already certifies is a valid answer should every IPOPT
    # run from it wander off, so it competes too (one batched exact evaluation).
    start_check = problem.evaluate(np.clip(start_rows, *problem.time_bounds_s)).check
    for row, violation in zip(start_rows, start_check.max_violation, strict=True):
        if violation <= tolerance:
            times = np.clip(row, *problem.time_bounds_s)
            outcomes.append(
                StartOutcome(times, times, True, 1.0, float(violation), "start_point", 0, 0, 0)
            )
    certified = [o for o in outcomes if o.certified]
    if certified:
        best = min(certified, key=lambda o: float(np.sum(o.x)))
        status, success = SolverStatus.SUCCESS, True
        message = (
            f"certified by the exact checker ({len(certified)}/{len(start_rows)} starts), "
            f"IPOPT status {best.return_status}, lambda - 1 = {best.scale - 1.0:.3g}"
        )
    elif outcomes:
        best = min(outcomes, key=lambda o: o.violation_before_scale)
        status, success = SolverStatus.INFEASIBLE, False
        message = (
            "no start gave a point the exact checker certifies inside the bounds; IPOPT "
            f"statuses {sorted({o.return_status for o in outcomes})}, smallest violation "
            f"{best.violation_before_scale:.3g}"
        )
    else:
        best = None
        status, success = SolverStatus.SOLVER_ERROR, False
        message = f"every IPOPT start raised: {errors[0] if errors else 'unknown error'}"

    x = best.x if best is not None else np.full(problem.n_segments, np.nan)
    if np.all(np.isfinite(x)) and np.all(x > 0.0):
        check = problem.evaluate(x[None, :]).check
        ratios = (check.velocity_ratio[0], check.acceleration_ratio[0], check.jerk_ratio[0])
        max_violation = float(check.max_violation[0])
    else:
        ratios, max_violation = (np.nan, np.nan, np.nan), np.nan
    # Built on first use per (shape, layer count); one-time costs, reported apart.
    built_now = cached_segment_time_nlp.cache_info().misses > misses_before
    largest = nlp_with_layers(max(built))
    info = {
        "return_status": best.return_status if best is not None else "exception",
        "return_statuses": [o.return_status for o in outcomes],
        "scale": best.scale if best is not None else np.nan,
        "violation_before_scale": best.violation_before_scale if best is not None else np.nan,
        "rounds": [o.rounds for o in outcomes],
        "build_time_s": sum(nlp.build_time_s for nlp in built.values()),
        "built_now": built_now,
        "n_starts": int(start_rows.shape[0]),
        "n_variables": problem.n_segments + largest.n_equalities,
        "n_constraints": largest.n_constraints,
        "errors": errors,
        "ipopt_options": dict(largest.options),
    }
    history = {
        "start_s": start_rows,
        "outcome_total_s": np.array(
            [np.sum(o.x) if o.certified else np.nan for o in outcomes], dtype=float
        ),
        "outcome_certified": np.array([o.certified for o in outcomes], dtype=bool),
    }
    return OptimizationResult(
        x=np.asarray(x, dtype=float),
        fun=float(np.sum(x)),
        success=success,
        status=status,
        message=message,
        nit=sum(o.iterations for o in outcomes),
        nfev=sum(o.objective_calls for o in outcomes),
        wall_time_s=time.perf_counter() - wall_start,
        solver="ipopt",
        seed=seed,
        velocity_ratio=float(ratios[0]),
        acceleration_ratio=float(ratios[1]),
        jerk_ratio=float(ratios[2]),
        max_violation=max_violation,
        history=history,
        info=info,
    )
