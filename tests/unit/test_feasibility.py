"""odinc.compiler.thrusts.feasibility: the wrenches the working thrusters cannot produce
(lost degrees of freedom) and the thrusts that leave their ranges (saturation), as errors
located at the legs that ask for them.

Oracles: the hand derivation of odin8's spans (tests/unit/test_capability.py's docstring:
H1 + H2 failed leaves N = 0.4√2 X, V1 + V2 K = −0.2√2 Z, H2 + H4 X = −Y), the schedule's
own plateau times, and the thrust summary's counts.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import mission

from odinc.compiler.build import mission_record, thruster_layout, vehicle_model
from odinc.compiler.pipeline import compile_mission
from odinc.compiler.plan.planner import plan_mission
from odinc.compiler.schedule.plateaus import discretise
from odinc.compiler.thrusts.feasibility import (
    MAX_LEGS_NAMED,
    _leg_at,
    check_reachable,
    lost_headline,
    lost_needs,
    reach_constraints,
    saturation_error,
)
from odinc.errors import InfeasibleError
from odinc.model.thrusters import odin8_layout


def _plan_and_schedule(m):
    """The plan and the Eq. 18 schedule of a validated mission, not checked."""
    plan = plan_mission(mission_record(m))
    d = m.discretise
    return plan, discretise(vehicle_model(m), plan, d.ramp_s, d.ramp_mode)


def _weak_units(limit_n: float) -> list[dict]:
    """odin8's thrusters written out as ``units`` with the range ±limit_n, N."""
    layout = odin8_layout()
    curve = {"voltage_v": [-5, 5], "thrust_n": [-limit_n, limit_n]}
    return [{"name": name, "position_m": layout.position_m[:, i].tolist(),
             "direction": layout.direction[:, i].tolist(), "curve": curve}
            for i, name in enumerate(layout.names)]


# --------------------------------------------------------------------------------------
# Lost degrees of freedom
# --------------------------------------------------------------------------------------


def test_rank_lost_vertical_bank_and_the_constraint_text():
    layout = odin8_layout().with_failed(["V1", "V2", "V3", "V4"])
    assert reach_constraints(layout) == ["Z = 0", "K = 0", "M = 0"]
    assert reach_constraints(odin8_layout()) == []
    assert reach_constraints(odin8_layout().with_failed(["H1", "H3"])) == ["X = Y"]
    # ODIN's 1.3 N net buoyancy needs Z even to hold still
    m = mission([{"kind": "hold", "duration_s": 5}],
                thrusters={"preset": "odin8", "failed": ["V1", "V2", "V3", "V4"]})
    with pytest.raises(InfeasibleError, match=r"Z = 0, K = 0, M = 0") as info:
        compile_mission(m)
    assert "needs Z up to 1.3 N" in str(info.value.details[0])
    # with restoring ignored a level surge needs none of them
    ok = compile_mission(mission([{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 10}],
                                 restoring="ignore",
                                 thrusters={"preset": "odin8", "failed": ["V1", "V2", "V3", "V4"]}))
    assert ok.layout.rank == 3 and np.all(ok.thrusts.thrust_n[4:] == 0.0)


# A coefficient's product is marked: "X = 1.77 N" read as newtons (found by an attack).
@pytest.mark.parametrize("failed, expected", [
    (("H1", "H2"), ["X = 1.77·N"]),  # N = 0.4√2 X: X = N / 0.566
    (("H2", "H4"), ["X = −Y"]),
    (("V1", "V2"), ["Z = −3.54·K"]),  # K = −0.2√2 Z: Z = −K / 0.283
    (("H1", "H2", "H3"), ["X = 1.77·N", "Y = 1.77·N"]),  # H4 alone: (s, s, 0.4) in (X, Y, N)
])
def test_constraints_in_reduced_row_echelon_form(failed, expected):
    assert reach_constraints(odin8_layout().with_failed(failed)) == expected


