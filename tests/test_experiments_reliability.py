"""Reliability of ``delta-ocp run``: kills, locks, output paths, resume validation, durability.

Every reference is independent of the code under test: worker processes are found
through /proc, an interrupted-then-resumed folder is compared with an uninterrupted
run of the same config, "nothing written" is a byte-and-mtime snapshot of the folder.
"""

from __future__ import annotations

import errno
import io
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_experiments import PAPER_POINTS, numbers_only, read_csv, tiny_config

from experiments import store as store_module
from experiments import workers
from experiments.cli import main
from experiments.config import ConfigError, load_config
from experiments.record import RunRecord
from experiments.runner import LOCK_FILE, run_experiment
from experiments.runner import execute_batch as _EXECUTE_BATCH
from experiments.store import RunStore, read_runs

LONG_CASES, LONG_SEEDS_PER_CASE = 8, 5
LONG_SEEDS = LONG_CASES * LONG_SEEDS_PER_CASE  # rows of the long run


def long_config(tmp_path: Path, name: str = "long") -> Path:
    """8 cases x 5 seeds of a 20 x 300 swarm: a few seconds on two workers.

    A PSO solver's seeds on one case are one work item (one joint run), so the rows
    arrive in 8 bursts of 5: a run stopped after the first burst has rows still to do.
    """
    limits = "".join(
        f'[[limits]]\nname = "v{i}"\nmax_velocity_rad_s = {9.0 + 0.2 * i}\n'
        for i in range(LONG_CASES)
    )
    text = (
        f'name = "{name}"\nplots = false\n[task]\npoints_mm = {PAPER_POINTS}\n{limits}'
        "[solvers.improved_pso]\nparticles = 20\niterations = 300\n"
        f"seeds = {LONG_SEEDS_PER_CASE}\n"
    )
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory):
    """(config path, runs.csv rows, histories text) of an uninterrupted --jobs 2 run."""
    folder = tmp_path_factory.mktemp("long")
    config = long_config(folder)
    assert main(["run", str(config), "--out", str(folder / "full"), "--jobs", "2"]) == 0
    _, rows = read_csv(folder / "full" / "runs.csv")
    return config, rows, (folder / "full" / "histories.jsonl").read_text()


def _children(pid: int) -> list[int]:
    text = " ".join(p.read_text() for p in Path(f"/proc/{pid}/task").glob("*/children"))
    return [int(child) for child in text.split()]


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie has ended: it only waits to be reaped)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _start(config: Path, out: Path, *extra: str) -> subprocess.Popen:
    """Start ``delta-ocp run`` in a subprocess; its stderr goes to ``<out>.stderr``.

    A file, not a pipe: an orphaned worker would hold a pipe open and hang the reader.
    """
    command = [sys.executable, "-m", "experiments", "run", str(config), "--out", str(out)]
    with open(out.with_suffix(".stderr"), "w") as stderr:
        return subprocess.Popen(
            [*command, *extra], stdout=subprocess.DEVNULL, stderr=stderr, cwd=config.parent
        )


def _stderr(out: Path) -> str:
    return out.with_suffix(".stderr").read_text()


