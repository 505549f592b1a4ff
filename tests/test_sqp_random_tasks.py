"""The peak SQP on the seeded random tasks with active bounds, against a stronger search.

The tasks are those of ``test_ipopt_random_tasks`` (same generators and seeds): the
mixed families 4-3-3-4, 4-3-4, 3-5-3 and (5,) with a time bound pulled onto the
optimum, and the 4-to-16-segment gate tasks of ``long_degrees``. The reference is
the best total, each point checked by ``independent_violation`` (``conftest``: none
of the package's spline, peak or range code), over: the improved PSO from one seed,
and the SQP itself from the PSO result, the upper bounds, 20 random starts and the
cheapest of 4,096 scaled shapes (another seed): 23 starts against the default's five.
With ``with_ipopt`` (the default-run tests) IPOPT's default answer joins the
reference; the slow runs leave it out, since on tasks that a cut bound makes
infeasible IPOPT's fallback starts cost seconds (that module's 1,000-task run had
no miss for IPOPT against a reference of its own). A miss is any of: the SQP's
certified answer failing the independent check, the SQP more than 1e-7 relative above
the reference, the SQP not certifying a task the reference solves.

``pytest -m slow`` runs the 1,000 long tasks (seeds 20000-20999) and 500 mixed ones;
``DELTA_OCP_TASK_SHARD=i/k``, ``DELTA_OCP_TASK_CLAIMS=dir`` and ``DELTA_OCP_TASK_LOG=path`` work
as in that module.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import independent_violation
from test_ipopt_random_tasks import (
    RELATIVE,
    SCALED_START_ONLY,
    _certified_independently,
    long_degrees,
    random_task,
    run_tasks,
)

from delta_ocp.check.scaling import certify_by_scaling
from delta_ocp.solvers.peak_sqp.solve import solve_peak_sqp
from delta_ocp.solvers.registry import solve
from delta_ocp.solvers.segment_nlp.solve import solve_ipopt
from delta_ocp.solvers.swarm import solve_pso

#: The reference's own SQP: many more starts than the default's five.
STRONG_SQP = {"n_random_starts": 20, "n_scaled_samples": 4096}


def reference_total(problem, candidates, seed: int, with_ipopt: bool = False, swarm=None) -> float:
    """Best independently checked total over the candidates and the stronger search.

    ``swarm``: the improved PSO's result at ``seed``, if the caller already has it.
    """
    if with_ipopt:
        candidates = [*candidates, solve_ipopt(problem, seed=seed).x]
    swarm = _improved_pso(problem, seed) if swarm is None else swarm
    pso_start = [swarm.x] if np.all(np.isfinite(swarm.x)) else []
    options = {**STRONG_SQP, "starts": tuple(map(tuple, pso_start)) or None}
    strong = solve(problem, "sqp", seed=seed + 100_000, options=options)
    points = [*candidates, *pso_start, strong.x]
    totals = [float(np.sum(x)) for x in points if _certified_independently(problem, x)]
    return min(totals, default=np.inf)


#: Floor of the violation a matched reference is held to (``matched_reference``).
MATCHED_FLOOR = 1e-12


def _improved_pso(problem, seed: int):
    """The improved PSO at ``seed``: the searches' first point and start."""
    return solve_pso(problem, variant="improved", seed=seed)


def matched_reference(problem, seed: int, answer_s, candidates, swarm=None) -> float:
    """The reference's search again, held to the violation of ``answer_s`` (>= 1e-12).

    The reference counts points up to the certificate's 1e-9 outside a limit. Where a
    constraint's multiplier is large, that margin alone buys more than ``RELATIVE`` of
    time: in task 30656 of ``test_never_miss_varied`` (the range binding next to a key
    point 0.4 % of the range from its end) the strong search's point lies 6.4e-10
    outside the range and 3.8e-7 below IPOPT's, which lies 1.7e-16 outside; held to
    1e-12 the same search ends 3.6e-10 above IPOPT's point. So an answer above the
    reference is judged again against the best point no more violating than itself
    among ``candidates`` (time vectors: the solvers' answers, other searches' points),
    the PSO's answer (``swarm``, as for :func:`reference_total`), and the strong SQP
    search run with the answer's violation as its tolerance. A miss is a miss under
    both judgements.
    """
    level = max(independent_violation(problem, answer_s), MATCHED_FLOOR)
    swarm = _improved_pso(problem, seed) if swarm is None else swarm
    starts = [tuple(swarm.x)] if np.all(np.isfinite(swarm.x)) else None
    strict = solve_peak_sqp(
        problem,
        seed=seed + 100_000,
        starts=starts,
        n_scaled_samples=STRONG_SQP["n_scaled_samples"],
        n_rate_shapes=0,
        include_upper_start=True,
        n_random_starts=STRONG_SQP["n_random_starts"],
        max_iterations=200,
        tolerance=level,
    )
    points = [swarm.x, strict.times_s, *map(np.asarray, candidates)]
    lower, upper = problem.time_bounds_s
    totals = [
        float(np.sum(x))
        for x in points
        if np.all((x >= lower) & (x <= upper)) and independent_violation(problem, x) <= level
    ]
    return min(totals, default=np.inf)