def test_lost_headline_and_needs():
    """The components below REACH_TOLERANCE (1 µN) and those not lost are not named; the
    peak is over the wrenches given."""
    layout = odin8_layout().with_failed(["H1", "H3"])
    assert lost_headline(layout) == (
        "thrusters: with H1, H3 failed, the working thrusters have rank 5 of 6 and cannot produce "
        "X (surge), Y (sway) on their own: every wrench they make has X = Y")
    wrench = np.array([[9.981, -2.0], [0.3, 0.0], [5.0, 5.0], [1.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    assert lost_needs(layout, wrench) == "X up to 9.98 N, Y up to 0.3 N"
    wrench[1] = 1e-7
    assert lost_needs(layout, wrench) == "X up to 9.98 N"
    assert lost_headline(odin8_layout().with_failed(["V1", "V2", "V3", "V4"])).endswith(
        "cannot produce Z (heave), K (roll), M (pitch) on their own: every wrench they make has "
        "Z = 0, K = 0, M = 0")


def test_check_reachable_names_each_leg_and_its_plateaus():
    """H1 + H3 failed: a diagonal (X = Y) and a yaw can be flown, a surge and a sway cannot;
    each refused leg is named at its field path with the first and last of its
    unreachable plateaus (the schedule's own times, 2 decimals). With every thruster
    working nothing is refused, whatever the thrust."""
    legs = [{"kind": "translate", "name": "diagonal", "delta_m": [1, 1, 0], "duration_s": 10},
            {"kind": "translate", "name": "surge", "delta_m": [1, 0, 0], "duration_s": 10},
            {"kind": "rotate", "name": "turn", "axis": "yaw", "angle_deg": 90, "duration_s": 10},
            {"kind": "translate", "name": "sway", "delta_m": [0, 100, 0], "duration_s": 10}]
    m = mission(legs, thrusters={"preset": "odin8", "failed": ["H1", "H3"]})
    plan, schedule = _plan_and_schedule(m)
    with pytest.raises(InfeasibleError) as info:
        check_reachable(thruster_layout(m), plan, schedule)
    assert str(info.value) == lost_headline(thruster_layout(m)) + "; 2 legs need more:"
    surge, sway = info.value.details
    assert (surge.path, sway.path) == (("legs", 1), ("legs", 3))
    spans = schedule.plateau_times_s[[p.leg_index == 1 for p in schedule.plateaus]]
    assert surge.message.startswith(f"surge (legs[1]): at t = {spans[0, 0]:.2f}–{spans[-1, 1]:.2f} s "
                                    "it needs X up to ")
    assert sway.message.startswith("sway (legs[3]): at t = ") and "Y up to" in sway.message
    assert check_reachable(odin8_layout(), plan, schedule) is None
    one = mission(legs[1:2], thrusters={"preset": "odin8", "failed": ["H1", "H3"]})
    with pytest.raises(InfeasibleError, match=r"X = Y; 1 leg needs more:$"):
        check_reachable(thruster_layout(one), *_plan_and_schedule(one))


# --------------------------------------------------------------------------------------
# Saturation
# --------------------------------------------------------------------------------------


def test_a_schedule_time_belongs_to_the_plateau_held_or_ramped_into():
    """Hold then surge: the ramp into a plateau is its leg's from its first instant, the
    final ramp the last plateau's; before the first ramp's end it is the first leg's."""
    m = mission([{"kind": "hold", "duration_s": 4},
                 {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 6}])
    plan, schedule = _plan_and_schedule(m)
    starts = schedule.plateau_times_s[:, 0] - schedule.ramp_s
    legs = [p.leg_index for p in schedule.plateaus]
    assert legs[0] == 0 and legs[-1] == 1
    t = np.concatenate([[0.0], starts + 1e-6, starts[1:], schedule.plateau_times_s.mean(axis=1),
                        [schedule.t_s[-1]]])
    expected = [0] + legs + legs[1:] + legs + [1]
    assert _leg_at(plan, schedule, t).tolist() == expected


def _holds(**top):
    """MAX_LEGS_NAMED + 1 holds of 2 s named h0, h1, ..."""
    return mission([{"kind": "hold", "name": f"h{i}", "duration_s": 2} for i in range(MAX_LEGS_NAMED + 1)],
                   **top)


def test_saturation_error_one_line_per_thruster_and_run():
    """Vertical thrusters of ±0.2 N cannot hold ODIN's 1.3 N net buoyancy (0.325 N each):
    V1..V4 saturate from the first ramp to the last, one run each over the four holds,
    three of them named and the last counted; the headline's counts are the summary's."""
    c = compile_mission(_holds(thrusters={"units": _weak_units(0.2)}))
    s = c.thrust_summary
    error = saturation_error(s, c.plan, c.schedule)
    assert str(error).startswith(
        f"saturation: 4 thrusters (V1, V2, V3, V4) leave their thrust ranges at "
        f"{s.saturated_sample_count} of {s.sample_count} samples under 'pinv' allocation; nothing "
        "written: make the legs below longer")
    assert [d.message.split()[0] for d in error.details] == ["V1", "V2", "V3", "V4"]
    names = ", ".join(f"h{i} (legs[{i}])" for i in range(MAX_LEGS_NAMED))
    for d in error.details:
        assert f" in {names}, 1 more leg: requested " in d.message
        assert "peak 0.3 N" in d.message and d.message.endswith("; available -0.2 to 0.2 N")
        assert d.path in {leg.path for leg in c.plan.legs}
    bounded = compile_mission(mission([{"kind": "hold", "duration_s": 1}],
                                      thrusters={"units": _weak_units(0.2), "allocation": "bounded"}))
    assert "cannot realise the wrench within their thrust ranges (requested: the minimum-norm" in str(
        saturation_error(bounded.thrust_summary, bounded.plan, bounded.schedule))
    healthy = compile_mission(_holds())
    assert saturation_error(healthy.thrust_summary, healthy.plan, healthy.schedule) is None


def test_one_saturating_thruster_is_said_in_the_singular():
    """A hold asks each vertical thruster for a quarter of ODIN's 1.3 N of net buoyancy
    (0.325 N under pinv); with V1 alone limited to ±0.2 N it alone saturates, and the line
    reads "1 thruster (V1) leaves its thrust range" ("leave their thrust ranges" before;
    found by an attack)."""
    units = _weak_units(100.0)
    units[[u["name"] for u in units].index("V1")]["curve"] = {"voltage_v": [-5, 5],
                                                              "thrust_n": [-0.2, 0.2]}
    c = compile_mission(mission([{"kind": "hold", "duration_s": 1}], thrusters={"units": units}))
    error = saturation_error(c.thrust_summary, c.plan, c.schedule)
    assert error is not None
    assert str(error).startswith("saturation: 1 thruster (V1) leaves its thrust range at ")
