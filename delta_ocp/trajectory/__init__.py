"""Trajectory maths: polynomial helpers, the piecewise-polynomial currency, spline families."""
