"""IPOPT on the segment-time problem: exchange loop, exact certificate, multi-start.

Each start runs an exchange loop: solve the NLP of :mod:`.build` with its slots at
the critical points of the current iterate, recompute the exact critical points of
the solution, re-solve warm-started with the new points added as a layer, until the
exact checker (``problem.evaluate``) reports max_violation <= tolerance (the
certificate's own :data:`~delta_ocp.check.certificate.FEASIBILITY_TOLERANCE` by
default) or the round cap is reached.

Why refine to the certificate tolerance rather than stop early and scale: the
uniform time scaling (``certify_by_scaling``) certifies a point by stretching every
time by lambda > 1, which a time sitting on its upper bound cannot take. When a
bound is active at the optimum the scaled point must be clipped, changes shape and
typically fails. Refining costs a few rounds only where the exchange converges
slowly (about 4x per round with a bound active), none on the paper cases (they
converge to -3e-12 in 3 rounds), and the point the loop stops at is then certified
as it is. Scaling stays as the fallback for a loop stopped by its round cap, now
with a partial variant that stretches only the segments below their upper bound
(re-checked exactly).

Starts (:mod:`..starts`): the cheapest of 256 exactly scaled random shapes, certified
before IPOPT runs and close to the optimum, then the upper bounds and 3 random points;
with the slot rows following the peak (``slot_correction``) each exchange takes one or
two rounds. Near starts alone are not enough: from the scaled start a 9-segment random
task ends in a local optimum 6.7 % above the one a raw random start reaches
(test_ipopt_random_tasks, 20337), and so do the scaled rate shape, the 2 to 6
cheapest mutually distant shapes of 1,024, and 8 random points each scaled exactly;
2 of the same 8 points raw reach the better one. A raw start is infeasible, and
IPOPT's path from it explores where a start on the limit surface does not.
``n_rate_shapes`` adds the cheapest scaled rate shape (segment times from the knots'
rises over the rate limits) as a second near start: the cheap policy of the sweeps,
with ``n_random_starts=0`` and ``include_upper_start=False``. When no start certifies,
the old path (``LEGACY_STARTS``: upper bounds + 3 random starts, first-order exchange)
runs too, and its starts alone make the verdict. When no point is certified by a run
that IPOPT solved and the relaxation was not reported infeasible from every start (IPOPT
failed, or stopped at its iteration cap, where the task may be feasible), the
``n_fallback_starts`` uniform random starts of :func:`..starts.fallback_start_rows` run
as well (the SQP's fallback rows for the seed): they only add candidates.

INFEASIBLE is reported only when IPOPT reports the NLP itself infeasible, from a
cold start, on every start of the (old path's) multi-start: the NLP constrains finitely many
points of the continuous limits, so it is a relaxation and its infeasibility
carries over. IPOPT's detection is local (a warm-started round was seen to report a
feasible relaxation infeasible, and one cold start of the feasible varied task 33952
did too, while its other starts certified), hence the cold re-solve and the agreement
of all starts: strong evidence, not a proof. Any other failure to certify is
NOT_CERTIFIED, with the least violating point found.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..._logging import get_logger
from ...check.certificate import FEASIBILITY_TOLERANCE
from ...check.scaling import certify_by_scaling
from ...errors import DeltaOCPError
from ...problem import SegmentTimeProblem
from ...result import OptimizationResult, SolverStatus
from ...trajectory.spline_system import solve_coefficients, spline_structure
from ..ipopt import INTEGER_RANGES
from ..starts import DEFAULT_SCALED_SAMPLES, FALLBACK_RANDOM_STARTS, fallback_start_rows, start_rows
from .build import (
    DEFAULT_GRID_INTERVALS,
    DEFAULT_SLOT_LAYERS,
    SegmentTimeNLP,
    cached_segment_time_nlp,
    knots_at_range_end,
)

__all__ = [
    "LEGACY_STARTS",
    "Candidate",
    "IpoptOptions",
    "StartOutcome",
    "certify_by_scaling",
    "solve_ipopt",
]

logger = get_logger(__name__)

#: The start policy before the scaled start (1 + 3 starts, each from a point far from
#: the optimum): about 4x to 10x slower, kept for benchmarks and as a cross-check.
LEGACY_STARTS = {
    "n_scaled_samples": 0,
    "n_rate_shapes": 0,
    "n_random_starts": 3,
    "include_upper_start": True,
}

_INFEASIBLE_STATUSES = frozenset({"Infeasible_Problem_Detected"})
_SOLVED_STATUSES = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})


@dataclass(frozen=True)
class IpoptOptions:
    """The validated keyword options of :func:`solve_ipopt` (see there)."""

    n_random_starts: int = 3
    seed: int | None = 0
    include_upper_start: bool = True
    n_scaled_samples: int = DEFAULT_SCALED_SAMPLES
    n_rate_shapes: int = 0
    n_fallback_starts: int = FALLBACK_RANDOM_STARTS
    max_rounds: int = DEFAULT_SLOT_LAYERS
    tolerance: float = FEASIBILITY_TOLERANCE
    n_grid_intervals: int = DEFAULT_GRID_INTERVALS
    n_slot_layers: int = DEFAULT_SLOT_LAYERS
    slot_correction: bool = True

    def __post_init__(self) -> None:
        for name, (low, high) in INTEGER_RANGES.items():
            value = getattr(self, name)
            if not _is_int(value) or not low <= value <= high:
                raise DeltaOCPError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
        for name in ("include_upper_start", "slot_correction"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise DeltaOCPError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.seed is not None and not (_is_int(self.seed) and self.seed >= 0):
            raise DeltaOCPError(f"seed must be None or an integer >= 0, got {self.seed!r}")
        value = self.tolerance
        is_number = isinstance(value, numbers.Real) and not isinstance(value, bool)
        if not (is_number and math.isfinite(value) and value >= 0.0):
            raise DeltaOCPError(f"tolerance must be a finite number >= 0, got {value!r}")


def _is_int(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)


@dataclass(frozen=True)
class Candidate:
    """One point of a start with its exact verdict.

    Attributes
    ----------
    times_s : ndarray (n,), the (possibly scaled) times
    certified : bool, exact max_violation <= tolerance and inside the bounds
    scale : float, the lambda applied to reach ``times_s`` (1.0 if none)
    violation : float, exact max_violation of the unscaled iterate
    """

    times_s: np.ndarray
    certified: bool
    scale: float
    violation: float

    @property
    def total_s(self) -> float:
        return float(np.sum(self.times_s))

    def better_than(self, other: Candidate | None) -> bool:
        """Certified beats uncertified; then the lower total, or the lower violation."""
        if other is None or self.certified != other.certified:
            return other is None or self.certified
        if self.certified:
            return self.total_s < other.total_s
        return self.violation < other.violation


@dataclass(frozen=True)
class StartOutcome:
    """What one start of the multi-start gave.

    Attributes
    ----------
    start_s : ndarray (n,), the initial times
    best : Candidate, the cheapest certified point of the start, else its least violating
    return_status : str, IPOPT's status of the last round ("start_point" if not run)
    relaxation_infeasible : bool, IPOPT reported the NLP (a relaxation) infeasible
    iterations, objective_calls, rounds : int, summed over the exchange rounds
    """

    start_s: np.ndarray
    best: Candidate
    return_status: str
    relaxation_infeasible: bool = False
    iterations: int = 0
    objective_calls: int = 0
    rounds: int = 0

    @property
    def certified(self) -> bool:
        return self.best.certified


@dataclass
class _Exchange:
    """The state of one start's exchange loop between rounds."""

    x0: np.ndarray
    layers: list
    warm: dict = field(default_factory=dict)
    status: str = "not_run"
    iterations: int = 0
    objective_calls: int = 0
    rounds: int = 0
    best: Candidate | None = None


