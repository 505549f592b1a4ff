"""``python -m experiments``: the ``delta-ocp`` command."""

from .cli import main

raise SystemExit(main())
