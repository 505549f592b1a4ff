"""IPOPT option variants against the shipped options, each in its own fresh process.

Run: python benchmarks/bench_ipopt_options.py [--rounds 2] [--variant JSON ...]

Each variant is a JSON object of nlpsol options added to ``IPOPT_OPTIONS`` (the cold
and the warm solvers both get them), e.g. ``'{"ipopt.mu_oracle": "probing"}'``. A
key prefixed ``warm.`` goes to the warm solver only (``WARM_START_OPTIONS``), e.g.
``'{"warm.ipopt.mu_strategy": "monotone"}'``; a key prefixed ``solve.`` is a keyword
of ``solve_ipopt`` instead (the NLP's shape or the start policy), e.g.
``'{"solve.n_grid_intervals": 1}'``. The default variants are the ones
measured in the seventh pass of issue 12. Every round
runs the base and then each variant, each in a new Python process (the NLP is built
with the options, so a process serves one variant), with CasADi's OpenBLAS on one
thread as the tests and workers run it.

A process solves the paper's four cases, two seeded random tasks of 4, 8 and 16
segments (``bench_ipopt.random_task``) and six varied tasks (``VARIED_SEEDS``: other
robots, families down to one segment, jerk limits; the generator of
``tests/test_never_miss_varied.py``) with the default policy, once to build and
twice timed. Per group it prints the median of the best-of-two wall times, the median
IPOPT iterations, the largest relative difference of the certified totals from the
base's (a variant that is faster but lands elsewhere is not the same solver), how
many of the group's tasks the variant solves worse (a total more than 1e-9 above the
base's, or uncertified where the base certifies), and the
sum of the group's first solves, which build the NLPs (for variants that change the
build, e.g. CasADi's C code generation:
``'{"jit": true, "compiler": "shell", "jit_options": {"flags": ["-O0"]}}'``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_VARIANTS = (
    {"ipopt.mu_oracle": "probing"},
    {"ipopt.mu_oracle": "loqo"},
    {"ipopt.mumps_scaling": 0, "ipopt.mumps_permuting_scaling": 0},
)

#: Prefix of a variant's key that applies to the warm solver only (the exchange's re-solves).
WARM_ONLY = "warm."
#: Prefix of a variant's key that is a keyword argument of ``solve_ipopt``.
SOLVE_KEYWORD = "solve."

GROUPS = ("paper", "random 4", "random 8", "random 16", "varied")

#: The varied group: tasks of ``tests/test_never_miss_varied.py`` (other robots and
#: limits). 34102: 3 segments, v + a; 34103: 16 segments, v + j; 34104 and 34106: one
#: segment (v + j, v); 34109: 8 segments, v + a + j; 34112: 6 segments, v + a. One grid
#: interval (``solve.n_grid_intervals`` 1), 18-28 % faster on the other groups, took
#: 0.41 s instead of 0.04 s on 34106 and, solved with the task's own seed, ended 8.1e-7
#: above seven intervals on 34112 (here, with seed 0, one task of six 4e-5 above).
VARIED_SEEDS = (34_102, 34_103, 34_104, 34_106, 34_109, 34_112)
#: A variant's total above the base's by more than this (relative) counts as worse.
WORSE = 1e-9


def _problems(groups=GROUPS):
    """(group, problem) of every benchmark task of the ``groups``."""
    here = Path(__file__).resolve().parent
    sys.path.insert(0, str(here))
    from bench_ipopt import PAPER_CASES, random_task

    from delta_ocp.problem import paper_problem

    problems = [("paper", paper_problem(**kw)) for kw in PAPER_CASES.values()]
    for n in (4, 8, 16):
        problems += [(f"random {n}", random_task(n, seed)) for seed in range(2)]
    if "varied" in groups:
        sys.path.insert(0, str(here.parent / "tests"))
        from test_never_miss_varied import varied_task

        problems += [("varied", varied_task(seed)) for seed in VARIED_SEEDS]
    return [(group, problem) for group, problem in problems if group in groups]


def child(options: dict) -> None:
    """Solve every problem with ``options`` added; print one JSON line of results."""
    import warnings

    warnings.simplefilter("ignore")
    from delta_ocp.solvers.segment_nlp import build

    keywords = {"seed": 0}
    for key, value in options.items():
        if key.startswith(SOLVE_KEYWORD):
            keywords[key.removeprefix(SOLVE_KEYWORD)] = value
        elif key.startswith(WARM_ONLY):
            build.WARM_START_OPTIONS[key.removeprefix(WARM_ONLY)] = value
        else:
            build.IPOPT_OPTIONS[key] = value
    from delta_ocp.solvers.segment_nlp.solve import solve_ipopt

    rows = []
    for group, problem in _problems():
        start = time.perf_counter()
        solve_ipopt(problem, **keywords)  # builds every NLP this problem needs
        first_s = time.perf_counter() - start
        walls, result = [], None
        for _ in range(2):
            result = solve_ipopt(problem, **keywords)
            walls.append(result.wall_time_s)
        total = result.fun if result.success else float("nan")
        rows.append(
            {
                "group": group,
                "first_s": first_s,
                "wall_s": min(walls),
                "nit": result.nit,
                "total_s": total,
            }
        )
    print(json.dumps(rows))


def _run_child(options: dict) -> list[dict]:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    command = [sys.executable, __file__, "--child", json.dumps(options)]
    output = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    return json.loads(output.stdout.strip().splitlines()[-1])


def _worse(total_s: float, base_s: float) -> bool:
    """Whether a variant's total (NaN: not certified) is worse than the base's."""
    if np.isnan(total_s):
        return not np.isnan(base_s)
    return bool(total_s > base_s * (1.0 + WORSE))


def _summary(rows: list[dict], base: list[dict]) -> str:
    parts = []
    for group in GROUPS:
        mine = [r for r in rows if r["group"] == group]
        theirs = [b for b in base if b["group"] == group]
        pairs = list(zip(mine, theirs, strict=True))
        gaps = [abs(r["total_s"] / b["total_s"] - 1.0) for r, b in pairs]
        gap = max((g for g in gaps if not np.isnan(g)), default=np.nan)
        worse = sum(_worse(r["total_s"], b["total_s"]) for r, b in pairs)
        wall = np.median([r["wall_s"] for r in mine]) * 1e3
        nit = int(np.median([r["nit"] for r in mine]))
        first = sum(r["first_s"] for r in mine)
        parts.append(
            f"{group}: {wall:.0f} ms {nit} it, totals {gap:.0e}, worse {worse}/{len(pairs)}, "
            f"first {first:.1f} s"
        )
    return " | ".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--variant", action="append", type=json.loads, default=None)
    parser.add_argument("--child", type=json.loads, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(args.child)
        return
    from _timing import machine

    print(machine())
    variants = args.variant or list(DEFAULT_VARIANTS)
    for round_number in range(1, args.rounds + 1):
        base = _run_child({})
        print(f"round {round_number} base {{}}: {_summary(base, base)}", flush=True)
        for options in variants:
            rows = _run_child(options)
            print(f"round {round_number} {json.dumps(options)}: {_summary(rows, base)}", flush=True)


if __name__ == "__main__":
    main()
