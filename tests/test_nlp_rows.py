"""Every constraint row of the built segment-time NLP against numpy.polynomial.

The NLP builds its rows as whole-matrix CasADi expressions (Horner over all joints and
slots at once); here each row is recomputed one at a time from the spline's
coefficients with ``numpy.polynomial.polynomial`` (polyder, polyval), at the grid
point or slot it stands for, and for corrected slots at the safeguarded Newton point
written out in NumPy. The equality rows must vanish at the spline's coefficients.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import numpy.polynomial.polynomial as P
import pytest

from delta_ocp.solvers.segment_nlp.build import (
    ANGLE_ORDER,
    KNOT_EDGE,
    RANGE_END_OPTIONS,
    SLOT_WINDOW,
    _grid_points,
    build_segment_time_nlp,
    knots_at_range_end,
)
from delta_ocp.trajectory.spline_system import solve_coefficients

SHAPES = [
    ((4, 3, 3, 4), (1,), 2, True),
    ((4, 3, 3, 4), (1, 2), 1, False),
    ((4, 3, 4), (1, 2, 3), 2, True),
    ((3, 5, 3), (1, 2), 1, True),
    ((5,), (1, 2, 3), 1, False),
    ((4, 3, 3, 3, 3, 4), (1, 2), 2, True),
]


def _value(c, order, s, time):
    value = P.polyval(s, P.polyder(c, order)) if order <= len(c) - 1 else 0.0 * s
    return value if order == ANGLE_ORDER else value / time**order


def _corrected(c, order, slot):
    slope = P.polyval(slot, P.polyder(c, order + 1)) if order + 1 < len(c) else 0.0
    curvature = P.polyval(slot, P.polyder(c, order + 2)) if order + 2 < len(c) else 0.0
    step = -slope * curvature / (curvature**2 + 1e-18)
    window = min(slot, 1.0 - slot, SLOT_WINDOW)
    return slot + window * np.tanh(step / window)


def _expected_rows(nlp, coefficients, times, slot_layers, n_layers_built):
    """The rows after the equalities, in the NLP's order, computed one by one."""
    rows = []
    degrees, n = nlp.degrees, nlp.n_segments
    orders = (ANGLE_ORDER, *nlp.active_orders)
    for k, degree in enumerate(degrees):
        for r in orders:
            for j in range(nlp.n_joints):
                c = coefficients[k, : degree + 1, j]
                rows += [_value(c, r, s, times[k]) for s in _grid_points(degree, r, k, n, nlp.grid)]
    for layer in range(n_layers_built):
        offset = 0
        for k, r, count in nlp.slot_counts:
            block = slot_layers[layer][offset : offset + count * nlp.n_joints]
            offset += count * nlp.n_joints
            for j in range(nlp.n_joints):
                c = coefficients[k, : degrees[k] + 1, j]
                for i in range(count):
                    slot = block[j * count + i]
                    point = _corrected(c, r, slot) if nlp.slot_correction else slot
                    rows.append(_value(c, r, point, times[k]))
    return np.array(rows)


@pytest.mark.parametrize(("degrees", "orders", "layers", "correction"), SHAPES)
def test_rows_equal_numpy_polynomial_evaluation(degrees, orders, layers, correction):
    nlp = build_segment_time_nlp(degrees, orders, 3, 7, layers, correction)
    rng = np.random.default_rng(len(degrees) * 10 + layers)
    g_function = nlp.solver.get_function("nlp_g")
    for _ in range(3):
        times = rng.uniform(0.03, 0.4, len(degrees))
        knots = rng.uniform(-0.6, 1.2, (len(degrees) + 1, 3))
        coefficients = solve_coefficients(times[None], knots, degrees, method="lu")[0]
        stacked = np.concatenate([coefficients[k, : d + 1] for k, d in enumerate(degrees)])
        slot_layers = [rng.uniform(0.02, 0.98, nlp.n_slots) for _ in range(layers)]
        x = nlp.pack_x(times, stacked)
        p = nlp.pack_parameters(knots, slot_layers)
        g = np.asarray(g_function(x, p)).ravel()
        np.testing.assert_allclose(g[: nlp.n_equalities], 0.0, atol=1e-11)
        expected = _expected_rows(nlp, coefficients, times, slot_layers, layers)
        assert g.size - nlp.n_equalities == expected.size
        np.testing.assert_allclose(g[nlp.n_equalities :], expected, rtol=1e-11, atol=1e-11)


