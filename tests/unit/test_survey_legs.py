"""Surveying the bulbous bow (issue #5), odinc/compiler/survey/legs.py: geometric legs, clearance, coverage, `odinc plan`.

Reference values are the paper's motions (Section 4: Strategy One's 2.5 m heave with
-0.5 m and back in surge; Strategy Two's -20 deg pitch and -5 m pass), closed forms derived
in the docstrings, or labelled regression snapshots of coverage.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from conftest import DEG, MM, PAPER, ROOT, SECOND, unwrapped
from conftest import OdincRunner as CliRunner

from odinc.cli.app import app
from odinc.compiler.pipeline import compile_mission
from odinc.compiler.survey.clearance import POSE_STEP_S, sample_poses
from odinc.errors import MissionError
from odinc.mission.load import load_mission
from odinc.mission.schema import Mission
from odinc.model.bulb import ODIN_RADIUS_M, pool_scale_bulb
from odinc.model.kinematics import euler_from_rotation

BULB = ROOT / "missions" / "bulb"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
runner = CliRunner()


def _impulse(m):
    """The mission with its Eq. 18 schedule (``discretise.method: impulse``)."""
    return m.with_discretise(method="impulse")


def _compile(data: dict):
    """Compile a survey mission's data; these tests check the geometry, clearance and
    coverage, so the schedule is the Eq. 18 one (the shooting fit is tested elsewhere)."""
    data = {**data, "discretise": {"method": "impulse", **data.get("discretise", {})}}
    return compile_mission(Mission.model_validate(data))


def _pool(legs, **top) -> dict:
    data = {"odinc": 1, "vehicle": "odin", "bulb": "pool_scale",
            "start": {"position_m": [0, 0, 1.5]}, "legs": legs}
    data.update(top)
    return data


def _write(tmp_path, name: str, data: dict):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def full_survey():
    return compile_mission(_impulse(load_mission(BULB / "full-survey.yaml").mission))


# --- the paper's strategies from the geometry ---------------------------------------------


def test_pool_front_arc_expands_to_strategy_one():
    """The pool-scale front arc (nose centre 1.0 m ahead of eta_init at 2.75 m depth) is
    Strategy One: ends 0.5 m ahead of the tip at heights +-(r + R + standoff) =
    +-(0.5 + 0.32 + 0.43) = +-1.25 m about the axis, so a 2.5 m heave from 1.5 m to 4.0 m
    depth, with a surge out of 0.5 m away from the nose (-x) and back, in 6.2 s."""
    c = compile_mission(load_mission(BULB / "strategy1-front-arc.yaml").mission)
    (leg,) = c.plan.legs
    assert leg.kind == "parallel" and leg.path == ("legs", 0)
    heave, out, back = leg.flows
    np.testing.assert_allclose(heave.vector[:3], [0, 0, 2.5], atol=1e-12)
    np.testing.assert_allclose(out.vector[:3], [-0.5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(back.vector[:3], [0.5, 0, 0], atol=1e-12)
    assert (heave.duration_s, out.duration_s, back.duration_s) == (6.2, 3.1, 3.1)
    assert out.t0_s == 0.0 and back.t0_s == pytest.approx(3.1, abs=1e-12 * SECOND)
    assert {f.frame for f in leg.flows} == {"earth"}


@pytest.mark.parametrize("geometric, paper", [
    ("strategy1-front-arc", "strategy1-semicircle"),
    ("strategy2-top-pass", "strategy2-top-survey"),
    ("strategy3-concatenated", "strategy3-concatenated"),
])
def test_strategies_from_the_geometry_are_the_paper_missions(geometric, paper):
    """The geometric missions plan the same trajectory and schedule as the hand-written
    paper missions (body-frame translations at zero attitude are earth-frame ones)."""
    a = compile_mission(_impulse(load_mission(BULB / f"{geometric}.yaml").mission))
    b = compile_mission(load_mission(PAPER / f"{paper}.yaml").mission)  # method: impulse
    t = np.linspace(0.0, b.plan.duration_s, 400)
    np.testing.assert_allclose(a.plan.sample(t)[0], b.plan.sample(t)[0], atol=1e-9 * MM)
    np.testing.assert_allclose(a.schedule.t_s, b.schedule.t_s, atol=1e-9 * SECOND)
    np.testing.assert_allclose(a.schedule.wrench, b.schedule.wrench, atol=1e-9)


def test_strategy_three_sees_a_minority_of_the_bulb():
    """Honest figure for the README: Strategy Three sees 43.8 % of the pool bulb (regression
    snapshot, samples 0.05 m, poses every 0.1 s). The top strip is seen, the sides are not:
    on the cylinder, samples whose normal is within 25 deg of horizontal are all unseen."""
    c = compile_mission(load_mission(BULB / "strategy3-concatenated.yaml").mission)
    s = c.survey
    assert s.coverage.fraction == pytest.approx(0.438, abs=0.002)
    side = ~s.samples.on_nose & (np.abs(s.samples.normals[2]) < math.sin(math.radians(25)))
    assert side.any() and not s.coverage.seen[side].any()
    top = ~s.samples.on_nose & (s.samples.normals[2] < -0.95)
    assert s.coverage.seen[top].all()
    assert s.clearance_min_m == pytest.approx(0.43, abs=1e-9)  # 1.5 m over the 2.25 m top


# --- the complete survey --------------------------------------------------------------------


def test_every_expanded_leg_has_a_label_of_its_own(full_survey):
    """A refusal names the expanded leg it means: the full survey's 26 transits were all
    ``survey/sides/transit (legs[0])``, and a fit refusing three of them printed three lines
    alike (found by an attack); the second use of a name is ``transit-2``, and so on."""
    labels = [leg.label for leg in full_survey.plan.legs]
    assert len(set(labels)) == len(labels) == 89
    assert labels[6:9] == ["survey/sides/transit (legs[0])", "survey/sides/starboard-1 (legs[0])",
                           "survey/sides/transit-2 (legs[0])"]


def test_full_survey_sees_95_percent_with_clearance_kept(full_survey):
    """The full-size bulb (Fig. 4): at least 95 % of the hemisphere and cylinder side seen,
    every gap above the margin, speeds ODIN-like, always under water by min_depth_m."""
    s = full_survey.survey
    assert s.coverage.fraction >= 0.95
    assert s.samples.count == 3188 and s.setup.sample_spacing_m == pytest.approx(0.25)
    assert s.clearance_min_m >= s.setup.clearance_margin_m - 1e-12  # the hull's, at the margin
    t = np.arange(0.0, full_survey.plan.duration_s, 0.05)
    eta, nu, _ = full_survey.plan.sample(t)
    assert np.linalg.norm(nu[:3], axis=0).max() <= 0.5  # m/s: 0.25 mean, cubic peak 0.375
    assert np.degrees(np.abs(nu[3:])).max() <= 20.0  # deg/s
    assert eta[2].min() >= s.setup.min_depth_m - 1e-9
    assert np.abs(np.degrees(eta[3:5])).max() <= 20.0 + 1e-9  # roll and pitch within ODIN's limit
    kinds = {leg.label.split("/")[1] for leg in full_survey.plan.legs}
    assert kinds == {"top", "sides", "front", "bottom"}


def test_full_survey_coverage_holds_on_a_finer_surface_grid(full_survey):
    """Not a sampling artefact: on cells of 0.15 m (2.8x the samples) the same poses still
    see at least 95 %."""
    from odinc.model.bulb import sample_surface
    from odinc.model.camera import coverage

    s = full_survey.survey
    finer = sample_surface(s.setup.bulb, 0.15)
    seen = coverage(s.setup.bulb, s.setup.camera, finer, s.rotation[..., ::2], s.position_m[:, ::2])
    assert finer.count > 2.5 * s.samples.count and seen.fraction >= 0.95


def test_full_survey_poses_and_transects(full_survey):
    """Legs chain (each starts where the previous ended); 16 transects a side: footprint
    w = 0.8 * 2 * 1.0 m * tan 30 deg = 0.924 m, the outline from w/2 = 0.462 m to the last
    station's 3.927 + 9.58 = 13.507 m needs ceil(13.045 / 0.924) + 1 = 16; beside the
    cylinder every transect keeps exactly the side standoff, 1.0 m, at mid-height (the
    vehicle is r + R + D from the axis there); poses are sampled at most 0.1 s apart."""
    plan = full_survey.plan
    for prev, leg in zip(plan.legs, plan.legs[1:]):
        rot, pos = prev.end_pose()
        np.testing.assert_allclose(leg.start_position_m, pos, atol=1e-9 * MM)
        np.testing.assert_allclose(leg.start_rotation, rot, atol=1e-9)
    bulb = full_survey.survey.setup.bulb
    transects = [leg for leg in plan.legs if "/starboard-" in leg.label or "/port-" in leg.label]
    assert len(transects) == 32
    beside = [leg for leg in transects if bulb.axis @ (leg.start_position_m - bulb.nose_m) < 0.0]
    for leg in beside:
        gap = bulb.signed_distance_m(leg.state(np.linspace(leg.t0_s, leg.t1_s, 201))[1]) - ODIN_RADIUS_M
        assert gap.min() == pytest.approx(1.0, abs=1e-3 * MM)
    t_s, _, _, _ = sample_poses(plan)
    assert np.diff(t_s).max() <= POSE_STEP_S + 1e-12


def test_looking_away_sees_nothing():
    """Ahead of the pool nose facing away from it (yaw 0 looks along +x; the bulb points
    to -x and lies behind), heaving 2.5 m: every sample lies behind the camera."""
    c = _compile(_pool([{"kind": "translate", "frame": "earth", "delta_m": [0, 0, 2.5], "duration_s": 10}],
                       bulb={"preset": "pool_scale", "nose_m": [3.0, 0, 2.75], "heading_deg": 0},
                       start={"position_m": [4.5, 0, 1.5]}))
    assert c.survey.coverage.fraction == 0.0 and c.survey.coverage.seen_area_m2 == 0.0


def test_full_survey_with_the_camera_backwards_sees_almost_nothing():
    """The same path with the camera mounted backwards (body -x): 2.5 % (regression
    snapshot), glimpses while turning and along the shoulders at grazing angles."""
    data = yaml.safe_load((BULB / "full-survey.yaml").read_text())
    data["camera"] = {"direction": [-1, 0, 0]}
    c = _compile(data)
    assert c.survey.coverage.fraction < 0.05


def test_pool_bulb_survey_and_side_transects():
    """At pool scale the complete survey sees everything but rounding (>= 99.5 %) with one
    top pass (1.5 m depth leaves room above the 2.25 m top); side transects alone >= 95 %."""
    survey = _compile(_pool([{"kind": "bulb-survey"}], start={"position_m": [-6, 0, 1.5]}))
    assert survey.survey.coverage.fraction >= 0.995
    passes = [leg for leg in survey.plan.legs if leg.label.startswith("bulb-survey/top/pass")]
    assert len(passes) == 1
    np.testing.assert_allclose(passes[0].start_position_m[2], 1.5, atol=1e-12)
    sides = _compile(_pool([{"kind": "side-transects"}], start={"position_m": [-6, 0, 1.5]}))
    assert sides.survey.coverage.fraction >= 0.95


# --- design rules ---------------------------------------------------------------------------


def test_auto_tilt_points_the_camera_at_the_middle_of_its_range():
    """Pool top pass, centre 0.75 m above the top: the camera (0.32 m ahead of the centre)
    is 0.75 - 0.32 sin b above it and its axis meets the top line at
    (0.75 - 0.32 sin b) / sin b = 1.6 m (mean of range 0.2..3.0) -> sin b = 0.75 / 1.92."""
    c = _compile(_pool([{"kind": "top-pass", "tilt_deg": "auto"}]))
    settle = next(leg for leg in c.plan.legs if leg.kind == "settle")
    pitch = math.degrees(euler_from_rotation(settle.settle_rotation)[1])
    assert pitch == pytest.approx(-math.degrees(math.asin(0.75 / 1.92)), abs=1e-6 * DEG)


def test_shoulder_pass_when_the_top_is_too_shallow(tmp_path):
    """Full scale: the top is 0.5 m deep, a pass 0.75 m above it would leave the water; the
    error names the key and the smallest azimuth, acos((3.0 - 0.42) / 3.25) = 37.46 deg,
    and with it the pass runs at 0.42 m depth."""
    data = {"odinc": 1, "vehicle": "odin", "bulb": "full_scale", "start": {"position_m": [-5, 0, 1]},
            "legs": [{"kind": "top-pass", "from_m": -0.5, "to_m": 12.0}]}
    r = runner.invoke(app, ["check", str(_write(tmp_path, "shallow", data))])
    assert r.exit_code == 2
    assert "legs[0].azimuth_deg" in r.output and "|azimuth_deg| >= 37.5" in r.output
    data["legs"][0]["azimuth_deg"] = math.degrees(math.acos(2.58 / 3.25))
    c = _compile(data)
    assert c.plan.legs[-1].start_position_m[2] == pytest.approx(0.42, abs=1e-9)


def test_stations_stop_short_of_the_hull(tmp_path):
    """With the shooting fit (the default) the last station is r + L - R - margin -
    max_path_deviation_m = 0.5 + 5 - 0.32 - 0.1 - 0.05 = 5.03 m aft of the tip (room for
    the fitted path to stray, so that the flown hull keeps the margin from the ship's hull
    too); beyond it the error points at the key."""
    r = runner.invoke(app, ["check", str(_write(tmp_path, "aft", _pool([{"kind": "top-pass", "from_m": 5.2}])))])
    assert r.exit_code == 2 and "legs[0].from_m" in r.output and "5.03" in r.output
    r = runner.invoke(app, ["check", str(_write(tmp_path, "st", _pool([{"kind": "side-transects",
                                                                         "stations_m": [1, 6]}])))])
    assert r.exit_code == 2 and "legs[0].stations_m[1]" in r.output


def test_the_room_for_the_fitted_path_is_the_fits_and_said_where_it_is_too_much(tmp_path):
    """The stations keep ``discretise.max_path_deviation_m`` from the hull for the shooting
    fit only (an impulse schedule has no such bound: its stations stay r + L − R − margin =
    5.08 m aft of the tip); a limit that leaves no station is refused at its own key, not at
    a ``from_m`` the leg does not have (a review found both)."""
    impulse = _compile(_pool([{"kind": "top-pass"}]))  # _compile asks for impulse
    np.testing.assert_allclose(impulse.plan.legs[-1].start_position_m, [-4.0 - (0.5 - 5.08), 0, 1.5],
                               atol=1e-9)
    r = runner.invoke(app, ["check", str(_write(tmp_path, "far", _pool(
        [{"kind": "bulb-survey"}], discretise={"max_path_deviation_m": 6})))])
    assert r.exit_code == 2
    assert "discretise.max_path_deviation_m: 6 m leaves no station for bulb-survey" in unwrapped(r.output)


def test_front_arc_keeps_or_sets_the_pitch():
    """``pitch_deg: keep`` keeps the -20 deg of a preceding top pass (Strategy Three); a
    number settles to it first."""
    legs = [{"kind": "top-pass", "from_m": 4.5, "to_m": -0.5}, {"kind": "front-arc"}]
    kept = _compile(_pool(legs))
    assert math.degrees(euler_from_rotation(kept.plan.legs[-1].start_rotation)[1]) == pytest.approx(-20)
    legs[1]["pitch_deg"] = 10
    set_ = _compile(_pool(legs))
    assert [leg.kind for leg in set_.plan.legs[-2:]] == ["settle", "parallel"]
    assert math.degrees(euler_from_rotation(set_.plan.legs[-1].start_rotation)[1]) == pytest.approx(10)


def test_geometric_legs_in_sequences_and_not_in_parallels(tmp_path):
    seq = _compile(_pool([{"kind": "sequence", "legs": [{"kind": "front-arc"}]}],
                         bulb={"preset": "pool_scale", "nose_m": [1.0, 0, 2.75]}))
    assert seq.plan.legs[0].path == ("legs", 0, "legs", 0)
    path = _write(tmp_path, "par", _pool([{"kind": "parallel", "legs": [{"kind": "front-arc"}]}]))
    r = runner.invoke(app, ["check", str(path)])
    assert r.exit_code == 2 and "legs[0].legs[0].kind: a 'front-arc' cannot be a member" in r.output


# --- errors ---------------------------------------------------------------------------------


@pytest.mark.parametrize("leg, text", [
    # the heave (2.5 m) of the arc, the first leg it makes, is too fast: its mean rate
    ({"kind": "front-arc", "duration_s": 0.01},
     ("this front-arc expands to a leg that is out of bounds (value: 2.5 m in 0.01 s is 250 m/s "
     "on average; at most 10 m/s is physically sensible: make duration_s at least 0.25 s); "
     "change the timing keys of this leg")),
    # 2 mm/s: the transit to the pass, 200 m after a body-frame translate (which leaves
    # the start unknown to the size bounds), lasts over a day: a key of the leg it makes
    ({"kind": "top-pass", "speed_m_s": 0.002, "from_m": 3, "to_m": 1},
     ("this top-pass expands to a duration_s that is out of bounds (value: 99250.0 is out of "
     "range: must be <= 86400.0); change the timing keys of this leg")),
])
def test_a_primitive_leg_out_of_the_formats_bounds_is_refused_at_the_geometric_leg(leg, text):
    """The legs a geometric leg expands to are held to the bounds of a leg of the file,
    checked by the leg's own model as each is made (compiler/build.py's
    derived_leg_problems): the message is located at the geometric leg and says which."""
    before = [{"kind": "translate", "delta_m": [-200, 0, 0], "duration_s": 30}]
    with pytest.raises(MissionError) as info:
        _compile(_pool(before + [leg]))
    (problem,) = info.value.problems
    assert problem.path == ("legs", 1)
    assert problem.message == text


def test_clearance_violation_names_leg_time_and_distance(tmp_path):
    """A top pass with standoff 0.05 m keeps a gap of exactly 0.05 m < the 0.1 m margin for
    the whole pass (t = 5 s .. 27.3 s after the 5 s settle): exit 2, one line per leg, at
    the leg's line; nothing written, not even the requested plot."""
    data = _pool([{"kind": "hold", "duration_s": 2},
                  {"kind": "top-pass", "name": "low", "standoff_m": 0.05, "from_m": 4.5}])
    path = _write(tmp_path, "low", data)
    out = tmp_path / "out"
    r = runner.invoke(app, ["compile", str(path), "-o", str(out), "--coverage-plot", str(out / "c.png")])
    assert r.exit_code == 2
    lines = [line for line in r.output.splitlines() if "low/pass" in line]
    assert len(lines) == 1
    line = lines[0]
    _, row, col = load_mission(path).source.locate(("legs", 1))
    assert line.startswith(f"{path}:{row}:{col}: ")  # the second leg's line
    assert "legs[1]: low/pass: at plan time t = " in line and "within 0.050 m of the bulb" in line
    t = float(line.split("t = ")[1].split(" s")[0])
    assert 2 + 5 <= t <= 2 + 5 + 5.0 / 0.25 + 1e-9
    assert "bulb.clearance_margin_m = 0.1 m" in line
    assert not out.exists()