class _LayeredNLPs:
    """The NLPs of one problem shape by slot-layer capacity, built on first use (cached).

    Every row costs IPOPT time even while unbounded, so a round with k layers uses the
    smallest capacity 1, 2, 4, 8, ... (capped at ``n_slot_layers``) that holds them: the
    paper cases stop within 4 layers and never pay for 30.
    """

    def __init__(self, problem: SegmentTimeProblem, options: IpoptOptions) -> None:
        self.key = (
            problem.degrees,
            problem.limits.active_orders,
            int(problem.knots_rad.shape[1]),
            int(options.n_grid_intervals),
        )
        self.slot_correction = bool(options.slot_correction)
        # The key points on a joint-range end: their angle slots are neutral, and the task
        # is solved on relaxed bounds (build.knots_at_range_end, build.RANGE_END_OPTIONS).
        self.knots_on_range_end = knots_at_range_end(
            problem.knots_rad, problem.geometry.joint_limits_rad
        )
        self.max_layers = int(options.n_slot_layers)
        self.built: dict[int, SegmentTimeNLP] = {}
        self.build_time_s = 0.0

    @property
    def relaxed_bounds(self) -> bool:
        return bool(self.knots_on_range_end.any())

    def capacity(self, n_layers: int) -> int:
        return min(1 << max(n_layers - 1, 0).bit_length(), self.max_layers)

    def __call__(self, n_layers: int) -> SegmentTimeNLP:
        capacity = self.capacity(n_layers)
        if capacity not in self.built:
            misses = cached_segment_time_nlp.cache_info().misses
            start = time.perf_counter()
            self.built[capacity] = cached_segment_time_nlp(
                *self.key, capacity, self.slot_correction, self.relaxed_bounds
            )
            if cached_segment_time_nlp.cache_info().misses > misses:
                self.build_time_s += time.perf_counter() - start
        return self.built[capacity]

    @property
    def built_now(self) -> bool:
        return self.build_time_s > 0.0

    @property
    def largest(self) -> SegmentTimeNLP:
        return self.built[max(self.built)]


