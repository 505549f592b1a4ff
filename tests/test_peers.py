"""Peer solvers: independent references (hand formulas, the peers' own samples, IPOPT)."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

import delta_ocp as dk
from delta_ocp.check.limits import KinematicLimits
from delta_ocp.errors import DeltaOCPError
from delta_ocp.result import SolverStatus
from delta_ocp.solvers.registry import SolverUnavailableError

V_RAD_S, A_RAD_S2, J_RAD_S3 = 10.0, 400.0, 20_000.0


def _paper(acceleration=A_RAD_S2, jerk=None):
    problem = dk.paper_problem(max_acceleration_rad_s2=acceleration, time_bounds_s=(0.01, 0.1))
    if jerk is None:
        return problem
    return dataclasses.replace(problem, limits=KinematicLimits(V_RAD_S, acceleration, jerk))


@pytest.fixture(scope="module")
def optimum():
    """IPOPT's certified optimum per limit set (v only, v + a), the reference below."""
    results = {name: dk.solve(_paper(a), "ipopt") for name, a in (("v", None), ("va", A_RAD_S2))}
    assert all(r.success for r in results.values())
    return results


def _bang_coast_bang_s(distance_rad, v=V_RAD_S, a=A_RAD_S2):
    """Hand formula: rest-to-rest time under |q'| <= v, |q''| <= a (no jerk limit)."""
    d = abs(distance_rad)
    return d / v + v / a if d >= v * v / a else 2.0 * np.sqrt(d / a)


# --- Ruckig -----------------------------------------------------------------------------------

pytest.importorskip("ruckig")


@pytest.mark.parametrize("distance_rad", [0.05, 0.25, 1.0, -0.6])
def test_ruckig_one_joint_matches_bang_coast_bang(distance_rad):
    from delta_ocp.solvers.ruckig_stops import rest_to_rest

    motion = rest_to_rest([0.0], [distance_rad], [V_RAD_S], [A_RAD_S2], [np.inf])
    assert motion.duration == pytest.approx(_bang_coast_bang_s(distance_rad), rel=1e-12)


def test_ruckig_stop_at_each_is_the_sum_of_the_slowest_joints():
    problem = _paper()
    result = dk.solve(problem, "ruckig")
    steps = np.abs(np.diff(problem.knots_rad, axis=0))  # (segments, joints)
    expected = sum(max(_bang_coast_bang_s(d) for d in row) for row in steps)
    assert result.success and result.fun == pytest.approx(expected, rel=1e-12)
    trajectory = result.trajectory
    assert len(trajectory.key_point_breaks) == problem.n_segments + 1
    # At rest at every key point, not only at the ends.
    stops = trajectory.breakpoints_s[list(trajectory.key_point_breaks)]
    assert np.max(np.abs(trajectory.velocity(stops))) < 1e-9


# Paper knots h0 -> h4, and two joints whose phase ends differ by a rounding error only
# (a symmetric move, as on the Adept cycle along x: merged breakpoints must not pick the
# phase that is ending).
RUCKIG_MOVES = [("paper", None), ("twins", ([0.0, 0.0, 0.0], [1.0, 0.3, 0.3 * (1 + 1e-15)]))]


@pytest.mark.parametrize(("name", "move"), RUCKIG_MOVES)
def test_ruckig_converter_reproduces_ruckig_samples(name, move):
    from delta_ocp.solvers.ruckig_stops import rest_to_rest, ruckig_pieces
    from delta_ocp.trajectory.piecewise import PiecewisePolynomial

    knots = _paper().knots_rad
    start, target = (knots[0], knots[2]) if move is None else move
    for jerk in (np.inf, J_RAD_S3):
        motion = rest_to_rest(start, target, [V_RAD_S] * 3, [A_RAD_S2] * 3, [jerk] * 3)
        converted = PiecewisePolynomial.from_local(*ruckig_pieces(motion))
        for t in np.linspace(0.0, motion.duration, 397):
            position, velocity, acceleration = motion.at_time(float(t))
            # Without a jerk limit the acceleration jumps at phase boundaries, where
            # either side's value is right: compare it only inside the pieces.
            at_break = np.min(np.abs(converted.breakpoints_s - t)) < 1e-9
            orders = (
                (position, velocity)
                if at_break and jerk == np.inf
                else (position, velocity, acceleration)
            )
            for order, theirs in enumerate(orders):
                ours = converted.evaluate([t], order)[0]
                assert np.max(np.abs(ours - np.array(theirs))) <= 1e-9


