"""odinc.model.kinematics: rotations, Euler angles, quaternions and exp on SE(3).

References, each independent of the module: the elementary rotations and quaternion
products written here, closed-form flows (a circle, a helix), scipy's matrix exponential
(``scipy.linalg.expm``) of so(3) and se(3) matrices built here, numpy's cross product,
and group properties (Hypothesis).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import expm

from odinc.model.kinematics import (
    cross,
    euler_from_rotation,
    quaternion_to_rotation,
    rotation_exp,
    rotation_from_euler,
    rotation_log,
    rotation_logs,
    rotation_to_quaternion,
    se3_exp,
    skew,
    twist_exp,
)

M = 1.0
RAD = 1.0
UNIT = 1.0  # rotation matrices and quaternions are dimensionless

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
angles = st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi))


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def hat(w) -> np.ndarray:
    """ŵ written out here (the oracle's own, not the module's skew)."""
    x, y, z = w
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def se3_matrix(twist) -> np.ndarray:
    """The 4×4 matrix of ξ = (ν, Ω) in se(3): [[Ω̂, ν], [0, 0]]."""
    out = np.zeros((4, 4))
    out[:3, :3] = hat(twist[3:])
    out[:3, 3] = twist[:3]
    return out


AXIS = np.array([1.0, -2.0, 0.5]) / math.sqrt(5.25)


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


def test_rotation_from_euler_is_rz_ry_rx_and_maps_body_to_earth():
    """R = Rz(ψ) Ry(θ) Rx(φ), the elementary rotations written here; a stack (3, N) gives
    each column's. With z down, a pitch up (θ > 0) turns the bow (body x) upwards: its
    earth z becomes −sin θ."""
    attitude = np.array([[0.4, -2.0, 0.0], [-0.7, 1.2, 0.3], [2.5, 0.1, 0.0]])
    stack = rotation_from_euler(attitude)
    assert stack.shape == (3, 3, 3)
    for n in range(3):
        phi, theta, psi = attitude[:, n]
        expected = rz(psi) @ ry(theta) @ rx(phi)
        np.testing.assert_allclose(rotation_from_euler(attitude[:, n]), expected, atol=1e-15)
        np.testing.assert_allclose(stack[:, :, n], expected, atol=1e-15)
    bow = stack[:, :, 2] @ [1.0, 0.0, 0.0]
    assert bow[2] == pytest.approx(-math.sin(0.3), abs=1e-15)


def test_euler_angles_lie_in_their_ranges_and_survive_gimbal_lock():
    """θ ∈ [−π/2, π/2] and φ, ψ ∈ (−π, π] for any rotation (a half turn about x reads as
    φ = π, not −π); at θ = ±90° roll and yaw are not unique, but the angles read back still
    make the same rotation."""
    rng = np.random.default_rng(21)
    rotations = rotation_exp(rng.uniform(-3.0, 3.0, (3, 200)))
    phi, theta, psi = euler_from_rotation(rotations)
    assert np.all(np.abs(theta) <= math.pi / 2)
    assert np.all((phi > -math.pi) & (phi <= math.pi))
    assert np.all((psi > -math.pi) & (psi <= math.pi))
    for n in range(0, 200, 20):
        np.testing.assert_allclose(rotation_from_euler(euler_from_rotation(rotations[:, :, n])),
                                   rotations[:, :, n], atol=1e-12)
    assert euler_from_rotation(rx(math.pi))[0] == math.pi
    for pitch in (math.pi / 2, -math.pi / 2):
        locked = rotation_from_euler(np.array([0.3, pitch, -1.1]))
        read = euler_from_rotation(locked)
        assert read[1] == pytest.approx(pitch, abs=1e-7 * RAD)
        np.testing.assert_allclose(rotation_from_euler(read), locked, atol=1e-8 * UNIT)


def test_skew_is_the_cross_product_and_cross_broadcasts():
    """ŵ z = w × z and ŵᵀ = −ŵ, for one vector or a stack (3, N); ``cross`` is numpy's cross
    product along the first axis, broadcasting a (3, 1) against a (3, N)."""
    rng = np.random.default_rng(22)
    w, z = rng.normal(size=(3, 5)), rng.normal(size=(3, 5))
    hats = skew(w)
    assert hats.shape == (3, 3, 5)
    for n in range(5):
        np.testing.assert_allclose(hats[:, :, n] @ z[:, n], np.cross(w[:, n], z[:, n]), atol=1e-15)
        np.testing.assert_array_equal(skew(w[:, n]), hats[:, :, n])
    np.testing.assert_array_equal(hats, -hats.transpose(1, 0, 2))
    np.testing.assert_allclose(cross(w, z), np.cross(w, z, axis=0), atol=1e-15)
    np.testing.assert_allclose(cross(w[:, :1], z), np.cross(w[:, :1], z, axis=0), atol=1e-15)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 5e-5, 0.3, 2.0, math.pi - 1e-6, math.pi])
def test_rotation_exp_is_the_matrix_exponential(angle):
    """Rodrigues' formula against scipy's expm of ŵ, on both sides of the small-angle
    series (below 1e-4 rad) and up to a half turn; one vector and a stack alike."""
    w = angle * AXIS
    expected = expm(hat(w))
    np.testing.assert_allclose(rotation_exp(w), expected, atol=1e-15)
    stack = rotation_exp(np.stack([w, -w], axis=1))
    np.testing.assert_allclose(stack[:, :, 0], expected, atol=1e-15)
    np.testing.assert_allclose(stack[:, :, 1], expected.T, atol=1e-15)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 5e-5, 0.3, math.pi / 2 + 0.01, math.pi - 1e-4,
                                   math.pi - 1e-7])
def test_rotation_log_inverts_exp_to_rounding_on_every_branch(angle):
    """log(exp(w)) = w for |w| < π: the series below 1e-4 rad, the vee formula, and past a
    quarter turn the axis from the symmetric part, which keeps full precision towards a
    half turn (the vee formula w sin⁻¹ loses ~1e-9 rad at π − 1e-7). ``rotation_logs``
    takes the same branches column by column."""
    w = angle * AXIS
    r = rotation_exp(w)
    np.testing.assert_allclose(rotation_log(r), w, rtol=1e-12, atol=1e-15 * RAD)
    stack = np.stack([r, r.T, np.eye(3)], axis=2)
    np.testing.assert_allclose(rotation_logs(stack), np.stack([w, -w, np.zeros(3)], axis=1),
                               rtol=1e-12, atol=1e-15 * RAD)


def test_a_half_turn_logs_to_an_angle_of_pi_about_its_axis():
    """At exactly π the axis's sign is free: the log is ±π e, and exp gives R back."""
    r = rotation_exp(math.pi * AXIS)
    w = rotation_log(r)
    assert np.linalg.norm(w) == pytest.approx(math.pi, abs=1e-12 * RAD)
    assert abs(abs(float(w @ AXIS)) - math.pi) < 1e-12 * RAD
    np.testing.assert_allclose(rotation_exp(w), r, atol=1e-15)
    np.testing.assert_allclose(rotation_logs(r[:, :, None])[:, 0], w, atol=1e-15 * RAD)


