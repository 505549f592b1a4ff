"""End-to-end tests of the experiment runner (``delta-ocp run``) on small configs.

References are independent of the runner: row counts from the config's own
cases × seeds, the paper's Tables 2 and 3 and its 34.23 %, and one run compared
with another (jobs, interruption) rather than with stored numbers.
"""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from delta_ocp.problem import paper_problem
from experiments.cli import STOP_AFTER_ENV, default_config_text, main

HAVE_IPOPT = True
PAPER_POINTS = (
    "[[-400, -300, 750], [-400, -300, 800], [-100, -50, 850], [200, 200, 800], [200, 200, 750]]"
)
TABLE2_DEG = {
    (-400, -300, 750): (45.79, 17.36, -35.15),
    (-400, -300, 800): (49.48, 23.06, -26.6),
    (-100, -50, 850): (12.66, 2.99, -5.12),
    (200, 200, 800): (-17.48, -4.79, 27.27),
    (200, 200, 750): (-26.5, -12.75, 22.34),
}
TIMING_COLUMNS = {"wall_time_s"}


def _without_ipopt(text: str) -> str:
    """Drop the [solvers.ipopt] table until delta_ocp.nlp exists (it is the last table)."""
    if HAVE_IPOPT:
        return text
    return text.split("[solvers.ipopt]")[0]


@pytest.fixture
def smoke_config(tmp_path) -> Path:
    path = tmp_path / "smoke.toml"
    path.write_text(_without_ipopt(default_config_text("smoke")), encoding="utf-8")
    return path


def tiny_config(tmp_path, *, name="tiny", extra_limits="", ipopt=False) -> Path:
    """One case, two PSO variants, 3 + 2 seeds of a 6-particle, 8-iteration swarm [+ IPOPT]."""
    solvers = (
        "[solvers.improved_pso]\nparticles = 6\niterations = 8\nseeds = 3\n"
        "[solvers.standard_pso]\nparticles = 6\niterations = 8\nseeds = [4, 1]\n"
    )
    if ipopt and HAVE_IPOPT:
        solvers += "[solvers.ipopt]\nseeds = 2\n"
    text = (
        f'name = "{name}"\nplots = false\n[task]\npoints_mm = {PAPER_POINTS}\n'
        f"[limits]\nmax_velocity_rad_s = 10.0\n{extra_limits}\n{solvers}"
    )
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def read_csv(path: Path) -> tuple[list[str], list[dict]]:
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        return list(reader.fieldnames), list(reader)


def numbers_only(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]


# --- end to end --------------------------------------------------------------------------------


