"""odinc/compiler/shooting/flights.py: the shooting fit's flights on a two-leg mission: each
leg's problem (its plateaus, entry and end), the end residual, a leg flown alone, the
Jacobians from the legs' variational equations and the start's jobs, the release after
the last leg end, and the refusal naming the legs that miss."""

from __future__ import annotations

import dataclasses
import functools
import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import DEG, MM, mission

from odinc.compiler.build import vehicle_model
from odinc.compiler.pipeline import compile_mission
from odinc.compiler.shooting import flights
from odinc.compiler.shooting.flights import (
    end_residual,
    fit_failure,
    fly_leg,
    fly_leg_linearised,
    leg_jacobian,
    release_state,
    shooting_legs,
)
from odinc.compiler.shooting.layout import plateau_layout
from odinc.model.kinematics import euler_from_rotation, rotation_from_euler, rotation_to_quaternion

#: The flights' tolerance where a test compares flights with each other.
TIGHT = 1e-10


@functools.cache
def surge_then_yaw():
    """A 1 m surge in 8 s, then a 30° yaw in 8 s: the Eq. 18 compile, its layout (two
    plateaus a leg) and the legs' shooting problems."""
    c = compile_mission(mission([
        {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 8},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 8}],
        start={"position_m": [0, 0, 2]}), coverage=False, allocate=False)
    layout = plateau_layout(c.schedule, len(c.plan.legs), None)
    return c, layout, shooting_legs(c.model, c.plan, layout)


def test_each_legs_problem_runs_from_its_entry_knot_to_where_its_last_plateau_ends():
    """Leg 0 enters from the schedule's zero start (entry −1) at 0 s; leg 1's entry is leg 0's
    last plateau, its ramp starting where that plateau ends; each leg is judged at the end
    of its last plateau, against its planned end pose, from its planned start."""
    c, layout, (surge, yaw) = surge_then_yaw()
    assert surge.plateaus.tolist() == [0, 1] and yaw.plateaus.tolist() == [2, 3]
    assert (surge.entry, yaw.entry) == (-1, 1)
    assert surge.t0_s == 0.0 and yaw.t0_s == layout.end_s[1]
    assert (surge.t1_s, yaw.t1_s) == (layout.end_s[1], layout.end_s[3])
    assert yaw.t1_s == pytest.approx(16 + 4 * 0.9)
    np.testing.assert_allclose(yaw.start_position_m, [1, 0, 2], atol=1e-12 * MM)
    np.testing.assert_allclose(np.degrees(euler_from_rotation(yaw.end_rotation)), [0, 0, 30],
                               atol=1e-12 * DEG)
    assert (yaw.label, yaw.path) == ("rotate (legs[1])", ("legs", 1))
    assert not surge.plateaus.flags.writeable and not yaw.end_position_m.flags.writeable
    orphan = dataclasses.replace(layout, leg=np.zeros_like(layout.leg))
    with pytest.raises(ValueError, match=r"rotate \(legs\[1\]\) has no plateau in the schedule"):
        shooting_legs(c.model, c.plan, orphan)


def test_the_end_residual_is_the_position_attitude_and_twist_errors():
    """From final states y (13, N) = (p, q, ν): p − p_end, log(R_endᵀ R) and the twist itself;
    the quaternion is normalised first (a state at twice its length is the same pose)."""
    leg = SimpleNamespace(end_position_m=np.array([1.0, 2.0, 3.0]),
                          end_rotation=rotation_from_euler(np.radians([0.0, 0.0, 90.0])))
    at = rotation_to_quaternion(rotation_from_euler(np.radians([0.0, 0.0, 91.0])))
    y = np.stack([np.concatenate([[1.0, 2.0, 3.0], leg_q, np.zeros(6)])
                  for leg_q in (rotation_to_quaternion(leg.end_rotation), 2.0 * at)], axis=1)
    y[0, 1], y[7:13, 1] = 1.003, np.arange(1.0, 7.0)
    r = end_residual(leg, y)
    assert r.shape == (12, 2)
    np.testing.assert_allclose(r[:, 0], 0.0, atol=1e-15)
    np.testing.assert_allclose(r[0:3, 1], [3 * MM, 0, 0], atol=1e-12 * MM)
    np.testing.assert_allclose(r[3:6, 1], [0, 0, math.radians(1.0)], atol=1e-12)
    assert r[6:12, 1].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]


