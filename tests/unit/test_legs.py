"""odinc/compiler/legs.py and odinc/compiler/build.py's mission_record: the records of a
mission's legs hold what the pydantic models hold, and compare, key and dump as they did."""

from __future__ import annotations

from dataclasses import fields, replace

from conftest import mission

from odinc.compiler.build import leg_record, mission_record
from odinc.compiler.legs import (
    MOTION_LEG_RECORDS,
    SURVEY_LEG_KINDS,
    RotateLeg,
    TranslateLeg,
    leg_json,
    leg_key,
)
from odinc.compiler.survey.geometric import GEOMETRIC_RECORDS
from odinc.mission import legs as mission_legs

EVERY_KIND = [
    {"kind": "translate", "name": "surge", "delta_m": [2, 0, 0.5], "frame": "earth", "duration_s": 12},
    {"kind": "rotate", "axis": [0, 3, 4], "angle_deg": -30, "duration_s": "auto", "profile": "quintic"},
    {"kind": "twist", "linear_m": [1, 0, 0], "angular_deg": [0, 0, 45], "duration_s": 9},
    {"kind": "hold", "duration_s": 2},
    {"kind": "settle", "attitude_deg": [0, 10, 0], "duration_s": 5},
    {"kind": "parallel", "legs": [{"kind": "translate", "delta_m": [0, 0, 1], "duration_s": 4},
                                  {"kind": "sequence", "legs": [{"kind": "hold", "duration_s": 1}]}]},
    {"kind": "front-arc", "pitch_deg": "keep"},
    {"kind": "top-pass", "tilt_deg": "auto", "from_m": 3},
    {"kind": "bottom-pass", "azimuth_deg": 10},
    {"kind": "side-transects", "stations_m": [1, 2.5], "sides": "port"},
    {"kind": "bulb-survey", "spacing_m": 0.7},
]


def test_every_kind_of_the_format_has_a_record():
    assert set(MOTION_LEG_RECORDS) == set(mission_legs.MOTION_LEG_MODELS)
    assert SURVEY_LEG_KINDS == mission_legs.SURVEY_LEG_KINDS == tuple(GEOMETRIC_RECORDS)


def test_a_record_holds_its_models_keys_and_values():
    m = mission(EVERY_KIND, bulb="pool_scale")
    spec = mission_record(m)
    for model, rec in zip(m.legs, spec.legs, strict=True):
        names = [f.name for f in fields(rec)]
        assert set(names) == set(type(model).model_fields), model.kind
        for name in names:
            value = getattr(model, name)
            if name == "legs":
                assert [leg_record(x) for x in value] == list(getattr(rec, name))
            else:  # the same values, lists as tuples (and -0.0 as -0.0: repr, not ==)
                assert repr(tuple(value) if isinstance(value, list) else value) == repr(getattr(rec, name))
        assert rec.least_duration_s() == model.least_duration_s()
    assert spec.legs[1].axis == (0.0, 0.6, 0.8) == spec.legs[1].axis_vector
    assert spec.start_position_m == m.start.position_m and spec.profile == m.profile
    assert spec.discretise.method == "impulse" and spec.margin == m.thrusters.margin
    assert spec.survey is not None and spec.survey_problem is None


def test_the_dump_is_the_models():
    """plan.json's replacement legs: name and kind first, None left out, members nested."""
    m = mission(EVERY_KIND[:6])
    for model, rec in zip(m.legs, mission_record(m).legs, strict=True):
        expected = model.model_dump(mode="json", exclude_none=True, warnings=False)  # 'auto': a str
        assert leg_json(rec) == expected
        assert list(leg_json(rec)) == list(expected)


def test_records_compare_by_value_and_key_without_their_name():
    a = TranslateLeg(kind="translate", name="a", delta_m=(1.0, 0.0, 0.0), frame="body",
                     duration_s=5.0, profile=None)
    assert a == replace(a) and a is not replace(a) and hash(a) == hash(replace(a))
    assert a != replace(a, name="b") and leg_key(a) == leg_key(replace(a, name="b"))
    assert leg_key(a) != leg_key(replace(a, delta_m=(1.0, -0.0, 0.0)))  # as repr tells them apart
    assert leg_key(a) != leg_key(replace(a, duration_s=5.000001))
    r = RotateLeg(kind="rotate", name=None, axis="yaw", angle_deg=90.0, duration_s="auto", profile=None)
    assert r.axis_vector == (0.0, 0.0, 1.0) and r.least_duration_s() == 0.25
