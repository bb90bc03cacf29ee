"""The thrusters control (odinc.flight.thruster_chain): the on-board chain σ → ζ → V → thrust.

References, each independent of the code under test:

* the upload schedule itself (``pwc``): where no thruster saturates, the thrusters must
  give exactly its wrench, and the flights must agree;
* hand-computed clipped wrenches of odin8 (columns of T written out in the docstrings);
* the bounded allocation evaluated directly at dense instants (what the vehicle computes
  at every instant), against the piecewise-linear control built from a few of them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DEG, MM, NEWTON, ROOT, compiled_shipped, mission

from odinc._numeric import wrap_angle
from odinc.compiler.pipeline import compile_mission
from odinc.compiler.thrusts.allocation import allocate_bounded, allocate_pinv
from odinc.flight.fly import fly, thruster_control
from odinc.flight.thruster_chain import onboard_wrench, produced_thrust
from odinc.integrate.controls import PiecewiseLinearControl
from odinc.model.thrusters import ZERO_THRUST_N, odin8_layout

#: The module reads the full survey's shooting fit: it is computed beside the tests
#: (tests/conftest.py, lane_fit).
pytestmark = pytest.mark.shipped_fits

MISSIONS = sorted((ROOT / "missions").rglob("*.yaml"))
SQRT2 = math.sqrt(2.0)


def compiled(path):
    return compiled_shipped(path)


def surge(allocation="pinv", **top):
    """A 5 m surge in 8 s, restoring ignored: the schedule is pure X (140.0 N, then
    −53.5 N), beyond what H1 and H2 can give in reverse (−40 N each)."""
    return compile_mission(mission([{"kind": "translate", "delta_m": [5, 0, 0], "duration_s": 8}],
                                   restoring="ignore",
                                   thrusters={"preset": "odin8", "allocation": allocation}, **top))


# --- the curve round trip: dead band and range ------------------------------------------------


def test_the_curve_round_trip_is_the_thrust_clipped_to_the_range():
    """odin8's curve (−5, −0.4, 0.4, 5) V → (−40, 0, 0, 55) N. 0 N commands 0 V (inside
    the band); 1 mN commands 0.4 + 0.001·4.6/55 V, −1 mN −0.4 − 0.001·4.6/40 V, just past
    the band's edges; the curve gives each thrust back. Beyond the range: the end. Within
    ZERO_THRUST_N (1e-9 N) of zero a thrust is rounding and commands 0 V, so it comes back
    as 0 N (it commanded the band's edge, ±0.4 V: found by attacks)."""
    layout = odin8_layout()
    curve = layout.curves[0]
    assert curve.voltage_from_thrust(0.0) == 0.0
    assert curve.voltage_from_thrust(1e-3) == pytest.approx(0.4 + 1e-3 * 4.6 / 55, abs=1e-15)
    assert curve.voltage_from_thrust(-1e-3) == pytest.approx(-0.4 - 1e-3 * 4.6 / 40, abs=1e-15)
    zeta = np.array([0.0, 1e-9, -1e-9, 1e-3, -1e-3, 12.5, -39.9, 55.0, -40.0, 60.0, -45.0])
    produced = produced_thrust(layout, np.tile(zeta, (8, 1)))
    expected = np.where(np.abs(zeta) <= ZERO_THRUST_N, 0.0, np.clip(zeta, -40.0, 55.0))
    np.testing.assert_allclose(produced[0], expected, rtol=0, atol=1e-13 * NEWTON)
    assert curve.voltage_from_thrust(2e-9) > 0.4  # past the rounding: the band's edge
    # A failed thruster produces nothing whatever it is sent.
    failed = layout.with_failed("V2")
    assert np.all(produced_thrust(failed, np.full((8, 3), 7.0))[5] == 0.0)


# --- unsaturated: the thrusters give the schedule ---------------------------------------------


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_unsaturated_missions_fly_the_schedule_through_the_thrusters(path):
    """Every shipped mission (none saturates): σ_applied is the schedule's wrench at every
    knot to 1e-9 N, and at 0.01 s steps in between (the dead band costs nothing); the
    thrusters flight agrees with the pwc flight within 1 cm and 0.1° at every sample.
    (Measured: at most 4.7e-10 m and 6.9e-9° — the full survey — against 30.2 m and 180°
    when voltages were interpolated between the 10 Hz rows.)"""
    c = compiled(path)
    assert not len(c.thrusts.saturation)
    ctl = thruster_control(c)
    sched = c.schedule
    np.testing.assert_allclose(ctl.wrench(sched.t_s), sched.wrench, rtol=0, atol=1e-9 * NEWTON)
    dense = np.arange(0.0, sched.duration_s, 0.01)
    np.testing.assert_allclose(ctl.wrench(dense), sched.at(dense), rtol=0, atol=1e-9 * NEWTON)
    pwc, thr = fly(c, "pwc"), fly(c, "thrusters")
    np.testing.assert_array_equal(thr.t_s, pwc.t_s)
    position = np.linalg.norm(thr.simulated[:3] - pwc.simulated[:3], axis=0)
    attitude = np.degrees(np.abs(wrap_angle(thr.simulated[3:] - pwc.simulated[3:])))
    assert position.max() < 10 * MM
    assert attitude.max() < 0.1 * DEG


def test_bounded_allocation_without_saturation_is_pinv():
    """Where pinv stays within the ranges, bounded returns it bit for bit: the same
    control as pinv, and the schedule's wrench at its knots."""
    base = [{"kind": "translate", "delta_m": [2, 0, 0.5], "duration_s": 20}]
    pinv = compile_mission(mission(base))
    bounded = compile_mission(mission(base, thrusters={"preset": "odin8", "allocation": "bounded"}))
    a, b = thruster_control(pinv), thruster_control(bounded)
    np.testing.assert_array_equal(a.t_s, b.t_s)
    np.testing.assert_allclose(b.wrench_n, a.wrench_n, rtol=0, atol=1e-12 * NEWTON)
    np.testing.assert_allclose(b.wrench(bounded.schedule.t_s), bounded.schedule.wrench,
                               rtol=0, atol=1e-9 * NEWTON)


def test_a_failed_thruster_is_honoured():
    """``failed: [V2]``: the allocation uses the seven others (rank 6, null space 1), V2
    gets and produces 0 N, and the wrench is still the schedule's; the flight agrees
    with pwc within 1 cm and 0.1°. The verticals of the intact vehicle share the heave
    differently, so the failure is not ignored."""
    base = [{"kind": "translate", "delta_m": [2, 0, 0.5], "duration_s": 20}]
    c = compile_mission(mission(base, thrusters={"preset": "odin8", "failed": ["V2"]}))
    assert c.layout.failed.tolist() == [False] * 5 + [True] + [False] * 2
    sched = c.schedule
    zeta = allocate_pinv(c.layout, sched.wrench)
    assert np.all(zeta[5] == 0.0) and np.abs(zeta[4:]).max() > 0.5 * NEWTON
    intact = allocate_pinv(odin8_layout(), sched.wrench)
    assert np.abs(zeta[4:] - intact[4:]).max() > 0.1 * NEWTON
    ctl = thruster_control(c)
    np.testing.assert_allclose(ctl.wrench(sched.t_s), sched.wrench, rtol=0, atol=1e-9 * NEWTON)
    pwc, thr = fly(c, "pwc"), fly(c, "thrusters")
    assert np.linalg.norm(thr.simulated[:3] - pwc.simulated[:3], axis=0).max() < 10 * MM
    assert np.degrees(np.abs(wrap_angle(thr.simulated[3:] - pwc.simulated[3:]))).max() < 0.1 * DEG
    assert any("V2" in n for n in thr.notes)


# --- saturation: the clipped wrench -----------------------------------------------------------


def test_saturating_surge_gives_the_clipped_wrench_by_hand():
    """Pure surge X under pinv. The horizontal columns of odin8 are (−sin a, cos a, 0, 0,
    0, 0.4) at a = 45°, 135°, 225°, 315°; the X, Y and N rows are orthogonal with squared
    norms 2, 2 and 0.64, so T⁺(X, 0, …) = X/√8 · (−1, −1, 1, 1) on H1–H4, 0 on V1–V4.
    H1 and H2 reach their −40 N when X = 40√8 = 113.14 N: the control has a knot exactly
    there (inside the first ramp), where σ_applied is still σ. On the 140.02 N plateau
    H1 = H2 = −40 N and H3 = H4 = X/√8 = 49.5 N ≤ 55 N, so

        X_applied = (40 + 40)/√2 + 2·(X/√8)/√2 = 40√2 + X/2 = 126.58 N,
        N_applied = 0.4·(−40 − 40 + 2X/√8) = 0.4·(X/√2 − 80) = 7.60 N·m,

    all other components 0: the asymmetric clip turns the vehicle. The −53.5 N plateau
    (H1 = H2 = 18.9 N, H3 = H4 = −18.9 N) is within range and flown exactly."""
    c = surge()
    assert len(c.thrusts.saturation)
    sched, ctl = c.schedule, thruster_control(c)
    x = sched.wrench[0]
    plateau = 1  # knot 1 (0.9 s) starts the 140 N plateau
    assert x[plateau] == pytest.approx(140.02, abs=0.01)
    x_p = x[plateau]
    expected = np.zeros(6)
    expected[0] = 40 * SQRT2 + x_p / 2
    expected[5] = 0.4 * (x_p / SQRT2 - 80)
    for k in (1, 2):  # both ends of the plateau
        np.testing.assert_allclose(ctl.wrench(sched.t_s[k])[:, 0], expected, rtol=0, atol=1e-9 * NEWTON)
    # The saturation instant: X(t*) = 40√8 on the first ramp X = 140.02 t/0.9.
    t_star = 40 * math.sqrt(8) / x_p * sched.t_s[1]
    assert np.min(np.abs(ctl.t_s - t_star)) < 1e-12
    np.testing.assert_allclose(ctl.wrench(t_star)[:, 0], sched.at(t_star)[:, 0], rtol=0, atol=1e-9 * NEWTON)
    # The reverse plateau needs only ±18.9 N: exact.
    np.testing.assert_allclose(ctl.wrench(sched.t_s[3:5]), sched.wrench[:, 3:5], rtol=0, atol=1e-9 * NEWTON)
    # Flown: short of the pwc surge, and turned by the yaw moment.
    pwc, thr = fly(c, "pwc"), fly(c, "thrusters")
    assert thr.simulated[0, -1] < pwc.simulated[0, -1] - 0.1
    assert abs(math.degrees(thr.simulated[5, -1])) > 1.0 * DEG


def test_saturating_surge_with_a_failed_thruster_is_clipped_on_the_working_ones():
    """The same surge with H4 failed: T_w⁺ over H1–H3 and the verticals. Every instant of
    the control is T·clip(T_w⁺σ) with H4 at 0 N, checked at every knot of the control
    and half-way between them (where it must be linear)."""
    c = compile_mission(mission([{"kind": "translate", "delta_m": [5, 0, 0], "duration_s": 8}],
                                restoring="ignore", thrusters={"preset": "odin8", "failed": ["H4"]}))
    layout, ctl = c.layout, thruster_control(c)
    t = np.sort(np.concatenate([ctl.t_s, 0.5 * (ctl.t_s[1:] + ctl.t_s[:-1])]))
    zeta = allocate_pinv(layout, c.schedule.at(t))
    assert np.all(zeta[3] == 0.0) and np.any(zeta < -40.0)
    clipped = np.clip(zeta, -40.0, 55.0)
    np.testing.assert_allclose(ctl.wrench(t), layout.thrust_matrix @ clipped, rtol=0, atol=1e-9 * NEWTON)


def test_bounded_saturation_follows_the_onboard_allocation_between_rows():
    """Under bounded, the wrench of the surge beyond 113 N is the projection of σ onto
    what the ranges allow (σ_applied ≠ σ), piecewise linear with kinks where the active
    set changes. The control, built from the rows and a bisection, must agree with the
    bounded allocation evaluated directly at 1 ms steps over the whole flight to
    2e-6 N (twice the chord tolerance, the bound for one kink in an accepted interval;
    measured: 5.7e-14 N on a 0.1 ms grid)."""
    c = surge("bounded")
    layout, sched, ctl = c.layout, c.schedule, thruster_control(c)
    t = np.arange(0.0, sched.duration_s, 1e-3)
    sigma = sched.at(t)
    direct = layout.thrust_matrix @ allocate_bounded(layout, sigma)
    assert np.abs(direct - sigma).max() > 5 * NEWTON  # it does saturate
    np.testing.assert_allclose(onboard_wrench(layout, sigma, "bounded"), direct, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ctl.wrench(t), direct, rtol=0, atol=2e-6 * NEWTON)
    # The schedule's knots are knots of the control.
    assert np.all(np.isin(sched.t_s, ctl.t_s))


def test_thruster_control_refuses_a_mission_without_thrusts():
    import dataclasses

    c = dataclasses.replace(surge(), thrusts=None)
    with pytest.raises(ValueError, match="no thrust schedule"):
        thruster_control(c)
    assert isinstance(thruster_control(surge()), PiecewiseLinearControl)
