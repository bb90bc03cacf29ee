"""odinc/compiler/survey/size.py: what a geometric leg expands to, known before building it.

The oracle is the expansion itself: for the shipped missions, variants of every kind and
random ones, the lower bounds are at most the number of primitive legs and the duration
that plan_mission actually gives, and (where every attitude is known) equal to them to
1e-9; the station count is exactly the one the expansion uses. Refusals of missions over
the limits are taken before planning (plan_mission patched to fail shows it).
"""

from __future__ import annotations

import pytest
from conftest import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from odinc.compiler import pipeline
from odinc.compiler.build import leg_record, mission_record, survey_setup
from odinc.compiler.plan.planner import plan_mission
from odinc.compiler.survey.clearance import check_clearance
from odinc.compiler.survey.legs import BulbFrame, _auto_stations
from odinc.compiler.survey.size import (
    _running_bounds,
    auto_station_count,
    check_expansion_size,
    expansion_bound,
    expansion_size,
)
from odinc.errors import MissionError
from odinc.mission.load import load_mission
from odinc.mission.schema import Mission

START = {"position_m": [-6, 0, 1.5]}
VARIANTS = [
    [{"kind": "bulb-survey"}],
    [{"kind": "bulb-survey"}] * 3,
    [{"kind": "bulb-survey", "spacing_m": 0.7, "speed_m_s": 0.5, "turn_s": 1, "turn_rate_deg_s": 90}],
    [{"kind": "side-transects"}, {"kind": "side-transects", "sides": "port", "pitch_deg": -30}],
    [{"kind": "side-transects", "sides": "port", "spacing_m": 2.0, "transect_s": 40}],
    [{"kind": "side-transects", "sides": "starboard", "stations_m": [3, 5, 7], "pitch_deg": 20}],
    [{"kind": "side-transects", "first": "up", "stations_m": [0.3, 1, 5, 7]}, {"kind": "bulb-survey"}],
    [{"kind": "top-pass", "azimuth_deg": 40}, {"kind": "bottom-pass", "from_m": -0.5, "to_m": 6}],
    [{"kind": "front-arc"}, {"kind": "front-arc", "direction": "up", "pitch_deg": -10}],
    [{"kind": "top-pass", "azimuth_deg": 40}, {"kind": "front-arc", "pitch_deg": "keep"}, {"kind": "bottom-pass"}],
    [{"kind": "bottom-pass", "tilt_deg": 30}, {"kind": "front-arc", "direction": "up"}],
    [{"kind": "hold", "duration_s": 2}, {"kind": "settle", "attitude_deg": [0, 10, 0], "duration_s": 5},
     {"kind": "side-transects", "sides": "port"},
     {"kind": "translate", "frame": "earth", "delta_m": [-1, 0, 0.5], "duration_s": 9}, {"kind": "bulb-survey"}],
]
#: Left loose: the passes' attitudes (tilt_deg: auto), a body-frame leg before.
LOOSE = [
    [{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 5}, {"kind": "side-transects", "sides": "port"}],
    [{"kind": "top-pass", "azimuth_deg": 40, "tilt_deg": "auto"}, {"kind": "front-arc", "pitch_deg": "keep"}],
]


def _mission(legs, bulb="full_scale", **top) -> Mission:
    return Mission.model_validate({"odinc": 1, "vehicle": "odin", "bulb": bulb,
                                   "start": START, "legs": legs, **top})


def _bound_and_plan(mission: Mission):
    bound, plan = expansion_bound(mission_record(mission)), plan_mission(mission_record(mission))
    assert 1 <= bound.legs <= len(plan.legs)
    assert 0.0 <= bound.duration_s <= plan.duration_s
    return bound, plan


@pytest.mark.parametrize("legs", VARIANTS, ids=[str(v) for v in VARIANTS])
def test_the_bounds_are_what_the_expansion_gives_where_every_pose_is_known(legs):
    bound, plan = _bound_and_plan(_mission(legs))
    assert bound.legs == len(plan.legs)
    assert bound.duration_s == pytest.approx(plan.duration_s, rel=1e-8)


@pytest.mark.parametrize("legs", LOOSE, ids=[str(v) for v in LOOSE])
def test_the_bounds_are_lower_where_a_pose_is_unknown(legs):
    bound, plan = _bound_and_plan(_mission(legs))
    assert bound.duration_s > 0.5 * plan.duration_s  # not vacuous


@pytest.mark.parametrize("path", sorted((ROOT / "missions").rglob("*.yaml")), ids=lambda p: p.name)
def test_the_bounds_of_the_shipped_missions_are_at_most_their_plans(path):
    mission = load_mission(path).mission
    if mission.bulb is not None:
        _bound_and_plan(mission)


