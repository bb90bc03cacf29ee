"""odinc/compiler/shooting/sensitivity.py: a flight's derivatives in its control values from
the variational equations along it, against a closed form (a surge without drag), against
central differences of single flights at checkpoints along a tilted, turning leg with
restoring and an entry, and the residual Jacobian that the fit's Jacobians are made of."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import MM, mission

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.shooting import sensitivity
from odinc.compiler.shooting.flights import (
    end_residual,
    fly_leg,
    fly_leg_linearised,
    leg_knots,
    shooting_legs,
)
from odinc.compiler.shooting.layout import knot_owners, plateau_layout
from odinc.compiler.shooting.sensitivity import flown_sensitivities, residual_jacobian
from odinc.integrate.controls import PiecewiseLinearControl
from odinc.integrate.kernel import simulate
from odinc.mission.presets import ODIN
from odinc.model.dynamics import VehicleModel

#: The flights' tolerance where a test compares them with each other.
TIGHT = 1e-11
#: Central-difference step of the oracles, N or N·m.
STEP = 1e-3


def test_a_surge_without_drag_moves_by_the_double_integral_of_the_trapezoid():
    """No drag, no restoring, at rest: ν̇ = X / (m + M_f) along x, so a change δX of a value
    whose trapezoid is φ(t) moves the vehicle by δx(T) = δX / (m + M_f) ∫₀ᵀ (T − t) φ(t) dt and
    its speed by δX / (m + M_f) ∫₀ᵀ φ(t) dt, and nothing else (no turn, no sway). For knots
    0, 1, 3, 4 s holding 0, 1, 1, 0 (the value's trapezoid: ramps of 1 s around a 2 s
    plateau) and T = 5 s: ∫ φ = 3 s and ∫ (T − t) φ = 3 s × 3 s (the trapezoid is symmetric
    about t = 2 s). The Runge–Kutta step is exact for this piecewise cubic double integral."""
    model = dataclasses.replace(VehicleModel(**ODIN), drag=np.zeros(6), restoring=False)
    g = float(model.generalized_mass[0])
    knots = np.array([0.0, 1.0, 3.0, 4.0, 5.0])
    wrench = np.zeros((6, 5))
    wrench[0] = [0.0, 2.0, 2.0, 0.0, 0.0]
    owners = np.array([-1, 0, 0, -1, -1])
    states, d = flown_sensitivities(model, knots, wrench, owners, 1, np.zeros(3), np.zeros(3),
                                    np.array([2.5, 5.0]), TIGHT, 1.0)
    assert d.shape == (13, 2, 6)
    np.testing.assert_allclose(d[0, 1, 0], 9.0 / g, rtol=1e-12)
    np.testing.assert_allclose(d[7, 1, 0], 3.0 / g, rtol=1e-12)
    # at 2.5 s: ∫₀^2.5 φ = 0.5 + 1.5 = 2 s; ∫₀^2.5 (2.5 − t) φ dt = ∫₀¹ (2.5 − t) t dt + ∫₁^2.5 (2.5 − t) dt
    #   = (1.25 − 1/3) + 1.125
    np.testing.assert_allclose(d[7, 0, 0], 2.0 / g, rtol=1e-12)
    np.testing.assert_allclose(d[0, 0, 0], (1.25 - 1.0 / 3.0 + 1.125) / g, rtol=1e-12)
    others = np.delete(d[:, :, 0], [0, 3, 7], axis=0)  # y, z, the turn, the other speeds
    assert np.abs(others).max() < 1e-15
    np.testing.assert_allclose(states[0, 1], 2.0 * 9.0 / g, rtol=1e-9)


@pytest.mark.parametrize("node_step_s, relative", [(sensitivity.NODE_STEP_S, 2e-4), (0.05, 5e-5)])
def test_the_derivatives_along_a_turning_leg_are_the_central_differences_of_flights(
        monkeypatch, node_step_s, relative):
    """A pitch of 20° with a yaw of 40° while moving (2, 1, 0.5) m (restoring on, the ODIN
    preset), its second leg entered from the first's last plateau: the derivatives of the
    position, quaternion and twist at five times along the leg in the entry's surge, a middle
    plateau's pitch moment and the last plateau's yaw moment are those of central
    differences of single flights at 1e-11. Measured: 1.4e-4 of each column's largest entry
    on the default nodes (0.2 s apart: the Runge–Kutta step's error, which falls as h⁴) and
    2e-5 on nodes 0.05 s or 0.1 s apart (the differences' own error); 1e-12 absolute for
    their rounding."""
    monkeypatch.setattr(sensitivity, "NODE_STEP_S", node_step_s)
    c = compile_mission(mission([
        {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 6},
        {"kind": "twist", "linear_m": [2, 1, 0.5], "angular_deg": [0, 20, 40], "duration_s": 10}],
        start={"position_m": [0, 0, 3]}), coverage=False, allocate=False)
    layout = plateau_layout(c.schedule, 2, 2.0)
    leg = shooting_legs(c.model, c.plan, layout)[1]
    values = layout.value.copy()
    t, w = leg_knots(layout, leg, values)
    duration = leg.t1_s - leg.t0_s
    samples = np.array([0.4, 2.0, 5.5, 9.0, duration])
    columns = 1 + leg.plateaus.size
    _states, d = flown_sensitivities(c.model, t, w, knot_owners(layout, leg), columns,
                                    leg.start_position_m, leg.start_attitude_rad, samples,
                                    TIGHT, 1.0)
    middle = leg.plateaus.size // 2
    for plateau, component, column in ((leg.entry, 0, 0), (int(leg.plateaus[middle]), 4,
                                                            6 * (1 + middle) + 4),
                                       (int(leg.plateaus[-1]), 5, 6 * leg.plateaus.size + 5)):
        flown = []
        for sign in (1.0, -1.0):
            moved = values.copy()
            moved[component, plateau] += sign * STEP
            tm, wm = leg_knots(layout, leg, moved)
            run = simulate(c.model, PiecewiseLinearControl(tm, wm), duration, leg.start_position_m,
                           leg.start_attitude_rad, samples, rtol=TIGHT, atol=TIGHT)
            flown.append(np.concatenate([run.position_m, run.quaternion, run.velocity]))
        expected = (flown[0] - flown[1]) / (2.0 * STEP)
        assert np.abs(expected).max() > 1e-4  # the column does move the leg
        np.testing.assert_allclose(d[:, :, column], expected,
                                   atol=relative * np.abs(expected).max() + 1e-12,
                                   err_msg=str(column))


def test_the_residual_jacobian_of_a_leg_is_that_of_its_flights():
    """fly_leg_linearised's residual is fly_leg's at the same tolerance, to the integrator's
    rounding (the same steps: samples are read off its dense output), and its Jacobian's
    plateau columns are the central differences of fly_leg's residuals (1e-4 of the largest
    entry, as above); the first leg's entry columns are zero (its entry is the schedule's zero
    start)."""
    c = compile_mission(mission([
        {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 8},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 8}],
        start={"position_m": [0, 0, 2]}), coverage=False, allocate=False)
    layout = plateau_layout(c.schedule, 2, None)
    surge, yaw = shooting_legs(c.model, c.plan, layout)
    r, jac = fly_leg_linearised(c.model, layout, surge, layout.value, TIGHT, TIGHT)
    assert jac.shape == (12, 6 + 6 * surge.plateaus.size) and not jac[:, :6].any()
    np.testing.assert_allclose(r, fly_leg(c.model, layout, surge, layout.value, TIGHT, TIGHT),
                               atol=1e-9 * MM)
    _, jac = fly_leg_linearised(c.model, layout, yaw, layout.value, TIGHT, TIGHT)
    for column in (0, 5, 6, 11, 17):
        plateau, component = (yaw.entry, column) if column < 6 else (
            int(yaw.plateaus[column // 6 - 1]), column % 6)
        flown = []
        for sign in (1.0, -1.0):
            values = layout.value.copy()
            values[component, plateau] += sign * STEP
            flown.append(fly_leg(c.model, layout, yaw, values, TIGHT, TIGHT))
        expected = (flown[0] - flown[1]) / (2 * STEP)
        np.testing.assert_allclose(jac[:, column], expected, atol=1e-4 * np.abs(jac).max(),
                                   err_msg=str(column))


@pytest.mark.parametrize("scale", [1.0, 1e6])
@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 179.0])
def test_the_residual_jacobian_is_the_derivative_along_the_first_order_change(angle_deg, scale):
    """residual_jacobian of end_residual at a state turned by ``angle_deg`` from the end's
    attitude, along the change of a quaternion by a body-frame turn ½ q ⊗ (0, δθ): the
    attitude rows are d log(R_endᵀ R exp(ε δθ^))/dε at 0, the right Jacobian's inverse
    J_r⁻¹(φ) δθ (φ the error's rotation vector), J_r⁻¹ = I + ½ φ^ + (1/θ² − (1 + cos θ) /
    (2 θ sin θ)) φ^², and the position and twist rows are the change itself; also for a
    change a million times larger (a 1 h hold's derivatives reach 10⁶ rad per N·m, at rest
    where the drag has no slope: a step fixed at 10⁻⁵ of the change turned the attitude by
    10 rad there), to the same relative accuracy."""
    from odinc.model.kinematics import rotation_from_euler, rotation_to_quaternion, skew

    angle = np.radians(angle_deg)
    leg = dataclasses.make_dataclass("Leg", ["end_position_m", "end_rotation"])(
        np.zeros(3), np.eye(3))
    q = rotation_to_quaternion(rotation_from_euler(np.array([0.0, 0.0, angle])))
    state = np.concatenate([[1.0, 2.0, 3.0], q, np.zeros(6)])
    turn = np.array([0.3, -0.2, 0.5])
    dq = 0.5 * np.concatenate([[-q[1:] @ turn], q[0] * turn + np.cross(q[1:], turn)])
    change = scale * np.concatenate([[0.1, 0.0, -0.2], dq, np.arange(1.0, 7.0)])
    jac = residual_jacobian(lambda y: end_residual(leg, y), state, change[:, None])[:, 0] / scale
    phi = np.array([0.0, 0.0, angle])
    theta = float(np.linalg.norm(phi))
    inverse = np.eye(3) + 0.5 * skew(phi)
    if theta > 0:
        inverse += (1 / theta**2 - (1 + np.cos(theta)) / (2 * theta * np.sin(theta))) * (
            skew(phi) @ skew(phi))
    np.testing.assert_allclose(jac[3:6], inverse @ turn, atol=1e-8)
    np.testing.assert_allclose(jac[[0, 1, 2, 6, 7, 8, 9, 10, 11]],
                               np.concatenate([[0.1, 0.0, -0.2], np.arange(1.0, 7.0)]), atol=1e-9)


def test_nodes_hold_every_knot_and_sample_and_are_at_most_a_step_apart():
    """_nodes: 0 and the end, every knot and sample, and between them equal parts of at most
    NODE_STEP_S."""
    knots = np.array([0.0, 0.9, 3.0, 3.05])
    nodes = sensitivity._nodes(knots, np.array([1.0, 3.05]), 3.05)
    assert nodes[0] == 0.0 and nodes[-1] == 3.05
    assert set(knots.tolist()) <= set(nodes.tolist()) and 1.0 in nodes.tolist()
    assert np.all(np.diff(nodes) > 0) and np.diff(nodes).max() <= sensitivity.NODE_STEP_S + 1e-12


def test_blocks_of_intervals_give_the_derivatives_of_the_whole(monkeypatch):
    """The intervals' matrices are built NODE_BLOCK at a time (a 4 h leg's 72 000 at once
    would hold gigabytes): blocks of 7 give what blocks of the default size give, to
    rounding."""
    c = compile_mission(mission([{"kind": "twist", "linear_m": [1, 0.5, 0], "angular_deg": [0, 10, 30],
                                  "duration_s": 12}], start={"position_m": [0, 0, 3]}),
                        coverage=False, allocate=False)
    layout = plateau_layout(c.schedule, 1, 2.0)
    (leg,) = shooting_legs(c.model, c.plan, layout)
    whole = fly_leg_linearised(c.model, layout, leg, layout.value, 1e-9, 1e-9)
    monkeypatch.setattr(sensitivity, "NODE_BLOCK", 7)
    blocks = fly_leg_linearised(c.model, layout, leg, layout.value, 1e-9, 1e-9)
    assert np.array_equal(whole[0], blocks[0])
    np.testing.assert_allclose(blocks[1], whole[1], rtol=0, atol=1e-12 * np.abs(whole[1]).max())


def test_the_end_alone_comes_backwards_and_agrees_with_the_forward_pass():
    """Asked for the end alone (the solves' Jacobians), the derivatives come from the
    adjoint pass backwards (a 12 × 12 matrix whatever the number of values); asked for a
    sample just before the end as well, from the forward pass: the same end derivatives, to
    1e-9 of the largest (the extra node changes the steps by rounding)."""
    c = compile_mission(mission([{"kind": "translate", "delta_m": [1, 0.5, 0], "duration_s": 8},
                                 {"kind": "twist", "linear_m": [0, 1, 0], "angular_deg": [0, 15, 20],
                                  "duration_s": 9}], start={"position_m": [0, 0, 3]}),
                        coverage=False, allocate=False)
    layout = plateau_layout(c.schedule, 2, 2.0)
    leg = shooting_legs(c.model, c.plan, layout)[1]
    t, w = leg_knots(layout, leg, layout.value)
    duration = leg.t1_s - leg.t0_s
    args = (c.model, t, w, knot_owners(layout, leg), 1 + leg.plateaus.size,
            leg.start_position_m, leg.start_attitude_rad)
    _, backwards = flown_sensitivities(*args, np.array([duration]), TIGHT, 1.0)
    _, forwards = flown_sensitivities(*args, np.array([duration - 1e-6, duration]), TIGHT, 1.0)
    assert np.abs(backwards[:, 0, :6]).max() > 0  # the entry's columns too
    np.testing.assert_allclose(backwards[:, 0], forwards[:, 1],
                               atol=1e-9 * np.abs(forwards[:, 1]).max())


def test_a_stiff_pendulum_gets_nodes_fine_enough_and_the_derivatives_of_its_flights(monkeypatch):
    """A 30 t vehicle with ODIN's inertia, centre of gravity and buoyancy scaled to its weight
    (found by an attack): its roll/pitch pendulum is stiff, ω = √(W z_G / J) ≈ 20 rad/s
    against ODIN's 1.3, so on the 0.2 s nodes h ω ≈ 3.9, past the classical Runge–Kutta
    step's stability (2.8), and the derivatives of a 200 s leg overflowed ("cannot be
    flown", exit 1). Its nodes are made finer, h √‖A²‖∞ at its start (at rest) brought to
    :data:`sensitivity.NODE_RATE`, the leg flown once on them. The
    derivatives of a 20 s move's end state in its first plateau's pitch moment (the swing,
    64 periods later) and surge (the move) are then those of central differences of flights
    at 1e-11: the step's phase error is about (h ω)⁴ per period, measured 2.3e-3 of the
    column's largest entry at 0.1 (and 1.3e-2 at 0.15, 0.21 at 0.3: fourth order); the
    oracle's step is 0.01 N·m, whose own error at 1e-3 N·m was 5e-4."""
    vehicle = {"preset": "odin", "mass_kg": 30000, "weight_n": 294300.0,
               "buoyancy_n": 294301.3}
    c = compile_mission(mission([{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 20}],
                                vehicle=vehicle, start={"position_m": [0, 0, 3]}),
                        coverage=False, allocate=False)
    layout = plateau_layout(c.schedule, 2, 2.0)
    leg = shooting_legs(c.model, c.plan, layout)[0]
    values = layout.value.copy()
    t, w = leg_knots(layout, leg, values)
    duration = leg.t1_s - leg.t0_s
    samples = np.array([duration])
    columns = 1 + leg.plateaus.size
    steps_s = []
    real = sensitivity._flown_sensitivities
    monkeypatch.setattr(sensitivity, "_flown_sensitivities",
                        lambda *a: steps_s.append(a[-1]) or real(*a))
    _states, d = flown_sensitivities(c.model, t, w, knot_owners(layout, leg), columns,
                                     leg.start_position_m, leg.start_attitude_rad, samples,
                                     TIGHT, 1.0)
    assert len(steps_s) == 1 and steps_s[0] < sensitivity.NODE_STEP_S / 30
    # At most MAX_SENSITIVITY_NODES nodes a leg: the refinement stops at duration / that
    # (here 1000 nodes, 0.02 s).
    monkeypatch.setattr(sensitivity, "MAX_SENSITIVITY_NODES", 1000)
    steps_s.clear()
    flown_sensitivities(c.model, t, w, knot_owners(layout, leg), columns, leg.start_position_m,
                        leg.start_attitude_rad, samples, TIGHT, 1.0)
    assert steps_s == [pytest.approx(duration / 1000)]
    step = 10 * STEP
    for component, column in ((4, 10), (0, 6)):
        flown = []
        for sign in (1.0, -1.0):
            moved = values.copy()
            moved[component, int(leg.plateaus[0])] += sign * step
            tm, wm = leg_knots(layout, leg, moved)
            run = simulate(c.model, PiecewiseLinearControl(tm, wm), duration, leg.start_position_m,
                           leg.start_attitude_rad, samples, rtol=TIGHT, atol=TIGHT)
            flown.append(np.concatenate([run.position_m, run.quaternion, run.velocity]))
        expected = (flown[0] - flown[1]) / (2.0 * step)
        assert np.abs(expected).max() > 1e-8
        np.testing.assert_allclose(d[:, :, column], expected,
                                   atol=5e-3 * np.abs(expected).max() + 1e-12,
                                   err_msg=str(column))


def _spacings(monkeypatch) -> list:
    """The node spacing of every flight with variational equations from now on."""
    steps_s: list = []
    real = sensitivity._flown_sensitivities
    monkeypatch.setattr(sensitivity, "_flown_sensitivities",
                        lambda *a: steps_s.append(a[-1]) or real(*a))
    return steps_s


def test_odins_legs_keep_their_nodes(monkeypatch):
    """ODIN at rest and along these plans stays under :data:`sensitivity.STIFF_NODE_RATE`
    on the default nodes (h ρ 0.25 level, 0.29 at −60° pitch), so its legs keep them, and
    their derivatives are what they were: a 180° yaw in 3.3 s and a pitch through 90° (89°
    to 91° in 10 s) are linearised on 0.2 s nodes, each flown once, judged on their plans
    as the fit judges them."""
    steps_s = _spacings(monkeypatch)
    for legs, attitude in (([{"kind": "rotate", "axis": "yaw", "angle_deg": 180,
                              "duration_s": 3.3}], [0, 0, 0]),
                           ([{"kind": "rotate", "axis": "pitch", "angle_deg": 2,
                              "duration_s": 10}], [0, 89, 0])):
        c = compile_mission(mission(legs, start={"position_m": [0, 0, 2],
                                                 "attitude_deg": attitude}),
                            coverage=False, allocate=False)
        layout = plateau_layout(c.schedule, 2, 2.0)
        (leg,) = shooting_legs(c.model, c.plan, layout)
        assert sensitivity.NODE_STEP_S * leg.planned_rates_1_s[0] < sensitivity.STIFF_NODE_RATE
        t, w = leg_knots(layout, leg, layout.value)
        flown_sensitivities(c.model, t, w, knot_owners(layout, leg), 1 + leg.plateaus.size,
                            leg.start_position_m, leg.start_attitude_rad,
                            np.array([leg.t1_s - leg.t0_s]), TIGHT, 1.0,
                            planned_rates_1_s=leg.planned_rates_1_s)
    assert steps_s == [sensitivity.NODE_STEP_S] * 2


#: A 20 kg vehicle with ODIN's drag, 0.2 kg·m² of inertia and its centre of buoyancy at its
#: centre of gravity (found by a review): nothing restores it at rest, but its yaw drag at
#: speed is stiff.
LIGHT = {"preset": "odin", "mass_kg": 20, "added_mass_kg": [10, 10, 10], "weight_n": 196.2,
         "buoyancy_n": 196.4, "inertia_kg_m2": [0.2, 0.2, 0.2], "cb_m": [0, 0, 0]}
#: Its 180° yaw in 4 s, alone and as the short member of a parallel leg of 204 s.
LIGHT_YAW = {"kind": "rotate", "axis": "yaw", "angle_deg": 180, "duration_s": 4}


@pytest.mark.parametrize("legs", [[LIGHT_YAW], [{"kind": "parallel", "legs": [
    LIGHT_YAW, {"kind": "hold", "duration_s": 204}]}]], ids=["alone", "parallel-member"])
def test_a_vehicle_fast_only_in_motion_is_judged_on_its_plan(monkeypatch, legs):
    """The light vehicle's 180° yaw in 4 s: at rest its linearised motion is slow (h ρ
    under :data:`sensitivity.STIFF_NODE_RATE` on the 0.2 s nodes: no restoring moment), but
    at the turn's peak rate the quadratic yaw drag damps r at 2 N_r |r| / J per second, over
    30/s (h ρ ≈ 7, past the Runge–Kutta step's stability of 2.8). Judged at the start
    alone, its derivatives were wrong and the fit refused the valid mission (its end off by
    16 mm and 71°); judged on its plan (:func:`sensitivity.planned_rates_1_s`), its nodes
    are made finer and the fit reaches the end. As the 4 s member of a 204 s parallel leg
    the turn fell between the leg's 33 evenly spaced states (found by a review): each flow
    is sampled too. The rate is a damping (no oscillation), so the nodes bring h ρ to 1, not
    to :data:`sensitivity.NODE_RATE`. The same fit with the plan's rates taken away must
    fail, or this test shows nothing."""
    from odinc.compiler.shooting.fit import REQUIRED
    from odinc.errors import InfeasibleError
    from odinc.model.kinematics import rotation_from_euler

    m = mission(legs, vehicle=LIGHT, start={"position_m": [0, 0, 3]},
                discretise={"method": "shooting"})
    steps_s = _spacings(monkeypatch)
    c = compile_mission(m, coverage=False, allocate=False)
    (leg,) = c.plan.legs
    at_rest, _ = sensitivity._system(c.model, rotation_from_euler(np.zeros(3))[:, :, None],
                                     np.zeros((6, 1)), np.zeros((6, 1)))
    h = sensitivity.NODE_STEP_S
    assert h * sensitivity._rates_1_s(at_rest)[0] < sensitivity.STIFF_NODE_RATE
    ((rho, omega),) = sensitivity.planned_rates_1_s(c.model, [leg])
    assert h * rho > 2.8 and h * omega < sensitivity.STIFF_NODE_RATE
    assert steps_s and all(step == pytest.approx(sensitivity.STIFF_NODE_RATE / rho)
                           for step in steps_s)
    fit = c.shooting
    assert fit.position_error_m.max() < REQUIRED.position_m
    assert np.radians(fit.attitude_error_deg.max()) < REQUIRED.attitude_rad
    monkeypatch.setattr(sensitivity, "planned_rates_1_s", lambda model, legs: np.zeros((len(legs), 2)))
    with pytest.raises(InfeasibleError, match="parallel|rotate"):
        compile_mission(m, coverage=False, allocate=False)
