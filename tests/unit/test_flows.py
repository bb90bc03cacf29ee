"""odinc/compiler/plan/flows.py: the rest-to-rest time laws, a flow's parameter, a planned leg's
state (closed form and integrated), its drive directions, the commutation test that chooses
between the two, and the plan sampled across its legs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DEG, MM, SECOND
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.compiler.plan import flows as planning
from odinc.compiler.plan.flows import (
    Flow,
    Plan,
    PlannedLeg,
    closed_form,
    in_body_frame,
    integrate_kinematics,
    time_law,
)
from odinc.model.kinematics import euler_from_rotation, rotation_from_euler, rotation_log, se3_exp

#: Tolerances of the numerically integrated legs (integrate_kinematics runs DOP853 at 1e-12).
UM = 1e-3 * MM


@given(st.sampled_from(["cubic", "quintic"]), st.floats(0.0, 1.0))
def test_time_laws_are_rest_to_rest_and_monotone(profile, u):
    s, ds, dds = time_law(profile, np.array([0.0, 1.0, u]))
    assert s[0] == 0.0 and s[1] == 1.0
    assert ds[0] == 0.0 and ds[1] == 0.0  # tau'(0) = tau'(T) = 0 (Eq. 15's reparameterisation)
    assert 0.0 <= s[2] <= 1.0 and ds[2] >= 0.0
    if profile == "quintic":
        assert dds[0] == 0.0 and dds[1] == 0.0
    h = 1e-6
    if h < u < 1 - h:  # the derivatives are the derivatives
        sp, dsp, _ = time_law(profile, np.array([u - h, u + h]))
        assert abs((sp[1] - sp[0]) / (2 * h) - ds[2]) < 1e-6
        assert abs((dsp[1] - dsp[0]) / (2 * h) - dds[2]) < 1e-5


def test_cubic_is_the_papers_tau():
    """tau(t) = t^2 (45 - t)/2700 = 5 (3u^2 - 2u^3) with u = t/30."""
    t = np.linspace(0, 30, 31)
    s, _, _ = time_law("cubic", t / 30)
    np.testing.assert_allclose(5 * s, t**2 * (45 - t) / 2700, atol=1e-12)


def test_an_unknown_time_law_is_named_with_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown time law 'linear'; known: cubic, quintic"):
        time_law("linear", np.array([0.5]))


def test_a_flows_parameter_is_held_outside_it_and_scaled_by_its_duration_inside():
    """A cubic flow on [2, 6] s (T = 4 s): s = 3u² − 2u³, ṡ = 6u(1 − u)/T, s̈ = (6 − 12u)/T².
    Before it s = 0 and after it s = 1, both at rest (ṡ = s̈ = 0); its ends belong to it, so
    s̈ is 6/T² = 0.375 s⁻² at t0 and −0.375 s⁻² at t1 (the jumps of Eq. 15's control)."""
    f = Flow(2.0, 4.0, "cubic", np.zeros(6), "body", ("legs", 0))
    t = np.array([0.0, 2.0, 3.0, 4.0, 6.0, 9.0])
    s, sd, sdd = f.parameter(t)
    u = np.array([0.0, 0.0, 0.25, 0.5, 1.0, 1.0])
    np.testing.assert_allclose(s, 3 * u**2 - 2 * u**3, atol=1e-15)
    np.testing.assert_allclose(sd, [0.0, 0.0, 6 * 0.25 * 0.75 / 4, 1.5 / 4, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(sdd, [0.0, 0.375, 3.0 / 16, 0.0, -0.375, 0.0], atol=1e-15)
    assert f.t1_s == 6.0


def _leg(flows, duration_s, rotation=None, position=(0.0, 0.0, 0.0), numeric=False, **extra):
    """A PlannedLeg on [0, duration_s] from a pose; ``numeric``: integrated, not closed form."""
    rot = np.eye(3) if rotation is None else rotation
    pos = np.array(position, dtype=float)
    return PlannedLeg(
        index=0, path=("legs", 0), kind="twist", label="leg", t0_s=0.0, duration_s=duration_s,
        start_rotation=rot, start_position_m=pos, flows=tuple(flows),
        _numeric=integrate_kinematics(flows, rot, pos, 0.0, duration_s) if numeric else None,
        **extra)


SCREW = Flow(0.0, 10.0, "quintic", np.array([2.0, 0.5, -0.3, 0.1, -0.2, 0.6]), "body", ("legs", 0))


def test_the_closed_form_is_the_integrated_kinematics_of_the_same_flow():
    """Oracle: one body twist's pose g0 · exp(s ξ) in closed form against DOP853 on
    ṗ = R ν, q̇ = ½ q ⊗ (0, Ω) through the same flow (integrate_kinematics), from a tilted
    start; their velocities and accelerations too (both from the same time law)."""
    r0 = rotation_from_euler(np.radians([10.0, -20.0, 30.0]))
    closed = _leg([SCREW], 10.0, r0, (1.0, 2.0, 3.0))
    integrated = _leg([SCREW], 10.0, r0, (1.0, 2.0, 3.0), numeric=True)
    assert closed.closed_form and not integrated.closed_form
    t = np.linspace(0.0, 10.0, 23)
    (ra, pa, va, aa), (rb, pb, vb, ab) = closed.state(t), integrated.state(t)
    np.testing.assert_allclose(pa, pb, atol=UM)
    angle = [np.linalg.norm(rotation_log(ra[:, :, k].T @ rb[:, :, k])) for k in range(t.size)]
    assert math.degrees(max(angle)) < 1e-6 * DEG
    np.testing.assert_allclose(va, vb, atol=1e-9)
    np.testing.assert_allclose(aa, ab, atol=1e-9)


@pytest.mark.parametrize("numeric", [False, True])
def test_the_body_velocity_and_acceleration_are_the_poses_derivatives(numeric):
    """ṗ = R ν, Ṙ = R Ω̂ and d/dt of the body velocity is the body acceleration, by central
    differences, for a body twist (closed form) and for an earth-frame line beside a yaw
    turn (integrated: its body velocity Rᵀ ṡ Δ turns, its acceleration has the −Ω × ν term)."""
    line = Flow(0.0, 8.0, "cubic", np.array([3.0, -1.0, 0.5, 0, 0, 0]), "earth", ("legs", 0))
    yaw = Flow(1.0, 6.0, "quintic", np.array([0, 0, 0, 0, 0, math.radians(90)]), "body",
               ("legs", 0))
    leg = (_leg([line, yaw], 8.0, numeric=True) if numeric else _leg([SCREW], 10.0))
    assert leg.closed_form is not numeric
    h = 1e-4
    t = np.array([2.5, 4.0, 5.5])
    rot, _, vel, acc = leg.state(t)
    (r_lo, p_lo, v_lo, _), (r_hi, p_hi, v_hi, _) = leg.state(t - h), leg.state(t + h)
    for k in range(t.size):
        np.testing.assert_allclose((p_hi[:, k] - p_lo[:, k]) / (2 * h), rot[:, :, k] @ vel[:3, k],
                                   atol=1e-6)
        omega_hat = rot[:, :, k].T @ (r_hi[:, :, k] - r_lo[:, :, k]) / (2 * h)
        np.testing.assert_allclose([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]], vel[3:, k],
                                   atol=1e-6)
        np.testing.assert_allclose((v_hi[:, k] - v_lo[:, k]) / (2 * h), acc[:, k], atol=1e-6)


def test_a_leg_without_flows_stays_at_its_start_and_a_settle_ends_at_its_target():
    r0 = rotation_from_euler(np.radians([0.0, 5.0, 40.0]))
    rest = _leg([], 4.0, r0, (1.0, -2.0, 3.0))
    rot, pos, vel, acc = rest.state(np.array([0.0, 1.0, 9.0]))
    assert np.array_equal(rot, np.repeat(r0[:, :, None], 3, axis=2))
    assert np.array_equal(pos, np.repeat([[1.0], [-2.0], [3.0]], 3, axis=1))
    assert not vel.any() and not acc.any()
    end_rot, end_pos = rest.end_pose()
    assert np.array_equal(end_rot, r0) and np.array_equal(end_pos, [1.0, -2.0, 3.0])
    # A settle ends exactly at its target attitude, whatever its flow's rounding.
    target = rotation_from_euler(np.radians([0.0, -20.0, 40.0]))
    turn = Flow(0.0, 4.0, "cubic", np.concatenate([np.zeros(3), rotation_log(r0.T @ target)]),
                "body", ("legs", 0))
    settle = _leg([turn], 4.0, r0, settle_rotation=target)
    flown, _, _, _ = settle.state(np.array([4.0]))
    assert math.degrees(np.linalg.norm(rotation_log(flown[:, :, 0].T @ target))) < 1e-9 * DEG
    assert np.array_equal(settle.end_pose()[0], target)  # exactly (a read-only view of it)


def test_the_state_is_clipped_to_the_leg():
    leg = _leg([SCREW], 10.0)
    before, after = leg.state(np.array([-5.0, 0.0])), leg.state(np.array([10.0, 20.0]))
    for a in before + after:
        assert np.array_equal(a[..., 0], a[..., 1])


def test_drive_directions_of_body_and_earth_flows():
    """A body flow's V̂ is its unit twist at every instant; an earth flow's is (Rᵀ Δ̂, 0): at a
    yaw of 90° the earth's x (north) is the body's −y (port)."""
    line = Flow(0.0, 5.0, "cubic", np.array([4.0, 0, 0, 0, 0, 0]), "earth", ("legs", 0))
    twist = Flow(0.0, 5.0, "cubic", np.array([3.0, 0, 0, 0, 0, 4.0]), "body", ("legs", 0))
    leg = _leg([line, twist], 5.0)
    np.testing.assert_array_equal(leg.drive_unit(1), [0.6, 0, 0, 0, 0, 0.8])
    assert leg.drive_unit(0) is None and leg.earth_unit(1) is None
    np.testing.assert_array_equal(leg.earth_unit(0), [1.0, 0, 0])
    yawed = rotation_from_euler(np.radians([0.0, 0.0, 90.0]))[:, :, None]
    np.testing.assert_allclose(leg.drive_direction(0, yawed)[:, 0], [0, -1, 0, 0, 0, 0], atol=1e-15)
    np.testing.assert_array_equal(leg.drive_direction(1, np.repeat(yawed, 2, axis=2)),
                                  np.repeat([[0.6], [0], [0], [0], [0], [0.8]], 2, axis=1))
    np.testing.assert_allclose(in_body_frame(yawed, np.array([0.0, 2.0, 0.0]))[:, 0], [2.0, 0, 0],
                               atol=1e-15)


def test_a_parallel_of_repeated_legs_checks_each_distinct_twist_pair_once(monkeypatch):
    """The fuzz campaign's 10 000 mutants (2026-12-17) found a parallel whose sequence
    repeats two surges 1000 times: checking that its flows commute pair by pair took 2
    million Lie brackets. Identical twists commute exactly and translations always do, so
    the check now visits each distinct pair once (3 here) and none for translations."""
    from types import SimpleNamespace

    calls = []
    real = planning._commute
    monkeypatch.setattr(planning, "_commute", lambda a, b: calls.append(1) or real(a, b))

    def flow(*v):
        return SimpleNamespace(frame="body", vector=np.array(v, dtype=float))

    surge, back = flow(0.5, 0, 0, 0, 0, 0), flow(-0.5, 0, 0, 0, 0, 0)
    assert planning.closed_form([flow(0, 0, 0, 0.1, 0, 0)] + [surge, back] * 1000)  # roll ∥ surge
    assert len(calls) == 3
    calls.clear()
    assert planning.closed_form([flow(0, 0, 2.5, 0, 0, 0)] + [surge, back] * 1000)
    assert calls == []
    assert not planning.closed_form([flow(0, 0, 0, 0, 0, 0.1), surge])  # yaw and surge do not commute


def _body(*v) -> Flow:
    return Flow(0.0, 1.0, "cubic", np.array(v, dtype=float), "body", ("legs", 0))


def test_closed_form_is_chosen_where_the_flows_commute():
    """[ξa, ξb] = (ωa × vb − ωb × va, ωa × ωb): a screw about x with a surge commutes (ω ∥ v),
    a sway does not (x̂ × ŷ ≠ 0); two rotations about one axis commute, about two do not; an
    earth-frame line with no rotation is closed form, with any rotation beside it is not."""
    line = Flow(0.0, 1.0, "cubic", np.array([1.0, 2.0, 0, 0, 0, 0]), "earth", ("legs", 0))
    assert closed_form([_body(1, 0, 0, 0.3, 0, 0), _body(2, 0, 0, 0, 0, 0)])
    assert not closed_form([_body(0, 1, 0, 0.3, 0, 0), _body(0, 0, 0, 0.3, 0, 0)])
    assert closed_form([_body(0, 0, 0, 0, 0.2, 0), _body(0, 0, 0, 0, -0.5, 0)])
    assert not closed_form([_body(0, 0, 0, 0, 0.2, 0), _body(0, 0, 0, 0, 0, 0.2)])
    assert closed_form([line, _body(0, 0, 1, 0, 0, 0)])
    assert not closed_form([line, _body(0, 0, 0, 0, 0, 1e-3)])
    assert closed_form([])


@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=6, max_size=6), st.floats(-2, 2))
def test_a_twist_commutes_with_its_multiples_and_screws_about_its_own_axis(xi, k):
    """Property: [ξ, k ξ] = 0 for every ξ (so a sequence of one twist scaled is closed form)."""
    assert closed_form([_body(*xi), _body(*(k * np.array(xi)))])


