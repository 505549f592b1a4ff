"""delta_ocp.allocator: glibc's thresholds fixed on request, and only then."""

from __future__ import annotations

import subprocess
import sys

import pytest

from delta_ocp import allocator

LINUX = sys.platform.startswith("linux")


class _FakeMallopt:
    def __init__(self, answer: int = 1) -> None:
        self.calls: list[tuple[int, int]] = []
        self.answer = answer

    def __call__(self, parameter: int, value: int) -> int:
        self.calls.append((parameter, value))
        return self.answer


@pytest.fixture
def fake_mallopt(monkeypatch):
    fake = _FakeMallopt()
    monkeypatch.setattr(allocator, "_mallopt", lambda: fake)
    monkeypatch.delenv(allocator.DISABLE_ENV, raising=False)
    return fake


def test_sets_the_mmap_and_trim_thresholds(fake_mallopt):
    assert allocator.keep_freed_memory() is True
    # <malloc.h>: M_MMAP_THRESHOLD = -3, M_TRIM_THRESHOLD = -1
    assert sorted(fake_mallopt.calls) == [(-3, 16 << 20), (-1, 64 << 20)]


@pytest.mark.parametrize("value", ["0", "false", "No", " off "])
def test_environment_variable_keeps_the_defaults(fake_mallopt, monkeypatch, value):
    monkeypatch.setenv(allocator.DISABLE_ENV, value)
    assert allocator.keep_freed_memory() is False
    assert fake_mallopt.calls == []


def test_a_refused_setting_reports_false(fake_mallopt):
    fake_mallopt.answer = 0  # glibc's answer to a value it does not take
    assert allocator.keep_freed_memory() is False


def test_no_mallopt_is_a_no_op(monkeypatch):
    monkeypatch.setattr(allocator, "_mallopt", lambda: None)
    monkeypatch.delenv(allocator.DISABLE_ENV, raising=False)
    assert allocator.keep_freed_memory() is False


@pytest.mark.skipif(not LINUX, reason="glibc's mallopt")
def test_real_mallopt_accepts_the_setting():
    assert allocator.keep_freed_memory() is True


@pytest.mark.skipif(not LINUX, reason="glibc's mallopt")
def test_swarm_evaluations_stop_faulting_pages_in():
    # A swarm of 600 time vectors frees and reallocates ~1 MB arrays every evaluation;
    # with the thresholds fixed the pages stay mapped. (Without them, 444 page faults
    # per evaluation were counted in some heap states; the count is the kernel's, not a
    # timing.)
    probe = (
        "import resource, numpy as np\n"
        "from delta_ocp import keep_freed_memory, paper_problem\n"
        "assert keep_freed_memory()\n"
        "problem = paper_problem()\n"
        "times = np.random.default_rng(0).uniform(0.05, 0.1, (600, 4))\n"
        "for _ in range(20): problem.evaluate(times)\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt\n"
        "for _ in range(200): problem.evaluate(times)\n"
        "print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 200)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120
    )
    assert float(out.stdout) < 10.0


def test_the_cli_sets_it_for_run_and_sweep_only(monkeypatch, tmp_path):
    from experiments import cli

    calls = []
    monkeypatch.setattr(allocator, "keep_freed_memory", lambda: calls.append(1) or True)
    assert cli.main(["ik", "0", "0", "750"]) == 0
    assert calls == []
    missing = str(tmp_path / "missing.toml")
    assert cli.main(["run", missing, "--out", str(tmp_path / "out")]) == 2  # bad input
    assert cli.main(["sweep", missing, "--out", str(tmp_path / "out2")]) == 2
    assert calls == [1, 1]
