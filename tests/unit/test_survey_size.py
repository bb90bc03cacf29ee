"""odinc/compiler/survey_size.py: what a geometric leg expands to, known before building it.

The oracle is the expansion itself: for each geometric leg (the shipped surveys and
variants of every kind), the lower bounds are at most the number of primitive legs and
the duration that plan_mission actually gives, and the station count is exactly the one
the expansion uses.
"""

from __future__ import annotations

import pytest
from conftest import ROOT, SECOND

from odinc.compiler.planning import plan_mission
from odinc.compiler.survey_legs import BulbFrame, _auto_stations, survey_setup
from odinc.compiler.survey_size import auto_station_count, check_expansion_size, expansion_size
from odinc.errors import MissionError
from odinc.spec.load import load_mission
from odinc.spec.schema import Mission

START = {"position_m": [-6, 0, 1.5]}
VARIANTS = [
    {"kind": "bulb-survey"},
    {"kind": "bulb-survey", "spacing_m": 0.7, "speed_m_s": 0.5},
    {"kind": "side-transects"},
    {"kind": "side-transects", "sides": "port", "spacing_m": 2.0, "transect_s": 40},
    {"kind": "side-transects", "sides": "starboard", "stations_m": [3, 5, 7]},
    {"kind": "top-pass", "azimuth_deg": 40},
    {"kind": "bottom-pass", "from_m": -0.5, "to_m": 6},
    {"kind": "front-arc"},
]


def _mission(leg) -> Mission:
    return Mission.model_validate({"odinc": 1, "vehicle": "odin", "bulb": "full_scale",
                                   "start": START, "legs": [leg]})


@pytest.mark.parametrize("leg", VARIANTS, ids=[str(v) for v in VARIANTS])
def test_the_bounds_are_at_most_what_the_expansion_gives(leg):
    mission = _mission(leg)
    f = BulbFrame(survey_setup(mission))
    size = expansion_size(mission.legs[0], f)
    plan = plan_mission(mission)
    assert 1 <= size.legs <= len(plan.legs)
    assert 0.0 <= size.duration_s <= plan.duration_s + 1e-9 * SECOND
    if leg["kind"] in ("bulb-survey", "side-transects") and "stations_m" not in leg:  # not vacuous
        assert size.duration_s > 0.5 * plan.duration_s


@pytest.mark.parametrize("standoff_m, spacing_m", [(1.0, None), (0.43, None), (1.0, 0.5), (2.0, 3.0), (1.0, 100.0)])
def test_the_station_count_is_the_expansions(standoff_m, spacing_m):
    f = BulbFrame(survey_setup(_mission({"kind": "front-arc"})))
    assert auto_station_count(f, standoff_m, spacing_m) == len(_auto_stations(f, (), standoff_m, spacing_m))


def test_the_shipped_full_survey_passes_and_a_thousand_are_refused_before_expanding():
    """The full survey (89 legs, 1093 s) passes the check; 1000 of them are refused by
    the bound on their duration (770.6 s each at the least), before any leg is built."""
    full = load_mission(ROOT / "missions" / "bulb" / "full-survey.yaml").mission
    check_expansion_size(full)
    many = full.model_copy(update={"legs": list(full.legs) * 1000})
    with pytest.raises(MissionError, match=r"would last at least 770640 s in all") as info:
        check_expansion_size(many)
    assert info.value.problems[0].path == ("legs",)
