"""odinc/compiler/plan/planner.py: a mission's legs planned in order from its start (Eq. 14):
each leg kind's flows, a parallel's members on tracks of their own, a sequence's members one
after the other, the labels, the refusals of legs valid alone but not in sequence, the
mission's limits checked as the legs expand, and the ``rewrite`` hook of ``lost_dof:
replan``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DEG, MM, SECOND, mission

from odinc.compiler.build import mission_record
from odinc.compiler.plan import planner
from odinc.compiler.plan.planner import leg_label, plan_leg, plan_mission
from odinc.errors import MissionError
from odinc.model.kinematics import euler_from_rotation


def plan(legs, **top):
    return plan_mission(mission_record(mission(legs, **top)))


def refusal(legs, **top) -> tuple[tuple, str]:
    """(path, message) of the one problem planning ``legs`` raises."""
    with pytest.raises(MissionError) as info:
        plan(legs, **top)
    (problem,) = info.value.problems
    return problem.path, problem.message


def test_labels_name_the_leg_and_its_place_in_the_file():
    legs = mission_record(mission([
        {"kind": "hold", "duration_s": 1, "name": "wait"},
        {"kind": "sequence", "legs": [{"kind": "hold", "duration_s": 1}]}])).legs
    assert leg_label(legs[0], ("legs", 0)) == "wait (legs[0])"
    assert leg_label(legs[1].legs[0], ("legs", 1, "legs", 0)) == "hold (legs[1].legs[0])"


def test_each_kind_is_one_flow_of_its_vector_field_in_order_from_the_start():
    """A translate is (Δ, 0) in its frame, a rotate (0, θ â), a twist (v, ω) in rad; a hold has
    no flow; the legs follow each other in time, each starting where the last ended."""
    p = plan([{"kind": "translate", "delta_m": [3, 0, 4], "duration_s": 10},
              {"kind": "rotate", "axis": "yaw", "angle_deg": 90, "duration_s": 6},
              {"kind": "hold", "duration_s": 2},
              {"kind": "translate", "delta_m": [1, 2, 0], "frame": "earth", "duration_s": 5},
              {"kind": "twist", "linear_m": [1, 0, 0], "angular_deg": [0, 0, 45], "duration_s": 8,
               "profile": "quintic"}], start={"position_m": [0, 0, 2]})
    assert [leg.t0_s for leg in p.legs] == [0.0, 10.0, 16.0, 18.0, 23.0]
    assert p.duration_s == 31.0 * SECOND
    (f,) = p.legs[0].flows
    assert f.frame == "body" and f.vector.tolist() == [3, 0, 4, 0, 0, 0] and f.profile == "cubic"
    np.testing.assert_allclose(p.legs[1].flows[0].vector, [0, 0, 0, 0, 0, math.pi / 2], atol=1e-15)
    assert p.legs[2].flows == ()
    line = p.legs[3].flows[0]
    assert line.frame == "earth" and line.vector[:3].tolist() == [1, 2, 0]
    np.testing.assert_allclose(p.legs[4].flows[0].vector, [1, 0, 0, 0, 0, math.pi / 4], atol=1e-15)
    assert p.legs[4].flows[0].profile == "quintic"
    # Each leg starts at the end of the one before: 5 m from (0, 0, 2), then a yaw of 90°.
    np.testing.assert_allclose(p.legs[1].start_position_m, [3, 0, 6], atol=1e-12 * MM)
    np.testing.assert_allclose(np.degrees(euler_from_rotation(p.legs[2].start_rotation)),
                               [0, 0, 90], atol=1e-12 * DEG)
    np.testing.assert_allclose(p.legs[4].start_position_m, [4, 2, 6], atol=1e-12 * MM)
    assert [leg.index for leg in p.legs] == list(range(5))
    assert [leg.path for leg in p.legs] == [("legs", i) for i in range(5)]


def test_a_sequence_is_planned_member_by_member_and_a_parallels_members_keep_their_tracks():
    """A top-level sequence becomes its members, each a leg with its own path; inside a
    parallel a sequence's flows follow each other on one track, each member of the parallel
    (and of a parallel inside it) on a track of its own; the parallel lasts its longest member."""
    p = plan([{"kind": "sequence", "legs": [
                 {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 4},
                 {"kind": "hold", "duration_s": 1}]},
              {"kind": "parallel", "legs": [
                  {"kind": "translate", "delta_m": [0, 0, 1], "duration_s": 6},
                  {"kind": "sequence", "legs": [
                      {"kind": "translate", "delta_m": [-0.5, 0, 0], "duration_s": 2},
                      {"kind": "translate", "delta_m": [0.5, 0, 0], "duration_s": 3}]},
                  {"kind": "parallel", "legs": [
                      {"kind": "translate", "delta_m": [0, 1, 0], "duration_s": 7},
                      {"kind": "translate", "delta_m": [0, 0, 0.5], "duration_s": 2}]}]}])
    assert [leg.path for leg in p.legs] == [("legs", 0, "legs", 0), ("legs", 0, "legs", 1),
                                            ("legs", 1)]
    par = p.legs[2]
    assert par.t0_s == 5.0 and par.duration_s == 7.0 and p.duration_s == 12.0
    assert [f.track for f in par.flows] == [0, 1, 1, 2, 3]
    assert [(f.t0_s, f.duration_s) for f in par.flows] == [(5, 6), (5, 2), (7, 3), (5, 7), (5, 2)]
    assert [f.path for f in par.flows][1:3] == [("legs", 1, "legs", 1, "legs", 0),
                                                ("legs", 1, "legs", 1, "legs", 1)]


@pytest.mark.parametrize("leg, path, message", [
    ({"kind": "translate", "delta_m": [1e-200, 0, 0], "duration_s": 5}, ("legs", 0, "delta_m"),
     "is zero (shorter than 1e-09 m): a translate must move; use a 'hold' leg to stay in place"),
    ({"kind": "rotate", "axis": "roll", "angle_deg": 1e-12, "duration_s": 5},
     ("legs", 0, "angle_deg"),
     "is zero (less than 1e-09 rad): a rotate must turn; use a 'hold' leg to stay in place"),
    ({"kind": "twist", "linear_m": [0, 0, 0], "angular_deg": [0, 0, 0], "duration_s": 5},
     ("legs", 0),
     ("linear_m and angular_deg are both zero (below 1e-09 m and rad): a twist must move; use a "
     "'hold' leg to stay in place")),
])
def test_a_motion_of_zero_length_is_refused_at_its_key(leg, path, message):
    assert refusal([leg]) == (path, message)


def test_a_translate_of_a_nanometre_moves_and_of_less_does_not():
    """MIN_MOTION is the bound: a delta of exactly 1e-9 m is a motion."""
    p = plan([{"kind": "translate", "delta_m": [1e-9, 0, 0], "duration_s": 5}])
    assert p.legs[0].flows[0].vector[0] == 1e-9
    assert refusal([{"kind": "translate", "delta_m": [0.9e-9, 0, 0], "duration_s": 5}])[0] == (
        "legs", 0, "delta_m")


def test_a_parallel_refuses_members_that_are_not_motions():
    path, message = refusal([{"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 5},
        {"kind": "settle", "attitude_deg": [0, 10, 0], "duration_s": 5}]}])
    assert path == ("legs", 0, "legs", 1)
    assert message.startswith("a 'settle' cannot be a member of a 'parallel': its control is a "
                              "constant hold wrench")


def test_a_settle_changes_roll_and_pitch_only_from_the_attitude_reached():
    """After a yaw of 30°, a settle to (0, 10°, 30°) pitches; one to (0, 10°, 0) would turn the
    yaw back and is refused, naming both yaws; a settle to the attitude reached has no flow
    and holds its target."""
    yaw = {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 5}
    p = plan([yaw, {"kind": "settle", "attitude_deg": [0, 10, 30], "duration_s": 6},
              {"kind": "settle", "attitude_deg": [0, 10, 30], "duration_s": 2}])
    settle, still = p.legs[1], p.legs[2]
    np.testing.assert_allclose(np.degrees(euler_from_rotation(settle.settle_rotation)), [0, 10, 30],
                               atol=1e-12 * DEG)
    np.testing.assert_allclose(np.degrees(settle.flows[0].vector[3:]), [0, 10, 0], atol=1e-9 * DEG)
    assert still.flows == () and still.settle_rotation is not None
    assert refusal([yaw, {"kind": "settle", "attitude_deg": [0, 10, 0], "duration_s": 6}]) == (
        ("legs", 1, "attitude_deg"),
        ("yaw 0° differs from the current yaw 30°: a settle only changes roll and pitch; add a "
        "'rotate' about yaw first"))


def test_plan_leg_plans_one_leg_from_any_pose():
    """The step plan_mission takes for a leg it cannot chain in closed form: a settle from a
    rolled start, at a given time and index."""
    settle = {"kind": "settle", "attitude_deg": [0, 0, 0], "duration_s": 4}
    legs = mission_record(mission([settle])).legs
    c, s = math.cos(0.2), math.sin(0.2)
    start = np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])  # rolled 0.2 rad
    leg = plan_leg(legs[0], ("legs", 0), 7, 3.0, start, np.array([1.0, 2.0, 3.0]), "quintic")
    assert (leg.index, leg.t0_s, leg.t1_s, leg.kind) == (7, 3.0, 7.0, "settle")
    assert leg.flows[0].profile == "quintic"
    np.testing.assert_allclose(leg.flows[0].vector, [0, 0, 0, -0.2, 0, 0], atol=1e-15)
    rot, pos = leg.end_pose()
    assert np.array_equal(rot, np.eye(3)) and pos.tolist() == [1.0, 2.0, 3.0]


def test_the_limits_are_checked_as_the_legs_expand(monkeypatch):
    """Planning stops at the leg that passes a limit, naming it: the mission's duration
    (MAX_DURATION_S, a day) and the number of legs (MAX_EXPANDED_LEGS), here made small."""
    holds = [{"kind": "hold", "duration_s": 10} for _ in range(5)]
    monkeypatch.setattr(planner, "MAX_DURATION_S", 35.0)
    path, message = refusal(holds)
    assert path == ("legs",)
    assert message.startswith("the expanded legs last 40 s by legs[3] already; a mission may "
                              "last at most 35 s (one day)")
    monkeypatch.setattr(planner, "MAX_DURATION_S", 1e9)
    monkeypatch.setattr(planner, "MAX_EXPANDED_LEGS", 3)
    assert refusal(holds) == (("legs", 3), ("the legs expand to more than 3 legs by this one: a "
                              "mission is far smaller; split it into several"))


def test_rewrite_sees_every_motion_leg_once_and_plans_what_it_returns():
    """``rewrite(k, leg, path)`` is called for each motion leg in order (a sequence's members
    counted one by one); the legs it returns are planned at the leg's path, in its place,
    and are not rewritten again."""
    seen = []
    spare = mission_record(mission([{"kind": "hold", "duration_s": 1},
                                    {"kind": "hold", "duration_s": 2}])).legs

    def rewrite(k, leg, path):
        seen.append((k, leg.kind, path))
        return spare if k == 1 else None

    m = mission([{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 4},
                 {"kind": "sequence", "legs": [
                     {"kind": "rotate", "axis": "yaw", "angle_deg": 20, "duration_s": 3},
                     {"kind": "hold", "duration_s": 5}]}])
    p = plan_mission(mission_record(m), rewrite)
    assert seen == [(0, "translate", ("legs", 0)), (1, "rotate", ("legs", 1, "legs", 0)),
                    (2, "hold", ("legs", 1, "legs", 1))]
    assert [(leg.kind, leg.path, leg.duration_s) for leg in p.legs] == [
        ("translate", ("legs", 0), 4), ("hold", ("legs", 1, "legs", 0), 1),
        ("hold", ("legs", 1, "legs", 0), 2), ("hold", ("legs", 1, "legs", 1), 5)]
    assert p.duration_s == 12.0


def test_a_plan_with_integrated_kinematics_pickles_and_evaluates_the_same():
    """A parallel of an earth-frame move and a rotation has no closed form: its states come
    from the integrated kinematics (flows.integrate_kinematics). The plan must pickle (the
    shooting fit's jobs carry it to --workers processes; a closure there made every such
    mission exit 2 with --workers 2) and give the same states, bit for bit, when unpickled."""
    import pickle

    plan = plan_mission(mission_record(mission([{"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 10},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 10}]}])))
    leg = plan.legs[0]
    assert leg._numeric is not None  # the case under test: no closed form
    copy = pickle.loads(pickle.dumps(plan))
    t = np.linspace(leg.t0_s, leg.t1_s, 7)
    for a, b in zip(leg.state(t), copy.legs[0].state(t)):
        assert np.array_equal(a, b)
