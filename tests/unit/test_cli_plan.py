"""odinc.cli.plan: ``odinc plan``, the expanded legs (text or JSON), with a bulb its
coverage and clearance, a preview of the Eq. 18 schedule unless --fit, and the files of
--plot and --coverage-plot written before the view."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import PAPER, unwrapped
from conftest import OdincRunner as CliRunner

from odinc.cli import plan as plan_module
from odinc.cli.app import app
from odinc.cli.plan import PREVIEW_NOTE

runner = CliRunner()
EX1 = str(PAPER / "example1-surge.yaml")
#: One surge leg in the file's default method, shooting.
SHOOTING = ("odinc: 1\nname: shoot\nvehicle: odin\n"
            "legs:\n  - {kind: translate, delta_m: [1, 0, 0], duration_s: 10}\n")
#: The pool bulb's top pass, the Eq. 18 schedule.
BULB = ("odinc: 1\nname: b\nvehicle: odin\nbulb: pool_scale\ndiscretise: {method: impulse}\n"
        "start: {position_m: [0, 0, 1.5]}\nlegs:\n"
        "  - {kind: settle, attitude_deg: [0, -20, 0], duration_s: 4}\n"
        "  - {kind: translate, delta_m: [-4, 0, 0], duration_s: 12}\n")


def _file(tmp_path, text: str, name: str = "m.yaml") -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_plan_plot_from_the_command_line(tmp_path):
    """The wiring: the file is written and announced like every other; a bulb-less mission
    draws its path (with the free surface) too."""
    png = tmp_path / "p.png"
    r = runner.invoke(app, ["plan", EX1, "--plot", str(png)])
    assert r.exit_code == 0 and r.stdout.splitlines()[-1] == f"  wrote {png}"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_impulse_mission_is_shown_as_it_is_compiled():
    """Example 1: the summary line, the legs' table; no preview note, no "fitted"."""
    r = runner.invoke(app, ["plan", EX1])
    lines = r.stdout.splitlines()
    assert r.exit_code == 0 and r.stderr == ""
    assert lines[0] == "example1-surge: 1 leg, plan 30 s (schedule 32.7 s)"
    assert lines[1].split() == ["#", "field", "origin", "kind", "t0_s", "dur_s", "name"]
    assert PREVIEW_NOTE not in r.stdout
    view = json.loads(runner.invoke(app, ["plan", EX1, "-f", "json"]).stdout)
    assert view["method"] == "impulse" and "fitted" not in view and "note" not in view


def test_a_shooting_mission_is_previewed_unless_fit(tmp_path):
    """The file's own shooting, no --fit: the Eq. 18 schedule (6 knots), the note as the
    second line and in the JSON (fitted false, the method of the schedule shown); --fit
    fits it (more knots: the plateaus split), no note; --method impulse: nothing to fit."""
    path = _file(tmp_path, SHOOTING)
    lines = runner.invoke(app, ["plan", path]).stdout.splitlines()
    assert lines[0] == "shoot: 1 leg, plan 10 s (schedule 12.7 s)" and lines[1] == PREVIEW_NOTE
    view = json.loads(runner.invoke(app, ["plan", path, "-f", "json"]).stdout)
    assert (view["method"], view["fitted"], view["note"], view["knots"]) == (
        "impulse", False, PREVIEW_NOTE, 6)
    fitted = json.loads(runner.invoke(app, ["plan", path, "-f", "json", "--fit"]).stdout)
    assert fitted["method"] == "shooting" and "fitted" not in fitted and fitted["knots"] > 6
    impulse = runner.invoke(app, ["plan", path, "--method", "impulse"]).stdout
    assert PREVIEW_NOTE not in impulse


def test_a_bulb_missions_text_ends_with_its_coverage_and_clearance(tmp_path):
    r = runner.invoke(app, ["plan", _file(tmp_path, BULB)])
    assert r.exit_code == 0
    last = r.stdout.splitlines()[-1]
    assert last.startswith("coverage ") and " clearance min " in last


def test_coverage_plot_refusals(tmp_path):
    """Not a .png: refused before any work (the mission is not even read); a mission
    without a bulb: exit 2 at the file; a plot whose directory is a file: exit 2, the
    plot named, nothing printed."""
    r = runner.invoke(app, ["plan", str(tmp_path / "absent.yaml"), "--coverage-plot",
                            str(tmp_path / "c.jpg")])
    assert r.exit_code == 2 and r.stderr == (
        f"odinc: --coverage-plot: expected a file name ending in .png, got '{tmp_path / 'c.jpg'}'\n")
    r = runner.invoke(app, ["plan", EX1, "--coverage-plot", str(tmp_path / "c.png")])
    assert r.exit_code == 2 and r.stderr.startswith(f"{EX1}:")
    assert r.stderr.rstrip().endswith("--coverage-plot: the mission has no 'bulb:' section, so "
                                      "there is no coverage to plot")
    (tmp_path / "file").write_text("")
    blocked = tmp_path / "file" / "c.png"
    r = runner.invoke(app, ["plan", _file(tmp_path, BULB), "--coverage-plot", str(blocked)])
    assert (r.exit_code, r.stdout) == (2, "")
    assert r.stderr == (f"{blocked}: --coverage-plot: cannot write the plot there: "
                        f"{tmp_path / 'file'} is not a directory\n")
    # One file for both plots, however spelled: one of them would be lost without a word.
    spelled = tmp_path / "sub" / ".." / "p.png"
    r = runner.invoke(app, ["plan", _file(tmp_path, BULB), "--plot", str(tmp_path / "p.png"),
                            "--coverage-plot", str(spelled)])
    assert (r.exit_code, r.stdout) == (2, "")
    assert r.stderr == f"odinc: --coverage-plot: {spelled} is also given to --plot\n"
    assert not (tmp_path / "p.png").exists()


