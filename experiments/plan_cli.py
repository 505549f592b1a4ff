"""``delta-ocp plan``: one solver's certified answer for each case of a config, printed.

The quick question a line engineer asks: which segment times, and what cycle, for these
key points and limits? ``run`` answers it for cases × solvers × seeds into a results
folder; ``plan`` solves each case (or ``--case``) once with one solver and prints the
answer and its exact certificate (``--json``: one JSON object per case, one per line).
``--solver`` names a registered solver (its default options) or one of the config's
``[solvers.*]`` entries (the options that entry sets).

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
    config, _ = resolve_config(args.config)
    cases = [config.case(args.case)] if args.case else list(config.cases)
    solver, options = _solver_and_options(config, args.solver)
    certified = True
    for case in cases:
        problem = config.problem(case)
        result = solve(problem, solver, seed=args.seed, options=options)
        certified &= bool(result.success)
        record = plan_record(case.id, args.solver, result)
        print(json.dumps(record) if args.json else plan_text(record, problem, result), flush=True)
    return 0 if certified else EXIT_NOT_CERTIFIED


def _solver_and_options(config, name: str):
    """(registry name, options) of ``--solver``: a config entry's, else the registry's defaults.

    Raises ConfigError naming both kinds of choice, and SolverUnavailableError (bad input
    too) when the solver's extra is not installed, before anything is solved.
    """
    from delta_ocp.solvers.registry import registered_names, solver_spec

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
    spec = solver_spec(solver)
    missing = spec.missing_dependency()
    if missing:
        raise ConfigError(f"--solver {name}: {missing}")
    return solver, spec.options(options)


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
