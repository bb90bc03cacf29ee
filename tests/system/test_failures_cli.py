"""Failed thrusters at the command line (issue #27): bad input exits 2 located, plan.json's
record of the re-plan, and refusals on one located line. The analysis block and JSON of
``check`` and ``--lost-dof`` overriding the mission are tested in
tests/unit/test_cli_check.py."""

from __future__ import annotations

import json
import re

import pytest
from conftest import FAILED_SURGE, invoke_app, unwrapped

LOCATED = re.compile(r"^(?P<file>[^:]+):(?P<line>\d+):(?P<col>\d+): (?P<field>\S+): ")





@pytest.mark.parametrize("failed,extra,line,col,field,words", [
    ("H1, H1", "", 3, 41, "thrusters.failed[1]", "listed twice"),
    ("H1, H9", "", 3, 41, "thrusters.failed[1]", "no thruster is named 'H9'"),
    ("H1, H3", "lost_dof: replanned\n", 4, 11, "lost_dof", "expected 'refuse' or 'replan'"),
])
def test_bad_failed_thrusters_and_lost_dof_exit_2_located(tmp_path, failed, extra, line, col,
                                                         field, words):
    path = tmp_path / "bad.yaml"
    path.write_text(FAILED_SURGE.format(failed=failed, extra=extra))
    r = invoke_app(["check", path])
    assert r.exit_code == 2
    first = unwrapped(r.stderr).splitlines()[0]
    m = LOCATED.match(first)
    assert m and (int(m["line"]), int(m["col"]), m["field"]) == (line, col, field)
    assert words in first


def test_bad_lost_dof_option_exit_2(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(FAILED_SURGE.format(failed="H1, H3", extra=""))
    r = invoke_app(["check", "--lost-dof", "maybe", path])
    assert r.exit_code == 2 and "--lost-dof" in unwrapped(r.stderr)


def test_compile_records_the_replan_in_plan_json(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(FAILED_SURGE.format(failed="H1, H3", extra=""))
    out = tmp_path / "out"
    r = invoke_app(["compile", "--lost-dof", "replan", path, "-o", out])
    assert r.exit_code == 0, r.stderr
    plan = json.loads((out / "m.plan.json").read_text())
    assert plan["lost_dof"] == "replan"
    (replaced,) = plan["replanned"]
    assert replaced["field"] == "legs[0]" and "flown turned" in replaced["how"]
    assert plan["thrusters"]["motions"]["failed"] == ["H1", "H3"]
    # the failed thrusters are at exactly 0 N at every sample
    names = plan["thrusters"]["names"]
    for name in ("H1", "H3"):
        assert set(plan["thrusters"]["samples"]["thrust_n"][names.index(name)]) == {0.0}
    assert len(plan["legs"]) == 3


def test_a_pose_that_cannot_be_held_is_one_located_line(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("odinc: 1\nvehicle: odin\nthrusters: {preset: odin8, failed: [H1, H3]}\n"
                    "lost_dof: replan\nlegs:\n"
                    "  - {kind: settle, attitude_deg: [0, -20, 0], duration_s: 5}\n")
    r = invoke_app(["check", path])
    assert r.exit_code == 1
    lines = unwrapped(r.stderr).splitlines()
    assert len(lines) == 1
    m = LOCATED.match(lines[0])
    assert m and (m["line"], m["col"], m["field"]) == ("6", "5", "legs[0]")
    assert "cannot be held at rest" in lines[0] and "X (surge)" in lines[0]
