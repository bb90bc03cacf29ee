"""odinc.compiler.survey.geometric: the records of a bulb survey's geometric legs, made by
odinc.compiler.build.leg_record and expanded by odinc.compiler.survey.legs.

The oracle is the mission format's own models (odinc.mission.legs.leg_model): a record
holds exactly the keys of its kind's model, the shared keys (how fast the primitive legs
are flown) first, and the file's values, strings such as ``keep`` and ``auto`` included.
"""

from __future__ import annotations

from dataclasses import fields

import pytest
from conftest import mission

from odinc.compiler.build import mission_record
from odinc.compiler.survey.geometric import GEOMETRIC_RECORDS, PassLeg
from odinc.mission.legs import SURVEY_LEG_KINDS, leg_model

SHARED = ("kind", "name", "speed_m_s", "turn_s", "turn_rate_deg_s", "profile")


@pytest.mark.parametrize("kind", SURVEY_LEG_KINDS)
def test_a_record_has_its_models_keys_shared_ones_first(kind):
    names = tuple(f.name for f in fields(GEOMETRIC_RECORDS[kind]))
    assert names[: len(SHARED)] == SHARED
    assert set(names) == set(leg_model(kind).model_fields) and len(names) == len(set(names))


def test_both_passes_share_one_record_and_keep_the_words_of_the_file():
    """``top-pass`` and ``bottom-pass`` differ by their kind only; ``tilt_deg: auto`` and
    ``pitch_deg: keep`` stay the words the expansion reads; equal legs compare equal."""
    assert GEOMETRIC_RECORDS["top-pass"] is GEOMETRIC_RECORDS["bottom-pass"] is PassLeg
    legs = [{"kind": "top-pass", "tilt_deg": "auto", "from_m": 4.5}, {"kind": "front-arc", "pitch_deg": "keep"},
            {"kind": "bottom-pass", "tilt_deg": "auto", "from_m": 4.5}, {"kind": "top-pass", "tilt_deg": "auto",
                                                                        "from_m": 4.5}]
    top, arc, bottom, again = mission_record(mission(legs, bulb="pool_scale")).legs
    assert (top.tilt_deg, arc.pitch_deg, top.from_m) == ("auto", "keep", 4.5)
    assert type(top) is type(bottom) is PassLeg and bottom.kind == "bottom-pass"
    assert top == again and top != bottom and hash(top) == hash(again)
