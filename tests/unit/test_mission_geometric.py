"""odinc/mission/geometric.py (named test_mission_geometric: odinc/compiler/survey/ has a
geometric.py too): the models of the geometric (bulb survey) legs, their keys, ranges,
defaults and the checks between keys.

How they are expanded is the compiler's (tests/unit/test_survey_legs.py); how a kind is
looked up is odinc.mission.legs' (tests/system/test_schema.py).
"""

from __future__ import annotations

import math

import pytest
from conftest import leg_errors
from pydantic import TypeAdapter

from odinc.mission.geometric import (
    BulbSurveyLeg,
    FrontArcLeg,
    PassLeg,
    SideTransectsLeg,
    _number_or,
    _SurveyLeg,
)
from odinc.mission.legs import Leg

LEG = TypeAdapter(Leg)




def test_number_or_word_takes_the_word_or_a_finite_number_in_its_range():
    check = _number_or("keep", -60.0, 60.0)
    assert check("keep") == "keep" and check(-60.0) == -60.0 and check(60) == 60 and check(0.5) == 0.5
    for bad, shown in (("Keep", "'Keep'"), (True, "true"), (60.001, "60.001"), (math.nan, "nan"),
                       (-math.inf, "-inf"), (None, "null"), ([1], "a list of 1")):
        with pytest.raises(Exception) as info:
            check(bad)
        assert info.value.type == "number_or_word"
        assert str(info.value) == f"must be 'keep' or a number in [-60.0, 60.0], got {shown}"

    class EqualToAnything:  # as a numpy array compared with a string is, element by element
        def __eq__(self, other):
            return True

        __hash__ = None

    with pytest.raises(Exception, match="must be 'keep' or a number"):
        check(EqualToAnything())


@pytest.mark.parametrize("kind, model", [("front-arc", FrontArcLeg), ("top-pass", PassLeg),
                                         ("bottom-pass", PassLeg), ("side-transects", SideTransectsLeg),
                                         ("bulb-survey", BulbSurveyLeg)])
def test_every_key_has_a_default_from_the_pool_experiments(kind, model):
    """A geometric leg needs only its kind; what its primitive legs are flown at is shared
    (0.25 m/s, 5 s turns, 10 deg/s)."""
    leg = LEG.validate_python({"kind": kind})
    assert type(leg) is model and isinstance(leg, _SurveyLeg) and leg.kind == kind
    assert (leg.speed_m_s, leg.turn_s, leg.turn_rate_deg_s, leg.profile) == (0.25, 5.0, 10.0, None)


def test_the_defaults_of_each_kind():
    arc = LEG.validate_python({"kind": "front-arc"})
    assert (arc.standoff_m, arc.ahead_m, arc.surge_m, arc.direction, arc.pitch_deg, arc.duration_s) == (
        0.43, 0.5, 0.5, "down", "keep", None)
    top = LEG.validate_python({"kind": "top-pass"})
    assert (top.standoff_m, top.azimuth_deg, top.tilt_deg, top.from_m, top.to_m) == (0.43, 0.0, 20.0, None, None)
    side = LEG.validate_python({"kind": "side-transects"})
    assert (side.standoff_m, side.sides, side.stations_m, side.spacing_m, side.first, side.pitch_deg) == (
        1.0, "both", None, None, "down", 0.0)
    survey = LEG.validate_python({"kind": "bulb-survey"})
    assert (survey.standoff_m, survey.side_standoff_m, survey.tilt_deg, survey.spacing_m) == (0.43, 1.0, 20.0, None)


def test_pitch_keep_and_tilt_auto_are_words_or_numbers():
    assert LEG.validate_python({"kind": "front-arc", "pitch_deg": -30}).pitch_deg == -30.0
    assert LEG.validate_python({"kind": "top-pass", "tilt_deg": "auto"}).tilt_deg == "auto"
    assert LEG.validate_python({"kind": "bulb-survey", "tilt_deg": 60}).tilt_deg == 60.0
    (err,) = leg_errors({"kind": "bottom-pass", "tilt_deg": -1})
    assert (err["type"], err["loc"], err["msg"]) == (
        "number_or_word", ("tilt_deg",), "must be 'auto' or a number in [0.0, 60.0], got -1")


def test_a_pass_must_move_a_centimetre_along_the_bulb():
    """from_m and to_m closer than 0.01 m are one station; 0.01 m apart (in either order)
    is a pass, and so is a pass given one end or none."""
    (err,) = leg_errors({"kind": "top-pass", "from_m": 1, "to_m": 1.005})
    assert err["type"] == "pass_span" and err["msg"] == (
        "from_m = 1.0 and to_m = 1.005 are the same station: a pass must move at least 0.01 m along the bulb")
    assert LEG.validate_python({"kind": "top-pass", "from_m": 1.0, "to_m": 1.0 - 0.0101}).to_m == pytest.approx(0.9899)
    assert LEG.validate_python({"kind": "bottom-pass", "from_m": 2.0}).to_m is None


def test_side_transects_take_stations_or_a_spacing_not_both():
    (err,) = leg_errors({"kind": "side-transects", "stations_m": [1.0], "spacing_m": 0.5})
    assert err["type"] == "stations_or_spacing" and err["msg"] == (
        "give stations_m or spacing_m, not both: spacing_m places stations automatically")
    assert LEG.validate_python({"kind": "side-transects", "stations_m": [0, 1.5]}).stations_m == [0.0, 1.5]
    assert [e["type"] for e in leg_errors({"kind": "side-transects", "stations_m": []})] == ["too_short"]
    assert [e["type"] for e in leg_errors({"kind": "side-transects", "stations_m": [0.0] * 201})] == ["too_long"]


@pytest.mark.parametrize("key, low, high", [
    ("standoff_m", 0.001, 100.0), ("speed_m_s", 0.001, 2.0), ("turn_s", 0.01, 600.0),
    ("turn_rate_deg_s", 0.1, 90.0), ("ahead_m", 0.0, 100.0),
])
def test_the_ranges_of_the_shared_keys(key, low, high):
    """Each floor is limits' (1 mm, 1 mm/s, 10 ms, 0.1 deg/s): a gap of 5e-324 m never
    reaches the expansion."""
    assert getattr(LEG.validate_python({"kind": "front-arc", key: low}), key) == low
    assert getattr(LEG.validate_python({"kind": "front-arc", key: high}), key) == high
    for value, kind in ((low - max(low, 1e-3) * 1e-3, "greater_than_equal"), (high * 1.001, "less_than_equal")):
        assert [e["type"] for e in leg_errors({"kind": "front-arc", key: value})] == [kind], value
