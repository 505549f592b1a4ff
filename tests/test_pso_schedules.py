"""Coefficient schedules of the improved PSO (Liu et al. 2020, Eq. (19)-(21)) and the baseline.

Truths are hand-computed: sin(pi/2) = 1, sin(pi/4)^2 = 1/2, sin(pi/6)^2 = 1/4.
"""

import re

import numpy as np
import pytest

from pso import (
    ConstantSchedule,
    ImprovedSchedule,
    coefficient_sequence,
    linear_inertia,
    sine_squared_cognitive,
    sine_squared_social,
)

N = 200
EXACT = 1e-15  # the formulas are evaluated in float64; endpoints should be exact up to ulps


def test_improved_endpoints_hand_computed():
    sched = ImprovedSchedule()  # w_max = 0.9, w_min = 0.4
    start, end = sched(0, N), sched(N, N)
    assert start.w == pytest.approx(0.9, abs=EXACT)
    assert end.w == pytest.approx(0.4, abs=EXACT)
    assert start.c1 == pytest.approx(2.0, abs=EXACT)
    assert end.c1 == pytest.approx(0.0, abs=EXACT)
    assert start.c2 == pytest.approx(0.0, abs=EXACT)
    assert end.c2 == pytest.approx(2.0, abs=EXACT)


def test_improved_midpoints_hand_computed():
    # n/N = 1/2: w = 0.65, c1 = c2 = 2 sin^2(pi/4) = 1.
    mid = ImprovedSchedule()(100, 200)
    assert mid.w == pytest.approx(0.65, abs=1e-15)
    assert mid.c1 == pytest.approx(1.0, abs=1e-15)
    assert mid.c2 == pytest.approx(1.0, abs=1e-15)
    # n/N = 1/3: c2 = 2 sin^2(pi/6) = 0.5 and c1 = 2 sin^2(pi/3) = 1.5.
    third = ImprovedSchedule(w_max=1.0, w_min=0.1)(1, 3)
    assert third.c2 == pytest.approx(0.5, abs=1e-15)
    assert third.c1 == pytest.approx(1.5, abs=1e-15)
    assert third.w == pytest.approx(0.7, abs=1e-15)


def test_c1_depends_on_n_typo_fixed():
    # The paper prints (1 - 1/N), which would make c1 constant; we use (1 - n/N).
    values = sine_squared_cognitive(np.arange(N + 1), N)
    assert np.ptp(values) == pytest.approx(2.0, abs=EXACT)


def test_improved_monotonic_and_complementary():
    n = np.arange(N + 1)
    w = linear_inertia(n, N, 0.9, 0.4)
    c1 = sine_squared_cognitive(n, N)
    c2 = sine_squared_social(n, N)
    assert np.all(np.diff(w) < 0)
    assert np.all(np.diff(c1) < 0)
    assert np.all(np.diff(c2) > 0)
    # sin^2(pi/2 - a) = cos^2(a) makes the two learning factors sum to 2.
    np.testing.assert_allclose(c1 + c2, 2.0, atol=1e-14, rtol=0)
    # w is exactly linear: constant first difference -(0.9 - 0.4)/N.
    np.testing.assert_allclose(np.diff(w), -0.5 / N, atol=1e-15, rtol=0)


def test_constant_schedule_defaults_clerc_kennedy():
    for n in (0, 57, N):
        c = ConstantSchedule()(n, N)
        assert (c.w, c.c1, c.c2) == (0.7298, 1.49618, 1.49618)


@pytest.mark.parametrize("n", [-1, N + 1])
def test_schedule_rejects_n_out_of_range(n):
    with pytest.raises(ValueError, match=r"n must be in \[0, n_iterations=200\]"):
        ImprovedSchedule()(n, N)
    with pytest.raises(ValueError, match="n must be in"):
        ConstantSchedule()(n, N)


def test_schedule_validation_names_field():
    with pytest.raises(ValueError, match=re.escape("w_min must be <= w_max=0.5, got 0.6")):
        ImprovedSchedule(w_max=0.5, w_min=0.6)
    with pytest.raises(ValueError, match=re.escape("w_min must be >= 0.0, got -0.1")):
        ImprovedSchedule(w_min=-0.1)
    with pytest.raises(ValueError, match=re.escape("c1 must be >= 0.0, got -1")):
        ConstantSchedule(c1=-1)
    with pytest.raises(ValueError, match="n_iterations must be >= 1, got 0"):
        linear_inertia(0, 0, 0.9, 0.4)


@pytest.mark.parametrize("schedule", [ImprovedSchedule(), ConstantSchedule(w=0.5, c1=1.0, c2=3.0)])
@pytest.mark.parametrize("n_iterations", [1, 7, N])
def test_vectorised_sequence_equals_per_update_calls(schedule, n_iterations):
    sequence = coefficient_sequence(schedule, n_iterations)
    assert len(sequence) == n_iterations
    for n, coefficients in enumerate(sequence):
        assert coefficients == schedule(n, n_iterations)
        assert all(type(getattr(coefficients, k)) is float for k in ("w", "c1", "c2"))


def test_sequence_rejects_a_bad_table():
    class Broken:
        def table(self, n_iterations):
            w = np.full(n_iterations, 0.5)
            w[3] = np.inf
            return w, np.ones(n_iterations), np.ones(n_iterations)

    with pytest.raises(ValueError, match=re.escape("w must be finite, got inf at n=3")):
        coefficient_sequence(Broken(), 5)
    with pytest.raises(ValueError, match=re.escape("c1 must have shape (5,), got (4,)")):
        coefficient_sequence(
            type("Short", (), {"table": lambda self, n: (np.ones(n), np.ones(4), np.ones(n))})(), 5
        )
