"""One row of runs.csv: a :class:`RunRecord`, whose fields define the columns.

The row is built from the certified result alone (the registry's certificate),
so the ``feasible`` column means the same thing for every solver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from delta_ocp.analysis.cartesian import cartesian_metrics
from delta_ocp.errors import DeltaOCPError

__all__ = ["RunRecord"]

_NAN = math.nan


def _segment_times(result) -> tuple[float, ...]:
    # Only a spline answer has segment times; a motion of its own (optimal control,
    # TOPP-RA, Ruckig) leaves t_k empty so nothing rebuilds a spline from its phases.
    if result.segment_times_s is None:
        return ()
    return tuple(float(t) for t in np.ravel(result.segment_times_s))


def _cartesian_columns(result, problem) -> dict:
    if problem is None or result.trajectory is None:
        return {}
    key_points = result.info.get("key_points_mm", problem.key_points_mm)
    try:
        metrics = cartesian_metrics(
            result.trajectory, key_points, problem.geometry, problem.clearance
        )
    except DeltaOCPError:  # e.g. a motion through a singular pose: no Cartesian columns
        return {}
    return {
        "peak_height_mm": metrics.peak_height_mm,
        "gate_deviation_mm": metrics.gate_deviation_mm,
        "path_length_mm": metrics.path_length_mm,
        "peak_cartesian_speed_mm_s": metrics.peak_speed_mm_s,
        "clearance_margin_mm": metrics.clearance_margin_mm,
    }


@dataclass(frozen=True)
class RunRecord:
    """The outcome of one (case, solver label, seed) run; angles in degrees (a table edge)."""

    case: str
    solver: str
    seed: int
    segment_times_s: tuple[float, ...] = ()  # columns t_1 ... t_n
    total_time_s: float = _NAN
    max_velocity_rad_s: float = _NAN
    max_acceleration_rad_s2: float = _NAN
    max_jerk_rad_s3: float = _NAN
    max_velocity_ratio: float = _NAN
    max_acceleration_ratio: float = _NAN
    max_jerk_ratio: float = _NAN
    min_joint_angle_deg: float = _NAN
    max_joint_angle_deg: float = _NAN
    joint_range_violation: float = _NAN
    max_violation: float = _NAN
    # Cartesian metrics by densely sampled FK (delta_ocp.analysis.cartesian, 10 kHz)
    peak_height_mm: float = _NAN
    gate_deviation_mm: float = _NAN
    path_length_mm: float = _NAN
    peak_cartesian_speed_mm_s: float = _NAN
    clearance_margin_mm: float = _NAN
    feasible: bool = False
    status: str = "solver_error"
    wall_time_s: float = _NAN
    n_evaluations: int | None = None
    n_iterations: int | None = None
    message: str = ""

    @classmethod
    def columns(cls, n_segments: int) -> list[str]:
        """The runs.csv header for cases of up to ``n_segments`` segments."""
        names = []
        for field in fields(cls):
            if field.name == "segment_times_s":
                names.extend(f"t_{k}" for k in range(1, n_segments + 1))
            else:
                names.append(field.name)
        return names

    @classmethod
    def from_result(cls, case: str, solver: str, seed: int, result, problem=None) -> RunRecord:
        """Build the row of a certified :class:`~delta_ocp.result.OptimizationResult`.

        With the case's ``problem`` the Cartesian columns are filled too (its geometry,
        key points and clearance plane; the key points the answer passes, which a free
        via point may have moved, are the result's ``info["key_points_mm"]``).
        """
        certificate = result.certificate
        common = {
            "case": case,
            "solver": solver,
            "seed": seed,
            "feasible": bool(result.success),
            "status": result.status.value,
            "wall_time_s": float(result.wall_time_s),
            "n_evaluations": int(result.nfev),
            "n_iterations": int(result.nit),
            "message": " ".join(str(result.message).split()),
        }
        if certificate is None:
            return cls(**common)
        return cls(
            **common,
            segment_times_s=_segment_times(result),
            total_time_s=float(result.fun),
            max_velocity_rad_s=certificate.peak_velocity_rad_s,
            max_acceleration_rad_s2=certificate.peak_acceleration_rad_s2,
            max_jerk_rad_s3=certificate.peak_jerk_rad_s3,
            max_velocity_ratio=certificate.velocity_ratio,
            max_acceleration_ratio=certificate.acceleration_ratio,
            max_jerk_ratio=certificate.jerk_ratio,
            min_joint_angle_deg=float(np.degrees(np.min(certificate.min_angle_rad))),
            max_joint_angle_deg=float(np.degrees(np.max(certificate.max_angle_rad))),
            joint_range_violation=certificate.joint_range_violation,
            max_violation=certificate.max_violation,
            **_cartesian_columns(result, problem),
        )

    @classmethod
    def failure(cls, case: str, solver: str, seed: int, exc: BaseException) -> RunRecord:
        """The row of a run whose solve raised (a failed run is a row, not a crash)."""
        message = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        return cls(case=case, solver=solver, seed=seed, message=message)

    def row(self) -> dict:
        """Return {column: value} (``t_k`` expanded, absent times left out)."""
        out = {}
        for field in fields(self):
            value = getattr(self, field.name)
            if field.name == "segment_times_s":
                out.update({f"t_{k}": t for k, t in enumerate(value, start=1)})
            else:
                out[field.name] = value
        return out

    @property
    def key(self) -> tuple[str, str, int]:
        """(case, solver, seed): the row's identity in runs.csv."""
        return (self.case, self.solver, self.seed)
