"""odinc/compiler/schedule/plateaus.py: from the continuous control to ODIN's upload schedule
(Eq. 18, spec Section 4), on small derivable cases: the drives and their roots (the
breakpoints), the plateaus as interval means, the knots of both ramp modes, the schedule's
held times and the plan clock."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import NEWTON, PAPER, ROOT, SECOND, compiled_shipped, mission
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from odinc.compiler.build import mission_record, vehicle_model
from odinc.compiler.pipeline import compile_mission
from odinc.compiler.plan.planner import plan_mission
from odinc.compiler.schedule import plateaus
from odinc.compiler.schedule.continuous import leg_control, leg_control_and_hold
from odinc.compiler.schedule.plateaus import (
    Plateau,
    Schedule,
    discretise,
    interval_means,
    leg_breakpoints,
    plan_clock,
)
from odinc.errors import MissionError
from odinc.mission.load import load_mission

TIME_TOL_S = 1e-9
#: The paper's missions and the bulb survey: every leg kind (translate in both frames,
#: rotate, twist-like parallels, sequences, settle, hold; closed-form and integrated).
ALL_LEG_KINDS = [*sorted(PAPER.glob("*.yaml")),
                 ROOT / "missions" / "bulb" / "strategy3-concatenated.yaml"]


def shipped(path):
    """A shipped mission's Eq. 18 compile (the session's cache)."""
    return compiled_shipped(path, "impulse")


def test_insert_knots_formula():
    """(0, 0); per plateau a ramp then the plateau's full length; a final ramp to zero."""
    c = compile_mission(mission([{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 10},
                                 {"kind": "hold", "duration_s": 4}], discretise={"ramp_s": 0.5}))
    s = c.schedule
    p = s.plateaus
    assert len(p) == 3
    expected_t = [0.0]
    t = 0.0
    for q in p:
        t += 0.5
        expected_t.append(t)
        t += q.duration_s
        expected_t.append(t)
    expected_t.append(t + 0.5)
    np.testing.assert_allclose(s.t_s, expected_t, atol=1e-12)
    assert s.duration_s == pytest.approx(14 + 4 * 0.5)
    # hold plateau: restoring compensation at level attitude = (0, 0, W - B... ) -> Z = B - W? no:
    # sigma_hold = -f_r = -(W - B) e_z = (0, 0, 1.3) N at level for ODIN.
    np.testing.assert_allclose(p[2].wrench, [0, 0, 1.3, 0, 0, 0], atol=1e-9 * NEWTON)


def test_centred_mode_times():
    """Centred: ramps [b_i, b_i + r] around the shifted breakpoints; lasts sum T + r."""
    c = compile_mission(mission([{"kind": "translate", "delta_m": [5, 0, 0], "duration_s": 30}],
                                restoring="ignore", discretise={"ramp_mode": "centred"}))
    s = c.schedule
    b = c.breakpoints_s[1]
    np.testing.assert_allclose(s.t_s, [0, 0.9, b, b + 0.9, 30, 30.9], atol=1e-12 * SECOND)


def test_centred_mode_refuses_short_plateaus():
    m = mission([{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 2}],
                discretise={"ramp_mode": "centred", "ramp_s": 0.9})
    with pytest.raises(MissionError) as exc:
        compile_mission(m)
    text = str(exc.value)
    assert "ramp_s" in text and "legs[0]" in text and "lasts" in text


def test_quintic_drive_without_drag_switches_at_half_time():
    """Without drag and restoring, d = m1 s''; quintic s'' = 60u(1 - 3u + 2u^2)/T^2 vanishes
    at u = 0, 1/2, 1: one breakpoint at T/2, and the zeros at the ends give none."""
    m = mission([{"kind": "translate", "delta_m": [2, 0, 0], "duration_s": 10, "profile": "quintic"}],
                restoring="ignore", vehicle={"preset": "odin", "drag": [0, 0, 0, 0, 0, 0]})
    bps = compile_mission(m).breakpoints_s
    np.testing.assert_allclose(bps, [0, 5, 10], atol=1e-9 * SECOND)


