"""Hypothesis properties: time laws, rotations, Coriolis work, impulse of the schedule."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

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
