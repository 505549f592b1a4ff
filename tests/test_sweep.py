"""The sweep: config validation, stable ids, ordered resumable rows, failures, executors."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from sweep_faults import register_fault_solvers

from experiments.cli import main
from experiments.config import ConfigError
from experiments.sweep import _Dispatcher, run_sweep
from experiments.sweep_config import parse_sweep_config

LIMITS = """
[[limits]]
name = "v10_a400"
max_velocity_rad_s = 10.0
max_acceleration_rad_s2 = 400.0
segment_time_bounds_s = [0.01, 0.1]
"""
PSO = """
[solvers.improved_pso]
particles = 8
iterations = 15
seeds = 2

[solvers.standard_pso]
particles = 8
iterations = 15
seeds = 1
"""
#: Measured, not computed: they differ between otherwise identical runs.
TIMING = ["wall_time_s"]


def sweep_text(tasks=6, sweep_extra="", solvers=PSO, limits=LIMITS, name="t") -> str:
    segments = "" if "segments" in sweep_extra else "segments = [4, 7]\n"
    return (
        f'name = "{name}"\nplots = false\n\n[sweep]\ntasks = {tasks}\nseed = 11\n'
        f"{segments}{sweep_extra}\n{limits}\n{solvers}"
    )


def rows(folder, drop=TIMING) -> pd.DataFrame:
    frame = pd.read_csv(folder / "runs.csv", dtype=str, keep_default_na=False)
    return frame.drop(columns=drop)


# --- config ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("extra", "limits", "message"),
    [
        ("segments = [3, 6]", LIMITS, "sweep.segments[0] must be an integer in [4, 50], got 3"),
        ("xy_mm = [100.0, -100.0]", LIMITS, "xy_mm must be finite with low <= high"),
        ("lift_mm = [-10.0, 10.0]", LIMITS, "lift_mm must not contain 0"),
        (
            "z_mm = [3000.0, 3100.0]",
            LIMITS,
            "no valid task in 2001 draws (rejected: key_points 2001",
        ),
        ("", LIMITS.replace("10.0", "0.01", 1), "key_points 261, joint_range 0, limits 1740"),
        ("tasks_typo = 3", LIMITS, "sweep.tasks_typo is not a known key"),
        ("unit_timeout_s = -1", LIMITS, "sweep.unit_timeout_s must be > 0, got -1"),
    ],
)
def test_bad_sweep_config_exits_2_with_one_line(tmp_path, capsys, extra, limits, message):
    path = tmp_path / "bad.toml"
    path.write_text(sweep_text(sweep_extra=extra, limits=limits))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ")
    assert message in err
    assert not out.exists()


def test_zero_tasks_is_an_error():
    with pytest.raises(
        ConfigError, match=r"sweep.tasks must be an integer in \[1, 999999\], got 0"
    ):
        parse_sweep_config(sweep_text(tasks=0))


def test_case_ids_and_tasks_do_not_depend_on_the_number_of_tasks():
    small, large = parse_sweep_config(sweep_text(tasks=3)), parse_sweep_config(sweep_text(10))
    assert [small.key(u) for u in range(small.n_units)] == [
        large.key(u) for u in range(small.n_units)
    ]
    for index in range(3):
        assert (small.task(index, 0).key_points_mm == large.task(index, 0).key_points_mm).all()
    assert small.key(0) == ("t000000-paper-v10_a400", "improved_pso", 0)
    assert large.key(large.n_units - 1) == ("t000009-paper-v10_a400", "standard_pso", 0)


# --- runs -----------------------------------------------------------------------------------


def test_rows_equal_for_one_and_two_workers_and_in_order(tmp_path):
    config = parse_sweep_config(sweep_text())
    run_sweep(config, tmp_path / "one", jobs=1, progress=False)
    run_sweep(config, tmp_path / "two", jobs=2, progress=False)
    one, two = rows(tmp_path / "one"), rows(tmp_path / "two")
    pd.testing.assert_frame_equal(one, two)
    keys = [tuple(r) for r in one[["case", "solver", "seed"]].itertuples(index=False)]
    assert keys == [tuple(map(str, config.key(u))) for u in range(config.n_units)]
    assert set(one["attempts"]) == {"1"}  # nothing failed, nothing retried


def test_resume_after_a_stop_and_extending_the_sweep_give_the_uninterrupted_rows(tmp_path):
    full = parse_sweep_config(sweep_text(tasks=6))
    run_sweep(full, tmp_path / "full", jobs=2, progress=False)
    part = tmp_path / "part"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(full, part, jobs=2, progress=False, stop_after_rows=7)
    assert len(rows(part)) == 7
    run_sweep(full, part, jobs=2, progress=False, resume=True)
    pd.testing.assert_frame_equal(rows(part), rows(tmp_path / "full"))
    grown = tmp_path / "grown"  # 4 tasks, then extended to 6 with --resume
    run_sweep(parse_sweep_config(sweep_text(tasks=4)), grown, progress=False)
    run_sweep(full, grown, jobs=2, progress=False, resume=True)
    pd.testing.assert_frame_equal(rows(grown), rows(tmp_path / "full"))


def test_resume_refuses_another_config(tmp_path):
    run_sweep(parse_sweep_config(sweep_text(tasks=2)), tmp_path, progress=False)
    other = parse_sweep_config(sweep_text(tasks=2, sweep_extra="z_mm = [720.0, 850.0]"))
    with pytest.raises(ConfigError, match="differs from the one the sweep"):
        run_sweep(other, tmp_path, progress=False, resume=True)


FAULTS = """
[solvers.{name}]
seeds = 3
{extra}
"""


def test_a_dying_worker_is_recorded_retried_once_and_the_sweep_goes_on(tmp_path):
    register_fault_solvers()
    config = parse_sweep_config(sweep_text(tasks=3, solvers=FAULTS.format(name="dies", extra="")))
    outcome = run_sweep(config, tmp_path, jobs=2, progress=False)
    frame = pd.read_csv(tmp_path / "runs.csv")
    dead = frame[frame["seed"] == 1]
    assert (dead["status"] == "worker_died").all() and (dead["attempts"] == 2).all()
    assert (dead["first_status"] == "worker_died").all()
    alive = frame[frame["seed"] != 1]
    # A unit in flight when a worker died shares its broken pool: one failed start, then
    # solved on its retry.
    assert (alive["status"] == "success").all() and alive["attempts"].isin([1, 2]).all()
    assert outcome.n_failures >= 2 * 3  # two failed starts per dying unit


class _PoolBrokenAfterTheFirstResult:
    """A fake executor: the first chunk succeeds, and before the dispatcher's next submit
    the pool breaks (a worker died under the second chunk), as a process pool may do
    between ``wait`` and ``submit``.
    """

    n_workers = 2
    failure_breaks_all = True

    def __init__(self) -> None:
        self.broken = False
        self.resets = 0
        self.sent: list[tuple[int, int]] = []

    def submit(self, function, source_text, start, stop):
        if self.broken:
            raise BrokenProcessPool("a child process terminated abruptly")
        self.sent.append((start, stop))
        future = Future()
        if len(self.sent) == 2:  # its worker dies once the first chunk is done
            future.dying = True
        else:
            future.set_result([(u, {"unit": u, "wall_time_s": 0.01}) for u in range(start, stop)])
        return future

    def wait(self, futures, timeout):
        done = {f for f in futures if f.done()}
        for future in futures:  # then the worker dies: the pool breaks, its futures fail
            if getattr(future, "dying", False) and not future.done():
                future.set_exception(BrokenProcessPool("a child process terminated abruptly"))
                self.broken = True
        return done

    def reset(self) -> None:
        self.broken = False
        self.resets += 1


def test_a_pool_that_breaks_between_wait_and_submit_loses_no_unit():
    executor = _PoolBrokenAfterTheFirstResult()
    config = SimpleNamespace(n_units=4, unit_timeout_s=60.0, chunk_target_s=0.01, source_text="")
    written = []
    journal = SimpleNamespace(append=written.append)
    bar = SimpleNamespace(update=lambda n: None)
    dispatcher = _Dispatcher(config, executor, journal, bar, next_unit=0)
    dispatcher.run()
    assert [row["unit"] for row in written] == [0, 1, 2, 3]
    assert executor.resets == 1
    # Unit 1 was in flight when its worker died: one failed start, then solved alone.
    assert [row["attempts"] for row in written] == [1, 2, 1, 1]
    assert written[1]["first_status"] == "worker_died"


def test_a_unit_dying_once_is_retried_and_solved(tmp_path):
    register_fault_solvers()
    extra = f'marker_dir = "{tmp_path}"'
    solvers = FAULTS.format(name="flaky", extra=extra).replace("seeds = 3", "seeds = 1")
    text = sweep_text(tasks=1, solvers=solvers)
    run_sweep(parse_sweep_config(text), tmp_path / "out", jobs=1, progress=False)
    frame = pd.read_csv(tmp_path / "out" / "runs.csv")
    assert (frame["status"] == "success").all()
    assert (frame["attempts"] == 2).all() and (frame["first_status"] == "worker_died").all()


def test_a_hanging_unit_times_out_twice_and_is_recorded(tmp_path):
    register_fault_solvers()
    text = sweep_text(
        tasks=1, sweep_extra="unit_timeout_s = 1.5", solvers=FAULTS.format(name="hangs", extra="")
    )
    start = time.monotonic()
    run_sweep(parse_sweep_config(text), tmp_path, jobs=2, progress=False)
    frame = pd.read_csv(tmp_path / "runs.csv")
    assert frame.set_index("seed")["status"].to_dict() == {0: "success", 1: "timeout", 2: "success"}
    assert frame.set_index("seed")["attempts"].to_dict() == {0: 1, 1: 2, 2: 1}
    assert time.monotonic() - start < 25  # a hung unit does not hold the sweep for 30 s


# --- a real process, killed --------------------------------------------------------------


def _sweep_process(config, out, *extra):
    return subprocess.Popen(
        [sys.executable, "-m", "experiments", "sweep", str(config), "--out", str(out), *extra],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def _rows_written(out) -> int:
    try:
        return max(0, (out / "runs.csv").read_text().count("\n") - 1)
    except (FileNotFoundError, UnicodeDecodeError):
        return 0


def _kill_after_rows(config, out, rows_before_kill: int, delay_s: float) -> int:
    """Start a resumed sweep, SIGKILL it (and its workers) once it has written enough rows."""
    process = _sweep_process(config, out, "--jobs", "2", "--resume")
    deadline = time.monotonic() + 120
    while _rows_written(out) < rows_before_kill and process.poll() is None:
        assert time.monotonic() < deadline, "the sweep wrote no rows in 120 s"
        time.sleep(0.01)
    time.sleep(delay_s)  # a random moment: maybe in the middle of a write
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    return _rows_written(out)


def _killed_and_resumed(tmp_path, kill_seed: int) -> None:
    config = tmp_path / "sweep.toml"
    # One unit per chunk (a tiny chunk target) and units of some 50 ms: rows arrive one by
    # one over a second or two, so a kill after a random row count lands midway.
    solvers = PSO.replace("iterations = 15", "iterations = 60")
    config.write_text(sweep_text(tasks=16, sweep_extra="chunk_target_s = 1e-6", solvers=solvers))
    reference = tmp_path / "reference"
    assert _sweep_process(config, reference, "--jobs", "2").wait(timeout=120) == 0
    total = len(rows(reference))
    out = tmp_path / "killed"
    rng = random.Random(kill_seed)
    written = 0
    for _ in range(2):  # killed twice, after a random number of rows, then completed
        target = rng.randint(written + 1, written + (total - written) // 2)
        written = _kill_after_rows(config, out, target, rng.uniform(0.0, 0.05))
        assert written < total  # killed midway, not after the end
    assert _sweep_process(config, out, "--jobs", "2", "--resume").wait(timeout=120) == 0
    pd.testing.assert_frame_equal(rows(out), rows(reference))


def test_killed_sweep_process_resumes_to_the_same_rows(tmp_path):
    _killed_and_resumed(tmp_path, kill_seed=0)


@pytest.mark.slow
@pytest.mark.parametrize("kill_seed", [1, 2, 3, 4])
def test_killed_sweep_process_resumes_to_the_same_rows_more_seeds(tmp_path, kill_seed):
    _killed_and_resumed(tmp_path, kill_seed)


# --- Dask -----------------------------------------------------------------------------------


@pytest.mark.slow  # about 20 s: the cluster's start and its workers' imports
def test_two_worker_local_cluster_gives_the_local_rows(tmp_path):
    pytest.importorskip("distributed")
    text = sweep_text(
        tasks=3,
        solvers=PSO + "\n[solvers.ipopt]\nn_random_starts = 0\nmax_rounds = 6\nseeds = 1\n",
    )
    config = parse_sweep_config(text)
    run_sweep(config, tmp_path / "local", jobs=2, progress=False)
    run_sweep(config, tmp_path / "dask", jobs=2, executor="dask", progress=False)
    pd.testing.assert_frame_equal(rows(tmp_path / "dask"), rows(tmp_path / "local"))


# --- the generator ---------------------------------------------------------------------------


def _paper_task(**kwargs):
    from delta_ocp import KinematicLimits
    from delta_ocp.robot.geometry import PAPER_GEOMETRY
    from delta_ocp.tasks.random_tasks import LimitSet, TaskRanges, random_gate_task

    limit_set = LimitSet(KinematicLimits(10.0, 400.0), (0.01, 0.1))
    ranges = TaskRanges(**kwargs.pop("ranges", {}))
    return lambda **more: random_gate_task(PAPER_GEOMETRY, ranges, [limit_set], **(kwargs | more))


def test_redraw_counts_are_exact():
    # Half the xy box is beyond reach at this height: many draws are rejected.
    draw = _paper_task(ranges={"xy_mm": (-900.0, 900.0)}, seed=3, index=4)
    task = draw()
    assert task.redraws.key_points > 0
    again = draw(max_redraws=task.redraws.total)  # just enough: the same task
    assert (again.key_points_mm == task.key_points_mm).all()
    with pytest.raises(ValueError, match="no valid task"):
        draw(max_redraws=task.redraws.total - 1)


def test_via_points_lie_on_the_gate_legs():
    import numpy as np

    task = _paper_task(ranges={"segments": (16, 16)}, seed=1, index=2)()
    points = task.key_points_mm
    assert task.n_segments == 16 and len(points) == 17
    steps = np.diff(points, axis=0)
    directions = steps / np.linalg.norm(steps, axis=1, keepdims=True)
    turns = np.linalg.norm(np.cross(directions[:-1], directions[1:]), axis=1) > 1e-9
    assert turns.sum() <= 3  # a gate has 4 legs: at most 3 corners between straight runs
    assert np.all(np.einsum("ij,ij->i", directions[:-1], directions[1:])[~turns] > 0)  # no reversal
    np.testing.assert_allclose(directions[0], [0.0, 0.0, 1.0], atol=1e-12)  # a vertical lift
    np.testing.assert_allclose(directions[-1], [0.0, 0.0, -1.0], atol=1e-12)


def test_run_names_the_sweep_command_for_a_sweep_config(capsys):
    assert main(["run", "sweep"]) == 2
    assert "run it with `delta-ocp sweep`" in capsys.readouterr().err


# --- the report --------------------------------------------------------------------------------


def test_performance_profile_and_gaps_by_hand(tmp_path):
    import numpy as np

    from experiments.profiles import load_runs, performance_profile

    # Two cases; on "a" the best certified time is 2.0 (solver y's 1.0 is not certified).
    header = "case,solver,seed,task,geometry,n_segments,total_time_s,feasible,status,wall_time_s,"
    header += "attempts,redraws_key_points,redraws_joint_range,redraws_limits\n"
    lines = [
        "a,x,0,0,g,4,2.0,true,success,0.1,1,0,0,0",
        "a,y,0,0,g,4,1.0,false,not_certified,0.1,1,0,0,0",
        "a,z,0,0,g,4,2.1,true,success,0.1,1,0,0,0",
        "b,x,0,1,g,5,3.3,true,success,0.1,1,0,0,0",
        "b,y,0,1,g,5,3.0,true,success,0.1,1,0,0,0",
        "b,z,0,1,g,5,,false,timeout,,2,0,0,0",
    ]
    (tmp_path / "runs.csv").write_text(header + "\n".join(lines) + "\n")
    runs = load_runs(tmp_path).set_index(["case", "solver"])
    assert runs.loc[("a", "z"), "gap"] == pytest.approx(0.05)
    assert runs.loc[("b", "x"), "gap"] == pytest.approx(0.1)
    assert runs.loc[("a", "y"), "ratio"] == np.inf and runs.loc[("b", "z"), "ratio"] == np.inf
    taus = np.array([1.0, 1.04, 1.05, 1.1])
    # solver x: ratios 1.0 and 1.1 -> 1/2 up to tau < 1.1, all at 1.1
    np.testing.assert_allclose(performance_profile([1.0, 1.1], taus), [0.5, 0.5, 0.5, 1.0])
    # a failure never counts: z's profile stays at 1/2
    z = runs.xs("z", level="solver")["ratio"].to_numpy()
    np.testing.assert_allclose(performance_profile(z, taus), [0.0, 0.0, 0.5, 0.5])


def test_resume_drops_a_torn_last_line_and_refuses_a_foreign_row(tmp_path, capsys):
    text = sweep_text(tasks=3)
    full = tmp_path / "full"
    run_sweep(parse_sweep_config(text), full, progress=False)
    lines = (full / "runs.csv").read_text().splitlines(keepends=True)
    torn = tmp_path / "torn"
    torn.mkdir()
    (torn / "config.toml").write_text(text)
    (torn / "runs.csv").write_text("".join(lines[:5]) + lines[5][:40])  # killed mid-write
    run_sweep(parse_sweep_config(text), torn, progress=False, resume=True)
    pd.testing.assert_frame_equal(rows(torn), rows(full))
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "config.toml").write_text(text)
    (foreign / "runs.csv").write_text(lines[0] + lines[2])  # unit 1's row where unit 0's belongs
    config = tmp_path / "sweep.toml"
    config.write_text(text)
    assert main(["sweep", str(config), "--out", str(foreign), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is not unit 0 of this sweep" in err


def test_the_ocp_bound_is_not_the_best_and_gives_over_ocp_by_hand(tmp_path):
    import numpy as np

    from experiments.profiles import load_runs

    # On "a" the OCP bound (1.6) is below every spline; the best spline is x's 2.0.
    header = "case,solver,seed,task,geometry,n_segments,total_time_s,feasible,status,wall_time_s,"
    header += "attempts,redraws_key_points,redraws_joint_range,redraws_limits\n"
    lines = [
        "a,x,0,0,g,4,2.0,true,success,0.1,1,0,0,0",
        "a,z,0,0,g,4,2.2,true,success,0.1,1,0,0,0",
        "a,ocp,0,0,g,4,1.6,true,success,0.5,1,0,0,0",
        "b,x,0,1,g,5,3.0,true,success,0.1,1,0,0,0",
        "b,ocp,0,1,g,5,,false,not_certified,0.5,1,0,0,0",
    ]
    (tmp_path / "runs.csv").write_text(header + "\n".join(lines) + "\n")
    runs = load_runs(tmp_path, frozenset({"ocp"})).set_index(["case", "solver"])
    assert runs.loc[("a", "x"), "gap"] == 0.0
    assert runs.loc[("a", "z"), "gap"] == pytest.approx(0.1)
    assert runs.loc[("a", "x"), "over_ocp"] == pytest.approx(1.25)
    assert runs.loc[("a", "z"), "over_ocp"] == pytest.approx(1.375)
    assert np.isnan(runs.loc[("b", "x"), "over_ocp"])  # no certified bound on "b"
    plain = load_runs(tmp_path).set_index(["case", "solver"])  # without the bound's name
    assert plain.loc[("a", "x"), "gap"] == pytest.approx(0.25)


@pytest.mark.parametrize("name", ["sweep", "sweep_ocp"])
def test_shipped_sweep_configs_are_valid(name):
    from experiments.cli import default_config_text

    config = parse_sweep_config(default_config_text(name))
    assert config.name == name and config.n_tasks >= 200


def test_the_ocp_sweep_draws_the_first_tasks_of_the_main_sweep():
    from experiments.cli import default_config_text

    main_sweep = parse_sweep_config(default_config_text("sweep"))
    ocp_sweep = parse_sweep_config(default_config_text("sweep_ocp"))
    assert [s.solver for s in ocp_sweep.solvers if s.solver == "ocp"] == ["ocp"]
    for index in (0, 1, 199):
        a, b = main_sweep.task(index, 0), ocp_sweep.task(index, 0)
        np.testing.assert_array_equal(a.key_points_mm, b.key_points_mm)
