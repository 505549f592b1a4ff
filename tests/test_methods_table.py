"""The methods table of a config with the OCP bound, recomputed from runs.csv."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main

CONFIG = """
name = "methods_check"

[task]
points_mm = [[-400, -300, 750], [-400, -300, 800], [-100, -50, 850],
             [200, 200, 800], [200, 200, 750]]

[task.clearance]
point_mm = [0.0, 0.0, 790.0]
normal = [0.0, 0.0, 1.0]

[limits]
name = "v10a400"
max_velocity_rad_s = 10.0
max_acceleration_rad_s2 = 400.0
segment_time_bounds_s = [0.01, 0.1]

[solvers.ipopt]
seeds = 1
n_random_starts = 0

[solvers.ocp]
n_intervals = 10
seeds = 1
"""


def test_the_methods_table_and_figures_follow_from_runs_csv(tmp_path):
    config = tmp_path / "methods.toml"
    config.write_text(CONFIG, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out)]) == 0
    runs = pd.read_csv(out / "runs.csv")
    table = pd.read_csv(out / "methods.csv")
    assert list(table["solver"]) == ["ipopt", "ocp"]
    totals = dict(zip(runs["solver"], runs["total_time_s"], strict=True))
    by_solver = table.set_index("solver")
    assert by_solver.loc["ipopt", "over_ocp"] == pytest.approx(totals["ipopt"] / totals["ocp"])
    assert by_solver.loc["ocp", "over_best_4334"] == pytest.approx(totals["ocp"] / totals["ipopt"])
    margin = np.minimum(runs["min_joint_angle_deg"] + 40.0, 80.0 - runs["max_joint_angle_deg"])
    assert np.allclose(by_solver["joint_range_margin_deg"], margin)
    # the clearance plane lies 10 mm below the fixed lift points: both motions clear it
    assert np.all(runs["clearance_margin_mm"] > 0.0)
    assert np.all(runs["path_length_mm"] > np.linalg.norm([600.0, 500.0]))  # the chord
    for figure in ("ocp_vs_spline_joints.png", "cartesian_paths.png"):
        assert (out / "plots" / figure).stat().st_size > 0
    assert "## task0-v10a400" in (out / "methods.md").read_text(encoding="utf-8")