def test_a_leg_at_rest_under_no_wrench_stays_exactly_where_it_is():
    """A hold without restoring: its Eq. 18 plateaus are zero and the vehicle starts at rest,
    so the flight never moves and the residual is zero to the last bit."""
    c = compile_mission(mission([{"kind": "hold", "duration_s": 4}], restoring="ignore"),
                        coverage=False, allocate=False)
    layout = plateau_layout(c.schedule, 1, None)
    (hold,) = shooting_legs(c.model, c.plan, layout)
    assert not layout.value.any()
    assert not fly_leg(c.model, layout, hold, layout.value, 1e-9, 1e-9).any()


def test_a_legs_jacobian_is_its_flights_with_the_variational_equations():
    """leg_jacobian (a re-linearisation) is fly_leg_linearised's Jacobian (12, 6 + 6 P) at the
    same tolerance, bit for bit (tests/unit/test_sensitivity.py checks that against central
    differences of flights); the first leg's entry columns are zero (its entry is the
    schedule's zero start, not a value), the second's are not."""
    c, layout, (surge, yaw) = surge_then_yaw()
    j_surge = leg_jacobian(c.model, layout, surge, layout.value, TIGHT)
    j_yaw = leg_jacobian(c.model, layout, yaw, layout.value, TIGHT)
    assert j_surge.shape == (12, 18) and j_yaw.shape == (12, 18)
    assert not j_surge[:, :6].any() and np.abs(j_yaw[:, :6]).max() > 0
    _, alone = fly_leg_linearised(c.model, layout, yaw, layout.value, TIGHT, TIGHT,
                                  flights.JACOBIAN_MAX_STEP_S)
    assert np.array_equal(j_yaw, alone)


def test_the_start_is_cut_into_jobs_of_legs_by_their_jacobian_columns(monkeypatch):
    """Jobs of consecutive legs of at most BATCH_RUNS Jacobian columns and rows (two per
    component): 24 (the surge, no entry) and 36 (the yaw) make one job of 600, or two of
    30 (jacobian_groups, which the fit's start sends to its pool one by one)."""
    _, _, legs = surge_then_yaw()
    assert flights.jacobian_groups(legs) == [[0, 1]]
    monkeypatch.setattr(flights, "BATCH_RUNS", 30)
    assert flights.jacobian_groups(legs) == [[0], [1]]


def test_the_release_ramps_the_last_plateau_out_from_the_planned_end():
    """Released from rest with X = F, ramped to zero over r = 0.9 s, without drag or
    restoring: ν = F r / 2m and a drift F r² / 3m along the bow, which a yaw of 90° turns
    to the earth's y; nothing turns."""
    m = mission([{"kind": "hold", "duration_s": 1}], restoring="ignore",
                vehicle={"preset": "odin", "drag": [0, 0, 0, 0, 0, 0]})
    model = vehicle_model(m)
    mass, force, ramp = float(model.generalized_mass[0]), 12.0, 0.9
    values = np.zeros((6, 3))
    values[0, -1] = force
    yawed = rotation_from_euler(np.radians([0.0, 0.0, 90.0]))
    state = release_state(model, SimpleNamespace(ramp_s=ramp), values, np.array([1.0, 2.0, 3.0]),
                          yawed, TIGHT, TIGHT)
    assert state.duration_s == ramp
    np.testing.assert_allclose(state.velocity, [force * ramp / (2 * mass), 0, 0, 0, 0, 0],
                               atol=1e-9)
    np.testing.assert_allclose(state.position_drift_m, [0, force * ramp**2 / (3 * mass), 0],
                               atol=1e-6 * MM)
    np.testing.assert_allclose(state.attitude_change_rad, 0.0, atol=1e-12)


