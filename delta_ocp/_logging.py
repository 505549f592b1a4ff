"""Loggers for delta_ocp and experiments, with each library's NullHandler.

A library's convention is one ``NullHandler`` on its top-level logger, so that its
warnings are not printed by logging's last-resort handler unless the application
configures logging. It is installed by the first :func:`get_logger` of the package,
that is by the modules that log, and not at package import: ``logging`` costs about
10 ms that ``delta-ocp ik`` does not need.
"""

from __future__ import annotations

import logging

__all__ = ["get_logger"]


def get_logger(name: str) -> logging.Logger:
    """Return ``logging.getLogger(name)`` after giving its top-level package a NullHandler."""
    package = logging.getLogger(name.partition(".")[0])
    if not any(isinstance(handler, logging.NullHandler) for handler in package.handlers):
        package.addHandler(logging.NullHandler())
    return logging.getLogger(name)