def _padded_coefficients(problem: SegmentTimeProblem, times: np.ndarray) -> np.ndarray:
    return solve_coefficients(times[None, :], problem.knots_rad, problem.degrees)[0]


def _slot_layer(problem: SegmentTimeProblem, nlp: SegmentTimeNLP, times: np.ndarray, on_end):
    """The slots of ``times``, neutral next to a key point marked in ``on_end``."""
    return nlp.slot_values(_padded_coefficients(problem, times), on_end)


def _stacked_coefficients(problem: SegmentTimeProblem, times: np.ndarray) -> np.ndarray:
    structure = spline_structure(problem.degrees)
    padded = _padded_coefficients(problem, times)
    return np.concatenate(
        [padded[k, : d + 1] for k, d in enumerate(structure.degrees)], axis=0
    )  # (N, J)


def _variable_bounds(problem: SegmentTimeProblem, nlp: SegmentTimeNLP):
    free = np.full(nlp.n_equalities, np.inf)
    lbx = np.concatenate([problem.lower_bounds_s, -free])
    ubx = np.concatenate([problem.upper_bounds_s, free])
    return lbx, ubx


def _solve_round(problem, nlp: SegmentTimeNLP, state: _Exchange, bounds):
    """Run IPOPT once on the current layers; return (x_opt, solution) and update counters."""
    lbg, ubg = nlp.constraint_bounds(
        problem.limits, problem.geometry.joint_limits_rad, len(state.layers)
    )
    params = nlp.pack_parameters(problem.knots_rad, state.layers)
    solver = nlp.warm_solver if state.warm else nlp.solver
    lbx, ubx = bounds
    warm = dict(state.warm)
    if warm and warm["lam_g0"].size < nlp.n_constraints:  # a larger capacity: rows unbounded
        warm["lam_g0"] = np.pad(warm["lam_g0"], (0, nlp.n_constraints - warm["lam_g0"].size))
    solution = solver(x0=state.x0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **warm)
    stats = solver.stats()
    state.rounds += 1
    state.status = str(stats.get("return_status", "unknown"))
    state.iterations += int(stats.get("iter_count", 0))
    state.objective_calls += int(stats.get("n_call_nlp_f", 0))
    return np.asarray(solution["x"], dtype=float).ravel(), solution


