"""IPOPT's starts on two Python threads against one after the other (an idea of issue 12).

The default solve runs its starts one after the other; on a 2-core machine two threads
could halve its wall time if CasADi let go of the GIL inside a call. Usage::

    python benchmarks/bench_ipopt_threads.py [--repeats 5]

Prints, side by side in one run:

- the GIL probe: a small CasADi function called 4,000 times by each of two threads,
  against the same calls one after the other (about 2x faster if a call released the
  GIL, slower if it holds it);
- per paper case, the default policy's starts (``_run_start``, the exchange loop of each
  start as the solver runs it) one after the other against shared out over two threads,
  each thread with its own built NLPs (one built solver called from two threads at once
  crashes the process: its memory is not per thread); medians and minima, and whether
  every start's certified total is the same both ways.

CasADi's own threads (``Function.map(n, "thread", 2)`` of the solver) would run the
solves in parallel outside Python, but a mapped solver returns no per-instance IPOPT
status, which the verdict needs (INFEASIBLE, the iteration cap, the fallback rule).
"""

from __future__ import annotations

import argparse
import os
import threading
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before CasADi loads, as the workers

import casadi as ca
import numpy as np
from _timing import machine
from bench_ipopt import PAPER_CASES

from delta_ocp.problem import paper_problem
from delta_ocp.solvers.segment_nlp import build, solve


def _on_threads(jobs) -> float:
    """Run the callables of ``jobs`` each on its own thread; return the wall seconds."""
    threads = [threading.Thread(target=job) for job in jobs]
    start = time.perf_counter()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return time.perf_counter() - start


def gil_probe(calls: int = 4_000) -> tuple[float, float]:
    """(one after the other, two threads) seconds for ``calls`` calls of two functions."""
    x = ca.MX.sym("x", 200)
    functions = [
        ca.Function(f"f{k}", [x], [ca.sum1((x - 1) ** 4) + ca.sum1(ca.sin(x) ** 2)])
        for k in range(2)
    ]
    ones = ca.DM.ones(200)

    def job(function):
        return lambda: [function(ones) for _ in range(calls)]

    start = time.perf_counter()
    for function in functions:
        job(function)()
    sequential = time.perf_counter() - start
    return sequential, _on_threads([job(function) for function in functions])


def _own_nlps(problem, options):
    """Two sets of built NLPs, each holding its own solvers (the build cache cleared)."""
    sets = []
    for _ in range(2):
        build.cached_segment_time_nlp.cache_clear()
        nlps = solve._LayeredNLPs(problem, options)
        rows = solve._start_rows(problem, None, options)
        solve._run_all_starts(problem, nlps, rows, options)  # builds every capacity used
        sets.append(nlps)
    return sets


def _every_other(problem, sets, rows, options, outcomes, k):
    """A job running starts k, k + 2, ... on NLP set k into ``outcomes``."""

    def run():
        for i in range(k, len(rows), 2):
            outcomes[i] = solve._run_start(problem, sets[k], rows[i], options)

    return run


def case_times(problem, repeats: int):
    """Per repeat, the sequential and threaded seconds of the default starts."""
    options = solve.IpoptOptions()
    rows = solve._start_rows(problem, None, options)
    sets = _own_nlps(problem, options)
    sequential, threaded, same = [], [], True
    for _ in range(repeats):
        start = time.perf_counter()
        alone, _ = solve._run_all_starts(problem, sets[0], rows, options)  # as the solver
        sequential.append(time.perf_counter() - start)
        shared = [None] * len(rows)
        threaded.append(
            _on_threads([_every_other(problem, sets, rows, options, shared, k) for k in (0, 1)])
        )
        same &= [o.best.total_s for o in alone] == [o.best.total_s for o in shared]
    return np.array(sequential), np.array(threaded), same, len(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(machine())
    sequential, threaded = gil_probe()
    print(
        f"GIL probe, 2 x 4,000 calls: one after the other {sequential:.3f} s, "
        f"two threads {threaded:.3f} s (ratio {threaded / sequential:.2f})"
    )
    print(
        f"{'case':28} starts  sequential ms (median, min)  two threads ms (median, min)"
        "  ratio  same totals"
    )
    for label, kwargs in PAPER_CASES.items():
        seq, thr, same, n = case_times(paper_problem(**kwargs), args.repeats)
        print(
            f"{label:28} {n:6}  {1e3 * np.median(seq):9.1f} {1e3 * seq.min():9.1f}"
            f"                 {1e3 * np.median(thr):9.1f} {1e3 * thr.min():9.1f}"
            f"                  {np.median(thr) / np.median(seq):5.2f}  {same}"
        )


if __name__ == "__main__":
    main()