def test_the_flow_of_a_turning_surge_is_a_circle_and_of_a_turning_heave_a_helix():
    """ξ = (v, 0, 0 | 0, 0, ω): the bow turns at ω while moving at v, a circle of radius
    v/ω: p(s) = (v/ω) (sin ωs, 1 − cos ωs, 0), R = Rz(ωs). ξ = (0, 0, v | 0, 0, ω): heave
    along the turning axis, a straight line along z, p = (0, 0, v s). ξ = (ν, 0): a line."""
    v, omega = 0.8, 0.5
    s = np.array([0.0, 0.7, 2.0, 9.0])
    rot, pos = twist_exp(np.array([v, 0.0, 0.0, 0.0, 0.0, omega]), s)
    expected = (v / omega) * np.array([np.sin(omega * s), 1.0 - np.cos(omega * s), 0.0 * s])
    np.testing.assert_allclose(pos, expected, atol=1e-15 * M)
    for n, sn in enumerate(s):
        np.testing.assert_allclose(rot[:, :, n], rz(omega * sn), atol=1e-15)
    _, helix = twist_exp(np.array([0.0, 0.0, v, 0.0, 0.0, omega]), s)
    np.testing.assert_allclose(helix, np.array([0.0 * s, 0.0 * s, v * s]), atol=1e-15 * M)
    rot, line = twist_exp(np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0]), s)
    np.testing.assert_allclose(line, np.outer([0.3, -0.2, 0.1], s), atol=1e-15 * M)
    np.testing.assert_array_equal(rot, np.repeat(np.eye(3)[:, :, None], s.size, axis=2))


