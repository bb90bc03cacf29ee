"""odinc.model.dynamics: the one vehicle model (Eqs. 10–13), read inverse and forward.

References, each independent of the module's arithmetic: Eqs. 11–12 written out with
numpy's cross product, closed forms (the restoring wrench of a tilted vehicle, the Munk
moment, a vehicle at rest in the water), properties (the Coriolis terms do no work, the
forward dynamics invert the inverse ones), the vehicles of a batch flown one by one, and
the balance's array path (``POINTWISE_SAMPLES = 0``) for the float path of a few samples.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import NEWTON
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.mission.presets import ODIN
from odinc.model import dynamics
from odinc.model.dynamics import (
    VehicleModel,
    body_acceleration,
    body_acceleration_function,
    forward_dynamics,
    hold_wrench,
    inverse_dynamics,
    passive_wrench,
    restoring_wrench,
)
from odinc.model.kinematics import rotation_from_euler

N_M = 1.0  # a moment, N·m
KG = 1.0
ACCELERATION = 1.0  # m/s² and rad/s²

_VALUES = st.one_of(st.floats(-1e3, 1e3, allow_nan=False), st.sampled_from([0.0, -0.0, 1e-300, -1e-300]),
                    st.sampled_from([np.inf, -np.inf]))


def _unequal_odin() -> VehicleModel:
    return VehicleModel(**{**ODIN, "added_mass_kg": (90.0, 50.0, 70.0)})


def _array_path(monkeypatch, fn, *args):
    monkeypatch.setattr(dynamics, "POINTWISE_SAMPLES", 0)
    try:
        return fn(*args)
    finally:
        monkeypatch.undo()


def _tilted_odin() -> VehicleModel:
    """ODIN with unequal added masses and inertias, a CG off the centre and unequal drag."""
    return VehicleModel(**{**ODIN, "added_mass_kg": (70.0, 75.0, 80.0),
                           "added_inertia_kg_m2": (0.3, 0.2, 0.1),
                           "drag": (231.0, 240.0, 250.0, 3.0, 4.0, 5.0),
                           "cg_m": (0.01, -0.02, 0.0)})


# --- the model's parameters -------------------------------------------------------------


def test_the_generalised_mass_is_the_rigid_body_plus_the_added_mass():
    """ODIN (Table 1): M = 123.8 + 70 kg on each axis, J = (5.46, 5.29, 5.72) kg·m² with no
    added inertia; a batch of two vehicles keeps its run axis, (6, 2)."""
    odin = VehicleModel(**ODIN)
    np.testing.assert_allclose(odin.translational_mass_kg, [193.8] * 3, atol=1e-12 * KG)
    np.testing.assert_allclose(odin.rotational_inertia_kg_m2, [5.46, 5.29, 5.72], atol=1e-12 * KG)
    np.testing.assert_allclose(odin.generalized_mass, [193.8] * 3 + [5.46, 5.29, 5.72],
                               atol=1e-12 * KG)
    pair = VehicleModel(**{**ODIN, "mass_kg": np.array([100.0, 150.0]),
                           "added_mass_kg": np.array([[70.0, 10.0], [70.0, 20.0], [70.0, 30.0]]),
                           "inertia_kg_m2": np.array([[5.0, 6.0]] * 3),
                           "added_inertia_kg_m2": np.array([[0.5, 0.0]] * 3)})
    np.testing.assert_allclose(pair.generalized_mass, [[170.0, 160.0], [170.0, 170.0],
                                                       [170.0, 180.0]] + [[5.5, 6.0]] * 3,
                               atol=1e-12 * KG)


def test_a_parameter_of_the_wrong_shape_is_refused_by_name():
    with pytest.raises(ValueError, match="drag"):
        VehicleModel(**{**ODIN, "drag": (231.0, 231.0, 231.0)})
    with pytest.raises(ValueError, match="cb_m"):
        VehicleModel(**{**ODIN, "cb_m": (0.0, 0.0)})


def test_replace_derives_the_constants_anew():
    """The per-model constants are derived when the model is made: a model made with
    dataclasses.replace has its new drag's passive wrench, not the old one's."""
    odin = VehicleModel(**ODIN)
    draggy = dataclasses.replace(odin, drag=np.array(ODIN["drag"]) * 2.0)
    fresh = VehicleModel(**{**ODIN, "drag": tuple(2.0 * d for d in ODIN["drag"])})
    rot, vel = np.eye(3)[:, :, None], np.full((6, 1), 0.4)
    np.testing.assert_array_equal(passive_wrench(draggy, rot, vel), passive_wrench(fresh, rot, vel))
    assert passive_wrench(draggy, rot, vel)[0, 0] == pytest.approx(-2 * 231.0 * 0.16)


# --- the balance in closed forms ----------------------------------------------------------


def test_restoring_wrench_of_a_rolled_and_pitched_vehicle_in_closed_form():
    """With d = Rᵀ e_z = (−sin θ, sin φ cos θ, cos φ cos θ) (the last row of Rz Ry Rx, any
    yaw), f_r = (W − B) d and m_r = a × d, a = W r_G − B r_B. For ODIN (r_G = 0, r_B 7 mm
    above it) a = (0, 0, 0.007 B): the roll moment −0.007 B sin φ cos θ and the pitch moment
    −0.007 B sin θ right the vehicle, and there is no yaw moment. The hold wrench is its
    opposite; without restoring both are zero."""
    phi, theta, psi = math.radians(25.0), math.radians(-40.0), 2.0
    rot = rotation_from_euler(np.array([phi, theta, psi]))[:, :, None]
    w, b = 1214.5, 1215.8
    d = np.array([-math.sin(theta), math.sin(phi) * math.cos(theta),
                  math.cos(phi) * math.cos(theta)])
    arm = 0.007 * b
    expected = np.concatenate([(w - b) * d, [-arm * d[1], arm * d[0], 0.0]])
    odin = VehicleModel(**ODIN)
    np.testing.assert_allclose(restoring_wrench(odin, rot)[:, 0], expected, atol=1e-12 * NEWTON)
    np.testing.assert_array_equal(hold_wrench(odin, rot), -restoring_wrench(odin, rot))
    assert restoring_wrench(odin, rot)[4, 0] > 0.0  # nose down (θ < 0): the moment lifts it
    off = VehicleModel(**{**ODIN, "cg_m": (0.01, -0.02, 0.03)})
    lever = w * np.array([0.01, -0.02, 0.03]) - b * np.array([0.0, 0.0, -0.007])
    np.testing.assert_allclose(restoring_wrench(off, rot)[3:, 0], np.cross(lever, d),
                               atol=1e-12 * N_M)
    none = VehicleModel(**ODIN, restoring=False)
    np.testing.assert_array_equal(restoring_wrench(none, rot), np.zeros((6, 1)))


def test_drag_and_the_munk_moment_in_closed_form():
    """Level, no restoring, moving at (u, v, 0) and yawing at r: the passive wrench is
    X = M₂ r v − D₁|u|u, Y = −M₁ r u − D₂|v|v (−Ω × Mν), and the yaw moment is the Munk
    moment (M₁ − M₂) u v (−ν × Mν) − D₆|r|r; unequal added masses (90, 50) kg make it."""
    model = VehicleModel(**{**ODIN, "added_mass_kg": (90.0, 50.0, 70.0)}, restoring=False)
    u, v, r = 0.6, -0.3, 0.2
    m1, m2 = 123.8 + 90.0, 123.8 + 50.0
    f = passive_wrench(model, np.eye(3)[:, :, None], np.array([[u], [v], [0.0], [0.0], [0.0], [r]]))
    expected = [m2 * r * v - 231.0 * abs(u) * u, -m1 * r * u - 231.0 * abs(v) * v, 0.0, 0.0, 0.0,
                (m1 - m2) * u * v - 3.0 * abs(r) * r]
    np.testing.assert_allclose(f[:, 0], expected, atol=1e-12 * NEWTON)


def test_at_rest_in_the_water_only_the_restoring_wrench_acts():
    """Moving with a current (ν = Rᵀc, Ω = 0), the velocity through the water is zero:
    no drag, no Coriolis or Munk term, F = (f_r, m_r) at any attitude."""
    model = _tilted_odin()
    rot = rotation_from_euler(np.array([[0.2, -0.1], [0.3, 0.5], [1.0, -2.0]]))
    flow = np.array([[0.3, -0.1], [-0.2, 0.05], [0.1, 0.0]])
    velocity = np.concatenate([flow, np.zeros((3, 2))])
    np.testing.assert_allclose(passive_wrench(model, rot, velocity, flow),
                               restoring_wrench(model, rot), atol=1e-13 * NEWTON)


def test_the_transport_term_is_the_turning_of_the_water_in_the_body_frame():
    """At rest in the water while turning at Ω: the relative twist is 0, so the body
    acceleration over the ground is exactly ν̇_c = −Ω × Rᵀc (the water's velocity seen from
    a turning body), plus the restoring and control terms, which the hold wrench cancels
    here (level)."""
    model = _unequal_odin()
    omega = np.array([0.0, 0.0, 0.2])
    flow = np.array([0.1, -0.05, 0.02])
    velocity = np.concatenate([flow, omega])[:, None]
    sigma = hold_wrench(model, np.eye(3)[:, :, None])
    vdot = forward_dynamics(model, np.eye(3)[:, :, None], velocity, sigma, flow[:, None])[:, 0]
    # The rotational part: (J₁ − J₂) p q terms vanish with p = q = 0; drag on r remains.
    assert vdot[:3] == pytest.approx(-np.cross(omega, flow), abs=1e-15)


def test_forward_dynamics_of_one_vehicle_and_of_a_batch_equal_eqs_11_12():
    """forward_dynamics of one vehicle (constants as floats) and of a batch of copies of
    it (constants as (K,) arrays) agree, and both equal Eqs. 11–12 written out here with
    numpy.cross in the relative-velocity form of a constant irrotational current (spec 2.1;
    Fossen 2011, Sec. 10.3): every translational term on ν_r = ν − ν_c, plus the transport
    ν̇_c = −Ω × ν_c; so does body_acceleration on plain floats (what a single simulated run
    evaluates)."""
    from odinc.flight.montecarlo import batched_model

    one = VehicleModel(mass_kg=123.8, added_mass_kg=[70, 75, 80], inertia_kg_m2=[5.46, 5.29, 5.72],
                       added_inertia_kg_m2=[0.3, 0.2, 0.1], drag=[231, 240, 250, 3, 4, 5],
                       weight_n=1214.5, buoyancy_n=1215.8, cg_m=[0.01, -0.02, 0.0],
                       cb_m=[0.0, 0.0, -0.007])
    k = 50
    rng = np.random.default_rng(4)
    rot = rotation_from_euler(rng.uniform(-1, 1, (3, k)))
    v, sigma, flow = rng.normal(size=(6, k)), rng.normal(size=(6, k)), rng.normal(size=(3, k))
    single = forward_dynamics(one, rot, v, sigma, flow)
    batch = forward_dynamics(batched_model(one, k), rot, v, sigma, flow)
    m = np.array([193.8, 198.8, 203.8])[:, None]
    j = np.array([5.76, 5.49, 5.82])[:, None]
    d = rot[2]
    nu, om = v[:3], v[3:]
    rel = np.concatenate([nu - flow, om])
    nu_r = nu - flow
    force = -np.cross(om, m * nu_r, axis=0) + (1214.5 - 1215.8) * d
    arm = 1214.5 * np.array([0.01, -0.02, 0.0])[:, None] - 1215.8 * np.array([0, 0, -0.007])[:, None]
    moment = -np.cross(om, j * om, axis=0) - np.cross(nu_r, m * nu_r, axis=0) + np.cross(arm, d, axis=0)
    drag = np.array([231, 240, 250, 3, 4, 5])[:, None] * np.abs(rel) * rel
    expected = (np.concatenate([force, moment]) - drag + sigma) / np.concatenate([m, j])
    expected[:3] -= np.cross(om, flow, axis=0)
    np.testing.assert_allclose(single, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(batch, expected, rtol=1e-12, atol=1e-12)
    rel = np.concatenate([nu - flow, om])
    for n in range(3):
        floats = body_acceleration(one, *d[:, n].tolist(), *v[:, n].tolist(),
                                   *sigma[:, n].tolist(), *rel[:3, n].tolist())
        assert all(isinstance(a, float) for a in floats)
        np.testing.assert_allclose(floats, expected[:, n], rtol=1e-12, atol=1e-12)


# --- properties ---------------------------------------------------------------------------


@given(st.lists(st.floats(-3, 3), min_size=6, max_size=6),
       st.lists(st.floats(1, 500), min_size=6, max_size=6))
def test_coriolis_does_no_work(v, g):
    """v^T C(v) v = 0: without drag and restoring, the passive wrench is power-free."""
    model = VehicleModel(g[0], np.array(g[:3]) * 0.5, g[3:], [0, 0, 0], np.zeros(6), 1.0, 1.0,
                         np.zeros(3), np.zeros(3), restoring=False)
    vel = np.array(v)[:, None]
    power = float(vel[:, 0] @ passive_wrench(model, np.eye(3)[:, :, None], vel)[:, 0])
    assert abs(power) < 1e-9 * (1 + np.abs(vel).max() ** 3 * max(g))


_ATTITUDES = st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
_TWISTS = st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6)


@settings(max_examples=25, deadline=None)
@given(_ATTITUDES, _TWISTS, _TWISTS)
def test_the_forward_dynamics_give_back_the_acceleration_the_inverse_asked_for(att, v, a):
    """σ = inverse_dynamics(R, v, v̇) applied to the forward dynamics gives v̇ back: the
    same balance G v̇ = σ + F(R, v) read both ways (with restoring, unequal parameters)."""
    model = _tilted_odin()
    rot = rotation_from_euler(np.array(att))[:, :, None]
    vel, acc = np.array(v)[:, None], np.array(a)[:, None]
    sigma = inverse_dynamics(model, rot, vel, acc)
    np.testing.assert_allclose(forward_dynamics(model, rot, vel, sigma), acc, rtol=1e-9,
                               atol=1e-9 * ACCELERATION)


def test_a_batch_of_different_vehicles_gives_each_run_its_own_vehicle():
    """Parameters with a run axis (K,) are K vehicles: column k of every function is
    vehicle k's, evaluated alone."""
    rng = np.random.default_rng(31)
    k = 4
    fields = {"mass_kg": rng.uniform(100, 150, k), "added_mass_kg": rng.uniform(50, 90, (3, k)),
              "inertia_kg_m2": rng.uniform(4, 7, (3, k)),
              "added_inertia_kg_m2": rng.uniform(0, 1, (3, k)),
              "drag": rng.uniform(1, 300, (6, k)), "weight_n": rng.uniform(1200, 1220, k),
              "buoyancy_n": rng.uniform(1200, 1220, k), "cg_m": rng.normal(0, 0.01, (3, k)),
              "cb_m": rng.normal(0, 0.01, (3, k))}
    batch = VehicleModel(**fields)
    rot = rotation_from_euler(rng.uniform(-1, 1, (3, k)))
    vel, acc, sigma = rng.normal(size=(6, k)), rng.normal(size=(6, k)), rng.normal(size=(6, k))
    flow = rng.normal(0, 0.2, (3, k))
    for j in range(k):
        alone = VehicleModel(**{name: value[..., j] for name, value in fields.items()})
        one = (rot[:, :, j:j + 1], vel[:, j:j + 1])
        np.testing.assert_allclose(forward_dynamics(batch, rot, vel, sigma, flow)[:, j],
                                   forward_dynamics(alone, *one, sigma[:, j:j + 1],
                                                    flow[:, j:j + 1])[:, 0], rtol=1e-14)
        np.testing.assert_allclose(inverse_dynamics(batch, rot, vel, acc)[:, j],
                                   inverse_dynamics(alone, *one, acc[:, j:j + 1])[:, 0], rtol=1e-14)
        np.testing.assert_allclose(restoring_wrench(batch, rot)[:, j],
                                   restoring_wrench(alone, one[0])[:, 0], rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("in_current", [False, True])
def test_the_bound_body_acceleration_is_the_forward_dynamics(in_current):
    """body_acceleration_function(model, in_current) is body_acceleration with the model's
    constants bound: in still water (relative velocity = velocity) without the transport
    term, in a current with it; both are forward_dynamics on floats."""
    model = _tilted_odin()
    rng = np.random.default_rng(32)
    rot = rotation_from_euler(rng.uniform(-1, 1, (3, 1)))
    vel, sigma = rng.normal(size=(6, 1)), rng.normal(size=(6, 1))
    flow = rng.normal(0, 0.2, (3, 1)) if in_current else np.zeros((3, 1))
    bound = body_acceleration_function(model, in_current)
    args = [*rot[2, :, 0].tolist(), *vel[:, 0].tolist(), *sigma[:, 0].tolist(),
            *(vel[:3, 0] - flow[:, 0]).tolist()]
    expected = forward_dynamics(model, rot, vel, sigma, flow if in_current else None)[:, 0]
    np.testing.assert_allclose(bound(*args), expected, rtol=1e-13, atol=1e-15 * ACCELERATION)
    np.testing.assert_allclose(body_acceleration(model, *args),
                               forward_dynamics(model, rot, vel, sigma, flow)[:, 0],
                               rtol=1e-13, atol=1e-15 * ACCELERATION)


# --- the float path of a few samples is the array path ------------------------------------


@settings(max_examples=200, deadline=None)
@given(st.integers(1, dynamics.POINTWISE_SAMPLES), st.data())
def test_pointwise_is_the_array_path_bit_for_bit(n, data):
    """Random attitudes (not only rotations: the balance is elementwise in d = R[2]),
    velocities and accelerations with signed zeros, tiny values and infinities; with and
    without a current."""
    model = VehicleModel(**ODIN)
    rot = np.array(data.draw(st.lists(_VALUES, min_size=9 * n, max_size=9 * n))).reshape(3, 3, n)
    vel = np.array(data.draw(st.lists(_VALUES, min_size=6 * n, max_size=6 * n))).reshape(6, n)
    acc = np.array(data.draw(st.lists(_VALUES, min_size=6 * n, max_size=6 * n))).reshape(6, n)
    flow = np.array(data.draw(st.lists(_VALUES, min_size=3 * n, max_size=3 * n))).reshape(3, n)
    mp = pytest.MonkeyPatch()
    with np.errstate(all="ignore"):
        for fn, args in ((restoring_wrench, (model, rot)), (hold_wrench, (model, rot)),
                         (passive_wrench, (model, rot, vel)), (passive_wrench, (model, rot, vel, flow)),
                         (inverse_dynamics, (model, rot, vel, acc))):
            got = fn(*args)
            want = _array_path(mp, fn, *args)
            assert got.shape == want.shape and got.dtype == want.dtype and got.flags.c_contiguous
            # NaNs (inf - inf) may differ in their sign bit only; every other bit agrees.
            same = (got.view(np.uint64) == want.view(np.uint64)) | (np.isnan(got) & np.isnan(want))
            assert same.all(), fn.__name__


def test_other_shapes_and_types_take_the_array_path(monkeypatch):
    """float32 stays float32, a current of more samples broadcasts, a rotation with a
    further axis keeps it, a batch of vehicles broadcasts: as the array path gives."""
    model = VehicleModel(**ODIN)
    rot = np.eye(3)[:, :, None]
    vel = np.full((6, 1), 0.3)
    cases = [(passive_wrench, (model, rot.astype(np.float32), vel.astype(np.float32))),
             (passive_wrench, (model, rot, vel, np.full((3, 5), 0.1))),
             (restoring_wrench, (model, np.eye(3)[:, :, None, None])),
             (passive_wrench, (VehicleModel(**{**ODIN, "mass_kg": np.array([100.0, 120.0])}), rot, vel))]
    for fn, args in cases:
        got = fn(*args)
        monkeypatch.setattr(dynamics, "POINTWISE_SAMPLES", 0)
        want = fn(*args)
        monkeypatch.undo()
        assert got.shape == want.shape and got.dtype == want.dtype
        assert got.tobytes() == want.tobytes()