class _FakeFlow:
    t0_s, t1_s, duration_s, track = 0.0, 10.0, 10.0, 0


class _FakeLeg:
    flows = (_FakeFlow(),)
    settle_rotation = None
    closed_form = False  # scanned through (the patched) dynamics, not drive_scan's closed form
    t0_s, t1_s, duration_s = 0.0, 10.0, 10.0


@pytest.mark.parametrize(
    "drive, expected",
    [
        (lambda t: t - 5.0, [5.0]),  # a crossing
        (lambda t: (t - 5.0) ** 2, []),  # touches zero: no breakpoint
        (lambda t: (t - 5.0) ** 2 - 1e-14, []),  # a touch blurred by rounding into two roots
        (lambda t: (t - 3.0) * (t - 7.0), [3.0, 7.0]),
        (lambda t: t - 1e-6, []),  # within 1e-6 T of the start: rounding, not a switch
        (lambda t: np.cos(t), [np.pi / 2, 3 * np.pi / 2, 5 * np.pi / 2]),
    ],
)
def test_drive_root_rules(monkeypatch, drive, expected):
    """Spec 4.3: sign changes strictly inside, roots to 1e-9 s; touching zero, or a
    change within 1e-6 T of either end, gives no breakpoint."""
    from odinc.compiler.schedule import plateaus as schedule

    monkeypatch.setattr(schedule, "_legs_drives",
                        lambda model, legs, ts, ks, units=None: [drive(np.asarray(t)) for t in ts])
    (roots,) = schedule.drive_roots(None, _FakeLeg())
    np.testing.assert_allclose(roots, expected, atol=1e-9 * SECOND)


def test_parallel_members_have_their_own_drives():
    """Heave + (surge out, surge back): breakpoints at each member's own switch and at
    the surge reversal; X switches only with the surge drives, Z only with heave."""
    c = compile_mission(mission([{"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [0, 0, 2.5], "duration_s": 5.3},
        {"kind": "sequence", "legs": [
            {"kind": "translate", "delta_m": [-0.5, 0, 0], "duration_s": 2.65},
            {"kind": "translate", "delta_m": [0.5, 0, 0], "duration_s": 2.65}]}]}],
        restoring="ignore"))
    p = c.schedule.plateaus
    assert len(p) == 5
    z_signs = np.sign([q.wrench[2] for q in p])
    assert list(z_signs) == [1, 1, 1, -1, -1]
    # Example-1-like ratio for the heave root: same root fraction as a lone 2.5 m heave.
    lone = compile_mission(mission([{"kind": "translate", "delta_m": [0, 0, 2.5], "duration_s": 5.3}],
                                   restoring="ignore")).breakpoints_s[1]
    assert np.min(np.abs(c.breakpoints_s - lone)) < 1e-9