def test_smoke_config_runs_end_to_end(smoke_config, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(smoke_config), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "improved_pso" in printed and "standard_pso" in printed

    header, rows = read_csv(out / "runs.csv")
    for column in (
        "case", "solver", "seed", "t_1", "t_2", "t_3", "t_4", "total_time_s",
        "max_velocity_ratio", "max_acceleration_ratio", "max_jerk_rad_s3", "max_violation",
        "feasible", "wall_time_s", "n_evaluations", "n_iterations", "status",
    ):  # fmt: skip
        assert column in header
    # smoke.toml: 2 limit sets x (3 improved + 2 standard [+ 2 ipopt]) seeds.
    per_case = 3 + 2 + (2 if HAVE_IPOPT else 0)
    assert len(rows) == 2 * per_case
    keys = [(r["case"], r["solver"], r["seed"]) for r in rows]
    assert len(set(keys)) == len(keys)
    assert {r["case"] for r in rows} == {"task0-v10", "task0-v10a400"}
    assert {r["seed"] for r in rows if r["solver"] == "standard_pso"} == {"0", "7"}
    for row in rows:
        times = np.array([float(row[f"t_{k}"]) for k in range(1, 5)])
        assert float(row["total_time_s"]) == pytest.approx(times.sum(), rel=1e-12)
        if row["solver"].endswith("_pso"):
            # Every PSO row stays in its box and made particles * (iterations + 1) evaluations.
            assert np.all((times >= 0.05 - 1e-15) & (times <= 0.1 + 1e-15))
            assert int(row["n_evaluations"]) == 10 * (20 + 1)

    header, summary = read_csv(out / "summary.csv")
    for column in (
        "best_certified_total_time_s", "median_certified_total_time_s",
        "worst_certified_total_time_s", "std_certified_total_time_s",
        "feasible_fraction", "median_wall_time_s", "median_n_evaluations",
        "gap_median_to_best_certified_pct",
    ):  # fmt: skip
        assert column in header
    assert len(summary) == 2 * (3 if HAVE_IPOPT else 2)

    for name in (
        "config.toml", "meta.json", "histories.jsonl", "report.md", "table2_joint_angles.csv",
        "table3_segment_times.csv", "reduction.csv",
    ):  # fmt: skip
        assert (out / name).is_file(), name
    meta = json.loads((out / "meta.json").read_text())
    assert {"date", "command_line", "git_commit", "packages", "platform"} <= set(meta)
    assert (out / "config.toml").read_text() == smoke_config.read_text()
    for case in ("task0-v10", "task0-v10a400"):
        pngs = {p.name for p in (out / "plots" / case).glob("*.png")}
        assert {
            "fig06-08_joints_equal_0.5s.png", "fig06-08_joints_optimised.png",
            "fig09_path_434_vs_4334.png", "fig10_convergence.png",
            "fig11_path_before_after.png", "solvers_time_and_runtime.png",
        } <= pngs  # fmt: skip
    histories = [json.loads(line) for line in (out / "histories.jsonl").read_text().splitlines()]
    assert len(histories) == len(rows)
    pso_history = next(h for h in histories if h["solver"] == "improved_pso")
    assert len(pso_history["best_fitness"]) == 20 + 1


def test_paper_tables_in_outputs(smoke_config, tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(smoke_config), "--out", str(out), "--no-plots"]) == 0
    _, table2 = read_csv(out / "table2_joint_angles.csv")
    assert len(table2) == 5
    for row in table2:
        paper = TABLE2_DEG[
            (int(float(row["x_mm"])), int(float(row["y_mm"])), int(float(row["z_mm"])))
        ]
        ours = [float(row[f"theta_{j}_deg"]) for j in (1, 2, 3)]
        np.testing.assert_allclose(ours, paper, atol=0.011)  # Table 2 is printed to 0.01 deg

    _, table3 = read_csv(out / "table3_segment_times.csv")
    paper_rows = [r for r in table3 if r["source"].startswith("paper run")]
    assert len(paper_rows) == 2 * 5
    best = next(r for r in paper_rows if r["source"] == "paper run 1" and r["case"] == "task0-v10")
    # docs/paper.md: the best row peaks at 10.0097 rad/s, a 0.097 % violation of 10 rad/s.
    assert float(best["max_velocity_rad_s"]) == pytest.approx(10.0097, abs=5e-4)
    assert float(best["max_violation"]) > 0.0 and best["feasible"] == "False"

    _, reduction = read_csv(out / "reduction.csv")
    paper_best = next(r for r in reduction if r["source"].startswith("paper best"))
    assert float(paper_best["reduction_pct"]) == pytest.approx(34.23, abs=0.01)
    assert float(paper_best["baseline_total_time_s"]) == pytest.approx(0.4)


