"""``delta-ocp plan``: one solver's certified answer for each case of a config, printed.

The quick question a line engineer asks: which segment times, and what cycle, for these
key points and limits? ``run`` answers it for cases × solvers × seeds into a results
folder; ``plan`` solves each case (or ``--case``) once with one solver and prints the
answer and its exact certificate (``--json``: one JSON object per case, one per line).
``--solver`` names a registered solver (its default options) or one of the config's
``[solvers.*]`` entries (the options that entry sets). ``--trajectory DIR`` also writes
each certified motion, sampled at ``--rate-hz`` from its start to its exact end, to
``DIR/<case>.csv``: joint angles and their first three derivatives (radians, seconds)
and the effector's position (mm), one file per case, each written whole or not at all;
``--plots`` adds ``DIR/<case>.png``, the four joint quantities against their limits.

Exit codes: 0 when every case has a certified answer; 3 when some case has none (its
status printed: INFEASIBLE, NOT_CERTIFIED or SOLVER_ERROR); 2 for bad input, as
``run`` (nothing is solved: the config, the case, the solver and its extra are
checked first); 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse

__all__ = ["EXIT_NOT_CERTIFIED", "add_plan_parser", "command_plan", "plan_record", "plan_text"]

#: Some case has no certified answer (the output says which and why).
EXIT_NOT_CERTIFIED = 3
#: Solved when ``--solver`` is not given: both certified solvers, the lower answer kept.
DEFAULT_SOLVER = "sqp_ipopt"
#: Samples per second of ``--trajectory``: a servo drive's usual position-loop rate.
DEFAULT_RATE_HZ = 1000.0
#: Highest ``--rate-hz`` accepted (a 1 s motion: a million rows).
MAX_RATE_HZ = 1e6


def add_plan_parser(commands) -> None:
    """Add the ``plan`` subcommand to the CLI's subparsers."""
    plan = commands.add_parser(
        "plan", help="certified segment times of a config's cases with one solver"
    )
    plan.add_argument(
        "config",
        nargs="?",
        default=None,
        help="TOML file or shipped config name (default: the paper reproduction)",
    )
    plan.add_argument(
        "--solver",
        default=DEFAULT_SOLVER,
        help=f"a registered solver or a [solvers.*] entry of the config (default {DEFAULT_SOLVER})",
    )
    plan.add_argument("--case", default=None, help="case id (default: every case)")
    plan.add_argument("--seed", type=int, default=0, help="the solver's seed (default 0)")
    plan.add_argument("--json", action="store_true", help="one JSON object per case and line")
    plan.add_argument(
        "--trajectory",
        metavar="DIR",
        default=None,
        help="also write each certified motion, sampled, to DIR/<case>.csv",
    )
    plan.add_argument(
        "--plots",
        action="store_true",
        help="with --trajectory: also DIR/<case>.png (angle, velocity, acceleration, jerk)",
    )
    plan.add_argument(
        "--rate-hz",
        type=float,
        default=DEFAULT_RATE_HZ,
        help=f"sampling rate of --trajectory (default {DEFAULT_RATE_HZ:g} Hz)",
    )
    plan.add_argument(
        "-v", "--verbose", action="count", default=0, dest="verbose_sub", help=argparse.SUPPRESS
    )


def command_plan(args) -> int:
    """Solve and print every selected case; return the exit code."""
    import json

    from delta_ocp.solvers.registry import solve

    from .cli import resolve_config
    from .config_fields import ConfigError

    if args.seed < 0:
        raise ConfigError(f"--seed must be an integer >= 0, got {args.seed}")
    if not 0.0 < args.rate_hz <= MAX_RATE_HZ:  # False for NaN too
        raise ConfigError(f"--rate-hz must be in (0, {MAX_RATE_HZ:g}] Hz, got {args.rate_hz:g}")
    config, _ = resolve_config(args.config)
    cases = [config.case(args.case)] if args.case else list(config.cases)
    solver, options = _solver_and_options(config, args.solver)
    if args.plots and args.trajectory is None:
        raise ConfigError("--plots needs --trajectory DIR, the folder it writes to")
    folder = _trajectory_folder(args.trajectory)
    certified = True
    for case in cases:
        problem = config.problem(case)
        result = solve(problem, solver, seed=args.seed, options=options)
        certified &= bool(result.success)
        record = plan_record(case.id, args.solver, result)
        if folder is not None and result.success:
            record.update(_write_motion_files(folder, case.id, problem, result, args))
        print(json.dumps(record) if args.json else plan_text(record, problem, result), flush=True)
    return 0 if certified else EXIT_NOT_CERTIFIED


def _write_motion_files(folder, case_id: str, problem, result, args) -> dict:
    """Write the case's motion CSV (and figure, with ``--plots``); return their paths."""
    written = {
        "trajectory_csv": str(_write_case_csv(folder, case_id, problem, result, args.rate_hz))
    }
    if args.plots:
        import matplotlib

        from .motion_plot import write_motion_png

        matplotlib.use("Agg")  # files only: no window, no display needed
        title = f"{case_id}: {args.solver}, total {result.fun:.6f} s ({result.status.value})"
        written["plot_png"] = str(write_motion_png(folder, case_id, problem, result, title))
    return written


