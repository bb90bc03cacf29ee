"""Thrusters in the pipeline, odinc/compiler/pipeline.py (issue #3; spec 3.2, 5, 6): from a compiled mission to the
eight thrusts and voltages, saturation, lost degrees of freedom, ``duration_s: auto``,
the outputs and the command line.

Tolerances are physical: a wrench residual of 1 µN (µN·m) is far below what a thruster
resolves; times to 1 ns; durations to 0.1 %.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import PAPER, ROOT, mission, unwrapped
from conftest import OdincRunner as CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.cli.app import app
from odinc.compiler.pipeline import compile_mission
from odinc.compiler.thrusts.allocation import wrench_residual
from odinc.compiler.thrusts.schedule import (
    PROVISIONAL_DISK_DIAMETER_M,
    SEAWATER_DENSITY_KG_M3,
)
from odinc.errors import InfeasibleError, MissionError, format_path
from odinc.mission.load import load_mission, parse_mission_text
from odinc.mission.schema import ThrustersSpec
from odinc.model.thrusters import odin8_layout

runner = CliRunner()
WRENCH_TOL = 1e-6  # N, and N·m for the moment rows
NAMES = ("H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4")
PAPER_MISSIONS = sorted(PAPER.glob("*.yaml"))

SURGE3 = """odinc: 1
name: surge3
vehicle: odin
legs:
  - kind: translate
    name: surge
    delta_m: [5, 0, 0]
    duration_s: {duration}