@pytest.fixture
def drawn(monkeypatch):
    """plan_plot replaced by a stub (no matplotlib): the names drawn, b"PNG" as the image."""
    calls = []
    monkeypatch.setattr(plan_module, "plan_plot",
                        lambda compiled, name: calls.append(name) or b"PNG")
    return calls


def test_the_plot_is_written_before_the_view_and_announced_in_its_format(tmp_path, drawn):
    png = tmp_path / "p.png"
    r = runner.invoke(app, ["plan", EX1, "--plot", str(png), "-f", "json"])
    assert r.exit_code == 0 and png.read_bytes() == b"PNG" and "  wrote " not in r.stdout
    assert json.loads(r.stdout)["wrote"] == [str(png)]  # the document's, not a text line
    (tmp_path / "file").write_text("")
    blocked = tmp_path / "file" / "p.png"
    r = runner.invoke(app, ["plan", EX1, "--plot", str(blocked)])
    assert (r.exit_code, r.stdout) == (2, "")  # the view is not printed
    # mkdir's "File exists" named the file in the way (found by an attack).
    assert unwrapped(r.stderr) == (f"{blocked}: --plot: cannot write the outputs there: "
                                   f"{tmp_path / 'file'} is a file, not a directory\n")
    assert drawn == ["example1-surge", "example1-surge"]


def test_plan_plot_draws_the_sampled_poses_with_the_bulb_if_any(tmp_path, monkeypatch):
    """The figure gets the plan's sampled poses (odinc.compiler.survey.clearance.
    sample_poses) and the survey's bulb, or None without one."""
    from conftest import compiled_shipped

    from odinc.compiler.survey.clearance import sample_poses
    from odinc.report import plots

    seen = []
    monkeypatch.setattr(plots, "plan_plot_png", lambda *args: seen.append(args) or b"PNG")
    compiled = compiled_shipped(EX1)
    assert plan_module.plan_plot(compiled, "ex1") == b"PNG"
    ((t, rotation, position, name, bulb),) = seen
    t_ref, rotation_ref, position_ref, _ = sample_poses(compiled.plan)
    assert (t == t_ref).all() and (rotation == rotation_ref).all()
    assert (position == position_ref).all() and (name, bulb) == ("ex1", None)
    from odinc.cli.loading import load_and_compile

    _, with_bulb = load_and_compile(Path(_file(tmp_path, BULB, "b.yaml")))
    plan_module.plan_plot(with_bulb, "b")
    assert seen[-1][4] is with_bulb.survey.setup.bulb and seen[-1][4] is not None


def test_the_preview_plans_the_legs_the_fit_flies(tmp_path):
    """With H1 and H3 failed and ``lost_dof: replan``, a diagonal move is flown turned, the
    turns in and out inserted with ``auto`` durations; for the shooting fit each must be as
    long as the fit needs in the working thrusters' span of rank r (:func:`fit_floor_s`:
    p = ⌈⌈12 / r⌉ / 2⌉ parts of each of its two Eq. 18 plateaus, longer than
    2 (p − 1) max_plateau_s, plus two ramps; r = 5 here, p = 2: 2 × 2 s + 2 × 0.9 s = 5.8 s,
    max_plateau_s and ramp_s the defaults). The preview (no fit) showed the
    Eq. 18 durations (0.44 s, a plan of 30.9 s) while compile, table and simulate fly 5.8 s
    (41.6 s; found by an attack); ``--method impulse`` still plans the short turns."""
    from odinc.compiler.build import thruster_layout
    from odinc.compiler.failures.replan import fit_floor_s
    from odinc.compiler.pipeline import mission_record
    from odinc.mission.load import load_mission

    path = tmp_path / "f.yaml"
    path.write_text("odinc: 1\nvehicle: odin\nthrusters: {failed: [H1, H3]}\nlost_dof: replan\n"
                    "start: {position_m: [0, 0, 2]}\nlegs:\n"
                    "  - {kind: translate, delta_m: [2, 1, 0.5], duration_s: 20}\n"
                    "  - {kind: rotate, axis: yaw, angle_deg: 45, duration_s: 10}\n",
                    encoding="utf-8")
    view = json.loads(runner.invoke(app, ["plan", str(path), "-f", "json"]).stdout)
    assert view["fitted"] is False and view["method"] == "impulse"
    # The inserted pieces are `auto`: the fit may lengthen them further, and the note says so
    assert view["note"] == f"{plan_module.PREVIEW_NOTE} {plan_module.PREVIEW_AUTO_NOTE}"
    turns = [leg["duration_s"] for leg in view["legs"] if leg["origin"] == "translate"
             and leg["kind"] == "rotate"]
    m = load_mission(path).mission
    rank = thruster_layout(m).rank
    floor = fit_floor_s(mission_record(m), rank)
    assert rank == 5
    assert floor == pytest.approx(5.8) and turns == [pytest.approx(floor)] * 2
    assert view["plan_duration_s"] == pytest.approx(20 + 10 + 2 * floor)
    impulse = json.loads(runner.invoke(app, ["plan", str(path), "-f", "json", "--method",
                                             "impulse"]).stdout)
    assert all(leg["duration_s"] < 1.0 for leg in impulse["legs"] if leg["kind"] == "rotate"
               and leg["origin"] == "translate")