def _surge_then_yaw() -> Plan:
    """A 2 m surge on [0, 10] s, then a 90° yaw on [10, 15] s."""
    surge = _leg([Flow(0.0, 10.0, "cubic", np.array([2.0, 0, 0, 0, 0, 0]), "body", ("legs", 0))],
                 10.0)
    yaw = PlannedLeg(index=1, path=("legs", 1), kind="rotate", label="yaw", t0_s=10.0,
                     duration_s=5.0, start_rotation=np.eye(3),
                     start_position_m=np.array([2.0, 0, 0]),
                     flows=(Flow(10.0, 5.0, "cubic", np.array([0, 0, 0, 0, 0, math.pi / 2]), "body",
                                 ("legs", 1)),))
    return Plan((surge, yaw), 15.0)


def test_the_plan_is_sampled_leg_by_leg_with_euler_angles():
    """Two legs: a 2 m surge on [0, 10] s, then a 90° yaw on [10, 15] s. At 10 s (the boundary)
    the plan is at the surge's end, braking (s̈ = −6/T², −0.12 m/s² for the 2 m) and not yet
    turning; at 12.5 s the yaw is half done (cubic: s = 1/2); past its
    end the plan holds the last instant (the state is clipped to the leg)."""
    plan = _surge_then_yaw()
    eta, vel, acc = plan.sample(np.array([5.0, 10.0, 12.5, 30.0]))
    np.testing.assert_allclose(eta[:3].T, [[1.0, 0, 0], [2.0, 0, 0], [2.0, 0, 0], [2.0, 0, 0]],
                               atol=1e-12 * MM)
    np.testing.assert_allclose(np.degrees(eta[5]), [0.0, 0.0, 45.0, 90.0], atol=1e-9 * DEG)
    assert vel[0, 0] == pytest.approx(1.5 * 2.0 / 10.0)  # ṡ(½) = 1.5/T, times the 2 m
    assert vel[5, 2] == pytest.approx(1.5 * (math.pi / 2) / 5.0)
    np.testing.assert_allclose(acc[:, 1], [-0.12, 0, 0, 0, 0, 0], atol=1e-15)
    last = plan.sample(np.array([15.0]))
    for a, b in zip((eta, vel, acc), last):
        assert np.array_equal(a[:, 3], b[:, 0])
    assert not vel[:, 3].any()
    assert plan.duration_s == 15.0 * SECOND


