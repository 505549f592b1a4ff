"""``delta-ocp solvers [NAME]``: the registered solvers, or one solver's config options.

The listing comes from the registry (:mod:`delta_ocp.solvers.describe`), so it names
exactly what a config's ``[solvers.<name>]`` accepts: each option with its default in
TOML spelling and the text its ``Options`` dataclass documents it with. An unknown name
is bad input (exit 2), like any config error.
"""

from __future__ import annotations

import argparse

# re, shutil and textwrap are imported by the functions that use them: the CLI imports
# this module to build its parser, and `delta-ocp ik` must not pay for them.

__all__ = ["add_solvers_parser", "command_solvers", "solver_text", "solvers_table"]

#: Sphinx roles and literals in the docstrings, shown as plain text on a terminal.
ROLE_PATTERN = r":\w+:`~?\.?([^`]+)`"
LITERAL_PATTERN = r"``([^`]+)``"


def add_solvers_parser(commands) -> None:
    """Add the ``solvers`` subcommand to the CLI's subparsers."""
    solvers = commands.add_parser(
        "solvers", help="list the solvers, or one solver's options and defaults"
    )
    solvers.add_argument(
        "name", nargs="?", default=None, help="a solver's registry name (default: list them all)"
    )
    solvers.add_argument(
        "-v", "--verbose", action="count", default=0, dest="verbose_sub", help=argparse.SUPPRESS
    )


def command_solvers(args) -> int:
    """Print the table of solvers, or solver ``args.name`` in full; return the exit code."""
    from delta_ocp.solvers.describe import describe_solver, describe_solvers

    if args.name is None:
        print(solvers_table(describe_solvers()))
    else:
        print(solver_text(describe_solver(args.name)))
    return 0


def solvers_table(docs) -> str:
    """One line per solver: name, label, whether it runs here, whether seeds run jointly."""
    rows = [("solver", "label", "available", "seeds in one run")]
    for doc in docs:
        available = "yes" if doc.missing_dependency is None else _install_hint(doc)
        rows.append((doc.name, doc.label, available, "yes" if doc.joint_seeds else "no"))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]) - 1)]
    lines = [
        "  ".join([*(cell.ljust(w) for cell, w in zip(row, widths, strict=False)), row[-1]])
        for row in rows
    ]
    lines.insert(1, "  ".join("-" * w for w in [*widths, len(rows[0][-1])]))
    lines.append("")
    lines.append("delta-ocp solvers NAME lists a solver's options ([solvers.NAME] in a config).")
    return "\n".join(line.rstrip() for line in lines)


def solver_text(doc) -> str:
    """A solver's summary, availability and options (default and documented meaning)."""
    import shutil

    width = min(shutil.get_terminal_size((100, 24)).columns, 100)
    lines = [f"{doc.name}: {doc.label}", *_wrapped(plain_text(doc.summary), width, "  ")]
    if doc.missing_dependency is not None:
        lines.append(f"  not available here: {doc.missing_dependency}")
    if doc.joint_seeds:
        lines.append("  runs all of a config's seeds in one joint run (the same answers)")
    lines.append(
        f"options ([solvers.{doc.name}] in a config, beside seeds, label and, for a labelled"
        " variant, solver):"
    )
    for option in doc.options:
        alias = f" (or {', '.join(option.aliases)})" if option.aliases else ""
        lines.append(f"  {option.name}{alias} = {toml_value(option.default)}")
        text = plain_text(option.text) if option.text else "(not documented)"
        lines.extend(_wrapped(text, width, "      "))
    return "\n".join(lines)


def toml_value(value) -> str:
    """A default as a config would spell it; None (no value) as "not set"."""
    from delta_ocp.solvers.describe import REQUIRED

    if value is REQUIRED:
        return "(required)"
    if value is None:
        return "not set"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    return repr(value)


def plain_text(text: str) -> str:
    """Docstring markup as plain text: ``x`` -> x, :func:`.a.b` -> a.b."""
    import re

    return re.sub(LITERAL_PATTERN, r"\1", re.sub(ROLE_PATTERN, r"\1", text))


def _install_hint(doc) -> str:
    hint = doc.missing_dependency
    return "no: " + hint.split(": ", 1)[1] if ": " in hint else "no"


def _wrapped(text: str, width: int, indent: str) -> list[str]:
    import textwrap

    return textwrap.wrap(text, width=width, initial_indent=indent, subsequent_indent=indent)
