"""``lost_dof: replan`` (odinc.compiler.failures.replan, issue #27): replaced legs reach the same end
pose with wrenches the working thrusters make, are flown by an independent integrator to
that pose, and refusals name a degree of freedom that is truly lost."""

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from odinc.compiler.build import mission_record, thruster_layout, vehicle_model
from odinc.compiler.failures.capability import leg_needs, pose_holds, wrench_span
from odinc.compiler.failures.replan import ReplanError, replan_mission
from odinc.compiler.plan.planner import plan_mission
from odinc.compiler.schedule.continuous import leg_control
from odinc.mission.load import parse_mission_text
from odinc.model.kinematics import rotation_log

ROOT = Path(__file__).resolve().parents[2]
MM = 1e-3
NAMES = ("H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4")


def mission_with(path: str, failed, *, method: str = "impulse"):
    """A paper mission with thrusters failed, ``lost_dof: replan``, as the file would say."""
    text = (ROOT / path).read_text()
    line = f"thrusters: {{preset: odin8, failed: [{', '.join(failed)}]}}\nlost_dof: replan\n"
    text = text.replace("\nlegs:", "\n" + line + "legs:", 1)
    return parse_mission_text(text.encode(), path, Path(path).stem).mission.with_discretise(method=method)


def replanned(mission):
    model, layout = vehicle_model(mission), thruster_layout(mission)
    out, replan, _ = replan_mission(mission_record(mission), model, layout)
    return model, layout, out, replan, plan_mission(out, rewrite=replan.rewrite())


def end_pose(plan):
    return plan.legs[-1].end_pose()


@pytest.mark.parametrize("path", ["missions/paper/example1-surge.yaml",
                                  "missions/paper/strategy1-semicircle.yaml"])
@pytest.mark.parametrize("failed", [("H1", "H3"), ("H2", "H4")])
def test_example1_and_strategy_one_replan_with_an_opposite_pair(path, failed):
    """The must-re-plan cases: the lost surge becomes yaw ∓45° → the same path flown along
    the body diagonal that remains → yaw back; the end pose is the original one."""
    mission = mission_with(path, failed)
    model, layout, _, replan, plan = replanned(mission)
    assert len(replan.replaced) == 1
    r = replan.replaced[0]
    assert [leg.kind for leg in r.legs] == ["rotate", mission.legs[0].kind, "rotate"]
    turn = r.legs[0]
    assert turn.axis == (0.0, 0.0, 1.0) and abs(abs(turn.angle_deg) - 45.0) < 1e-9
    assert r.legs[2].angle_deg == pytest.approx(-turn.angle_deg, abs=1e-9)
    original = plan_mission(mission_record(mission))
    (r0, p0), (r1, p1) = end_pose(original), end_pose(plan)
    assert np.linalg.norm(p1 - p0) < 1e-9 and np.linalg.norm(rotation_log(r0.T @ r1)) < 1e-9
    span = wrench_span(layout)
    assert all(n.flyable for n in leg_needs(model, span, plan.legs))
    # the same earth path: the translation leg's positions are the original's
    t0 = np.linspace(original.legs[0].t0_s, original.legs[0].t1_s, 50)
    t1 = np.linspace(plan.legs[1].t0_s, plan.legs[1].t1_s, 50)
    assert np.max(np.abs(original.legs[0].state(t0)[1] - plan.legs[1].state(t1)[1])) < 1e-9


def _rhs_factory(model, control):
    """G v̇ = σ − C(v)v − D|v|v + g(R), ṗ = Rν, Ṙ = R Ω̂: written here from spec 2 (not
    odinc's integrator), R integrated as its nine entries."""
    m = np.asarray(model.translational_mass_kg, float)
    j = np.asarray(model.rotational_inertia_kg_m2, float)
    d = np.asarray(model.drag, float)
    w, b = float(model.weight_n), float(model.buoyancy_n)
    rg, rb = np.asarray(model.cg_m, float), np.asarray(model.cb_m, float)

    def rhs(t, y):
        rot = y[3:12].reshape(3, 3)
        nu, om = y[12:15], y[15:18]
        sigma = control(t)
        down = rot.T @ np.array([0.0, 0.0, 1.0])
        f_r = (w - b) * down if model.restoring else np.zeros(3)
        m_r = (np.cross(rg, w * down) + np.cross(rb, -b * down)) if model.restoring else np.zeros(3)
        nu_dot = (sigma[:3] - np.cross(om, m * nu) - d[:3] * np.abs(nu) * nu + f_r) / m
        om_dot = (sigma[3:] - np.cross(om, j * om) - np.cross(nu, m * nu)
                  - d[3:] * np.abs(om) * om + m_r) / j
        hat = np.array([[0, -om[2], om[1]], [om[2], 0, -om[0]], [-om[1], om[0], 0]])
        return np.concatenate([rot @ nu, (rot @ hat).ravel(), nu_dot, om_dot])

    return rhs


@pytest.mark.parametrize("path,failed", [("missions/paper/example1-surge.yaml", ("H1", "H3")),
                                         ("missions/paper/strategy1-semicircle.yaml", ("H2", "H4"))])
