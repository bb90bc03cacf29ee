"""odinc/report/survey.py (named test_report_survey: odinc/compiler/survey/ is a package of
its own): plan.json's ``survey`` entry, its one-line summary, the origin of a planned leg.

The mission is the pool bulb's top pass start: ODIN at (0, 0, 1.5) m, 1.25 m above the
bulb's axis (z = 2.75 m, radius 0.5 m), settles to a 20° pitch and backs away 4 m: its
closest approach is at the start, where the clearance is 2.75 − 1.5 − 0.5 − 0.32 (ODIN's
radius) = 0.43 m.
"""

from __future__ import annotations

import math

import pytest
from conftest import MM, SECOND, mission

from odinc.compiler.pipeline import compile_mission
from odinc.report.survey import coverage_line, origin_kind, survey_json, survey_summary_text


@pytest.fixture(scope="module")
def compiled():
    return compile_mission(mission(
        [{"kind": "settle", "attitude_deg": [0, -20, 0], "duration_s": 4},
         {"kind": "translate", "delta_m": [-4, 0, 0], "duration_s": 12}],
        bulb="pool_scale", start={"position_m": [0, 0, 1.5]}))


def test_the_clearance_is_the_closest_approach_located_in_its_leg(compiled):
    data = survey_json(compiled.survey, compiled.plan)
    gap = data["clearance"]
    assert gap["min_m"] == data["clearance_min_m"] == pytest.approx(0.43, abs=1 * MM)
    assert gap["t_s"] == pytest.approx(0.0, abs=1e-9 * SECOND) and gap["leg"] == 0
    assert (gap["field"], gap["label"]) == ("legs[0]", "settle (legs[0])")
    assert gap["position_m"] == pytest.approx([0.0, 0.0, 1.5], abs=1e-9 * MM)
    assert (gap["margin_m"], gap["vehicle_radius_m"]) == (0.1, 0.32)


def test_the_coverage_entry_describes_the_samples_and_the_camera(compiled):
    """The planned path is sampled every 0.1 s over the plan's 16 s: 161 poses; the
    fraction is the seen area over the bulb's; the camera's angles are in degrees."""
    cov = survey_json(compiled.survey, compiled.plan)["coverage"]
    report = compiled.survey
    assert (cov["poses"], cov["pose_step_s"]) == (161, 0.1)
    assert cov["sampled_points"] == report.samples.count and cov["spacing_m"] == 0.05
    assert cov["fraction"] == pytest.approx(cov["seen_area_m2"] / cov["surface_area_m2"], rel=1e-8)
    assert 0.0 < cov["fraction"] < 1.0
    assert cov["camera"]["fov_deg"] == pytest.approx([math.degrees(x) for x in report.setup.camera.fov_rad])
    assert cov["camera"]["fov_deg"] == [60.0, 45.0] and cov["camera"]["range_m"] == [0.2, 3.0]


def test_the_summary_line_is_the_entry_in_words(compiled):
    data = survey_json(compiled.survey, compiled.plan)
    assert survey_summary_text(compiled.survey, compiled.plan) == coverage_line(data)
    made_up = {"coverage": {"fraction": 0.12345, "surface_area_m2": 17.2787596, "sampled_points": 6968,
                            "spacing_m": 0.05, "poses": 161},
               "clearance": {"min_m": 0.4304, "t_s": 12.345, "label": "settle (legs[0])", "margin_m": 0.1}}
    assert coverage_line(made_up) == (
        "coverage 12.3 % of 17.28 m² (6968 samples at 0.05 m, 161 poses); clearance min 0.430 m "
        "at t = 12.35 s in settle (legs[0]) (margin 0.1 m)")


def test_a_planned_leg_comes_from_the_mission_leg_at_its_path():
    """The kind of the mission's leg at a field path: a member of a group is its own
    kind; a geometric leg's children carry its path, so its kind."""
    m = mission([{"kind": "hold", "duration_s": 1},
                 {"kind": "sequence", "legs": [{"kind": "hold", "duration_s": 1},
                                               {"kind": "rotate", "axis": "yaw", "angle_deg": 10, "duration_s": 2}]},
                 {"kind": "top-pass"}], bulb="pool_scale", start={"position_m": [-6, 0, 1.5]})
    assert origin_kind(m, ("legs", 0)) == "hold"
    assert origin_kind(m, ("legs", 1)) == "sequence"
    assert origin_kind(m, ("legs", 1, "legs", 1)) == "rotate"
    assert origin_kind(m, ("legs", 2)) == "top-pass"
