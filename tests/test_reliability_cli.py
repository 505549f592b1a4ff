"""Bad input at the edges: one `error:` line, exit 2, nothing written, never a traceback.

Explicit cases for each reported failure, then hypothesis fuzzing of every non-solver
section of the config and of the `run`, `ik` and `check` command lines.
"""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from experiments.cli import main
from experiments.config import MAX_SEEDS, ConfigError, parse_config

POINTS = (
    "[[-400, -300, 750], [-400, -300, 800], [-100, -50, 850], [200, 200, 800], [200, 200, 750]]"
)
#: A valid config whose only solver has the tiniest budget (for the valid fuzzed runs).
SECTIONS = {
    "name": 'name = "fuzz"\nplots = false',
    "robot": "",
    "task": f"[task]\npoints_mm = {POINTS}",
    "limits": "[limits]\nmax_velocity_rad_s = 10.0",
    "solvers": "[solvers.improved_pso]\nseeds = 1\nparticles = 2\niterations = 1",
}


def config_text(**replace) -> str:
    return "\n".join({**SECTIONS, **replace}.values()) + "\n"


def assert_one_error_line(captured, needle=""):
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("error: "), captured.err
    assert "Traceback" not in captured.err
    assert needle in lines[0], lines[0]


def run_bad(tmp_path, capsys, data: bytes, needle=""):
    config = tmp_path / "bad.toml"
    config.write_bytes(data)
    out = tmp_path / "out"
    code = main(["run", str(config), "--no-plots", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2, captured
    assert_one_error_line(captured, needle)
    assert captured.out == ""
    assert not out.exists()


# --- item 4: each reported traceback ---------------------------------------------------


@pytest.mark.parametrize(
    "data",
    [config_text().encode("latin-1").replace(b"fuzz", b"f\xe9zz"), b"\x89PNG\r\n\x1a\n\x00\xff"],
    ids=["latin-1", "binary"],
)
def test_non_utf8_config(tmp_path, capsys, data):
    run_bad(tmp_path, capsys, data, "not UTF-8")


@pytest.mark.parametrize(
    ("replace", "needle"),
    [
        ({"robot": "[robot]\nupper_arm_mm = 1e308"}, "upper_arm_mm"),
        ({"robot": "[robot]\narm_angles_deg = [0, 0, 0]"}, "arm_angles"),
        ({"robot": f"[robot]\nlower_arm_mm = {10**400}"}, "lower_arm_mm"),
        ({"solvers": "[solvers.improved_pso]\nseeds = 1000000000"}, str(MAX_SEEDS)),
        ({"limits": "[limits]\nmax_velocity_rad_s = 1e-308"}, "max_velocity_rad_s"),
        ({"limits": "[limits]\nmax_velocity_rad_s = 10\nmax_jerk_rad_s3 = 1e300"}, "max_jerk"),
        (
            {"limits": "[limits]\nmax_velocity_rad_s = 10\nsegment_time_bounds_s = [1e-308, 0.1]"},
            "segment_time_bounds_s",
        ),
        ({"task": f"[task]\npoints_mm = {POINTS.replace('750', '1e160', 1)}"}, "unreachable"),
    ],
)
@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_extreme_values_are_one_line_errors(tmp_path, capsys, replace, needle):
    run_bad(tmp_path, capsys, config_text(**replace).encode(), needle)


@pytest.mark.parametrize(
    "argv",
    [
        ["ik", "1e160", "0", "800"],
        ["ik", "nan", "0", "800"],
        ["check", "smoke", "--times", "1e-300", "1", "1", "1"],
        ["check", "smoke", "--times", "1e308", "1", "1", "1"],
        ["check", "smoke", "--times", "inf", "0.1", "0.1", "0.1"],
    ],
)
@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_extreme_command_lines_are_one_line_errors(capsys, argv):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert_one_error_line(captured)
    assert captured.out == ""


def test_check_validates_every_case_before_printing(tmp_path, capsys):
    # Two tasks with 4 and 3 segments: no --times fits both, so nothing may be printed.
    three = "[[-400, -300, 750], [-400, -300, 800], [200, 200, 800], [200, 200, 750]]"
    tasks = f"[[tasks]]\npoints_mm = {POINTS}\n[[tasks]]\npoints_mm = {three}\ndegrees = [4, 3, 4]"
    config = tmp_path / "two.toml"
    config.write_text(config_text(task=tasks), encoding="utf-8")
    assert main(["check", str(config), "--times", "0.1", "0.1", "0.1", "0.1"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert_one_error_line(captured, "task1")


def test_library_error_names_the_table():
    with pytest.raises(ConfigError, match=r"limits: max_acceleration_rad_s2 .*1e\+20"):
        parse_config(
            config_text(limits="[limits]\nmax_velocity_rad_s = 1\nmax_acceleration_rad_s2 = 1e20")
        )


# --- item 5: fuzzing ---------------------------------------------------------------------

WEIRD_FLOATS = st.sampled_from(
    [0.0, -0.0, -1.0, 1e-308, 5e-324, 1e308, math.inf, -math.inf, math.nan, 1e160, 1e-9, 1e6]
)
SCALARS = st.one_of(
    WEIRD_FLOATS,
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**400),
    st.booleans(),
    st.text(max_size=5),
)
VALUES = st.one_of(
    SCALARS, st.lists(SCALARS, max_size=4), st.lists(st.lists(SCALARS, max_size=4), max_size=6)
)


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'
    return "[" + ", ".join(toml_value(v) for v in value) + "]"


FIELDS = {
    "name": ("name", "name"),
    "plots": ("name", "plots"),
    "robot": ("robot", None),
    "task": ("task", None),
    "limits": ("limits", None),
    "seeds": ("solvers", "seeds"),
}
ROBOT_KEYS = ["base_radius_mm", "effector_radius_mm", "upper_arm_mm", "lower_arm_mm",
              "joint_limits_deg", "arm_angles_deg", "unknown"]  # fmt: skip
TASK_KEYS = ["points_mm", "degrees", "name", "unknown"]
LIMIT_KEYS = ["max_velocity_rad_s", "max_acceleration_rad_s2", "max_jerk_rad_s3",
              "segment_time_bounds_s", "name", "unknown"]  # fmt: skip


@st.composite
def fuzzed_config(draw) -> bytes:
    section = draw(st.sampled_from(list(FIELDS)))
    value = toml_value(draw(VALUES))
    if section == "name":
        replace = {"name": f"name = {value}\nplots = false"}
    elif section == "plots":
        replace = {"name": f'name = "fuzz"\nplots = {value}'}
    elif section == "robot":
        replace = {"robot": f"[robot]\n{draw(st.sampled_from(ROBOT_KEYS))} = {value}"}
    elif section == "task":
        key = draw(st.sampled_from(TASK_KEYS))
        body = f"points_mm = {POINTS}" if key != "points_mm" else ""
        table = draw(st.sampled_from(["[task]", "[[tasks]]"]))
        replace = {"task": f"{table}\n{body}\n{key} = {value}"}
    elif section == "limits":
        key = draw(st.sampled_from(LIMIT_KEYS))
        body = "max_velocity_rad_s = 10.0" if key != "max_velocity_rad_s" else ""
        table = draw(st.sampled_from(["[limits]", "[[limits]]"]))
        replace = {"limits": f"{table}\n{body}\n{key} = {value}"}
    else:
        replace = {
            "solvers": f"[solvers.improved_pso]\nparticles = 2\niterations = 1\nseeds = {value}"
        }
    text = config_text(**replace).encode()
    # Odd bytes: truncation, or a byte spliced in anywhere.
    mangle = draw(st.sampled_from(["none", "none", "truncate", "byte"]))
    if mangle == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    elif mangle == "byte":
        at = draw(st.integers(0, len(text)))
        text = text[:at] + bytes([draw(st.integers(0, 255))]) + text[at:]
    return text


def _parses(data: bytes) -> bool:
    try:
        parse_config(data.decode("utf-8"))
    except (ConfigError, UnicodeDecodeError):
        return False
    return True


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=fuzzed_config())
@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_fuzzed_config_run(tmp_path_factory, capsys, data):
    tmp = tmp_path_factory.mktemp("fuzz")
    config = tmp / "c.toml"
    config.write_bytes(data)
    out = tmp / "out"
    code = main(["run", str(config), "--no-plots", "--out", str(out)])
    captured = capsys.readouterr()
    if _parses(data):  # a valid config runs its one-particle budget to the end
        assert code == 0, captured.err
        return
    assert code == 2, captured
    assert_one_error_line(captured)
    assert captured.out == ""
    assert not out.exists()


@settings(max_examples=150, deadline=None)
@given(data=fuzzed_config())
@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_fuzzed_config_loader_raises_only_config_error(data):
    try:
        parse_config(data.decode("utf-8"))
    except UnicodeDecodeError:
        return
    except ConfigError as exc:
        assert "\n" not in " ".join(str(exc).split())


NUMBER_ARGS = st.one_of(
    WEIRD_FLOATS.map(repr),
    st.floats().map(repr),
    st.text(max_size=4),
    st.sampled_from(["1e400", "-"]),
)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(xyz=st.lists(NUMBER_ARGS, min_size=0, max_size=4))
@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_fuzzed_ik(capsys, xyz):
    code = main(["ik", "--", *xyz])
    captured = capsys.readouterr()
    if code == 0:
        assert len(captured.out.splitlines()) == 1 and captured.err == ""
        return
    assert code == 2
    assert_one_error_line(captured)
    assert captured.out == ""


@settings(
    max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    times=st.lists(NUMBER_ARGS, min_size=0, max_size=5),
    case=st.sampled_from([None, "task0-v10", "x"]),
)
@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_fuzzed_check(capsys, times, case):
    argv = ["check", "smoke", *(["--case", case] if case else []), "--times", "--", *times]
    code = main(argv)
    captured = capsys.readouterr()
    if code in (0, 3):  # the verdict: every case feasible, or some case not
        assert "max_violation" in captured.out and captured.err == ""
        assert ("INFEASIBLE" in captured.out) == (code == 3)
        return
    assert code == 2
    assert_one_error_line(captured)
    assert captured.out == ""


# --- the real process: exit codes and stderr ---------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [["ik", "1e160", "0", "800"], ["check", "smoke", "--times", "1e-300", "1", "1", "1"]],
)
def test_subprocess_exit_code_and_one_line(argv):
    done = subprocess.run(
        [sys.executable, "-m", "experiments", *argv], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2
    assert done.stdout == ""
    assert len(done.stderr.strip().splitlines()) == 1 and done.stderr.startswith("error: ")


def test_subprocess_non_utf8_config(tmp_path):
    config = tmp_path / "bad.toml"
    config.write_bytes(b'name = "\xe9"\n')
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "experiments", "run", str(config), "--no-plots", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith("error: ") and len(done.stderr.strip().splitlines()) == 1
    assert not out.exists()
