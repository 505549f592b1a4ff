"""The ``delta-ocp`` command line: ``run``, ``sweep``, ``plan``, ``ik``, ``check``, ``solvers``.

Exit codes of ``run`` (one line on stderr for each but 0):

- 0: done;
- 1: writing the output failed midway (e.g. a full disk): ``error: writing ...``,
  or a worker process died abruptly (e.g. out of memory); the rows finished so
  far are kept, rerun with ``--resume`` once it is fixed;
- 2: bad input (``error: ...`` naming the field and the value), nothing written:
  a bad config or option, an unusable ``--out`` (empty, a file, under a file,
  ``/proc`` or ``/sys``, not writable), an ``--out`` another run is writing
  (it holds the folder's lock file), or a ``--resume`` of a folder whose journal
  belongs to another config or is damaged;
- 130: interrupted by Ctrl-C (SIGINT); 143: stopped by SIGTERM, handled the
  same way: the workers are ended, the finished rows kept; rerun with ``--resume``.

Workers never outlive the command, even when it is killed (SIGKILL).

``check`` exits 0 when the certificate passes the given times in every case it checks,
3 (as ``plan`` without a certified answer) when it fails them in some case, whose
verdict line then says ``INFEASIBLE``, and 2 on bad input, with nothing printed.

Only what a command needs is imported, when it runs: ``ik`` reads the config's
[robot] table and solves its one point in plain floats, without NumPy, the solvers,
the runner, pandas or matplotlib (``benchmarks/bench_cli_startup.py`` measures it).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import TYPE_CHECKING

from delta_ocp.errors import DeltaOCPError
from delta_ocp.robot.point_kinematics import point_inverse_kinematics

# `ik` reads [robot] only: the field validators and the robot table, not the case records
# of .config; the runner, the solvers, pandas and matplotlib are imported by the commands
# that use them.
from .config_fields import ConfigError, read_config_text
from .plan_cli import EXIT_NOT_CERTIFIED, add_plan_parser, command_plan
from .robot_config import parse_robot
from .solvers_cli import add_solvers_parser, command_solvers
from .sweep_cli import add_sweep_parser, command_sweep

if TYPE_CHECKING:
    from pathlib import Path

    from .config import ExperimentConfig

__all__ = ["default_config_text", "joint_range_line", "main", "resolve_config"]

DEFAULT_CONFIG = "paper"
#: The shipped configs: package data beside this module. A plain os.path, neither
#: importlib.resources, which imports tempfile, zipfile and random (25-70 ms of `ik`), nor
#: pathlib (about 10 ms with the urllib.parse it imports): `ik` needs neither.
SHIPPED_CONFIG_FOLDER = os.path.join(os.path.dirname(os.path.realpath(__file__)), "configs")
#: Test hook: stop a ``run`` after this many new rows, as an interrupt would.
STOP_AFTER_ENV = "DELTA_OCP_STOP_AFTER_ROWS"
EXIT_WRITE_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # 128 + SIGTERM, the shell's convention


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line, like the config errors."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"error: {message} (see {self.prog} --help)\n")


def shipped_configs() -> list[str]:
    """Names of the configs shipped in ``experiments/configs``."""
    names = os.listdir(SHIPPED_CONFIG_FOLDER)
    return sorted(name.removesuffix(".toml") for name in names if name.endswith(".toml"))


def default_config_text(name: str = DEFAULT_CONFIG) -> str:
    """Return the text of the shipped config ``name`` (package data, any working directory)."""
    with open(os.path.join(SHIPPED_CONFIG_FOLDER, f"{name}.toml"), encoding="utf-8") as file:
        return file.read()


def resolve_config(spec: str | None) -> tuple[ExperimentConfig, str]:
    """Return (config, description) for a path, a shipped config's name, or None (the default)."""
    from .config import parse_config

    text, description = config_source(spec)
    return parse_config(text), description