def test_subprocess_python_m_experiments(tmp_path):
    config = tiny_config(tmp_path)
    out = tmp_path / "out"
    completed = subprocess.run(
        [sys.executable, "-m", "experiments", "run", str(config), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert completed.returncode == 0, completed.stderr
    _, rows = read_csv(out / "runs.csv")
    assert len(rows) == 3 + 2
    assert "improved_pso" in completed.stdout


def test_default_out_folder_is_results_name_in_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    config = tiny_config(tmp_path, name="here")
    assert main(["run", str(config)]) == 0
    assert (tmp_path / "results" / "here" / "runs.csv").is_file()


def test_jobs_do_not_change_numbers(tmp_path):
    config = tiny_config(tmp_path, ipopt=True)
    assert main(["run", str(config), "--out", str(tmp_path / "j1"), "--jobs", "1"]) == 0
    assert main(["run", str(config), "--out", str(tmp_path / "j2"), "--jobs", "2"]) == 0
    header1, rows1 = read_csv(tmp_path / "j1" / "runs.csv")
    header2, rows2 = read_csv(tmp_path / "j2" / "runs.csv")
    assert header1 == header2
    assert numbers_only(rows1) == numbers_only(rows2)
    assert (tmp_path / "j1" / "histories.jsonl").read_text() == (
        tmp_path / "j2" / "histories.jsonl"
    ).read_text()


def test_rows_sorted_by_case_solver_seed(tmp_path):
    config = tiny_config(tmp_path)
    assert main(["run", str(config), "--out", str(tmp_path / "o"), "--jobs", "2"]) == 0
    _, rows = read_csv(tmp_path / "o" / "runs.csv")
    keys = [(r["solver"], int(r["seed"])) for r in rows]
    assert keys == [
        ("improved_pso", 0), ("improved_pso", 1), ("improved_pso", 2),
        ("standard_pso", 1), ("standard_pso", 4),
    ]  # fmt: skip


# --- interruption and resume ---------------------------------------------------------------


@pytest.mark.parametrize("jobs", [1, 2])
def test_interrupted_then_resumed_equals_uninterrupted(tmp_path, monkeypatch, capsys, jobs):
    config = tiny_config(tmp_path)
    full, part = tmp_path / "full", tmp_path / "part"
    assert main(["run", str(config), "--out", str(full)]) == 0

    monkeypatch.setenv(STOP_AFTER_ENV, "2")
    assert main(["run", str(config), "--out", str(part), "--jobs", str(jobs)]) == 130
    assert "--resume" in capsys.readouterr().err
    _, kept = read_csv(part / "runs.csv")
    assert len(kept) == 2
    assert not (part / "summary.csv").exists()

    monkeypatch.delenv(STOP_AFTER_ENV)
    assert main(["run", str(config), "--out", str(part), "--resume", "--jobs", str(jobs)]) == 0
    _, resumed = read_csv(part / "runs.csv")
    _, uninterrupted = read_csv(full / "runs.csv")
    assert numbers_only(resumed) == numbers_only(uninterrupted)
    # The resumed run kept the first rows rather than recomputing them.
    kept_walls = {(r["solver"], r["seed"]): r["wall_time_s"] for r in kept}
    resumed_walls = {(r["solver"], r["seed"]): r["wall_time_s"] for r in resumed}
    assert all(resumed_walls[k] == v for k, v in kept_walls.items())
    assert (part / "histories.jsonl").read_text() == (full / "histories.jsonl").read_text()


def test_resume_drops_a_torn_last_line(tmp_path):
    config = tiny_config(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out)]) == 0
    _, complete = read_csv(out / "runs.csv")
    text = (out / "runs.csv").read_text()
    lines = text.splitlines(keepends=True)
    # A kill mid-write leaves the last row without its newline.
    (out / "runs.csv").write_text("".join(lines[:-1]) + lines[-1][:25])
    assert main(["run", str(config), "--out", str(out), "--resume"]) == 0
    _, repaired = read_csv(out / "runs.csv")
    assert numbers_only(repaired) == numbers_only(complete)


def test_resume_refuses_a_different_config(tmp_path, capsys):
    config = tiny_config(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out)]) == 0
    other = tiny_config(tmp_path, extra_limits="max_acceleration_rad_s2 = 300.0")
    capsys.readouterr()
    assert main(["run", str(other), "--out", str(out), "--resume"]) == 2
    assert "config differs" in capsys.readouterr().err


