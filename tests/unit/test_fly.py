"""odinc.flight.fly: a compiled mission flown, perturbed, compared with its plan.

References, each independent of what it checks: yaw invariance (in still water a flight
started off in yaw is the nominal one turned about the vertical), the current as a moving
frame (p(t) = p_still(t) + c t), closed forms of the start (at rest in the water: ν = Rᵀc)
and of the flown vehicle's parameters, the compiled schedule's own knots, and labelled
regression snapshots of the physics odinc reports (the sway drift of a yaw offset).
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from conftest import DEG, MM, PAPER, SECOND, compiled_shipped, mission

from odinc._numeric import SAME_INSTANT_S
from odinc.compiler.pipeline import compile_mission
from odinc.errors import InfeasibleError
from odinc.flight.fly import (
    Perturbation,
    fly,
    integration_failed,
    mission_controls,
    nominal_reference,
    planned_pose,
    reference_flight,
    restart_times,
    sample_times,
    schedule_wrench,
    start_pose,
    start_velocity,
)
from odinc.integrate.controls import PiecewiseLinearControl, SampledControl
from odinc.mission.presets import ODIN
from odinc.model.dynamics import VehicleModel
from odinc.model.kinematics import rotation_from_euler

UM = 1e-6
M_S = 1.0


def compiled(stem: str):
    return compiled_shipped(PAPER / f"{stem}.yaml")


LEGS = [{"kind": "translate", "delta_m": [2, 0, 0], "duration_s": 10},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 6}]


LEGS_PARALLEL = [{"kind": "parallel", "legs": [
    {"kind": "translate", "delta_m": [0, 0, 2.5], "duration_s": 5.3},
    {"kind": "sequence", "legs": [
        {"kind": "translate", "delta_m": [-0.5, 0, 0], "duration_s": 2.65},
        {"kind": "translate", "delta_m": [0.5, 0, 0], "duration_s": 2.65}]}]}]


@pytest.fixture(scope="module")
def small():
    """A 2 m surge in 10 s, then a 30° yaw in 6 s, from 2 m depth, yawed 170° at the start;
    the Eq. 18 schedule (inserted ramps of 0.9 s: 20.5 s in all)."""
    return compile_mission(mission(LEGS, start={"position_m": [0, 0, 2],
                                                "attitude_deg": [0, 0, 170]}))


# --- the perturbed vehicle ----------------------------------------------------------------


def test_perturbation_ranges_are_checked():
    with pytest.raises(ValueError, match="drag_scale"):
        Perturbation(drag_scale=-1.0)
    with pytest.raises(ValueError, match="one factor or six"):
        Perturbation(added_mass_scale=(1.0, 2.0))
    with pytest.raises(ValueError, match="current"):
        Perturbation(current_earth_m_s=(0.0, 9.0, 0.0))
    with pytest.raises(ValueError, match="yaw_pd"):
        Perturbation(yaw_pd=(1.0, float("nan")))
    with pytest.raises(ValueError, match="yaw_offset"):
        Perturbation(yaw_offset_rad=4.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"drag_scale": 101.0},
     r"drag_scale: every factor must be finite and in \[0, 100\], got \[101.0"),
    ({"added_mass_scale": np.inf}, r"added_mass_scale: every factor must be finite"),
    ({"yaw_offset_rad": math.nan}, r"yaw_offset_rad: expected a finite angle within ±π, got nan"),
    ({"current_earth_m_s": (0.0, 0.0)}, r"current_earth_m_s: expected three finite numbers"),
    ({"current_earth_m_s": (0.0, -5.5, 0.0)},
     r"current_earth_m_s: each component at most 5 m/s in magnitude, got \[0.0, -5.5, 0.0\]"),
    ({"yaw_pd": (1.0, 2.0, 3.0)},
     r"yaw_pd: expected two gains KP, KD in \[0, 100000\], got \(1.0, 2.0, 3.0\)"),
    ({"yaw_pd": (-1.0, 2.0)}, r"yaw_pd: expected two gains"),
])
def test_a_bad_perturbation_says_what_is_wrong(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Perturbation(**kwargs)


def test_the_flown_vehicle_has_its_drag_and_added_mass_scaled():
    """drag × drag_scale (one factor: all six), added masses × the first three added-mass
    factors and added inertias × the last three; nothing else changes; only the default
    perturbation is the nominal flight."""
    nominal = VehicleModel(**{**ODIN, "added_inertia_kg_m2": (0.3, 0.2, 0.1)})
    p = Perturbation(drag_scale=2.0, added_mass_scale=(1.0, 0.5, 2.0, 3.0, 1.0, 0.0))
    flown = p.model(nominal)
    np.testing.assert_allclose(flown.drag, 2.0 * np.array(ODIN["drag"]))
    np.testing.assert_allclose(flown.added_mass_kg, [70.0, 35.0, 140.0])
    np.testing.assert_allclose(flown.added_inertia_kg_m2, [0.9, 0.2, 0.0])
    for name in ("mass_kg", "inertia_kg_m2", "weight_n", "buoyancy_n", "cg_m", "cb_m"):
        np.testing.assert_array_equal(getattr(flown, name), getattr(nominal, name))
    assert Perturbation().is_nominal
    for changed in ({"drag_scale": 1.1}, {"added_mass_scale": (1, 1, 1, 1, 1, 0.9)},
                    {"yaw_offset_rad": 0.1}, {"current_earth_m_s": (0, 0, 0.1)},
                    {"yaw_pd": (1.0, 1.0)}):
        assert not Perturbation(**changed).is_nominal, changed
    assert Perturbation(start_over_ground=True).is_nominal  # in still water it is the same start


def test_the_start_is_at_rest_in_the_water_or_over_the_ground():
    """ν = Rᵀc, Ω = 0 (spec 2.1): yawed 90°, a current along earth x flows along body −y,
    ν = (0, −c, 0); pitched up 30° (the bow up) a current c_z down has ν = c_z (−sin 30°, 0,
    cos 30°), the last row of R. Over the ground, or in still water, the start is at rest.
    One attitude and current give (6,), K of either (6, K)."""
    yawed = np.radians([0.0, 0.0, 90.0])
    np.testing.assert_allclose(start_velocity(yawed, np.array([0.4, 0.0, 0.0])),
                               [0.0, -0.4, 0.0, 0.0, 0.0, 0.0], atol=1e-15 * M_S)
    pitched = np.radians([0.0, 30.0, 0.0])
    np.testing.assert_allclose(start_velocity(pitched, np.array([0.0, 0.0, 0.2]))[:3],
                               0.2 * np.array([-0.5, 0.0, math.cos(math.radians(30.0))]),
                               atol=1e-15 * M_S)
    np.testing.assert_array_equal(start_velocity(yawed, np.array([0.4, 0.0, 0.0]), True), 0.0)
    np.testing.assert_array_equal(start_velocity(yawed, np.zeros(3)), 0.0)
    assert start_velocity(yawed, np.zeros(3)).shape == (6,)
    attitudes = np.stack([yawed, pitched], axis=1)
    currents = np.array([[0.4, 0.0], [0.0, 0.0], [0.0, 0.2]])
    both = start_velocity(attitudes, currents)
    assert both.shape == (6, 2)
    np.testing.assert_allclose(both[:, 0], start_velocity(yawed, currents[:, 0]), atol=1e-15)
    np.testing.assert_allclose(both[:, 1], start_velocity(pitched, currents[:, 1]), atol=1e-15)
    assert start_velocity(yawed, currents).shape == (6, 2)


def test_the_start_pose_turns_by_the_yaw_offset_about_the_vertical(small):
    """Started at yaw 170° with an offset of 20°: yaw −170° (wrapped), the rest unchanged."""
    pose = start_pose(small, Perturbation(yaw_offset_rad=math.radians(20.0)))
    np.testing.assert_allclose(pose.position_m, [0.0, 0.0, 2.0])
    np.testing.assert_allclose(np.degrees(pose.attitude_rad), [0.0, 0.0, -170.0],
                               atol=1e-9 * DEG)
    assert math.degrees(start_pose(small, Perturbation()).attitude_rad[2]) == pytest.approx(170.0)


# --- the controls and the samples -------------------------------------------------------


def test_each_control_kind_and_its_duration(small):
    """pwc: the upload schedule's knots, flown for the schedule's 20.5 s; continuous: the
    Eq. 15 control sampled, restarted at every leg and flow boundary (those inside a
    parallel leg too), for the plan's 16 s; any other kind is refused by name."""
    pwc = mission_controls(small, "pwc")
    assert isinstance(pwc.control, PiecewiseLinearControl)
    np.testing.assert_array_equal(pwc.control.t_s, small.schedule.t_s)
    assert pwc.duration_s == pytest.approx(20.5)
    continuous = mission_controls(small, "continuous")
    assert isinstance(continuous.control, SampledControl)
    assert continuous.duration_s == 16.0
    np.testing.assert_array_equal(continuous.control.restart_times_s, restart_times(small))
    np.testing.assert_array_equal(restart_times(small), [0.0, 10.0, 16.0])
    # A parallel leg's flows change within it: a heave of 5.3 s beside two 2.65 s surges.
    parallel = compile_mission(mission(LEGS_PARALLEL))
    np.testing.assert_array_equal(restart_times(parallel), [0.0, 2.65, 5.3])
    with pytest.raises(ValueError, match=r"control_kind: expected one of continuous, pwc, "
                       r"thrusters, got 'thrust'"):
        mission_controls(small, "thrust")


