"""`delta-ocp plan`: one solver's certified answer per case, as text or JSON lines.

Checked against what does not come from the command: dense sampling of the planned
spline, the paper's Table 3 pattern (t1 and t4 on the 0.05 s bound), the library call
with the config entry's options, and a trivial solver that cannot be certified.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

import delta_ocp as dk
from delta_ocp.result import RawSolution
from delta_ocp.solvers import registry
from delta_ocp.solvers.registry import SolverSpec
from experiments.cli import main, resolve_config
from experiments.plan_cli import EXIT_NOT_CERTIFIED


def _plan(capsys, *argv):
    code = main(["plan", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _records(out: str) -> list[dict]:
    return [json.loads(line) for line in out.splitlines()]


def test_the_paper_case_plan_is_feasible_and_on_the_limit_by_dense_sampling(capsys):
    code, out, err = _plan(capsys, "--case", "paper-v10_t0.05", "--solver", "sqp", "--json")
    assert code == 0 and err == ""
    (record,) = _records(out)
    assert record["certified"] and record["status"] == "success"
    times = np.array(record["segment_times_s"])
    # Table 3's pattern: the end segments sit on the 0.05 s lower bound.
    assert times[0] == pytest.approx(0.05, abs=1e-12) and times[3] == pytest.approx(0.05, abs=1e-12)
    assert record["total_time_s"] == pytest.approx(times.sum(), rel=1e-15)
    spline = dk.fit_spline(dk.inverse_kinematics(dk.PAPER_KEY_POINTS_MM), times)
    dense = float(np.max(np.abs(spline.sample(40001)["velocity_rad_s"])))
    assert 10.0 * (1 - 1e-4) <= dense <= 10.0 * (1 + 1e-9)  # on the limit, never over it


def test_json_gives_one_record_per_case_and_null_for_unlimited_orders(capsys):
    code, out, _ = _plan(capsys, "smoke", "--solver", "sqp", "--json")
    assert code == 0
    records = _records(out)
    config, _ = resolve_config("smoke")
    assert [r["case"] for r in records] == [case.id for case in config.cases]
    unlimited, limited = records  # v10, then v10a400
    assert unlimited["acceleration_ratio"] is None and unlimited["jerk_ratio"] is None
    assert 0.0 < limited["acceleration_ratio"] <= 1.0 + 1e-9
    assert all(r["velocity_ratio"] <= 1.0 + 1e-9 and r["max_violation"] <= 1e-9 for r in records)


def test_a_config_entry_brings_its_options(capsys):
    """smoke.toml sets particles = 10, iterations = 20 for improved_pso."""
    _, out, _ = _plan(capsys, "smoke", "--solver", "improved_pso", "--seed", "3", "--json")
    config, _ = resolve_config("smoke")
    problem = config.problem(config.cases[0])
    small = dk.solve(problem, "improved_pso", seed=3, options={"particles": 10, "iterations": 20})
    full = dk.solve(problem, "improved_pso", seed=3)
    first = _records(out)[0]
    assert first["total_time_s"] == small.fun
    assert first["total_time_s"] != full.fun


def test_the_text_names_the_spline_its_times_and_the_verdict(capsys):
    code, out, _ = _plan(capsys, "smoke", "--solver", "sqp", "--case", "task0-v10a400")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("case task0-v10a400: sqp, seed 0: success in ")
    assert lines[1].startswith("  4-3-3-4 spline, segment times (s): ")
    assert "of the limit" in lines[2] and "(not limited)" in lines[2]  # a, not j
    assert lines[3].endswith("inside") and "feasible" in lines[4]


def test_a_motion_of_its_own_has_no_segment_times(capsys):
    pytest.importorskip("ruckig")
    code, text, _ = _plan(capsys, "smoke", "--solver", "ruckig", "--case", "task0-v10a400")
    assert code == 0
    assert "a motion of its own, duration" in text
    code, out, _ = _plan(capsys, "smoke", "--solver", "ruckig", "--case", "task0-v10a400", "--json")
    (record,) = _records(out)
    assert record["segment_times_s"] is None and record["certified"]


@dataclass(frozen=True)
class _NoOptions:
    """No options.

    Attributes
    ----------
    """


def _all_upper(problem, options, seed):
    times = problem.upper_bounds_s
    return RawSolution(trajectory=problem.spline(times), x=times, segment_times_s=times)


@pytest.fixture
def all_upper():
    registry.register(SolverSpec("plan_all_upper", "upper bounds", _NoOptions, _all_upper))
    yield
    registry._registered.pop("plan_all_upper", None)


SLOW_LIMIT_CONFIG = """
name = "plan_test"
[task]
points_mm = [[-150, 0, 750], [-150, 0, 800], [0, 0, 850], [150, 0, 800], [150, 0, 750]]
[limits]
max_velocity_rad_s = {velocity}
segment_time_bounds_s = [0.05, 0.1]
[solvers.sqp]
seeds = 1
"""


def test_an_answer_the_certificate_rejects_exits_3_and_says_so(all_upper, tmp_path, capsys):
    path = tmp_path / "slow.toml"
    # 0.1 s per segment peaks at 3.67 rad/s on this path (dense sampling): over 3, under 10.
    path.write_text(SLOW_LIMIT_CONFIG.format(velocity=3.0))
    code, out, _ = _plan(capsys, str(path), "--solver", "plan_all_upper")
    assert code == EXIT_NOT_CERTIFIED
    assert ": not_certified in " in out.splitlines()[0]
    assert "INFEASIBLE" in out  # the certificate's verdict line
    path.write_text(SLOW_LIMIT_CONFIG.format(velocity=10.0))
    code, out, _ = _plan(capsys, str(path), "--solver", "plan_all_upper")
    assert code == 0 and ": success in " in out


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--solver", "annealing"], "got 'annealing'"),
        (["smoke", "--solver", "annealing"], "entry of the config (improved_pso, standard_pso"),
        (["--seed", "-1"], "--seed must be an integer >= 0, got -1"),
        (["--case", "nosuch"], "got 'nosuch'"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, named, capsys):
    code, out, err = _plan(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and named in err


def test_a_missing_extra_is_bad_input_before_anything_is_solved(capsys):
    spec = SolverSpec(
        "plan_needs_peer", "peer", _NoOptions, _all_upper, requires=("no_such_xyz",), extra="peers"
    )
    registry.register(spec)
    try:
        code, out, err = _plan(capsys, "--solver", "plan_needs_peer")
    finally:
        registry._registered.pop("plan_needs_peer")
    assert code == 2 and out == ""
    assert 'pip install "delta-ocp[peers]"' in err


def test_the_motion_samples_start_and_end_at_rest_on_the_key_points(tmp_path, capsys):
    """Against the IK of the key points (joint columns) and the points themselves
    (Cartesian columns), both independent of the sampling code."""
    folder = tmp_path / "motions"
    code, out, _ = _plan(
        capsys,
        "smoke",
        "--solver",
        "sqp",
        "--trajectory",
        str(folder),
        "--rate-hz",
        "500",
        "--json",
    )
    assert code == 0
    config, _ = resolve_config("smoke")
    for record, case in zip(_records(out), config.cases, strict=True):
        path = folder / f"{case.id}.csv"
        assert record["trajectory_csv"] == str(path)
        header, *lines = path.read_text().splitlines()
        rows = np.array([[float(v) for v in line.split(",")] for line in lines])
        names = header.split(",")
        assert names[:4] == ["time_s", "q1_rad", "q2_rad", "q3_rad"] and names[-1] == "z_mm"
        total = record["total_time_s"]
        assert rows.shape == (int(np.floor(total * 500)) + 2, 16)  # every 2 ms, then the end
        assert rows[0, 0] == 0.0 and rows[-1, 0] == pytest.approx(total, rel=1e-15)
        assert np.allclose(np.diff(rows[:-1, 0]), 0.002, rtol=0, atol=1e-15)
        problem = config.problem(case)
        knots = dk.inverse_kinematics(problem.key_points_mm)
        for row, point, knot in ((rows[0], 0, knots[0]), (rows[-1], -1, knots[-1])):
            assert np.allclose(row[1:4], knot, rtol=0, atol=1e-12)
            assert np.allclose(row[4:7], 0.0, rtol=0, atol=1e-9)  # at rest
            assert np.allclose(row[13:16], problem.key_points_mm[point], rtol=0, atol=1e-9)
        limit = problem.limits.max_velocity_rad_s
        assert np.abs(rows[:, 4:7]).max() <= np.max(limit) * (1 + 1e-9)


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--rate-hz", "0"], "--rate-hz must be in (0, 1e+06] Hz, got 0"),
        (["--rate-hz", "nan"], "--rate-hz must be in (0, 1e+06] Hz, got nan"),
        (["--trajectory", ""], "--trajectory must name a folder, got ''"),
    ],
)
def test_bad_trajectory_options_are_bad_input(argv, named, capsys):
    code, out, err = _plan(capsys, "smoke", "--solver", "sqp", *argv)
    assert code == 2 and out == "" and named in err


def test_a_trajectory_path_that_is_a_file_writes_nothing(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("mine")
    code, out, err = _plan(capsys, "smoke", "--solver", "sqp", "--trajectory", str(taken))
    assert code == 2 and out == "" and "--trajectory" in err and "not a folder" in err
    assert taken.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_plots_draw_the_motion_against_the_config_limits(tmp_path, capsys):
    from experiments.motion_plot import motion_figure

    folder = tmp_path / "out"
    argv = ["--case", "paper-v10_a400_t0.01", "--solver", "sqp", "--json"]
    code, out, _ = _plan(capsys, *argv, "--trajectory", str(folder), "--plots")
    assert code == 0
    (record,) = _records(out)
    png = folder / "paper-v10_a400_t0.01.png"
    assert record["plot_png"] == str(png) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    config, _ = resolve_config(None)
    problem = config.problem(config.case("paper-v10_a400_t0.01"))
    spline = problem.spline(np.array(record["segment_times_s"]))
    figure = motion_figure(problem, spline, "test")
    angle, velocity, acceleration, jerk = figure.axes

    def dashed(ax):
        return sorted(line.get_ydata()[0] for line in ax.lines if line.get_linestyle() == "--")

    assert dashed(angle) == pytest.approx([-40.0, 80.0])  # Table 1's joint range, deg
    assert dashed(velocity) == [-10.0, 10.0] and dashed(acceleration) == [-400.0, 400.0]
    assert dashed(jerk) == []  # not limited
    assert velocity.get_xlim() == pytest.approx((0.0, record["total_time_s"]))
    curve = velocity.lines[0].get_ydata()  # joint 1, dense: on the limit, never over it
    assert np.abs(curve).max() <= 10.0 * (1 + 1e-9)
    figure.clf()


def test_plots_need_a_trajectory_folder(capsys):
    code, out, err = _plan(capsys, "smoke", "--solver", "sqp", "--plots")
    assert code == 2 and out == "" and "--plots needs --trajectory DIR" in err


@pytest.mark.parametrize(
    ("start", "end", "rate"),
    [
        (0.0, 0.263, 1000.0),
        (0.0, 0.25, 1000.0),
        (0.1, 0.3, 3.0),
        (0.0, 1e-4, 1000.0),
        (2.5, 2.6, 7.3),
    ],
)
def test_the_sample_grid_is_every_time_before_the_end(start, end, rate):
    from experiments.motion_csv import grid_points

    brute = 0
    while start + brute / rate < end:  # counted one by one, as the definition says
        brute += 1
    assert grid_points(start, end, rate) == brute


def test_chunks_give_the_same_file_and_a_cap_leaves_none(tmp_path, monkeypatch):
    from experiments import motion_csv

    problem = dk.paper_problem()
    spline = problem.spline(np.array([0.05, 0.0873, 0.0758, 0.05]))
    whole, chunked = tmp_path / "whole.csv", tmp_path / "chunked.csv"
    rows = motion_csv.write_motion_csv(whole, spline, problem.geometry, 2000.0)
    monkeypatch.setattr(motion_csv, "CHUNK_ROWS", 7)
    assert motion_csv.write_motion_csv(chunked, spline, problem.geometry, 2000.0) == rows
    assert chunked.read_bytes() == whole.read_bytes()
    assert rows == int(0.2631 * 2000) + 2  # 0, 0.5 ms, ..., 263 ms, then the end
    assert len(whole.read_text().splitlines()) == rows + 1  # and the header
    monkeypatch.setattr(motion_csv, "MAX_ROWS", rows - 1)
    with pytest.raises(ValueError, match=f"{rows} rows at 2000 Hz"):
        motion_csv.write_motion_csv(tmp_path / "capped.csv", spline, problem.geometry, 2000.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["chunked.csv", "whole.csv"]


def test_a_motion_over_the_row_cap_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    from experiments import motion_csv

    monkeypatch.setattr(motion_csv, "MAX_ROWS", 100)
    code, _, err = _plan(
        capsys, "smoke", "--solver", "sqp", "--case", "task0-v10", "--trajectory", str(tmp_path)
    )
    assert code == 2 and err.startswith("error: --rate-hz for case task0-v10: ")
    assert err.count("\n") == 1 and list(tmp_path.iterdir()) == []
