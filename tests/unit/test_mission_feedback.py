"""odinc/mission/feedback.py: the mission's ``feedback:`` section (spec 6.3) validated on its
own: the loops' bounds and fields, the section's own checks (the position fix's rate, a
loop listed twice), the sampled PD loop's stability limit (stability_problem, against the
eigenvalues of its recursion), and the helpers that read a section: the axis's rigid mass
or inertia, the gains, the noise in SI, the measurement rate and the first problem of a
section for a vehicle (feedback_problem). The mission file's messages, located, are
tests/unit/test_cli_simulate.py's.

The made-up vehicle has a rigid mass of 100 kg and inertias of 2, 3 and 4 kg m², so that
the limits are round: at 2 Hz (T = 0.5 s) a depth loop needs kd < 2 m / T = 400 N s/m
and kd > kp T / 2 = kp / 4.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from odinc.mission.feedback import (
    DEFAULT_NOISE,
    DEFAULT_RATE_HZ,
    LOOP_NAMES,
    MAX_RATE_HZ,
    MIN_RATE_HZ,
    AngularLoopSpec,
    FeedbackSpec,
    LinearLoopSpec,
    feedback_problem,
    gains_of,
    loop_rate_hz,
    noise_of,
    rigid_inertia,
    stability_problem,
)
from odinc.mission.presets import ODIN

VEHICLE = {"mass_kg": 100.0, "inertia_kg_m2": (2.0, 3.0, 4.0)}


def errors(data) -> list[tuple[str, tuple, str]]:
    """(type, location, message) of each error of ``data`` as a ``feedback:`` section."""
    with pytest.raises(ValidationError) as info:
        FeedbackSpec.model_validate(data)
    return [(e["type"], e["loc"], e["msg"]) for e in info.value.errors()]


# --- the section's fields -------------------------------------------------------------------


def test_the_file_and_the_integrator_name_the_loops_alike():
    """The mission file's loop names (and their Literal) and the integrator's, in the order
    of its noise channels, are one list written in two layers that may not import each
    other (docs/design/layout.md): kept in step here."""
    from typing import get_args

    from odinc.integrate import feedback as integrate_feedback
    from odinc.mission.feedback import LoopName

    assert LOOP_NAMES == integrate_feedback.LOOP_NAMES
    assert get_args(LoopName) == LOOP_NAMES


def test_an_empty_section_has_no_loop_on_and_each_its_own_list():
    spec = FeedbackSpec.model_validate({})
    assert spec.loops == [] and spec.depth is None and spec.position is None
    assert FeedbackSpec().loops is not FeedbackSpec().loops


@pytest.mark.parametrize("data, where, kind", [
    ({"depth": {"kp_n_per_m": -1}}, ("depth", "kp_n_per_m"), "greater_than_equal"),
    ({"depth": {"kd_n_s_per_m": 1.5e5}}, ("depth", "kd_n_s_per_m"), "less_than_equal"),
    ({"yaw": {"kp_n_m_per_rad": 1.5e4}}, ("yaw", "kp_n_m_per_rad"), "less_than_equal"),
    ({"depth": {"kp_n_per_m": float("nan")}}, ("depth", "kp_n_per_m"), "finite_number"),
    ({"roll": {"kd_n_m_s_per_rad": float("inf")}}, ("roll", "kd_n_m_s_per_rad"), "finite_number"),
    ({"yaw": {"rate_hz": 0}}, ("yaw", "rate_hz"), "greater_than_equal"),
    ({"yaw": {"rate_hz": 20.5}}, ("yaw", "rate_hz"), "less_than_equal"),
    ({"pitch": {"noise_deg": 90.5}}, ("pitch", "noise_deg"), "less_than_equal"),
    ({"pitch": {"rate_noise_deg_s": 361}}, ("pitch", "rate_noise_deg_s"), "less_than_equal"),
    ({"position": {"noise_m": 10.5, "rate_hz": 1}}, ("position", "noise_m"), "less_than_equal"),
    ({"depth": {"rate_noise_m_s": -0.1}}, ("depth", "rate_noise_m_s"), "greater_than_equal"),
    ({"depth": {"kp_n_per_m": True}}, ("depth", "kp_n_per_m"), "float_type"),
    ({"yaw": {"kp_n_m_per_rad": "6"}}, ("yaw", "kp_n_m_per_rad"), "float_type"),
    ({"depth": {"kp_n_m_per_rad": 1}}, ("depth", "kp_n_m_per_rad"), "extra_forbidden"),
    ({"yaw": {"noise_m": 0.1}}, ("yaw", "noise_m"), "extra_forbidden"),
    ({"heading": {}}, ("heading",), "extra_forbidden"),
    ({"loops": ["compass"]}, ("loops", 0), "literal_error"),
    ({"loops": list(LOOP_NAMES) + ["depth"]}, ("loops",), "too_long"),
])
def test_each_bad_number_or_key_is_refused_where_it_is(data, where, kind):
    """Gains 0..1e5 (linear) and 0..1e4 (angular), rates 1/60..20 Hz, noise 0..10 m (and
    m/s), 0..90° and 0..360°/s; finite numbers, not booleans or text; a loop's own keys
    only (degrees for the attitude loops, metres for depth and position); at most the five
    loops, by name."""
    ((got_kind, got_where, _),) = errors(data)
    assert (got_kind, got_where) == (kind, where)


@pytest.mark.parametrize("loop, field, low, high", [
    ("depth", "kp_n_per_m", 0.0, 1e5), ("yaw", "kd_n_m_s_per_rad", 0.0, 1e4),
    ("roll", "rate_hz", MIN_RATE_HZ, MAX_RATE_HZ), ("depth", "noise_m", 0.0, 10.0),
    ("pitch", "noise_deg", 0.0, 90.0), ("yaw", "rate_noise_deg_s", 0.0, 360.0),
])
def test_the_bounds_themselves_are_accepted(loop, field, low, high):
    for value in (low, high):
        spec = FeedbackSpec.model_validate({loop: {field: value}})
        assert getattr(getattr(spec, loop), field) == value
    assert (MIN_RATE_HZ, MAX_RATE_HZ) == (1 / 60, 20.0)


def test_the_position_loop_needs_its_fixs_rate_given():
    """ODIN has no horizontal fix, so no default rate: the loop on without
    feedback.position.rate_hz is refused (located at ``loops``), with it accepted; a
    position section without a rate is fine while the loop is off."""
    message = ("the position loop needs its fix's rate: give feedback.position.rate_hz (Hz; "
               "ODIN has no horizontal fix, so there is no default)")
    assert errors({"loops": ["position"]}) == [("position_fix_rate", (), message)]
    assert errors({"loops": ["depth", "position"], "position": {"noise_m": 0.2}}) == [
        ("position_fix_rate", (), message)]
    with pytest.raises(ValidationError) as info:
        FeedbackSpec.model_validate({"loops": ["position"]})
    assert info.value.errors()[0]["ctx"]["at"] == ("loops",)
    spec = FeedbackSpec.model_validate({"loops": ["position"], "position": {"rate_hz": 1}})
    assert spec.loops == ["position"] and spec.position.rate_hz == 1.0
    assert FeedbackSpec.model_validate({"position": {"noise_m": 0.2}}).position.rate_hz is None


def test_a_loop_listed_twice_is_refused_naming_the_list():
    assert errors({"loops": ["depth", "yaw", "depth"]}) == [
        ("repeated_loop", (), "a loop is listed twice: depth, yaw, depth")]
    assert FeedbackSpec.model_validate({"loops": list(LOOP_NAMES),
                                        "position": {"rate_hz": 1}}).loops == list(LOOP_NAMES)


# --- stability_problem ----------------------------------------------------------------------


def test_the_stability_limits_are_kd_below_2m_over_t_and_above_kp_t_over_2():
    """m = 100 kg at 2 Hz: kd T < 2 m is kd < 400 N s/m, and kp T / 2 < kd is kd > kp / 4;
    each edge itself is unstable (Jury's conditions are strict); kp = 0 with kd = 0 holds
    nothing but grows nothing either (idle_loop_problem refuses it for a loop that is on)."""
    assert stability_problem(100.0, 399.0, 2.0, 100.0) is None
    assert stability_problem(100.0, 400.0, 2.0, 100.0) == (
        "kd = 400 with a measurement every 0.5 s makes the sampled loop unstable: kd must stay "
        "below 2 m / T = 400 (m = 100, the axis's rigid mass or inertia)")
    assert stability_problem(100.0, 26.0, 2.0, 100.0) is None
    assert stability_problem(100.0, 25.0, 2.0, 100.0) == (
        "kp = 100 needs kd above kp T / 2 = 25 (T = 0.5 s) for the sampled loop to be stable")
    assert stability_problem(0.0, 0.0, 2.0, 100.0) is None
    assert stability_problem(0.0, 399.0, 2.0, 100.0) is None
    # Both limits broken: the kd ceiling is reported.
    assert stability_problem(1e5, 500.0, 2.0, 100.0).startswith("kd = 500 ")


def spectral_radius(kp: float, kd: float, rate_hz: float, m: float) -> float:
    """Oracle: the largest |λ| of the sampled loop's recursion on (x, v), held u = −kp x −
    kd v over T: x⁺ = x + T v + T² u / 2m, v⁺ = v + T u / m."""
    t = 1.0 / rate_hz
    a = np.array([[1.0 - kp * t**2 / (2 * m), t - kd * t**2 / (2 * m)],
                  [-kp * t / m, 1.0 - kd * t / m]])
    return float(np.max(np.abs(np.linalg.eigvals(a))))


@settings(max_examples=60, deadline=None)
@given(st.floats(1e-3, 6.0), st.floats(0.0, 3.0), st.floats(MIN_RATE_HZ, MAX_RATE_HZ),
       st.floats(0.5, 500.0))
def test_stability_problem_agrees_with_the_recursions_eigenvalues(a, b, rate_hz, m):
    """Gains drawn as a = kp T² / m and b = kd T / m on both sides of the region a / 2 < b
    < 2: with kp > 0, no problem exactly when every eigenvalue lies inside the unit circle
    (away from the edge, where rounding decides)."""
    t = 1.0 / rate_hz
    kp, kd = a * m / t**2, b * m / t
    rho = spectral_radius(kp, kd, rate_hz, m)
    assume(abs(rho - 1.0) > 1e-6)
    assert (stability_problem(kp, kd, rate_hz, m) is None) == (rho < 1.0)


# --- reading a section ----------------------------------------------------------------------


def test_the_rigid_inertia_is_the_mass_for_depth_and_position_else_the_axis_inertia():
    assert [rigid_inertia(VEHICLE, name) for name in LOOP_NAMES] == [100.0, 2.0, 3.0, 4.0, 100.0]
    odin = dict(ODIN)
    assert rigid_inertia(odin, "pitch") == 5.29 and rigid_inertia(odin, "depth") == 123.8


def test_the_gains_and_the_noise_are_read_in_si():
    """Linear loops as given; attitude loops' noise from degrees to radians, gains per
    radian as given; what is left out stays None, and no section is (None, None)."""
    depth = LinearLoopSpec(kp_n_per_m=160, kd_n_s_per_m=280, noise_m=0.02)
    yaw = AngularLoopSpec(kp_n_m_per_rad=6.3, noise_deg=0.5, rate_noise_deg_s=0.25)
    assert gains_of(depth) == (160.0, 280.0) and gains_of(yaw) == (6.3, None)
    assert noise_of(depth, "depth") == (0.02, None)
    assert noise_of(yaw, "yaw") == pytest.approx((math.radians(0.5), math.radians(0.25)),
                                                 rel=1e-15)
    assert noise_of(AngularLoopSpec(), "roll") == (None, None)
    assert noise_of(None, "pitch") == (None, None)
    assert set(DEFAULT_NOISE) == set(LOOP_NAMES)


def test_a_loops_rate_is_its_own_else_the_default_and_none_for_position():
    spec = FeedbackSpec.model_validate({"yaw": {"rate_hz": 4}, "depth": {"noise_m": 0.02}})
    assert loop_rate_hz(spec, "yaw") == 4.0
    assert loop_rate_hz(spec, "depth") == DEFAULT_RATE_HZ["depth"] == 2.0  # no rate given
    assert loop_rate_hz(spec, "roll") == 2.0  # no section
    assert loop_rate_hz(None, "pitch") == 2.0
    assert loop_rate_hz(spec, "position") is None
    assert loop_rate_hz(FeedbackSpec.model_validate({"position": {"rate_hz": 0.5}}),
                        "position") == 0.5


UNSTABLE = ("kd = {} with a measurement every {} s makes the sampled loop unstable: kd must "
            "stay below 2 m / T = {} (m = {}, the axis's rigid mass or inertia)")
HALF = "give both gains or neither (only {} is given; neither: the provisional design)"


@pytest.mark.parametrize("section, problem", [
    ({}, None),
    ({"depth": {"kp_n_per_m": 100, "kd_n_s_per_m": 300}}, None),  # 25 < 300 < 400
    ({"depth": {"noise_m": 0.02}}, None),  # no gains: the provisional design
    ({"depth": {"kp_n_per_m": 100, "kd_n_s_per_m": 500}},
     (("depth",), UNSTABLE.format(500, 0.5, 400, 100))),
    # Its own rate: at 4 Hz, T = 0.25 s, 2 m / T = 800.
    ({"depth": {"kp_n_per_m": 100, "kd_n_s_per_m": 500, "rate_hz": 4}}, None),
    ({"yaw": {"kp_n_m_per_rad": 10, "kd_n_m_s_per_rad": 20}},  # 2 m / T = 16 with I_zz = 4
     (("yaw",), UNSTABLE.format(20, 0.5, 16, 4))),
    ({"roll": {"kp_n_m_per_rad": 10}}, (("roll",), HALF.format("kp"))),
    ({"pitch": {"kd_n_m_s_per_rad": 1}}, (("pitch",), HALF.format("kd"))),
    # No fix rate (the section's own check asks for one only when the loop is on).
    ({"position": {"kp_n_per_m": 1, "kd_n_s_per_m": 1e4}}, None),
    ({"position": {"kp_n_per_m": 1, "kd_n_s_per_m": 1e4, "rate_hz": 1}},
     (("position",), UNSTABLE.format(10000, 1, 200, 100))),
    # The first in LOOP_NAMES order (depth, roll, pitch, yaw, position), whatever the keys'.
    ({"pitch": {"kp_n_m_per_rad": 10}, "roll": {"kd_n_m_s_per_rad": 1}},
     (("roll",), HALF.format("kd"))),
])
def test_feedback_problem_names_the_first_loop_whose_given_gains_may_be_unstable(section,
                                                                                  problem):
    assert feedback_problem(FeedbackSpec.model_validate(section), VEHICLE) == problem


def test_the_least_rate_is_shown_as_a_value_that_is_allowed():
    """A loop's rate below 1/60 Hz: the message shows the bound to six digits, rounded up
    (it printed 0.016666666666666666, found by an attack), and that value is accepted."""
    from odinc.errors import MissionError
    from odinc.mission.load import parse_mission_text

    text = ("odinc: 1\nvehicle: odin\nfeedback:\n  loops: [depth]\n  depth: {rate_hz: %s}\n"
            "legs:\n  - {kind: hold, duration_s: 4}\n")
    with pytest.raises(MissionError) as info:
        parse_mission_text((text % "0.001").encode(), "f.yaml", "f")
    assert str(info.value) == ("f.yaml:5:20: feedback.depth.rate_hz: 0.001 is out of range: "
                               "must be >= 0.0166667")
    assert parse_mission_text((text % "0.0166667").encode(), "f.yaml", "f").mission.feedback.depth.rate_hz \
        == 0.0166667
