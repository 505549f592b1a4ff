"""One planned motion as a CSV of samples: what a drive or a simulator reads.

``delta-ocp plan --trajectory DIR`` writes ``DIR/<case>.csv``: ``time_s``, then per joint
the angle and its first three derivatives (``q1_rad`` ... ``dddq3_rad_s3``), then the
effector's position (``x_mm``, ``y_mm``, ``z_mm``, forward kinematics of the angles), at
start + k / rate for every such time before the motion's end, and at its exact end.
Values have 17 significant digits (each float reads back as the one written). Rows are
computed and written in chunks, so memory stays flat in the motion's length, into a
temp file renamed onto the name at the end: the file is whole or absent.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from delta_ocp.robot.kinematics import forward_kinematics

from .store import replacing

__all__ = ["MAX_ROWS", "column_names", "grid_points", "write_motion_csv"]

#: Most rows one file may get (about 3 GB of text at three joints): a typo in the rate
#: must be an error, not a full disk.
MAX_ROWS = 10_000_000
#: Rows computed and written at a time.
CHUNK_ROWS = 65_536
_ORDERS = (("q", "rad"), ("dq", "rad_s"), ("ddq", "rad_s2"), ("dddq", "rad_s3"))


def column_names(n_joints: int) -> list[str]:
    """The header: time_s, the joint columns by order then joint, x_mm, y_mm, z_mm."""
    names = ["time_s"]
    for prefix, unit in _ORDERS:
        names += [f"{prefix}{j}_{unit}" for j in range(1, n_joints + 1)]
    return [*names, "x_mm", "y_mm", "z_mm"]


def grid_points(start_s: float, end_s: float, rate_hz: float) -> int:
    """How many k >= 0 have start + k / rate < end (the rows before the end's)."""
    count = max(math.ceil((end_s - start_s) * rate_hz), 1)
    while count > 1 and start_s + (count - 1) / rate_hz >= end_s:  # rounding, either way
        count -= 1
    while start_s + count / rate_hz < end_s:
        count += 1
    return count


def write_motion_csv(path: Path, trajectory, geometry, rate_hz: float) -> int:
    """Write the samples of ``trajectory`` to ``path`` whole; return the number of rows.

    Raises ValueError, before writing anything, when the motion would take more than
    :data:`MAX_ROWS` rows at this rate.
    """
    start, end = (float(t) for t in trajectory.breakpoints_s[[0, -1]])
    grid = grid_points(start, end, rate_hz)
    if grid + 1 > MAX_ROWS:
        raise ValueError(
            f"{grid + 1} rows at {rate_hz:g} Hz for a {end - start:g} s motion; at most {MAX_ROWS}"
        )
    with replacing(path) as handle:
        handle.write(",".join(column_names(trajectory.n_joints)) + "\n")
        for first in range(0, grid, CHUNK_ROWS):
            times = start + np.arange(first, min(first + CHUNK_ROWS, grid)) / rate_hz
            if first + CHUNK_ROWS >= grid:
                times = np.append(times, end)
            np.savetxt(handle, _rows(trajectory, geometry, times), fmt="%.17g", delimiter=",")
    return grid + 1


def _rows(trajectory, geometry, times: np.ndarray) -> np.ndarray:
    derivatives = [trajectory.evaluate(times, order) for order in range(4)]
    return np.column_stack([times, *derivatives, forward_kinematics(derivatives[0], geometry)])