def test_a_parallel_member_that_ends_gives_no_breakpoint():
    """Spec 4.3: breakpoints are the leg's ends and drive sign changes only. A 30 deg yaw over
    10 s beside a 5 m surge over 30 s: the yaw drive brakes to rest at 10 s and is zero
    after (no sign change), so there are three plateaus (surge switch, yaw switch) and the
    mission lasts 30 + 4 x 0.9 s; the impulse over the plateau that spans 10 s is still
    kept (quadrature split at the member's end)."""
    from scipy.integrate import quad

    c = compile_mission(mission([{"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [5, 0, 0], "duration_s": 30},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 10}]}]))
    bps = c.breakpoints_s
    assert bps.size == 4 and not np.any(np.abs(bps - 10.0) < 1e-6)
    assert c.schedule.duration_s == pytest.approx(30 + 4 * 0.9)
    leg = c.plan.legs[0]
    p = next(q for q in c.schedule.plateaus if q.t0_s < 10.0 < q.t1_s)
    for k in (0, 5):
        pieces = [quad(lambda t, k=k: leg_control(c.model, leg, np.array([t]))[k, 0], a, b,
                       epsabs=1e-11, limit=200)[0] for a, b in ((p.t0_s, 10.0), (10.0, p.t1_s))]
        assert abs(p.wrench[k] * p.duration_s - sum(pieces)) < 1e-7 * NEWTON


def test_sequence_inside_parallel_switches_at_the_reversal():
    """The surge out-and-back member brakes (+X) until 2.65 s and accelerates (+X, now along
    +x) after: its drive changes sign at the reversal, which is a breakpoint, exactly."""
    c = compile_mission(mission([{"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [0, 0, 2.5], "duration_s": 5.3},
        {"kind": "sequence", "legs": [
            {"kind": "translate", "delta_m": [-0.5, 0, 0], "duration_s": 2.65},
            {"kind": "translate", "delta_m": [0.5, 0, 0], "duration_s": 2.65}]}]}]))
    assert np.any(c.breakpoints_s == 2.65)


def test_plateau_times_are_knots_holding_the_plateau_value():
    for stem, mode in (("strategy3-concatenated", "insert"), ("strategy2-top-survey", "centred")):
        m = load_mission(PAPER / f"{stem}.yaml").mission
        m = m.with_discretise(ramp_mode=mode)
        s = compile_mission(m).schedule
        for (a, b), p in zip(s.plateau_times_s, s.plateaus):
            for t in (a, b):
                k = int(np.argmin(np.abs(s.t_s - t)))
                assert abs(s.t_s[k] - t) < TIME_TOL_S and np.array_equal(s.wrench[:, k], p.wrench)


def test_the_batched_drives_are_each_legs_own_drive_bit_for_bit():
    """Oracle: a leg's drive (σ − σ_hold) · V̂ computed alone from PlannedLeg.state
    (leg_control_and_hold and drive_direction, one einsum per leg) against the drives of
    all legs at once, at sample counts of 1 (einsum sums one column as a dot product, in
    another order than a wider array's columns) to 40, with flows inactive (−1) between."""
    # Oblique directions: a drive of several components, whose sum's order shows.
    oblique = mission([
        {"kind": "translate", "delta_m": [0.967, -0.4, -1.26], "frame": "earth", "duration_s": 8.24},
        {"kind": "twist", "linear_m": [1.306, 1.694, 1.651], "angular_deg": [0, 0, -24.4], "duration_s": 7.94},
        {"kind": "translate", "delta_m": [-0.644, -1.989, -0.475], "duration_s": 10.25, "profile": "quintic"},
        {"kind": "parallel", "legs": [
            {"kind": "translate", "delta_m": [0.3, -0.131, 0.1], "frame": "earth", "duration_s": 6.0},
            {"kind": "translate", "delta_m": [0.5, 0.7, 0], "duration_s": 9.0}]},
    ], start={"position_m": [0, 0, 5], "attitude_deg": [0, 0, 130]})
    cases = [(c.model, c.plan) for c in map(shipped, ALL_LEG_KINDS)] + [
        (vehicle_model(oblique), plan_mission(mission_record(oblique)))]
    for model, plan in cases:
        legs = [leg for leg in plan.legs if leg.flows]
        rng = np.random.default_rng(len(legs))
        times = [np.sort(rng.uniform(leg.t0_s, leg.t1_s, int(rng.integers(1, 40)))) for leg in legs]
        times += [np.array([0.5 * (leg.t0_s + leg.t1_s)]) for leg in legs]  # alone at one point
        ks = [rng.integers(-1, len(leg.flows), t.size) for leg, t in zip(legs, times)]
        ks[len(legs):] = [np.zeros(1, dtype=int) for _ in legs]
        legs = legs + legs
        together = plateaus._legs_drives(model, legs, times, ks)
        for leg, t, k, got in zip(legs, times, ks, together):
            sigma, hold, rot = leg_control_and_hold(model, leg, t)
            push = sigma - hold
            alone = np.zeros(t.size)
            for flow in sorted(set(k.tolist()) - {-1}):
                sel = k == flow
                alone[sel] = np.einsum("in,in->n", push[:, sel], leg.drive_direction(flow, rot[:, :, sel]))
            assert got.tobytes() == alone.tobytes(), leg.label


SLOW = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
leg_strategy = st.one_of(
    st.builds(lambda d, t, p: {"kind": "translate", "delta_m": list(d), "duration_s": t, "profile": p},
              st.tuples(*[st.floats(-4, 4)] * 3).filter(lambda d: max(map(abs, d)) > 0.1),
              st.floats(3, 40), st.sampled_from(["cubic", "quintic"])),
    st.builds(lambda a, ang, t: {"kind": "rotate", "axis": a, "angle_deg": ang, "duration_s": t},
              st.sampled_from(["roll", "pitch", "yaw"]), st.floats(5, 80), st.floats(3, 30)),
    st.builds(lambda d, t: {"kind": "translate", "delta_m": list(d), "frame": "earth", "duration_s": t},
              st.tuples(*[st.floats(-4, 4)] * 3).filter(lambda d: max(map(abs, d)) > 0.1),
              st.floats(3, 40)),
)


@SLOW
@given(st.lists(leg_strategy, min_size=1, max_size=3), st.floats(-25, 25))
def test_each_plateau_keeps_its_intervals_impulse(legs, pitch):
    """Eq. 18: plateau * length = int sigma dt over its interval, every component.

    The integral is computed independently by adaptive quadrature (scipy.quad)."""
    from scipy.integrate import quad

    c = compile_mission(mission(legs, start={"position_m": [0, 0, 2], "attitude_deg": [0, pitch, 0]}))
    for p in c.schedule.plateaus:
        leg = c.plan.legs[p.leg_index]
        for k in range(6):
            val, _ = quad(lambda t, k=k, leg=leg: leg_control(c.model, leg, np.array([t]))[k, 0], p.t0_s, p.t1_s,
                          epsabs=1e-10, epsrel=1e-10, limit=200)
            assert abs(p.wrench[k] * p.duration_s - val) < 1e-6 * NEWTON


@SLOW
@given(st.lists(leg_strategy, min_size=1, max_size=3), st.floats(0.2, 1.5))
def test_centred_mode_keeps_every_components_total_impulse(legs, ramp):
    """Centred ramps: the knots' piecewise-linear impulse equals sum_j P_j T_j exactly,
    and the mission lasts sum T + ramp."""
    m_ins = mission(legs, discretise={"ramp_s": ramp})
    c_ins = compile_mission(m_ins)
    if min(p.duration_s for p in c_ins.schedule.plateaus) < ramp:
        return  # centred mode refuses this (test_centred_mode_refuses_short_plateaus)
    c = compile_mission(mission(legs, discretise={"ramp_s": ramp, "ramp_mode": "centred"}))
    s = c.schedule
    impulse = np.trapezoid(s.wrench, s.t_s, axis=1) if hasattr(np, "trapezoid") else np.trapz(s.wrench, s.t_s, axis=1)
    expected = sum(p.wrench * p.duration_s for p in s.plateaus)
    np.testing.assert_allclose(impulse, expected, atol=1e-9 * NEWTON)
    assert abs(s.duration_s - (c.plan.duration_s + ramp)) < 1e-9


# --- the knots of both ramp modes, on plateaus given ------------------------------------------

#: A plan of one leg, as discretise reads it (its legs' paths and labels, for messages).
ONE_LEG = type("OnePlan", (), {"legs": (type("Leg", (), {"path": ("legs", 0),
                                                         "label": "surge (legs[0])"})(),)})()


def given_plateaus(monkeypatch, durations) -> list:
    """discretise's plateaus replaced by plateaus of these lengths back to back from 0 s, of
    the values 1, 2, 3, ... in every component."""
    t = np.concatenate([[0.0], np.cumsum(durations)])
    made = [Plateau(float(a), float(b), np.full(6, i + 1.0), 0)
            for i, (a, b) in enumerate(itertools.pairwise(t))]
    monkeypatch.setattr(plateaus, "legs_plateaus", lambda model, legs: made)
    return made


def test_insert_mode_puts_a_ramp_before_every_plateau_and_one_to_zero_at_the_end(monkeypatch):
    """Plateaus of 2 s and 3 s, ramps of 0.5 s: knots 0 | 0.5, 2.5 | 3.0, 6.0 | 6.5, the
    values 0, 1, 1, 2, 2, 0; the schedule's arrays are read-only."""
    given_plateaus(monkeypatch, [2.0, 3.0])
    s = discretise(None, ONE_LEG, 0.5, "insert")
    np.testing.assert_allclose(s.t_s, [0, 0.5, 2.5, 3.0, 6.0, 6.5], atol=1e-15 * SECOND)
    assert s.wrench[0].tolist() == [0, 1, 1, 2, 2, 0] and s.wrench.shape == (6, 6)
    assert not s.t_s.flags.writeable and not s.wrench.flags.writeable
    assert (s.ramp_s, s.mode, s.duration_s) == (0.5, "insert", 6.5)
    np.testing.assert_allclose(s.plateau_times_s, [[0.5, 2.5], [3.0, 6.0]], atol=1e-15 * SECOND)


def test_centred_mode_holds_from_a_ramp_after_each_breakpoint_and_merges_equal_knots(monkeypatch):
    """Plateaus of 2, 0.5 and 3 s, ramps of 0.5 s: plateau i is held from its start + 0.5 s to
    its end, so the 0.5 s one is held at the one instant 2.5 s, whose two knots become one
    (the first's value); the schedule lasts Σ T + ramp_s = 6 s."""
    given_plateaus(monkeypatch, [2.0, 0.5, 3.0])
    s = discretise(None, ONE_LEG, 0.5, "centred")
    np.testing.assert_allclose(s.t_s, [0, 0.5, 2.0, 2.5, 3.0, 5.5, 6.0], atol=1e-15 * SECOND)
    assert s.wrench[3].tolist() == [0, 1, 1, 2, 3, 3, 0]
    np.testing.assert_allclose(s.plateau_times_s, [[0.5, 2.0], [2.5, 2.5], [3.0, 5.5]],
                               atol=1e-15 * SECOND)


def test_centred_mode_names_the_short_plateau_and_an_unknown_mode_is_refused(monkeypatch):
    given_plateaus(monkeypatch, [2.0, 0.4, 3.0])
    with pytest.raises(MissionError) as info:
        discretise(None, ONE_LEG, 0.5, "centred")
    (problem,) = info.value.problems
    assert problem.path == ("legs", 0)
    assert problem.message == (
        "centred ramps need every plateau at least ramp_s = 0.5 s long; the plateau "
        "2.000–2.400 s of surge (legs[0]) lasts 0.400 s (use ramp_mode: insert, a shorter "
        "ramp_s, or a longer leg)")
    with pytest.raises(ValueError, match="unknown ramp mode 'middle'"):
        discretise(None, ONE_LEG, 0.5, "middle")


def test_the_schedule_is_linear_between_knots_and_zero_outside():
    """Between knots the wrench is interpolated linearly; before the first knot and after the
    last it is zero, even where the knots' own values are not (knots made up here)."""
    s = Schedule(np.array([0.0, 1.0, 3.0, 4.0]),
                 np.array([[1.0, 2.0, 2.0, 0.5]] + [[0.0, -1.0, -1.0, 0.0]] * 5), (), 1.0, "insert")
    w = s.at(np.array([-1.0, 0.5, 2.0, 3.5, 4.0, 9.0]))
    assert w.shape == (6, 6)
    np.testing.assert_allclose(w[0], [0.0, 1.5, 2.0, 1.25, 0.5, 0.0], atol=1e-15 * NEWTON)
    np.testing.assert_allclose(w[5], [0.0, -0.5, -1.0, -0.5, 0.0, 0.0], atol=1e-15 * NEWTON)


def test_the_plan_clock_without_a_schedule_and_with_centred_ramps():
    """τ = t without a schedule (or without plateaus), τ = t − ramp_s/2 with centred ramps,
    both within [0, plan duration] (the insert clock is the docstring's example)."""
    t = [-1.0, 0.2, 5.0, 12.0]
    assert plan_clock(None, 10.0, t).tolist() == [0.0, 0.2, 5.0, 10.0]
    empty = Schedule(np.zeros(1), np.zeros((6, 1)), (), 0.9, "insert")
    assert plan_clock(empty, 10.0, t).tolist() == [0.0, 0.2, 5.0, 10.0]
    centred = Schedule(np.zeros(1), np.zeros((6, 1)), (Plateau(0.0, 10.0, np.zeros(6), 0),), 0.4,
                       "centred")
    np.testing.assert_allclose(plan_clock(centred, 10.0, t), [0.0, 0.0, 4.8, 10.0],
                               atol=1e-15 * SECOND)


# --- the interval means and the breakpoints ---------------------------------------------------


def test_gauss_legendre_nodes_are_numpys_and_integrate_degree_95_exactly():
    """Oracle: numpy.polynomial.legendre.leggauss; 48 nodes integrate x^94 exactly: 2/95."""
    from numpy.polynomial.legendre import leggauss

    x, w = plateaus._gauss_legendre(plateaus.QUADRATURE_NODES)
    x_ref, w_ref = leggauss(plateaus.QUADRATURE_NODES)
    np.testing.assert_allclose(x, x_ref, atol=1e-14)
    np.testing.assert_allclose(w, w_ref, atol=1e-14)
    assert float(w @ x**94) == pytest.approx(2 / 95, rel=1e-12)
    assert float(w @ x**95) == pytest.approx(0.0, abs=1e-15)


def test_a_surges_plateaus_are_its_mean_force_either_side_of_the_switch():
    """A 2 m surge in 10 s, cubic, without drag or restoring: σ_X = (m + M_f^u) L s̈ changes
    sign at T/2 only (s̈ = (6 − 12u)/T²), so the breakpoints are 0, 5, 10 s; the mean of
    σ_X over [0, 5] s is (m + M_f^u) L ṡ(T/2)/(T/2) = 3 (m + M_f^u) L/T² and its opposite
    after; the other components are zero."""
    m = mission([{"kind": "translate", "delta_m": [2, 0, 0], "duration_s": 10}], restoring="ignore",
                vehicle={"preset": "odin", "drag": [0, 0, 0, 0, 0, 0]})
    model, (leg,) = vehicle_model(m), plan_mission(mission_record(m)).legs
    bps = leg_breakpoints(model, leg)
    np.testing.assert_allclose(bps, [0, 5, 10], atol=1e-9 * SECOND)
    means = interval_means(model, leg, bps)
    force = 3 * float(model.generalized_mass[0]) * 2.0 / 100
    np.testing.assert_allclose(means[0], [force, -force], rtol=1e-12)
    assert np.abs(means[1:]).max() < 1e-12 * NEWTON


def test_legs_that_drive_nothing_break_only_at_their_ends():
    """A hold has no drive and a settle's control is its target's hold wrench: neither has a
    breakpoint inside, and each is one plateau."""
    m = mission([{"kind": "hold", "duration_s": 4},
                 {"kind": "settle", "attitude_deg": [0, 20, 0], "duration_s": 6}])
    model, plan = vehicle_model(m), plan_mission(mission_record(m))
    assert [leg_breakpoints(model, leg).tolist() for leg in plan.legs] == [[0, 4], [4, 10]]
    assert [p.leg_index for p in plateaus.leg_plateaus(model, plan.legs[1])] == [1]


def test_a_tracks_flow_is_active_from_its_start_to_before_its_end_and_the_last_to_its_end():
    """Flows 0 on [0, 2] s and 1 on [3, 5] s of one track: at 2 s the first has ended (its
    successor's rule: t < t1) and none runs until 3 s; the last flow runs at its end, 5 s."""
    def flow(t0, t1):
        return type("F", (), {"t0_s": t0, "t1_s": t1, "track": 0})()

    leg = type("L", (), {"flows": (flow(3.0, 5.0), flow(0.0, 2.0))})()
    (members,) = plateaus._tracks(leg)
    assert members.tolist() == [1, 0]  # in time order
    t = np.array([0.0, 1.99, 2.0, 2.5, 3.0, 5.0, 6.0])
    assert plateaus._active_flow(leg, members, t).tolist() == [1, 1, -1, -1, 0, 0, -1]
