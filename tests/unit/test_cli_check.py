"""odinc.cli.check: ``odinc check``, missions validated and compiled, nothing written: one
status line per file and the facts under it (or one JSON document), the motions that
failed thrusters leave, and the exit code of the worst (2 invalid, 1 cannot be flown)."""

from __future__ import annotations

import json

from conftest import FAILED_SURGE, PAPER, OdincRunner, invoke_app, unwrapped

from odinc.cli.app import app

#: Results in logical lines (tests/conftest.py): a long temporary path's lines unbroken.
logical = OdincRunner()
EX1 = str(PAPER / "example1-surge.yaml")
LAYOUT = ("  thrusters: 8 thrusters (H1, H2, H3, H4, V1, V2, V3, V4), none failed: rank 6, null "
          "space 2; allocation pinv")
HEAD = "odinc: 1\nname: {name}\nvehicle: odin\n{method}legs:\n"
IMPULSE = "discretise: {method: impulse}\n"
#: 5 m of surge in 3 s: H1-H4 saturate at 53 of the 60 samples.
FAST = "  - {kind: translate, delta_m: [5, 0, 0], duration_s: 3}\n"




def _run(args):
    """``odinc ARGS`` as _invoke, the output in logical lines."""
    result = logical.invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    return result


def _mission(tmp_path, name: str, legs: str, method: str = IMPULSE):
    path = tmp_path / f"{name}.yaml"
    path.write_text(HEAD.format(name=name, method=method) + legs)
    return path