def _trajectory_folder(spec: str | None):
    """The checked ``--trajectory`` folder (created only when its first file is written)."""
    if spec is None:
        return None
    from pathlib import Path

    from .config_fields import ConfigError
    from .runner import check_output_folder

    if not spec.strip():
        raise ConfigError(f"--trajectory must name a folder, got {spec!r}")
    folder = Path(spec)
    check_output_folder(folder, flag="--trajectory")
    return folder


def _write_case_csv(folder, case_id: str, problem, result, rate_hz: float):
    """Write ``folder/<case_id>.csv`` (:mod:`.motion_csv`); return its path."""
    from .config_fields import ConfigError
    from .motion_csv import write_motion_csv
    from .runner import create_folder

    create_folder(folder, flag="--trajectory")
    path = folder / f"{case_id}.csv"
    try:
        write_motion_csv(path, result.trajectory, problem.geometry, rate_hz)
    except ValueError as exc:
        raise ConfigError(f"--rate-hz for case {case_id}: {exc}") from None
    return path


def _solver_and_options(config, name: str):
    """(registry name, options) of ``--solver``: a config entry's, else the registry's defaults.

    Raises ConfigError, before anything is solved: naming both kinds of choice for an
    unknown name, or with the registry's install hint when the solver's extra is missing.
    """
    from delta_ocp.solvers.registry import (
        SolverUnavailableError,
        available_options,
        registered_names,
        solver_spec,
    )

    from .config_fields import ConfigError

    entries = {entry.name: entry for entry in config.solvers}
    if name in entries:
        solver, options = entries[name].solver, entries[name].options
    elif name in registered_names():
        solver, options = name, None
    else:
        raise ConfigError(
            f"--solver must be a registered solver ({', '.join(registered_names())}) or an "
            f"entry of the config ({', '.join(entries)}), got {name!r}"
        )
    try:
        return solver, available_options(solver_spec(solver), options)
    except SolverUnavailableError as exc:
        raise ConfigError(f"--solver {name}: {exc}") from None


def plan_record(case_id: str, solver_entry: str, result) -> dict:
    """The answer of one case as plain JSON values (NaN and inf as None)."""
    certificate = result.certificate
    times = result.segment_times_s
    return {
        "case": case_id,
        "solver": solver_entry,
        "registry_solver": result.solver,
        "seed": result.seed,
        "status": result.status.value,
        "certified": bool(result.success),
        "total_time_s": _number(result.fun),
        "segment_times_s": None if times is None else [float(t) for t in times],
        "velocity_ratio": _number(result.velocity_ratio),
        "acceleration_ratio": _number(result.acceleration_ratio),
        "jerk_ratio": _number(result.jerk_ratio),
        "max_violation": _number(result.max_violation),
        "task_violation": _number(certificate.task_violation) if certificate else None,
        "wall_time_s": float(result.wall_time_s),
        "message": result.message,
    }


def plan_text(record: dict, problem, result) -> str:
    """The answer of one case for a terminal: times, total, peaks and the verdict."""
    from delta_ocp.check.certificate import FEASIBILITY_TOLERANCE

    from .cli import joint_range_line

    lines = [
        f"case {record['case']}: {record['solver']}, seed {record['seed']}: "
        f"{record['status']} in {record['wall_time_s']:.3f} s"
    ]
    certificate = result.certificate
    if certificate is None:
        lines.append(f"  no motion to certify: {record['message']}")
        return "\n".join(lines)
    times = record["segment_times_s"]
    if times is not None:
        spline = "-".join(map(str, problem.degrees))
        lines.append(
            f"  {spline} spline, segment times (s): {' '.join(f'{t:.9g}' for t in times)}; "
            f"total {record['total_time_s']:.9g} s"
        )
    else:
        lines.append(f"  a motion of its own, duration {certificate.duration_s:.9g} s")
    lines.append("  " + "; ".join(_peak_texts(problem, certificate)))
    lines.append(joint_range_line(problem, certificate))
    verdict = "feasible" if certificate.feasible else "INFEASIBLE"
    lines.append(
        f"  max_violation = {certificate.max_violation:.3g}, task conditions "
        f"{certificate.task_violation:.3g}: {verdict} (certificate tolerance "
        f"{FEASIBILITY_TOLERANCE:g})"
    )
    if not result.success:
        lines.append(f"  {result.message}")
    if "trajectory_csv" in record:
        lines.append(f"  motion samples: {record['trajectory_csv']}")
    if "plot_png" in record:
        lines.append(f"  figure: {record['plot_png']}")
    return "\n".join(lines)


def _peak_texts(problem, certificate) -> list[str]:
    texts = []
    for order, name, unit, peak, ratio in (
        (1, "q'", "rad/s", certificate.peak_velocity_rad_s, certificate.velocity_ratio),
        (2, "q''", "rad/s²", certificate.peak_acceleration_rad_s2, certificate.acceleration_ratio),
        (3, "q'''", "rad/s³", certificate.peak_jerk_rad_s3, certificate.jerk_ratio),
    ):
        limited = problem.limits.by_order(order) is not None
        texts.append(
            f"max |{name}| {peak:.6g} {unit} "
            + (f"({ratio:.6f} of the limit)" if limited else "(not limited)")
        )
    return texts


def _number(value) -> float | None:
    value = float(value)
    return value if value == value and abs(value) != float("inf") else None
