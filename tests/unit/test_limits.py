"""odinc/mission/limits.py: the format's limits with no pydantic, and the walks over legs
that the schema and the compiler share.

The functions read a leg's keys only (a model of the file or the compiler's record of it):
here the legs are plain namespaces with those keys, and the expectations are worked out
in each test from the limits' definitions.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from odinc.mission.limits import (
    AUTO,
    AXES,
    MAX_DURATION_S,
    MAX_SAMPLES,
    MAX_SPEED_M_S,
    MAX_TURN_RATE_DEG_S,
    MIN_DURATION_S,
    auto_legs,
    least_duration_s,
    leg_duration_s,
    leg_rates,
    ramps_lower_bound_s,
    serial_leg_count,
    size_problem,
    unit_axis,
)


def leg(kind, **keys):
    return SimpleNamespace(kind=kind, **keys)


def test_axes_are_the_body_unit_vectors_and_a_given_axis_is_made_unit():
    assert AXES == {"roll": (1.0, 0.0, 0.0), "pitch": (0.0, 1.0, 0.0), "yaw": (0.0, 0.0, 1.0)}
    assert unit_axis((0, 3, 4)) == (0.0, 0.6, 0.8)
    assert unit_axis((0.0, 0.0, -2.5)) == (0.0, 0.0, -1.0)
    axis = unit_axis((1e-3, 2e-3, -2e-3))
    assert math.isclose(math.hypot(*axis), 1.0, rel_tol=1e-15) and axis[0] == pytest.approx(1 / 3)


def test_the_mean_rates_each_kind_bounds():
    """A translate's length (m), a rotate's angle (deg, either sign), a twist's linear and
    angular amounts, against MAX_SPEED_M_S and MAX_TURN_RATE_DEG_S; other kinds: none."""
    assert leg_rates(leg("translate", delta_m=(3.0, 0.0, -4.0))) == (("delta_m", 5.0, "m", MAX_SPEED_M_S),)
    assert leg_rates(leg("rotate", angle_deg=-720.0)) == (("angle_deg", 720.0, "deg", MAX_TURN_RATE_DEG_S),)
    assert leg_rates(leg("twist", linear_m=(0.0, 6.0, 8.0), angular_deg=(0.0, 30.0, 40.0))) == (
        ("linear_m", 10.0, "m", MAX_SPEED_M_S), ("angular_deg", 50.0, "deg", MAX_TURN_RATE_DEG_S))
    for kind in ("hold", "settle", "sequence", "parallel", "front-arc"):
        assert leg_rates(leg(kind)) == ()


def test_the_least_duration_is_the_floor_or_the_slowest_rate():
    """100 m at 10 m/s at most: 10 s; 720 deg at 360 deg/s: 2 s; a twist of 1 m and 3600
    deg: 10 s by its angle; 1 mm: the 10 ms floor (1 mm / 10 m/s = 0.1 ms is below it)."""
    assert least_duration_s(leg("translate", delta_m=(100.0, 0.0, 0.0))) == 10.0
    assert least_duration_s(leg("rotate", angle_deg=720.0)) == 2.0
    assert least_duration_s(leg("twist", linear_m=(1.0, 0.0, 0.0), angular_deg=(0.0, 0.0, 3600.0))) == 10.0
    assert least_duration_s(leg("translate", delta_m=(0.001, 0.0, 0.0))) == MIN_DURATION_S
    assert least_duration_s(leg("hold")) == MIN_DURATION_S


def test_the_ramps_a_schedule_of_n_plateaus_adds_at_least():
    """``insert``: a ramp before each plateau and one to zero after the last, (n + 1) r;
    ``centred``: one ramp in all."""
    insert = SimpleNamespace(ramp_mode="insert", ramp_s=0.9)
    centred = SimpleNamespace(ramp_mode="centred", ramp_s=0.9)
    assert ramps_lower_bound_s(1, insert) == pytest.approx(1.8)
    assert ramps_lower_bound_s(4, insert) == pytest.approx(4.5)
    assert ramps_lower_bound_s(4, centred) == 0.9 == ramps_lower_bound_s(1, centred)


class TestSizeProblem:
    """One day for the legs with their ramps, MAX_SAMPLES thruster samples over them."""

    def test_at_the_limits_there_is_none(self):
        assert size_problem(MAX_DURATION_S, 10.0) is None
        assert size_problem(MAX_DURATION_S - 2.0, 10.0, ramps_s=2.0) is None
        assert size_problem(1000.0, 1000.0) is None  # exactly MAX_SAMPLES samples
        assert size_problem(999.5, 1000.0, ramps_s=0.5) is None

    def test_over_one_day(self):
        """The ramps count: 86 399 s of legs and 2 s of ramps are over the day."""
        tail = "; a mission may last at most 86400 s (one day): split it into several missions"
        assert size_problem(86399.0, 10.0, ramps_s=2.0) == (
            ("legs",), "the legs last 86399 s in all, 86401 s with the schedule's ramps" + tail)
        assert size_problem(86400.5, 10.0) == (("legs",), "the legs last 86400.5 s in all" + tail)
        assert size_problem(86401.0, 10.0, planned=True, least_by="legs[3]") == (
            ("legs",), "the expanded legs last at least 86401 s by legs[3]" + tail)

    def test_over_the_samples(self):
        """2000 s at 1000 Hz are 2e6 samples, twice MAX_SAMPLES: at most 500 Hz; with 1.8 s of
        ramps 2 001 800 samples, at most 1e6 / 2001.8 s = 499.55 Hz."""
        head, tail = "1000 Hz over ", "; at most 1000000 are allowed: lower sample_rate_hz to at most "
        assert MAX_SAMPLES == 1_000_000
        assert size_problem(2000.0, 1000.0, ramps_s=1.8) == (("discretise", "sample_rate_hz"), (
            head + "the mission's 2000 s and at least 1.8 s of ramps is 2001800 thruster samples"
            + tail + "499.55 Hz"))
        assert size_problem(2000.0, 1000.0, planned=True) == (("discretise", "sample_rate_hz"), (
            head + "the planned 2000 s is 2000000 thruster samples" + tail + "500 Hz"))
        assert size_problem(2000.0, 1000.0, least_by="legs[2]", ramps_s=1.0) == (("discretise", "sample_rate_hz"), (
            head + "at least 2000 s by legs[2] and at least 1 s of ramps is 2001000 thruster samples"
            + tail + "499.75 Hz"))

    def test_one_day_is_checked_before_the_samples(self):
        assert size_problem(90000.0, 1000.0)[0] == ("legs",)


SEQUENCE = leg("sequence", legs=[
    leg("translate", duration_s=AUTO),
    leg("parallel", legs=[leg("rotate", duration_s=4.0), leg("translate", duration_s=AUTO),
                          leg("sequence", legs=[leg("hold", duration_s=1.5), leg("hold", duration_s=2.0)])]),
    leg("hold", duration_s=3.0),
])
LEGS = [leg("hold", duration_s=1.0), SEQUENCE, leg("twist", duration_s=AUTO), leg("front-arc")]


def test_auto_legs_in_file_order_with_their_field_paths():
    found = list(auto_legs(LEGS))
    assert [path for path, _ in found] == [
        ("legs", 1, "legs", 0), ("legs", 1, "legs", 1, "legs", 1), ("legs", 2)]
    assert found[0][1] is SEQUENCE.legs[0] and found[2][1] is LEGS[2]
    assert list(auto_legs(SEQUENCE.legs, ("x",))) == [
        (("x", 0), SEQUENCE.legs[0]), (("x", 1, "legs", 1), SEQUENCE.legs[1].legs[1])]


def test_a_legs_planned_duration():
    """A sequence adds its members, a parallel lasts its longest; ``auto`` and a geometric
    leg (no duration until planned) count 0: the parallel above lasts max(4, 0, 1.5 + 2) =
    4 s, the sequence 0 + 4 + 3 = 7 s."""
    assert leg_duration_s(SEQUENCE.legs[1]) == 4.0
    assert leg_duration_s(SEQUENCE) == 7.0
    assert leg_duration_s(leg("hold", duration_s=2)) == 2
    assert leg_duration_s(leg("front-arc")) == 0.0 and leg_duration_s(leg("twist", duration_s=AUTO)) == 0.0
    assert sum(leg_duration_s(x) for x in LEGS) == 8.0


def test_the_fewest_plateaus_a_leg_gives():
    """A sequence adds, a parallel gives as many as its largest member, any other leg one:
    the parallel above max(1, 1, 2) = 2, the sequence 1 + 2 + 1 = 4."""
    assert serial_leg_count(SEQUENCE.legs[1]) == 2
    assert serial_leg_count(SEQUENCE) == 4
    assert sum(serial_leg_count(x) for x in LEGS) == 7
