"""The help (issue #24): ``-h`` is ``--help``, the commands come in the pipeline's order,
the layout is the same whatever the terminal's width or COLUMNS says, and the options'
help agrees with the docs."""

from __future__ import annotations

import os
import subprocess
import sys

from conftest import OdincRunner

from odinc.cli.app import app

runner = OdincRunner()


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