def test_check_json(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("odinc: 1\nvehicle: odin\nlegs: [{kind: hold}]\n")
    r = logical.invoke(app, ["check", EX1, str(bad), "--format", "json"])
    assert r.exit_code == 2
    entries = json.loads(r.stdout)["missions"]
    assert [e["status"] for e in entries] == ["ok", "invalid"]
    assert entries[0]["legs"] == 1 and entries[0]["knots"] == 6 and entries[0]["problems"] == []
    assert entries[1]["problems"][0].startswith(f"{bad}:3:") and entries[1]["problems"][0] in r.stderr


def test_refuse_is_the_default_and_the_option_overrides_it(tmp_path):
    """The mission says nothing: refused (exit 1), the analysis block on stdout; with
    --lost-dof replan: re-planned, the block and the replaced leg printed; the mission's
    lost_dof: replan is overridden by --lost-dof refuse."""
    path = tmp_path / "m.yaml"
    path.write_text(FAILED_SURGE.format(failed="H1, H3", extra=""))
    r = invoke_app(["check", path])
    assert r.exit_code == 1
    # The status line names the mission, as every status line does (it had no ": NAME").
    assert r.stdout.splitlines()[0] == f"{path}: cannot be flown: m"
    assert json.loads(invoke_app(["check", "-f", "json", path]).stdout)["missions"][0][
        "mission"] == "m"
    assert "motions with H1, H3 failed: rank 5 of 6" in r.stdout
    assert "wrenches: X = Y (5-dim span)" in r.stdout
    assert all(len(line) <= 100 for line in r.stdout.splitlines())
    ok = invoke_app(["check", "--lost-dof", "replan", path])
    assert ok.exit_code == 0, ok.stderr
    assert "lost_dof: replan: 1 leg replaced" in ok.stdout
    assert all(len(line) <= 100 for line in ok.stdout.splitlines())
    path.write_text(FAILED_SURGE.format(failed="H1, H3", extra="lost_dof: replan\n"))
    assert invoke_app(["check", path]).exit_code == 0
    assert invoke_app(["check", "--lost-dof", "refuse", path]).exit_code == 1


def test_check_json_has_the_motions_and_the_replanned_legs(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(FAILED_SURGE.format(failed="H1, H3", extra="lost_dof: replan\n"))
    r = invoke_app(["check", "-f", "json", path])
    assert r.exit_code == 0
    entry = json.loads(r.stdout)["missions"][0]
    motions = entry["motions"]
    assert motions["rank"] == 5 and motions["constraints"] == ["X = Y"]
    assert motions["translate"]["all_decoupling"] and motions["legs"][0]["flyable"] is False
    (replaced,) = entry["replanned"]
    assert [leg["kind"] for leg in replaced["legs"]] == ["rotate", "translate", "rotate"]


def test_an_ok_mission_is_its_status_line_and_the_facts_under_it():
    """Example 1: the grep-able ``FILE: ok: NAME``, then the legs, the plan's and the
    schedule's durations and knots, the layout; nothing on stderr, exit 0."""
    r = _run(["check", EX1])
    assert r.exit_code == 0 and r.stderr == ""
    assert r.stdout.splitlines() == [f"{EX1}: ok: example1-surge",
                                     "  1 leg, plan 30 s, schedule 32.7 s in 6 knots", LAYOUT]


def test_saturation_cannot_be_flown_unless_allowed_then_a_warning(tmp_path):
    """Refused: "cannot be flown" on stdout, the saturation lines on stderr, exit 1. With
    --allow-saturation: "ok", exit 0, one warning line on stderr naming the file."""
    path = _mission(tmp_path, "sat", FAST)
    r = _run(["check", path])
    assert r.exit_code == 1 and r.stdout.splitlines()[0] == f"{path}: cannot be flown: sat"
    errors = r.stderr.splitlines()
    assert errors[0].startswith(f"{path}:6:3: legs: saturation: 4 thrusters (H1, H2, H3, H4)")
    assert len(errors) == 9 and all(e.startswith(f"{path}:6:5: legs[0]: H") for e in errors[1:])
    # check writes nothing either way: its advice is to pass the check, not to write the
    # outputs (it said "nothing written ... to write the outputs", found by an attack)
    assert errors[0].endswith("or pass --allow-saturation to pass the check (compile then "
                              "writes the outputs with the saturated samples marked)")
    assert "nothing written" not in errors[0]
    compiled = _run(["compile", path, "-o", str(tmp_path / "out")])
    assert compiled.exit_code == 1 and compiled.stderr.splitlines()[0].endswith(
        "nothing written: make the legs below longer (or give them duration_s: auto), or pass "
        "--allow-saturation to write the outputs with the saturated samples marked")
    ok = _run(["check", path, "--allow-saturation"])
    assert ok.exit_code == 0 and ok.stdout.splitlines()[0] == f"{path}: ok: sat"
    assert ok.stderr == (f"{path}: warning: saturation allowed: 53 of 60 samples saturate (H1, H2, "
                         "H3, H4); marked in plan.json (\"saturation\", thrusters.samples.saturated)\n")


def test_invalid_missions_decide_the_exit_code_and_every_mission_is_checked(tmp_path):
    """An invalid file, a saturating one and Example 1 in one check: exit 2; stderr has the
    invalid file's problem first, then the saturation; stdout the two that loaded, in order."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("odinc: 1\nvehicle: odin\nlegs: [{kind: hold}]\n")
    sat = _mission(tmp_path, "sat", FAST)
    r = _run(["check", bad, sat, EX1])
    assert r.exit_code == 2
    errors = r.stderr.splitlines()
    assert errors[0] == f"{bad}:3:8: legs[0].duration_s: required field is missing"
    assert errors[1].startswith(f"{sat}:6:3: legs: saturation: ")
    statuses = [line for line in r.stdout.splitlines() if not line.startswith("  ")]
    assert statuses == [f"{sat}: cannot be flown: sat", f"{EX1}: ok: example1-surge"]


def test_the_json_entry_has_the_facts_and_what_stderr_says(tmp_path):
    """One entry per file, in order: a refused mission's "problems" are its stderr lines;
    allowed, they are empty and "warnings" has the warning stderr shows; the chosen auto
    durations are listed (and printed in text, one line each)."""
    sat = _mission(tmp_path, "sat", FAST)
    auto = _mission(tmp_path, "auto", FAST.replace("duration_s: 3", "duration_s: auto"))
    r = _run(["check", "-f", "json", sat, auto])
    assert r.exit_code == 1
    refused, chosen = json.loads(r.stdout)["missions"]
    assert (refused["file"], refused["status"], refused["mission"]) == (str(sat),
                                                                        "cannot be flown", "sat")
    assert refused["problems"] == unwrapped(r.stderr).splitlines()
    assert (refused["legs"], refused["plan_duration_s"], refused["duration_s"],
            refused["knots"], refused["method"]) == (1, 3.0, 5.7, 6, "impulse")
    assert refused["thrusters"] == LAYOUT.removeprefix("  thrusters: ")
    assert refused["auto_durations"] == [] and "shooting" not in refused
    assert chosen["status"] == "ok" and chosen["problems"] == []
    (auto_entry,) = chosen["auto_durations"]
    assert auto_entry["field"] == "legs[0].duration_s" and auto_entry["duration_s"] == 9.382
    allowed = json.loads(_run(["check", "-f", "json", "--allow-saturation", sat]).stdout)
    (entry,) = allowed["missions"]
    assert entry["status"] == "ok" and entry["problems"] == []
    assert [w.split(":")[0] for w in entry["warnings"]] == ["saturation allowed"]
    text = _run(["check", auto]).stdout.splitlines()
    assert text[-1] == ("  legs[0].duration_s: auto = 9.382 s (translate (legs[0])): H2 at 90.0% "
                        "of its range (thrusters.margin 0.1)")


def test_a_shooting_fit_says_how_close_it_came(tmp_path):
    """The file's default method (shooting): the fit's worst leg end on its own line under
    the facts, and in JSON the maxima as numbers, well under a millimetre and a degree."""
    path = _mission(tmp_path, "fitted", "  - {kind: translate, delta_m: [1, 0, 0], duration_s: 10}\n",
                    method="")
    r = _run(["check", path, "-f", "json"])
    assert r.exit_code == 0
    (entry,) = json.loads(r.stdout)["missions"]
    assert entry["method"] == "shooting"
    assert 0 <= entry["shooting"]["position_error_m"] < 1e-3
    assert 0 <= entry["shooting"]["attitude_error_deg"] < 1e-3
    text = _run(["check", path]).stdout.splitlines()
    assert text[2].startswith("  shooting: leg ends within ") and text[2].endswith(" deg")


def test_a_file_name_with_a_line_break_heads_one_status_line(tmp_path):
    """The file name heads check's status line escaped, as it heads the error lines: a name
    with a line break must not split a line, nor print one of its own."""
    path = tmp_path / "a\nb.yaml"
    path.write_text("odinc: 1\nname: x\nvehicle: odin\nlegs:\n  - {kind: hold, duration_s: 2}\n",
                    encoding="utf-8")
    r = logical.invoke(app, ["check", str(path), "--method", "impulse"])
    assert r.exit_code == 0, r.output
    assert r.stdout.splitlines()[0] == f"{tmp_path}/a\\x0ab.yaml: ok: x"


def test_a_fit_that_fails_on_a_saturating_schedule_says_so(tmp_path):
    """A hold with the centre of gravity 0.5 m forward: the restoring moment W x_G ≈ 600 N·m
    that holding level asks is far beyond ODIN's vertical thrusters (peak 536 N each against
    −40 to 55 N), so the fit fails (the vehicle pitches away, "off by 170 deg"), and its
    advice (lengthen a leg) cannot help: a located line says that the Eq. 18 schedule it
    starts from already saturates, and where to look (found by an attack). A fit failure
    whose Eq. 18 schedule keeps the ranges keeps its lines as they were."""
    from odinc.compiler.pipeline import _with_saturation, compile_mission, mission_record
    from odinc.errors import InfeasibleError
    from odinc.mission.load import load_mission

    path = tmp_path / "cg.yaml"
    path.write_text("odinc: 1\nvehicle: {preset: odin, cg_m: [0.5, 0, 0]}\n"
                    "start: {position_m: [0, 0, 3]}\nlegs:\n  - {kind: hold, duration_s: 4}\n",
                    encoding="utf-8")
    r = OdincRunner().invoke(app, ["check", str(path)])
    assert r.exit_code == 1
    last = unwrapped(r.stderr).splitlines()[-1]
    assert last.startswith(f"{path}:5:3: legs: the Eq. 18 schedule the fit starts from already "
                           "saturates 4 thrusters (V1, V2, V3, V4)"), r.stderr
    c = compile_mission(load_mission(PAPER / "example1-surge.yaml").mission, coverage=False)
    failed = InfeasibleError("shooting: why", ["a leg"])
    assert _with_saturation(failed, mission_record(c.mission), c.layout, c.schedule) is failed
