"""Seeded random tasks whose time bounds are active at the optimum: IPOPT against a reference.

Each task draws reachable key points (forward kinematics of random joint angles, so
the problem's inverse kinematics recovers them), per-joint velocity limits and, in
half the tasks, acceleration limits, over the families 4-3-3-4, 4-3-4, 3-5-3 and (5,).
It first solves a loose box (0.01, 0.6) s, then pulls the upper bound below the
largest optimal time and/or raises the lower bound above the smallest, so that a
bound is active at the new optimum (for (5,) an upper bound below the one optimal
time makes the task infeasible: the peaks of a single segment scale as 1 / t^r).

The reference is more expensive and judged by its own checker: the improved PSO
from two seeds and IPOPT from those PSO results plus six more random starts (one
seed and two starts in the 2,000-task run),
every candidate (and IPOPT's default answer) checked by ``independent_violation``
(``conftest``), which solves the paper's Eq. (11) in local time and finds the peaks
and joint-angle extremes with numpy.polynomial roots: none of the package's spline,
peak or range code. A miss is any of: IPOPT's certified answer failing that check,
IPOPT more than 1e-7 relative above the reference, IPOPT not certifying a task the
reference solves.

The default run takes the first ``DEFAULT_TASKS`` seeds; ``pytest -m slow`` runs 500
and 2,000 more. The long tasks (``long_degrees``: 4-3-...-3-4 with 4 to 16 segments)
run two in the default run plus task 20337, and 1,000 slow ones (seeds 20000-20999):
with the scaled random-shape start alone as the policy, that run had 1 miss (20337);
``benchmarks/bench_never_miss.py`` runs the same tasks and reference and prints the
count for today's default.
``DELTA_OCP_TASK_SHARD=i/k`` runs every k-th task from i (to split a
slow run over processes); ``DELTA_OCP_TASK_CLAIMS=dir`` lets processes share the tasks
as they go instead (each takes the next task no process has claimed, so they end
together); ``DELTA_OCP_TASK_LOG=path`` appends one line per task.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import independent_violation

from delta_ocp import KinematicLimits, forward_kinematics
from delta_ocp.errors import DeltaOCPError
from delta_ocp.problem import SegmentTimeProblem
from delta_ocp.solvers.segment_nlp.solve import LEGACY_STARTS, solve_ipopt
from delta_ocp.solvers.swarm import solve_pso

FAMILIES = ((4, 3, 3, 4), (4, 3, 4), (3, 5, 3), (5,))
LOOSE_BOUNDS_S = (0.01, 0.6)
RELATIVE = 1e-7  # IPOPT may exceed the reference by this much of it
ACCEPTED = 1e-9 + 1e-11  # the certificate's tolerance plus rounding between two checkers
DEFAULT_TASKS = 6  # one NLP build per shape and layer capacity dominates a short run
ANGLE_LOW, ANGLE_HIGH = np.radians(-35.0), np.radians(75.0)  # inside the -40..80 deg range


def _certified_independently(problem, times) -> bool:
    lower, upper = problem.time_bounds_s
    times = np.asarray(times, dtype=float)
    inside = bool(np.all(np.isfinite(times)) and np.all((times >= lower) & (times <= upper)))
    return inside and independent_violation(problem, times) <= ACCEPTED


def _draw_problem(rng, degrees, bounds):
    while True:
        angles = rng.uniform(ANGLE_LOW, ANGLE_HIGH, size=(len(degrees) + 1, 3))
        velocity = rng.uniform(3.0, 15.0, size=3)
        acceleration = rng.uniform(100.0, 800.0, size=3) if rng.random() < 0.5 else None
        try:
            points = forward_kinematics(angles)
            limits = KinematicLimits(velocity, acceleration)
            return SegmentTimeProblem(points, limits, time_bounds_s=bounds, degrees=degrees)
        except DeltaOCPError:  # an unreachable or singular draw: draw again
            continue


#: The loose solve of the tasks of the 4-segment runs: the single upper-bound start of the
#: first-order exchange, as when those runs were first made (so the tasks stay the same).
#: No loose solve adds the fallback starts (issue 12, sixteenth pass), for the same reason.
FIRST_ORDER_UPPER_START = {
    **LEGACY_STARTS,
    "n_random_starts": 0,
    "slot_correction": False,
    "n_fallback_starts": 0,
}


#: The loose solve of the long tasks: the scaled random-shape start alone (the default of
#: commit cfea8e3, with which the first 1,000-task run was made), so the tasks do not move
#: with the default start policy. Since the scaled start is re-scaled after clipping
#: (issue 12), a task whose loose solve lands elsewhere can differ from that run's.
SCALED_START_ONLY = {"n_random_starts": 0, "include_upper_start": False, "n_fallback_starts": 0}


def long_degrees(seed: int) -> tuple[int, ...]:
    """4-3-...-3-4 with 4 + seed % 13 segments: 4 to 16 segments over 13 seeds."""
    n_segments = 4 + seed % 13
    return (4, *(3,) * (n_segments - 2), 4)


def random_task(seed: int, degrees=None, first_solve=None) -> SegmentTimeProblem:
    """Return task ``seed``: a loose-box problem with its bounds pulled onto the optimum.

    ``degrees`` defaults to the family ``FAMILIES[seed % 4]``; ``first_solve`` are the
    ``solve_ipopt`` options of the loose solve (default ``FIRST_ORDER_UPPER_START``).
    """
    rng = np.random.default_rng([20_251_214, seed])
    degrees = FAMILIES[seed % len(FAMILIES)] if degrees is None else tuple(degrees)
    first_solve = FIRST_ORDER_UPPER_START if first_solve is None else first_solve
    while True:
        loose = _draw_problem(rng, degrees, LOOSE_BOUNDS_S)
        first = solve_ipopt(loose, seed=seed, **first_solve)
        if first.success:
            break
    times = first.x
    mode = rng.integers(3)  # 0: upper bound cut, 1: lower bound raised, 2: both
    upper = LOOSE_BOUNDS_S[1]
    lower = LOOSE_BOUNDS_S[0]
    if mode in (0, 2):
        upper = float(np.max(times)) * (1.0 - rng.uniform(0.002, 0.08))
    if mode in (1, 2):
        lower = float(np.min(times)) * (1.0 + rng.uniform(0.01, 0.4))
    if upper <= LOOSE_BOUNDS_S[0]:  # every time on the loose lower bound: nothing to cut
        upper = LOOSE_BOUNDS_S[1]
    if lower >= upper:  # a raised lower bound above the cut upper one: keep the cut only
        lower = LOOSE_BOUNDS_S[0]
    return SegmentTimeProblem(
        loose.key_points_mm, loose.limits, time_bounds_s=(lower, upper), degrees=degrees
    )


@dataclass(frozen=True)
class ReferenceEffort:
    """How much the reference spends: PSO seeds, then IPOPT from their results + random starts."""

    pso_seeds: int = 2
    random_starts: int = 6
    scaled_samples: int = 4096


#: The 2,000-task run trades reference effort for count (about 2 s per task).
LIGHT = ReferenceEffort(pso_seeds=1, random_starts=2)


def reference_total(problem: SegmentTimeProblem, candidates, seed: int, effort) -> float:
    """Best total over the candidates and an expensive search, each checked independently."""
    swarm = [solve_pso(problem, variant="improved", seed=seed + s) for s in range(effort.pso_seeds)]
    pso_starts = [r.x for r in swarm if np.all(np.isfinite(r.x))]
    polished = solve_ipopt(
        problem,
        starts=pso_starts or None,
        n_random_starts=effort.random_starts,
        include_upper_start=True,
        n_scaled_samples=effort.scaled_samples,
        seed=seed + 100_000,
    )
    points = [*candidates, *pso_starts, polished.x]
    totals = [float(np.sum(x)) for x in points if _certified_independently(problem, x)]
    return min(totals, default=np.inf)


def _bound_active(problem, result) -> bool:
    """Whether a certified answer has a time on a bound the generator pulled in."""
    if not result.success:
        return False
    lower, upper = problem.time_bounds_s
    at_lower = np.isclose(result.x, lower, rtol=1e-9) & (lower > LOOSE_BOUNDS_S[0])
    at_upper = np.isclose(result.x, upper, rtol=1e-9) & (upper < LOOSE_BOUNDS_S[1])
    return bool(np.any(at_lower | at_upper))


def _miss(seed: int, effort: ReferenceEffort, active: list, long: bool = False) -> str | None:
    """Return a description of what went wrong on task ``seed``, or None.

    Appends to ``active`` whether a pulled-in bound is active at IPOPT's answer.
    ``long``: the 4-to-16-segment task of :func:`long_degrees` (loose solve: the scaled
    start alone).
    """
    if long:
        problem = random_task(seed, long_degrees(seed), first_solve=SCALED_START_ONLY)
    else:
        problem = random_task(seed)
    result = solve_ipopt(problem, seed=seed)
    active.append(_bound_active(problem, result))
    if result.success and not _certified_independently(problem, result.x):
        return f"task {seed}: certified x={result.x} fails the independent check"
    reference = reference_total(problem, [result.x] if result.success else [], seed, effort)
    if not np.isfinite(reference):
        if result.success:  # cannot happen: the answer itself is a reference candidate
            return f"task {seed}: certified but not in the reference"
        return None
    if not result.success:
        return f"task {seed}: {result.status.value} but reference {reference!r} ({result.message})"
    if result.fun > reference * (1.0 + RELATIVE):
        return f"task {seed}: {result.fun!r} above reference {reference!r}"
    return None


#: What a ``miss_of`` of :func:`run_tasks` returns for a task it chose not to judge.
NOT_JUDGED = "not judged"


def claim_task(claims_dir: str, seed: int) -> bool:
    """Claim task ``seed`` in ``claims_dir`` for this process: False if another has it.

    One empty file per task, created exclusively (``O_CREAT | O_EXCL`` is atomic on a
    local file system), so processes sharing the directory judge every task once and
    finish together, whatever each task costs. A directory serves one run: a task
    claimed there is never judged again (after an interrupted run, delete the claims of
    the tasks without a line in the logs, or judge the rest with a new directory).
    """
    os.makedirs(claims_dir, exist_ok=True)
    try:
        os.close(os.open(os.path.join(claims_dir, str(seed)), os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        return False
    return True


def run_tasks(seeds, miss_of, long: bool = False) -> None:
    """Assert ``miss_of(seed)`` is None for every task, honouring the shard and log variables.

    ``DELTA_OCP_TASK_SHARD=i/k`` keeps whole cycles of the families (or lengths) per
    shard, so the shards cost alike; ``DELTA_OCP_TASK_CLAIMS=dir`` skips the tasks
    another process has claimed there (:func:`claim_task`); ``DELTA_OCP_TASK_LOG`` gets
    one line per task (``ok``, the miss, or ``not judged`` when ``miss_of`` returns
    :data:`NOT_JUDGED`).
    """
    shard = os.environ.get("DELTA_OCP_TASK_SHARD")
    if shard:
        index, count = (int(v) for v in shard.split("/"))
        cycle = 13 if long else len(FAMILIES)
        seeds = [s for s in seeds if (s // cycle) % count == index]
    claims = os.environ.get("DELTA_OCP_TASK_CLAIMS")  # tasks shared out as processes go
    log = os.environ.get("DELTA_OCP_TASK_LOG")  # one line per task, to follow a slow run
    misses, judged, taken = [], 0, 0
    for seed in seeds:
        if claims and not claim_task(claims, seed):
            continue
        taken += 1
        miss = miss_of(seed)
        judged += miss is not NOT_JUDGED
        if miss is not None and miss is not NOT_JUDGED:
            misses.append(miss)
        if log:
            with open(log, "a") as stream:
                stream.write(f"{seed} {'ok' if miss is None else miss}\n")
    if log:
        with open(log, "a") as stream:
            stream.write(f"done: {len(misses)} misses in {judged} tasks judged of {taken}\n")
    assert not misses, f"{len(misses)} misses in {judged} tasks:\n" + "\n".join(misses)


def _run(seeds, effort: ReferenceEffort = ReferenceEffort(), long: bool = False) -> list[bool]:
    """Assert zero misses over the tasks; return per task whether a pulled bound is active."""
    active = []
    run_tasks(seeds, lambda seed: _miss(seed, effort, active, long), long)
    return active


def test_random_tasks_with_active_bounds():
    active = _run(range(DEFAULT_TASKS))
    # The generator's purpose: at IPOPT's (reference-checked) optimum a pulled bound is
    # active in some tasks (others are made infeasible by the cut, or leave it slack).
    assert sum(active) >= 2


@pytest.mark.slow
def test_random_tasks_with_active_bounds_500():
    _run(range(1_000, 1_500))


@pytest.mark.slow
def test_random_tasks_with_active_bounds_2000():
    _run(range(10_000, 12_000), LIGHT)


#: The 1,000-task run of 4 to 16 segments: one PSO seed (its cost grows with the length),
#: then IPOPT from its result, the scaled start from 4,096 shapes, the upper-bound start
#: and six random starts: nine starts against the default's five. With two random starts
#: the reference itself ended in task 20337's local optimum, 6.7 % above the one the
#: default reaches, and so could not see that a two-near-start policy missed it.
LONG = ReferenceEffort(pso_seeds=1, random_starts=6, scaled_samples=4096)


def test_long_random_tasks_with_active_bounds():
    """Two of the 4-to-16-segment tasks (4 and 5 segments) in the default run."""
    _run([20_007, 20_008], LONG, long=True)


def test_long_task_where_the_scaled_start_alone_misses():
    # 9 segments: the scaled start alone ends at 1.7304 s, a local optimum 6.7 % above
    # the 1.6224 s a raw random start of the default (and the reference) reaches; so does
    # the cheap policy with the rate shape (near starts only), see solve.py.
    _run([20_337], LONG, long=True)


@pytest.mark.slow
def test_long_random_tasks_with_active_bounds_1000():
    _run(range(20_000, 21_000), LONG, long=True)
