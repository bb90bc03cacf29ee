"""odinc/compiler/plan/expansion.py: a geometric leg expanded into primitive legs from the pose
the plan has reached; its refusals without a survey setup, and the format's bounds on the
legs it makes said at the geometric leg."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MM, SECOND, mission

from odinc.compiler.build import mission_record
from odinc.compiler.legs import OutOfBounds
from odinc.compiler.plan.expansion import expand_geometric
from odinc.compiler.plan.planner import plan_mission
from odinc.errors import MissionError

#: The paper's pool-scale bulb, moved so that Strategy One's front arc is flown from
#: (0, 0, 1.5) (missions/bulb/strategy1-front-arc.yaml).
POOL = {"preset": "pool_scale", "nose_m": [1.0, 0, 2.75]}


def problems(legs, **top) -> list[tuple[tuple, str]]:
    with pytest.raises(MissionError) as info:
        plan_mission(mission_record(mission(legs, **top)))
    return [(p.path, p.message) for p in info.value.problems]


def test_the_front_arc_from_the_pose_reached_is_the_papers_semicircle():
    """From (0, 0, 1.5) the pool bulb's front arc is Strategy One: a parallel of an earth-frame
    heave of 2.5 m and a sequence of surges −0.5 m and +0.5 m, 3.1 s each; every leg it makes
    keeps the geometric leg's path, and the plan ends 2.5 m deeper, at 4.0 m."""
    record = mission_record(mission([{"kind": "front-arc", "duration_s": 6.2}], bulb=POOL,
                                    start={"position_m": [0, 0, 1.5]}))
    (arc,) = expand_geometric(record, record.legs[0], ("legs", 0), np.eye(3), np.array([0, 0, 1.5]))
    assert arc.kind == "parallel"
    heave, surges = arc.legs
    assert heave.frame == "earth" and heave.duration_s == pytest.approx(6.2 * SECOND)
    np.testing.assert_allclose(heave.delta_m, [0, 0, 2.5], atol=1e-9 * MM)
    assert [m.duration_s for m in surges.legs] == pytest.approx([3.1, 3.1])
    np.testing.assert_allclose([m.delta_m for m in surges.legs], [[-0.5, 0, 0], [0.5, 0, 0]],
                               atol=1e-9 * MM)
    plan = plan_mission(record)
    assert [leg.path for leg in plan.legs] == [("legs", 0)]
    np.testing.assert_allclose(plan.legs[0].end_pose()[1], [0, 0, 4.0], atol=1e-9 * MM)


def test_a_geometric_leg_needs_a_bulb():
    assert problems([{"kind": "front-arc"}]) == [(("legs", 0, "kind"), (
        "a 'front-arc' leg is defined from the bulb, and the mission has no 'bulb:' section: add "
        "one (a preset: full_scale | pool_scale, or a mapping with radius_m, length_m, nose_m, "
        "heading_deg)"))]


def test_a_camera_without_a_bulb_is_refused_where_the_survey_is_first_needed():
    """The camera's problem waits for the first geometric leg: a mission without one plans,
    and the legs before one are planned (and refused) first."""
    camera = {"fov_deg": [60, 45], "range_m": [0.2, 2]}
    hold = {"kind": "hold", "duration_s": 2}
    assert plan_mission(mission_record(mission([hold], camera=camera))).duration_s == 2.0
    assert problems([hold, {"kind": "top-pass"}], camera=camera) == [(("camera",), (
        "a camera is given but no 'bulb:': coverage is measured on a bulb; add a bulb or remove "
        "the camera"))]
    zero = {"kind": "translate", "delta_m": [0, 0, 0], "duration_s": 2}
    assert problems([zero, {"kind": "top-pass"}], camera=camera)[0][0] == ("legs", 0, "delta_m")


def test_a_made_leg_out_of_bounds_is_refused_at_the_geometric_leg(monkeypatch):
    """Each problem of the legs the geometry made becomes one at the geometric leg, saying
    which leg and key broke which bound (``leg`` and ``value`` when the location is empty),
    and that the leg's timing keys set them."""
    from odinc.compiler.survey import legs as survey_legs

    def out_of_bounds(*_):
        raise OutOfBounds([(("translate", "delta_m", 0), "is beyond 10 km"), ((), "is too fast")])

    monkeypatch.setattr(survey_legs, "expand_survey_leg", out_of_bounds)
    assert problems([{"kind": "hold", "duration_s": 1}, {"kind": "bulb-survey"}], bulb=POOL) == [
        (("legs", 1), ("this bulb-survey expands to a translate that is out of bounds (delta_m.0: "
                      "is beyond 10 km); change the timing keys of this leg")),
        (("legs", 1), ("this bulb-survey expands to a leg that is out of bounds (value: is too "
                      "fast); change the timing keys of this leg"))]
