"""odinc/compiler/schedule/continuous.py: the continuous control along the plan by inverse
dynamics (Eq. 15), a settle's hold wrench, the many-leg pass and the mission's control
across leg boundaries."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import NEWTON, mission

from odinc.compiler.build import mission_record, vehicle_model
from odinc.compiler.plan.planner import plan_mission
from odinc.compiler.schedule.continuous import (
    leg_control,
    leg_control_and_hold,
    legs_control_and_hold,
    legs_sigma_hold,
    mission_control,
    unturned_settles,
)
from odinc.model.dynamics import forward_dynamics, hold_wrench
from odinc.model.kinematics import rotation_from_euler

NO_DRAG = {"preset": "odin", "drag": [0, 0, 0, 0, 0, 0]}


def compiled(legs, **top):
    m = mission(legs, **top)
    return vehicle_model(m), plan_mission(mission_record(m))


def test_a_surge_without_drag_or_restoring_is_mass_times_acceleration():
    """Eq. 15 for a body translation of L = 2 m in T = 10 s without drag and restoring:
    σ = G v̇, so X = (m + M_f^u) L s̈(t) with the cubic's s̈ = (6 − 12u)/T², the other five
    components zero: +0.12 (m + M_f^u) N at the start, −0.12 (m + M_f^u) N at the end."""
    model, plan = compiled([{"kind": "translate", "delta_m": [2, 0, 0], "duration_s": 10}],
                           restoring="ignore", vehicle=NO_DRAG)
    t = np.linspace(0.0, 10.0, 11)
    sigma = leg_control(model, plan.legs[0], t)
    m11 = float(model.generalized_mass[0])
    np.testing.assert_allclose(sigma[0], m11 * 2.0 * (6 - 12 * t / 10) / 100, atol=1e-9 * NEWTON)
    assert np.abs(sigma[1:]).max() < 1e-12 * NEWTON


def test_the_control_flown_gives_back_the_planned_acceleration():
    """Oracle: forward_dynamics (Eqs. 11–12) under σ(t), at the planned pose and velocity, is
    the plan's body acceleration, on a pitched earth-frame line with drag and restoring and
    on a twist."""
    model, plan = compiled([
        {"kind": "settle", "attitude_deg": [0, -15, 0], "duration_s": 5},
        {"kind": "translate", "delta_m": [2, -1, 0.5], "frame": "earth", "duration_s": 12},
        {"kind": "twist", "linear_m": [1.5, 0, 0.3], "angular_deg": [0, 10, 60], "duration_s": 14,
         "profile": "quintic"}])
    for leg in plan.legs[1:]:
        t = np.linspace(leg.t0_s, leg.t1_s, 9)
        rot, _, vel, acc = leg.state(t)
        sigma = leg_control(model, leg, t)
        np.testing.assert_allclose(forward_dynamics(model, rot, vel, sigma), acc, atol=1e-12)


def test_a_settle_applies_its_targets_hold_wrench_throughout():
    """A settle to a pitch of −20° is not Eq. 15: its control is the hold wrench of the
    target, the same at every instant (its hold, σ_hold, follows the planned pose)."""
    model, plan = compiled([{"kind": "settle", "attitude_deg": [0, -20, 0], "duration_s": 6}])
    leg = plan.legs[0]
    t = np.array([0.0, 2.0, 6.0])
    sigma, hold, rot = leg_control_and_hold(model, leg, t)
    target = hold_wrench(model, rotation_from_euler(np.radians([0.0, -20.0, 0.0]))[:, :, None])
    np.testing.assert_allclose(sigma, np.repeat(target, 3, axis=1), atol=1e-12 * NEWTON)
    np.testing.assert_allclose(hold[:, 0], hold_wrench(model, np.eye(3)[:, :, None])[:, 0],
                               atol=1e-12 * NEWTON)
    np.testing.assert_allclose(hold, hold_wrench(model, rot), atol=0.0)
    assert abs(hold[4, 1] - target[4, 0]) > 1e-3 * NEWTON  # on the way: not the target's yet


def test_many_legs_at_once_are_each_legs_values_bit_for_bit():
    """legs_control_and_hold evaluates the dynamics once for all legs, a settle among them:
    each leg's (σ, σ_hold, R) is leg_control_and_hold's to the last bit; no legs, no values."""
    model, plan = compiled([
        {"kind": "translate", "delta_m": [1, 0, 0.5], "duration_s": 8},
        {"kind": "settle", "attitude_deg": [0, 10, 0], "duration_s": 4},
        {"kind": "hold", "duration_s": 3},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 45, "duration_s": 6}])
    legs = list(plan.legs)
    times = [np.linspace(leg.t0_s, leg.t1_s, n) for leg, n in zip(legs, (5, 3, 1, 4))]
    for leg, t, got in zip(legs, times, legs_control_and_hold(model, legs, times)):
        for a, b in zip(leg_control_and_hold(model, leg, t), got):
            assert a.tobytes() == b.tobytes(), leg.label
    sigma, hold, rot, sizes = legs_sigma_hold(model, legs, times)
    assert sizes.tolist() == [5, 3, 1, 4] and sigma.shape == hold.shape == (6, 13)
    assert rot.shape == (3, 3, 13)
    assert legs_control_and_hold(model, [], []) == []


def test_the_mission_control_takes_the_starting_leg_at_a_boundary_and_holds_the_last():
    """At a leg boundary the control is that of the leg that starts there (here a yaw turn
    accelerating, not the surge braking); after the last leg, that of its final instant."""
    model, plan = compiled([{"kind": "translate", "delta_m": [2, 0, 0], "duration_s": 10},
                            {"kind": "rotate", "axis": "yaw", "angle_deg": 90, "duration_s": 5}])
    surge, yaw = plan.legs
    u = mission_control(model, plan, np.array([5.0, 10.0, 15.0, 40.0]))
    np.testing.assert_array_equal(u[:, 0], leg_control(model, surge, np.array([5.0]))[:, 0])
    np.testing.assert_array_equal(u[:, 1], leg_control(model, yaw, np.array([10.0]))[:, 0])
    braking = leg_control(model, surge, np.array([10.0]))[0, 0]  # X = −0.12 (m + M_f^u), at rest
    assert braking == pytest.approx(-0.12 * float(model.generalized_mass[0]), abs=1e-9 * NEWTON)
    assert abs(u[0, 1]) < 1e-9 * NEWTON and u[5, 1] > 0.0
    np.testing.assert_array_equal(u[:, 3], leg_control(model, yaw, np.array([15.0]))[:, 0])
    np.testing.assert_array_equal(u[:, 2], u[:, 3])


def test_a_settle_with_no_restoring_moment_is_found_and_its_impulse_schedule_refused():
    """A settle's control is the hold wrench of its attitude: at rest at the start the moment
    is m_r(R_start) − m_r(R_target), zero with ``restoring: ignore`` or W r_G = B r_B (ODIN's
    CB moved onto its CG), so the vehicle never turns (found by an attack: an all-zero upload
    for a 20° pitch, exit 0). ODIN as it is (CB 7 mm above the CG) turns: not found. With
    impulse, check refuses it (exit 1) at the leg; with shooting the fit turns it."""


    settle = [{"kind": "settle", "attitude_deg": [0, -20, 0], "duration_s": 5}]
    start = {"position_m": [0, 0, 2]}
    for top in ({"restoring": "ignore"}, {"vehicle": {"preset": "odin", "cb_m": [0, 0, 0]}}):
        model, plan = compiled(settle, start=start, **top)
        ((leg, angle, reason),) = unturned_settles(model, plan)
        assert leg.kind == "settle" and np.degrees(angle) == pytest.approx(20.0, abs=1e-9)
        assert reason == "start"
    model, plan = compiled(settle, start=start)
    assert unturned_settles(model, plan) == []
    level = [{"kind": "settle", "attitude_deg": [0, 0, 0], "duration_s": 5}]
    assert unturned_settles(*compiled(level, start=start, restoring="ignore")) == []
    # Within the leg ends' 0.05°, unturned is reached (a random test drew a 1e-154° pitch).
    tiny = [{"kind": "settle", "attitude_deg": [0, 0.04, 0], "duration_s": 5}]
    assert unturned_settles(*compiled(tiny, start=start, restoring="ignore")) == []
    # ODIN level, to upside down: both equilibria of the restoring moment, none turns it.
    flip = [{"kind": "settle", "attitude_deg": [-180, 0, 0], "duration_s": 10}]
    ((leg, angle, reason),) = unturned_settles(*compiled(flip, start=start))
    assert np.degrees(angle) == pytest.approx(180.0, abs=1e-9) and reason == "start"
    # A roll past 90° is no stable equilibrium of its hold wrench (stiffness B r cos φ < 0):
    # flown, ODIN rights itself instead (a review found 30° → 149.99° ending at 25.8°);
    # within 90° of tilt it is one, to ±89° of pitch.
    for to, found in ((149.99, True), (100.0, True), (80.0, False), (-89.0, False)):
        tilt = {"position_m": [0, 0, 2], "attitude_deg": [30, 0, 0]}
        legs = [{"kind": "settle", "attitude_deg": [to, 0, 0], "duration_s": 20}]
        result = unturned_settles(*compiled(legs, start=tilt))
        assert [r[2] for r in result] == (["unstable"] if found else []), to
    for pitch in (89.0, -89.0, 45.0):
        legs = [{"kind": "settle", "attitude_deg": [0, pitch, 0], "duration_s": 20}]
        assert unturned_settles(*compiled(legs, start=start)) == []


def test_check_refuses_the_unturned_settle_with_impulse_only(tmp_path):
    from conftest import unwrapped
    from typer.testing import CliRunner

    from odinc.cli.app import app

    path = tmp_path / "s.yaml"
    path.write_text("odinc: 1\nvehicle: odin\nrestoring: ignore\nstart: {position_m: [0, 0, 2]}\n"
                    "legs: [{kind: settle, attitude_deg: [0, -20, 0], duration_s: 5}]\n")
    r = CliRunner().invoke(app, ["check", str(path), "--method", "impulse"])
    assert r.exit_code == 1
    assert ("legs[0]: settle (legs[0]): a settle turns the vehicle by its restoring moment alone"
            in unwrapped(r.output))
    assert "does not bring the vehicle the 20 deg to the attitude" in unwrapped(r.output)
    assert CliRunner().invoke(app, ["check", str(path)]).exit_code == 0  # shooting
