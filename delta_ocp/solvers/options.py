"""Validation of solver options: one-line errors that name the option and the value.

Every solver's ``Options`` is a frozen dataclass that checks itself with these
helpers, so the config, the CLI and the library reject the same values the
same way before any work starts.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

from ..errors import DeltaOCPError

__all__ = ["OptionsError", "build_options", "check_bool", "check_int", "check_real"]


class OptionsError(DeltaOCPError):
    """An invalid solver option; the message names the option and the value."""


def check_int(name: str, value, *, minimum: int, maximum: int) -> int:
    """Return ``value`` if it is an integer in [minimum, maximum] (bools are not integers)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise OptionsError(f"{name} must be an integer, got {value!r}")
    if not minimum <= value <= maximum:
        raise OptionsError(f"{name} must be in [{minimum}, {maximum}], got {value}")
    return int(value)


def check_real(name: str, value, *, minimum: float = -math.inf, maximum: float = math.inf) -> float:
    """Return ``value`` as a float if it is a finite real number in [minimum, maximum]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise OptionsError(f"{name} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or not minimum <= number <= maximum:
        raise OptionsError(
            f"{name} must be finite and in [{minimum:g}, {maximum:g}], got {value!r}"
        )
    return number


def check_bool(name: str, value) -> bool:
    """Return ``value`` if it is a real bool (``"no"`` is not false, it is an error)."""
    if not isinstance(value, bool):
        raise OptionsError(f"{name} must be true or false, got {value!r}")
    return value


def build_options(options_type, values, *, solver: str, aliases: dict[str, str] | None = None):
    """Return ``options_type(**values)``; unknown keys and bad values name the solver and key.

    ``values`` may already be an ``options_type`` (returned as is), None (defaults) or a
    mapping; ``aliases`` maps config spellings to field names (``particles`` ->
    ``n_particles``) and is applied before validation, and back in error messages.
    """
    if isinstance(values, options_type):
        return values
    aliases = aliases or {}
    fields = {f.name for f in dataclasses.fields(options_type) if f.init}
    known = sorted((fields - set(aliases.values())) | set(aliases))
    converted = {}
    for key, value in dict(values or {}).items():
        field = aliases.get(key, key)
        if field not in fields:
            raise OptionsError(
                f"{solver}.{key} is not an option of {solver} (known: {', '.join(known)})"
            )
        converted[field] = value
    try:
        return options_type(**converted)
    except (TypeError, ValueError) as exc:
        message = str(exc)
        for config_key, field in aliases.items():
            message = message.replace(field, config_key)
        raise OptionsError(f"{solver}.{message}") from exc