def test_a_turn_then_a_surge_is_integrated_and_moves_along_the_new_bow():
    """A sequence of a yaw (on [0, 4] s) and then a body surge (on [4, 9] s): they do not
    commute, so the leg is integrated (integrate_kinematics); at the end
    the vehicle has turned 90° and then moved 3 m along its new bow, earth y."""
    yaw = Flow(0.0, 4.0, "cubic", np.array([0, 0, 0, 0, 0, math.pi / 2]), "body", ("legs", 0))
    surge = Flow(4.0, 5.0, "quintic", np.array([3.0, 0, 0, 0, 0, 0]), "body", ("legs", 0))
    assert not closed_form([yaw, surge])
    leg = _leg([yaw, surge], 9.0, numeric=True)
    rot, pos = leg.end_pose()
    np.testing.assert_allclose(pos, [0.0, 3.0, 0.0], atol=UM)
    np.testing.assert_allclose(np.degrees(euler_from_rotation(rot)), [0, 0, 90], atol=1e-7 * DEG)
    # Half-way through the yaw the closed form of the yaw alone holds.
    r_half, p_half = se3_exp(yaw.vector[:, None] * 0.5)
    rot_mid, pos_mid, _, _ = leg.state(np.array([2.0]))
    np.testing.assert_allclose(rot_mid[:, :, 0], r_half[:, :, 0], atol=1e-10)
    np.testing.assert_allclose(pos_mid[:, 0], p_half[:, 0], atol=UM)


def test_unsorted_samples_are_each_their_legs_state_in_their_own_order():
    """The samples go to their legs grouped by a stable sort (a mask per leg cost legs ×
    samples: 5 s for 12 000 legs; found by a review); each sample is its leg's state at its
    time, bit for bit what the leg gives for it alone, wherever it stands in the array."""
    plan = _surge_then_yaw()
    surge, yaw = plan.legs
    t = np.array([12.5, 3.0, 30.0, 10.0, 0.0, 14.0, 7.5, 11.0, -1.0])
    eta, vel, acc = plan.sample(t)
    for i, ti in enumerate(t):
        leg = surge if ti <= 10.0 else yaw
        rot, pos, v, a = leg.state(np.array([ti]))
        assert np.array_equal(eta[:3, i], pos[:, 0])
        assert np.array_equal(eta[3:, i], euler_from_rotation(rot)[:, 0])
        assert np.array_equal(vel[:, i], v[:, 0]) and np.array_equal(acc[:, i], a[:, 0])
