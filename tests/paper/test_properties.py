"""Hypothesis properties: time laws, rotations, Coriolis work, impulse of the schedule."""

from __future__ import annotations

import math

import numpy as np
from conftest import NEWTON, mission
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.schedule.continuous import leg_control
from odinc.model.dynamics import VehicleModel, passive_wrench
from odinc.model.kinematics import (
    euler_from_rotation,
    quaternion_to_rotation,
    rotation_exp,
    rotation_from_euler,
    rotation_log,
    rotation_to_quaternion,
    twist_exp,
)

SLOW = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


angles = st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi))


@given(angles)
def test_rotations_orthonormal_and_round_trip(att):
    r = rotation_from_euler(np.array(att))
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(r), 1.0)
    np.testing.assert_allclose(rotation_from_euler(euler_from_rotation(r)), r, atol=1e-10)
    q = rotation_to_quaternion(r)
    np.testing.assert_allclose(quaternion_to_rotation(q), r, atol=1e-12)
    np.testing.assert_allclose(rotation_exp(rotation_log(r)), r, atol=1e-9)


@given(st.tuples(finite, finite, finite), st.tuples(*[st.floats(-6, 6)] * 3), st.floats(0, 1))
def test_twist_flow_is_a_one_parameter_group(v, w, s):
    """exp((s1 + s2) xi) = exp(s1 xi) exp(s2 xi)."""
    xi = np.array([*v, *w])
    r1, p1 = twist_exp(xi, np.array([s]))
    r2, p2 = twist_exp(xi, np.array([1 - s]))
    r, p = twist_exp(xi, np.array([1.0]))
    np.testing.assert_allclose(r1[:, :, 0] @ r2[:, :, 0], r[:, :, 0], atol=1e-9)
    np.testing.assert_allclose(p1[:, 0] + r1[:, :, 0] @ p2[:, 0], p[:, 0], atol=1e-9 * (1 + np.abs(xi).max()))


@given(st.lists(st.floats(-3, 3), min_size=6, max_size=6),
       st.lists(st.floats(1, 500), min_size=6, max_size=6))
def test_coriolis_does_no_work(v, g):
    """v^T C(v) v = 0: without drag and restoring, the passive wrench is power-free."""
    model = VehicleModel(g[0], np.array(g[:3]) * 0.5, g[3:], [0, 0, 0], np.zeros(6), 1.0, 1.0,
                         np.zeros(3), np.zeros(3), restoring=False)
    vel = np.array(v)[:, None]
    power = float(vel[:, 0] @ passive_wrench(model, np.eye(3)[:, :, None], vel)[:, 0])
    assert abs(power) < 1e-9 * (1 + np.abs(vel).max() ** 3 * max(g))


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
        return  # centred mode refuses this (tested in test_schedule)
    c = compile_mission(mission(legs, discretise={"ramp_s": ramp, "ramp_mode": "centred"}))
    s = c.schedule
    impulse = np.trapezoid(s.wrench, s.t_s, axis=1) if hasattr(np, "trapezoid") else np.trapz(s.wrench, s.t_s, axis=1)
    expected = sum(p.wrench * p.duration_s for p in s.plateaus)
    np.testing.assert_allclose(impulse, expected, atol=1e-9 * NEWTON)
    assert abs(s.duration_s - (c.plan.duration_s + ramp)) < 1e-9
