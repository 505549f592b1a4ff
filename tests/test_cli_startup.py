"""`delta-ocp ik` imports only what it needs (start-up time: benchmarks/bench_cli_startup.py)."""

from __future__ import annotations

import subprocess
import sys

# numpy: ik solves one point in plain floats. logging: ik logs nothing, and the
# libraries' NullHandlers come with their first logger.
HEAVY = ("numpy", "pandas", "matplotlib", "casadi", "scipy", "tqdm", "pso", "logging")
HEAVY_OWN = ("experiments.runner", "experiments.tables", "delta_ocp.problem", "delta_ocp.solvers")

PROBE = f"""
import sys
from experiments.cli import main
code = main(["ik", "0", "0", "750"])
loaded = sorted(
    m for m in sys.modules
    if m.split(".")[0] in {HEAVY!r} or m.startswith({HEAVY_OWN!r})
)
print(code, loaded, "experiments.config" in sys.modules)
"""


def test_ik_imports_neither_numpy_nor_solvers_nor_runner_nor_plotting():
    out = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, check=True, timeout=60
    ).stdout.splitlines()
    assert out[0].startswith("point (0, 0, 750) mm -> joint angles (deg): -12.7617")
    # [robot] is read by experiments.robot_config: the case records (.config) stay unloaded.
    assert out[-1] == "0 [] False"


def test_library_loggers_get_their_null_handler_on_first_use():
    probe = (
        "import logging, sys\n"
        "import delta_ocp.solvers.segment_nlp.solve, experiments.runner\n"
        "print([type(h).__name__ for name in ('delta_ocp', 'experiments')"
        " for h in logging.getLogger(name).handlers])\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    assert out.strip() == "['NullHandler', 'NullHandler']"
