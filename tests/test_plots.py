"""The plot functions' contract: ax=None makes a new Axes, a given ax is drawn on and returned."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # tests write no windows (the CLI sets this for real runs)

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.axes import Axes

import delta_ocp as dk
from experiments import plots


@pytest.fixture
def spline():
    return dk.paper_problem().spline([0.05, 0.0873, 0.0758, 0.05])


def _calls(spline):
    path = np.column_stack([np.linspace(0, 1, 5), np.zeros(5), np.linspace(750, 800, 5)])
    runs = pd.DataFrame(
        {
            "solver": ["a", "a", "b"],
            "total_time_s": [0.3, 0.31, 0.29],
            "feasible": [True, False, True],
        }
    )
    history = {"best_fitness": np.array([1.0, 0.5, 0.4]), "best_violation": np.zeros(3)}
    return {
        "joint": (plots.plot_joint_quantity, (spline, "velocity"), {}, None),
        "path": (plots.plot_cartesian_path, ([("p", path)],), {}, "3d"),
        "speed": (plots.plot_cartesian_speed, ([("s", np.arange(5.0), np.ones(5))],), {}, None),
        "convergence": (plots.plot_convergence, ([history, history],), {"label": "c"}, None),
        "boxes": (plots.plot_solver_boxes, (runs, "total_time_s"), {"ylabel": "t"}, None),
    }


@pytest.mark.parametrize("name", ["joint", "path", "speed", "convergence", "boxes"])
def test_ax_none_returns_a_new_axes_and_a_given_ax_is_used(spline, name):
    function, args, kwargs, projection = _calls(spline)[name]
    new = function(*args, **kwargs)
    assert isinstance(new, Axes) and new.has_data()
    figure = plt.figure()
    given = figure.add_subplot(projection=projection)
    assert function(*args, ax=given, **kwargs) is given and given.has_data()
    plt.close("all")


def test_joint_curves_are_the_spline_evaluated_independently(spline):
    """The drawn velocity of each joint equals the local-time polynomials' derivative."""
    ax = plots.plot_joint_quantity(spline, "velocity")
    breaks = spline.breakpoints_s
    for joint, line in enumerate(ax.get_lines()[: spline.n_joints]):
        t, v = line.get_xdata(), line.get_ydata()
        k = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(breaks) - 2)
        local = spline.local_coefficients()
        expected = [
            np.polynomial.polynomial.polyval(
                ti - breaks[ki], np.polynomial.polynomial.polyder(local[ki][:, joint])
            )
            for ti, ki in zip(t, k, strict=True)
        ]
        assert np.allclose(v, expected, rtol=1e-9, atol=1e-9)
    plt.close("all")