def test_the_refusal_names_each_leg_that_misses_with_its_residual():
    _, _, legs = surge_then_yaw()
    r = np.zeros(12)
    r[0], r[5], r[7], r[9] = 0.002, math.radians(0.5), 0.25, math.radians(3.0)
    error = fit_failure(legs, {1: "the 30 Gauss–Newton steps ran out"}, {1: r})
    assert str(error).startswith(
        "shooting: the schedule cannot be made to reach the end of rotate (legs[1]) at rest "
        "(within 1 mm, 0.05 deg, 1 mm/s, 0.05 deg/s by default); lengthen a short leg or split "
        "a long one (open loop, a long leg drifts), or fly the Eq. 18 schedule with "
        "discretise.method: impulse (--method impulse)")
    (detail,) = error.details
    assert detail.path == ("legs", 1)
    assert detail.message == ("rotate (legs[1]): the 30 Gauss–Newton steps ran out; leg end off "
                              "by 0.002 m, 0.5 deg, 0.25 m/s, 3 deg/s")
    (plain,) = fit_failure(legs, {0: "why"}, {}).details
    assert plain.message == "translate (legs[0]): why"


def test_a_held_end_is_its_poses_hold_and_the_piece_before_keeps_the_impulse():
    """flights.held_end_values on surge_then_yaw's layout with the surge's last plateau
    split (three pieces): its last piece is σ_hold = −(f_r, m_r) at the surge's end pose
    (ODIN level: heave W − B = 1.3 N, no moment), and the impulse of the leg's pieces is
    what it was: each plateau's trapezoid has the area of its held time h plus one ramp r,
    so Σ_p x_p (h_p + r) is unchanged (the piece before takes x + (x − σ_hold)(h_k + r) /
    (h_{k−1} + r)). The yaw, the mission's last leg, keeps its plateaus fitted; a leg of
    two plateaus (12 values for 12 conditions) is not held; nor is one whose hold is outside
    the working thrusters' span."""
    from odinc.compiler.shooting.layout import split_plateau
    from odinc.model.dynamics import hold_wrench

    c, layout, legs = surge_then_yaw()
    split, _ = split_plateau(layout, 0, last=True)
    legs = [flights.relaid_leg(lg, split) for lg in legs]
    value, held = flights.held_end_values(c.model, split, legs, last=1)
    assert [lg.held_end for lg in held] == [True, False]
    hold = hold_wrench(c.model, legs[0].end_rotation[:, :, None])[:, 0]
    np.testing.assert_allclose(hold, [0, 0, 1.3, 0, 0, 0], atol=1e-12)
    k = legs[0].plateaus
    assert np.array_equal(value[:, k[-1]], hold)
    area = split.end_s[k] - split.start_s[k] + split.ramp_s
    np.testing.assert_allclose(value[:, k] @ area, split.value[:, k] @ area, atol=1e-12)
    assert np.array_equal(value[:, legs[1].plateaus], split.value[:, legs[1].plateaus])
    # Two plateaus: not held; a span without heave (the hold's 1.3 N is outside it): not held.
    assert not flights.held_end_values(c.model, layout, surge_then_yaw()[2], last=1)[1][0].held_end
    no_heave = np.diag([1.0, 1, 0, 1, 1, 1])
    value, held = flights.held_end_values(c.model, split, legs, no_heave, last=1)
    assert not held[0].held_end and np.array_equal(value, split.value)


def test_a_held_plateau_is_left_out_of_the_jacobian_and_the_step():
    """fitted_columns zeroes a held last plateau's six columns and fitted_step its values:
    the step so kept has the same effect on the linear model, J_f δ = J_f δ_kept; a leg that
    is not held is left as it is."""
    held = SimpleNamespace(plateaus=np.arange(3), held_end=True)
    free = SimpleNamespace(plateaus=np.arange(3), held_end=False)
    jac = np.random.default_rng(1).normal(size=(12, 18))
    step = np.random.default_rng(2).normal(size=(6, 3))
    j_f = flights.fitted_columns(held, jac)
    assert not j_f[:, 12:].any() and np.array_equal(j_f[:, :12], jac[:, :12])
    kept = flights.fitted_step(held, step)
    assert not kept[:, 2].any() and np.array_equal(kept[:, :2], step[:, :2])
    np.testing.assert_allclose(j_f @ kept.T.ravel(), j_f @ step.T.ravel(), atol=1e-12)
    assert np.array_equal(flights.fitted_columns(free, jac), jac)
    assert flights.fitted_step(free, step) is step