def _solve_round_cold_on_failure(problem, nlp: SegmentTimeNLP, state: _Exchange, bounds):
    """:func:`_solve_round`, re-solved cold when a warm-started round does not solve.

    IPOPT's infeasibility detection is local: stale multipliers led it to a local
    minimiser of the violation on a feasible relaxation (random task 10093), and warm
    rounds can also stall at the iteration cap. Only a cold solve's verdict counts.
    """
    x_opt, solution = _solve_round(problem, nlp, state, bounds)
    if state.status not in _SOLVED_STATUSES and state.warm:
        state.warm = {}
        x_opt, solution = _solve_round(problem, nlp, state, bounds)
    return x_opt, solution


def _add_layer(problem, nlp: SegmentTimeNLP, state: _Exchange, times, solution, max_layers, on_end):
    """Constrain the critical points of ``times`` too, dropping the oldest layer when full.

    The multipliers carry over (the warm start): the rows of a dropped layer's block are
    those of the next layer shifted, and a new layer's rows start inactive.
    """
    dropped = int(len(state.layers) >= max_layers)
    new_layer = _slot_layer(problem, nlp, times, on_end)
    state.layers = [*state.layers[dropped:], new_layer]
    lam_g = np.asarray(solution["lam_g"], dtype=float).ravel()
    if dropped:
        fixed, width = nlp.n_fixed_rows, nlp.n_slots
        kept = lam_g[fixed + width : fixed + max_layers * width]
        tail = np.zeros(lam_g.size - fixed - kept.size)
        lam_g = np.concatenate([lam_g[:fixed], kept, tail])
    state.warm = {"lam_x0": np.asarray(solution["lam_x"], dtype=float).ravel(), "lam_g0": lam_g}


def _candidate(problem, times, violation, tolerance) -> Candidate:
    """Return the certificate of an iterate: as it is when within tolerance, else scaled."""
    if violation <= tolerance:
        return Candidate(times, True, 1.0, violation)
    scaled, scale, certified = certify_by_scaling(problem, times, tolerance=tolerance)
    return Candidate(scaled if certified else times, certified, scale, violation)


def _run_start(problem, nlps: _LayeredNLPs, start_s, options: IpoptOptions) -> StartOutcome:
    """Run the exchange loop from one start (at most ``max_rounds`` IPOPT solves)."""
    nlp = nlps(1)
    bounds = _variable_bounds(problem, nlp)
    times = np.clip(np.asarray(start_s, dtype=float), *problem.time_bounds_s)
    first_layer = _slot_layer(problem, nlp, times, nlps.knots_on_range_end)
    state = _Exchange(
        x0=nlp.pack_x(times, _stacked_coefficients(problem, times)), layers=[first_layer]
    )
    infeasible = False
    for _ in range(options.max_rounds):
        nlp = nlps(len(state.layers))
        x_opt, solution = _solve_round_cold_on_failure(problem, nlp, state, bounds)
        if state.status in _INFEASIBLE_STATUSES:
            infeasible = True
            break
        times = np.clip(nlp.unpack_times(x_opt), *problem.time_bounds_s)
        if not np.all(np.isfinite(times)):
            break
        violation = float(problem.evaluate(times[None, :]).check.max_violation[0])
        candidate = _candidate(problem, times, violation, options.tolerance)
        if candidate.better_than(state.best):
            state.best = candidate
        # A round IPOPT did not solve (iteration cap, restoration failure) gives no
        # critical points worth adding: seen to repeat at 300 iterations for 30 rounds.
        if violation <= options.tolerance or state.status not in _SOLVED_STATUSES:
            break
        state.x0 = x_opt
        on_end = nlps.knots_on_range_end
        _add_layer(problem, nlp, state, times, solution, options.n_slot_layers, on_end)
    if state.best is None:  # no finite iterate: judge the start itself
        violation = float(problem.evaluate(times[None, :]).check.max_violation[0])
        state.best = _candidate(problem, times, violation, options.tolerance)
    return StartOutcome(
        start_s=np.asarray(start_s, dtype=float),
        best=state.best,
        return_status=state.status,
        relaxation_infeasible=infeasible,
        iterations=state.iterations,
        objective_calls=state.objective_calls,
        rounds=state.rounds,
    )