def test_replanned_legs_flown_by_an_independent_integrator(path, failed):
    """Each re-planned leg's continuous Eq. 15 control, projected on the working span
    (it is in it to 1 µN: the projection changes nothing a thruster resolves), flown from
    the leg's start at rest by scipy's solve_ivp (DOP853, rtol 1e-10) on the dynamics written
    in this test, ends at the leg's planned end, at rest: within 1 mm and 0.05°."""
    from scipy.integrate import solve_ivp

    mission = mission_with(path, failed)
    model, layout, _, _, plan = replanned(mission)
    span = wrench_span(layout)
    proj = span.basis @ span.basis.T
    for leg in plan.legs:
        def control(t, leg=leg):
            s = leg_control(model, leg, np.array([t]))[:, 0]
            assert np.max(np.abs(s - proj @ s)) < 1e-6
            return proj @ s

        y0 = np.concatenate([leg.start_position_m, leg.start_rotation.ravel(), np.zeros(6)])
        cuts = sorted({leg.t0_s, leg.t1_s, *(f.t0_s for f in leg.flows), *(f.t1_s for f in leg.flows)})
        y = y0
        for a, b in itertools.pairwise(cuts):
            if b > a:
                sol = solve_ivp(_rhs_factory(model, control), (a, b), y, method="DOP853",
                                rtol=1e-10, atol=1e-12)
                assert sol.success
                y = sol.y[:, -1]
        r1, p1 = leg.end_pose()
        rot = y[3:12].reshape(3, 3)
        u, _, vt = np.linalg.svd(rot)
        assert np.linalg.norm(y[:3] - p1) < 1 * MM, leg.label
        assert math.degrees(np.linalg.norm(rotation_log((u @ vt).T @ r1))) < 0.05, leg.label
        assert np.linalg.norm(y[12:15]) < 1 * MM and math.degrees(np.linalg.norm(y[15:])) < 0.05


def test_pitched_pose_is_refused_on_one_located_line():
    """Strategy Two with H1 + H3: at −20° pitch the hold needs X = 0.445 N, Y = 0."""
    mission = mission_with("missions/paper/strategy2-top-survey.yaml", ("H1", "H3"))
    with pytest.raises(ReplanError) as info:
        replan_mission(mission_record(mission), vehicle_model(mission), thruster_layout(mission))
    err = info.value
    assert err.path == ("legs", 0) and not err.details and "\n" not in str(err)
    text = str(err)
    assert "-20.0" in text and "cannot be held at rest" in text
    assert "X (surge)" in text and "X = 0.445 N" in text


def test_only_sway_and_heave_remaining_refuses_a_surge():
    """H1 + H2, restoring compensated: a surge needs N = 0.566 X with it; yaw is lost with
    it, and turning the surge into a heave (pitch 90°) stops at a pose whose hold needs
    X = 1.3 N with N = 0: no motion that remains reaches the end."""
    text = (b"odinc: 1\nvehicle: odin\nthrusters: {preset: odin8, failed: [H1, H2]}\n"
            b"lost_dof: replan\ndiscretise: {method: impulse}\nlegs:\n"
            b"  - {kind: translate, name: surge, delta_m: [1, 0, 0], duration_s: 10}\n")
    mission = parse_mission_text(text, "s.yaml", "s").mission
    with pytest.raises(ReplanError) as info:
        replan_mission(mission_record(mission), vehicle_model(mission), thruster_layout(mission))
    msg = str(info.value)
    assert info.value.path == ("legs", 0)
    assert "X (surge), N (yaw)" in msg and "cannot be held at rest" in msg
    assert "span{(0, 1, 0), (0, 0, 1)}" in msg  # sway and heave remain


# --- properties --------------------------------------------------------------------------
FAILURE_SETS = [(a,) for a in NAMES] + [(a, b) for i, a in enumerate(NAMES) for b in NAMES[i + 1:]]


@st.composite
def legs(draw):
    kind = draw(st.sampled_from(["translate", "rotate"]))
    duration = draw(st.floats(5.0, 30.0))
    if kind == "translate":
        delta = [draw(st.floats(-3.0, 3.0)) for _ in range(3)]
        if math.hypot(*delta) < 0.1:
            delta[0] = 1.0
        return {"kind": "translate", "delta_m": delta, "duration_s": duration}
    axis = draw(st.sampled_from(["yaw", "roll", "pitch"]))
    return {"kind": "rotate", "axis": axis, "angle_deg": draw(st.floats(10.0, 120.0)) *
            draw(st.sampled_from([1, -1])), "duration_s": duration}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(failed=st.sampled_from(FAILURE_SETS), leg=legs(),
       restoring=st.sampled_from(["compensate", "ignore"]))
