"""The layout map of docs/architecture.md names every module a newcomer will find."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("delta_ocp", "pso", "experiments")


MODULES = sorted(
    path
    for package in PACKAGES
    for path in (ROOT / package).rglob("*.py")
    if path.name != "__init__.py"
)
MAP_TEXT = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")


def test_the_packages_have_modules():
    assert len(MODULES) > 50  # the check below is not vacuous


@pytest.mark.parametrize("module", MODULES, ids=lambda path: str(path.relative_to(ROOT)))
def test_every_module_is_in_the_architecture_map(module):
    # A whole file name: "solve.py" must not count as named by "extended_solve.py".
    assert re.search(rf"(?<![\w.]){re.escape(module.name)}\b", MAP_TEXT), (
        f"{module.relative_to(ROOT)} is not named in docs/architecture.md"
    )