def test_the_samples_are_the_rate_grid_and_every_knot_and_leg_end(small):
    """10 Hz over [0, 20.5 s] and the knots and leg ends (knots such as 8.406 s between grid
    times), each once: strictly increasing, no two within SAME_INSTANT_S, every event
    exactly. At 1 Hz the grid is 21 times."""
    t = sample_times(small, 20.5)
    events = np.concatenate([small.schedule.t_s, [0.0, 10.0, 16.0, 20.5]])
    assert np.all(np.isin(events, t))
    assert np.all(np.diff(t) > SAME_INSTANT_S)
    grid = np.arange(206) / 10.0
    near = np.min(np.abs(grid[:, None] - t[None, :]), axis=1)
    assert np.all(near <= SAME_INSTANT_S)
    assert t[0] == 0.0 and t[-1] == 20.5
    coarse = sample_times(small, 20.5, rate_hz=1.0)
    assert np.all(np.isin(events, coarse))
    assert coarse.size == 21 + np.sum(~np.isin(np.unique(events), np.arange(21.0)))


def test_after_the_plan_the_planned_pose_is_its_end(small):
    after = planned_pose(small, np.array([16.0, 18.0, 20.5]))
    np.testing.assert_array_equal(after[:, 1:], after[:, :1].repeat(2, axis=1))
    np.testing.assert_allclose(np.degrees(after[5, 0]), -160.0, atol=1e-9 * DEG)