def config_source(spec: str | None) -> tuple[str, str]:
    """Return (TOML text, description) for a path, a shipped config's name, or None."""
    if spec is None:
        return default_config_text(), f"shipped config {DEFAULT_CONFIG!r}"
    if os.path.isfile(spec):  # False for a NUL byte or an over-long name too, no exception
        return read_config_text(spec), os.path.normpath(spec)
    if not os.path.splitext(spec)[1] and spec in shipped_configs():
        return default_config_text(spec), f"shipped config {spec!r}"
    raise ConfigError(
        f"config {spec!r} is neither a file nor a shipped config ({', '.join(shipped_configs())})"
    )


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="delta-ocp",
        description="Time-optimal Delta-robot trajectories: run experiments, IK, exact checks.",
    )
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="log progress (-v info, -vv debug) to stderr",
    )
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = commands.add_parser("run", help="run a config's cases × solvers × seeds")
    run.add_argument(
        "config",
        nargs="?",
        default=None,
        help="TOML file or shipped config name (default: the paper reproduction)",
    )
    run.add_argument(
        "--out",
        default=None,
        help="output folder (default: results/<name>/ in the current directory)",
    )
    run.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="worker processes (default 1; capped at the number of runs and 4 per core)",
    )
    run.add_argument(
        "--resume",
        action="store_true",
        help="keep the rows already in the output folder, run only the missing ones",
    )
    run.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    run.add_argument(
        "-v", "--verbose", action="count", default=0, dest="verbose_sub", help=argparse.SUPPRESS
    )

    add_sweep_parser(commands)
    add_plan_parser(commands)

    ik = commands.add_parser("ik", help="joint angles (deg) of a Cartesian point (mm)")
    for axis in "XYZ":
        ik.add_argument(axis.lower(), type=float, metavar=axis, help=f"{axis} (mm)")
    ik.add_argument("--config", default=None, help="config whose [robot] to use (default: paper)")
    ik.add_argument(
        "-v", "--verbose", action="count", default=0, dest="verbose_sub", help=argparse.SUPPRESS
    )

    check = commands.add_parser(
        "check",
        help="exact peaks and violation of given segment times",
        description="Exact peaks and violation of given segment times, case by case; "
        "exit 0 if the certificate passes them in every case, 3 if not.",
    )
    check.add_argument(
        "config",
        nargs="?",
        default=None,
        help="TOML file or shipped config name (default: the paper reproduction)",
    )
    check.add_argument(
        "--times",
        type=float,
        nargs="+",
        required=True,
        metavar="T",
        help="segment times t_1 ... t_n (s)",
    )
    check.add_argument("--case", default=None, help="case id (default: every case)")
    check.add_argument(
        "-v", "--verbose", action="count", default=0, dest="verbose_sub", help=argparse.SUPPRESS
    )
    add_solvers_parser(commands)
    return parser


def _stop_after_rows() -> int | None:
    value = os.environ.get(STOP_AFTER_ENV)
    if not value:
        return None
    try:
        rows = int(value)
    except ValueError:
        raise ConfigError(f"{STOP_AFTER_ENV} must be an integer, got {value!r}") from None
    return rows


def output_folder(out: str | None, config_name: str) -> Path:
    """The run's folder: ``--out`` (never empty) or ``results/<config name>``."""
    from pathlib import Path

    if out is None:
        return Path("results") / config_name
    if not out.strip():
        raise ConfigError(f"--out must name a folder, got {out!r} (use --out . for here)")
    return Path(out)


def _command_run(args, argv) -> int:
    import logging
    from pathlib import Path

    from .runner import run_experiment, sigterm_as_interrupt
    from .tables import SUMMARY_FILE

    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    # Everything is validated (every case's problem built) before the folder exists.
    config, source = resolve_config(args.config)
    out_dir = output_folder(args.out, config.name)
    stop_after = _stop_after_rows()
    logging.getLogger("experiments").info("running %s into %s", source, out_dir)
    config_path = Path(args.config) if args.config and Path(args.config).is_file() else None
    import matplotlib

    matplotlib.use("Agg")  # the command writes files only: never a window, no display needed
    with sigterm_as_interrupt():
        outcome = run_experiment(
            config,
            out_dir,
            jobs=args.jobs,
            resume=args.resume,
            plots=False if args.no_plots else None,
            stop_after_rows=stop_after,
            config_path=config_path,
            command_line=["delta-ocp", *argv],
        )
    import pandas as pd

    summary = pd.read_csv(outcome.out_dir / SUMMARY_FILE)
    print(_summary_text(summary))
    print(
        f"{outcome.n_rows} runs ({outcome.n_new_rows} new) in {outcome.wall_time_s:.1f} s; "
        f"results in {outcome.out_dir}/ (report.md, runs.csv, summary.csv, plots/)"
    )
    return 0