def test_schema_errors_are_located(tmp_path):
    data = {"odinc": 1, "vehicle": "odin",
            "bulb": {"preset": "pool_scale", "radius": 0.5},
            "camera": {"fov_deg": [200, 45], "range_m": [2, 1]},
            "legs": [{"kind": "top-pass", "standof_m": 0.4, "tilt_deg": "steep"}]}
    r = runner.invoke(app, ["check", str(_write(tmp_path, "bad", data))])
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert "bulb.radius: unknown key 'radius': did you mean 'radius_m'?" in r.output
    assert "legs[0].standof_m: unknown key 'standof_m': did you mean 'standoff_m'?" in r.output
    assert "camera.fov_deg[0]: 200 is out of range" in r.output
    assert "camera.range_m: range_m = [2.0, 1.0]: the minimum must be below the maximum" in r.output
    assert "legs[0].tilt_deg: must be 'auto' or a number in [0.0, 60.0], got 'steep'" in r.output
    data = {"odinc": 1, "vehicle": "odin", "bulb": "pool_scal", "legs": [{"kind": "front-arc"}]}
    r = runner.invoke(app, ["check", str(_write(tmp_path, "preset", data))])
    assert r.exit_code == 2 and "did you mean 'pool_scale'?" in r.output
    data = {"odinc": 1, "vehicle": "odin", "legs": [{"kind": "front-arc"}]}
    path = _write(tmp_path, "nobulb", data)
    r = runner.invoke(app, ["check", str(path)])
    assert r.exit_code == 2
    assert f"{path}:4:" in r.output and "legs[0].kind: a 'front-arc' leg is defined from the bulb" in r.output
    data = {"odinc": 1, "vehicle": "odin", "bulb": {"radius_m": 0.5, "length_m": 1, "nose_m": [0, 0, 0.2],
                                                    "heading_deg": 0}, "legs": [{"kind": "hold", "duration_s": 1}]}
    r = runner.invoke(app, ["check", str(_write(tmp_path, "dry", data))])
    assert r.exit_code == 2 and "must be under water" in r.output


