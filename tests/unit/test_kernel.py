"""The forward-simulation kernel (odinc.integrate.kernel) against closed forms and oracles.

Every reference here is independent of the kernel: a closed form derived in the test's
docstring, a conservation law, or a fixed-step RK4 written below on a different
attitude representation (a rotation matrix instead of a quaternion).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from odinc.integrate.kernel import (
    PiecewiseLinearControl,
    SampledControl,
    YawPD,
    simulate,
    simulate_batch,
)
from odinc.model.dynamics import VehicleModel, forward_dynamics, hold_wrench
from odinc.model.kinematics import (
    quaternion_to_rotation,
    rotation_from_euler,
    skew,
)

# Physical units of the tolerances (SI inside odinc).
MM = 1e-3
UM = 1e-6
NM = 1e-9
M_S = 1.0
RAD = 1.0
RAD_S = 1.0
JOULE = 1.0


def odin(**changes) -> VehicleModel:
    """ODIN (the paper's Table 1; rotational drag provisional), with changes."""
    model = VehicleModel(
        mass_kg=123.8,
        added_mass_kg=[70.0, 70.0, 70.0],
        inertia_kg_m2=[5.46, 5.29, 5.72],
        added_inertia_kg_m2=[0.0, 0.0, 0.0],
        drag=[231.0, 231.0, 231.0, 3.0, 3.0, 3.0],
        weight_n=1214.5,
        buoyancy_n=1215.8,
        cg_m=[0.0, 0.0, 0.0],
        cb_m=[0.0, 0.0, -0.007],
    )
    return dataclasses.replace(model, **changes)


def constant(wrench, t_end_s: float) -> PiecewiseLinearControl:
    """σ constant on [0, t_end_s]."""
    w = np.asarray(wrench, dtype=float)[:, None]
    return PiecewiseLinearControl(np.array([0.0, t_end_s]), np.hstack([w, w]))


def ln_cosh(z):
    """ln cosh z without overflow."""
    z = np.abs(z)
    return z + np.log1p(np.exp(-2.0 * z)) - math.log(2.0)


# ---------------------------------------------------------------------------------------
# (a) Closed form: pure surge under a constant force.
# ---------------------------------------------------------------------------------------


def test_surge_from_rest_matches_closed_form():
    """Pure surge from rest under constant X with quadratic drag D, no restoring.

    With ν = (u, 0, 0) and Ω = 0 every Coriolis term vanishes (Ω × Mν = 0 and
    ν × Mν = 0 for ν along a principal axis), so m₁ u̇ = X − D u² with m₁ = m + M_f^u.
    Writing a = √(X/D) and k = √(XD)/m₁ this is u̇ = k a (1 − u²/a²), whose solution from
    u(0) = 0 is u(t) = a tanh(k t). Integrating, x(t) = (a/k) ln cosh(k t), and
    a/k = m₁/D, so x(t) = (m₁/D) ln cosh(t √(XD)/m₁).
    """
    model = odin(restoring=False)
    x_force, drag, m1 = 20.0, 231.0, 123.8 + 70.0
    t_end = 50.0
    t = np.linspace(0.0, t_end, 101)
    result = simulate(
        model, constant([x_force, 0, 0, 0, 0, 0], t_end), t_end, [0, 0, 1.5], [0, 0, 0], t
    )
    k = math.sqrt(x_force * drag) / m1
    x_exact = (m1 / drag) * ln_cosh(k * t)
    u_exact = math.sqrt(x_force / drag) * np.tanh(k * t)
    assert np.max(np.abs(result.position_m[0] - x_exact)) < 1 * UM
    assert np.max(np.abs(result.velocity[0] - u_exact)) < 1e-7 * M_S
    # Nothing else moves.
    assert np.max(np.abs(result.position_m[1:] - np.array([[0.0], [1.5]]))) < 1 * NM
    assert np.max(np.abs(result.attitude_rad)) < 1e-12 * RAD


def test_a_jump_of_a_sampled_control_is_integrated_from_both_sides():
    """X jumps from X₁ to X₂ at t_J (a leg boundary): a restart time of the control.

    Phase 1 is the closed form above. After the jump the vehicle is faster than the new
    terminal speed a₂ = √(X₂/D) and decelerates: with s = t − t_J,
    u = a₂ coth(k₂ s + z₀), z₀ = arcoth(u_J/a₂) (check: u̇ = −a₂k₂ csch² =
    −(D/m₁)(u² − a₂²) = (X₂ − D u²)/m₁), and integrating,
    x = x_J + (m₁/D) ln(sinh(k₂ s + z₀)/sinh z₀). The function assigns the jump instant
    to the *second* phase, so a kernel that evaluated σ(t_J) for the end of phase 1
    would be off by (X₂ − X₁)·(stage weight)·h.
    """
    model = odin(restoring=False)
    x1, x2, t_jump, t_end = 25.0, 4.0, 6.0, 14.0
    drag, m1 = 231.0, 193.8

    def sigma(t):
        out = np.zeros((6, t.size))
        out[0] = np.where(t < t_jump, x1, x2)
        return out

    control = SampledControl(sigma, restart_times_s=[t_jump])
    t = np.array([2.0, t_jump, 9.0, t_end])
    result = simulate(model, control, t_end, [0, 0, 0], [0, 0, 0], t)

    a1, k1 = math.sqrt(x1 / drag), math.sqrt(x1 * drag) / m1
    a2, k2 = math.sqrt(x2 / drag), math.sqrt(x2 * drag) / m1
    u_j = a1 * math.tanh(k1 * t_jump)
    x_j = (m1 / drag) * ln_cosh(k1 * t_jump)
    assert u_j > a2  # decelerating after the jump
    z0 = math.atanh(a2 / u_j)
    s = t[2:] - t_jump
    x_exact = x_j + (m1 / drag) * np.log(np.sinh(k2 * s + z0) / math.sinh(z0))
    u_exact = a2 / np.tanh(k2 * s + z0)
    assert abs(result.position_m[0, 0] - (m1 / drag) * ln_cosh(k1 * 2.0)) < 1 * UM
    assert abs(result.position_m[0, 1] - x_j) < 1 * UM
    assert np.max(np.abs(result.position_m[0, 2:] - x_exact)) < 1 * UM
    assert np.max(np.abs(result.velocity[0, 2:] - u_exact)) < 1e-7 * M_S
    # Each side of the jump is integrated as the smooth problem it is: the error control
    # has nothing to reject (without one-sided evaluation it rejects a dozen steps).
    assert result.stats.rejected_steps <= 3


# ---------------------------------------------------------------------------------------
# (b) Hold: the restoring compensation keeps a pitched vehicle at rest.
# ---------------------------------------------------------------------------------------


def test_hold_wrench_keeps_a_pitched_vehicle_at_rest():
    """At rest, G v̇ = σ + f_r(R); with σ = −(f_r, m_r)(R₀) nothing moves as long as the
    simulated attitude is R₀, i.e. the Euler → quaternion → R chain is consistent."""
    model = odin()
    attitude = np.radians([10.0, -20.0, 30.0])
    rotation = rotation_from_euler(attitude)[:, :, None]
    sigma = hold_wrench(model, rotation)[:, 0]
    assert np.max(np.abs(sigma)) > 1.0  # the test has something to hold
    t = np.linspace(0.0, 30.0, 31)
    result = simulate(model, constant(sigma, 30.0), 30.0, [1, 2, 3], attitude, t)
    assert np.max(np.abs(result.position_m - np.array([[1.0], [2.0], [3.0]]))) < 1 * NM
    assert np.max(np.abs(result.attitude_rad - attitude[:, None])) < 1e-9 * RAD
    assert np.max(np.abs(result.velocity)) < 1e-10 * M_S


# ---------------------------------------------------------------------------------------
# (c) Oracle: fixed-step RK4 on (p, R, v) under a piecewise-linear schedule.
# ---------------------------------------------------------------------------------------

KNOTS_S = np.array([0.0, 0.9, 2.0, 2.9, 4.5, 5.4, 7.0])
KNOT_WRENCH = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [12.0, -6.0, 9.0, 0.4, -2.9, 0.6],
        [12.0, -6.0, 9.0, 0.4, -2.9, 0.6],
        [-8.0, 10.0, -4.0, -0.3, 1.5, -0.8],
        [-8.0, 10.0, -4.0, -0.3, 1.5, -0.8],
        [3.0, 0.0, 6.0, 0.0, 0.0, 0.2],
        [3.0, 0.0, 6.0, 0.0, 0.0, 0.2],
    ]
).T


