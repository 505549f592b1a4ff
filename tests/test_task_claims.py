"""The slow runs' task sharing (``DELTA_OCP_TASK_CLAIMS``): every task judged once.

Processes that share a claims directory take the tasks as they go, so a block of
tasks of uneven cost ends on every core at once. Checked here in one process (a
claimed task is skipped) and with two real processes judging the same 40 tasks at
once: each task is judged by exactly one of them, both take part, and a miss fails the
process that judged it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from test_ipopt_random_tasks import claim_task, run_tasks

TESTS_DIR = Path(__file__).resolve().parent


def test_a_claimed_task_is_skipped(tmp_path, monkeypatch):
    claims = tmp_path / "claims"
    log = tmp_path / "log"
    monkeypatch.setenv("DELTA_OCP_TASK_CLAIMS", str(claims))
    monkeypatch.setenv("DELTA_OCP_TASK_LOG", str(log))
    assert claim_task(str(claims), 3)  # another process holds task 3
    judged = []
    run_tasks(range(6), lambda seed: judged.append(seed))
    assert judged == [0, 1, 2, 4, 5]
    run_tasks(range(6), lambda seed: judged.append(seed))  # all claimed now
    assert judged == [0, 1, 2, 4, 5]
    lines = log.read_text().splitlines()
    assert lines == [f"{seed} ok" for seed in (0, 1, 2, 4, 5)] + [
        "done: 0 misses in 5 tasks judged of 5",
        "done: 0 misses in 0 tasks judged of 0",
    ]
    assert sorted(p.name for p in claims.iterdir()) == ["0", "1", "2", "3", "4", "5"]


def test_without_claims_every_task_runs(tmp_path, monkeypatch):
    monkeypatch.delenv("DELTA_OCP_TASK_CLAIMS", raising=False)
    monkeypatch.delenv("DELTA_OCP_TASK_LOG", raising=False)
    judged = []
    run_tasks(range(4), lambda seed: judged.append(seed))
    run_tasks(range(4), lambda seed: judged.append(seed))
    assert judged == [0, 1, 2, 3, 0, 1, 2, 3]


# A child process: waits until both children are ready (so neither takes every task
# before the other has imported), then judges tasks 0-39 at 20 ms each; task 17 is a miss.
CHILD = textwrap.dedent(
    """
    import os, sys, time
    from test_ipopt_random_tasks import run_tasks
    ready = sys.argv[1]
    open(os.path.join(ready, sys.argv[2]), "w").close()
    deadline = time.monotonic() + 120
    while len(os.listdir(ready)) < 2 and time.monotonic() < deadline:
        time.sleep(0.005)

    def miss_of(seed):
        time.sleep(0.02)
        return "task 17 missed" if seed == 17 else None

    run_tasks(range(40), miss_of)
    """
)


def test_two_processes_judge_each_task_once(tmp_path):
    ready = tmp_path / "ready"
    ready.mkdir()
    path = os.pathsep.join([str(TESTS_DIR), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path)
    env["DELTA_OCP_TASK_CLAIMS"] = str(tmp_path / "claims")
    env.pop("DELTA_OCP_TASK_SHARD", None)
    children = []
    for index in range(2):
        env["DELTA_OCP_TASK_LOG"] = str(tmp_path / f"log{index}")
        children.append(
            subprocess.Popen(
                [sys.executable, "-c", CHILD, str(ready), str(index)],
                env=dict(env),
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
        )
    codes = [child.wait(timeout=240) for child in children]
    seeds = []
    for index in range(2):
        lines = (tmp_path / f"log{index}").read_text().splitlines()
        judged = [int(line.split()[0]) for line in lines[:-1]]
        assert judged, f"process {index} judged no task"
        assert lines[-1] == (
            f"done: {int(17 in judged)} misses in {len(judged)} tasks judged of {len(judged)}"
        )
        # The process that judged the miss fails (pytest's assert), the other does not.
        assert codes[index] == (1 if 17 in judged else 0), children[index].stderr.read()
        seeds += judged
    assert sorted(seeds) == list(range(40))