def _start_rows(problem: SegmentTimeProblem, starts, options: IpoptOptions) -> np.ndarray:
    return start_rows(
        problem,
        starts,
        seed=options.seed,
        n_scaled_samples=options.n_scaled_samples,
        n_rate_shapes=options.n_rate_shapes,
        include_upper_start=options.include_upper_start,
        n_random_starts=options.n_random_starts,
        tolerance=options.tolerance,
    )


def _fallback_options(options: IpoptOptions) -> IpoptOptions | None:
    """The old path (upper bound + 3 random starts, first-order exchange), if not this one."""
    legacy = replace(options, slot_correction=False, **LEGACY_STARTS)
    return None if legacy == options else legacy


def _run_fallback(problem, options: IpoptOptions):
    """Run the old path's starts on its own NLPs: (start rows, outcomes, errors, nlps)."""
    rows = _start_rows(problem, None, options)
    nlps = _LayeredNLPs(problem, options)
    outcomes, errors = _run_all_starts(problem, nlps, rows, options)
    return rows, outcomes, errors, nlps


def _start_point_outcomes(problem, start_rows, tolerance) -> list[StartOutcome]:
    """Starts the exact checker already certifies, as outcomes (one batched evaluation).

    Such a start is a valid answer should every IPOPT run from it wander off.
    """
    clipped = np.clip(start_rows, *problem.time_bounds_s)
    violations = problem.evaluate(clipped).check.max_violation
    return [
        StartOutcome(
            start_s=row, best=Candidate(times, True, 1.0, float(v)), return_status="start_point"
        )
        for row, times, v in zip(start_rows, clipped, violations, strict=True)
        if v <= tolerance
    ]


def _wants_fallback_starts(candidates: list[StartOutcome], judges: list[StartOutcome]) -> bool:
    """Whether to add the fallback starts: no run that IPOPT solved ended certified, and
    the task is not shown infeasible (some point is certified, or some judge of the
    verdict did not report the relaxation infeasible).

    On varied task 33580 as its tie rule builds it (a key point on the joint range's end),
    on a Zen 5 CPU, every default start failed (restoration failed, a locally infeasible
    relaxation, the iteration cap), so the answer was a certified start point 171 % above
    the optimum; 2 of the 8 fallback starts reach it. On varied task 39543 (8 segments,
    three rates; Zen 3) nothing was certified: every start of both paths stopped at the
    300-iteration cap or reported its relaxation infeasible, so the verdict was
    NOT_CERTIFIED although the task is feasible; 2 of the 8 fallback starts certify its
    optimum. The price falls on answers that fail anyway: on tasks 10000-10699 of
    ``test_ipopt_random_tasks`` (a generator that makes 43 % of them infeasible) the
    rule fires on the 33 left NOT_CERTIFIED, which no search solves; there the fallback
    starts took 1.4-2.8x the time (median 2.0x, the 700 solves' time +18 %,
    ``benchmarks/bench_fallback_cost.py``) and certified none; ``n_fallback_starts = 0``
    turns them off. A verdict of INFEASIBLE (:func:`_shown_infeasible`) adds no starts.
    Only candidates are added, so no answer gets worse, and an answer with a solved
    certified run is unchanged.
    """
    certified = [o for o in candidates if o.certified]
    if certified:
        return not any(o.return_status in _SOLVED_STATUSES for o in certified)
    return not _shown_infeasible(judges)


def _shown_infeasible(judges: list[StartOutcome]) -> bool:
    """Whether every judge reported its relaxation infeasible: the INFEASIBLE verdict
    where nothing is certified (both :func:`_verdict` and the fallback rule ask it).

    No judge shows nothing: when every start of the old path raised, its empty list of
    outcomes must not make "all of them agree" true (the verdict would be INFEASIBLE with
    no IPOPT run saying so); the answer is then NOT_CERTIFIED and the fallback starts run.
    """
    return bool(judges) and all(o.relaxation_infeasible for o in judges)