discretise: {{method: impulse}}  # the Eq. 18 schedule's saturation (last: keeps the lines)
"""


def spec_matrix() -> np.ndarray:
    """T of spec 3.2 built here from its words, independently of odinc.model.thrusters:
    mounts at azimuths 45°, 135°, 225°, 315°, radius 0.40 m, z = 0; H1–H4 push along the
    tangent (−sin a, cos a, 0), V1–V4 along +z; column = (d, p × d)."""
    cols = []
    for vertical in (False, True):
        for a_deg in (45.0, 135.0, 225.0, 315.0):
            a = math.radians(a_deg)
            p = 0.40 * np.array([math.cos(a), math.sin(a), 0.0])
            d = np.array([0.0, 0.0, 1.0]) if vertical else np.array([-math.sin(a), math.cos(a), 0.0])
            cols.append(np.concatenate([d, np.cross(p, d)]))
    return np.array(cols).T


def odin8_units(**failed) -> list[dict]:
    """odin8 written out as ``units`` (spec 3.2's mapping form)."""
    curve = {"voltage_v": [-5.0, -0.4, 0.4, 5.0], "thrust_n": [-40.0, 0.0, 0.0, 55.0]}
    t = spec_matrix()
    units = []
    for i, name in enumerate(NAMES):
        a = math.radians(45.0 + 90.0 * (i % 4))
        units.append({"name": name, "position_m": [0.40 * math.cos(a), 0.40 * math.sin(a), 0.0],
                      "direction": t[:3, i].tolist(), "curve": curve,
                      "failed": failed.get(name, False)})
    return units


def load_text(text: str):
    return parse_mission_text(text.encode(), "m.yaml", "m")


def surge(duration, **top):
    return mission([{"kind": "translate", "name": "surge", "delta_m": [5, 0, 0],
                     "duration_s": duration}], **top)


# --------------------------------------------------------------------------------------
# samples, the layout, T ζ = σ
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", PAPER_MISSIONS, ids=lambda p: p.stem)
def test_thrusts_realise_the_schedule_at_every_knot_and_sample(path):
    """T·ζ = σ with T from spec 3.2 (built in this test), at every knot and every 0.1 s
    sample of each paper mission, σ being the uploaded schedule (linear between knots)."""
    c = compile_mission(load_mission(path).mission)
    th = c.thrusts
    sigma = c.schedule.at(th.t_s)
    assert np.max(np.abs(spec_matrix() @ th.thrust_n - sigma)) < WRENCH_TOL
    assert np.array_equal(th.wrench, sigma)
    knots = th.is_knot
    assert np.array_equal(th.t_s[knots], c.schedule.t_s)
    assert np.array_equal(th.wrench[:, knots], c.schedule.wrench)
    assert th.names == NAMES and th.method == "pinv"


def test_sample_rate_of_the_mission_is_used():
    m = mission([{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 10}],
                discretise={"sample_rate_hz": 2})
    c = compile_mission(m)
    th = c.thrusts
    # two plateaus: 10 s + 3 ramps = 12.7 s; steps 0, 0.5, ..., 12.5 s, of which 0 is a knot
    assert c.schedule.duration_s == pytest.approx(12.7) and c.schedule.t_s.size == 6
    assert np.count_nonzero(~th.is_knot) == 25 and th.t_s.size == 25 + 6


def test_units_equal_to_odin8_give_the_preset_and_the_same_thrusts():
    preset = compile_mission(load_mission(PAPER / "strategy1-semicircle.yaml").mission)
    m = preset.mission.model_copy(update={"thrusters": type(preset.mission.thrusters).model_validate(
        {"units": odin8_units()})})
    units = compile_mission(m)
    assert np.allclose(units.layout.thrust_matrix, odin8_layout().thrust_matrix, atol=1e-12)
    assert np.allclose(units.thrusts.thrust_n, preset.thrusts.thrust_n, atol=WRENCH_TOL)


# --------------------------------------------------------------------------------------
# failed thrusters and lost degrees of freedom
# --------------------------------------------------------------------------------------


def test_a_failed_thruster_produces_nothing_and_the_others_still_realise():
    """V2 failed (by name, or ``failed: true`` on its unit): rank stays 6, the null space
    drops to 1, V2 is 0 N (its idle voltage, 0 V) everywhere, the wrench is still met."""
    legs = load_mission(PAPER / "strategy3-concatenated.yaml").mission.legs
    by_name = compile_mission(mission(legs, thrusters={"preset": "odin8", "failed": ["V2"]}))
    by_unit = compile_mission(mission(legs, thrusters={"units": odin8_units(V2=True)}))
    for c in (by_name, by_unit):
        th = c.thrusts
        assert (c.layout.rank, c.layout.null_space_dim) == (6, 1)
        assert np.all(th.thrust_n[5] == 0.0) and np.all(th.voltage_v[5] == 0.0)
        assert np.max(np.abs(wrench_residual(c.layout, th.thrust_n, th.wrench))) < WRENCH_TOL
        assert np.max(np.abs(spec_matrix() @ th.thrust_n - th.wrench)) < WRENCH_TOL
    assert np.allclose(by_name.thrusts.thrust_n, by_unit.thrusts.thrust_n, atol=WRENCH_TOL)
    # the redistribution: V4, V2's partner across the vehicle, now carries V2's share
    healthy = compile_mission(mission(legs))
    assert not np.allclose(by_name.thrusts.thrust_n[7], healthy.thrusts.thrust_n[7])


LOST = """odinc: 1
name: lost
vehicle: odin
thrusters: {preset: odin8, failed: [H1, H3]}
legs:
  - {kind: translate, name: diagonal, delta_m: [1, 1, 0], duration_s: 10}
  - {kind: rotate, name: turn, axis: yaw, angle_deg: 90, duration_s: 10}
  - kind: translate
    name: surge
    delta_m: [1, 0, 0]
    duration_s: 10
"""


def test_rank_lost_names_the_lost_dofs_and_the_legs_that_need_them():
    """H1 and H3 failed: H2 and H4 both push along ±(1, 1, 0)/√2, so X and Y are lost on
    their own (X = Y remains, as does yaw). The diagonal and the turn can be flown; the
    surge, which needs X ≠ Y, cannot."""
    loaded = load_text(LOST)
    with pytest.raises(InfeasibleError) as info:
        compile_mission(loaded.mission)
    err = info.value.located("m.yaml", loaded.source.locate)
    assert "cannot produce X (surge), Y (sway)" in str(err) and "rank 5 of 6" in str(err)
    assert "with H1, H3 failed" in str(err) and "X = Y" in str(err)
    assert len(err.details) == 1
    line = str(err.details[0])
    assert line.startswith("m.yaml:8:5: legs[2]: surge (legs[2]): at t = ")
    assert "needs X up to" in line and "Y up to" not in line
    t0, t1 = (float(x) for x in line.split("at t = ")[1].split(" s")[0].split("–"))
    c = compile_mission(loaded.mission.model_copy(update={"thrusters": ThrustersSpec(preset="odin8")}))
    surge_times = c.schedule.plateau_times_s[[p.leg_index == 2 for p in c.schedule.plateaus]]
    assert t0 == pytest.approx(surge_times[0, 0], abs=0.005) and t1 == pytest.approx(surge_times[-1, 1], abs=0.005)


def test_without_allocation_the_schedule_is_the_same_and_rank_loss_still_refused():
    """``allocate=False`` (``odinc table`` without --thrusters/--voltages): the same plan and
    schedule bit for bit, no thrusts and no summary, and a wrench the thrusters cannot
    produce refused all the same; ``odinc table`` prints the same table either way."""
    for path in sorted(PAPER.glob("*.yaml")):
        m = load_mission(path).mission
        full, bare = compile_mission(m, coverage=False), compile_mission(m, coverage=False, allocate=False)
        assert bare.thrusts is None and bare.thrust_summary is None and full.thrusts is not None
        assert np.array_equal(bare.schedule.t_s, full.schedule.t_s)
        assert np.array_equal(bare.schedule.wrench, full.schedule.wrench)
    with pytest.raises(InfeasibleError, match="X = Y"):
        compile_mission(load_text(LOST).mission, allocate=False)
    path = str(min(PAPER.glob("*.yaml")))
    plain = runner.invoke(app, ["table", path])
    per_thruster = runner.invoke(app, ["table", path, "--thrusters"])
    assert plain.exit_code == per_thruster.exit_code == 0
    assert "Applied Thrust (6-dim.)" in plain.output and "Thrust (8-dim.)" in per_thruster.output


def test_rank_lost_cli_exit_1_located_nothing_written(tmp_path):
    (tmp_path / "lost.yaml").write_text(LOST)
    r = runner.invoke(app, ["compile", str(tmp_path / "lost.yaml"), "-o", str(tmp_path / "out")])
    assert r.exit_code == 1
    lines = r.stderr.splitlines()
    # Every line is FILE:LINE:COL: FIELD.PATH: message (spec 6); the headline is at `legs`.
    assert re.match(re.escape(str(tmp_path / "lost.yaml")) + r":\d+:\d+: legs: thrusters: with H1, H3 failed",
                    lines[0])
    assert lines[1].startswith(f"{tmp_path / 'lost.yaml'}:8:5: legs[2]: surge")
    assert not (tmp_path / "out").exists()
    r = runner.invoke(app, ["check", str(tmp_path / "lost.yaml")])
    assert r.exit_code == 1 and "cannot produce X (surge), Y (sway)" in r.stderr


# --------------------------------------------------------------------------------------
# bounded allocation and the curves in the pipeline
# --------------------------------------------------------------------------------------


def test_bounded_equals_pinv_when_pinv_is_within_range():
    legs = load_mission(PAPER / "strategy3-concatenated.yaml").mission.legs
    pinv = compile_mission(mission(legs))
    bounded = compile_mission(mission(legs, thrusters={"preset": "odin8", "allocation": "bounded"}))
    assert np.array_equal(pinv.thrusts.thrust_n, bounded.thrusts.thrust_n)
    assert bounded.thrusts.method == "bounded" and len(bounded.thrusts.saturation) == 0


def test_bounded_never_leaves_the_ranges_and_reports_what_it_cannot_realise():
    c = compile_mission(surge(3, thrusters={"preset": "odin8", "allocation": "bounded"}))
    th, layout = c.thrusts, c.layout
    assert np.all(th.thrust_n >= layout.thrust_min_n[:, None])
    assert np.all(th.thrust_n <= layout.thrust_max_n[:, None])
    short = np.any(np.abs(wrench_residual(layout, th.thrust_n, th.wrench)) > WRENCH_TOL, axis=0)
    assert short.any() and np.array_equal(th.saturated, short)
    rep = th.saturation
    assert np.all((rep.thrust_n < rep.thrust_min_n) | (rep.thrust_n > rep.thrust_max_n))


ASYMMETRIC = {"voltage_v": [-12.0, -3.0, -1.0, 0.5, 2.0, 9.0],
              "thrust_n": [-20.0, -6.0, 0.0, 0.0, 8.0, 70.0]}


def test_voltages_invert_asymmetric_curves_with_dead_bands():
    """Custom units with an asymmetric curve (reverse to −20 N, forward to 70 N, three
    slopes) and a dead band −1..0.5 V off-centre: each commanded voltage gives back the
    thrust through the forward curve, zero thrust commands 0 V, any other thrust a voltage
    outside the dead band."""
    units = odin8_units()
    for u in units:
        u["curve"] = ASYMMETRIC
    c = compile_mission(mission(load_mission(PAPER / "strategy1-semicircle.yaml").mission.legs,
                                thrusters={"units": units}))
    th = c.thrusts
    assert len(th.saturation) == 0
    back = np.interp(th.voltage_v, ASYMMETRIC["voltage_v"], ASYMMETRIC["thrust_n"])
    assert np.max(np.abs(back - th.thrust_n)) < 1e-9
    assert np.all(th.voltage_v[th.thrust_n == 0.0] == 0.0)
    assert np.all(th.voltage_v[th.thrust_n > 0] > 0.5) and np.all(th.voltage_v[th.thrust_n < 0] < -1.0)


@settings(max_examples=25, deadline=None)
@given(
    delta=st.tuples(*[st.floats(-3.0, 3.0)] * 3).filter(lambda d: math.hypot(*d) > 0.05),
    yaw=st.floats(-90.0, 90.0).filter(lambda a: abs(a) > 1.0),
    duration=st.floats(8.0, 40.0),
    failed=st.sampled_from([[], ["H2"], ["V3"], ["H1", "V4"]]),
)
def test_property_thrusts_realise_random_missions(delta, yaw, duration, failed):
    """Random earth-frame translation then yaw, random single failures that keep rank 6:
    at every sample T·ζ = σ and the failed thrusters are at 0 N."""
    m = mission([{"kind": "translate", "frame": "earth", "delta_m": list(delta), "duration_s": duration},
                 {"kind": "rotate", "axis": "yaw", "angle_deg": yaw, "duration_s": duration}],
                thrusters={"preset": "odin8", "failed": failed})
    c = compile_mission(m)
    th = c.thrusts
    assert np.max(np.abs(spec_matrix() @ th.thrust_n - th.wrench)) < WRENCH_TOL
    for name in failed:
        assert np.all(th.thrust_n[NAMES.index(name)] == 0.0)


# --------------------------------------------------------------------------------------
# saturation end to end
# --------------------------------------------------------------------------------------


def test_saturating_surge_exits_1_names_thruster_and_time_and_writes_nothing(tmp_path):
    """A 5 m surge in 3 s: about 350 N per horizontal thruster, whose range is −40..55 N."""
    (tmp_path / "surge3.yaml").write_text(SURGE3.format(duration=3))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this tree's odinc, whatever is installed
    r = subprocess.run([sys.executable, "-m", "odinc", "compile", "surge3.yaml", "-o", "out"],
                       cwd=tmp_path, capture_output=True, text=True, check=False, env=env)
    assert r.returncode == 1 and r.stdout == ""
    assert "Traceback" not in r.stderr
    lines = unwrapped(r.stderr).splitlines()
    assert re.match(r"surge3\.yaml:\d+:\d+: legs: saturation: 4 thrusters \(H1, H2, H3, H4\) "
                    r"leave their thrust ranges", lines[0])
    assert "--allow-saturation" in lines[0]
    first = lines[1]
    assert first.startswith("surge3.yaml:5:5: legs[0]: H1 saturates at t = 0.20–")
    assert "requested -78.2 N at 0.20 s" in first and "available -40 to 55 N" in first
    assert "peak -352.0 N at 0.90 s" in first
    assert {ln.split(": ")[2].split()[0] for ln in lines[1:]} == {"H1", "H2", "H3", "H4"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["surge3.yaml"]


def test_allow_saturation_writes_the_files_and_marks_the_saturated_samples(tmp_path):
    (tmp_path / "surge3.yaml").write_text(SURGE3.format(duration=3))
    r = runner.invoke(app, ["compile", str(tmp_path / "surge3.yaml"), "-o", str(tmp_path / "out"),
                            "--allow-saturation"])
    assert r.exit_code == 0, r.output
    assert "warning: saturation allowed: 53 of 60 samples saturate (H1, H2, H3, H4)" in r.stderr
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["surge3.manifest.json", "surge3.plan.json",
                                                      "surge3.reference.csv", "surge3.thrusters.csv",
                                                      "surge3.upload.csv"]
    rows = list(csv.reader((out / "surge3.thrusters.csv").read_text().splitlines()))
    assert rows[0] == ["t_s", "knot"] + [f"{n}_n" for n in NAMES] + [f"{n}_v" for n in NAMES]
    values = np.array([r[:1] + r[2:] for r in rows[1:]], dtype=float)  # without the knot flag
    plan = json.loads((out / "surge3.plan.json").read_text())
    samples = plan["thrusters"]["samples"]
    assert len(values) == len(samples["t_s"]) == 60
    # the marks agree with the CSV: some thrust outside −40..55 N exactly where marked
    outside = np.any((values[:, 1:9] < -40.0) | (values[:, 1:9] > 55.0), axis=1)
    assert samples["saturated"] == outside.tolist() and sum(outside) == 53
    entries = plan["saturation"]
    assert len(entries) == int(np.sum((values[:, 1:9] < -40.0) | (values[:, 1:9] > 55.0)))
    for e in entries:
        k = e["sample"]
        assert e["t_s"] == pytest.approx(values[k, 0], abs=1e-6)
        assert e["requested_n"] == pytest.approx(values[k, 1 + NAMES.index(e["thruster"])], abs=1e-6)
        assert (e["thrust_min_n"], e["thrust_max_n"]) == (-40.0, 55.0)
    # a saturated thruster is commanded its end voltage
    h1 = values[:, 1]
    assert np.all(values[h1 < -40.0, 9] == -5.0) and np.all(values[h1 > 55.0, 9] == 5.0)


def test_check_refuses_saturation_unless_allowed(tmp_path):
    (tmp_path / "surge3.yaml").write_text(SURGE3.format(duration=3))
    r = runner.invoke(app, ["check", str(tmp_path / "surge3.yaml")])
    assert r.exit_code == 1 and "H1 saturates" in r.stderr
    r = runner.invoke(app, ["check", str(tmp_path / "surge3.yaml"), "--allow-saturation"])
    assert r.exit_code == 0 and "saturation allowed" in r.stderr


# --------------------------------------------------------------------------------------
# duration_s: auto
# --------------------------------------------------------------------------------------


def test_auto_durations_over_the_limits_are_refused_at_the_leg_before_planning(monkeypatch):
    """900 s of hold and 40 'auto' surges of ±2 m (4.3 s each, 0.2 s at their least): the
    file passes (945 s with ramps at 1000 Hz); the lower bounds of the auto durations
    (odinc.compiler.auto.bound), summed in file order, pass the sample limit at the 14th
    or so, and the mission is refused there, before any auto leg is solved or the mission
    is planned (was: 13.8 s for 400)."""
    from odinc.compiler import pipeline

    def refuse(*args, **kwargs):
        raise AssertionError("planning was reached")

    monkeypatch.setattr(pipeline, "plan_mission", refuse)
    legs = [{"kind": "hold", "duration_s": 900}] + [
        {"kind": "translate", "delta_m": [2 * (-1) ** i, 0, 0], "duration_s": "auto"} for i in range(40)]
    with pytest.raises(MissionError, match=r"1000 Hz over at least [\d.]+ s by legs\[(\d+)\]\.duration_s") as info:
        pipeline.compile_mission(mission(legs, discretise={"sample_rate_hz": 1000}))
    assert info.value.problems[0].path == ("discretise", "sample_rate_hz")
    assert 5 < int(re.search(r"by legs\[(\d+)\]", str(info.value)).group(1)) < 30


@pytest.mark.parametrize("leg, path, message", [
    ("{kind: hold, duration_s: auto}", "legs[0].duration_s", r"'auto' is not available for a 'hold'"),
    ("{kind: settle, attitude_deg: [0, -10, 0], duration_s: auto}", "legs[0].duration_s",
     r"not available for a 'settle': its control is the constant hold wrench"),
    (("{kind: parallel, legs: [{kind: translate, delta_m: [1, 0, 0], duration_s: 5}, "
      "{kind: sequence, legs: [{kind: rotate, axis: yaw, angle_deg: 9, duration_s: auto}]}]}"),
     "legs[0].legs[1].legs[0].duration_s", r"not available inside a 'parallel'"),
    ("{kind: translate, delta_m: [1, 0, 0], duration_s: Auto}", "legs[0].duration_s",
     r"must be a number of seconds or 'auto', got 'Auto': did you mean 'auto'\?"),
])
def test_auto_where_it_cannot_be(leg, path, message):
    with pytest.raises(MissionError) as info:
        load_text("odinc: 1\nvehicle: odin\nlegs:\n  - " + leg + "\n")
    (problem,) = info.value.problems
    assert format_path(problem.path) == path and problem.line == 4
    assert re.search(message, problem.message), problem.message


def test_auto_duration_is_reported_by_plan_check_and_compile(tmp_path):
    (tmp_path / "a.yaml").write_text(SURGE3.format(duration="auto").replace("surge3", "auto"))
    expected = compile_mission(surge("auto")).auto_durations[0].duration_s
    r = runner.invoke(app, ["plan", str(tmp_path / "a.yaml")])
    assert r.exit_code == 0
    assert f"legs[0].duration_s: auto = {expected:g} s (surge (legs[0])): H" in r.output
    view = json.loads(runner.invoke(app, ["plan", str(tmp_path / "a.yaml"), "-f", "json"]).output)
    assert view["auto_durations"][0]["duration_s"] == expected
    assert view["legs"][0]["duration_s"] == expected
    r = runner.invoke(app, ["check", str(tmp_path / "a.yaml")])
    assert r.exit_code == 0 and "auto = " in r.output
    r = runner.invoke(app, ["compile", str(tmp_path / "a.yaml"), "-o", str(tmp_path), "-f", "json"])
    summary = json.loads(r.output)["missions"][0]
    assert summary["auto_durations"][0]["field"] == "legs[0].duration_s"
    plan = json.loads((tmp_path / "auto.plan.json").read_text())
    assert plan["auto_durations"] == summary["auto_durations"]


# --------------------------------------------------------------------------------------
# outputs: table, plan.json, summary, energy
# --------------------------------------------------------------------------------------

EX1 = str(PAPER / "example1-surge.yaml")


def test_table_thrusters_and_voltages_json():
    plain = json.loads(runner.invoke(app, ["table", EX1, "-f", "json"]).output)
    assert set(plain) == {"mission", "duration_s", "knots"}
    both = json.loads(runner.invoke(app, ["table", EX1, "-f", "json", "--thrusters", "--voltages"]).output)
    c = compile_mission(load_mission(EX1).mission)
    th = c.thrusts
    assert both["thrusters"] == list(NAMES) and len(both["knots"]) == 6
    for k, knot in enumerate(both["knots"]):
        assert knot["wrench"] == plain["knots"][k]["wrench"] and knot["t_s"] == plain["knots"][k]["t_s"]
        assert knot["thrust_n"] == pytest.approx(th.thrust_n[:, th.is_knot][:, k].tolist(), abs=1e-6)
        assert knot["voltage_v"] == pytest.approx(th.voltage_v[:, th.is_knot][:, k].tolist(), abs=1e-6)
    only_v = json.loads(runner.invoke(app, ["table", EX1, "-f", "json", "--voltages"]).output)
    assert "thrust_n" not in only_v["knots"][1] and len(only_v["knots"][1]["voltage_v"]) == 8
    # Example 1's first plateau, X = 9.98 N: H1, H2 at -X/(2√2), H3, H4 at +X/(2√2)
    x = plain["knots"][1]["wrench"][0]
    assert both["knots"][1]["thrust_n"][:4] == pytest.approx([-x / 8 ** 0.5] * 2 + [x / 8 ** 0.5] * 2)


def test_table_thrusters_text_and_csv():
    r = runner.invoke(app, ["table", EX1, "--thrusters", "--voltages"])
    assert r.exit_code == 0
    lines = r.output.splitlines()
    assert lines[0].endswith("thrusters H1, H2, H3, H4, V1, V2, V3, V4 (pinv allocation)")
    assert lines[1] == "Time (s)  Thrust (8-dim.) (N)"
    assert lines[3] == "     0.9  (-3.53, -3.53, 3.53, 3.53, 0, 0, 0, 0)"
    assert "Time (s)  Voltage (8-dim.) (V)" in lines
    rows = list(csv.reader(io.StringIO(runner.invoke(app, ["table", EX1, "--voltages", "-f", "csv"]).output)))
    assert rows[0] == ["t_s", "knot"] + [f"{n}_v" for n in NAMES] and len(rows) == 7
    assert {r[1] for r in rows[1:]} == {"1"}  # the table is at the knots only
    rows = list(csv.reader(io.StringIO(runner.invoke(app, ["table", EX1, "--thrusters", "-f", "csv"]).output)))
    assert rows[0] == ["t_s", "knot"] + [f"{n}_n" for n in NAMES]
    assert float(rows[2][2]) == pytest.approx(-3.528273)


def test_plan_json_thrusters_section_and_summary(tmp_path):
    r = runner.invoke(app, ["compile", str(PAPER / "strategy3-concatenated.yaml"), "-o", str(tmp_path),
                            "-f", "json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)["missions"][0]
    plan = json.loads((tmp_path / "strategy3-concatenated.plan.json").read_text())
    t = plan["thrusters"]
    assert t["names"] == list(NAMES) and t["allocation"] == "pinv" and t["failed"] == []
    assert (t["rank"], t["null_space_dim"], t["lost_dofs"]) == (6, 2, [])
    assert np.allclose(t["thrust_matrix"], spec_matrix(), atol=1e-9)
    assert plan["saturation"] == [] and not any(t["samples"]["saturated"])
    rows = np.array([r[:1] + r[2:] for r in csv.reader((tmp_path / "strategy3-concatenated.thrusters.csv")
                                                       .read_text().splitlines())][1:], dtype=float)
    assert np.allclose(np.array(t["samples"]["thrust_n"]).T, rows[:, 1:9], atol=1e-6)
    assert np.allclose(np.array(t["samples"]["voltage_v"]).T, rows[:, 9:], atol=1e-6)
    peaks = [p["peak_thrust_n"] for p in t["per_thruster"]]
    assert peaks == pytest.approx(np.max(np.abs(rows[:, 1:9]), axis=0), abs=1e-5)
    assert summary["thrusters"]["peak_thrust_n"] == pytest.approx(peaks)
    assert summary["thrusters"]["energy_total_j"] == pytest.approx(t["energy_total_j"])
    assert summary["outputs"][1].endswith("strategy3-concatenated.thrusters.csv")
    # the voltage margin: distance of the commanded voltages from the nearer end (±5 V)
    for i, p in enumerate(t["per_thruster"]):
        v = rows[:, 9 + i]
        assert p["voltage_margin_v"] == pytest.approx(min(5.0 - max(v.max(), 0), min(v.min(), 0) + 5.0), abs=1e-5)
    text = runner.invoke(app, ["compile", str(PAPER / "strategy3-concatenated.yaml"), "-o", str(tmp_path)]).output
    assert "thrusters (pinv, rank 6, null space 2):" in text and "margin V" in text
    assert "\n  energy in all 1303.4 J (actuator-disk proxy)\n" in text


def test_energy_is_the_actuator_disk_integral():
    """Example 1: H1–H4 each carry |X|/(2√2) on the plateaus and linear ramps between;
    E = Σ ∫ |ζ|^{3/2} / √(2ρA) dt. On a plateau of length L that is P·L; on a ramp of
    length r from 0 to ζ it is P(ζ)·r / 2.5, and from ζa to ζb through zero it splits the
    same way. The 0.1 s trapezoid of the pipeline must agree to 0.2 %."""
    c = compile_mission(load_mission(EX1).mission)
    area = math.pi * PROVISIONAL_DISK_DIAMETER_M**2 / 4
    k = 1 / math.sqrt(2 * SEAWATER_DENSITY_KG_M3 * area)
    (p1, p2) = c.schedule.plateaus
    f1, f2 = abs(p1.wrench[0]) / 8**0.5, abs(p2.wrench[0]) / 8**0.5
    ramp = c.schedule.ramp_s
    # the middle ramp crosses zero at f1 / (f1 + f2) of its length
    middle = (f1**2.5 + f2**2.5) / (f1 + f2) * ramp / 2.5
    per_h = k * (f1**1.5 * p1.duration_s + f2**1.5 * p2.duration_s
                 + f1**1.5 * ramp / 2.5 + f2**1.5 * ramp / 2.5 + middle)
    energy = c.thrusts.energy_j
    assert energy[:4] == pytest.approx([per_h] * 4, rel=2e-3)
    assert np.all(energy[4:] == 0.0)  # restoring ignored: the verticals idle
    assert c.thrusts.energy_total_j == pytest.approx(4 * per_h, rel=2e-3)


def test_quintic_costs_more_energy_than_cubic_for_example_1():
    """Same path and duration: the quintic law peaks at 1.875 L/T against the cubic's
    1.5 L/T, so its quadratic drag, its plateaus and the energy proxy are larger (the
    figures are in the README: 237.9 J against 178.2 J)."""
    m = load_mission(EX1).mission
    cubic = compile_mission(m).thrusts.energy_total_j
    quintic = compile_mission(m.model_copy(update={"profile": "quintic"})).thrusts.energy_total_j
    assert quintic > 1.2 * cubic > 0.0


def test_check_prints_rank_and_null_space(tmp_path):
    (tmp_path / "v2.yaml").write_text("odinc: 1\nvehicle: odin\nthrusters: {preset: odin8, failed: [V2]}\n"
                                      "legs: [{kind: translate, delta_m: [1, 0, 0], duration_s: 10}]\n")
    r = runner.invoke(app, ["check", EX1, str(tmp_path / "v2.yaml")])
    assert r.exit_code == 0
    out = " ".join(r.output.split())  # lines over 100 columns are wrapped
    assert (f"{EX1}: ok: example1-surge 1 leg, plan 30 s, schedule 32.7 s in 6 knots thrusters: 8 thrusters "
            "(H1, H2, H3, H4, V1, V2, V3, V4), none failed: rank 6, null space 2; allocation pinv") in out
    assert "failed: V2: rank 6, null space 1; allocation pinv" in out
    # Each file's status line is whole however long the clone's path; the rest fits 100 columns.
    lines = r.physical.output.splitlines()
    assert f"{EX1}: ok: example1-surge" in lines and f"{tmp_path / 'v2.yaml'}: ok: v2" in lines
    assert max(len(line) for line in lines if ": ok: " not in line) <= 100


#: Five legs found by a sweep of random missions: the fourth, a 2.52 s parallel leg (0.97 m
#: and 29.3° of yaw), held at rest brakes a ramp earlier and asks H4 for −43.5 N of its
#: −40 N; fitted to its end alone (as before held ends) it stays within range.
HARD_BRAKING = [
    {"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [1.47, -0.62, 0], "duration_s": 10.14, "frame": "earth"},
        {"kind": "rotate", "axis": "yaw", "angle_deg": -3.6, "duration_s": 6.0}]},
    {"kind": "twist", "linear_m": [0.43, 0.18, -0.13], "angular_deg": [0, 0, -57.9],
     "duration_s": 12.33},
    {"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [-0.67, -1.06, 0], "duration_s": 12.12, "frame": "earth"},
        {"kind": "rotate", "axis": "yaw", "angle_deg": -3.5, "duration_s": 12.08}]},
    {"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [-0.85, 0.46, 0], "duration_s": 2.52, "frame": "earth"},
        {"kind": "rotate", "axis": "yaw", "angle_deg": -29.3, "duration_s": 2.45}]},
    {"kind": "translate", "delta_m": [-0.21, -0.99, 0.24], "duration_s": 10.29}]


def test_a_held_end_that_saturates_is_fitted_to_its_end_alone(monkeypatch):
    """The legs held at rest whose fitted plateaus leave a thruster's range
    (thrusts.feasibility.saturating_legs) are fitted again with their last plateau free:
    HARD_BRAKING compiles within every range with its fourth leg unheld (the others held,
    the last leg never), and the fit's tally counts the fit that was undone. With the check
    blinded (no leg ever seen to saturate) the same mission keeps the held fourth leg and
    saturates."""
    from odinc.compiler import pipeline

    m = mission(HARD_BRAKING, start={"position_m": [0, 0, 4]}, discretise={"method": "shooting"})
    c = compile_mission(m, coverage=False)
    assert c.shooting.held_end.tolist() == [True, True, True, False, False]
    assert not c.thrust_summary.saturation
    seen = []
    real = pipeline.saturating_legs

    def blind(*args):
        seen.append(real(*args))
        return frozenset()

    monkeypatch.setattr(pipeline, "saturating_legs", blind)
    saturated = compile_mission(m, coverage=False)
    assert seen[0] == frozenset({3})  # the held legs' check of the first fit
    assert saturated.shooting.held_end.tolist() == [True, True, True, True, False]
    assert saturated.thrust_summary.saturation
    assert c.shooting.flights > saturated.shooting.flights


#: Found by a review: the first fit frees the first leg, whose braking is then the second
#: leg's entry, and the second leg (still held) saturates H2 and H4 in its turn.
CHAINED_BRAKING = [
    {"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [0.7745, -0.7293, 0], "duration_s": 2.4834,
         "frame": "earth"},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 3.07, "duration_s": 2.4134}]},
    {"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [-0.9217, -0.8536, 0], "duration_s": 3.0305,
         "frame": "earth"},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 21.97, "duration_s": 2.9605}]},
    {"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [0.657, -0.3182, 0], "duration_s": 3.0255,
         "frame": "earth"},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 6.91, "duration_s": 2.9555}]},
    {"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [-0.2439, 0.1416, 0], "duration_s": 2.4654,
         "frame": "earth"},
        {"kind": "rotate", "axis": "yaw", "angle_deg": -16.58, "duration_s": 2.3954}]},
    {"kind": "translate", "delta_m": [0.3, 0.2, 0.1], "duration_s": 8}]