def test_the_reference_flight_is_the_nominal_pwc_flight_at_its_rate(small):
    """NAME.reference.csv: k / rate over the schedule and its end (20.5 s is not on a 3 Hz
    grid, so it is added); the nominal pwc flight, to the integrator's accuracy."""
    t, poses, twists = reference_flight(small, 3.0)
    assert t[-1] == 20.5 and t[-2] == pytest.approx(61 / 3)
    np.testing.assert_allclose(np.diff(t[:-1]), 1 / 3, atol=1e-12 * SECOND)
    assert poses.shape == (6, t.size) and twists.shape == (6, t.size)
    flight = fly(small, "pwc")
    common = np.flatnonzero(np.isin(flight.t_s, t))
    assert common.size >= 11  # every whole second, 0.0 ... 20.0, and the end
    mine = np.isin(t, flight.t_s)
    np.testing.assert_allclose(poses[:3, mine], flight.simulated[:3, common], atol=1 * UM)
    np.testing.assert_array_equal(poses[:, 0], np.concatenate([[0.0, 0.0, 2.0], np.radians([0, 0, 170])]))


def test_compile_flies_the_reference_it_writes_once_and_the_same(small, monkeypatch):
    """compile_mission(reference=True) flies NAME.reference.csv's flight at the mission's
    rate (in the fit's pool, beside the coverage); reference_flight gives that one at its
    rate, bit for bit what it would fly itself, and flies again at any other rate. A
    flight that cannot be integrated leaves none, and reference_flight says why."""
    from odinc.compiler import pipeline

    legs = mission(LEGS, start={"position_m": [0, 0, 2], "attitude_deg": [0, 0, 170]})
    compiled = compile_mission(legs, reference=True)
    rate = legs.discretise.sample_rate_hz
    assert small.reference is None and compiled.reference.rate_hz == rate
    flown = reference_flight(compiled, rate)
    assert flown[0] is compiled.reference.t_s  # not flown again
    for mine, own in zip(flown, reference_flight(small, rate)):
        np.testing.assert_array_equal(mine, own)
    assert reference_flight(compiled, 3.0)[0][-2] == pytest.approx(61 / 3)

    def fails(*args):
        raise RuntimeError("step size underflow")
    monkeypatch.setattr(pipeline, "nominal_flight", fails)
    failed = compile_mission(legs, reference=True)
    assert failed.reference is None
    monkeypatch.setattr("odinc.flight.fly.nominal_flight", fails)
    with pytest.raises(InfeasibleError, match="the pwc flight could not be integrated: step size"):
        reference_flight(failed, rate)