def test_interrupted_subprocess_resumes(tmp_path):
    """A real process stopped by the hook, then resumed by another, matches an uninterrupted run."""
    config = tiny_config(tmp_path)
    command = [sys.executable, "-m", "experiments", "run", str(config)]
    env = {**__import__("os").environ, STOP_AFTER_ENV: "3"}
    stopped = subprocess.run(
        [*command, "--out", str(tmp_path / "p")], env=env, capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert stopped.returncode == 130, stopped.stderr
    env.pop(STOP_AFTER_ENV)
    resumed = subprocess.run(
        [*command, "--out", str(tmp_path / "p"), "--resume"], env=env, capture_output=True,
        text=True, timeout=120,
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    assert main(["run", str(config), "--out", str(tmp_path / "f")]) == 0
    assert numbers_only(read_csv(tmp_path / "p" / "runs.csv")[1]) == numbers_only(
        read_csv(tmp_path / "f" / "runs.csv")[1]
    )


# --- ik and check ------------------------------------------------------------------------------


@pytest.mark.parametrize("point", list(TABLE2_DEG))
def test_ik_matches_table2(point, capsys):
    assert main(["ik", *map(str, point)]) == 0
    text = capsys.readouterr().out
    angles = [float(v) for v in text.split("(deg):")[1].split()]
    np.testing.assert_allclose(angles, TABLE2_DEG[point], atol=0.011)


def test_ik_unreachable_point_is_bad_input(capsys):
    assert main(["ik", "0", "0", "3000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "unreachable" in err[0]


def test_check_reports_the_paper_rows_violation(capsys):
    code = main(
        [
            "check",
            "paper",
            "--case",
            "paper-v10_t0.05",
            "--times",
            "0.05",
            "0.0873",
            "0.0758",
            "0.05",
        ]
    )
    assert code == 3  # the certificate fails the times: the exit code says so
    text = capsys.readouterr().out
    violation = float(re.search(r"max_violation = (\S+)", text).group(1))
    # docs/paper.md: 10.0097 rad/s against 10 rad/s is a violation of 9.7e-4.
    assert violation == pytest.approx(9.7e-4, abs=5e-5)
    assert "INFEASIBLE" in text
    # 4 segments x 3 joints of per-joint peaks are listed.
    assert len(re.findall(r"^\s+\d+\s+\d+\s+\d", text, flags=re.MULTILINE)) == 12


def test_check_feasible_slow_times(capsys):
    assert main(["check", "--times", "0.1", "0.1", "0.1", "0.1"]) == 0
    assert ": feasible" in capsys.readouterr().out


def test_check_exits_3_when_some_case_fails_the_times(capsys):
    """Times that only the case with a 10 rad/s limit and tᵢ >= 0.01 s accepts (a 0.03 s
    first segment, which the 0.05 s bound and a 400 rad/s² limit reject): every paper
    case is checked and printed, and the exit code is 3."""
    times = [0.03, 0.1, 0.08, 0.05]
    assert main(["check", "paper", "--times", *map(str, times)]) == 3
    out = capsys.readouterr().out
    verdict = r"^case (\S+):.*?: (feasible|INFEASIBLE) \("
    verdicts = dict(re.findall(verdict, out, flags=re.MULTILINE | re.DOTALL))
    assert verdicts == {
        "paper-v10_t0.05": "INFEASIBLE",
        "paper-v10_t0.01": "feasible",
        "paper-v10_a400_t0.05": "INFEASIBLE",
        "paper-v10_a400_t0.01": "INFEASIBLE",
    }
    # Independently of the exact peaks: a dense sample of the motion stays under
    # 10 rad/s and goes over 400 rad/s².
    motion = paper_problem().spline(np.array(times))
    sample_s = np.linspace(0.0, sum(times), 200_001)
    assert np.abs(motion.velocity(sample_s)).max() < 10.0
    assert np.abs(motion.acceleration(sample_s)).max() > 400.0


def test_check_wrong_number_of_times(capsys):
    assert main(["check", "paper", "--times", "0.1", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--times" in err[0]


def test_motion_answers_are_kept_and_drawn(tmp_path):
    """An answer that is a motion of its own (the OCP bound) has no t_k; its motion is in
    histories.jsonl, rebuilds with the row's time and certificate, and is drawn."""
    from delta_ocp.trajectory.piecewise import PiecewisePolynomial
    from experiments.config import parse_config
    from experiments.store import read_histories, read_runs

    text = (
        'name = "motions"\n[task]\npoints_mm = [[-150, 0, 750], [-150, 0, 800], [0, 0, 850], '
        "[150, 0, 800], [150, 0, 750]]\n[limits]\nmax_velocity_rad_s = 10.0\n"
        "max_acceleration_rad_s2 = 400.0\nsegment_time_bounds_s = [0.01, 0.1]\n"
        "[solvers.improved_pso]\nseeds = 1\nparticles = 6\niterations = 10\n"
        "[solvers.ocp]\nseeds = 1\nn_intervals = 6\n"
    )
    config_path = tmp_path / "motions.toml"
    config_path.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(config_path), "--out", str(out)]) == 0
    _, rows = read_runs(out / "runs.csv")
    ocp = next(r for r in rows if r["solver"] == "ocp")
    assert ocp["feasible"] == "true" and ocp["t_1"] == ""
    history = read_histories(out / "histories.jsonl")[(ocp["case"], "ocp", 0)]
    motion = PiecewisePolynomial(history["motion_breakpoints_s"], history["motion_coefficients"])
    assert motion.duration_s == pytest.approx(float(ocp["total_time_s"]), rel=1e-12)
    problem = parse_config(text).problem(ocp["case"])
    peak = np.max(np.abs(motion.sample(20001)["velocity_rad_s"]))  # dense, independent
    assert peak <= 10.0 * (1 + 1e-6)
    drawn = list((out / "plots").rglob("methods_joint_velocity.png"))
    assert len(drawn) == 1 and drawn[0].stat().st_size > 0
    assert problem.certify(motion).max_violation <= 1e-9