def test_replan_reaches_the_end_or_names_a_truly_lost_dof(failed, leg, restoring):
    """A random leg with a random set of up to two failed thrusters: either every planned
    leg of the re-plan is producible and it ends where the leg ends, or the refusal names
    a degree of freedom that is lost (not in the span) and the leg or one of the poses
    truly needs something outside the span."""
    import json

    text = ("odinc: 1\nvehicle: odin\nstart: {position_m: [0, 0, 5]}\n"
            f"thrusters: {{preset: odin8, failed: [{', '.join(failed)}]}}\nlost_dof: replan\n"
            f"restoring: {restoring}\ndiscretise: {{method: impulse}}\n"
            f"legs:\n  - {json.dumps(leg)}\n")
    mission = parse_mission_text(text.encode(), "p.yaml", "p").mission
    model, layout = vehicle_model(mission), thruster_layout(mission)
    span = wrench_span(layout)
    original = plan_mission(mission_record(mission))
    try:
        out, replan, _ = replan_mission(mission_record(mission), model, layout)
    except ReplanError as exc:
        assert span.rank < 6
        assert any(f"{k} (" in str(exc) for k in span.lost)
        unflyable = not all(n.flyable for n in leg_needs(model, span, original.legs))
        unheld = not all(p.held for p in pose_holds(model, span, original))
        assert unflyable or unheld
        event("refused")
        return
    plan = plan_mission(out, rewrite=replan.rewrite())
    assert all(n.flyable for n in leg_needs(model, span, plan.legs))
    (r0, p0), (r1, p1) = end_pose(original), end_pose(plan)
    assert np.linalg.norm(p1 - p0) < 1e-6 and np.linalg.norm(rotation_log(r0.T @ r1)) < 1e-6
    if span.rank == 6:
        assert not replan.replaced
    event("replanned" if replan.replaced else "flown as written")


def _refused_line(text: str) -> str:
    from odinc.compiler.pipeline import compile_mission
    from odinc.errors import InfeasibleError

    mission = parse_mission_text(text.encode(), "m.yaml", "m").mission
    with pytest.raises((ReplanError, InfeasibleError)) as info:
        compile_mission(mission)
    exc = info.value
    return " ".join([str(exc), *(getattr(d, "message", str(d)) for d in getattr(exc, "details", []))])


def test_a_refusal_names_the_reason_after_its_colon_and_no_empty_failed_list():
    """Found by an attack. Every thruster failed: the tried surge's reason ended in
    "duration_s: auto cannot help:" with the why (its details) dropped; it now says what
    the leg needs. Three thrusters at the centre, none failed: "with  failed (" and a
    pose of "-0.0" deg; it now says "with every thruster working" and 0.0."""
    everything = ("odinc: 1\nvehicle: odin\nrestoring: ignore\nlost_dof: replan\n"
                  "thrusters: {preset: odin8, failed: [H1, H2, H3, H4, V1, V2, V3, V4]}\n"
                  "legs:\n  - {kind: translate, name: surge, delta_m: [1, 0, 0], duration_s: 10}\n")
    line = _refused_line(everything)
    assert "duration_s: auto cannot help: surge-straight (legs[0]): it needs X up to " in line
    assert "(at 0.1 s, and at any duration)" in line
    curve = "curve: {voltage_v: [-5, 5], thrust_n: [-40, 40]}"
    centred = ("odinc: 1\nvehicle: odin\nlost_dof: replan\nthrusters:\n  units:\n" + "".join(
        f"    - {{name: {n}, position_m: [0, 0, 0], direction: {d}, {curve}}}\n"
        for n, d in (("X1", "[1, 0, 0]"), ("Y1", "[0, 1, 0]"), ("Z1", "[0, 0, 1]")))
        + "legs:\n  - {kind: rotate, axis: yaw, angle_deg: 90, duration_s: 10}\n")
    line = _refused_line(centred)
    assert ("end pose (0.000, 0.000, 0.000) m, (0.0, 0.0, 90.0) deg with every thruster "
            "working (lost K (roll), M (pitch), N (yaw)") in line
    assert "with  failed" not in line and "-0.0" not in line


def test_a_replanned_pieces_auto_duration_names_no_key_of_the_file():
    """The turns ``lost_dof: replan`` inserts have ``auto`` durations of their own, which
    are no key of the file: the line said ``legs[0].duration_s: auto = 5.8 s`` of a leg whose
    file gives 20 s (found by an attack); it names the leg and says it was re-planned."""
    from odinc.compiler.auto.duration import (
        ChosenDuration,
        chosen_duration_line,
        chosen_durations_json,
    )

    piece = ChosenDuration(("legs", 0), "translate-turn-in (legs[0])", 5.8, 0.1, "shooting",
                           "V1", 0.006, replanned=True)
    own = ChosenDuration(("legs", 1), "surge (legs[1])", 9.4, 0.1, "thrusters", "H2", 0.9)
    replanned, mine = chosen_durations_json([piece, own])
    assert replanned["field"] == "legs[0]" and replanned["replanned"] is True
    assert mine["field"] == "legs[1].duration_s" and "replanned" not in mine
    assert chosen_duration_line(replanned).startswith(
        "legs[0]: auto = 5.8 s (translate-turn-in (legs[0]), re-planned): long enough")
    assert chosen_duration_line(mine).startswith("legs[1].duration_s: auto = 9.4 s (surge (legs[1])): H2")
