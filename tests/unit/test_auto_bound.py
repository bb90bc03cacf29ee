"""The closed-form lower bound of an ``auto`` translate's duration (issue #13,
odinc.compiler.auto.bound): never above the duration the solver chooses, close to it, and
used to refuse before solving any leg a mission its auto legs take over a size limit."""

from __future__ import annotations

import re

import pytest
from conftest import mission
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.compiler.auto import duration as auto_duration
from odinc.compiler.auto.bound import translate_lower_bound_s
from odinc.compiler.build import mission_record, thruster_layout, vehicle_model
from odinc.compiler.plan.planner import plan_mission
from odinc.errors import MissionError
from odinc.mission.limits import MAX_SAMPLES


def bounds_and_chosen(m):
    """(bound, ChosenDuration) of every auto leg of ``m``, each solved on its own."""
    model, layout = vehicle_model(m), thruster_layout(m)
    m = mission_record(m)
    autos = list(auto_duration.auto_legs(m.legs))
    least = {path: leg.least_duration_s() for path, leg in autos}
    starts = {leg.path: leg for leg in plan_mission(auto_duration.with_durations(m, least)).legs}
    box = auto_duration._shrunk(layout, m.margin)
    out = []
    for path, leg in autos:
        bound = translate_lower_bound_s(leg, starts[path].start_rotation, m.profile, model, layout, box,
                                        m.allocation, m.margin)
        out.append((bound, auto_duration._shortest_duration(m, model, layout, box, leg, starts[path])))
    return out


coordinate = st.one_of(st.just(0.0), st.floats(-6.0, 6.0).filter(lambda x: abs(x) > 0.05))


@settings(max_examples=6, deadline=None)
@given(delta=st.tuples(coordinate, coordinate, coordinate).filter(lambda d: max(map(abs, d)) > 0.05),
       frame=st.sampled_from(["body", "earth"]), profile=st.sampled_from(["cubic", "quintic"]),
       attitude=st.tuples(st.floats(-25, 25), st.floats(-25, 25), st.floats(-180, 180)),
       margin=st.sampled_from([0.0, 0.1, 0.4]), restoring=st.sampled_from(["compensate", "ignore"]))
def test_the_bound_is_below_the_chosen_duration_and_close_to_it(delta, frame, profile, attitude,
                                                                 margin, restoring):
    """bound ≤ chosen always. Under ``pinv`` the bound is the exact criterion on the first
    (or last) plateau, whose interval is known to one scan step (1/1024 of the leg):
    within 0.5 % of the chosen duration (which is rounded up by up to 0.1 %) when the
    thrusters limit it (0.998–0.9996 of it on 650 random legs)."""
    m = mission([{"kind": "translate", "delta_m": list(delta), "frame": frame, "profile": profile,
                  "duration_s": "auto"}], start={"attitude_deg": list(attitude)}, restoring=restoring,
                thrusters={"preset": "odin8", "margin": margin})
    ((bound, chosen),) = bounds_and_chosen(m)
    assert bound <= chosen.duration_s
    if chosen.limited_by == "thrusters":
        assert bound >= 0.995 * chosen.duration_s


def test_under_bounded_allocation_the_bound_is_a_relaxation_below_the_chosen_duration():
    """``bounded``: the support function of the reachable wrenches in a few directions
    (a necessary condition only): below the chosen duration, within 20 % of it here."""
    legs = [{"kind": "translate", "delta_m": [1, 2, -1], "duration_s": "auto"}]
    ((bound, chosen),) = bounds_and_chosen(mission(legs, thrusters={"preset": "odin8", "allocation": "bounded"}))
    assert 0.8 * chosen.duration_s < bound <= chosen.duration_s


def test_rotations_and_twists_are_bounded_by_their_least_duration():
    legs = [{"kind": "rotate", "axis": "yaw", "angle_deg": 180, "duration_s": "auto"},
            {"kind": "twist", "linear_m": [2, 0, 0.5], "angular_deg": [0, 0, 45], "duration_s": "auto"},
            {"kind": "translate", "delta_m": [0, 3, 0], "duration_s": "auto"}]
    (rot, rc), (twist, tc), (move, mc) = bounds_and_chosen(mission(legs))
    assert rot == 0.5 and twist == mission(legs).legs[1].least_duration_s()  # 180°: 360°/s at most
    assert rot <= rc.duration_s and twist <= tc.duration_s and 0.99 * mc.duration_s < move <= mc.duration_s


def test_distinct_auto_legs_over_the_sample_limit_are_refused_before_any_is_solved(monkeypatch):
    """900 s of hold and 40 distinct 'auto' surges of about ±2 m (about 4.3 s each, 0.2 s
    at their least) at 1000 Hz: their bounds alone take the mission over the sample
    limit, so it is refused at the leg where their running sum crosses it, without solving
    any (was: each leg solved in turn, ~30 ms each, 4.8 s for the 400-leg bench case)."""

    def solve(*args, **kwargs):
        raise AssertionError("a leg was solved")

    monkeypatch.setattr(auto_duration, "_shortest_duration", solve)
    legs = [{"kind": "hold", "duration_s": 900}] + [
        {"kind": "translate", "delta_m": [(-1) ** i * (2 + 0.001 * i), 0, 0], "duration_s": "auto"}
        for i in range(40)]
    m = mission(legs, discretise={"sample_rate_hz": 1000})
    with pytest.raises(MissionError, match=r"1000 Hz over at least [\d.]+ s by legs\[(\d+)\]\.duration_s") as info:
        auto_duration.resolve_auto_durations(mission_record(m), vehicle_model(m), thruster_layout(m))
    assert info.value.problems[0].path == ("discretise", "sample_rate_hz")
    assert 5 < int(re.search(r"by legs\[(\d+)\]", str(info.value)).group(1)) < 30


def test_a_mission_just_under_the_limit_with_its_auto_durations_is_not_refused():
    """The bounds are summed before solving: a mission whose chosen durations leave it
    10 ms of samples under the limit still compiles its auto durations (the bounds, below
    the chosen durations, cannot refuse it), and 10 ms over it is refused."""
    moves = [{"kind": "translate", "delta_m": [(-1) ** i * (1 + 0.5 * i), 0.3 * i, 0], "duration_s": "auto"}
             for i in range(3)]
    probe = mission([{"kind": "hold", "duration_s": 1}] + moves, discretise={"sample_rate_hz": 1000})
    _, chosen = auto_duration.resolve_auto_durations(mission_record(probe), vehicle_model(probe), thruster_layout(probe))
    ramps_s = auto_duration.ramps_lower_bound_s(4, probe.discretise)
    room_s = MAX_SAMPLES / 1000 - ramps_s - sum(c.duration_s for c in chosen)
    for hold_s, refused in ((room_s - 0.01, False), (room_s + 0.01, True)):
        m = mission([{"kind": "hold", "duration_s": hold_s}] + moves, discretise={"sample_rate_hz": 1000})
        if refused:
            with pytest.raises(MissionError, match=r"thruster samples; at most 1000000"):
                auto_duration.resolve_auto_durations(mission_record(m), vehicle_model(m), thruster_layout(m))
        else:
            _, again = auto_duration.resolve_auto_durations(mission_record(m), vehicle_model(m), thruster_layout(m))
            assert [c.duration_s for c in again] == [c.duration_s for c in chosen]
