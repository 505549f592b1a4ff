"""`delta-ocp solvers [NAME]`: every registered solver and every option, documented.

The listing is read from the registry, so the tests hold it to independent facts: the
options dataclasses' own fields, the paper's swarm budget, and a config built from the
printed defaults, which must validate to the solver's default options.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass

import pytest

from delta_ocp.solvers import registry
from delta_ocp.solvers.describe import describe_solver, option_texts
from delta_ocp.solvers.registry import SolverSpec, registered_names, solver_spec
from experiments.cli import main


def _run(capsys, *argv):
    code = main(["solvers", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_the_table_lists_every_registered_solver_once(capsys):
    code, out, err = _run(capsys)
    assert code == 0 and err == ""
    rows = out.split("\n\n")[0].splitlines()[2:]  # below the header and its rule
    names = [row.split()[0] for row in rows]
    assert names == list(registered_names())
    assert "improved_pso" in names and "ipopt" in names and "ruckig" in names


@pytest.mark.parametrize("name", registered_names())
def test_every_option_of_every_solver_is_documented(name):
    """An option added without a line in its dataclass's docstring fails here."""
    fields = [field.name for field in dataclasses.fields(solver_spec(name).options_type)]
    doc = describe_solver(name)
    assert [option.name for option in doc.options] == fields
    undocumented = [option.name for option in doc.options if not option.text]
    assert undocumented == []


@pytest.mark.parametrize("name", registered_names())
def test_the_printed_defaults_are_a_config_that_gives_the_default_options(name, capsys):
    code, out, _ = _run(capsys, name)
    assert code == 0
    settings = [  # "  name = default"; the texts below are indented further
        line.strip() for line in out.splitlines() if line.startswith("  ") and line[2] != " "
    ]
    settings = [line for line in settings if " = " in line]
    toml_lines = []
    for line in settings:
        key, value = line.split(" = ", 1)
        if value != "not set":  # an option without a value is left out, as a config would
            toml_lines.append(f"{key.split(' (or ')[0]} = {value}")
    values = tomllib.loads("\n".join(toml_lines))
    spec = solver_spec(name)
    assert len(settings) == len(dataclasses.fields(spec.options_type))
    assert spec.options(values) == spec.options(None)


def test_the_paper_swarm_budget_and_its_config_spellings(capsys):
    """The paper's improved PSO: popsize 20 and N = 200 iterations (its Section 5)."""
    _, out, _ = _run(capsys, "improved_pso")
    assert "  n_particles (or particles) = 20\n" in out
    assert "  n_iterations (or iterations) = 200\n" in out
    assert "all of a config's seeds in one joint run" in out


def test_ipopt_shows_its_start_policy_in_config_spelling(capsys):
    _, out, _ = _run(capsys, "ipopt")
    for line in ("n_random_starts = 3", "include_upper_start = true", "starts = not set"):
        assert f"\n  {line}\n" in out
    assert "``" not in out and ":func:" not in out  # docstring markup shown as plain text


def test_an_unknown_solver_is_bad_input_naming_the_registered_ones(capsys):
    code, out, err = _run(capsys, "simulated_annealing")
    assert code == 2 and out == ""
    assert err.count("\n") == 1
    assert "'simulated_annealing'" in err and "improved_pso, standard_pso, ipopt" in err


@dataclass(frozen=True)
class _NumpydocOptions:
    """Options documented numpydoc style.

    Parameters
    ----------
    size : int, default 4
        How many.
    low, high : float, default 0, 1
        The box,
        both ends.

    Not an entry : this paragraph follows the section.
    """

    size: int = 4
    low: float = 0.0
    high: float = 1.0


def test_numpydoc_sections_pair_each_name_with_its_type_and_description():
    texts = option_texts(_NumpydocOptions)
    assert texts == {
        "size": "int, default 4; How many.",
        "low": "float, default 0, 1; The box, both ends.",
        "high": "float, default 0, 1; The box, both ends.",
    }


def test_a_solver_whose_extra_is_missing_says_how_to_install_it(capsys):
    spec = SolverSpec(
        "needs_peer_cli",
        "peer",
        _NumpydocOptions,
        lambda problem, options, seed: None,
        requires=("no_such_module_xyz",),
        extra="peers",
    )
    registry.register(spec)
    try:
        _, table, _ = _run(capsys)
        _, detail, _ = _run(capsys, "needs_peer_cli")
    finally:
        registry._registered.pop("needs_peer_cli")
    row = next(line for line in table.splitlines() if line.startswith("needs_peer_cli"))
    assert 'no: pip install "delta-ocp[peers]"' in row
    assert "not available here: solver needs_peer_cli needs no_such_module_xyz" in detail
    assert "  low = 0.0\n" in detail and "  size = 4\n" in detail
