"""The reference paper's published numbers (Liu et al. 2020), for side-by-side tables.

Values are copied from the paper's tables, not computed: they are what our
results are compared against.
"""

from __future__ import annotations

import numpy as np

#: Table 2: key point (path order h0, h1, h4, h2, h3) -> (x, y, z) mm and joint angles, deg.
TABLE2 = (
    ("h0", (-400.0, -300.0, 750.0), (45.79, 17.36, -35.15)),
    ("h1", (-400.0, -300.0, 800.0), (49.48, 23.06, -26.6)),
    ("h4", (-100.0, -50.0, 850.0), (12.66, 2.99, -5.12)),
    ("h2", (200.0, 200.0, 800.0), (-17.48, -4.79, 27.27)),
    ("h3", (200.0, 200.0, 750.0), (-26.5, -12.75, 22.34)),
)

#: Table 3: the five improved-PSO runs, (t1, t2, t3, t4) s and the printed total, s.
TABLE3 = (
    ((0.0500, 0.0873, 0.0758, 0.0500), 0.2631),
    ((0.0500, 0.0873, 0.0759, 0.0500), 0.2632),
    ((0.0500, 0.0873, 0.0760, 0.0500), 0.2633),
    ((0.0500, 0.0871, 0.0772, 0.0500), 0.2643),
    ((0.0500, 0.0887, 0.0758, 0.0500), 0.2645),
)

#: The paper's baseline: every segment at 0.1 s (total 0.4 s for four segments).
BASELINE_SEGMENT_TIME_S = 0.1

#: The reduction the paper reports, % = (0.4 - 0.2631) / 0.4.
REPORTED_REDUCTION_PCT = 34.23

#: Section 3.2's example: every segment 0.5 s (Figs. 6-8, and the 4-3-4 comparison of Fig. 9).
EXAMPLE_SEGMENT_TIME_S = 0.5

#: Fig. 4 / Fig. 9: the peak height (max z) the paper reports for the 4-3-4 path, mm.
REPORTED_434_PEAK_HEIGHT_MM = 930.0

#: Fig. 9's 4-3-4 path: the paper's key points without the added mid point h4.
PATH_434_POINT_INDICES = (0, 1, 3, 4)


def is_paper_task(points_mm) -> bool:
    """True when ``points_mm`` are the paper's five key points in its path order."""
    points = np.asarray(points_mm, dtype=float)
    reference = np.array([point for _, point, _ in TABLE2])
    return points.shape == reference.shape and bool(np.allclose(points, reference))
