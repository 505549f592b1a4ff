"""Sampled analyses of a motion (Cartesian metrics); the exact joint checks live in check/."""