def _counted_fits(monkeypatch) -> list:
    """The ShootingResult of every refine_schedule the compile calls, in order."""
    from odinc.compiler.shooting import fit

    fits = []
    real = fit.refine_schedule

    def counted(*args, **kwargs):
        fits.append(real(*args, **kwargs))
        return fits[-1]
    monkeypatch.setattr(fit, "refine_schedule", counted)
    return fits


def test_held_legs_are_freed_until_none_saturates_and_the_tally_counts_every_fit(monkeypatch):
    """The compile frees saturating held legs until none is left: CHAINED_BRAKING's
    first leg, then its second (whose entry the freed first leg's braking now is), and the
    mission compiles within every range; the per-leg iterations of the fits undone are
    counted too (each fit's own, summed)."""
    from odinc.compiler.thrusts.feasibility import saturating_legs

    m = mission(CHAINED_BRAKING, start={"position_m": [0, 0, 4]},
                discretise={"method": "shooting", "max_path_deviation_m": 0.06})
    fits = _counted_fits(monkeypatch)
    c = compile_mission(m, coverage=False)
    assert c.shooting.held_end.tolist() == [False, False, True, True, False]
    assert not c.thrust_summary.saturation
    assert len(fits) == 3
    assert [saturating_legs(c.layout, "pinv", f.schedule, np.flatnonzero(f.held_end).tolist())
            for f in fits] == [frozenset({0}), frozenset({1}), frozenset()]
    assert c.shooting.iterations.tolist() == sum(f.iterations for f in fits).tolist()
    assert c.shooting.flights == sum(f.flights for f in fits)


