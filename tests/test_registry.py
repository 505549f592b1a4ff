"""The solver registry: a new solver is one module plus one registration, certified centrally."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

import delta_ocp as dk
from delta_ocp.errors import DeltaOCPError
from delta_ocp.result import RawSolution, SolverStatus
from delta_ocp.solvers import registry
from delta_ocp.solvers.registry import SolverSpec, SolverUnavailableError
from experiments.cli import main
from experiments.config import ConfigError, parse_config
from experiments.store import read_runs


@dataclass(frozen=True)
class UpperOptions:
    """A trivial solver's options: which fraction of the upper bound to use."""

    fraction: float = 1.0

    def __post_init__(self):
        if not (isinstance(self.fraction, float | int) and 0.0 < self.fraction <= 1.0):
            raise ValueError(f"fraction must be in (0, 1], got {self.fraction!r}")


def _all_upper(problem, options, seed):
    times = problem.upper_bounds_s * options.fraction
    # The message claims success whatever happens: the registry must not believe it.
    return RawSolution(
        trajectory=problem.spline(times), x=times, segment_times_s=times, message="success!"
    )


@pytest.fixture
def all_upper():
    spec = registry.register(
        SolverSpec("all_upper", "all at the upper bound", UpperOptions, _all_upper)
    )
    yield spec
    registry._registered.pop("all_upper", None)


def _dense_velocity_peak(spline, num=20001):
    """Independent of the exact checker: |q'| on a dense grid (a lower bound of the peak)."""
    return float(np.max(np.abs(spline.sample(num)["velocity_rad_s"])))


CONFIG = """
name = "registry_test"
plots = false
[task]
points_mm = [[-150, 0, 750], [-150, 0, 800], [0, 0, 850], [150, 0, 800], [150, 0, 750]]
[limits]
max_velocity_rad_s = {velocity}
segment_time_bounds_s = [0.05, 0.1]
[solvers.all_upper]
seeds = 2
fraction = {fraction}
"""


@pytest.mark.parametrize("velocity", [3.0, 10.0])
def test_trivial_solver_runs_through_the_cli_with_no_other_change(all_upper, tmp_path, velocity):
    config = tmp_path / "c.toml"
    config.write_text(CONFIG.format(velocity=velocity, fraction=1.0))
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out), "--no-plots"]) == 0
    _, rows = read_runs(out / "runs.csv")
    assert [r["solver"] for r in rows] == ["all_upper", "all_upper"]
    problem = parse_config(config.read_text()).problem("task0-limits0")
    spline = problem.spline(problem.upper_bounds_s)
    dense = _dense_velocity_peak(spline)
    for row in rows:
        assert float(row["total_time_s"]) == pytest.approx(0.4, rel=1e-15)
        # 10 rad/s is ample at 0.1 s per segment and 3 rad/s is not, by a wide margin
        # either way, so the dense sample decides the verdict independently.
        assert abs(dense / velocity - 1.0) > 0.05
        assert (row["feasible"] == "true") == (dense < velocity)
        assert row["status"] == ("success" if dense < velocity else "not_certified")


def test_registry_not_the_solver_decides_success(all_upper):
    problem = dk.paper_problem(max_velocity_rad_s=1.0)  # far too slow for 0.1 s segments
    result = dk.solve(problem, "all_upper")
    assert result.status is SolverStatus.NOT_CERTIFIED and not result.success
    assert result.message == "success!"
    assert result.max_violation > 0.5
    assert result.certificate.velocity_ratio == pytest.approx(result.velocity_ratio)


def test_options_are_validated_with_the_solver_and_key_named(all_upper):
    problem = dk.paper_problem()
    with pytest.raises(DeltaOCPError, match=r"all_upper\.fractoin is not an option"):
        dk.solve(problem, "all_upper", options={"fractoin": 0.5})
    with pytest.raises(DeltaOCPError, match=r"all_upper\.fraction must be in"):
        dk.solve(problem, "all_upper", options={"fraction": 2.0})


def test_unknown_solver_lists_the_registered_ones():
    with pytest.raises(DeltaOCPError, match="improved_pso, standard_pso, ipopt"):
        dk.solve(dk.paper_problem(), "simulated_annealing")


