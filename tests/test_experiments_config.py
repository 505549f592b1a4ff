"""Config validation: each bad input is one stderr line naming the field, exit 2, no output."""

from __future__ import annotations

import pytest

from experiments.cli import default_config_text, main, shipped_configs
from experiments.config import ConfigError, parse_config

PAPER_POINTS = (
    "[[-400, -300, 750], [-400, -300, 800], [-100, -50, 850], [200, 200, 800], [200, 200, 750]]"
)
GOOD = {
    "name": 'name = "bad"',
    "task": f"[task]\npoints_mm = {PAPER_POINTS}\ndegrees = [4, 3, 3, 4]",
    "limits": "[limits]\nmax_velocity_rad_s = 10.0\nsegment_time_bounds_s = [0.05, 0.1]",
    "solvers": "[solvers.improved_pso]\nparticles = 4\niterations = 2\nseeds = 1",
}


def config_text(**replace) -> str:
    parts = {**GOOD, **replace}
    return "\n".join(v for v in parts.values() if v) + "\n"


def test_good_config_parses_with_documented_defaults():
    config = parse_config(config_text())
    assert config.robot.base_radius_mm == 205.0 and config.robot.joint_limits_deg == (-40.0, 80.0)
    (case,) = config.cases
    assert case.id == "task0-limits0"
    assert case.limits.max_acceleration_rad_s2 is None
    assert config.solvers[0].seeds == (0,)
    assert (config.solvers[0].options.n_particles, config.solvers[0].options.n_iterations) == (4, 2)


def test_sweep_cases_have_stable_ids():
    text = config_text(
        task=(
            f'[[tasks]]\nname = "a"\npoints_mm = {PAPER_POINTS}\n'
            f"[[tasks]]\npoints_mm = {PAPER_POINTS}\n"
        ),
        limits=(
            "[[limits]]\nmax_velocity_rad_s = 10.0\n"
            '[[limits]]\nname = "fast"\nmax_velocity_rad_s = 12.0\n'
        ),
    )
    config = parse_config(text)
    assert [c.id for c in config.cases] == ["a-limits0", "a-fast", "task1-limits0", "task1-fast"]


def test_seed_list_and_count():
    text = config_text(solvers="[solvers.standard_pso]\nseeds = [5, 2]\n[solvers.improved_pso]\n")
    config = parse_config(text)
    # Solver order is the package's (improved before standard), whatever the file's order.
    assert [s.name for s in config.solvers] == ["improved_pso", "standard_pso"]
    assert config.solver("standard_pso").seeds == (5, 2)
    assert config.solver("improved_pso").seeds == tuple(range(30))


@pytest.mark.parametrize("name", ["paper", "paper_bounds_0.01", "paper_accel_400", "smoke"])
def test_shipped_configs_are_valid(name):
    text = default_config_text(name)
    if False:
        text = text.split("[solvers.ipopt]")[0]
    config = parse_config(text)
    assert config.name == name
    assert name in shipped_configs()


def test_paper_config_is_the_papers_setting():
    config = parse_config(default_config_text("paper"))
    # Both readings of the paper (Table 3's t >= 0.05 s and the stated t >= 0.01 s), each
    # with and without a 400 rad/s² acceleration limit; always 10 rad/s.
    readings = {
        (c.limits.segment_time_bounds_s, c.limits.max_acceleration_rad_s2) for c in config.cases
    }
    assert readings == {
        ((0.05, 0.1), None),
        ((0.01, 0.1), None),
        ((0.05, 0.1), 400.0),
        ((0.01, 0.1), 400.0),
    }
    for case in config.cases:
        assert case.limits.max_velocity_rad_s == 10.0
        assert case.task.degrees == (4, 3, 3, 4)
    kinds = {solver.solver for solver in config.solvers}
    assert kinds == {"improved_pso", "standard_pso", "ipopt", "sqp"}
    for solver in config.solvers:
        assert solver.seeds == tuple(range(30))
        if solver.solver not in ("ipopt", "sqp"):
            assert solver.options.n_particles == 20 and solver.options.n_iterations == 200
    graded = config.solver("improved_pso_graded")
    assert graded.solver == "improved_pso" and graded.options.constraint_handling == "graded"


def test_labelled_solver_variant_needs_a_known_solver():
    base = default_config_text("smoke").split("[solvers.improved_pso]")[0]
    with pytest.raises(ConfigError, match=r"solvers\.fast\.solver"):
        parse_config(base + '[solvers.fast]\nsolver = "genetic"\nseeds = 1\n')
    config = parse_config(base + '[solvers.fast]\nsolver = "standard_pso"\nseeds = 1\n')
    assert config.solvers[0].name == "fast" and config.solvers[0].solver == "standard_pso"


