"""The mission format's JSON Schema (``odinc schema``), pinned.

``tests/snapshots/mission.schema.json`` is a labelled regression snapshot: the output of
``odinc schema`` at the commit that added it. A change to the schema must be deliberate:
regenerate it with ``python -m odinc schema > tests/snapshots/mission.schema.json`` and
say why in the CHANGELOG.
"""

from __future__ import annotations

from conftest import ROOT
from typer.testing import CliRunner

from odinc.cli import app

SNAPSHOT = ROOT / "tests" / "snapshots" / "mission.schema.json"


def test_schema_command_prints_the_pinned_schema():
    r = CliRunner().invoke(app, ["schema"])
    assert r.exit_code == 0
    assert r.output == SNAPSHOT.read_text(encoding="utf-8")