_SURVEY = st.fixed_dictionaries({
    "kind": st.just("bulb-survey"),
    "standoff_m": st.floats(0.3, 1.5), "side_standoff_m": st.floats(0.5, 2.0),
    "spacing_m": st.floats(0.3, 3.0), "speed_m_s": st.floats(0.1, 1.0),
    "turn_s": st.floats(0.5, 10.0), "turn_rate_deg_s": st.floats(2.0, 90.0),
    "ahead_m": st.floats(0.0, 2.0), "tilt_deg": st.floats(0.0, 40.0)})
_SIDES = st.fixed_dictionaries({
    "kind": st.just("side-transects"), "sides": st.sampled_from(["both", "port", "starboard"]),
    "standoff_m": st.floats(0.5, 2.0), "spacing_m": st.floats(0.3, 3.0),
    "first": st.sampled_from(["down", "up"]), "pitch_deg": st.floats(-40.0, 40.0),
    "speed_m_s": st.floats(0.1, 1.0), "turn_s": st.floats(0.5, 10.0)})
_PRIMITIVE = st.sampled_from([
    {"kind": "translate", "delta_m": [-1, 0.5, 0], "duration_s": 5},
    {"kind": "translate", "frame": "earth", "delta_m": [-1, 0.5, 0.2], "duration_s": 5},
    {"kind": "hold", "duration_s": 3}, {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 4}])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(legs=st.lists(st.one_of(_SURVEY, _SIDES, _PRIMITIVE), min_size=1, max_size=3),
       start=st.tuples(st.floats(-8.0, -5.0), st.floats(-2.0, 2.0), st.floats(1.0, 3.0)),
       yaw=st.floats(-180.0, 180.0), pitch=st.sampled_from([0.0, 15.0]))
def test_random_missions_are_never_bounded_above_their_plans(legs, start, yaw, pitch):
    mission = Mission.model_validate({
        "odinc": 1, "vehicle": "odin", "bulb": "pool_scale", "legs": legs,
        "start": {"position_m": list(start), "attitude_deg": [0, pitch, yaw]}})
    try:
        plan = plan_mission(mission_record(mission))
    except MissionError:
        return  # a design the bulb does not allow: refused by the expansion itself
    bound = expansion_bound(mission_record(mission))
    assert bound.legs <= len(plan.legs)
    assert bound.duration_s <= plan.duration_s
    try:
        check_clearance(survey_setup(mission), plan)
    except MissionError:
        return
    check_expansion_size(mission_record(mission))  # clear on the plan: never refused before it,
    assert all(size.collision is None for _, _, size, _, _ in _running_bounds(mission_record(mission)))  # at any size


@pytest.mark.parametrize("standoff_m, spacing_m", [(1.0, None), (0.43, None), (1.0, 0.5), (2.0, 3.0), (1.0, 100.0)])
def test_the_station_count_is_the_expansions(standoff_m, spacing_m):
    f = BulbFrame(survey_setup(_mission([{"kind": "front-arc"}])))
    assert auto_station_count(f, standoff_m, spacing_m) == len(_auto_stations(f, (), standoff_m, spacing_m))


def test_a_spacing_of_a_millimetre_is_counted_not_placed():
    """The schema's floor (1 mm, issue #25) gives tens of thousands of transects on the
    full-scale bulb's sides: counted in closed form, never placed one by one."""
    f = BulbFrame(survey_setup(_mission([{"kind": "front-arc"}])))
    leg = leg_record(_mission([{"kind": "side-transects", "spacing_m": 0.001}]).legs[0])
    assert expansion_size(leg, f).legs > 10**4


def test_the_shipped_full_survey_passes_and_a_thousand_are_refused_before_expanding():
    """The full survey (89 legs, 1093 s) passes the check; 1000 of them are refused by
    the bounds at the 71st (1093 s, then 1135 s each with the transit back to the top)."""
    full = load_mission(ROOT / "missions" / "bulb" / "full-survey.yaml").mission
    check_expansion_size(mission_record(full))
    many = full.model_copy(update={"legs": list(full.legs) * 1000})
    with pytest.raises(MissionError, match=r"last at least 80\d\d\d(\.\d)? s by legs\[70\], 87\d+(\.\d)? s "
                       "with the schedule's ramps") as info:
        check_expansion_size(mission_record(many))
    assert info.value.problems[0].path == ("legs",)


def test_a_pass_of_given_duration_is_counted_once():
    """The pass's duration_s is its own; the bound once counted it twice (600 s + 600 s at
    1000 Hz: 1.2 million samples, a valid mission refused)."""
    mission = _mission([{"kind": "bottom-pass", "from_m": -0.5, "to_m": 6, "duration_s": 600}],
                       discretise={"sample_rate_hz": 1000})
    check_expansion_size(mission_record(mission))
    _bound_and_plan(mission)