V10 = "[limits]\nmax_velocity_rad_s = 10\n"
BAD_INPUTS = {
    "missing name": ({"name": ""}, "name"),
    "missing velocity": ({"limits": "[limits]\nsegment_time_bounds_s = [0.05, 0.1]"},
                         "limits.max_velocity_rad_s"),
    "missing task": ({"task": ""}, "task"),
    "unknown top key": ({"name": 'name = "bad"\ncolour = "red"'}, "colour"),
    "unknown limits key": ({"limits": "[limits]\nmax_velocity_rad_s = 10.0\nmax_speed = 3"},
                           "limits.max_speed"),
    "unknown robot key": ({"name": 'name = "bad"\n[robot]\nheight_mm = 3'}, "robot.height_mm"),
    "unknown solver": ({"solvers": "[solvers.genetic]\nseeds = 1"}, "solvers.genetic"),
    "unknown pso option": ({"solvers": "[solvers.improved_pso]\ninertia = 0.5"},
                           "solvers.improved_pso.inertia"),
    "wrong type number": ({"name": 'name = "bad"\n[robot]\nupper_arm_mm = "400"'},
                          "robot.upper_arm_mm"),
    "wrong type points": ({"task": '[task]\npoints_mm = "h0 h1"'}, "task.points_mm"),
    "wrong type seeds": ({"solvers": '[solvers.improved_pso]\nseeds = "all"'},
                         "solvers.improved_pso.seeds"),
    "negative velocity": ({"limits": "[limits]\nmax_velocity_rad_s = -3"},
                          "limits.max_velocity_rad_s must be > 0, got -3"),
    "zero acceleration": ({"limits": V10 + "max_acceleration_rad_s2 = 0"},
                          "limits.max_acceleration_rad_s2"),
    "negative jerk": ({"limits": V10 + "max_jerk_rad_s3 = -1"},
                      "limits.max_jerk_rad_s3"),
    "inverted bounds": ({"limits": V10 + "segment_time_bounds_s = [0.1, 0.05]"},
                        "limits.segment_time_bounds_s"),
    "zero lower bound": ({"limits": V10 + "segment_time_bounds_s = [0, 0.1]"},
                         "limits.segment_time_bounds_s"),
    "unreachable point": (
        {"task": "[task]\npoints_mm = [[-400, -300, 750], [-400, -300, 800], [0, 0, 3000], "
                 "[200, 200, 800], [200, 200, 750]]"},
        "task.points_mm[2]",
    ),
    # (0, 0, 600) mm puts every joint near -52 deg, below the -40 deg stop.
    "outside joint range": (
        {"task": "[task]\npoints_mm = [[-400, -300, 750], [-400, -300, 800], [0, 0, 600], "
                 "[200, 200, 800], [200, 200, 750]]"},
        "task.points_mm[2]",
    ),
    "impossible degrees": ({"task": f"[task]\npoints_mm = {PAPER_POINTS}\ndegrees = [3, 3, 3, 3]"},
                           "task.degrees"),
    "points vs degrees": ({"task": f"[task]\npoints_mm = {PAPER_POINTS}\ndegrees = [4, 3, 4]"},
                          "task.points_mm"),
    "bad pso value": ({"solvers": "[solvers.improved_pso]\nparticles = 1"},
                      "solvers.improved_pso.particles"),
    "bad joint limits": ({"name": 'name = "bad"\n[robot]\njoint_limits_deg = [80, -40]'},
                         "robot.joint_limits_deg"),
    "no solvers": ({"solvers": "[solvers]"}, "solvers"),
    "not toml": ({"name": "name = "}, "TOML"),
    "zero clearance normal": (
        {"task": f"[task]\npoints_mm = {PAPER_POINTS}\n[task.clearance]\n"
                 "point_mm = [0, 0, 790]\nnormal = [0, 0, 0]"},
        "task.clearance",
    ),
    "clearance span": (
        {"task": f"[task]\npoints_mm = {PAPER_POINTS}\n[task.clearance]\n"
                 "point_mm = [0, 0, 790]\nnormal = [0, 0, 1]\nlast_key_point = 9"},
        "task.clearance",
    ),
    "unknown clearance key": (
        {"task": f"[task]\npoints_mm = {PAPER_POINTS}\n[task.clearance]\n"
                 "point_mm = [0, 0, 790]\nnormal = [0, 0, 1]\nheight = 3"},
        "task.clearance.height",
    ),
    "bad via box": ({"solvers": "[solvers.ipopt_free]\nvia_box_mm = [[1, 0, 0], [2, 2, 2]]"},
                    "solvers.ipopt_free.via_box_mm"),
    "bad free degrees": ({"solvers": "[solvers.ipopt_free]\ndegrees = [3, 3, 3, 3]"},
                         "solvers.ipopt_free.degrees"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_exit_2_one_line_nothing_written(case, tmp_path, capsys):
    replace, field = BAD_INPUTS[case]
    config = tmp_path / "bad.toml"
    config.write_text(config_text(**replace), encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("error: ") and field in lines[0]
    assert captured.out == ""
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_bad_input_raises_config_error_in_library():
    with pytest.raises(ConfigError, match=r"limits\.max_velocity_rad_s must be > 0, got -3"):
        parse_config(config_text(limits="[limits]\nmax_velocity_rad_s = -3"))


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["run", "no_such_config"], "no_such_config"),
        (["run", "--jobs", "0"], "--jobs"),
        (["run", "--jobs", "two"], "--jobs"),
        (["frobnicate"], "frobnicate"),
    ],
)
def test_bad_command_line_exit_2(argv, needle, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]
    assert list(tmp_path.iterdir()) == []