def test_knots_at_range_end_marks_the_key_points_within_1e_6_of_the_width():
    lower, upper = -0.5, 1.5  # width 2 rad: the margin is 2e-6 rad
    knots = np.array([[-0.5, 0.0], [-0.5 + 1.9e-6, 1.5 - 1.9e-6], [-0.5 + 2.1e-6, 1.5]])
    marked = knots_at_range_end(knots, (lower, upper))
    assert marked.tolist() == [[True, False], [True, True], [False, True]]


def test_angle_slots_next_to_a_key_point_on_the_range_end_are_neutral():
    """A quartic whose q' has roots 5e-7, 0.4 and 1 - 5e-7 (written from its roots, not
    by the NLP's code): next to a key point marked as on the range's end, the root
    within KNOT_EDGE of it gets the neutral point; unmarked, every root is a slot; the
    velocity slots and the other joints do not change."""
    nlp = build_segment_time_nlp((4, 3, 4), (1,), n_joints=2, n_slot_layers=1)
    edge = 0.5 * KNOT_EDGE
    slope = P.polyfromroots([edge, 0.4, 1.0 - edge])  # q' lowest power first
    angle = P.polyint(slope)
    coefficients = np.zeros((3, 5, 2))
    coefficients[:, :, 0] = angle
    coefficients[:, :, 1] = angle
    coefficients[1, 4, :] = 0.0  # the middle segment is a cubic: its own roots
    plain = nlp.slot_values(coefficients)
    at_start = np.zeros((4, 2), dtype=bool)
    at_start[0, 0] = True  # key point 0, joint 0: the first segment's start
    marked = nlp.slot_values(coefficients, at_start)
    neutral = 0.5 / (nlp.grid.size - 1)
    first_angle_block = plain[:3]  # (segment 0, order 0), joint 0's three slots
    assert sorted(first_angle_block) == pytest.approx([edge, 0.4, 1.0 - edge], abs=1e-12)
    changed = np.flatnonzero(marked != plain)
    assert changed.size == 1 and plain[changed[0]] == pytest.approx(edge, abs=1e-12)
    assert marked[changed[0]] == neutral
    at_both = at_start.copy()
    at_both[1, 0] = True  # key point 1 ends segment 0 and starts segment 1
    both = nlp.slot_values(coefficients, at_both)
    assert sorted(both[:3]) == pytest.approx(sorted([neutral, 0.4, neutral]), abs=1e-12)
    assert np.array_equal(both[3:6], plain[3:6])  # joint 1 unmarked
    assert np.array_equal(nlp.slot_values(coefficients, np.zeros((4, 2), bool)), plain)


def test_only_a_task_with_a_key_point_on_a_range_end_gets_relaxed_bounds():
    """The paper task as it is (key points inside the range) keeps IPOPT's exact bounds;
    with the range's upper end moved onto its highest key point it is solved on NLPs
    built with RANGE_END_OPTIONS (cold and warm)."""
    from delta_ocp.problem import paper_problem
    from delta_ocp.solvers.segment_nlp.solve import IpoptOptions, _LayeredNLPs

    inside = paper_problem()
    nlps = _LayeredNLPs(inside, IpoptOptions())
    assert not nlps.relaxed_bounds
    assert nlps(1).options["cold"]["ipopt.bound_relax_factor"] == 0.0
    lower, _ = inside.geometry.joint_limits_rad
    top = float(inside.knots_rad.max())
    on_end = replace(inside, geometry=replace(inside.geometry, joint_limits_rad=(lower, top)))
    nlps = _LayeredNLPs(on_end, IpoptOptions())
    assert nlps.relaxed_bounds
    for kind in ("cold", "warm"):
        relax = nlps(1).options[kind]["ipopt.bound_relax_factor"]
        assert relax == RANGE_END_OPTIONS["ipopt.bound_relax_factor"] > 0.0
