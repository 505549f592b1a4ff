"""Solvers: the registry and every solver module."""