def _run_fallback_starts(problem, nlps: _LayeredNLPs, options: IpoptOptions):
    """Run the fallback starts on the default path's NLPs: (rows, outcomes, errors, the
    rows' own certified start points, seconds spent building)."""
    rows = fallback_start_rows(problem, options.seed, options.n_fallback_starts)
    built_before = nlps.build_time_s
    outcomes, errors = _run_all_starts(problem, nlps, rows, options)
    points = _start_point_outcomes(problem, rows, options.tolerance)
    return rows, outcomes, errors, points, nlps.build_time_s - built_before


def _run_all_starts(problem, nlps, start_rows, options):
    outcomes: list[StartOutcome] = []
    errors: list[str] = []
    for row in start_rows:
        try:
            outcomes.append(_run_start(problem, nlps, row, options))
        except RuntimeError as exc:  # CasADi/IPOPT failures surface as RuntimeError
            logger.warning("IPOPT start %s failed: %s", row.tolist(), exc)
            errors.append(str(exc))
    return outcomes, errors


@dataclass(frozen=True)
class _Verdict:
    best: StartOutcome | None
    status: SolverStatus
    message: str


def _verdict(
    outcomes: list[StartOutcome], errors: list[str], n_starts: int, judges=None
) -> _Verdict:
    """Certified beats everything; INFEASIBLE needs an infeasible relaxation.

    ``judges`` (default: all outcomes) are the runs that must all report the relaxation
    infeasible: the old path's starts when the fast path fell back to it.
    """
    certified = [o for o in outcomes if o.certified]
    if certified:
        best = min(certified, key=lambda o: o.best.total_s)
        return _Verdict(
            best,
            SolverStatus.SUCCESS,
            f"certified by the exact checker ({len(certified)} outcomes over {n_starts} "
            f"starts), IPOPT status {best.return_status}, lambda - 1 = {best.best.scale - 1.0:.3g}",
        )
    if not outcomes:
        return _Verdict(
            None,
            SolverStatus.SOLVER_ERROR,
            f"every IPOPT start raised: {errors[0] if errors else 'unknown error'}",
        )
    least = min(outcomes, key=lambda o: o.best.violation)
    statuses = sorted({o.return_status for o in outcomes})
    if _shown_infeasible(outcomes if judges is None else judges):
        return _Verdict(
            least,
            SolverStatus.INFEASIBLE,
            "IPOPT reports the finite-point relaxation infeasible from every start (a local "
            "test each time, so evidence rather than proof that no time vector in the bounds "
            f"meets the limits); x is the least violating point found (max_violation "
            f"{least.best.violation:.3g})",
        )
    raised = f"; {len(errors)} starts raised, first: {errors[0]}" if errors else ""
    return _Verdict(
        least,
        SolverStatus.NOT_CERTIFIED,
        "no start reached a point the exact checker certifies, and the relaxation was not "
        f"shown infeasible; IPOPT statuses {statuses}{raised}; x is the least violating "
        f"point found (max_violation {least.best.violation:.3g}); try more max_rounds or "
        "starts",
    )


