"""Families with free coefficients: every member meets every condition (checked from scratch)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import reference_local_coefficients

from delta_ocp.errors import DegreeSequenceError
from delta_ocp.trajectory.family import spline_family
from delta_ocp.trajectory.polynomial import derivative, horner

FREE_FAMILIES = {(4, 4, 4, 4): 2, (4, 5, 5, 4): 4, (5, 5, 5, 5): 6, (5, 4, 5): 3}


def _conditions_residual(coefficients, times, knots):
    """Largest violation of rest, knot and C2 conditions, evaluated in physical time."""
    worst = 0.0
    n = times.size
    for k in range(n):
        c = np.swapaxes(coefficients[k], 0, 1)  # (J, D + 1)
        start, end = (horner(c, np.array([[s]]))[..., 0] for s in (0.0, 1.0))
        worst = max(worst, np.max(np.abs(start - knots[k])), np.max(np.abs(end - knots[k + 1])))
        for order in (1, 2):
            d = derivative(c, order)
            at_start = horner(d, np.array([[0.0]]))[..., 0] / times[k] ** order
            at_end = horner(d, np.array([[1.0]]))[..., 0] / times[k] ** order
            if k == 0:
                worst = max(worst, np.max(np.abs(at_start)))
            if k == n - 1:
                worst = max(worst, np.max(np.abs(at_end)))
            if k < n - 1:
                nxt = derivative(np.swapaxes(coefficients[k + 1], 0, 1), order)
                right = horner(nxt, np.array([[0.0]]))[..., 0] / times[k + 1] ** order
                scale = max(1.0, np.max(np.abs(at_end)))
                worst = max(worst, np.max(np.abs(at_end - right)) / scale)
    return worst


@pytest.mark.parametrize(("degrees", "n_free"), FREE_FAMILIES.items())
def test_every_member_meets_the_conditions(degrees, n_free):
    family = spline_family(degrees)
    assert family.n_free == n_free
    rng = np.random.default_rng(sum(degrees))
    for _ in range(20):
        times = rng.uniform(0.02, 0.5, size=len(degrees))
        knots = rng.uniform(-0.7, 1.3, size=(len(degrees) + 1, 3))
        free = rng.normal(scale=0.5, size=(1, n_free, 3))
        for z in (None, free):
            coefficients = family.coefficients(times, knots, z)[0]
            assert _conditions_residual(coefficients, times, knots) < 1e-9


def test_free_coordinates_span_distinct_members():
    family = spline_family((4, 4, 4, 4))
    times, knots = np.full(4, 0.1), np.linspace(0.0, 1.0, 15).reshape(5, 3)
    base = family.coefficients(times, knots)
    moved = family.coefficients(times, knots, np.ones((1, 2, 3)))
    # An orthonormal basis: moving z by 1 in each coordinate moves a by sqrt(2) per joint.
    change = np.linalg.norm((moved - base).reshape(-1, 3), axis=0)
    assert np.allclose(change, np.sqrt(2.0), rtol=1e-12)


@pytest.mark.parametrize("degrees", [(4, 3, 3, 4), (4, 3, 4), (3, 5, 3)])
def test_square_families_match_the_independent_local_time_solve(degrees):
    family = spline_family(degrees)
    assert family.n_free == 0
    rng = np.random.default_rng(5)
    times = rng.uniform(0.05, 0.2, size=len(degrees))
    knots = rng.uniform(-0.5, 1.0, size=(len(degrees) + 1, 3))
    coefficients = family.coefficients(times, knots)[0]
    for k, local in enumerate(reference_local_coefficients(knots, times, degrees)):
        scaled = local * (times[k] ** np.arange(local.shape[0]))[:, None]
        assert np.allclose(coefficients[k, : local.shape[0]], scaled, atol=1e-10)
    with pytest.raises(DegreeSequenceError, match="no free coefficients"):
        family.coefficients(times, knots, np.ones((1, 1, 3)))


def test_too_few_unknowns_is_an_error():
    with pytest.raises(DegreeSequenceError, match="condition"):
        spline_family((3, 3, 3, 3))


def _integrated_square(coefficients, times, order):
    """Integral of (d^r q / dt^r)^2 by adaptive quadrature of the motion (independent)."""
    from scipy.integrate import quad

    from delta_ocp.trajectory.piecewise import PiecewisePolynomial

    motion = PiecewisePolynomial(np.concatenate([[0.0], np.cumsum(times)]), coefficients)
    breaks = motion.breakpoints_s
    return sum(
        quad(lambda t: float(np.sum(motion.evaluate([t], order) ** 2)), a, b, epsabs=0, limit=200)[
            0
        ]
        for a, b in itertools.pairwise(breaks)
    )


@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize("degrees", [(4, 4, 4, 4), (4, 5, 5, 4), (5, 5, 5, 5)])
def test_the_rule_minimises_the_integrated_square_against_quadrature(degrees, order):
    family = spline_family(degrees)
    rng = np.random.default_rng(order + sum(degrees))
    times = rng.uniform(0.03, 0.1, size=4)
    knots = rng.uniform(-0.5, 1.0, size=(5, 3))
    best = family.minimum_jerk_free(times, knots, order)
    coefficients = family.coefficients(times, knots, best)[0]
    assert _conditions_residual(coefficients, times, knots) < 1e-9
    cost = _integrated_square(coefficients, times, order)
    # the Gram matrix reproduces the quadrature ...
    flat = np.concatenate([coefficients[k, : d + 1] for k, d in enumerate(degrees)])
    gram = family.derivative_gram(times, order)[0]
    assert np.einsum("nj,nm,mj->", flat, gram, flat) == pytest.approx(cost, rel=1e-9)
    # ... and every other member (z = 0, random z) costs more
    for z in (np.zeros_like(best), best + rng.normal(scale=0.05, size=best.shape)):
        other = family.coefficients(times, knots, z)[0]
        assert _integrated_square(other, times, order) > cost * (1 + 1e-9)


def test_the_problem_rule_is_the_one_its_spline_and_its_evaluation_use():
    import delta_ocp as dk

    for acceleration, order in ((None, 1), (400.0, 2)):
        problem = dk.SegmentTimeProblem(
            np.array(dk.PAPER_KEY_POINTS_MM),
            dk.KinematicLimits(10.0, acceleration),
            (0.01, 0.1),
            degrees=(4, 4, 4, 4),
        )
        assert problem.free_rule_order == order
        times = np.array([0.04, 0.09, 0.085, 0.035])
        certificate = problem.certify(problem.spline(times), times)
        swarm = problem.evaluate(times[None]).check
        assert swarm.velocity_ratio[0] == pytest.approx(certificate.velocity_ratio, rel=1e-12)
        z = spline_family((4, 4, 4, 4)).minimum_jerk_free(times, problem.knots_rad, order)
        expected = spline_family((4, 4, 4, 4)).coefficients(times, problem.knots_rad, z)[0]
        assert np.allclose(problem.spline(times).coefficients, expected, atol=1e-12)
