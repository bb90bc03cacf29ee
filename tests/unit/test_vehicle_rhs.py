"""odinc.integrate.vehicle_rhs: the 13-state right-hand side and the DOP853 steps on it.

References, each independent of the module: the right-hand side of tests/conftest.py
(written out there with kinematics' rotation and the model's forward dynamics), scipy's
DOP853 step on it, quaternion products and Euler rotations written here, and closed forms
for where a drag sign change falls in a step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import independent_rhs
from scipy.integrate import solve_ivp

from odinc.integrate.controls import YawPD
from odinc.integrate.vehicle_rhs import (
    BatchRightHandSide,
    PerRunRightHandSide,
    SingleRightHandSide,
    _kink_fraction,
    _predicted_crossing,
)
from odinc.integrate.vehicle_rhs import quaternion_from_euler as _quaternion_from_euler
from odinc.mission.presets import ODIN
from odinc.model.dynamics import VehicleModel, forward_dynamics
from odinc.model.kinematics import (
    euler_from_rotation,
    quaternion_to_rotation,
    rotation_from_euler,
    rotation_to_quaternion,
)

UNIT = 1.0  # states mix m, m/s, rad/s and a dimensionless quaternion: compared as numbers
SECOND = 1.0


def odin(**changes) -> VehicleModel:
    """ODIN (the paper's Table 1; rotational drag provisional), with changes."""
    return VehicleModel(**{**ODIN, **changes})


def hamilton(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The quaternion product a ⊗ b, scalar first."""
    aw, av = a[0], a[1:]
    bw, bv = b[0], b[1:]
    return np.concatenate([[aw * bw - av @ bv], aw * bv + bw * av + np.cross(av, bv)])


def random_state(rng, scale_q: float = 1.0) -> np.ndarray:
    """A state (13, 1): position, a quaternion of norm ``scale_q``, a body twist."""
    y = rng.normal(size=(13, 1))
    y[3:7] *= scale_q / np.linalg.norm(y[3:7])
    return y


def test_start_quaternion_is_the_start_attitude():
    """Euler → quaternion agrees with kinematics' Euler → R → quaternion."""
    rng = np.random.default_rng(3)
    att = rng.uniform([-np.pi, -np.pi / 2, -np.pi], [np.pi, np.pi / 2, np.pi], (20, 3)).T
    q = _quaternion_from_euler(att)
    for i in range(att.shape[1]):
        np.testing.assert_allclose(
            q[:, i], rotation_to_quaternion(rotation_from_euler(att[:, i])), atol=1e-12
        )


def test_the_start_quaternion_is_the_product_of_the_three_half_angle_rotations():
    """q = q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ), each q_e(α) = (cos α/2, sin α/2 e), with q_w ≥ 0: a
    yaw of 270° has q_w = cos 135° < 0 before the sign is turned, and is then the
    quaternion of a yaw of −90°."""
    phi, theta, psi = 0.3, -1.1, 2.5
    qx = np.array([math.cos(phi / 2), math.sin(phi / 2), 0.0, 0.0])
    qy = np.array([math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0])
    qz = np.array([math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)])
    attitudes = np.array([[phi, 0.0], [theta, 0.0], [psi, math.radians(270.0)]])
    got = _quaternion_from_euler(attitudes)
    np.testing.assert_allclose(got[:, 0], hamilton(hamilton(qz, qy), qx), atol=1e-15)
    half = math.sqrt(0.5)
    np.testing.assert_allclose(got[:, 1], [half, 0.0, 0.0, -half], atol=1e-15)


@pytest.mark.parametrize("scale_q", [1.0, 0.6, 1.7])
def test_the_right_hand_side_is_the_independent_one_for_any_nonzero_quaternion(scale_q):
    """ẏ of a batch (13, K) is tests/conftest.py's ẏ = (R ν, ½ q ⊗ (0, Ω), v̇) column by
    column. The rotation is taken from q / |q| and q̇ is linear in q: for a quaternion of
    norm s (as between steps, which renormalise only at their ends) ṗ and v̇ are those of
    q / s and q̇ is s times theirs."""
    rng = np.random.default_rng(8)
    model = odin(cg_m=(0.01, -0.02, 0.03), drag=(231.0, 240.0, 250.0, 3.0, 4.0, 5.0))
    y = np.concatenate([random_state(rng, scale_q) for _ in range(4)], axis=1)
    sigma = rng.normal(0.0, 20.0, (6, 4))
    got = BatchRightHandSide(model, None, None, 4)(y, sigma, np.empty((13, 4)))
    rhs = independent_rhs(model)
    for k in range(4):
        unit = y[:, k].copy()
        unit[3:7] /= scale_q
        expected = rhs(0.0, unit, 0.0, 1.0, sigma[:, k], sigma[:, k])
        expected[3:7] *= scale_q
        np.testing.assert_allclose(got[:, k], expected, rtol=1e-12, atol=1e-12)


def test_in_a_current_the_dynamics_see_the_water_turned_into_the_body_frame():
    """With an earth current c, ṗ is still R ν (the twist is over the ground) and v̇ is the
    model's forward dynamics with the body-frame flow Rᵀc."""
    rng = np.random.default_rng(9)
    model = odin(added_mass_kg=(70.0, 90.0, 110.0))
    y = np.concatenate([random_state(rng) for _ in range(3)], axis=1)
    current = rng.normal(0.0, 0.3, (3, 3))
    sigma = rng.normal(0.0, 20.0, (6, 3))
    got = BatchRightHandSide(model, current, None, 3)(y, sigma, np.empty((13, 3)))
    rot = quaternion_to_rotation(y[3:7])
    flow = np.einsum("jik,jk->ik", rot, current)
    np.testing.assert_allclose(got[:3], np.einsum("ijk,jk->ik", rot, y[7:10]), rtol=1e-12)
    np.testing.assert_allclose(got[7:], forward_dynamics(model, rot, y[7:], sigma, flow),
                               rtol=1e-12, atol=1e-12)


def test_the_yaw_loop_adds_its_moment_to_the_yaw_component_only():
    """With the yaw PD the applied N is σ_N − k_p wrap(ψ − ψ_ref) − k_d r at the yaw ψ of R
    (level enough for the full gain): v̇ changes by that moment over J_z + J_f^r in its
    yaw component and nowhere else."""
    rng = np.random.default_rng(10)
    model = odin()
    attitude = np.array([0.1, -0.2, 2.9])
    y = random_state(rng)
    y[3:7, 0] = rotation_to_quaternion(rotation_from_euler(attitude))
    sigma = rng.normal(0.0, 20.0, (6, 1))
    loop = YawPD(4.0, 3.0, -2.9)
    free = BatchRightHandSide(model, None, None, 1)(y, sigma, np.empty((13, 1)))
    held = BatchRightHandSide(model, None, loop, 1)(y, sigma, np.empty((13, 1)))
    error = (2.9 + 2.9 + math.pi) % (2 * math.pi) - math.pi
    moment = -4.0 * error - 3.0 * y[12, 0]
    np.testing.assert_allclose(held[:12], free[:12], rtol=1e-15, atol=1e-15)
    assert held[12, 0] - free[12, 0] == pytest.approx(moment / 5.72, rel=1e-12)
    assert euler_from_rotation(quaternion_to_rotation(y[3:7, 0]))[2] == pytest.approx(2.9)


@pytest.mark.parametrize("with_current, with_loop", [(False, False), (True, False), (True, True)])
def test_single_run_right_hand_side_in_floats_equals_the_array_one(with_current, with_loop):
    """One run's ẏ is evaluated in plain floats (for speed), a batch's with numpy: both
    read the same model (odinc.model.dynamics.body_acceleration), but the kinematics (R from an
    unnormalised quaternion, q̇, Rᵀc, the yaw loop) are written twice, so they are
    compared here on random states, to rounding."""
    model = odin(cg_m=[0.01, -0.02, 0.03], added_inertia_kg_m2=[0.3, 0.2, 0.1],
                 drag=[231.0, 240.0, 250.0, 3.0, 4.0, 5.0])
    rng = np.random.default_rng(11)
    current = rng.normal(0.0, 0.2, (3, 1)) if with_current else None
    loop = YawPD(4.0, 3.0, 0.3) if with_loop else None
    single = SingleRightHandSide(model, current, loop)
    batch = BatchRightHandSide(model, current, loop, 1)
    for _ in range(20):
        y = rng.normal(size=(13, 1))
        y[3:7] *= rng.uniform(0.5, 2.0)  # an unnormalised quaternion, as between steps
        sigma = rng.normal(0.0, 20.0, (6, 1))
        expected = batch(y, sigma, np.empty((13, 1)))
        got = np.array(single.floats(y[:, 0].tolist(), sigma[:, 0].tolist()))
        np.testing.assert_allclose(got, expected[:, 0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(single(y, sigma, np.empty((13, 1))), expected,
                                   rtol=1e-12, atol=1e-12)


def test_the_per_run_right_hand_side_reads_the_run_axis_of_the_control():
    """σ sliced (6, 1, K) from a per-run control is σ (6, K) of the batch."""
    rng = np.random.default_rng(12)
    y = np.concatenate([random_state(rng) for _ in range(3)], axis=1)
    sigma = rng.normal(0.0, 20.0, (6, 3))
    batch = BatchRightHandSide(odin(), None, None, 3)(y, sigma, np.empty((13, 3)))
    per_run = PerRunRightHandSide(odin(), None, None, 3)(y, sigma[:, None, :],
                                                         np.empty((13, 3)))
    np.testing.assert_array_equal(per_run, batch)


# --- the steps ----------------------------------------------------------------------------

RAMP = (np.array([8.0, -3.0, 12.0, 0.5, -1.5, 0.7]), np.array([-4.0, 6.0, 2.0, -0.2, 2.5, -0.9]))


def _ramp(t):
    """σ linear from RAMP[0] at t = 0 to RAMP[1] at t = 1 s, (6, n)."""
    t = np.asarray(t, dtype=float)
    return RAMP[0][:, None] + (RAMP[1] - RAMP[0])[:, None] * t


def _linear_in_q(rhs):
    """tests/conftest.py's ẏ with q̇ taken linear in an unnormalised q (what the steps'
    stages see: ṗ and v̇ of q / |q|, q̇ = ½ q ⊗ (0, Ω)), as scipy integrates it."""

    def f(t, y, *args):
        norm = np.linalg.norm(y[3:7])
        unit = y.copy()
        unit[3:7] /= norm
        out = rhs(t, unit, *args)
        out[3:7] *= norm
        return out

    return f


def _start(rng) -> np.ndarray:
    y = random_state(rng)
    y[7:] *= 0.3  # a moderate twist: one step of 0.4 s is well resolved
    return y


def test_one_step_of_either_right_hand_side_is_scipys_dop853_step():
    """One step of h = 0.4 s under a ramp from a moving, tilted state, taken by the batch
    and by the single-run steps, lands where scipy's DOP853 step of that size on the
    independent right-hand side lands (one tableau, two implementations of ẏ: to
    rounding), and both interpolants agree with scipy's dense output. The stages leave
    the unit sphere, so the reference's q̇ is linear in q as the module's is (the test
    above); with q normalised in q̇ too the step would differ by ~1e-6."""
    rng = np.random.default_rng(13)
    model = odin(cg_m=(0.0, 0.0, 0.02))
    y0 = _start(rng)
    h = 0.4
    x = np.array([0.25, 0.6])
    ref = solve_ivp(_linear_in_q(independent_rhs(model)), (0.0, h), y0[:, 0], method="DOP853",
                    first_step=h, max_step=h, rtol=1e3, atol=1e3, dense_output=True,
                    args=(0.0, 1.0, *RAMP))
    assert ref.t.tolist() == [0.0, h]
    batch = BatchRightHandSide(model, None, None, 1)
    y1, _, _ = batch.attempt(y0, batch.derivative(y0, _ramp([0.0])), 0.0, h, _ramp, 1e-8, 1e-8)
    inside = batch.dense(y0, y1, h, x)
    np.testing.assert_allclose(y1[:, 0], ref.y[:, -1], rtol=1e-12, atol=1e-13 * UNIT)
    np.testing.assert_allclose(inside[:, :, 0], ref.sol(h * x), rtol=1e-12, atol=1e-13 * UNIT)
    single = SingleRightHandSide(model, None, None)
    start = single.state(y0)
    z1, _, _ = single.attempt(start, single.derivative(start, _ramp([0.0])), 0.0, h, _ramp,
                              1e-8, 1e-8)
    np.testing.assert_allclose(z1, ref.y[:, -1], rtol=1e-12, atol=1e-13 * UNIT)
    np.testing.assert_allclose(single.dense(start, z1, h, x)[:, :, 0], ref.sol(h * x),
                               rtol=1e-12, atol=1e-13 * UNIT)
    assert np.linalg.norm(y1[:3, 0] - y0[:3, 0]) > 0.01 * UNIT  # it moved


@pytest.mark.parametrize("single", [False, True])
def test_accept_renormalises_the_quaternion_and_scales_its_derivative_alike(single):
    """After a step the quaternion is unit again; q̇ is linear in q, so the derivative
    carried into the next step is the new stage's q̇ divided by the same norm."""
    rng = np.random.default_rng(14)
    y0 = _start(rng)
    rhs = (SingleRightHandSide(odin(), None, None) if single
           else BatchRightHandSide(odin(), None, None, 1))
    start = rhs.state(y0)
    y1, _, _ = rhs.attempt(start, rhs.derivative(start, _ramp([0.0])), 0.0, 0.4, _ramp, 1e-8, 1e-8)
    before = rhs.column(y1)[:, 0].copy()
    norm = np.linalg.norm(before[3:7])
    assert abs(norm - 1.0) > 1e-12  # the step left the unit sphere: there is something to do
    raw = rhs.column(rhs.derivative(list(before) if single else before[:, None], _ramp([0.4])))
    y, f = rhs.accept(y1)
    y, f = rhs.column(y)[:, 0], rhs.column(f)[:, 0]
    assert abs(np.linalg.norm(y[3:7]) - 1.0) < 1e-15
    np.testing.assert_allclose(y[3:7], before[3:7] / norm, rtol=1e-15)
    others = [0, 1, 2, 7, 8, 9, 10, 11, 12]
    np.testing.assert_allclose(y[others], before[others])
    np.testing.assert_allclose(f[3:7], raw[3:7, 0] / norm, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("single", [False, True])
def test_a_step_whose_error_estimate_is_not_a_number_is_rejected(single):
    """A control that is not a number (an overflow upstream) makes every stage NaN: the
    error norm is infinite, so the step is rejected (it used to be 0: accepted)."""
    rng = np.random.default_rng(16)
    y0 = _start(rng)
    rhs = (SingleRightHandSide(odin(), None, None) if single
           else BatchRightHandSide(odin(), None, None, 1))
    start = rhs.state(y0)
    f0 = rhs.derivative(start, _ramp([0.0]))
    with np.errstate(invalid="ignore"):
        _, err, _ = rhs.attempt(start, f0, 0.0, 0.4, lambda t: np.full((6, np.size(t)), np.nan),
                                1e-8, 1e-8)
    assert err == math.inf


# --- drag sign changes --------------------------------------------------------------------


def test_a_linear_sign_change_is_located_where_the_line_crosses_zero():
    """A component going from −1 to 3 at the constant rate 4/h: its cubic Hermite
    interpolant is that line, which crosses zero at θ = 1/4 (to the bisection's 2⁻³⁰).
    Of two components the earlier crossing counts; undragged components and components
    that keep their sign are ignored."""
    h = 0.5
    rate = 4.0 / h
    theta = _kink_fraction([-1.0, 0.0, 2.0, 0, 0, 0], [3.0, 0.0, 1.0, 0, 0, 0],
                           [rate, 0, -2.0, 0, 0, 0], [rate, 0, -2.0, 0, 0, 0],
                           [1.0] * 6, h, 1e-8)
    assert theta == pytest.approx(0.25, abs=2**-29)
    both = _kink_fraction([-1.0, 2.0, 0, 0, 0, 0], [3.0, -6.0, 0, 0, 0, 0],
                          [rate, -2 * rate, 0, 0, 0, 0], [rate, -2 * rate, 0, 0, 0, 0],
                          [1.0] * 6, h, 1e-8)
    assert both == pytest.approx(0.25, abs=2**-29)
    later_first = _kink_fraction([2.0, -1.0, 0, 0, 0, 0], [-6.0, 3.0, 0, 0, 0, 0],
                                 [-2 * rate, rate, 0, 0, 0, 0], [-2 * rate, rate, 0, 0, 0, 0],
                                 [1.0] * 6, h, 1e-8)
    assert later_first == pytest.approx(0.25, abs=2**-29)
    undragged = [0.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    assert _kink_fraction([-1.0, 0, 0, 0, 0, 0], [3.0, 0, 0, 0, 0, 0], [rate, 0, 0, 0, 0, 0],
                          [rate, 0, 0, 0, 0, 0], undragged, h, 1e-8) is None


@pytest.mark.parametrize("share, found", [(0.02, True), (0.005, False)])
def test_a_sign_change_matters_above_a_hundredth_of_atol(share, found):
    """The kink's share of the local error is (D/G) |v̇|² δ³ with δ its distance to the
    nearer end of the step: here |v̇| = 4/h and δ = h/4. Above a hundredth of atol it is
    landed on, below it is ignored."""
    h, atol = 0.5, 1e-8
    rate, delta = 4.0 / h, h / 4
    drag_per_mass = share * atol / (rate**2 * delta**3)
    theta = _kink_fraction([-1.0, 0, 0, 0, 0, 0], [3.0, 0, 0, 0, 0, 0], [rate, 0, 0, 0, 0, 0],
                           [rate, 0, 0, 0, 0, 0], [drag_per_mass] * 6, h, atol)
    assert (theta is not None) is found


def _linear_interpolant(component: int, start: float, slope: float) -> tuple[np.ndarray, list]:
    """Dense-output coefficients (7, 13) whose interpolant of velocity component
    ``component`` is start + slope·x (x the fraction of the step; c₂ … c₇ = 0)."""
    c = np.zeros((7, 13))
    c[0, 7 + component] = slope
    y_old = [0.0] * 13
    y_old[7 + component] = start
    return c, y_old


def test_the_next_sign_change_is_predicted_from_the_interpolant_extrapolated():
    """An interpolant 1 − x/2 (x the fraction of the last step, of length h) is 1/2 at the
    step's end and crosses zero at x = 2: one step length after the end. Within a
    horizon of 2h it is predicted there; with a horizon of h/2 it is out of reach; an
    undragged component or a negligible kink predicts nothing."""
    h, atol = 0.1, 1e-8
    c, y_old = _linear_interpolant(2, 1.0, -0.5)
    tau = _predicted_crossing([1.0] * 6, c, y_old, h, 2 * h, atol)
    assert tau == pytest.approx(h, abs=2 * h * 2**-29)
    assert _predicted_crossing([1.0] * 6, c, y_old, h, 0.5 * h, atol) is None
    assert _predicted_crossing([1.0, 1.0, 0.0, 1.0, 1.0, 1.0], c, y_old, h, 2 * h, atol) is None
    assert _predicted_crossing([1e-12] * 6, c, y_old, h, 2 * h, atol) is None


def test_a_batch_predicts_no_crossing_and_a_single_run_in_a_current_neither():
    """Only a single run in still water sizes its next step on a predicted crossing."""
    rng = np.random.default_rng(15)
    y0 = _start(rng)
    batch = BatchRightHandSide(odin(), None, None, 1)
    assert batch.predicted_crossing(y0, 0.4, 0.4, 1e-8) is None
    single = SingleRightHandSide(odin(), np.array([[0.1], [0.0], [0.0]]), None)
    start = single.state(y0)
    y1, _, _ = single.attempt(start, single.derivative(start, _ramp([0.0])), 0.0, 0.4, _ramp,
                              1e-8, 1e-8)
    single.dense(start, y1, 0.4, np.array([0.5]))
    assert single.predicted_crossing(start, 0.4, 0.4, 1e-8) is None


@pytest.mark.parametrize("single", [False, True])
def test_in_a_current_the_kink_is_where_the_velocity_through_the_water_changes_sign(single):
    """Drag acts on the velocity relative to the water: for a level vehicle in a current
    c = 0.5 m/s along its bow, a surge going from 0.4 to 0.6 m/s at a constant rate has
    u_r = u − c crossing zero half-way (a kink at θ = 1/2) though u > 0 throughout, and a
    surge going from −0.1 to 0.1 m/s has none (u_r < 0 throughout) though u crosses zero."""
    h = 0.4
    current = np.array([[0.5], [0.0], [0.0]])
    rhs = (SingleRightHandSide(odin(), current, None) if single
           else BatchRightHandSide(odin(), current, None, 1))
    rate = np.zeros(13)
    rate[7] = 0.2 / h  # u̇

    def kink(u0, u1):
        y0, y1 = np.zeros((13, 1)), np.zeros((13, 1))
        y0[3] = y1[3] = 1.0
        y0[7], y1[7] = u0, u1
        if single:  # the step's derivatives at both ends, as its attempt leaves them
            rhs._f_new = rate.tolist()
            return rhs.kink(rhs.state(y0), rhs.state(y1), rate.tolist(), h, 0, 1e-8)
        rhs.k[12] = rate[:, None]
        return rhs.kink(y0, y1, rate[:, None], h, 0, 1e-8)

    assert kink(0.4, 0.6) == pytest.approx(0.5, abs=2**-29)
    assert kink(-0.1, 0.1) is None
