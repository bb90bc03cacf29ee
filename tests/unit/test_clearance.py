"""odinc.compiler.survey.clearance: the gap between ODIN's hull and the bulb along the
planned path, the start and poses ahead of the hull plane, the sampled poses and the
coverage plot's unrolled surface.

The bulb is the pool one (odinc.model.bulb.pool_scale_bulb): radius r = 0.5 m, cylinder
L = 5 m, nose centre (−4, 0, 2.75) m, pointing along −x; so the tip is at x = −4.5 m, the
top at depth 2.25 m, and the hull plane is x = 1 m (a point is x − 1 m aft of it). ODIN's
radius R is 0.32 m, the default margin 0.1 m. Tolerances in mm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import MM, mission

from odinc.compiler.build import mission_record, survey_setup
from odinc.compiler.pipeline import compile_mission
from odinc.compiler.plan.flows import Plan
from odinc.compiler.plan.planner import plan_mission
from odinc.compiler.survey.clearance import (
    CLEARANCE_STEP_M,
    aft_of_hull_m,
    check_clearance,
    sample_poses,
    start_problems,
    survey_report,
    unrolled_surface,
)
from odinc.errors import MissionError
from odinc.model.bulb import SurfaceSamples

HULL_PLANE = "(through (1.000, 0.000, 2.750) m, facing (-1.000, 0.000, 0.000))"


def _pool(legs, start=(0, 0, 1.5), **top):
    """A mission around the pool bulb from ``start`` (m), the Eq. 18 schedule."""
    return mission(legs, bulb="pool_scale", start={"position_m": list(start)}, **top)


def _planned(legs, start=(0, 0, 1.5)):
    """(survey setup, plan) of a pool mission."""
    m = _pool(legs, start)
    return survey_setup(m), plan_mission(mission_record(m))


HOLD = [{"kind": "hold", "duration_s": 1}]


def test_clearance_overlap_closed_form():
    """Diving 1 m from 1.5 m depth above the pool cylinder (top at 2.25 m) ends with the
    centre 0.25 m inside: an overlap of 0.25 + 0.32 = 0.57 m at t = 10 s."""
    with pytest.raises(Exception) as info:
        compile_mission(_pool([{"kind": "translate", "name": "dive", "delta_m": [0, 0, 1], "duration_s": 10}]))
    (problem,) = info.value.problems
    assert problem.path == ("legs", 0)
    assert "dive: at plan time t = 10.00 s ODIN's hull overlaps the bulb by 0.570 m" in problem.message
    assert "0.250 m inside the bulb" in problem.message




def test_aft_of_the_hull_plane_is_x_minus_one_metre():
    setup, _ = _planned(HOLD)
    points = np.array([[-4.5, 0.0, 1.0, 2.5], [0.0, 3.0, -1.0, 0.0], [2.75, 0.0, 9.0, 2.75]])
    np.testing.assert_allclose(aft_of_hull_m(setup.bulb, points), points[0] - 1.0, atol=1e-12)


@pytest.mark.parametrize("start, message", [
    ((0, 0, 1.5), None),  # 0.75 m above the top: a gap of 0.43 m
    ((2, 0, 1.5), (f"(2, 0, 1.5) m is 1.000 m aft of the hull plane, inside the ship; allowed: a start "
                  f"ahead of the plane where the bulb joins the hull {HULL_PLANE}")),
    ((-3, 0, 2.75), ("(-3, 0, 2.75) m is 0.500 m inside the bulb; allowed: a start where ODIN's hull "
                    "is clear of the bulb")),  # on the axis, r inside
    ((-3, 0, 2.15), ("(-3, 0, 2.15) m is so close that ODIN's hull (radius 0.32 m) overlaps the bulb by "
                    "0.220 m; allowed: a start where ODIN's hull is clear of the bulb")),  # 0.1 m − R
    # The centre 0.2 m ahead of the plane at x = 1 m, beside the cylinder: the hull 0.12 m in.
    ((0.8, 3, 2.75), ("(0.8, 3, 2.75) m is 0.200 m ahead of the hull plane, so that ODIN's hull "
                      f"(radius 0.32 m) overlaps the ship's hull by 0.120 m; allowed: a start where "
                      f"ODIN's hull is clear of the ship {HULL_PLANE}")),
])
def test_a_start_in_the_ship_or_the_bulb_is_refused_at_the_start(start, message):
    problems = start_problems(*_planned(HOLD, start))
    assert [(p.path, p.message) for p in problems] == ([] if message is None else [(("start", "position_m"),
                                                                                     message)])


def test_no_legs_no_start_problem_and_no_clearance():
    setup, _ = _planned(HOLD)
    empty = Plan(legs=(), duration_s=0.0)
    assert start_problems(setup, empty) == []
    with pytest.raises(ValueError, match="the plan has no legs"):
        check_clearance(setup, empty)
    assert survey_report(None, empty) is None


def test_the_smallest_gap_of_a_fast_crossing_ahead_of_the_tip():
    """A sway of 10 m in 2 s (7.5 m/s at its fastest: 0.75 m between poses 0.1 s apart) at
    x = −5.2 m, at the nose centre's depth, from y = −5.3 m: the centre passes 1.2 m from
    the nose centre at y = 0, a gap of 1.2 − r − R = 0.38 m, when the cubic
    s(u) = 3u² − 2u³ reaches 5.3/10 (not a sample time). Sampled 1 cm apart, the reported
    minimum is within 5 mm of y = 0 and so (the distance being 1-Lipschitz) within half a
    CLEARANCE_STEP_M above 0.38 m; 0.1 s apart it would be up to 6 cm above."""
    setup, plan = _planned([{"kind": "translate", "frame": "earth", "delta_m": [0, 10, 0], "duration_s": 2}],
                           start=(-5.2, -5.3, 2.75))
    nearest = check_clearance(setup, plan)
    assert 0.38 - 1e-9 <= nearest.gap_m <= 0.38 + 0.5 * CLEARANCE_STEP_M
    assert nearest.leg == 0 and abs(nearest.position_m[1]) <= 0.5 * CLEARANCE_STEP_M
    u = np.roots([-2.0, 3.0, 0.0, -5.3 / 10.0])
    u = float(next(x.real for x in u if abs(x.imag) < 1e-12 and 0 < x.real < 1))
    assert nearest.t_s == pytest.approx(2.0 * u, abs=0.002)  # 1 cm at over 5 m/s


def test_a_pose_aft_of_the_hull_plane_is_refused_at_its_leg():
    """A 2 m surge from x = 0 ends 1 m aft of the hull plane, at t = 8 s. A half turn of a
    twist (2 m forwards, 180° of yaw) from x = 0.5 m is an arc of radius 2/π m that goes
    farthest aft half-way, at (0.5 + 2/π, 2/π) m: 2/π − 0.5 = 0.137 m aft at t = 4 s."""
    setup, plan = _planned([{"kind": "translate", "name": "in", "frame": "earth", "delta_m": [2, 0, 0],
                             "duration_s": 8}])
    with pytest.raises(MissionError) as info:
        check_clearance(setup, plan)
    (problem,) = info.value.problems
    assert problem.path == ("legs", 0)
    assert problem.message == (
        "in: at plan time t = 8.00 s ODIN's centre (2.000, 0.000, 1.500) m is 1.000 m aft of the hull "
        f"plane, inside the ship; allowed: poses ahead of the plane where the bulb joins the hull {HULL_PLANE}")
    setup, plan = _planned([{"kind": "twist", "name": "arc", "linear_m": [2, 0, 0], "angular_deg": [0, 0, 180],
                             "duration_s": 8}], start=(0.5, 0, 1.5))
    with pytest.raises(MissionError) as info:
        check_clearance(setup, plan)
    assert info.value.problems[0].message.startswith(
        "arc: at plan time t = 4.00 s ODIN's centre (1.137, 0.637, 1.500) m is 0.137 m aft of the hull plane")


def test_the_margin_holds_from_the_ships_hull_too():
    """The bulb's margin holds for the hull it joins (the survey legs keep ODIN's hull the
    margin ahead of the hull plane; the plan refused only a centre past it). A 0.4 m surge
    beside the cylinder from x = 0.2 m ends with the centre 0.4 m ahead of the plane at
    x = 1 m: the hull 0.08 m from it, under the 0.1 m margin, at t = 6 s; the cylinder is
    2.5 m to port."""
    setup, plan = _planned([{"kind": "translate", "name": "near", "frame": "earth",
                             "delta_m": [0.4, 0, 0], "duration_s": 6}], start=(0.2, 3, 2.75))
    with pytest.raises(MissionError) as info:
        check_clearance(setup, plan)
    (problem,) = info.value.problems
    assert problem.message.startswith(
        "near: at plan time t = 6.00 s ODIN's hull comes within 0.080 m of the ship's hull (its "
        "centre at (0.600, 3.000, 2.750) m, 0.400 m ahead of the hull plane); allowed: a gap of "
        "at least bulb.clearance_margin_m = 0.1 m")
    setup, plan = _planned([{"kind": "translate", "frame": "earth", "delta_m": [0.3, 0, 0],
                             "duration_s": 6}], start=(0.2, 3, 2.75))
    nearest = check_clearance(setup, plan)  # 0.5 m ahead: 0.18 m, the hull the nearer
    assert nearest.gap_m == pytest.approx(0.18, abs=1e-9) and nearest.t_s == pytest.approx(6.0)


def test_poses_at_most_a_step_apart_and_at_every_legs_ends():
    """A 1 s hold and a 0.25 s yaw: ceil(T/step) intervals per leg, the junction once (the
    first leg's), every pose the plan's own."""
    _, plan = _planned([{"kind": "hold", "duration_s": 1},
                        {"kind": "rotate", "axis": "yaw", "angle_deg": 10, "duration_s": 0.25}])
    t, rotation, position, leg = sample_poses(plan, step_s=0.1)
    np.testing.assert_allclose(t, np.concatenate([np.linspace(0, 1, 11), 1 + np.linspace(0, 0.25, 4)[1:]]),
                               atol=1e-12)
    assert leg.tolist() == [0] * 11 + [1] * 3
    rot, pos = plan.legs[1].end_pose()
    np.testing.assert_allclose(rotation[..., -1], rot, atol=1e-12)
    np.testing.assert_allclose(position[:, -1], pos, atol=1e-9 * MM)


def test_the_unrolled_surface_stations_and_azimuths():
    """The tip is at station 0; the nose's rim at r·π/2; a cylinder point 1 m behind the
    nose centre at r·π/2 + 1 m. Azimuth from the top (depth r above the axis) towards
    starboard: for a bulb pointing along −x starboard is −y (90°), port +y (−90°), the
    bottom ±180°."""
    setup, _ = _planned(HOLD)
    points = np.array([[-4.5, 0.0, 2.75], [-4.0, 0.0, 2.25], [-3.0, 0.0, 2.25], [-3.0, -0.5, 2.75],
                       [-3.0, 0.5, 2.75], [-3.5, 0.0, 3.25]]).T
    samples = SurfaceSamples(points, np.zeros((3, 6)), np.ones(6), np.array([1, 1, 0, 0, 0, 0], bool))
    flat = unrolled_surface(setup, samples)
    quarter = 0.5 * math.pi * 0.5
    np.testing.assert_allclose(flat.outline_m, [0, quarter, quarter + 1, quarter + 1, quarter + 1, quarter + 0.5],
                               atol=1e-12)
    np.testing.assert_allclose(flat.azimuth_deg[1:5], [0, 0, 90, -90], atol=1e-9)
    assert abs(flat.azimuth_deg[5]) == pytest.approx(180.0, abs=1e-9)
    assert (flat.nose_join_m, flat.radius_m) == (quarter, 0.5)
