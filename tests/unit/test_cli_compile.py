"""odinc.cli.compile: ``odinc compile``, per mission NAME.upload.csv, NAME.thrusters.csv,
NAME.reference.csv, NAME.plan.json and NAME.manifest.json, every mission's set or none;
the outputs refused before compiling when they cannot be written, the names that would
collide, the summary in text or JSON."""

from __future__ import annotations

import csv
import hashlib
import json
import os

import numpy as np
import pytest
from conftest import PAPER
from conftest import OdincRunner as CliRunner

from odinc.cli.app import app
from odinc.cli.compile import OUTPUTS, _file_in_the_way, _plot_inside
from odinc.compiler import pipeline

runner = CliRunner()
EX1 = str(PAPER / "example1-surge.yaml")
HEAD = "odinc: 1\nname: {name}\nvehicle: odin\ndiscretise: {{method: impulse}}\nlegs:\n"
SLOW = "  - {kind: translate, delta_m: [1, 0, 0], duration_s: 20}\n"
#: 5 m of surge in 3 s: H1-H4 saturate.
FAST = "  - {kind: translate, delta_m: [5, 0, 0], duration_s: 3}\n"
#: The pool bulb's top pass, the Eq. 18 schedule.
BULB = ("odinc: 1\nname: b\nvehicle: odin\nbulb: pool_scale\ndiscretise: {method: impulse}\n"
        "start: {position_m: [0, 0, 1.5]}\nlegs:\n"
        "  - {kind: settle, attitude_deg: [0, -20, 0], duration_s: 4}\n"
        "  - {kind: translate, delta_m: [-4, 0, 0], duration_s: 12}\n")


def _mission(tmp_path, name: str, legs: str = SLOW, file: str | None = None):
    path = tmp_path / (file or f"{name}.yaml")
    path.write_text(HEAD.format(name=name) + legs)
    return path


def _compile(*args):
    return runner.invoke(app, ["compile", *map(str, args)])