def _rk4_reference(model, start_attitude, t_end, h, knots=KNOTS_S, wrench=KNOT_WRENCH):
    """Classical RK4 with step h on y = (p, R as 9 numbers, v), ṗ = R ν, Ṙ = R Ω̂; the
    schedule interpolated here with np.interp; steps end on every knot (each knot a
    multiple of h). The run ends at the last knot, so the value there is held (i·h may
    exceed it by an ulp)."""

    def sigma(t):
        return np.array([np.interp(t, knots, w) for w in wrench])[:, None]

    def f(t, y):
        rot = y[3:12].reshape(3, 3)
        v = y[12:]
        vdot = forward_dynamics(model, rot[:, :, None], v[:, None], sigma(t))[:, 0]
        return np.concatenate([rot @ v[:3], (rot @ skew(v[3:])).ravel(), vdot])

    y = np.concatenate([[0.0, 0.0, 1.5], rotation_from_euler(start_attitude).ravel(), np.zeros(6)])
    n = round(t_end / h)
    for i in range(n):
        t = i * h
        k1 = f(t, y)
        k2 = f(t + h / 2, y + h / 2 * k1)
        k3 = f(t + h / 2, y + h / 2 * k2)
        k4 = f(t + h, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


def test_piecewise_linear_schedule_matches_fixed_step_rk4():
    """All six components ramp and hold; restoring on, a pitched and rolled start. The
    RK4 reference at h = 5 ms (global error ~h⁴, far below 1 µm here: its end lies 2e-11 m
    from a 1.25 ms run's) must agree."""
    model = odin()
    start = np.radians([5.0, -15.0, 40.0])
    t_end = 7.0
    reference = _rk4_reference(model, start, t_end, h=5e-3)
    result = simulate(
        model, PiecewiseLinearControl(KNOTS_S, KNOT_WRENCH), t_end, [0, 0, 1.5], start, [t_end]
    )
    rot = quaternion_to_rotation(result.quaternion[:, -1])
    assert np.linalg.norm(reference[:3] - result.position_m[:, -1]) < 1 * UM
    assert np.max(np.abs(reference[3:12].reshape(3, 3) - rot)) < 1e-6
    assert np.max(np.abs(reference[12:15] - result.velocity[:3, -1])) < 1e-7 * M_S
    assert np.max(np.abs(reference[15:] - result.velocity[3:, -1])) < 1e-6 * RAD_S
    # The schedule moved the vehicle (the comparison is not between two rests).
    assert np.linalg.norm(result.position_m[:, -1] - [0, 0, 1.5]) > 0.05


def test_open_loop_oscillation_through_many_drag_sign_changes_matches_fixed_step_rk4():
    """The hold wrench of a 20° pitched attitude applied to a level vehicle: it swings in
    pitch about -20° (the righting arm's pendulum, lightly damped), so the pitch rate, and
    with it the rotational drag's kink, changes sign every half period, while a surge
    force reverses twice. A single run lands on such sign changes, mostly predicted from
    the previous step's interpolant; it must still agree with the RK4 reference at
    h = 5 ms (whose error at a kink is ~h³ per step, far below 1 µm: its end lies 2e-10 m,
    and 4e-9 in the twist, from a 1.25 ms run's)."""
    model = odin(cg_m=[0.0, 0.0, 0.05])
    hold = hold_wrench(model, rotation_from_euler(np.radians([0.0, -20.0, 0.0]))[:, :, None])[:, 0]
    knots = np.array([0.0, 0.9, 6.0, 6.9, 12.0, 12.9, 16.0])
    wrench = np.repeat(hold[:, None], knots.size, axis=1)
    wrench[0, :] = [0.0, 15.0, 15.0, -15.0, -15.0, 5.0, 5.0]
    wrench[:, 0] = 0.0
    control = PiecewiseLinearControl(knots, wrench)
    t_end = 16.0
    reference = _rk4_reference(model, np.zeros(3), t_end, h=5e-3, knots=knots, wrench=wrench)
    t = np.linspace(0.0, t_end, 161)
    result = simulate(model, control, t_end, [0, 0, 1.5], np.zeros(3), t)
    pitch_rate = result.velocity[4]
    assert np.sum(pitch_rate[1:] * pitch_rate[:-1] < 0.0) >= 4  # the kinks are there
    assert np.linalg.norm(reference[:3] - result.position_m[:, -1]) < 1 * UM
    rot = quaternion_to_rotation(result.quaternion[:, -1])
    assert np.max(np.abs(reference[3:12].reshape(3, 3) - rot)) < 1e-6
    assert np.max(np.abs(reference[12:] - result.velocity[:, -1])) < 1e-6


# ---------------------------------------------------------------------------------------
# (d) Quaternion attitude: pure rotations in closed form, no gimbal lock.
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("axis", [1, 2])  # pitch (through θ = ±90°), yaw (many turns)
def test_pure_rotation_under_constant_moment_matches_closed_form(axis):
    """J ṙ = N − D |r| r about one principal axis from rest (no restoring; Ω × JΩ = 0
    for Ω along a principal axis) is the surge problem of (a) again:
    r(t) = √(N/D) tanh(t √(ND)/J) and the angle α(t) = (J/D) ln cosh(t √(ND)/J).
    The attitude is the rotation by α about that body axis, q = (cos α/2, sin α/2 e).
    About pitch the vehicle passes θ = ±90° several times, where Euler angles are
    singular; the quaternion state must not care."""
    moment, drag, inertia = 2.0, 3.0, [5.46, 5.29, 5.72][axis]
    model = odin(restoring=False)
    wrench = np.zeros(6)
    wrench[3 + axis] = moment
    t_end = 30.0
    t = np.linspace(0.0, t_end, 61)
    result = simulate(model, constant(wrench, t_end), t_end, [0, 0, 0], [0, 0, 0], t)
    k = math.sqrt(moment * drag) / inertia
    alpha = (inertia / drag) * ln_cosh(k * t)
    assert alpha[-1] > 4 * math.pi  # several turns
    q_exact = np.zeros((4, t.size))
    q_exact[0] = np.cos(alpha / 2)
    q_exact[1 + axis] = np.sin(alpha / 2)
    sign = np.sign(np.sum(q_exact * result.quaternion, axis=0))  # q and −q are one attitude
    # |Δq| ≈ |Δα|/2: the angle to 1 µrad after ~25 rad of rotation.
    assert np.max(np.abs(result.quaternion * sign - q_exact)) < 0.5e-6
    rate_exact = math.sqrt(moment / drag) * np.tanh(k * t)
    assert np.max(np.abs(result.velocity[3 + axis] - rate_exact)) < 1e-7 * RAD_S
    assert np.max(np.abs(np.delete(result.velocity, 3 + axis, axis=0))) < 1e-12
    assert np.max(np.abs(np.linalg.norm(result.quaternion, axis=0) - 1.0)) < 1e-14


def test_integrated_quaternion_stays_unit_while_tumbling():
    """The state's quaternion (renormalised at step ends) is unit to rounding after a
    long tumbling run, and it is the attitude the Euler output reports."""
    model = odin(drag=[231.0, 231.0, 231.0, 0.0, 0.0, 0.0], restoring=False)
    out = simulate_batch(
        model,
        constant([0, 0, 0, 0.3, -0.2, 0.1], 40.0),
        40.0,
        [0, 0, 0],
        [0.1, 0.2, 0.3],
        start_velocity=[0, 0, 0, 0.6, -0.5, 0.4],
    )
    q = out.final_quaternion[:, 0]
    assert abs(np.linalg.norm(q) - 1.0) < 1e-14
    np.testing.assert_allclose(
        rotation_from_euler(out.final_attitude_rad[:, 0]),
        quaternion_to_rotation(q),
        atol=1e-12,
    )


# ---------------------------------------------------------------------------------------
# (e) Conservation: free motion in an ideal fluid (Kirchhoff's equations).
# ---------------------------------------------------------------------------------------


def test_free_tumbling_conserves_energy_and_impulses():
    """Without drag, restoring or control, G v̇ = F(v) are Kirchhoff's equations:
    P = Mν, Π = JΩ obey Ṗ = P × Ω, Π̇ = Π × Ω + P × ν. Then
    d/dt ½(νᵀMν + ΩᵀJΩ) = νᵀ(P × Ω) + Ωᵀ(Π × Ω + P × ν) = 0 (each triple product has a
    repeated vector), and with ṗ = Rν, Ṙ = RΩ̂ the earth-frame impulses R P and
    R Π + p × R P are constant. Anisotropic added mass couples translation and rotation,
    so the conservation of the last one also checks the position and attitude kinematics.
    Integrated at a tight tolerance (an explicit Runge–Kutta method drifts in energy by
    about its local error per step).
    """
    model = odin(
        added_mass_kg=[70.0, 110.0, 150.0],
        drag=[0.0] * 6,
        restoring=False,
    )
    v0 = np.array([0.3, -0.2, 0.1, 0.5, -0.4, 0.3])
    t = np.linspace(0.0, 50.0, 51)
    result = simulate(
        model,
        constant(np.zeros(6), 50.0),
        50.0,
        [0, 0, 0],
        [0.2, -0.3, 0.5],
        t,
        start_velocity=v0,
        rtol=1e-12,
        atol=1e-12,
    )
    g = model.generalized_mass
    energy = 0.5 * np.sum(g[:, None] * result.velocity**2, axis=0)
    assert abs(energy[0] - 0.5 * np.sum(g * v0**2)) < 1e-14 * energy[0]
    assert np.max(np.abs(energy - energy[0])) < 1e-9 * energy[0]
    assert energy[0] > 1.0 * JOULE

    rot = quaternion_to_rotation(result.quaternion)
    p_body = g[:3, None] * result.velocity[:3]
    pi_body = g[3:, None] * result.velocity[3:]
    p_earth = np.einsum("ijn,jn->in", rot, p_body)
    l_earth = np.einsum("ijn,jn->in", rot, pi_body) + np.cross(result.position_m, p_earth, axis=0)
    p_scale = np.linalg.norm(p_earth[:, 0])
    l_scale = (
        np.linalg.norm(l_earth[:, 0]) + np.max(np.linalg.norm(result.position_m, axis=0)) * p_scale
    )
    assert np.max(np.abs(p_earth - p_earth[:, :1])) < 1e-8 * p_scale
    assert np.max(np.abs(l_earth - l_earth[:, :1])) < 1e-8 * l_scale
    # The motion is a genuine tumble: the body-frame momenta change a lot.
    assert np.ptp(result.velocity[0]) > 0.1


# ---------------------------------------------------------------------------------------
# (f) Monte Carlo batches equal single runs.
# ---------------------------------------------------------------------------------------


def _batched(models):
    """Stack K unbatched models into one with a trailing batch axis."""
    fields = (
        "mass_kg",
        "added_mass_kg",
        "inertia_kg_m2",
        "added_inertia_kg_m2",
        "drag",
        "weight_n",
        "buoyancy_n",
        "cg_m",
        "cb_m",
    )
    stacked = {f: np.stack([getattr(m, f) for m in models], axis=-1) for f in fields}
    return VehicleModel(**stacked, restoring=models[0].restoring)


def test_batch_of_identical_models_equals_single_runs():
    """Same model K times: (1) with identical inputs every column of the batch is the
    same run, and it is the single run to within the integrator's accuracy; (2) with
    different starts, currents and yaw references each column agrees with its own
    single run within a batch's accuracy (a batch lands on drag sign changes only after
    rejected steps, about a tenfold looser tolerance: ~1 µm over these 7 s)."""
    model = odin()
    control = PiecewiseLinearControl(KNOTS_S, KNOT_WRENCH)
    t = np.linspace(0.0, 7.0, 15)
    start = np.radians([5.0, -15.0, 40.0])
    single = simulate(model, control, 7.0, [0, 0, 1.5], start, t)
    k = 3
    same = simulate_batch(_batched([model] * k), control, 7.0, [0, 0, 1.5], start, t)
    for j in range(k):
        assert np.array_equal(same.position_m[:, :, j], same.position_m[:, :, 0])
        assert np.max(np.abs(same.position_m[:, :, j] - single.position_m)) < 1 * UM
        assert np.max(np.abs(same.attitude_rad[:, :, j] - single.attitude_rad)) < 1e-6 * RAD

    rng = np.random.default_rng(7)
    k = 4
    positions = rng.uniform(-1, 1, (3, k))
    attitudes = rng.uniform(-0.4, 0.4, (3, k))
    currents = rng.uniform(-0.1, 0.1, (3, k))
    refs = rng.uniform(-0.2, 0.2, k)
    batch = simulate_batch(
        _batched([model] * k),
        control,
        7.0,
        positions,
        attitudes,
        t,
        current_earth_m_s=currents,
        yaw_pd=YawPD(4.0, 3.0, refs),
    )
    for j in range(k):
        run = simulate(
            model,
            control,
            7.0,
            positions[:, j],
            attitudes[:, j],
            t,
            current_earth_m_s=currents[:, j],
            yaw_pd=YawPD(4.0, 3.0, refs[j]),
        )
        assert np.max(np.abs(batch.position_m[:, :, j] - run.position_m)) < 10 * UM
        assert np.max(np.abs(batch.attitude_rad[:, :, j] - run.attitude_rad)) < 1e-5 * RAD
        assert np.max(np.abs(batch.control[:, :, j] - run.control)) < 1e-3
        assert np.max(np.abs(batch.final_position_m[:, j] - run.position_m[:, -1])) < 10 * UM
    # Each column is its own run: the inputs differ enough to matter.
    assert np.ptp(batch.final_position_m[0]) > 0.1


def test_batch_split_over_worker_processes_equals_one_batch():
    """workers=2 integrates two halves as separate batches: the same runs, in order."""
    drags = [150.0, 200.0, 260.0, 320.0, 231.0]
    models = _batched([odin(drag=[d, d, d, 3.0, 3.0, 3.0]) for d in drags])
    control = PiecewiseLinearControl(KNOTS_S, KNOT_WRENCH)
    yaw = np.zeros((3, 5))
    yaw[2] = np.linspace(-0.1, 0.1, 5)
    one = simulate_batch(models, control, 7.0, [0, 0, 1.5], yaw, [3.0, 7.0])
    two = simulate_batch(models, control, 7.0, [0, 0, 1.5], yaw, [3.0, 7.0], workers=2)
    assert two.position_m.shape == one.position_m.shape == (3, 2, 5)
    assert np.max(np.abs(two.position_m - one.position_m)) < 10 * UM
    assert np.max(np.abs(two.final_attitude_rad - one.final_attitude_rad)) < 1e-5 * RAD
    assert np.ptp(one.final_position_m[0]) > 1 * MM  # the halves are different runs
    with pytest.raises(ValueError, match="picklable"):
        simulate_batch(
            models,
            SampledControl(lambda t: np.zeros((6, t.size))),
            7.0,
            [0, 0, 1.5],
            yaw,
            workers=2,
        )


def test_batch_of_perturbed_models_routes_each_model_to_its_run():
    """K different drags in one batch: column j is the single run of model j (to a
    batch's accuracy, see above)."""
    drags = [150.0, 231.0, 320.0]
    models = [odin(drag=[d, d, d, 3.0, 3.0, 3.0]) for d in drags]
    control = PiecewiseLinearControl(KNOTS_S, KNOT_WRENCH)
    batch = simulate_batch(_batched(models), control, 7.0, [0, 0, 1.5], [0, 0, 0])
    finals = [
        simulate(m, control, 7.0, [0, 0, 1.5], [0, 0, 0], [7.0]).position_m[:, -1] for m in models
    ]
    for j, final in enumerate(finals):
        assert np.linalg.norm(batch.final_position_m[:, j] - final) < 10 * UM
    assert np.linalg.norm(finals[0] - finals[2]) > 1 * MM  # the drags matter


# ---------------------------------------------------------------------------------------
# (g) A current carries the vehicle with the water.
# ---------------------------------------------------------------------------------------


def test_current_drags_a_vehicle_at_rest_along_with_the_water():
    """Constant earth current c, no control or restoring, start at rest with a fixed
    attitude R₀. With M isotropic (ODIN's sphere), ν × Mν = 0 and Ω stays 0, so R = R₀ and
    the body flow c_b = R₀ᵀc is constant. Per body axis the relative velocity
    w = u − c_b obeys m ẇ = −D |w| w from w(0) = −c_b: w(t) = −c_b/(1 + D|c_b| t/m), so
    u(t) = c_b − c_b/(1 + D|c_b| t/m) and the body-frame displacement is
    c_b t − sign(c_b) (m/D) ln(1 + D|c_b| t/m); the earth position is R₀ times that."""
    model = odin(restoring=False)
    attitude = np.radians([0.0, 10.0, 30.0])
    current = np.array([0.4, -0.3, 0.0])
    t_end, m, drag = 60.0, 193.8, 231.0
    t = np.linspace(0.0, t_end, 31)
    result = simulate(
        model,
        constant(np.zeros(6), t_end),
        t_end,
        [0, 0, 2],
        attitude,
        t,
        current_earth_m_s=current,
    )
    r0 = rotation_from_euler(attitude)
    cb = r0.T @ current
    growth = 1.0 + drag * np.abs(cb)[:, None] * t / m
    u = cb[:, None] - cb[:, None] / growth
    body_disp = cb[:, None] * t - np.sign(cb)[:, None] * (m / drag) * np.log(growth)
    assert np.max(np.abs(result.velocity[:3] - u)) < 1e-9 * M_S
    assert np.max(np.abs(result.position_m - ([0, 0, 2] + (r0 @ body_disp).T).T)) < 1 * UM
    assert np.max(np.abs(result.attitude_rad - attitude[:, None])) < 1e-10 * RAD
    # Drifting with the water: the earth-frame velocity approaches c.
    earth_velocity = r0 @ result.velocity[:3, -1]
    assert np.linalg.norm(earth_velocity - current) < 0.1 * np.linalg.norm(current)
    slip = np.linalg.norm(r0 @ result.velocity[:3] - current[:, None], axis=0)
    assert np.all(np.diff(slip) < 0.0)


# ---------------------------------------------------------------------------------------
# ODIN's yaw PD loop.
# ---------------------------------------------------------------------------------------


def test_yaw_pd_holds_yaw_against_a_constant_moment():
    """Under a constant disturbance N_d the loop settles where −k_p (ψ − ψ_ref) + N_d = 0,
    i.e. ψ = ψ_ref + N_d/k_p, with r = 0; the applied yaw moment then cancels N_d."""
    model = odin(restoring=False)
    n_d, kp, kd, ref = 0.5, 5.0, 6.0, 0.3
    t_end = 80.0
    result = simulate(
        model,
        constant([0, 0, 0, 0, 0, n_d], t_end),
        t_end,
        [0, 0, 0],
        [0, 0, ref],
        [t_end],
        yaw_pd=YawPD(kp, kd, ref),
    )
    assert abs(result.attitude_rad[2, -1] - (ref + n_d / kp)) < 1e-6 * RAD
    assert abs(result.velocity[5, -1]) < 1e-6 * RAD_S
    assert abs(result.control[5, -1]) < 1e-5


def test_yaw_pd_takes_the_short_way_across_the_wrap():
    """ψ_ref = π − 0.05 and ψ(0) = −π + 0.05: 0.1 rad apart through ±π. The wrapped
    error turns the vehicle by −0.1 rad, not by 2π − 0.1."""
    model = odin(restoring=False)
    ref = math.pi - 0.05
    t = np.linspace(0.0, 60.0, 121)
    result = simulate(
        model,
        constant(np.zeros(6), 60.0),
        60.0,
        [0, 0, 0],
        [0, 0, -math.pi + 0.05],
        t,
        yaw_pd=YawPD(5.0, 6.0, ref),
    )
    error = np.remainder(result.attitude_rad[2] - ref + math.pi, 2 * math.pi) - math.pi
    assert abs(error[-1]) < 1e-6 * RAD
    assert np.max(np.abs(error)) < 0.1 + 1e-9


# ---------------------------------------------------------------------------------------
# The integrator itself, and the boundary checks.
# ---------------------------------------------------------------------------------------


def test_samples_between_steps_come_from_the_dense_output():
    """Samples at 100 Hz must not cost steps (dense output) and must be as accurate."""
    model = odin(restoring=False)
    x_force, drag, m1 = 20.0, 231.0, 193.8
    coarse = simulate(
        model, constant([x_force, 0, 0, 0, 0, 0], 20.0), 20.0, [0, 0, 0], [0, 0, 0], [20.0]
    )
    t = np.linspace(0.0, 20.0, 2001)
    dense = simulate(model, constant([x_force, 0, 0, 0, 0, 0], 20.0), 20.0, [0, 0, 0], [0, 0, 0], t)
    assert dense.stats.steps == coarse.stats.steps < 100
    exact = (m1 / drag) * ln_cosh(math.sqrt(x_force * drag) / m1 * t)
    assert np.max(np.abs(dense.position_m[0] - exact)) < 1 * UM


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda m, c: PiecewiseLinearControl([0.0, 1.0, 1.0], np.zeros((6, 3))), "increase"),
        (lambda m, c: PiecewiseLinearControl([0.0, 1.0], np.zeros((5, 2))), "shape"),
        (lambda m, c: simulate(m, c, 0.0, [0, 0, 0], [0, 0, 0], [0.0]), "t_end_s"),
        (lambda m, c: simulate(m, c, 5.0, [0, 0, 0], [0, 0, 0], [6.0]), "sample_times_s"),
        (lambda m, c: simulate(m, c, 5.0, [0, 0, 0], [0, 0, 0], [2.0, 1.0]), "non-decreasing"),
        (lambda m, c: simulate(m, c, 5.0, [0, 0], [0, 0, 0], [1.0]), "start_position_m"),
        (
            lambda m, c: simulate_batch(_batched([m, m]), c, 5.0, [0, 0, 0], np.zeros((3, 3))),
            "batch sizes",
        ),
        (
            lambda m, c: simulate(_batched([m, m]), c, 5.0, [0, 0, 0], [0, 0, 0], [1.0]),
            "simulate_batch",
        ),
        (lambda m, c: YawPD(-1.0, 0.0), "kp"),
    ],
)
def test_bad_arguments_fail_loudly(call, message):
    with pytest.raises(ValueError, match=message):
        call(odin(), constant(np.zeros(6), 5.0))


