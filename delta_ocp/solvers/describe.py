"""What a registered solver is and which options it takes, read from the registry.

The registry holds each solver's ``Options`` dataclass, and each dataclass documents
its fields in its docstring (an ``Attributes`` or ``Parameters`` section, numpydoc
style). This module pairs every field with its default and that text, so a user can
list a solver's options (``delta-ocp solvers NAME``) without reading the source, and
a test can hold every option to being documented.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
from dataclasses import dataclass

from .registry import BUILTIN_SOLVERS, SolverSpec, registered_names, solver_spec

__all__ = ["OptionDoc", "SolverDoc", "describe_solver", "describe_solvers", "option_texts"]

#: Headers of the docstring section that documents an options dataclass's fields.
FIELD_SECTIONS = ("Attributes", "Parameters")

#: An entry line of such a section: one or more names, " : ", then type and text.
_ENTRY = re.compile(r"^(?P<names>\w+(?:, \w+)*) : (?P<text>.*)$")


@dataclass(frozen=True)
class OptionDoc:
    """One option: its name, default (``REQUIRED`` if it has none), config alias and text."""

    name: str
    default: object
    aliases: tuple[str, ...]
    text: str | None


@dataclass(frozen=True)
class SolverDoc:
    """One solver as a user meets it: name, label, summary, availability, options."""

    name: str
    label: str
    summary: str
    missing_dependency: str | None
    joint_seeds: bool
    options: tuple[OptionDoc, ...]


#: The default of an option without one (none of the shipped solvers has such a field).
REQUIRED = object()


def describe_solvers() -> list[SolverDoc]:
    """Every registered solver, in table order."""
    return [describe_solver(name) for name in registered_names()]


def describe_solver(name: str) -> SolverDoc:
    """The solver ``name`` (DeltaOCPError naming the registered ones if there is none)."""
    spec = solver_spec(name)
    texts = option_texts(spec.options_type)
    aliases: dict[str, list[str]] = {}
    for alias, field_name in spec.aliases.items():
        aliases.setdefault(field_name, []).append(alias)
    options = tuple(
        OptionDoc(
            name=field.name,
            default=_default(field),
            aliases=tuple(aliases.get(field.name, ())),
            text=texts.get(field.name),
        )
        for field in dataclasses.fields(spec.options_type)
    )
    return SolverDoc(
        name=spec.name,
        label=spec.label,
        summary=_summary(spec),
        missing_dependency=spec.missing_dependency(),
        joint_seeds=spec.solve_seeds is not None,
        options=options,
    )


def option_texts(options_type: type) -> dict[str, str]:
    """Field name -> its docstring text (type and description, one line), for a dataclass.

    An entry documenting several names (``c1, c2 : float, ...``) gives each of them the
    same text; the section ends at its first blank line. In a ``Parameters`` section
    (numpydoc) the entry line is the type and the indented lines the description, joined
    by "; "; in an ``Attributes`` section the entry line starts the description itself.
    """
    lines = inspect.cleandoc(options_type.__doc__ or "").splitlines()
    found = _section_start(lines)
    if found is None:
        return {}
    start, section = found
    texts: dict[str, str] = {}
    names: list[str] = []
    for line in lines[start:]:
        if not line.strip():
            break
        entry = _ENTRY.match(line)
        if entry:
            names = entry["names"].split(", ")
            separator = "; " if section == "Parameters" else " "
            for name in names:
                texts[name] = entry["text"].strip()
        elif names and line.startswith(" "):  # a continuation of the last entry
            for name in names:
                texts[name] = f"{texts[name]}{separator}{line.strip()}"
            separator = " "
    return texts


def _section_start(lines: list[str]) -> tuple[int, str] | None:
    """(index of its first entry, header) of the fields section, None if there is none."""
    for index, line in enumerate(lines[:-1]):
        underline = lines[index + 1].strip()
        if line.strip() in FIELD_SECTIONS and underline and set(underline) == {"-"}:
            return index + 2, line.strip()
    return None


def _default(field: dataclasses.Field):
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return REQUIRED


def _summary(spec: SolverSpec) -> str:
    """The first line of the solver module's docstring (its registry entry's module)."""
    module_name = BUILTIN_SOLVERS.get(spec.name, getattr(spec.solve, "__module__", None))
    try:
        module = importlib.import_module(module_name) if module_name else None
    except ImportError:
        module = None
    doc = inspect.getdoc(module) if module is not None else None
    return doc.splitlines()[0] if doc else spec.label
