"""Which start policies turn the varied tasks' known misses into hits, and at what cost?

Run: python benchmarks/bench_known_miss_starts.py [--variant NAME=JSON ...] [--seeds S ...]
                                                  [--repeats 3] [--parts judge cost]
                                                  [--cost-problems paper varied]

The tasks, the reference and the judgement are those of the slow test
``tests/test_never_miss_varied.py`` (imported from there, so they cannot drift
apart): for every task of ``KNOWN_MISSES`` (and the CPU-tied ``CPU_TIED_MISSES``,
built with the tie rule) the script judges both certified solvers, ``ipopt`` and
``sqp`` (``--solvers``: also ``sqp_ipopt``, which without its segment probes,
``sqp_probes = false``, misses a task only where both do), at their defaults and
with each variant's options (a mapping of the solver's ``Options`` fields, shared by
both solvers: ``n_random_starts``, ``n_rate_shapes``, ``n_scaled_samples``, ...). One
key is the script's own: ``"pso_starts": k`` adds the answers of k improved PSO runs
at the paper's settings (20 x 200) to the solver's ``starts``, on seeds of their own
(the run's seed plus ``PSO_SEED_OFFSET + i``, so never the swarm of the test's
reference, which runs on the task's seed); their time counts in the policy's. An
answer misses when the test's ``_answer_miss`` fails it; the summary lists, per solver
and policy, the tasks missed, so a variant's row reads against the default's (a
variant "fixes" a task its solver's default misses).

Fixing a miss is half of the question: a start policy is paid on every task. The
``cost`` part (run by default, beside ``judge``) times each solver at its default and
with each variant on the paper's four cases and on the default run's twelve varied
tasks (``DEFAULT_SEEDS``): median wall time over ``--repeats`` solves, alternated,
and the ratio to the default. It does not re-judge the blocks: a variant that
fixes every known miss can still miss tasks the default hits, so shipping one
needs the slow runs again (about 1.7 h per block of 1,000 on two Zen 3 cores).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from pathlib import Path

from _timing import machine
from bench_ipopt import PAPER_CASES

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

SOLVERS = ("ipopt", "sqp")
#: The solvers ``--solvers`` may name; ``sqp_ipopt`` without probes misses only where both miss.
KNOWN_SOLVERS = (*SOLVERS, "sqp_ipopt")
#: The default variants; the last is the test module's ``MORE_STARTS`` (added in main).
DEFAULT_VARIANTS = {
    "rate64": {"n_rate_shapes": 64},
    "random5": {"n_random_starts": 5},
    "random8": {"n_random_starts": 8},
}


#: The PSO starts' seeds: the run's seed plus this plus i (apart from the reference's).
PSO_SEED_OFFSET = 1_000_000


def policy_solve(solve, problem, solver: str, seed: int, options: dict | None):
    """``solve`` with a variant's options, its ``pso_starts`` turned into ``starts``."""
    options = dict(options or {})
    n_swarms = int(options.pop("pso_starts", 0))
    if n_swarms:
        import numpy as np

        from delta_ocp.solvers.swarm import solve_pso

        answers = [
            solve_pso(problem, variant="improved", seed=seed + PSO_SEED_OFFSET + i).x
            for i in range(n_swarms)
        ]
        finite = [tuple(map(float, x)) for x in answers if np.all(np.isfinite(x))]
        options["starts"] = (*(options.get("starts") or ()), *finite) or None
    return solve(problem, solver, seed=seed, options=options or None)


def parse_variants(texts, more_starts: dict) -> dict:
    """``NAME=JSON`` strings as {name: options}; the defaults when none is given."""
    if not texts:
        return {**DEFAULT_VARIANTS, "rate64+random8": dict(more_starts)}
    variants = {}
    for text in texts:
        name, sep, options = text.partition("=")
        if not sep or not name:
            raise SystemExit(f"--variant must be NAME=JSON, got {text!r}")
        try:
            variants[name] = json.loads(options)
        except json.JSONDecodeError as exc:
            raise SystemExit(f"--variant {name}: not JSON ({exc})") from None
    return variants


def known_tasks(varied, seeds) -> list[tuple[int, float, set[str]]]:
    """(seed, tie rule, solvers that miss it on this CPU) of every known miss, by seed."""
    tasks: dict[tuple[int, float], set[str]] = {}
    for seed, solver in [*varied.KNOWN_MISSES, *varied.CPU_TIED_MISSES]:
        missers = tasks.setdefault((seed, varied._judged_tie(seed)), set())
        if varied._missed_here((seed, solver)):  # a known miss on this CPU
            missers.add(solver)
    chosen = [(s, tie, names) for (s, tie), names in sorted(tasks.items())]
    return [task for task in chosen if not seeds or task[0] in seeds]