def test_ruckig_jerk_limit_and_pick_to_place_reference():
    limited = dk.solve(_paper(jerk=J_RAD_S3), "ruckig")
    unlimited = dk.solve(_paper(), "ruckig")
    assert limited.success and limited.fun > unlimited.fun
    assert limited.jerk_ratio <= 1.0 + 1e-9
    direct = dk.solve(_paper(), "ruckig", options={"mode": "pick_to_place"})
    # A reference that ignores the path is no solution of the task: the certificate
    # cannot see the key points, so it reports it infeasible (its time is the reference).
    assert not direct.success and "ignores the path" in direct.message
    assert direct.certificate.key_point_violation == np.inf
    assert direct.max_violation <= 1e-9  # every rate limit is met
    assert direct.trajectory.key_point_breaks is None and direct.fun < unlimited.fun


def test_ruckig_without_acceleration_limit_says_which_option():
    result = dk.solve(_paper(acceleration=None), "ruckig")
    assert result.status is SolverStatus.SOLVER_ERROR
    assert "max_acceleration_if_unlimited_rad_s2" in result.message
    fallback = {"max_acceleration_if_unlimited_rad_s2": A_RAD_S2}
    assert dk.solve(_paper(acceleration=None), "ruckig", options=fallback).success


# --- TOPP-RA ----------------------------------------------------------------------------------


@pytest.mark.parametrize("parametrizer", ["spline", "const_accel"])
def test_toppra_converters_reproduce_toppra_samples(parametrizer):
    pytest.importorskip("toppra")
    from delta_ocp.solvers import toppra_retime as tr

    problem = _paper()
    options = tr.TOPPRAOptions(
        segment_times_s=(0.08, 0.06, 0.06, 0.08), n_grid_intervals=40, parametrizer=parametrizer
    )
    path, keys, path_motion, _ = tr._path(problem, options, seed=0)
    grid, key_indices = tr._grid(path, np.asarray(keys), options.n_grid_intervals)
    output = tr._retime(problem, path, grid, options.discretization, parametrizer)
    if parametrizer == "spline":
        converted = tr.cubic_spline_to_piecewise(output.cspl, key_indices)
    else:
        converted = tr.const_accel_to_piecewise(path_motion, output, key_indices)
    t = np.linspace(*output.path_interval, 1001)
    for order, theirs in enumerate((output.eval(t), output.evald(t), output.evaldd(t))):
        assert np.max(np.abs(converted.evaluate(t, order) - theirs)) <= 1e-9
    # The key points are passed at the breakpoints the converter names.
    assert np.max(np.abs(converted.key_point_positions() - problem.knots_rad)) <= 1e-12


@pytest.mark.parametrize("parametrizer", ["spline", "const_accel"])
@pytest.mark.parametrize("path", ["spline_optimum", "cubic"])
@pytest.mark.parametrize("limits", ["va", "v"])
def test_toppra_never_slower_than_the_spline_it_retimes(optimum, path, limits, parametrizer):
    pytest.importorskip("toppra")
    problem = _paper(A_RAD_S2 if limits == "va" else None)
    options = {
        "path": path,
        "segment_times_s": list(optimum[limits].x),
        "n_grid_intervals": 60,
        "parametrizer": parametrizer,
    }
    result = dk.solve(problem, "toppra", options=options)
    info = result.info
    assert result.success  # scaled to feasibility, key points at breakpoints
    assert result.fun == pytest.approx(info["scaled_duration_s"], rel=1e-12)
    if path == "spline_optimum":
        assert info["path_duration_s"] == pytest.approx(optimum[limits].fun, rel=1e-6)
    raw = dk.solve(problem, "toppra", options={**options, "scale_to_feasible": False})
    # The grid-feasible motion exceeds the limits between grid points: certified as it is.
    assert raw.fun == pytest.approx(info["unscaled_duration_s"], rel=1e-12)
    assert (raw.status is SolverStatus.NOT_CERTIFIED) == (info["unscaled_max_violation"] > 1e-9)
    if limits == "v" and path == "spline_optimum":
        # A finding, kept visible: with |q'| alone TOPP-RA's path acceleration is
        # unbounded, so between grid points its motion exceeds |q'| by 20-70 % and,
        # scaled to feasibility, it is slower than the optimal spline it retimes.
        assert info["unscaled_velocity_ratio"] > 1.2
        assert result.fun > info["path_duration_s"]
    else:
        assert result.fun <= info["path_duration_s"] * (1 + 1e-9)


# --- population peers -------------------------------------------------------------------------