def test_the_loops_reference_is_the_nominal_flight_in_their_terms(small):
    """The attitude as a rotation (R of the pose's Euler angles), the body rate Ω and the
    earth velocity R ν, at the loops' instants."""
    at = np.array([0.0, 5.0, 12.0])
    ref = nominal_reference(small, "pwc", at)
    t, poses, twists = reference_flight(small, 1.0)
    rows = [int(np.flatnonzero(t == x)[0]) for x in at]
    np.testing.assert_allclose(ref.position_m, poses[:3, rows], atol=1e-9)
    np.testing.assert_allclose(ref.rotation, rotation_from_euler(poses[3:, rows]), atol=1e-9)
    np.testing.assert_allclose(ref.omega_rad_s, twists[3:, rows], atol=1e-9)
    earth = np.einsum("ijk,jk->ik", ref.rotation, twists[:3, rows])
    np.testing.assert_allclose(ref.earth_velocity_m_s, earth, atol=1e-9)


def test_the_schedule_wrench_is_the_control_at_one_time_and_pickles():
    control = PiecewiseLinearControl(np.array([0.0, 2.0]), np.arange(12.0).reshape(6, 2))
    wrench = schedule_wrench(control)
    np.testing.assert_array_equal(wrench(1.0), [0.5, 2.5, 4.5, 6.5, 8.5, 10.5])
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(wrench))(1.0), wrench(1.0))


def test_a_failed_integration_is_an_infeasible_flight_naming_the_control():
    error = integration_failed(RuntimeError("step size underflow at t = 3 s"), "pwc")
    assert isinstance(error, InfeasibleError)
    assert str(error) == ("simulate: the pwc flight could not be integrated: step size "
                          "underflow at t = 3 s")


# --- flights ------------------------------------------------------------------------------