def _no_planning(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("planning was reached")

    monkeypatch.setattr(pipeline, "plan_mission", refuse)


@pytest.mark.parametrize("legs, top, where, text", [
    # twelve surveys (1080 legs): the transit back to the top of each after the first runs
    # through the bulb (found by the clearance check after planning; 7.2 s for 71 of them)
    ([{"kind": "bulb-survey"}] * 12, {}, ("legs", 1),
     (r"bulb-survey: on its straight transit from \(9.530, 1.976, 0.420\) to \(-3.000, -1.976, "
      r"0.420\) m, ODIN's hull would overlap the bulb by 0.240 m \(its centre at \(3.265, 0.000, "
      r"0.420\) m\); allowed: a gap of at least bulb.clearance_margin_m = 0.1 m")),
    # 72 surveys: 81 714 s planned, 87 546 s with the ramps (impulse); was refused after planning
    ([{"kind": "bulb-survey"}] * 72, {"discretise": {"method": "impulse"}}, ("legs",),
     r"last at least \d+(\.\d+)? s by legs\[71\]"),
    # one survey at 1000 Hz: 1093 s and 81 s of ramps, 1 174 077 samples (was: bound 770 s)
    ([{"kind": "bulb-survey"}], {"discretise": {"sample_rate_hz": 1000}}, ("discretise", "sample_rate_hz"),
     r"1000 Hz over at least 1092.08 s by legs\[0\] and at least 81 s of ramps"),
    # side transects 2 cm apart: 22 000 s, at 50 Hz 1.2 million samples
    ([{"kind": "side-transects", "spacing_m": 0.02}], {"discretise": {"sample_rate_hz": 50}},
     ("discretise", "sample_rate_hz"), r"50 Hz over at least"),
])
def test_over_the_limits_is_refused_before_planning(monkeypatch, legs, top, where, text):
    _no_planning(monkeypatch)
    with pytest.raises(MissionError, match=text) as info:
        pipeline.compile_mission(_mission(legs, **top))
    assert info.value.problems[0].path == where


def test_a_transit_into_the_ship_is_a_collision_before_planning():
    """The pre-planning check measures the ship as the plan's does: a straight transit from
    (0, 3, 2.75) to (3, 3, 2.75) m beside the pool cylinder ends 2 m aft of the hull plane
    at x = 1 m, a gap of −2 − 0.32 m to the ship's hull; the bulb is 2.5 m away (a review
    found the transit judged against the bulb alone)."""
    import numpy as np

    from odinc.compiler.survey.size import _collision, _collision_problem

    f = BulbFrame(survey_setup(_mission([{"kind": "hold", "duration_s": 1}], bulb="pool_scale")))
    worst = _collision(f, [(np.array([0.0, 3.0, 2.75]), np.array([3.0, 3.0, 2.75]))])
    assert worst is not None and worst[0] == pytest.approx(-2.32, abs=1e-9) and worst[4]
    assert "would overlap the ship's hull by 2.320 m" in _collision_problem(
        ("legs", 0), "bulb-survey", f, worst).message


def test_a_small_mission_through_the_bulb_is_left_to_the_plans_check():
    """Two surveys (179 legs): the plan's clearance check names the transit and its time."""
    mission = _mission([{"kind": "bulb-survey"}] * 2)
    check_expansion_size(mission_record(mission))
    with pytest.raises(MissionError, match=r"bulb-survey/top/transit: at plan time t = 1128.34 s ODIN's "
                       "hull overlaps the bulb by 0.240 m"):
        check_clearance(survey_setup(mission), plan_mission(mission_record(mission)))


def test_between_the_bound_and_the_plan_planning_stops_at_the_leg():
    """A body-frame translate before the survey leaves its first transit unknown (bounded
    lower than planned); at 860 Hz the bound passes and planning refuses, naming where."""
    mission = _mission([{"kind": "translate", "delta_m": [0.5, 0, 0], "duration_s": 1}, {"kind": "bulb-survey"}],
                       discretise={"sample_rate_hz": 860})
    check_expansion_size(mission_record(mission))
    with pytest.raises(MissionError, match=r"860 Hz over at least [\d.]+ s by legs\[1\]") as info:
        plan_mission(mission_record(mission))
    assert info.value.problems[0].path == ("discretise", "sample_rate_hz")
    assert expansion_bound(mission_record(mission)).duration_s < plan_mission(mission_record(mission.model_copy(
        update={"discretise": mission.discretise.model_copy(update={"sample_rate_hz": 10.0})}))).duration_s