def test_missing_optional_dependency_names_the_extra():
    spec = SolverSpec(
        "needs_peer",
        "peer",
        UpperOptions,
        _all_upper,
        requires=("no_such_module_xyz",),
        extra="peers",
    )
    registry.register(spec)
    try:
        with pytest.raises(SolverUnavailableError, match=r'pip install "delta-ocp\[peers\]"'):
            dk.solve(dk.paper_problem(), "needs_peer")
    finally:
        registry._registered.pop("needs_peer")


def test_solver_exception_is_a_solver_error_result():
    def broken(problem, options, seed):
        raise RuntimeError("IPOPT exploded")

    registry.register(SolverSpec("broken", "broken", UpperOptions, broken))
    try:
        result = dk.solve(dk.paper_problem(), "broken")
    finally:
        registry._registered.pop("broken")
    assert result.status is SolverStatus.SOLVER_ERROR and "IPOPT exploded" in result.message
    assert np.isnan(result.fun)


BAD_SOLVER_TABLES = [
    ("ipopt", "n_random_starts = -1", "n_random_starts"),
    ("ipopt", 'n_random_starts = "3"', "n_random_starts"),
    ("ipopt", "max_rounds = 0", "max_rounds"),
    ("ipopt", "n_fallback_starts = -1", "n_fallback_starts"),
    ("sqp", "n_fallback_starts = 10001", "n_fallback_starts"),
    ("sqp_ipopt", "n_fallback_starts = 2.5", "n_fallback_starts"),
    ("ipopt", 'starts = "abc"', "starts"),
    ("ipopt", 'include_upper_start = "no"', "include_upper_start"),
    ("ipopt", "n_grid_intervals = 100000", "n_grid_intervals"),
    ("ipopt", "exchange_tolerance = nan", "exchange_tolerance"),
    ("ipopt", "tolerance = 1e-9", "tolerance is not an option"),
    ("improved_pso", "iterations = 9223372036854775807", "iterations"),
    ("improved_pso", "particles = 1", "particles"),
    ("standard_pso", "w_max = inf", "w_max"),
]


@pytest.mark.parametrize(("solver", "line", "named"), BAD_SOLVER_TABLES)
def test_bad_solver_option_values_fail_at_load(solver, line, named, tmp_path, capsys):
    text = (
        CONFIG.split("[solvers.all_upper]")[0].format(velocity=10.0)
        + f"[solvers.{solver}]\nseeds = 1\n{line}\n"
    )
    with pytest.raises(ConfigError, match=named):
        parse_config(text)
    config = tmp_path / "bad.toml"
    config.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: solvers.") and named.split()[0] in err[0]
    assert not out.exists()


def test_import_is_lazy():
    code = (
        "import sys, delta_ocp as dk; dk.solver_spec('ipopt'); dk.paper_problem();"
        "print('casadi' in sys.modules, 'delta_ocp.solvers.segment_nlp.build' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_headline_api_solve_reaches_an_independent_optimum():
    """The README's snippet: dk.solve(problem, "ipopt") against SLSQP on dense constraints."""
    from test_nlp import _slsqp_optimum

    problem = dk.paper_problem()
    result = dk.solve(problem, "ipopt")
    assert result.success and str(result.status) == "SUCCESS"
    assert result.max_violation <= dk.FEASIBILITY_TOLERANCE
    reference = _slsqp_optimum(problem, n_starts=4, seed=0)
    assert result.fun <= reference + 1e-7
    # The certificate's peak is never below a dense sample of the same motion.
    assert result.certificate.peak_velocity_rad_s >= _dense_velocity_peak(result.trajectory) - 1e-12


def test_pso_with_a_positive_tolerance_is_judged_by_the_certificate():
    """A swarm allowed 5 % excess finds 'feasible' points the certificate rejects."""
    problem = dk.paper_problem(time_bounds_s=(0.01, 0.1))
    loose = dk.solve(problem, "improved_pso", seed=0, options={"feasibility_tol": 0.05})
    strict = dk.solve(problem, "improved_pso", seed=0)
    assert strict.success and strict.max_violation <= 0.0
    dense = _dense_velocity_peak(loose.trajectory)
    # Verdict follows the certificate (and the dense sample agrees where it is decisive).
    assert loose.success == (loose.max_violation <= dk.FEASIBILITY_TOLERANCE)
    if dense > 10.0 * (1 + 1e-6):
        assert not loose.success and loose.status is SolverStatus.NOT_CERTIFIED
    assert loose.fun < strict.fun