def _summary_text(summary) -> str:
    columns = [
        ("case", "case", "{}"),
        ("solver", "solver", "{}"),
        ("runs", "runs", "{:d}"),
        ("feasible", "feasible_fraction", "{:.0%}"),
        ("best cert. (s)", "best_certified_total_time_s", "{:.6f}"),
        ("median (s)", "median_certified_total_time_s", "{:.6f}"),
        ("worst (s)", "worst_certified_total_time_s", "{:.6f}"),
        ("gap (%)", "gap_median_to_best_certified_pct", "{:.3f}"),
        ("wall (s)", "median_wall_time_s", "{:.3f}"),
    ]
    table = [[title for title, _, _ in columns]]
    for _, row in summary.iterrows():
        cells = []
        for _, key, fmt in columns:
            value = row[key]
            if isinstance(value, float) and math.isnan(value):
                cells.append("–")
            else:
                cells.append(fmt.format(int(value) if fmt == "{:d}" else value))
        table.append(cells)
    widths = [max(len(r[i]) for r in table) for i in range(len(columns))]
    lines = ["  ".join(cell.rjust(w) for cell, w in zip(r, widths, strict=True)) for r in table]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _command_ik(args) -> int:
    text, _ = config_source(args.config)
    # DeltaOCPError (its message names the point) is bad input, like a ConfigError.
    # One point in plain floats: NumPy's import alone would triple the command's time.
    angles = point_inverse_kinematics((args.x, args.y, args.z), parse_robot(text).geometry())
    degrees = [math.degrees(angle) for angle in angles]
    print(
        f"point ({args.x:g}, {args.y:g}, {args.z:g}) mm -> joint angles (deg): "
        + " ".join(f"{a:.4f}" for a in degrees)
    )
    return 0


def _command_check(args) -> int:
    config, _ = resolve_config(args.config)
    cases = [config.case(args.case)] if args.case else list(config.cases)
    # Every case is validated before anything is printed: output is all or nothing.
    checks = [(case, *_checked_times(config.problem(case), case, args.times)) for case in cases]
    all_feasible = True
    for case, problem, times in checks:
        text, feasible = _check_report(case, problem, times)
        print(text)
        all_feasible &= feasible
    # A script can act on the verdict without parsing the text, as on `plan`'s.
    return 0 if all_feasible else EXIT_NOT_CERTIFIED


def _checked_times(problem, case, given) -> tuple:
    if len(given) != problem.n_segments:
        raise ConfigError(
            f"--times must give {problem.n_segments} segment times for case {case.id}, "
            f"got {len(given)}"
        )
    try:
        times = problem.validate_times(given)
    except DeltaOCPError as exc:
        raise ConfigError(f"--times: {exc}") from None
    return problem, times


def _check_report(case, problem, times) -> tuple[str, bool]:
    """The check's text for one case, and whether the certificate passes the times."""
    import numpy as np  # deferred: `ik` must not import NumPy

    from delta_ocp.check.certificate import FEASIBILITY_TOLERANCE

    evaluation = problem.evaluate(times[None])
    peaks, check = evaluation.peaks, evaluation.check  # per segment; the verdict is certify's
    limits = problem.limits
    low, high = problem.time_bounds_s
    lines = [
        f"case {case.id}: {'-'.join(map(str, problem.degrees))} spline, "
        f"t = ({', '.join(f'{t:g}' for t in times)}) s, total {times.sum():.6g} s",
    ]
    if np.any(times < low) or np.any(times > high):
        lines.append(f"  note: some times lie outside the config's bounds [{low:g}, {high:g}] s")
    lines.append("  segment  joint   |q'| (rad/s)  |q''| (rad/s²)  |q'''| (rad/s³)")
    for k in range(problem.n_segments):
        for j in range(peaks.velocity_rad_s.shape[-1]):
            lines.append(
                f"  {k + 1:7d}  {j + 1:5d}  {peaks.velocity_rad_s[0, k, j]:13.6f}  "
                f"{peaks.acceleration_rad_s2[0, k, j]:14.6f}  {peaks.jerk_rad_s3[0, k, j]:15.3f}"
            )
    for order, name, unit, ratio in (
        (1, "velocity", "rad/s", check.velocity_ratio[0]),
        (2, "acceleration", "rad/s²", check.acceleration_ratio[0]),
        (3, "jerk", "rad/s³", check.jerk_ratio[0]),
    ):
        values = peaks.by_order(order)[0]
        k, j = np.unravel_index(np.argmax(values), values.shape)
        limit = limits.by_order(order)
        limit_text = (
            "not limited"
            if limit is None
            else (f"limit {float(np.max(limit)):g} {unit}, ratio {ratio:.6f}")
        )
        lines.append(
            f"  max |{name}| {values[k, j]:.6f} {unit} (segment {k + 1}, joint {j + 1}); "
            f"{limit_text}"
        )
    certificate = problem.certify(problem.spline(times), times)
    lines.append(joint_range_line(problem, certificate))
    violation = certificate.max_violation
    verdict = "feasible" if certificate.feasible else "INFEASIBLE"
    lines.append(
        f"  max_violation = {violation:.6g} ({100 * violation:.4f} %), task conditions "
        f"{certificate.task_violation:.3g}: {verdict} (certificate tolerance "
        f"{FEASIBILITY_TOLERANCE:g})"
    )
    return "\n".join(lines), bool(certificate.feasible)


