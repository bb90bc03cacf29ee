"""The command line: outputs, formats and exit codes (spec Section 6)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import PAPER, ROOT
from conftest import OdincRunner as CliRunner

from odinc.cli.app import app

runner = CliRunner()
EX1 = str(PAPER / "example1-surge.yaml")


def test_check_and_schema():
    r = runner.invoke(app, ["check", *map(str, sorted(PAPER.glob("*.yaml")))])
    assert r.exit_code == 0 and r.output.count(": ok: ") == 4
    r = runner.invoke(app, ["schema"])
    schema = json.loads(r.output)
    assert "legs" in schema["properties"] and schema["additionalProperties"] is False


def test_python_dash_m_and_bad_option_exit_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "odinc", "table", EX1, "--format", "xml"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "odinc", "table", EX1], capture_output=True, text=True, check=False)
    assert r.returncode == 0 and "25.95" in r.stdout


def test_outputs_get_the_usual_file_mode(tmp_path):
    """Atomic writes go through mkstemp (0600); the outputs must end up 0666 & ~umask."""
    import os

    runner.invoke(app, ["compile", EX1, "-o", str(tmp_path)])
    umask = os.umask(0)
    os.umask(umask)
    for p in tmp_path.iterdir():
        assert p.stat().st_mode & 0o777 == 0o666 & ~umask


def test_method_option_overrides_the_mission_on_every_command(tmp_path):
    """--method shooting on a paper mission (which declares method: impulse): table, check
    and plan say so, compile records it in plan.json, and the impulse override of a bulb
    mission (default shooting) gives back the Eq. 18 schedule of its paper twin."""
    from conftest import OdincRunner as CliRunner

    from odinc.cli.app import app

    runner = CliRunner()
    ex1 = str(PAPER / "example1-surge.yaml")
    r = runner.invoke(app, ["table", ex1, "--method", "shooting"])
    assert r.exit_code == 0 and "shooting: leg ends within" in r.output.splitlines()[0]
    assert "(9.98, 0, 0, 0, 0, 0)" not in r.output  # the fitted plateaus, not Table 2's
    assert "shooting: leg ends within" in runner.invoke(app, ["check", ex1, "--method", "shooting"]).output
    view = json.loads(runner.invoke(app, ["plan", ex1, "--method", "shooting", "--fit", "-f",
                                          "json"]).output)
    assert view["method"] == "shooting" and view["shooting"]["leg_ends"][0]["position_error_m"] < 1e-6
    # Without --fit, plan previews the Eq. 18 schedule and says so (issue #23).
    preview = json.loads(runner.invoke(app, ["plan", ex1, "--method", "shooting", "-f",
                                             "json"]).output)
    assert preview["method"] == "impulse" and preview["fitted"] is False
    assert "compile, table and simulate fit it" in preview["note"]
    lines = runner.invoke(app, ["plan", ex1, "--method", "shooting"]).output.splitlines()
    assert lines[1].startswith("not fitted: the Eq. 18 schedule is shown")
    assert "not fitted" not in runner.invoke(app, ["plan", ex1]).output  # impulse: nothing to fit
    assert runner.invoke(app, ["compile", ex1, "--method", "shooting", "-o", str(tmp_path)]).exit_code == 0
    plan = json.loads((tmp_path / "example1-surge.plan.json").read_text())
    assert plan["method"] == "shooting"
    # Before the fit: the Eq. 18 means of the split plateaus miss by 0.149 m (unsplit: 0.335 m).
    assert plan["shooting"]["leg_ends"][0]["eq18"]["position_error_m"] > 0.1
    assert plan["plateaus"][0]["wrench"][0] == pytest.approx(9.98, abs=0.005)  # Eq. 18's
    bulb = str(ROOT / "missions" / "bulb" / "strategy2-top-pass.yaml")
    paper = str(PAPER / "strategy2-top-survey.yaml")
    same = [runner.invoke(app, ["table", m, "-f", "csv", *extra]).output
            for m, extra in ((bulb, ["--method", "impulse"]), (paper, []))]
    assert same[0] == same[1]


def test_a_leg_end_the_fit_cannot_reach_is_exit_1_located_nothing_written(tmp_path):
    """A 0.5 s hold at 10 deg pitch: one plateau (6 values) for 12 end conditions, too short
    to split by another 0.9 s ramp. compile says which leg and why, at the leg's line, exit 1,
    and writes nothing; --method impulse compiles it (the Eq. 18 hold)."""
    from conftest import OdincRunner as CliRunner

    from odinc.cli.app import app

    (tmp_path / "h.yaml").write_text(
        "odinc: 1\nname: shorthold\nvehicle: odin\n"
        "start: {position_m: [0, 0, 2], attitude_deg: [0, 10, 0]}\n"
        "legs:\n  - {kind: hold, duration_s: 0.5}\n")
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["compile", str(tmp_path / "h.yaml"), "-o", str(out)])
    assert r.exit_code == 1
    assert f"{tmp_path / 'h.yaml'}:6:5: legs[0]: hold (legs[0]): its plateaus are too short" in r.stderr
    assert "--method impulse" in r.stderr
    assert not out.exists()
    ok = CliRunner().invoke(app, ["compile", str(tmp_path / "h.yaml"), "-o", str(out),
                                  "--method", "impulse"])
    assert ok.exit_code == 0 and (out / "shorthold.upload.csv").exists()