def _wait_for_rows(process: subprocess.Popen, out: Path, n_rows: int, timeout_s=60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert process.poll() is None, _stderr(out)
        runs = out / "runs.csv"
        if runs.exists() and len(read_runs(runs)[1]) >= n_rows:
            return
        time.sleep(0.02)
    raise AssertionError(f"no {n_rows} rows in {out} within {timeout_s} s")


def _snapshot(folder: Path) -> dict:
    return {
        p.relative_to(folder): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


# --- 1. workers end with their parent; SIGTERM is a clean stop ---------------------------------


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds workers through /proc")
@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_killed_run_leaves_no_worker_and_resumes_to_the_same_rows(tmp_path, long_reference, signum):
    config, reference_rows, reference_histories = long_reference
    out = tmp_path / "out"
    process = _start(config, out, "--jobs", "2")
    _wait_for_rows(process, out, 2)
    worker_pids = _children(process.pid)
    assert len(worker_pids) == 2
    process.send_signal(signum)
    code = process.wait(timeout=20)
    err = _stderr(out)
    deadline = time.monotonic() + 5.0
    while any(map(_alive, worker_pids)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(map(_alive, worker_pids)), "a worker outlived its killed parent"
    if signum == signal.SIGTERM:
        assert code == 143, err
        assert "SIGTERM" in err and "--resume" in err and len(err.strip().splitlines()) == 1
    else:
        assert code == -signal.SIGKILL
    _, kept = read_csv(out / "runs.csv")
    assert 2 <= len(kept) < LONG_SEEDS  # stopped midway, the finished rows kept

    assert main(["run", str(config), "--out", str(out), "--resume", "--jobs", "2"]) == 0
    _, resumed = read_csv(out / "runs.csv")
    assert numbers_only(resumed) == numbers_only(reference_rows)
    assert (out / "histories.jsonl").read_text() == reference_histories


def test_pool_initializer_ties_the_worker_to_its_parent(monkeypatch):
    """The watchdog exits the worker as soon as its parent is no longer ``parent_pid``."""
    exits = []
    monkeypatch.setattr(workers.os, "_exit", lambda code: exits.append(code) or sys.exit())
    monkeypatch.setattr(workers.time, "sleep", lambda s: None)
    with pytest.raises(SystemExit):
        workers._watch_parent(os.getppid() + 1)
    assert exits == [1]


def _worker_dies_on_seed_one(batch):
    """execute_batch, except that the worker given seed 1 dies as if out of memory."""
    if any(spec.seed == 1 for spec in batch.specs):
        os._exit(137)
    # The original, bound at import: a forked worker sees the patched module attribute,
    # and looking it up there would call this function again (RecursionError).
    return _EXECUTE_BATCH(batch)


def test_a_dying_worker_is_one_line_and_keeps_the_rows(tmp_path, monkeypatch, capsys):
    import experiments.runner as runner

    config = tiny_config(tmp_path)
    out = tmp_path / "out"
    monkeypatch.setattr(runner, "execute_batch", _worker_dies_on_seed_one)
    assert main(["run", str(config), "--out", str(out), "--jobs", "2"]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert "worker process died" in line and "--resume" in line
    monkeypatch.undo()
    assert main(["run", str(config), "--out", str(out), "--resume"]) == 0
    assert main(["run", str(config), "--out", str(tmp_path / "full")]) == 0
    assert numbers_only(read_csv(out / "runs.csv")[1]) == numbers_only(
        read_csv(tmp_path / "full" / "runs.csv")[1]
    )


# --- 2. --jobs is capped ------------------------------------------------------------------------


@pytest.fixture
def pool_sizes(monkeypatch):
    """The max_workers of every process pool the runner creates."""
    sizes = []

    class RecordingPool(workers.ProcessPoolExecutor):
        def __init__(self, max_workers=None, **kwargs):
            sizes.append(max_workers)
            # At most 2 real workers, whatever was asked: a regression must not fork 10,000.
            super().__init__(max_workers=min(max_workers, 2), **kwargs)

    monkeypatch.setattr(workers, "ProcessPoolExecutor", RecordingPool)
    return sizes


def test_jobs_capped_at_the_number_of_runs(tmp_path, pool_sizes, caplog):
    config = tiny_config(tmp_path)  # 5 runs
    with caplog.at_level(logging.INFO, logger="experiments"):
        assert main(["run", str(config), "--out", str(tmp_path / "o"), "--jobs", "40"]) == 0
    assert pool_sizes == [5]
    assert [r for r in caplog.messages if r.startswith("--jobs")] == [
        "--jobs 40 capped at 5: only 5 runs to do"
    ]


def test_jobs_capped_at_four_per_core(tmp_path, pool_sizes, caplog, monkeypatch):
    monkeypatch.setattr(workers.os, "cpu_count", lambda: 1)
    config = tiny_config(tmp_path)
    with caplog.at_level(logging.INFO, logger="experiments"):
        assert main(["run", str(config), "--out", str(tmp_path / "o"), "--jobs", "10000"]) == 0
    assert pool_sizes == [4]
    assert [r for r in caplog.messages if r.startswith("--jobs")] == [
        "--jobs 10000 capped at 4 (4 x 1 cores)"
    ]


@pytest.mark.parametrize("jobs", ["0", "-3"])
def test_jobs_below_one_is_bad_input(tmp_path, capsys, jobs):
    config = tiny_config(tmp_path)
    assert main(["run", str(config), "--out", str(tmp_path / "o"), "--jobs", jobs]) == 2
    assert "--jobs" in _one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()
    with pytest.raises(ConfigError, match="jobs"):
        run_experiment(load_config(config), tmp_path / "o", jobs=int(jobs))
    assert not (tmp_path / "o").exists()


# --- 3. one run per folder ----------------------------------------------------------------------


def test_a_second_run_into_a_held_folder_is_refused(tmp_path, long_reference, capsys):
    config, reference_rows, _ = long_reference
    other = tiny_config(tmp_path)
    out = tmp_path / "out"
    first = _start(config, out, "--jobs", "2")
    _wait_for_rows(first, out, 1)
    for command in (
        ["run", str(config), "--out", str(out)],  # the same config (a repeated trial)
        ["run", str(config), "--out", str(out), "--resume"],
        ["run", str(other), "--out", str(out)],  # another config: rows must not mix
    ):
        assert main(command) == 2
        line = _one_error_line(capsys.readouterr().err)
        assert "in use by another delta-ocp run" in line and str(out) in line
    assert first.wait(timeout=120) == 0, _stderr(out)
    _, rows = read_csv(out / "runs.csv")
    assert numbers_only(rows) == numbers_only(reference_rows)
    assert (out / "config.toml").read_text() == config.read_text()
    # Released at the end (flock: even a killed holder releases it): a later run may write.
    assert main(["run", str(other), "--out", str(out), "--no-plots"]) == 0


# --- 4. output paths ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", [".", ".."])
def test_config_name_cannot_escape_results(tmp_path, monkeypatch, capsys, name):
    monkeypatch.chdir(tmp_path)
    config = tiny_config(tmp_path, name="x")
    config.write_text(config.read_text().replace('name = "x"', f'name = "{name}"'))
    before = _snapshot(tmp_path)
    assert main(["run", str(config)]) == 2
    assert repr(name) in _one_error_line(capsys.readouterr().err)
    assert _snapshot(tmp_path) == before and not (tmp_path / "results").exists()


def test_empty_out_is_bad_input(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    config = tiny_config(tmp_path)
    before = _snapshot(tmp_path)
    assert main(["run", str(config), "--out", ""]) == 2
    assert "--out" in _one_error_line(capsys.readouterr().err)
    assert _snapshot(tmp_path) == before


def _unusable_outs(tmp_path: Path) -> list[Path]:
    regular = tmp_path / "a_file"
    regular.write_text("not a folder")
    outs = [regular / "sub", regular / "sub" / "deeper", Path("/proc/delta-ocp-out")]
    if Path("/sys").is_dir():
        outs.append(Path("/sys/delta-ocp-out"))
    return outs  # a folder without write permission: test_out_in_a_read_only_folder


def test_unusable_out_is_one_line_and_writes_nothing(tmp_path, capsys):
    config = tiny_config(tmp_path)
    for out in _unusable_outs(tmp_path):
        before = _snapshot(tmp_path)
        assert main(["run", str(config), "--out", str(out)]) == 2, out
        line = _one_error_line(capsys.readouterr().err)
        assert line.startswith(f"error: --out {str(out)!r}"), line
        assert _snapshot(tmp_path) == before
        assert not out.exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores the folder's permissions")
def test_out_in_a_read_only_folder(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    try:
        assert main(["run", str(tiny_config(tmp_path)), "--out", str(locked / "o")]) == 2
        assert "not writable" in _one_error_line(capsys.readouterr().err)
    finally:
        locked.chmod(0o700)


def test_full_disk_is_one_line_and_keeps_the_journal(tmp_path, monkeypatch, capsys):
    config = tiny_config(tmp_path)
    assert main(["run", str(config), "--out", str(tmp_path / "full")]) == 0
    out = tmp_path / "out"
    real_write = store_module._write_and_flush
    calls = []

    def disk_fills_on_the_third_row(handle, text):
        calls.append(text)
        if len(calls) == 5:  # 3rd row's history line (each row: history line, then CSV row)
            handle.write(text[:7])  # a short write, then the device is full
            handle.flush()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(handle.name))
        real_write(handle, text)

    monkeypatch.setattr(store_module, "_write_and_flush", disk_fills_on_the_third_row)
    capsys.readouterr()
    assert main(["run", str(config), "--out", str(out)]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert "No space left on device" in line and "--resume" in line and "2 rows" in line
    _, kept = read_csv(out / "runs.csv")
    assert len(kept) == 2

    monkeypatch.setattr(store_module, "_write_and_flush", real_write)
    assert main(["run", str(config), "--out", str(out), "--resume"]) == 0
    _, resumed = read_csv(out / "runs.csv")
    _, full = read_csv(tmp_path / "full" / "runs.csv")
    assert numbers_only(resumed) == numbers_only(full)


# --- 5. --resume refuses a foreign or damaged folder before touching it ------------------------


def _damage_header(out: Path) -> None:
    text = (out / "runs.csv").read_text()
    (out / "runs.csv").write_text(text.replace("case,solver,seed", "case,method,seed", 1))


def _damage_case(out: Path) -> None:
    """Rows (and their histories) of another config's case: a journal copied in."""
    for name in ("runs.csv", "histories.jsonl"):
        (out / name).write_text((out / name).read_text().replace("task0-limits0", "elsewhere"))


def _damage_seed(out: Path) -> None:
    lines = (out / "runs.csv").read_text().splitlines(keepends=True)
    case, solver, _, rest = lines[1].split(",", 3)
    lines[1] = ",".join([case, solver, "zero", rest])
    (out / "runs.csv").write_text("".join(lines))


def _damage_history(out: Path) -> None:
    lines = (out / "histories.jsonl").read_text().splitlines(keepends=True)
    lines[1] = lines[1][:40] + "\n"  # complete (newline-terminated) but not JSON
    (out / "histories.jsonl").write_text("".join(lines))


def _damage_encoding(out: Path) -> None:
    data = (out / "runs.csv").read_bytes()
    (out / "runs.csv").write_bytes(data.replace(b"improved_pso", b"impr\xffved_pso", 1))


@pytest.mark.parametrize(
    ("damage", "expected"),
    [
        (_damage_header, "column 2 is 'method', expected 'solver'"),
        (_damage_case, "case 'elsewhere'"),
        (_damage_seed, "seed 'zero' is not an integer"),
        (_damage_history, "histories.jsonl line 2 is not valid JSON"),
        (_damage_encoding, "is not UTF-8 text (byte 0xff"),
    ],
    ids=["foreign-header", "foreign-rows", "seed", "history-line", "encoding"],
)
def test_resume_refuses_a_bad_journal_and_writes_nothing(tmp_path, capsys, damage, expected):
    config = tiny_config(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out)]) == 0
    # Removed so that a lock taken before validating would show in the snapshot.
    (out / LOCK_FILE).unlink(missing_ok=True)
    damage(out)
    before = _snapshot(out)
    capsys.readouterr()
    assert main(["run", str(config), "--out", str(out), "--resume"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith("error: --resume: ") and expected in line, line
    assert _snapshot(out) == before


# --- 6. plots ----------------------------------------------------------------------------------


def test_plotting_library_import_leaves_the_backend_alone():
    code = (
        "import matplotlib; matplotlib.use('pdf'); import experiments.plots; "
        "print(matplotlib.get_backend())"
    )
    completed = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60
    )
    assert completed.stdout.strip() == "pdf", completed.stderr


def _sweep_config(tmp_path: Path) -> Path:
    """The tiny config over two limit sets: two cases, so two independent plot sets."""
    text = tiny_config(tmp_path).read_text()
    sweep = text.replace(
        "[limits]\nmax_velocity_rad_s = 10.0\n",
        '[[limits]]\nname = "v10"\nmax_velocity_rad_s = 10.0\n'
        '[[limits]]\nname = "v12"\nmax_velocity_rad_s = 12.0\n',
    )
    path = tmp_path / "sweep.toml"
    path.write_text(sweep)
    return path


def test_plots_are_drawn_on_worker_processes(tmp_path, monkeypatch):
    import experiments.plots as plots

    config_path = _sweep_config(tmp_path)
    assert main(["run", str(config_path), "--out", str(tmp_path / "o"), "--no-plots"]) == 0

    def record_pid(config, case, case_runs, histories, folder):
        (folder / "drawn_by.png").write_text(f"{os.getpid()} {case.id} {len(case_runs)}")

    monkeypatch.setattr(plots, "_case_plots", record_pid)  # forked workers inherit the patch
    written = plots.write_plots(load_config(config_path), tmp_path / "o", jobs=2)
    drawn = [path.read_text().split() for path in written]
    assert [(case, n) for _, case, n in drawn] == [("task0-v10", "5"), ("task0-v12", "5")]
    assert all(int(pid) != os.getpid() for pid, _, _ in drawn)


@pytest.mark.slow
def test_plots_on_workers_are_the_same_files(tmp_path):
    """Byte-identical PNGs from one process and from two workers (~20 s)."""
    from experiments.plots import write_plots

    config_path = _sweep_config(tmp_path)
    assert main(["run", str(config_path), "--out", str(tmp_path / "one"), "--no-plots"]) == 0
    shutil.copytree(tmp_path / "one", tmp_path / "two")
    config = load_config(config_path)
    one = write_plots(config, tmp_path / "one", jobs=1)
    two = write_plots(config, tmp_path / "two", jobs=2)
    assert [p.relative_to(tmp_path / "one") for p in one] == [
        p.relative_to(tmp_path / "two") for p in two
    ]
    assert len(one) >= 2 * 5
    for a, b in zip(one, two, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


# --- 7. batched durability ---------------------------------------------------------------------


def test_journal_fsyncs_in_batches_yet_every_row_reaches_the_file(tmp_path, monkeypatch):
    syncs = []
    real_fsync = os.fsync
    monkeypatch.setattr(store_module.os, "fsync", lambda fd: syncs.append(fd) or real_fsync(fd))
    store = RunStore(
        tmp_path, RunRecord.columns(1), lambda k: k[2], resume=False, sync_interval_s=60
    )
    syncs.clear()
    n_rows = 200
    with store:
        for seed in range(n_rows):
            row = {"case": "c", "solver": "s", "seed": seed, "t_1": 0.1}
            store.append(("c", "s", seed), row, {"best_fitness": [1.0]})
            # Flushed at once: a kill of this process now would lose no row.
            assert len(read_runs(tmp_path / "runs.csv")[1]) == seed + 1
    # Two files per batch of 64 rows (3 batches), plus the close (8 rows left).
    assert len(syncs) == 2 * 4
    assert store.n_syncs == 4


def test_journal_syncs_on_interrupt(tmp_path, monkeypatch):
    store = RunStore(
        tmp_path, RunRecord.columns(1), lambda k: k[2], resume=False, sync_interval_s=60
    )
    with pytest.raises(KeyboardInterrupt), store:
        store.append(("c", "s", 0), {"case": "c", "solver": "s", "seed": 0}, {})
        raise KeyboardInterrupt
    assert store.n_syncs == 1
    assert json.loads((tmp_path / "histories.jsonl").read_text())["seed"] == 0


# --- 8. progress bar ---------------------------------------------------------------------------


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_shows_count_rate_and_eta_on_workers(tmp_path, monkeypatch):
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    config = tiny_config(tmp_path)
    assert main(["run", str(config), "--out", str(tmp_path / "o"), "--jobs", "2"]) == 0
    final = terminal.getvalue().split("\r")[-1]
    assert "runs: 100%" in final and "5/5" in final
    assert "run/s" in final or "s/run" in final  # the rate
    assert "<00:00" in final  # elapsed<remaining: the ETA


_POOL_FOR_FORKED_WORKERS = None


def _die_halfway_through_a_result():
    """In a forked worker: write half of a result message, then die (as SIGKILL would)."""
    writer = _POOL_FOR_FORKED_WORKERS._result_queue._writer
    os.write(writer.fileno(), (1000).to_bytes(4, "big") + b"partial")  # 1,000 bytes promised
    os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.skipif(
    "fork" not in __import__("multiprocessing").get_all_start_methods(),
    reason="the worker reaches the pool's pipe through fork",
)
def test_ending_workers_frees_a_pool_left_with_half_a_result():
    """A worker killed mid-write used to leave the pool's shutdown waiting for ever."""
    import threading

    global _POOL_FOR_FORKED_WORKERS
    pool = workers.process_pool(2)
    _POOL_FOR_FORKED_WORKERS = pool
    try:
        future = pool.submit(_die_halfway_through_a_result)
        deadline = time.monotonic() + 20.0
        while not any(not p.is_alive() for p in pool._processes.values()):
            assert time.monotonic() < deadline
            time.sleep(0.01)
        time.sleep(0.2)  # the manager thread is now blocked reading the rest
        workers.end_workers(pool)
        finished = threading.Event()
        threading.Thread(
            target=lambda: (pool.shutdown(wait=True), finished.set()), daemon=True
        ).start()
        assert finished.wait(15.0), "the pool's shutdown hung on the half-written result"
        assert future.done()
    finally:
        _POOL_FOR_FORKED_WORKERS = None