#: Largest relative move of any segment time that brings an answer onto the floor
#: (``floor_judgement``): the tolerance moves it by 1e-9 times the conditioning (7.9e-6
#: in task 31087, 6.9e-9 in 32793); another local optimum lies much farther.
FLOOR_STEP = 1e-4


def floor_judgement(problem, seed: int, answer_s, candidates, swarm=None):
    """(the answer brought onto the floor, the reference held to the floor), or None.

    :func:`matched_reference` holds the search to the answer's *largest* violation, on
    every row at once; an answer outside the limits on a few rows cannot use that margin
    on the others. In task 32793 of ``test_never_miss_varied`` (ill-conditioned: the
    strong search's total falls by 1.1e-5 s per 1e-9 of violation) IPOPT's answer lies
    6.2e-10 outside a velocity limit and 5e-11 outside the joint range, and 1.0e-6 above
    the search held to 6.2e-10, whose point spreads that margin over every binding row.
    Both brought onto the floor (``MATCHED_FLOOR``), the comparison is of the searches,
    not of their use of the tolerance: the search by its tolerance, the answer by the
    exact uniform time scaling (``certify_by_scaling``) or, when that cannot (a range
    violation does not scale), by the SQP started at the answer alone, accepted only if
    no segment time moves by more than ``FLOOR_STEP`` and the total does not fall by
    more than ``RELATIVE`` (the same local optimum, made feasible: a polish that finds
    a better point would hide a miss). Both are checked again by
    ``independent_violation``. None if neither reaches the floor.
    """
    answer = np.asarray(answer_s, dtype=float)
    scaled, _, certified = certify_by_scaling(problem, answer, tolerance=MATCHED_FLOOR)
    if not certified or independent_violation(problem, scaled) > MATCHED_FLOOR:
        scaled = solve_peak_sqp(
            problem,
            seed=None,
            starts=[tuple(answer)],
            n_scaled_samples=0,
            n_rate_shapes=0,
            include_upper_start=False,
            n_random_starts=0,
            max_iterations=200,
            tolerance=MATCHED_FLOOR,
        ).times_s
        moved = np.max(np.abs(scaled - answer) / answer)
        kept = moved <= FLOOR_STEP and np.sum(scaled) >= np.sum(answer) * (1.0 - RELATIVE)
        if not kept or independent_violation(problem, scaled) > MATCHED_FLOOR:
            return None
    return float(np.sum(scaled)), matched_reference(problem, seed, scaled, candidates, swarm)


def _miss(seed: int, long: bool, with_ipopt: bool) -> str | None:
    if long:
        problem = random_task(seed, long_degrees(seed), first_solve=SCALED_START_ONLY)
    else:
        problem = random_task(seed)
    result = solve(problem, "sqp", seed=seed)
    if result.success and not _certified_independently(problem, result.x):
        return f"task {seed}: certified x={result.x} fails the independent check"
    candidates = [result.x] if result.success else []
    reference = reference_total(problem, candidates, seed, with_ipopt)
    if not np.isfinite(reference):
        return None
    if not result.success:
        return f"task {seed}: {result.status.value} but reference {reference!r} ({result.message})"
    if result.fun > reference * (1.0 + RELATIVE):
        return f"task {seed}: {result.fun!r} above reference {reference!r}"
    return None


def _run(seeds, long: bool = False, with_ipopt: bool = False) -> None:
    run_tasks(seeds, lambda seed: _miss(seed, long, with_ipopt), long)


def test_mixed_family_tasks():
    _run(range(4), with_ipopt=True)


def test_long_tasks_and_the_one_the_scaled_start_alone_misses():
    _run([20_007, 20_008, 20_337], long=True, with_ipopt=True)


@pytest.mark.slow
def test_mixed_family_tasks_500():
    _run(range(1_000, 1_500))


@pytest.mark.slow
def test_long_random_tasks_1000():
    _run(range(20_000, 21_000), long=True)
