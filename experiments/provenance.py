"""``meta.json``: what produced an output folder (versions, commit, date, machine, command)."""

from __future__ import annotations

import datetime
import json
import platform
import sys
from importlib import metadata
from pathlib import Path

__all__ = ["META_FILE", "git_commit", "metadata_record", "write_meta"]

META_FILE = "meta.json"
PACKAGES = ("delta-ocp", "numpy", "scipy", "casadi", "matplotlib", "pandas", "tqdm")


def git_commit(start: str | Path | None = None) -> str | None:
    """Return the commit hash checked out in the repository holding ``start``, or None.

    Reads ``.git`` directly (HEAD, the loose ref, then packed-refs) rather than
    running git, so it works without git installed and never touches the index.
    """
    path = Path(start or Path(__file__).resolve().parent)
    for directory in (path, *path.parents):
        git_dir = directory / ".git"
        if git_dir.is_file():  # a worktree: "gitdir: <path>"
            text = git_dir.read_text(encoding="utf-8").strip()
            git_dir = (directory / text.removeprefix("gitdir:").strip()).resolve()
        if not git_dir.is_dir():
            continue
        try:
            head = (git_dir / "HEAD").read_text(encoding="utf-8").strip()
            if not head.startswith("ref:"):
                return head
            ref = head.removeprefix("ref:").strip()
            for base in (git_dir, _common_dir(git_dir)):
                loose = base / ref
                if loose.is_file():
                    return loose.read_text(encoding="utf-8").strip()
                packed = base / "packed-refs"
                if packed.is_file():
                    for line in packed.read_text(encoding="utf-8").splitlines():
                        if line.endswith(" " + ref):
                            return line.split()[0]
        except OSError:
            return None
        return None
    return None


def _common_dir(git_dir: Path) -> Path:
    common = git_dir / "commondir"
    if common.is_file():
        return (git_dir / common.read_text(encoding="utf-8").strip()).resolve()
    return git_dir


def metadata_record(
    *,
    command_line: list[str] | None = None,
    wall_time_s: float | None = None,
    phases_s: dict[str, float] | None = None,
) -> dict:
    """Return the provenance record written to meta.json (``phases_s``: wall time by step)."""
    versions = {}
    for package in PACKAGES:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command_line": list(sys.argv if command_line is None else command_line),
        "git_commit": git_commit(),
        "python": sys.version.split()[0],
        "packages": versions,
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "cpu_count": _cpu_count(),
        "wall_time_s": wall_time_s,
        "phases_s": phases_s,
    }


def _cpu_count() -> int | None:
    import os

    return os.cpu_count()


def write_meta(out_dir: str | Path, **kwargs) -> Path:
    """Write meta.json into ``out_dir`` and return its path."""
    path = Path(out_dir) / META_FILE
    path.write_text(json.dumps(metadata_record(**kwargs), indent=2) + "\n", encoding="utf-8")
    return path
