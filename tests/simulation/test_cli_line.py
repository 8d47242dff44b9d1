"""One command-line builder and one field table, from SimulationConfig's own fields."""

from __future__ import annotations

import shlex

import pytest
from typer.testing import CliRunner

from semiactive.base.errors import ConfigError
from semiactive.cli.main import app
from semiactive.simulation.config import SimulationConfig, cli_args, cli_line, field_kinds


def test_field_kinds_cover_every_field():
    kinds = field_kinds()
    assert set(kinds) == set(SimulationConfig.model_fields)
    assert kinds["duration"] == "float" and kinds["seed"] == "int"
    assert kinds["dt"] == "optional float" and kinds["road"] == "spec"


def test_every_field_is_an_option_of_simulate():
    # cli_args names a field --field-name: the simulate command must take each of them.
    help_text = CliRunner().invoke(app, ["simulate", "--help"], env={"COLUMNS": "200"}).output
    for k in SimulationConfig.model_fields:
        assert "--" + k.replace("_", "-") in help_text, k


def test_cli_line_runs_the_same_configuration(tmp_path):
    fields = {"vehicle": "paper-sim", "damper": "paper", "controller": "skyhook",
              "road": "sine:amplitude=0.02,frequency=2", "duration": 1.0, "settle": 0.0,
              "seed": 3, "sensors": "car", "estimator_damper": "spencer1997",
              "control_rate": 1000.0}  # fmt: skip
    line = cli_line(fields, out=str(tmp_path / "r.h5"))
    args = shlex.split(line)
    assert args[:2] == ["semiactive", "simulate"]
    assert "--control-rate" not in args  # at its default
    assert args[args.index("--estimator-damper") + 1] == "spencer1997"
    r = CliRunner().invoke(app, args[1:] + ["--json"])
    assert r.exit_code == 0, r.output
    with pytest.raises(ConfigError, match="^bogus"):
        cli_args({"bogus": 1})
