"""The help (issue #24): ``-h`` is ``--help``, the commands come in the pipeline's order,
the layout is the same whatever the terminal's width or COLUMNS says, and the options'
help agrees with the docs."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest
from conftest import OdincRunner

from odinc.cli.app import COMMANDS, app

runner = OdincRunner()


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_dash_h_is_help(command):
    args = [command] if command else []
    short, long = runner.invoke(app, [*args, "-h"]), runner.invoke(app, [*args, "--help"])
    assert short.exit_code == long.exit_code == 0
    assert short.physical.stdout == long.physical.stdout and "Usage: odinc" in short.stdout


def test_commands_are_listed_in_pipeline_order():
    text = runner.invoke(app, ["--help"]).stdout
    listed = re.findall(r"^  (\w+)  ", text.split("Commands:")[1], flags=re.MULTILINE)
    assert listed == ["check", "table", "plan", "compile", "simulate", "verify", "schema"]


def test_the_help_does_not_depend_on_columns():
    """Click reads COLUMNS for the help's width; odinc lays it out at 100 columns always."""
    def helps(columns: str) -> str:
        env = {**os.environ, "COLUMNS": columns}
        return subprocess.run([sys.executable, "-m", "odinc", "simulate", "--help"], env=env,
                              capture_output=True, text=True, check=True).stdout

    narrow, wide = helps("60"), helps("250")
    assert narrow == wide and max(map(len, narrow.splitlines())) <= 100


def test_the_help_says_what_the_docs_say():
    """``-c thrusters`` flies the upload schedule allocated at every instant, not the rows
    of NAME.thrusters.csv (docs/simulator.md); ``check --allow-saturation`` writes nothing."""
    sim = " ".join(runner.invoke(app, ["simulate", "--help"]).stdout.split())
    assert "not the 10 Hz rows of NAME.thrusters.csv" in sim
    check = " ".join(runner.invoke(app, ["check", "--help"]).stdout.split())
    assert "check passes it with a warning; compile writes the outputs" in check
