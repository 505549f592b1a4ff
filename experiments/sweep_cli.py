"""``delta-ocp sweep``: run a ``[sweep]`` config (exit codes as ``delta-ocp run``)."""

from __future__ import annotations

import argparse
import os
from typing import TYPE_CHECKING

from .config_fields import ConfigError

if TYPE_CHECKING:
    from pathlib import Path

__all__ = ["add_sweep_parser", "command_sweep"]

DEFAULT_SWEEP = "sweep"


def add_sweep_parser(commands) -> None:
    """Add the ``sweep`` subcommand to the CLI's subparsers."""
    sweep = commands.add_parser("sweep", help="run a [sweep] config: random tasks at scale")
    sweep.add_argument(
        "config",
        nargs="?",
        default=DEFAULT_SWEEP,
        help="TOML file or shipped config name (default: sweep)",
    )
    sweep.add_argument("--out", default=None, help="output folder (default: results/<name>/)")
    sweep.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="local worker processes, or the LocalCluster's with --executor dask (default 1)",
    )
    sweep.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="local process pool (default) or a dask.distributed LocalCluster",
    )
    sweep.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on the Dask scheduler at ADDRESS (e.g. tcp://127.0.0.1:8786)",
    )
    sweep.add_argument(
        "--resume",
        action="store_true",
        help="continue the sweep in the output folder (sweep.tasks may grow)",
    )
    sweep.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    sweep.add_argument(
        "-v", "--verbose", action="count", default=0, dest="verbose_sub", help=argparse.SUPPRESS
    )


def _config_text(spec: str) -> tuple[str, Path | None]:
    """The config's text, as ``run`` reads it (cli.config_source), and its path if a file."""
    from pathlib import Path  # here: `delta-ocp ik` imports this module and needs no pathlib

    from .cli import config_source

    text, _ = config_source(spec)
    return text, Path(spec) if os.path.isfile(spec) else None


def command_sweep(args, argv) -> int:
    """Run ``delta-ocp sweep``; raise ConfigError (exit 2) on bad input before anything runs."""
    from .cli import output_folder
    from .runner import sigterm_as_interrupt
    from .sweep import run_sweep
    from .sweep_config import parse_sweep_config  # imports the problem: only when run

    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    text, path = _config_text(args.config)
    config = parse_sweep_config(text)
    out_dir = output_folder(args.out, config.name)
    import matplotlib

    matplotlib.use("Agg")
    with sigterm_as_interrupt():
        outcome = run_sweep(
            config,
            out_dir,
            jobs=args.jobs,
            executor=args.executor,
            scheduler=args.scheduler,
            resume=args.resume,
            plots=False if args.no_plots else None,
            config_path=path,
            command_line=["delta-ocp", *argv],
        )
    print((out_dir / "report.md").read_text(encoding="utf-8"))
    print(
        f"{outcome.n_rows} units ({outcome.n_new_rows} new, {outcome.n_failures} failed "
        f"attempts) in {outcome.wall_time_s:.1f} s; results in {outcome.out_dir}/"
    )
    if outcome.peak_rss_mb is not None:
        workers = outcome.peak_worker_rss_mb
        print(
            f"peak RSS: {outcome.peak_rss_mb:.0f} MB (this process)"
            + (f", {workers:.0f} MB (largest worker)" if workers else "")
        )
    return 0