def test_a_flight_reports_its_samples_errors_and_notes(small):
    """The errors are the flight minus the plan at each sample (the yaw wrapped), their
    largest and final values read off them; the yaw PD holding the start yaw against the
    planned 30° turn is noted."""
    flight = fly(small, "pwc", Perturbation(yaw_pd=(5.0, 5.0)))
    np.testing.assert_array_equal(flight.t_s, sample_times(small, 20.5))
    np.testing.assert_allclose(flight.position_error_m,
                               np.linalg.norm(flight.simulated[:3] - flight.planned[:3], axis=0))
    wrapped = (flight.simulated[3:] - flight.planned[3:] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(flight.attitude_error_rad, wrapped, atol=1e-12)
    i = int(np.argmax(flight.position_error_m))
    assert flight.max_position_error == (flight.position_error_m[i], flight.t_s[i])
    assert flight.final_position_error_m == flight.position_error_m[-1]
    assert flight.final_attitude_error_rad == np.max(np.abs(flight.attitude_error_rad[:, -1]))
    assert flight.duration_s == 20.5 and flight.plan_duration_s == 16.0
    assert flight.method == "impulse" and flight.saturated_fraction is None
    assert flight.comparison is not None and flight.flown_survey is None
    assert any("the plan turns by 30.0 deg: the loop fights the planned turn" in n
               for n in flight.notes)
    assert not any("yaw PD" in n for n in fly(small, "pwc").notes)


def test_pwc_flight_follows_the_schedule_it_was_given():
    c = compiled("strategy2-top-survey")
    f = fly(c, "pwc")
    assert f.duration_s == pytest.approx(c.schedule.duration_s)
    assert np.all(np.isin(c.schedule.t_s, f.t_s))
    np.testing.assert_allclose(f.control, c.schedule.at(f.t_s), atol=1e-12)
    # After the plan the comparison holds the plan's final pose.
    after = f.t_s > c.plan.duration_s
    assert after.any()
    np.testing.assert_allclose(f.planned[:, after], f.planned[:, -1:].repeat(after.sum(), 1))


def test_yaw_offset_rotates_the_whole_flight_about_the_vertical():
    """In still water nothing in the model depends on the heading: a 5° initial yaw error
    turns the whole open-loop flight by 5° about the vertical through the start, and the
    sway drift is the surge distance × sin 5°. ODIN's yaw PD, holding the initial yaw,
    changes nothing then: it keeps the 5° (the paper, Sec. 4.2: the yaw loop alone does not
    remove a sway deviation caused by an initialization error)."""
    c = compiled("strategy2-top-survey")
    nominal = fly(c, "pwc")
    offset = fly(c, "pwc", Perturbation(yaw_offset_rad=math.radians(5.0)))
    held = fly(c, "pwc", Perturbation(yaw_offset_rad=math.radians(5.0), yaw_pd=(20.0, 20.0)))
    a = math.radians(5.0)
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    start = nominal.simulated[:3, :1]
    np.testing.assert_allclose(offset.simulated[:3], start + rz @ (nominal.simulated[:3] - start), atol=1 * UM)
    np.testing.assert_allclose(offset.simulated[5], a, atol=1e-9)
    # Regression snapshot of the sway drift (README): -0.457 m over the 5.2 m pass.
    assert offset.simulated[1, -1] == pytest.approx(-0.4572, abs=0.5 * MM)
    assert held.simulated[1, -1] == pytest.approx(offset.simulated[1, -1], abs=1 * UM)
    assert math.degrees(held.final_attitude_error_rad) == pytest.approx(5.0, abs=1e-6)


def test_a_uniform_current_is_a_moving_frame():
    """Started at rest in the water (the default), the flight in a uniform current is the
    still-water flight carried along with the water: p(t) = p_still(t) + c t, the same
    attitude (spec 2.1; Fossen 2011, Sec. 10.3), to the integrator's accuracy."""
    c = compiled("strategy2-top-survey")
    current = np.array([0.0, 0.05, 0.0])
    still = fly(c, "pwc")
    moving = fly(c, "pwc", Perturbation(current_earth_m_s=current))
    carried = still.simulated[:3] + current[:, None] * still.t_s
    np.testing.assert_allclose(moving.simulated[:3], carried, atol=1 * UM)
    np.testing.assert_allclose(moving.simulated[3:], still.simulated[3:], atol=1e-6)


def test_yaw_pd_holds_the_yaw_against_a_munk_moment():
    """Started at rest over the ground in a cross current (0.05 m/s), the vehicle has a
    velocity relative to the water across its surge; with the sway added mass 10 % above
    the surge's (−10 %) the Munk moment (M₁ − M₂) u_r v_r is destabilising and turns the
    open-loop vehicle far off its heading; the yaw PD holds the initial yaw (to within
    0.5°) and with it the pass."""
    c = compiled("strategy2-top-survey")
    disturbed = {"current_earth_m_s": (0, 0.05, 0), "start_over_ground": True,
                 "added_mass_scale": (0.9, 1.1, 1.0, 1.0, 1.0, 1.0)}
    free = fly(c, "pwc", Perturbation(**disturbed))
    held = fly(c, "pwc", Perturbation(**disturbed, yaw_pd=(20.0, 20.0)))
    yaw_free = math.degrees(abs(free.attitude_error_rad[2]).max())
    yaw_held = math.degrees(abs(held.attitude_error_rad[2]).max())
    assert yaw_free > 30.0
    assert yaw_held < 0.5
    assert held.final_position_error_m < 0.5 * free.final_position_error_m
    assert np.abs(held.control[5]).max() > 0.0 and np.all(free.control[5] == 0.0)


def test_drag_and_added_mass_scales_change_the_flown_vehicle_only():
    c = compiled("example1-surge")
    nominal = fly(c, "continuous")
    draggy = fly(c, "continuous", Perturbation(drag_scale=1.2))
    heavy = fly(c, "continuous", Perturbation(added_mass_scale=1.1))
    # The control is still the nominal Eq. 15 control; more drag falls short, more mass too
    # at first (and overshoots later, when the control brakes).
    np.testing.assert_allclose(draggy.control, nominal.control)
    assert draggy.simulated[0, -1] < nominal.simulated[0, -1] - 1 * MM
    assert heavy.final_position_error_m > 1 * MM


def test_current_carries_the_vehicle():
    c = compiled("example1-surge")
    f = fly(c, "pwc", Perturbation(current_earth_m_s=(0.0, 0.02, 0.0)))
    # Started at rest in the water, it drifts with it: exactly 0.02 m/s · T of sway.
    assert f.simulated[1, -1] == pytest.approx(0.02 * f.duration_s, abs=1 * UM)
    # From rest over the ground, sway under drag only approaches the current: less.
    g = fly(c, "pwc", Perturbation(current_earth_m_s=(0.0, 0.02, 0.0), start_over_ground=True))
    assert 0.1 < g.simulated[1, -1] < 0.02 * g.duration_s - 1 * MM


# --- thrusters (the on-board model: tests/unit/test_thruster_chain.py) -------------------------


def test_thrusters_fly_close_to_the_schedule_and_a_failed_thruster_changes_little():
    base = [{"kind": "translate", "delta_m": [2, 0, 0.5], "duration_s": 20}]
    c = compile_mission(mission(base))
    pwc = fly(c, "pwc")
    thr = fly(c, "thrusters")
    # Unsaturated, the thrusters give the schedule's wrench (tests/unit/test_thruster_chain.py).
    assert np.linalg.norm(thr.simulated[:3, -1] - pwc.simulated[:3, -1]) < 5 * MM
    failed = fly(compile_mission(mission(base, thrusters={"preset": "odin8", "failed": ["V2"]})),
                 "thrusters")
    assert np.linalg.norm(failed.simulated[:3, -1] - pwc.simulated[:3, -1]) < 5 * MM
    assert any("V2" in n for n in failed.notes)


def test_saturated_thrusters_fall_short():
    """A 5 m surge in 8 s asks more of the horizontal thrusters than their 55 N: the
    thrusters give what their curves allow and ODIN falls short of the schedule's flight."""
    c = compile_mission(mission([{"kind": "translate", "delta_m": [5, 0, 0], "duration_s": 8}]))
    assert len(c.thrusts.saturation)
    pwc, thr = fly(c, "pwc"), fly(c, "thrusters")
    assert thr.simulated[0, -1] < pwc.simulated[0, -1] - 0.1
    assert np.abs(thr.control[0]).max() < np.abs(pwc.control[0]).max()
    assert any("saturate" in n for n in thr.notes)
    assert any("--control thrusters" in n for n in pwc.notes)