def solve_ipopt(
    problem: SegmentTimeProblem,
    *,
    starts=None,
    n_random_starts: int = IpoptOptions.n_random_starts,
    seed: int | None = IpoptOptions.seed,
    include_upper_start: bool = IpoptOptions.include_upper_start,
    n_scaled_samples: int = IpoptOptions.n_scaled_samples,
    n_rate_shapes: int = IpoptOptions.n_rate_shapes,
    n_fallback_starts: int = IpoptOptions.n_fallback_starts,
    max_rounds: int = IpoptOptions.max_rounds,
    tolerance: float = IpoptOptions.tolerance,
    n_grid_intervals: int = IpoptOptions.n_grid_intervals,
    n_slot_layers: int = IpoptOptions.n_slot_layers,
    slot_correction: bool = IpoptOptions.slot_correction,
) -> OptimizationResult:
    """Return the best certified IPOPT solution over the starts, as an OptimizationResult.

    Parameters
    ----------
    problem : SegmentTimeProblem
    starts : array_like (k, n) or (n,), optional
        Extra initial times (e.g. a PSO result), clipped into the bounds.
    n_random_starts : int, default 3
        Starts drawn uniformly in the time box with ``numpy.random.default_rng(seed)``.
    seed : int or None, default 0
    include_upper_start : bool, default True
        Also start from every t_k at its upper bound. When no start certifies, the
        old path (``LEGACY_STARTS`` on the first-order exchange) runs too, and only
        its four starts can make the verdict INFEASIBLE.
    n_scaled_samples : int, default 256
        Random shapes of the time vector (``default_rng([seed, 1])``), each scaled
        exactly onto the rate limits (:mod:`..starts`); the cheapest certified one is
        the first start. 0 disables it; ``LEGACY_STARTS`` is the policy before it.
    n_rate_shapes : int, default 0
        Rate shapes (:func:`.starts.rate_shapes`, jitter from ``default_rng([seed, 2])``)
        scaled the same way; the cheapest certified one is the second start (0: none).
    n_fallback_starts : int, default 8
        Uniform random starts (``default_rng([seed, 3])``, :func:`..starts.fallback_start_rows`)
        added when no run that IPOPT solved ended certified (only a start point, or a run
        stopped by its iteration cap, or nothing) and the verdict is not INFEASIBLE; they
        only add candidates. 0: none.
    max_rounds : int, default 30
        Cap on exchange rounds (IPOPT solves) per start.
    tolerance : float, default FEASIBILITY_TOLERANCE (1e-9)
        Exact max_violation accepted as feasible; the exchange loop refines until it.
    n_slot_layers : int, default 30
        Rounds of critical points kept as constraints. Keeping every round's points
        (``n_slot_layers >= max_rounds``) makes the exchange a cutting-plane method whose
        constraint set only grows, so it cannot cycle.
    n_grid_intervals : int, default 7
        Fixed grid s = i / n_grid_intervals per segment.
    slot_correction : bool, default True
        Slot rows follow the peak by one safeguarded Newton step in the variables
        (:func:`.build._corrected_point`), so the exchange needs fewer rounds; False
        keeps them at the previous iterate's critical points.

    Returns
    -------
    OptimizationResult
        ``success`` only if the exact checker certifies ``x`` (max_violation <= tolerance)
        inside the bounds. Otherwise ``status`` is INFEASIBLE when IPOPT reported the
        relaxation infeasible from every start (see the module doc), else NOT_CERTIFIED,
        and ``x`` is the least violating point found; SOLVER_ERROR when every start
        raised. ``info`` holds IPOPT's return statuses, the scale factor lambda, rounds
        per start and ``build_time_s`` (what this call spent building the solver: 0 when
        it was cached, ``built_now`` False and ``nlp`` "cached"). ``history`` holds
        ``start_s`` (k, n) and, per outcome (IPOPT runs, then any start the checker
        already certifies), ``outcome_total_s`` (NaN if not certified) and
        ``outcome_certified``. ``nit`` and ``nfev`` are IPOPT iterations and objective
        calls summed over starts and exchange rounds.

    Raises
    ------
    DeltaOCPError
        For an invalid option (named in the message) or ``starts`` of the wrong shape.
    """
    options = IpoptOptions(
        n_random_starts=n_random_starts,
        seed=seed,
        include_upper_start=include_upper_start,
        n_scaled_samples=n_scaled_samples,
        n_rate_shapes=n_rate_shapes,
        n_fallback_starts=n_fallback_starts,
        max_rounds=max_rounds,
        tolerance=tolerance,
        n_grid_intervals=n_grid_intervals,
        n_slot_layers=n_slot_layers,
        slot_correction=slot_correction,
    )
    wall_start = time.perf_counter()
    start_rows = _start_rows(problem, starts, options)
    nlps = _LayeredNLPs(problem, options)
    outcomes, errors = _run_all_starts(problem, nlps, start_rows, options)
    judges, build_time_s = outcomes, nlps.build_time_s
    fallback = _fallback_options(options)
    if fallback is not None and not any(o.certified for o in outcomes):
        # Nothing certified: run the old path too before any verdict. It may certify
        # where the fast path did not, and INFEASIBLE is then judged, as before, by its
        # four starts on the first-order NLP (whose infeasibility detection was tested;
        # the corrected rows are a relaxation too, but more nonlinear for IPOPT).
        rows, judges, more_errors, old_nlps = _run_fallback(problem, fallback)
        start_rows = np.concatenate([start_rows, rows], axis=0)
        outcomes, errors = outcomes + judges, errors + more_errors
        build_time_s += old_nlps.build_time_s
    points = _start_point_outcomes(problem, start_rows, options.tolerance)
    n_fallback = 0
    if options.n_fallback_starts > 0 and _wants_fallback_starts(outcomes + points, judges):
        rows, more, more_errors, more_points, built_s = _run_fallback_starts(problem, nlps, options)
        start_rows = np.concatenate([start_rows, rows], axis=0)
        outcomes, errors, points = outcomes + more, errors + more_errors, points + more_points
        build_time_s += built_s
        n_fallback = rows.shape[0]
    outcomes += points
    verdict = _verdict(outcomes, errors, int(start_rows.shape[0]), judges)
    if n_fallback:
        verdict = replace(verdict, message=f"{verdict.message}; {n_fallback} random starts added")
    info = {
        "return_status": verdict.best.return_status if verdict.best else "exception",
        "return_statuses": [o.return_status for o in outcomes],
        "scale": verdict.best.best.scale if verdict.best else np.nan,
        "violation_before_scale": verdict.best.best.violation if verdict.best else np.nan,
        "relaxation_infeasible": [o.relaxation_infeasible for o in outcomes],
        "rounds": [o.rounds for o in outcomes],
        "build_time_s": build_time_s,
        "built_now": build_time_s > 0.0,
        "nlp": "built" if build_time_s > 0.0 else "cached",
        "n_starts": int(start_rows.shape[0]),
        "fallback_starts": n_fallback,
        "n_variables": problem.n_segments + nlps(1).n_equalities,
        "n_constraints": nlps.largest.n_constraints,
        "layer_capacities": sorted(nlps.built),
        "errors": errors,
        "ipopt_options": dict(nlps(1).options),
    }
    history = {
        "start_s": start_rows,
        "outcome_total_s": np.array(
            [o.best.total_s if o.certified else np.nan for o in outcomes], dtype=float
        ),
        "outcome_certified": np.array([o.certified for o in outcomes], dtype=bool),
    }
    return _result(problem, verdict, outcomes, options, wall_start, history, info)


def _result(problem, verdict: _Verdict, outcomes, options, wall_start, history, info):
    x = verdict.best.best.times_s if verdict.best else np.full(problem.n_segments, np.nan)
    if np.all(np.isfinite(x)) and np.all(x > 0.0):
        check = problem.evaluate(x[None, :]).check
        ratios = (check.velocity_ratio[0], check.acceleration_ratio[0], check.jerk_ratio[0])
        max_violation = float(check.max_violation[0])
    else:
        ratios, max_violation = (np.nan, np.nan, np.nan), np.nan
    return OptimizationResult(
        x=np.asarray(x, dtype=float),
        fun=float(np.sum(x)),
        success=verdict.status is SolverStatus.SUCCESS,
        status=verdict.status,
        message=verdict.message,
        nit=sum(o.iterations for o in outcomes),
        nfev=sum(o.objective_calls for o in outcomes),
        wall_time_s=time.perf_counter() - wall_start,
        solver="ipopt",
        seed=options.seed,
        velocity_ratio=float(ratios[0]),
        acceleration_ratio=float(ratios[1]),
        jerk_ratio=float(ratios[2]),
        max_violation=max_violation,
        history=history,
        info=info,
    )
