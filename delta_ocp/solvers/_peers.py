"""What the peer solvers share: a counted exact evaluation and the best feasible point seen.

The population peers (differential evolution, CMA-ES, PySwarms) see the same batched
exact objective and violation as the project's swarms (:meth:`SegmentTimeProblem.evaluate`),
and each returns the best time vector the exact checker passed (``max_violation <= 0``)
among everything it evaluated, or, if it never saw one, its own final answer. The
registry certifies whatever is returned.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..problem import SegmentTimeProblem
from ..result import RawSolution
from .options import OptionsError

__all__ = ["CountedEvaluation", "check_choice", "segment_time_answer"]


def check_choice(name: str, value, choices: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``choices`` (a one-line error otherwise)."""
    if value not in choices:
        raise OptionsError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
    return value


@dataclass
class CountedEvaluation:
    """``problem.evaluate`` that counts time vectors and keeps the best feasible one."""

    problem: SegmentTimeProblem
    n_evaluations: int = 0
    best_feasible_s: np.ndarray | None = None
    best_feasible_total_s: float = np.inf
    history_best_s: list[float] = field(default_factory=list)

    def __call__(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (total time (B,), violation clipped at 0 (B,)) for a batch (B, n)."""
        times = np.atleast_2d(np.asarray(times_s, dtype=float))
        evaluation = self.problem.evaluate(times)
        violation = np.maximum(evaluation.check.max_violation, 0.0)
        self.n_evaluations += times.shape[0]
        total = evaluation.total_time_s
        feasible = evaluation.check.max_violation <= 0.0
        if np.any(feasible):
            best = int(np.argmin(np.where(feasible, total, np.inf)))
            if total[best] < self.best_feasible_total_s:
                self.best_feasible_total_s = float(total[best])
                self.best_feasible_s = times[best].copy()
        self.history_best_s.append(self.best_feasible_total_s)
        return total, violation

    def answer(self, fallback_s) -> tuple[np.ndarray, str]:
        """Return (the best feasible point seen, or ``fallback_s``; which one it is)."""
        if self.best_feasible_s is not None:
            return self.best_feasible_s, "best feasible point evaluated"
        return np.asarray(fallback_s, dtype=float), "no feasible point evaluated: final point"


def segment_time_answer(
    problem: SegmentTimeProblem, counted: CountedEvaluation, fallback_s, *, nit: int, info: dict
) -> RawSolution:
    """Return the RawSolution of a segment-time peer (the registry certifies it)."""
    times, which = counted.answer(fallback_s)
    times = np.clip(times, problem.lower_bounds_s, problem.upper_bounds_s)
    return RawSolution.from_segment_times(
        problem,
        times,
        nit=nit,
        nfev=counted.n_evaluations,
        message=which,
        history={"best_feasible_total_s": np.array(counted.history_best_s)},
        info=info,
    )