def joint_range_line(problem, certificate) -> str:
    import numpy as np  # deferred: `ik` must not import NumPy

    low, high = np.degrees(certificate.min_angle_rad), np.degrees(certificate.max_angle_rad)
    range_low, range_high = np.degrees(problem.geometry.joint_limits_rad)
    inside = certificate.joint_range_violation <= 0.0
    joints = ", ".join(
        f"joint {j + 1} [{lo:.3f}, {hi:.3f}]"
        for j, (lo, hi) in enumerate(zip(low, high, strict=True))
    )
    return (
        f"  joint angles over the motion (deg): {joints}; joint range "
        f"[{range_low:g}, {range_high:g}]: {'inside' if inside else 'OUTSIDE'}"
    )


def _configure_logging(verbosity: int) -> None:
    import logging  # here: `ik` logs nothing and need not import it

    level = logging.WARNING if verbosity <= 0 else logging.INFO if verbosity == 1 else logging.DEBUG
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.handlers[:] = [h for h in root.handlers if not getattr(h, "_delta_ocp_cli", False)]
    handler._delta_ocp_cli = True
    root.addHandler(handler)
    root.setLevel(level)


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits on --help and on usage errors
        return int(exc.code or 0)
    verbosity = args.verbose + args.verbose_sub
    if args.command != "ik" or verbosity > 0:  # ik logs nothing: no handler, no logging import
        _configure_logging(verbosity)
    try:
        if args.command == "run":
            return _command_run(args, argv)
        if args.command == "sweep":
            return command_sweep(args, argv)
        if args.command == "ik":
            return _command_ik(args)
        if args.command == "solvers":
            return command_solvers(args)
        if args.command == "plan":
            return command_plan(args)
        return _command_check(args)
    except DeltaOCPError as exc:  # the package's input errors (ConfigError: below)
        return _error_line(exc, EXIT_BAD_INPUT)
    except KeyboardInterrupt as exc:
        from .runner import RunTerminated

        detail = f" ({exc})" if str(exc) else ""
        resume = "; finished rows are kept, rerun with --resume to complete"
        keeps_rows = args.command in ("run", "sweep")
        print(f"interrupted{detail}{resume if keeps_rows else ''}", file=sys.stderr)
        return EXIT_TERMINATED if isinstance(exc, RunTerminated) else EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. piped into `head`: the reader has all it wants
        sys.stderr.close()
        return 0
    except Exception as exc:
        code = _exit_code(exc)
        if code is None:
            raise
        return _error_line(exc, code)


def _exit_code(exc: Exception) -> int | None:
    """The exit code of an expected error, else None (a bug: let it raise)."""
    # Imported only on this path: a failing command has time, a starting one has not.
    from .runner import OutputWriteError, WorkerDied

    if isinstance(exc, ConfigError):
        return EXIT_BAD_INPUT
    if isinstance(exc, OutputWriteError | WorkerDied):
        return EXIT_WRITE_FAILED
    return None


def _error_line(exc: Exception, code: int) -> int:
    print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
    return code
