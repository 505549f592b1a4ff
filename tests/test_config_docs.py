"""Every key a config accepts is documented in ``experiments/configs/README.md``.

The parsers say which keys each table accepts when they validate it (``_check_keys``);
this test records those sets while parsing a run config and a sweep config that use
every table, and looks for each key in the README, in backticks as ``key`` or
``[table] key``, or for a table as ``[key]`` or ``[parent.key]``. A key added to a
parser without a line there fails it.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from experiments import config, config_fields, robot_config, sweep_config

README = Path(__file__).resolve().parents[1] / "experiments" / "configs" / "README.md"

POINTS = (
    "[[-400, -300, 750], [-400, -300, 800], [-100, -50, 850], [200, 200, 800], [200, 200, 750]]"
)

RUN_CONFIG = f"""
name = "docs"
plots = false
[robot]
base_radius_mm = 205.0
[[tasks]]
name = "gate"
points_mm = {POINTS}
degrees = [4, 3, 3, 4]
[tasks.clearance]
point_mm = [0.0, 0.0, 820.0]
normal = [0.0, 0.0, -1.0]
[[limits]]
name = "v"
max_velocity_rad_s = 10.0
max_acceleration_rad_s2 = 400.0
segment_time_bounds_s = [0.05, 0.1]
[solvers.improved_pso]
particles = 4
iterations = 2
seeds = 1
"""

SWEEP_CONFIG = """
name = "docs_sweep"
[sweep]
tasks = 2
seed = 0
segments = [4, 5]
[[sweep.geometries]]
name = "small"
base_radius_mm = 100.0
upper_arm_mm = 250.0
lower_arm_mm = 550.0
effector_radius_mm = 30.0
xy_mm = [-100.0, 100.0]
z_mm = [550.0, 650.0]
[limits]
max_velocity_rad_s = 10.0
[solvers.improved_pso]
particles = 4
iterations = 2
seeds = 1
"""


def _documented(key: str, text: str) -> bool:
    """Whether ``key`` is in backticks as ``key`` or ``[table] key``, or as a table's
    name (``[key]``, ``[[key]]``, ``[parent.key]``, ``[key.<name>]``)."""
    key = re.escape(key)
    as_key = rf"`(\[[^\]`]*\] )?{key}`"
    as_table = rf"`[^`\n]*\[\[?([^\]`]*\.)?{key}(\]|\.)[^`\n]*`"
    return bool(re.search(as_key, text) or re.search(as_table, text))


@pytest.fixture(scope="module")
def accepted_keys() -> dict[str, set[str]]:
    """The keys each validated table accepts, by the table's field name."""
    recorded: dict[str, set[str]] = {}
    original = config_fields._check_keys

    def recording(where, table, *, required, allowed, either=False):
        keys = set(required) | set(allowed) | ({"task", "tasks", "limits"} if either else set())
        recorded.setdefault(where or "(top level)", set()).update(keys)
        return original(where, table, required=required, allowed=allowed, either=either)

    with pytest.MonkeyPatch.context() as patch:
        for module in (config, robot_config, sweep_config):
            patch.setattr(module, "_check_keys", recording)
        config.parse_config(RUN_CONFIG)
        sweep_config.parse_sweep_config(SWEEP_CONFIG)
    return recorded


def test_every_table_was_validated(accepted_keys):
    assert {"(top level)", "robot", "tasks[0]", "tasks[0].clearance", "limits[0]", "sweep"} <= set(
        accepted_keys
    ), sorted(accepted_keys)
    assert any(where.startswith("sweep.geometries") for where in accepted_keys), accepted_keys


def test_every_accepted_key_is_documented(accepted_keys):
    text = README.read_text(encoding="utf-8")
    missing = sorted(
        f"{where}: {key}"
        for where, keys in accepted_keys.items()
        for key in keys
        if not _documented(key, text)
    )
    assert not missing, f"keys missing from {README.name}: {missing}"
