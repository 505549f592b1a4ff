"""Validators of TOML config fields, shared by the run and sweep configs.

Each raises a one-line :class:`ConfigError` naming the field and the value. Kept apart
from :mod:`experiments.config` so that ``delta-ocp ik``, which reads only [robot]
(:mod:`experiments.robot_config`), loads neither the case records nor the problem.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import tomllib
from typing import TYPE_CHECKING

from delta_ocp import DeltaOCPError

if TYPE_CHECKING:
    from pathlib import Path

__all__ = ["ConfigError", "load_toml", "read_config_text"]

_NAME_PATTERN = re.compile(r"^[A-Za-z0-9_.]+$")


class ConfigError(ValueError):
    """An invalid configuration; the message names the field and the value."""


def read_config_text(path: str | Path) -> str:
    """Return a config file's text; ConfigError if it cannot be read or is not UTF-8."""
    path = os.fspath(path)  # no pathlib here: `delta-ocp ik` reads its config through this
    try:
        with open(path, "rb") as file:
            data = file.read()
    except OSError as exc:
        raise ConfigError(f"config {str(path)!r} cannot be read: {exc.strerror}") from exc
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:  # TOML is UTF-8 by definition (binary, Latin-1, ...)
        raise ConfigError(
            f"config {str(path)!r} is not UTF-8 text: byte {data[exc.start]:#04x} at offset "
            f"{exc.start}"
        ) from None
    return text


def load_toml(text: str) -> dict:
    """Return the tables of TOML ``text``; ConfigError (one line) if it is not TOML."""
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeError) as exc:
        raise ConfigError(f"config is not valid TOML: {exc}") from exc


def _check_keys(where, table, *, required, allowed, either=False) -> None:
    if not isinstance(table, dict):
        raise ConfigError(f"{where or 'config'} must be a table, got {table!r}")
    prefix = f"{where}." if where else ""
    known = set(required) | set(allowed)
    if either:
        known |= {"task", "tasks", "limits"}
    for key in table:
        if key not in known:
            raise ConfigError(
                f"{prefix}{key} is not a known key (known: {', '.join(sorted(known))})"
            )
    for key in sorted(required):
        if key not in table:
            raise ConfigError(f"{prefix}{key} is required but missing")


def _wrap(field, build):
    """Call ``build()``, turning a package input error into a ConfigError naming ``field``."""
    try:
        return build()
    except (DeltaOCPError, ValueError, TypeError) as exc:
        raise ConfigError(f"{field}: {exc}") from exc


def _name(field, value) -> str:
    # "." and ".." match the pattern but are not names: as a folder they escape results/<name>.
    if not isinstance(value, str) or not _NAME_PATTERN.match(value) or value in {".", ".."}:
        raise ConfigError(
            f"{field} must be a name of letters, digits, _ or . (not . or ..), got {value!r}"
        )
    return value


def _bool(field, value) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{field} must be true or false, got {value!r}")
    return value


def _number(field, value, *, positive=False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{field} must be a number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:  # a TOML integer beyond float range, e.g. 10**400
        raise ConfigError(
            f"{field} must be finite, got an integer of {len(str(value))} digits"
        ) from None
    if not math.isfinite(value):
        raise ConfigError(f"{field} must be finite, got {value!r}")
    if positive and value <= 0.0:
        raise ConfigError(f"{field} must be > 0, got {value:g}")
    return value


def _numbers(field, value, length) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != length:
        raise ConfigError(f"{field} must be a list of {length} numbers, got {value!r}")
    return tuple(_number(f"{field}[{i}]", v) for i, v in enumerate(value))