SMALL_BUDGETS = {
    "differential_evolution": {"population_size": 10, "n_generations": 30},
    "cma_es": {"max_evaluations": 300},
    "pyswarms": {"n_particles": 10, "n_iterations": 30},
}


@pytest.mark.parametrize("solver", sorted(SMALL_BUDGETS))
@pytest.mark.parametrize("limits", ["v", "va"])
def test_population_peers_never_beat_the_certified_optimum(optimum, solver, limits):
    if solver != "differential_evolution":
        pytest.importorskip({"cma_es": "cma", "pyswarms": "pyswarms"}[solver])
    problem = _paper(A_RAD_S2 if limits == "va" else None)
    for seed in (0, 1):
        result = dk.solve(problem, solver, seed=seed, options=SMALL_BUDGETS[solver])
        assert result.nfev > 0
        if result.success:
            assert result.fun >= optimum[limits].fun * (1 - 1e-9)


def test_differential_evolution_runs_the_stated_budget_and_is_seeded():
    options = SMALL_BUDGETS["differential_evolution"]
    first = dk.solve(_paper(), "differential_evolution", seed=3, options=options)
    again = dk.solve(_paper(), "differential_evolution", seed=3, options=options)
    assert first.fun == again.fun and first.nit == 29
    assert first.nfev >= 10 * 30  # population × generations (constraint evaluations)


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["differential_evolution", "cma_es"])
def test_de_and_cma_reach_the_optimum_at_the_pso_budget(optimum, solver):
    # Measured: CMA-ES within 1e-11 of the optimum, DE within 1.5e-5 (seed 0) at 4,000.
    for seed in range(3):
        result = dk.solve(_paper(), solver, seed=seed)
        assert result.success and result.fun == pytest.approx(optimum["va"].fun, rel=5e-5)


# --- packaging --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("solver", "module"),
    [("cma_es", "cma"), ("pyswarms", "pyswarms"), ("toppra", "toppra"), ("ruckig", "ruckig")],
)
def test_missing_peer_package_names_the_extra(monkeypatch, solver, module):
    monkeypatch.setitem(sys.modules, module, None)  # find_spec then reports it missing
    with pytest.raises(SolverUnavailableError) as raised:
        dk.solve(_paper(), solver)
    message = str(raised.value)
    assert message == f'solver {solver} needs {module}: pip install "delta-ocp[peers]"'


@pytest.mark.parametrize(
    ("solver", "options", "named"),
    [
        ("toppra", {"path": "quintic"}, "toppra.path must be one of"),
        ("toppra", {"n_grid_intervals": -1}, "toppra.n_grid_intervals"),
        ("ruckig", {"mode": "fly_by"}, "ruckig.mode must be one of"),
        ("differential_evolution", {"popsize": 2}, "differential_evolution.popsize"),
        ("cma_es", {"penalty_factor": 0.5}, "cma_es.penalty_factor"),
        ("pyswarms", {"penalty": "soft"}, "pyswarms.penalty must be one of"),
    ],
)
def test_peer_options_fail_in_one_line_naming_the_field(solver, options, named):
    with pytest.raises(DeltaOCPError, match=named) as raised:
        dk.solve(_paper(), solver, options=options)
    assert "\n" not in str(raised.value)


def test_runner_skips_a_peer_whose_extra_is_missing(tmp_path, monkeypatch, capsys):
    """Hide cma: the run writes every other row, says which extra to install, exits 0."""
    import importlib.util
    import sys

    from experiments.cli import main
    from experiments.store import read_runs

    real_find_spec = importlib.util.find_spec
    monkeypatch.setitem(sys.modules, "cma", None)
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "cma" else real_find_spec(name, *a),
    )
    config = tmp_path / "c.toml"
    config.write_text(
        'name = "skip"\nplots = false\n[task]\npoints_mm = [[-150, 0, 750], [-150, 0, 800], '
        "[0, 0, 850], [150, 0, 800], [150, 0, 750]]\n[limits]\nmax_velocity_rad_s = 10.0\n"
        "[solvers.improved_pso]\nseeds = 1\nparticles = 4\niterations = 3\n"
        "[solvers.cma_es]\nseeds = 1\n"
    )
    assert main(["run", str(config), "--out", str(tmp_path / "o")]) == 0
    _, rows = read_runs(tmp_path / "o" / "runs.csv")
    assert [r["solver"] for r in rows] == ["improved_pso"]
    skipped = [line for line in capsys.readouterr().err.splitlines() if "cma_es" in line]
    assert len(skipped) == 1 and 'pip install "delta-ocp[peers]"' in skipped[0]
