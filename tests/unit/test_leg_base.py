"""odinc/mission/leg_base.py: the base of every leg model, its optional name and the check
of the mean rates a kind bounds (the rates and their limits are odinc/mission/limits.py's)."""

from __future__ import annotations

import math

import pytest
from conftest import SECOND, leg_errors
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import TypeAdapter
from pydantic_core import PydanticCustomError

from odinc.mission.leg_base import _check_rate
from odinc.mission.legs import Leg
from odinc.mission.limits import MAX_SPEED_M_S, MIN_DURATION_S, least_duration_s

LEG = TypeAdapter(Leg)




def test_a_rate_over_its_limit_says_how_long_the_leg_must_last():
    """100 m in 4 s is 25 m/s on average; at 10 m/s at most the leg needs 10 s. The error
    names the key it is about (``at``), where the message is placed."""
    with pytest.raises(PydanticCustomError) as info:
        _check_rate(("delta_m", 100.0, "m", 10.0), 4.0)
    assert info.value.type == "too_fast"
    assert info.value.message() == ("100 m in 4 s is 25 m/s on average; at most 10 m/s is physically "
                                    "sensible: make duration_s at least 10 s")
    assert info.value.context["at"] == ("delta_m",)
    _check_rate(("delta_m", 100.0, "m", 10.0), 10.0)  # at the limit: allowed


def test_every_rate_of_a_leg_is_checked_and_the_first_over_refuses():
    """A twist's linear amount and its angle: 1 m in 1 s is fine, 720 deg in 1 s is not."""
    (err,) = leg_errors({"kind": "twist", "linear_m": [1, 0, 0], "angular_deg": [0, 0, 720], "duration_s": 1})
    assert err["type"] == "too_fast" and err["ctx"]["at"] == ("angular_deg",)
    assert err["msg"].startswith("720 deg in 1 s is 720 deg/s on average; at most 360 deg/s")


def test_auto_and_legs_without_rates_are_not_checked_here():
    """``auto`` starts its search at least_duration_s (the pipeline checks what it
    chooses); a hold has no rate to bound."""
    fast = LEG.validate_python({"kind": "translate", "delta_m": [9000, 0, 0], "duration_s": "auto"})
    assert fast.duration_s == "auto" and fast.least_duration_s() == 900.0
    assert LEG.validate_python({"kind": "hold", "duration_s": MIN_DURATION_S}).least_duration_s() == MIN_DURATION_S


def test_a_leg_may_be_named_in_at_most_64_characters():
    assert LEG.validate_python({"kind": "hold", "duration_s": 1}).name is None
    assert LEG.validate_python({"kind": "hold", "name": "x" * 64, "duration_s": 1}).name == "x" * 64
    assert [e["type"] for e in leg_errors({"kind": "hold", "name": "x" * 65, "duration_s": 1})] == ["string_too_long"]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-200.0, 200.0), min_size=3, max_size=3).filter(lambda d: max(map(abs, d)) > 1e-3))
def test_a_translate_at_its_least_duration_is_valid_and_a_shorter_one_is_not(delta):
    """The model's least_duration_s is limits' (the longer of the floor and length / 10 m/s),
    and it is the boundary of the rate check: valid at it, refused 1 % below it where the
    rate (not the floor) sets it."""
    data = {"kind": "translate", "delta_m": delta}
    least = least_duration_s(LEG.validate_python({**data, "duration_s": "auto"}))
    model = LEG.validate_python({**data, "duration_s": least})
    assert model.least_duration_s() == least
    assert least == pytest.approx(max(MIN_DURATION_S, math.dist(delta, (0, 0, 0)) / MAX_SPEED_M_S),
                                  rel=0, abs=1e-12 * SECOND)
    if least > MIN_DURATION_S / 0.99:
        assert [e["type"] for e in leg_errors({**data, "duration_s": 0.99 * least})] == ["too_fast"]