#: Found by an attack: a settle from a 13.3° roll to (5°, −4.3°, 0) with V1 failed and the
#: centre of buoyancy 3.6 cm above the centre of gravity, then a hold. Held at rest, the
#: settle's fit swings the vehicle 36° from its planned attitudes (the limit is 30°).
SWINGING_SETTLE = [{"kind": "settle", "attitude_deg": [5.0, -4.3, 0], "duration_s": 11.46},
                   {"kind": "hold", "duration_s": 3.01}]


def test_held_ends_that_do_not_fly_as_asked_give_way_to_the_fit_without_them(monkeypatch):
    """Where the fit with held ends (and its freed legs) misses a leg end, passes a limit or
    saturates, the mission is fitted with every leg fitted to its end alone, as before held
    ends, and that fit is the result (it flies here: within 30°); the tally counts both."""
    m = mission(SWINGING_SETTLE, start={"position_m": [0, 0, 4], "attitude_deg": [-13.3, 0, 0]},
                vehicle={"preset": "odin", "cb_m": [0, 0, -0.036],
                         "inertia_kg_m2": [10.08, 7.72, 8.55]},
                thrusters={"preset": "odin8", "failed": ["V1"]},
                discretise={"method": "shooting"})
    fits = _counted_fits(monkeypatch)
    c = compile_mission(m, coverage=False)
    assert len(fits) == 2
    assert fits[0].held_end.tolist() == [True, False]
    assert fits[0].attitude_deviation_deg.max() > 30.0
    assert not c.shooting.held_end.any()
    assert c.shooting.attitude_deviation_deg.max() <= 30.0
    assert c.shooting.flights == fits[0].flights + fits[1].flights
