"""Where the default IPOPT solve's time goes, call by call, and what 20 ms would allow.

Run: python benchmarks/bench_ipopt_floor.py [--repeats 3] [--target-ms 20]

The default policy (``solve_ipopt`` at its defaults: the scaled start, the upper
bounds and 3 random starts, each an exchange loop of IPOPT calls) on the problems of
``bench_ipopt_options.py`` (the paper's four cases, two seeded random tasks of 4, 8 and
16 segments, six varied tasks), once to build and then ``--repeats`` timed solves.
Every IPOPT call is timed on its own (the module's ``_solve_round`` wrapped, nothing
else changed), with its iterations and the time CasADi reports in the NLP's
evaluations (``t_wall_nlp_*``). Per group it prints:

- the solve's median wall time, its IPOPT calls and iterations;
- that time split into evaluations, IPOPT's own work inside the calls (its linear
  algebra, MUMPS included) and the rest outside the calls (the starts, the exact
  checker, the exchange's bookkeeping in Python);
- a least-squares fit of a call's wall time as ``fixed + per_iteration * iterations``
  over all the group's calls (what one more call and one more iteration cost);
- per start kind, the median iterations of a start (all its rounds) and of its first,
  cold, round;
- how many IPOPT iterations the target leaves at that fit once the time outside the
  calls is paid (one call's fixed cost counted), against the default's iterations.

It times the shipped code as it is; it changes no option. The figure a reader wants is
the last column: a never-miss policy needs raw starts (``segment_nlp/solve.py``: the
near starts alone miss task 20337 of the long random run), and their first rounds
alone take more iterations than the target leaves.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from _timing import machine
from bench_ipopt_options import GROUPS, _problems  # the same problems and groups

from delta_ocp.solvers.segment_nlp import solve as segment_solve

START_KINDS = ("scaled", "upper", "random")
EVALUATIONS = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")


class CallLog:
    """Records every IPOPT call of the wrapped solve module (start, wall, iterations)."""

    def __init__(self) -> None:
        self.calls: list[dict] = []
        self.start_kinds: list[str] = []
        self._solve_round = segment_solve._solve_round
        self._run_start = segment_solve._run_start

    def __enter__(self) -> CallLog:
        segment_solve._solve_round = self._timed_round
        segment_solve._run_start = self._counted_start
        return self

    def __exit__(self, *exc) -> None:
        segment_solve._solve_round = self._solve_round
        segment_solve._run_start = self._run_start

    def _counted_start(self, problem, nlps, start_s, options):
        # The default's starts: the scaled shape (if one fits), the upper bounds, 3 random.
        if np.array_equal(np.asarray(start_s, dtype=float), problem.upper_bounds_s):
            kind = "upper"
        else:
            kind = "random" if "upper" in self.start_kinds else "scaled"
        self.start_kinds.append(kind)
        return self._run_start(problem, nlps, start_s, options)

    def _timed_round(self, problem, nlp, state, bounds):
        solver = nlp.warm_solver if state.warm else nlp.solver
        iterations_before = state.iterations
        start = time.perf_counter()
        result = self._solve_round(problem, nlp, state, bounds)
        wall = time.perf_counter() - start
        stats = solver.stats()
        evaluations = sum(float(stats.get(f"t_wall_{name}", 0.0)) for name in EVALUATIONS)
        self.calls.append(
            {
                "start": len(self.start_kinds) - 1,
                "wall_s": wall,
                "iterations": state.iterations - iterations_before,
                "evaluations_s": evaluations,
            }
        )
        return result


def _timed_solves(problem, repeats: int):
    """Median wall time of the default solve and the call log of every timed solve."""
    segment_solve.solve_ipopt(problem, seed=0)  # builds the NLPs
    walls, logs = [], []
    for _ in range(repeats):
        with CallLog() as log:
            start = time.perf_counter()
            segment_solve.solve_ipopt(problem, seed=0)
            walls.append(time.perf_counter() - start)
        logs.append(log)
    return walls, logs


def _fit(calls: list[dict]) -> tuple[float, float]:
    """Least-squares (fixed, per_iteration) of a call's wall time in its iterations."""
    iterations = np.array([c["iterations"] for c in calls], dtype=float)
    walls = np.array([c["wall_s"] for c in calls], dtype=float)
    design = np.column_stack([np.ones_like(iterations), iterations])
    (fixed, per_iteration), *_ = np.linalg.lstsq(design, walls, rcond=None)
    return float(fixed), float(per_iteration)


