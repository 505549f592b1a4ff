"""experiments: the ``delta-ocp`` command that turns TOML configs into CSV tables and plots.

Modules, one concept each:

- :mod:`~experiments.config`: TOML -> validated frozen dataclasses (schema and defaults
  in its docstring and in ``configs/README.md``); every case's problem is built at load.
- :mod:`~experiments.config_fields`: the field validators (one-line ConfigError naming
  the field and the value) shared by the run and sweep configs.
- :mod:`~experiments.robot_config`: the [robot] table (all that ``delta-ocp ik`` reads).
- :mod:`~experiments.runner`: plan case × solver × seed runs, execute them (``jobs``
  processes), resumable.
- :mod:`~experiments.store`: the durable run journal (``runs.csv``, ``histories.jsonl``).
- :mod:`~experiments.workers`: worker pools whose processes never outlive the run.
- :mod:`~experiments.tables`: ``summary.csv``, the paper's Tables 2 and 3 side by side,
  the reduction against 0.1 s per segment, ``report.md``.
- :mod:`~experiments.plots`: the paper's figures, regenerated from the CSV/JSONL files.
- :mod:`~experiments.provenance`: ``meta.json``.
- :mod:`~experiments.paper`: the paper's published numbers.
- :mod:`~experiments.cli`: ``delta-ocp run | ik | check`` (also ``python -m experiments``).
"""

import importlib

# The NullHandler of the library's logger is installed by delta_ocp._logging, on the
# first logger a module asks for: importing logging here would cost `delta-ocp ik` ~10 ms.

__all__ = ["ConfigError", "ExperimentConfig", "load_config", "parse_config"]


def __getattr__(name: str):
    # Resolved on first use, so `delta-ocp ik` does not import the config machinery.
    if name in __all__:
        return getattr(importlib.import_module(".config", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