def judge(varied, solve, solvers, variants, tasks) -> dict:
    """Print each known-miss task's verdicts; return {(solver, policy): seeds missed}."""
    missed_seeds = {(solver, name): [] for solver in solvers for name in ["default", *variants]}
    print("\nknown-miss tasks: solver, policy, verdict, gap to the reference, wall time")
    for seed, tie, missed_by in tasks:
        start = time.perf_counter()
        judged = varied._judged(seed, tie)
        degrees = "-".join(map(str, judged.problem.degrees))
        print(
            f"task {seed} ({degrees}, orders {judged.problem.limits.active_orders}), "
            f"known miss of {'+'.join(sorted(missed_by)) or 'none on this CPU'}, "
            f"reference {judged.reference:.9g} s "
            f"(judged in {time.perf_counter() - start:.0f} s)"
        )
        for solver in solvers:
            for name, options in [("default", None), *variants.items()]:
                start = time.perf_counter()
                result = policy_solve(solve, judged.problem, solver, seed, options)
                wall_s = time.perf_counter() - start
                missed = varied._answer_miss(seed, solver, result, tie) is not None
                if missed:
                    missed_seeds[solver, name].append(seed)
                gap = result.fun / judged.reference - 1 if result.success else float("nan")
                verdict = "miss" if missed else "hit"
                print(f"  {solver:9s} {name:14s} {verdict:4s} {gap:+.2e} {wall_s:6.2f} s")
    return missed_seeds


def cost(solve, solvers, problems, variants, repeats: int) -> None:
    """Median wall time per solver and policy over ``problems``, alternated, and ratios."""
    names = ["default", *variants]
    for solver in solvers:
        times = {name: [] for name in names}
        for problem, seed in problems:
            per_name = {name: [] for name in names}
            for _ in range(repeats):
                for name in names:
                    start = time.perf_counter()
                    policy_solve(solve, problem, solver, seed, variants.get(name))
                    per_name[name].append(time.perf_counter() - start)
            for name in names:
                times[name].append(statistics.median(per_name[name]))
        base = sum(times["default"])
        summary = ", ".join(
            f"{name} {sum(times[name]) * 1e3:.0f} ms ({sum(times[name]) / base:.2f}x)"
            for name in names
        )
        print(f"  {solver}: sum of medians over {len(problems)} problems: {summary}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", action="append", help="NAME=JSON solver options")
    parser.add_argument("--seeds", type=int, nargs="*", help="only these known-miss tasks")
    parser.add_argument("--solvers", nargs="+", choices=KNOWN_SOLVERS, default=SOLVERS)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--parts",
        nargs="+",
        choices=("judge", "cost"),
        default=("judge", "cost"),
        help="judge the known misses, time the policies, or both (the default)",
    )
    parser.add_argument(
        "--cost-problems",
        nargs="+",
        choices=("paper", "varied"),
        default=("paper", "varied"),
        help="the problems the cost part times: the paper's cases, the varied tasks, or both",
    )
    args = parser.parse_args()

    warnings.simplefilter("ignore", RuntimeWarning)
    import test_never_miss_varied as varied

    variants = parse_variants(args.variant, varied.MORE_STARTS)

    from delta_ocp.problem import paper_problem
    from delta_ocp.solvers.registry import solve

    print(machine())
    print(f"variants: {json.dumps(variants)}")
    if "judge" in args.parts:
        tasks = known_tasks(varied, set(args.seeds or ()))
        missed_seeds = judge(varied, solve, args.solvers, variants, tasks)
        print(f"\nper solver and policy: misses among these {len(tasks)} tasks")
        for (solver, name), seeds in missed_seeds.items():
            print(f"  {solver:9s} {name:14s} {len(seeds):3d}  {' '.join(map(str, seeds))}")
    if "cost" not in args.parts:
        return
    print(f"\ncost, median of {args.repeats} alternated solves per problem:")
    if "paper" in args.cost_problems:
        paper = [(paper_problem(**kwargs), 0) for kwargs in PAPER_CASES.values()]
        print(" the paper's four cases")
        cost(solve, args.solvers, paper, variants, args.repeats)
    if "varied" in args.cost_problems:
        default_tasks = [(varied.varied_task(seed), seed) for seed in varied.DEFAULT_SEEDS]
        print(" the default run's twelve varied tasks")
        cost(solve, args.solvers, default_tasks, variants, args.repeats)


if __name__ == "__main__":
    main()