def test_compile_writes_the_outputs(tmp_path):
    r = runner.invoke(app, ["compile", str(PAPER / "example1-surge.yaml"),
                            str(PAPER / "strategy2-top-survey.yaml"), "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["example1-surge.manifest.json", "example1-surge.plan.json",
                     "example1-surge.reference.csv", "example1-surge.thrusters.csv",
                     "example1-surge.upload.csv", "strategy2-top-survey.manifest.json",
                     "strategy2-top-survey.plan.json", "strategy2-top-survey.reference.csv",
                     "strategy2-top-survey.thrusters.csv", "strategy2-top-survey.upload.csv"]
    # NAME.reference.csv (spec 6.1): the nominal flight of the upload schedule at the
    # sample rate (10 Hz), on the schedule's clock, from the start to the schedule's end.
    rows = list(csv.reader((tmp_path / "example1-surge.reference.csv").read_text().splitlines()))
    assert rows[0] == ["t_s", "x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg", "u_m_s",
                       "v_m_s", "w_m_s", "p_deg_s", "q_deg_s", "r_deg_s"]
    times = [float(r[0]) for r in rows[1:]]
    assert times[0] == 0.0 and times[-1] == pytest.approx(32.7) and len(times) == 328
    assert np.diff(times) == pytest.approx(0.1)
    manifest = json.loads((tmp_path / "example1-surge.manifest.json").read_text())
    assert "example1-surge.reference.csv" in manifest["outputs"]
    plan = json.loads((tmp_path / "strategy2-top-survey.plan.json").read_text())
    for key in ("mission", "odinc_version", "mission_sha256", "legs", "breakpoints_s", "knots", "warnings"):
        assert key in plan
    assert len(plan["knots"]) == 8 and plan["legs"][0]["kind"] == "settle"
    import hashlib

    assert plan["mission_sha256"] == hashlib.sha256((PAPER / "strategy2-top-survey.yaml").read_bytes()).hexdigest()
    upload = (tmp_path / "example1-surge.upload.csv").read_text().splitlines()
    assert upload[0] == "t_s,X_n,Y_n,Z_n,K_n_m,M_n_m,N_n_m" and len(upload) == 7


def test_compile_json_summary(tmp_path):
    r = runner.invoke(app, ["compile", EX1, "-o", str(tmp_path), "--format", "json"])
    data = json.loads(r.output)
    assert data["missions"][0]["knots"] == 6


@pytest.mark.parametrize("out, message", [
    ("afile", "odinc: -o: afile is a file, not a directory; give a directory"),
    ("afile/sub", "odinc: -o: afile is a file, not a directory (in the way of afile/sub); give a directory"),
])
def test_compile_into_a_file_says_so(tmp_path, monkeypatch, out, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x\n")
    r = runner.invoke(app, ["compile", EX1, "-o", out])
    assert r.exit_code == 2 and r.stderr == message + "\n"


def test_the_text_summary_is_a_status_line_the_files_in_order_and_the_thrusters(tmp_path):
    """Example 1: ``NAME: DURATION s, K knots, P plateaus`` (grep-able), one wrote line
    per output in OUTPUTS order, the thrusters' block prefixed with the name and its table
    rows indented; nothing on stderr."""
    r = _compile(EX1, "-o", tmp_path)
    lines = r.stdout.splitlines()
    assert r.exit_code == 0 and r.stderr == ""
    assert lines[0] == "example1-surge: 32.7 s, 6 knots, 2 plateaus"
    assert lines[1:6] == [f"  wrote {tmp_path}/example1-surge.{ext}" for ext in OUTPUTS]
    assert lines[6] == "example1-surge: thrusters (pinv, rank 6, null space 2):"
    assert lines[7].split() == ["thruster", "H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4"]
    assert len(lines) > 8 and all(line.startswith("  ") for line in lines[7:])


def test_the_json_summary_lists_each_missions_outputs_and_facts(tmp_path):
    """One entry per mission: its file, the schedule's duration, knots and plateaus, the
    outputs in OUTPUTS order, the thruster summary, the chosen auto durations and, with a
    bulb, its coverage and clearance; nothing announced."""
    auto = _mission(tmp_path, "auto", FAST.replace("duration_s: 3", "duration_s: auto"))
    bulb = tmp_path / "b.yaml"
    bulb.write_text(BULB)
    out = tmp_path / "out"
    r = _compile(auto, bulb, "-o", out, "-f", "json")
    assert r.exit_code == 0 and "  wrote " not in r.stdout  # no text line: the document's key
    first, second = json.loads(r.stdout)["missions"]
    assert json.loads(r.stdout)["wrote"] == first["outputs"] + second["outputs"]
    assert (first["mission"], first["file"], first["knots"], first["plateaus"]) == (
        "auto", str(auto), 6, 2)
    assert first["outputs"] == [str(out / f"auto.{ext}") for ext in OUTPUTS]
    assert first["duration_s"] == 12.082 and first["warnings"] == []
    assert first["thrusters"]["names"][0] == "H1" and first["thrusters"]["saturated_samples"] == 0
    assert [e["field"] for e in first["auto_durations"]] == ["legs[0].duration_s"]
    assert "coverage" not in first and 0 < second["coverage"]["fraction"] < 1
    assert second["clearance"]["field"] == "legs[0]"


def test_one_mission_that_cannot_be_flown_writes_no_mission(tmp_path):
    """A good mission and a saturating one: exit 1, the saturation on stderr, nothing
    written for either; --allow-saturation writes both with a warning on stderr, in the
    summary and in the saturating mission's plan.json."""
    good, fast = _mission(tmp_path, "good"), _mission(tmp_path, "fast", FAST)
    out = tmp_path / "out"
    r = _compile(good, fast, "-o", out)
    assert r.exit_code == 1 and r.stdout == "" and not out.exists()
    assert r.stderr.splitlines()[0].startswith(f"{fast}:6:3: legs: saturation: ")
    r = _compile(good, fast, "-o", out, "--allow-saturation")
    assert r.exit_code == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{name}.{ext}" for name in ("good", "fast") for ext in OUTPUTS)
    warning = ("saturation allowed: 53 of 60 samples saturate (H1, H2, H3, H4); marked in "
               "plan.json (\"saturation\", thrusters.samples.saturated)")
    assert r.stderr == f"fast: warning: {warning}\n"
    summaries = json.loads(_compile(good, fast, "-o", out, "--allow-saturation",
                                    "-f", "json").stdout)["missions"]
    assert [s["warnings"] for s in summaries] == [[], [warning]]
    assert json.loads((out / "fast.plan.json").read_text())["saturation"]
    # plan.json records the warnings stderr gave (it had only the plan's own, none here).
    assert json.loads((out / "fast.plan.json").read_text())["warnings"] == [warning]
    assert json.loads((out / "good.plan.json").read_text())["warnings"] == []


def test_invalid_input_is_exit_2_after_the_other_missions_refusals(tmp_path):
    """An invalid mission, one whose lost motions are refused (H1 and H3 failed) and a
    saturating one: exit 2 (the invalid input decides), the refusal's lines first, then
    the problem; the saturation is not looked at (nothing would be written anyway)."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("odinc: 1\nvehicle: odin\nlegs: [{kind: hold}]\n")
    lost = tmp_path / "lost.yaml"
    lost.write_text(HEAD.format(name="lost").replace(
        "legs:", "thrusters: {preset: odin8, failed: [H1, H3]}\nlegs:") + SLOW)
    fast = _mission(tmp_path, "fast", FAST)
    r = _compile(bad, lost, fast, "-o", tmp_path / "out")
    assert r.exit_code == 2 and not (tmp_path / "out").exists()
    errors = r.stderr.splitlines()
    assert errors[0].startswith(f"{lost}:7:3: legs: ")
    assert errors[-1] == f"{bad}:3:8: legs[0].duration_s: required field is missing"
    assert not [e for e in errors if "saturation" in e]


def test_two_missions_of_one_name_in_any_case_are_refused_at_their_names(tmp_path):
    """``Probe`` and ``probe`` would be one file on macOS and Windows: exit 2, each located
    at its ``name:`` line, nothing written."""
    a = _mission(tmp_path, "Probe", file="a.yaml")
    b = _mission(tmp_path, "probe", file="b.yaml")
    r = _compile(a, b, "-o", tmp_path / "out")
    assert r.exit_code == 2 and not (tmp_path / "out").exists()
    why = "names more than one mission of this command; their outputs would overwrite each other"
    assert r.stderr.splitlines() == [f"{a}:2:7: name: 'Probe' {why}", f"{b}:2:7: name: 'probe' {why}"]


def test_an_output_that_would_overwrite_the_mission_file_is_refused(tmp_path):
    """A mission file named like one of its outputs, in -o: exit 2 at its name, the file
    left as it was."""
    out = tmp_path / "out"
    out.mkdir()
    mission = _mission(out, "m", file="m.plan.json")
    before = mission.read_bytes()
    r = _compile(mission, "-o", out)
    assert r.exit_code == 2 and mission.read_bytes() == before
    assert r.stderr == (f"{mission}:2:7: name: output {mission} would overwrite a mission file "
                        "of this command; set another 'name:' or -o DIR\n")
    assert sorted(p.name for p in out.iterdir()) == ["m.plan.json"]


def test_an_output_that_is_not_a_regular_file_is_refused_before_compiling(tmp_path,
                                                                         monkeypatch):
    """A FIFO at NAME.thrusters.csv: exit 2 naming it and -o, right after the mission is
    read (its name known), never compiled."""
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "m.thrusters.csv")

    def never(*args, **kwargs):
        raise AssertionError("compiled")

    monkeypatch.setattr(pipeline, "compile_mission", never)
    r = _compile(_mission(tmp_path, "m"), "-o", out)
    assert r.exit_code == 2
    assert r.stderr == (f"{out / 'm.thrusters.csv'}: -o: is a FIFO, not a regular file; odinc "
                        "replaces only regular files\n")


def test_a_coverage_plot_inside_the_directory_is_in_the_manifest_and_announced_last(
        tmp_path, monkeypatch):
    """The plot (drawing stubbed) is written with the set, announced after it; inside -o
    the manifest lists it with its digest, outside it does not."""
    from odinc.report import plots

    monkeypatch.setattr(plots, "coverage_plot_png", lambda survey, name: b"PNG of " + name.encode())
    bulb = tmp_path / "b.yaml"
    bulb.write_text(BULB)
    out = tmp_path / "out"
    for plot, listed in ((out / "c.png", True), (tmp_path / "c.png", False)):
        r = _compile(bulb, "-o", out, "--coverage-plot", plot)
        assert r.exit_code == 0 and plot.read_bytes() == b"PNG of b"
        assert r.stdout.splitlines()[-1] == f"  wrote {plot}"
        outputs = json.loads((out / "b.manifest.json").read_text())["outputs"]
        assert ("c.png" in outputs) is listed
        if listed:
            assert outputs["c.png"] == {"sha256": hashlib.sha256(b"PNG of b").hexdigest(),
                                        "bytes": 8}


def test_file_in_the_way_and_plot_inside(tmp_path):
    (tmp_path / "f").write_text("")
    assert _file_in_the_way(tmp_path / "new" / "dir") is None
    assert _file_in_the_way(tmp_path / "f") == f"{tmp_path / 'f'} is a file, not a directory; " \
                                               "give a directory"
    inside = {tmp_path / "o" / "a.png": b"1", tmp_path / "b.png": b"2",
              tmp_path / "o" / ".." / "c.png": b"3"}
    assert _plot_inside(inside, tmp_path / "o") == {tmp_path / "o" / "a.png": b"1"}


def test_the_reference_is_flown_with_the_compile_unless_the_schedule_is_refused(tmp_path):
    """compile_mission(reference=True) flies NAME.reference.csv's flight for a schedule the
    command writes; not for one it refuses unless told (saturation here), whose flight
    --allow-saturation then flies when it writes the file (the same rows as the clean
    mission's would be: reference_flight)."""
    from odinc.flight.fly import reference_flight
    from odinc.mission.load import load_mission

    good, fast = _mission(tmp_path, "good"), _mission(tmp_path, "fast", FAST)
    clean = pipeline.compile_mission(load_mission(good).mission, reference=True)
    refused = pipeline.compile_mission(load_mission(fast).mission, reference=True)
    assert clean.reference is not None and refused.reference is None
    t, _, _ = reference_flight(refused, refused.mission.discretise.sample_rate_hz)
    assert t[-1] == pytest.approx(refused.schedule.duration_s, abs=1e-9)
    out = tmp_path / "out"
    assert _compile(fast, "-o", out, "--allow-saturation").exit_code == 0
    assert (out / "fast.reference.csv").read_text().count("\n") == t.size + 1  # and a header


def test_compile_asks_the_pipeline_for_the_reference_it_writes(tmp_path, monkeypatch):
    """The compile command asks compile_mission for NAME.reference.csv's flight, so that it
    flies in the fit's pool beside the coverage."""
    import odinc.cli.compile as command

    seen, compile_for_real = [], command.load_and_compile

    def spy(path, **kwargs):
        seen.append(kwargs.get("reference"))
        return compile_for_real(path, **kwargs)
    monkeypatch.setattr(command, "load_and_compile", spy)
    out = tmp_path / "out"
    assert _compile(_mission(tmp_path, "good"), "-o", out).exit_code == 0
    assert seen == [True]