@pytest.mark.parametrize("angle", [0.0, 3e-5, 0.4, 2.5])
def test_se3_exp_is_the_matrix_exponential_of_the_twist(angle):
    """exp on SE(3) against scipy's expm of the 4×4 se(3) matrix, on both sides of the
    small-angle series, per sample of a (6, N) stack; ``twist_exp`` is ``se3_exp`` of s ξ."""
    rng = np.random.default_rng(23)
    twists = np.concatenate([rng.normal(size=(3, 3)), angle * np.stack([AXIS, -AXIS, AXIS[::-1]],
                                                                       axis=1)])
    rot, pos = se3_exp(twists)
    for n in range(3):
        g = expm(se3_matrix(twists[:, n]))
        np.testing.assert_allclose(rot[:, :, n], g[:3, :3], atol=1e-14)
        np.testing.assert_allclose(pos[:, n], g[:3, 3], atol=1e-14 * M)
    flow_rot, flow_pos = twist_exp(twists[:, 0], 2.0)
    np.testing.assert_array_equal(flow_rot[:, :, 0], se3_exp(2.0 * twists[:, :1])[0][:, :, 0])
    np.testing.assert_array_equal(flow_pos[:, 0], se3_exp(2.0 * twists[:, :1])[1][:, 0])


def test_a_quaternion_is_the_rotation_by_its_half_angle():
    """q = (cos α/2, sin α/2 e) is the rotation by α about e, for one quaternion and a
    stack (4, N); a product of quaternions (written here) is the product of rotations."""
    alphas = np.array([0.0, 0.5, 2.0, math.pi, 4.0])
    q = np.vstack([np.cos(alphas / 2), np.outer(AXIS, np.sin(alphas / 2))])
    stack = quaternion_to_rotation(q)
    for n, alpha in enumerate(alphas):
        np.testing.assert_allclose(stack[:, :, n], expm(hat(alpha * AXIS)), atol=1e-15)
        np.testing.assert_array_equal(quaternion_to_rotation(q[:, n]), stack[:, :, n])
    a, b = q[:, 1], q[:, 2]
    product = np.concatenate([[a[0] * b[0] - a[1:] @ b[1:]],
                              a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:])])
    np.testing.assert_allclose(quaternion_to_rotation(product), stack[:, :, 1] @ stack[:, :, 2],
                               atol=1e-15)


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("elementary, other", [
    (rz, rx),  # small (0.2 rad): the trace is the largest candidate
    (rx, rz),  # about x nearly half a turn: R00 is
    (ry, rx),  # R11 is
    (rz, ry),  # R22 is
])
def test_rotation_to_quaternion_on_every_branch_of_shepperds_method(elementary, other, sign):
    """Each of the four candidates (trace, R00, R11, R22) in turn is the largest, with
    either sense of rotation: the quaternion is the half-angle one of the axis-angle
    closed form (cos α/2, sin α/2 e) up to its sign, unit, with q_w ≥ 0, and gives the
    rotation back."""
    angle = sign * (0.2 if elementary is rz and other is rx else math.pi - 0.05)
    rotation = elementary(angle) @ other(0.02)
    q = rotation_to_quaternion(rotation)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-15 * UNIT
    assert q[0] >= 0.0
    np.testing.assert_allclose(quaternion_to_rotation(q), rotation, atol=1e-15)
    w = rotation_log(rotation)
    half = np.concatenate([[math.cos(np.linalg.norm(w) / 2)],
                           math.sin(np.linalg.norm(w) / 2) * w / np.linalg.norm(w)])
    np.testing.assert_allclose(q, half if half[0] >= 0 else -half, atol=1e-15 * UNIT)


def test_a_half_turn_has_a_quaternion_with_no_scalar_part():
    q = rotation_to_quaternion(rx(math.pi))
    np.testing.assert_allclose(np.abs(q), [0.0, 1.0, 0.0, 0.0], atol=1e-15 * UNIT)
    np.testing.assert_allclose(quaternion_to_rotation(q), rx(math.pi), atol=1e-15)
