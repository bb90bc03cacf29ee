"""Discretisation rules of spec Section 4 on small, derivable cases."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import NEWTON, SECOND, mission
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.schedule.roots import refine_roots
from odinc.errors import MissionError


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


def test_root_refinement_converges():
    roots = refine_roots(lambda x, _: x**3 - 2.0, np.array([1.0, -3.0]), np.array([2.0, 5.0]),
                         np.array([-1.0, -29.0]), np.array([6.0, 123.0]), tol=1e-11)
    np.testing.assert_allclose(roots, [2 ** (1 / 3)] * 2, atol=1e-10)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(1e-3, 20), st.integers(0, 3),
                          st.sampled_from(["cubic", "step", "flat", "sin"])), min_size=1, max_size=12),
       st.booleans())
def test_few_brackets_refine_as_the_arrays_bit_for_bit(brackets, grouped):
    """Oracle: the array iteration (forced for every size). On a few brackets refine_roots
    iterates on floats; its roots, and every point and mask it evaluates, are the arrays'
    bit for bit, for smooth roots, jumps (where regula falsi stalls and bisects), functions
    with an exact zero on the bracket and groups refined together."""
    import odinc.compiler.schedule.roots as numeric

    def f(kind, centre):
        return {"cubic": lambda x: (x - centre) ** 3 + 0.1 * (x - centre),
                "step": lambda x: np.where(x < centre, -1.0, 2.0),
                "flat": lambda x: np.where(np.abs(x - centre) < 0.3, 0.0, x - centre),
                "sin": lambda x: np.sin(x - centre)}[kind]

    lo = np.array([a - w for a, w, _, _ in brackets])
    hi = np.array([a + 1.7 * w for a, w, _, _ in brackets])
    funs = [f(kind, a) for a, _, _, kind in brackets]
    f_lo = np.array([g(np.array([x]))[0] for g, x in zip(funs, lo)])
    f_hi = np.array([g(np.array([x]))[0] for g, x in zip(funs, hi)])
    groups = np.array([g for _, _, g, _ in brackets]) if grouped else None

    def run(few):
        calls = []

        def fun(x, which):
            calls.append((x.tobytes(), np.asarray(which).tobytes()))
            idx = np.flatnonzero(which)
            return np.array([funs[i](np.array([v]))[0] for i, v in zip(idx, x)])

        old = numeric.FEW_BRACKETS
        numeric.FEW_BRACKETS = few
        try:
            roots = refine_roots(fun, lo, hi, f_lo, f_hi, tol=1e-9, groups=groups)
        finally:
            numeric.FEW_BRACKETS = old
        return roots.tobytes(), calls

    assert run(64) == run(-1)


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

    from odinc.compiler.schedule.continuous import leg_control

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