# --- `odinc plan` and the plot --------------------------------------------------------------


def test_plan_command_json_and_text():
    path = str(BULB / "strategy3-concatenated.yaml")
    r = runner.invoke(app, ["plan", path, "--format", "json"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert [(leg["field"], leg["origin"], leg["kind"]) for leg in data["legs"]] == [
        ("legs[0]", "top-pass", "settle"), ("legs[0]", "top-pass", "translate"),
        ("legs[1]", "front-arc", "parallel")]
    assert data["legs"][1]["start"]["position_m"] == [0.0, 0.0, 1.5]
    assert data["legs"][1]["end"] == {"position_m": [-5.0, 0.0, 1.5], "attitude_deg": [0.0, -20.0, 0.0]}
    assert data["legs"][2]["end"]["position_m"] == [-5.0, 0.0, 4.0]
    assert [leg["t0_s"] for leg in data["legs"]] == [0.0, 5.0, 35.0]
    cov = data["coverage"]
    assert set(cov) >= {"fraction", "sampled_points", "spacing_m", "seen_area_m2", "surface_area_m2"}
    assert cov["seen_area_m2"] == pytest.approx(cov["fraction"] * cov["surface_area_m2"], rel=1e-6)
    assert data["clearance_min_m"] == pytest.approx(0.43, abs=1e-6)
    r = runner.invoke(app, ["plan", path])
    assert r.exit_code == 0
    lines = r.output.splitlines()
    assert lines[0].startswith("bulb-strategy3-concatenated: 3 legs, plan 41.2 s")
    assert "top-pass" in lines[7] and "end   (  -5.000    0.000   1.500) (   0.0  -20.0    0.0)" == lines[8].strip()
    assert max(len(line) for line in r.physical.output.splitlines()) <= 100
    assert lines[-1].startswith("coverage 43.8 % of 17.28 m²")
    r = runner.invoke(app, ["plan", str(PAPER / "example1-surge.yaml"), "--format", "json"])
    assert r.exit_code == 0 and "coverage" not in json.loads(r.output)


def test_compile_reports_coverage_in_plan_json_and_summary(tmp_path):
    r = runner.invoke(app, ["compile", str(BULB / "strategy2-top-pass.yaml"), "-o", str(tmp_path),
                            "--format", "json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)["missions"][0]
    plan = json.loads((tmp_path / "bulb-strategy2-top-pass.plan.json").read_text())
    assert plan["coverage"] == summary["coverage"] and plan["clearance_min_m"] == summary["clearance_min_m"]
    assert 0.0 < plan["coverage"]["fraction"] < 1.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bulb-strategy2-top-pass.manifest.json",
                                                          "bulb-strategy2-top-pass.plan.json",
                                                          "bulb-strategy2-top-pass.reference.csv",
                                                          "bulb-strategy2-top-pass.thrusters.csv",
                                                          "bulb-strategy2-top-pass.upload.csv"]


def test_coverage_plot_only_when_asked(tmp_path):
    mission = str(BULB / "strategy3-concatenated.yaml")
    png = tmp_path / "plots" / "s3.png"
    r = runner.invoke(app, ["compile", mission, "-o", str(tmp_path / "a"), "--coverage-plot", str(png)])
    assert r.exit_code == 0, r.output
    assert png.read_bytes()[:8] == PNG_SIGNATURE and png.stat().st_size > 10_000
    r = runner.invoke(app, ["plan", mission, "--coverage-plot", str(tmp_path / "p.png")])
    assert r.exit_code == 0 and (tmp_path / "p.png").read_bytes()[:8] == PNG_SIGNATURE
    assert not list((tmp_path / "a").glob("*.png"))
    r = runner.invoke(app, ["compile", str(PAPER / "example1-surge.yaml"), "-o", str(tmp_path / "b"),
                            "--coverage-plot", str(tmp_path / "none.png")])
    assert r.exit_code == 2 and "no 'bulb:' section" in r.output
    assert not (tmp_path / "b").exists() and not (tmp_path / "none.png").exists()
    r = runner.invoke(app, ["compile", mission, str(BULB / "strategy2-top-pass.yaml"), "-o", str(tmp_path / "c"),
                            "--coverage-plot", str(tmp_path / "two.png")])
    assert r.exit_code == 2 and "exactly one mission" in r.output and not (tmp_path / "c").exists()


def test_pool_bulb_preset_is_unchanged_by_the_schema():
    """``bulb: pool_scale`` resolves to odinc.model.bulb's preset exactly."""
    m = Mission.model_validate(_pool([{"kind": "hold", "duration_s": 1}]))
    a, b = m.bulb.resolved(), pool_scale_bulb()
    assert (a.radius_m, a.length_m, a.heading_rad) == (b.radius_m, b.length_m, b.heading_rad)
    np.testing.assert_array_equal(a.nose_m, b.nose_m)


def test_a_pass_above_the_least_depth_names_where_that_depth_comes_from(tmp_path):
    """A margin of 10 m makes the least depth ODIN's radius + 10 m = 10.32 m, below the
    pool bulb's top pass at 1.5 m: the refusal named bulb.min_depth_m, a key the file does
    not have, and said only "move the bulb deeper" (found by an attack). It now says the
    depth is the radius plus the margin, and that a smaller margin helps too."""
    path = tmp_path / "m.yaml"
    path.write_text("odinc: 1\nvehicle: odin\nstart:\n  position_m: [0, 0, 1.5]\nbulb:\n"
                    "  preset: pool_scale\n  clearance_margin_m: 10\nlegs:\n  - kind: top-pass\n",
                    encoding="utf-8")
    r = CliRunner().invoke(app, ["check", str(path)])
    assert r.exit_code == 2
    assert (f"shallower than bulb.min_depth_m = {ODIN_RADIUS_M + 10:g} m = ODIN's radius "
            f"{ODIN_RADIUS_M:g} m + bulb.clearance_margin_m 10 m") in r.stderr
    assert r.stderr.rstrip().endswith("move the bulb deeper or make bulb.clearance_margin_m smaller")