def test_a_stiff_vehicle_ends_in_the_integrators_error_without_numpy_warnings():
    """A vehicle in the allowed ranges but stiff for an explicit method (inertia 0.001 kg m²
    against rotational drag 1000: a time constant of a microsecond) flying its 90° yaw's
    Eq. 18 schedule: trial steps overflow, their non-finite error estimates are rejected,
    and the integration ends in its own error. numpy's RuntimeWarnings of the overflow
    ("invalid value encountered in dot", with odinc's source lines) reached stderr before
    that (found by an attack on `odinc compile`)."""
    import warnings

    from conftest import mission

    from odinc.compiler.pipeline import compile_mission
    from odinc.flight.fly import mission_controls

    stiff = mission([{"kind": "rotate", "axis": "yaw", "angle_deg": 90, "duration_s": 10}],
                    vehicle={"preset": "odin", "inertia_kg_m2": [0.001, 0.001, 0.001],
                             "drag": [231, 231, 231, 1000, 1000, 1000]},
                    discretise={"method": "impulse"})
    compiled = compile_mission(stiff, coverage=False, allocate=False)
    control, duration_s = mission_controls(compiled, "pwc")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(RuntimeError, match="integration steps|step size underflow"):
            simulate(compiled.model, control, duration_s, [0, 0, 0], [0, 0, 0],
                     np.array([duration_s]), max_steps=100)
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], \
        [str(w.message) for w in caught]