def _per_start(logs) -> dict[str, tuple[float, float]]:
    """Per start kind: median iterations of a start and of its first round."""
    totals: dict[str, list[int]] = {kind: [] for kind in START_KINDS}
    firsts: dict[str, list[int]] = {kind: [] for kind in START_KINDS}
    for log in logs:
        by_start: dict[int, list[dict]] = {}
        for call in log.calls:
            by_start.setdefault(call["start"], []).append(call)
        for index, calls in by_start.items():
            kind = log.start_kinds[index]
            totals[kind].append(sum(c["iterations"] for c in calls))
            firsts[kind].append(calls[0]["iterations"])
    return {
        kind: (float(np.median(totals[kind])), float(np.median(firsts[kind])))
        for kind in START_KINDS
        if totals[kind]
    }


def _group_report(group: str, rows, target_s: float) -> str:
    walls = [w for _, ws, _ in rows for w in ws]
    logs = [log for _, _, ls in rows for log in ls]
    calls = [c for log in logs for c in log.calls]
    n_solves = len(logs)
    wall = float(np.median(walls))
    mean_wall = float(np.mean(walls))
    inside = sum(c["wall_s"] for c in calls) / n_solves
    evaluations = sum(c["evaluations_s"] for c in calls) / n_solves
    iterations = sum(c["iterations"] for c in calls) / n_solves
    fixed, per_iteration = _fit(calls)
    outside = max(mean_wall - inside, 0.0)
    budget = (target_s - outside - fixed) / per_iteration
    lines = [
        f"{group}: {wall * 1e3:.1f} ms median ({len(calls) / n_solves:.1f} IPOPT calls, "
        f"{iterations:.0f} iterations per solve)",
        f"  mean {mean_wall * 1e3:.1f} ms = evaluations {evaluations * 1e3:.1f} + IPOPT's own "
        f"{(inside - evaluations) * 1e3:.1f} + outside the calls {outside * 1e3:.1f} ms",
        f"  a call: {fixed * 1e3:.2f} ms fixed + {per_iteration * 1e3:.3f} ms per iteration "
        "(least squares over the calls)",
    ]
    per_start = _per_start(logs)
    lines.append(
        "  iterations per start (all rounds | first round), medians: "
        + ", ".join(f"{k} {t:.0f} | {f:.0f}" for k, (t, f) in per_start.items())
    )
    random_firsts = 3 * per_start["random"][1] if "random" in per_start else float("nan")
    if budget > 0.0:
        left = f"leaves {budget:.0f} iterations in one call after the time outside the calls"
    else:
        left = f"is gone before any iteration (outside the calls alone {outside * 1e3:.1f} ms)"
    lines.append(
        f"  {target_s * 1e3:.0f} ms {left}; the default takes {iterations:.0f} iterations, "
        f"the three random starts' first rounds alone {random_firsts:.0f}"
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--target-ms", type=float, default=20.0)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    print(machine())
    by_group: dict[str, list] = {group: [] for group in GROUPS}
    for group, problem in _problems():
        walls, logs = _timed_solves(problem, args.repeats)
        by_group[group].append((problem, walls, logs))
    for group in GROUPS:
        print(_group_report(group, by_group[group], args.target_ms * 1e-3), flush=True)


if __name__ == "__main__":
    main()
