"""The shooting refinement of the upload schedule (odinc.compiler.shooting.fit, issue 9).

Every refined schedule is flown as a whole by odinc's own pwc flight (``fly``), and every
leg end — where the leg's last plateau ends — is compared with the plan: position 1 mm,
attitude 0.05°, speed 1 mm/s, angular speed 0.05°/s (the solver aims at 1e-7). One refined
schedule is flown again by scipy's DOP853 at 1e-12 on a right-hand side written here from
``forward_dynamics`` and the quaternion kinematics.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import lane_fits
import numpy as np
import pytest
from conftest import DEG, MM, ROOT, compiled_shipped, independent_rhs, lane_fit, mission
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.schedule.plateaus import discretise
from odinc.compiler.shooting.fit import REQUIRED, ShootingResult, refine_schedule
from odinc.errors import MissionError
from odinc.flight.fly import fly
from odinc.mission.load import load_mission
from odinc.model.kinematics import (
    rotation_from_euler,
    rotation_log,
    rotation_to_quaternion,
)

#: The module reads the full survey's shooting fit: it is computed beside the tests
#: (tests/conftest.py, lane_fit).
pytestmark = pytest.mark.shipped_fits

MISSIONS = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "missions").glob("*/*.yaml"))
UM = 1e-6
CM = 1e-2


#: A shipped mission compiled with its Eq. 18 schedule (``method: impulse``), in its own ramp
#: mode or ``mode``; once per session (collection asks for every mission's, and each of its
#: refinements again).
impulse_compiled = lane_fits.impulse_compiled


def shipped(path: str):
    """A shipped mission compiled as ``--method shooting`` compiles it (coverage too), with
    the default ``max_plateau_s`` and tracking pass."""
    return compiled_shipped(path, "shooting")


@functools.cache
def refined(path: str, mode: str):
    """(compiled mission with the refined schedule, the Eq. 18 schedule, result): the solver
    on the Eq. 18 plateaus alone (``max_plateau_s`` None: only the splits it needs; the leg
    ends only, no tracking pass)."""
    c = impulse_compiled(path)
    schedule = c.schedule
    if mode != schedule.mode:
        schedule = discretise(c.model, c.plan, schedule.ramp_s, mode)
    # The full survey's come from the process beside the tests (tests/lane_fits.py).
    key = ("refined", path, mode)
    result = lane_fit(key) or lane_fits.compute(key, impulse_compiled)
    return (dataclasses.replace(c, schedule=result.schedule, impulse_schedule=schedule,
                                shooting=result), schedule, result)


def leg_end_times(result: ShootingResult) -> np.ndarray:
    """Schedule time at which each leg's last plateau ends, (L,)."""
    held = result.schedule.plateau_times_s
    legs = result.plateau_leg
    return np.array([held[np.flatnonzero(legs == i)[-1], 1] for i in range(legs.max() + 1)])


def flown_leg_end_errors(compiled, result):
    """fly(pwc) of the whole refined schedule: per leg end, (position m, attitude deg, speed
    m/s, angular speed deg/s), each (L,)."""
    flight = fly(compiled, "pwc")
    out = []
    for leg, t in zip(compiled.plan.legs, leg_end_times(result)):
        k = int(np.argmin(np.abs(flight.t_s - t)))
        assert abs(flight.t_s[k] - t) < 1e-9  # a knot: sampled exactly
        rot, pos = leg.end_pose()
        sim_rot = rotation_from_euler(flight.simulated[3:, k])
        v = flight.velocity[:, k]
        out.append((np.linalg.norm(flight.simulated[:3, k] - pos),
                    math.degrees(np.linalg.norm(rotation_log(rot.T @ sim_rot))),
                    np.linalg.norm(v[:3]), math.degrees(np.linalg.norm(v[3:]))))
    return np.array(out).T


def assert_meets_targets(errors):
    position, attitude, speed, rate = errors
    assert position.max() < 1 * MM
    assert attitude.max() < 0.05 * DEG
    assert speed.max() < 1 * MM  # per second
    assert rate.max() < 0.05 * DEG  # per second


def centred_ok(path: str) -> bool:
    c = impulse_compiled(path)
    try:
        discretise(c.model, c.plan, c.schedule.ramp_s, "centred")
    except MissionError:
        return False
    return True


CASES = [(p, "insert") for p in MISSIONS] + [(p, "centred") for p in MISSIONS if centred_ok(p)]


@pytest.mark.parametrize("path, mode", CASES, ids=[f"{p}-{m}" for p, m in CASES])
def test_refined_schedule_flown_whole_reaches_every_leg_end_at_rest(path, mode):
    compiled, eq18, result = refined(path, mode)
    assert result.schedule.mode == mode == eq18.mode
    assert result.schedule.ramp_s == eq18.ramp_s
    # Format: the Eq. 18 knots are all kept, the extra ones are two per split plateau.
    assert np.all(np.isin(eq18.t_s, result.schedule.t_s))
    assert result.schedule.t_s.size == eq18.t_s.size + result.extra_knots.sum()
    assert result.schedule.duration_s == pytest.approx(eq18.duration_s, abs=1e-12)
    # Plateaus, then ramps of ramp_s: every knot interval is a plateau or one ramp.
    t, w = result.schedule.t_s, result.schedule.wrench
    flat = np.all(np.abs(np.diff(w, axis=1)) < 1e-12, axis=0)
    assert np.allclose(np.diff(t)[~flat], eq18.ramp_s)
    assert_meets_targets(flown_leg_end_errors(compiled, result))
    # The solver's own account (each leg flown alone from its planned start) agrees.
    assert result.position_error_m.max() < REQUIRED.position_m
    assert np.all(result.iterations <= 30)


def test_refinement_removes_the_eq18_misses_reported_in_issue_9():
    """The Eq. 18 schedule flown whole misses by 0.353 m (Example 1); refined, by < 1 µm."""
    compiled, eq18, result = refined("missions/paper/example1-surge.yaml", "insert")
    before = fly(dataclasses.replace(compiled, schedule=eq18), "pwc")
    assert before.final_position_error_m == pytest.approx(0.3528, abs=0.5 * MM)
    assert result.initial_position_error_m[0] == pytest.approx(0.335, abs=1 * MM)
    assert result.position_error_m[0] < 1 * UM
    # One leg of two plateaus: 12 values for 12 end conditions, no extra knots.
    assert result.extra_knots.tolist() == [0]
    assert result.iterations[0] <= 10
    # Only the surge force moves; the release ramp then moves the vehicle on a little.
    assert np.abs(result.plateau_change[1:]).max() < 1e-9
    assert result.release.duration_s == pytest.approx(0.9)
    assert 0.0 < np.linalg.norm(result.release.position_drift_m) < 0.05
    assert result.release.velocity[0] < 0.0  # the braking plateau ramps out


def test_pitched_end_is_judged_before_the_release():
    """Strategy Two ends pitched at −20°: at rest there, then the release lets the righting
    moment turn the vehicle back up."""
    _, _, result = refined("missions/paper/strategy2-top-survey.yaml", "insert")
    assert result.attitude_error_deg.max() < 1e-4
    assert math.degrees(result.release.attitude_change_rad[1]) > 1.0  # pitching up
    assert result.release.velocity[4] > 0.0


# --- an independent integration ------------------------------------------------------------


def scipy_flight(compiled, times_s: np.ndarray) -> np.ndarray:
    """Positions (3, N) at ``times_s`` of the compiled schedule, integrated by scipy's DOP853
    at 1e-12, knot to knot, on ṗ = R ν, q̇ = ½ q ⊗ (0, Ω), v̇ = forward_dynamics."""
    from scipy.integrate import solve_ivp

    model, s = compiled.model, compiled.schedule

    rhs = independent_rhs(model)

    first = compiled.plan.legs[0]
    y = np.concatenate([first.start_position_m, rotation_to_quaternion(first.start_rotation), np.zeros(6)])
    out = {}
    for a, b, wa, wb in zip(s.t_s[:-1], s.t_s[1:], s.wrench.T[:-1], s.wrench.T[1:]):
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-12, args=(a, b, wa, wb))
        y = sol.y[:, -1]
        y[3:7] /= np.linalg.norm(y[3:7])
        for t in times_s:
            if abs(t - b) < 1e-9:
                out[float(t)] = y[:3].copy()
    return np.stack([out[float(t)] for t in times_s], axis=1)


def test_an_independent_dop853_agrees_with_odincs_flight_of_a_refined_schedule():
    compiled, _, result = refined("missions/paper/strategy3-concatenated.yaml", "insert")
    ends = leg_end_times(result)
    theirs = scipy_flight(compiled, ends)
    flight = fly(compiled, "pwc")
    ours = np.stack([flight.simulated[:3, int(np.argmin(np.abs(flight.t_s - t)))] for t in ends], axis=1)
    assert np.abs(theirs - ours).max() < 1 * UM
    planned = np.stack([leg.end_pose()[1] for leg in compiled.plan.legs], axis=1)
    assert np.linalg.norm(theirs - planned, axis=0).max() < 1 * MM


# --- missions not shipped -------------------------------------------------------------------

UNSEEN = [
    {"kind": "twist", "linear_m": [1.0, 0.5, 0.3], "angular_deg": [0, 0, 45], "duration_s": 20,
     "profile": "quintic"},
    {"kind": "rotate", "axis": "roll", "angle_deg": 15, "duration_s": 8},
    {"kind": "translate", "delta_m": [0, -1, 0.5], "frame": "earth", "duration_s": 12},
    {"kind": "hold", "duration_s": 4},
]


@pytest.mark.parametrize("mode", ["insert", "centred"])
def test_a_hand_made_mission_converges(mode):
    """Twist, roll, an earth-frame translation while rolled, a hold: a mission file that
    declares its ramp mode."""
    m = mission(UNSEEN, start={"position_m": [0, 0, 2]}, discretise={"ramp_mode": mode})
    c = compile_mission(m)
    assert c.schedule.mode == mode
    result = refine_schedule(c.model, c.plan, c.schedule, track=False)
    compiled = dataclasses.replace(c, schedule=result.schedule)
    assert_meets_targets(flown_leg_end_errors(compiled, result))
    assert result.extra_knots[3] == 2  # the hold's single plateau is split


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-1, 1)),
       st.floats(8.0, 25.0), st.floats(-15.0, 15.0), st.sampled_from(["cubic", "quintic"]))
def test_random_pitched_translations_converge(delta, duration, pitch, profile):
    if np.linalg.norm(delta) < 0.1:
        delta = (0.5, 0.0, 0.0)
    legs = [{"kind": "settle", "attitude_deg": [0, pitch, 0], "duration_s": 6},
            {"kind": "translate", "delta_m": list(delta), "frame": "earth",
             "duration_s": duration, "profile": profile}]
    c = compile_mission(mission(legs, start={"position_m": [0, 0, 3]}))
    result = refine_schedule(c.model, c.plan, c.schedule, track=False)
    assert_meets_targets(flown_leg_end_errors(dataclasses.replace(c, schedule=result.schedule), result))


# --- minimum norm ---------------------------------------------------------------------------


def test_refining_a_refined_schedule_changes_nothing():
    compiled, _, result = refined("missions/paper/strategy3-concatenated.yaml", "insert")
    again = refine_schedule(compiled.model, compiled.plan, result.schedule, track=False)
    assert again.iterations.max() == 0
    assert np.abs(again.plateau_change).max() == 0.0
    assert np.all(np.isin(result.schedule.t_s, again.schedule.t_s))


# --- results and failures -------------------------------------------------------------------


def test_max_plateau_splits_long_plateaus_before_solving():
    c = compile_mission(load_mission(ROOT / "missions/paper/example1-surge.yaml").mission)
    result = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=8.0)
    held = np.diff(result.schedule.plateau_times_s, axis=1)[:, 0]
    assert held.max() <= 8.0 + 1e-9
    # 24.15 s → 3 pieces, 4.05 s → 1: two splits of the first plateau, four extra knots.
    assert result.extra_knots.tolist() == [4]
    assert np.all(np.isin(c.schedule.t_s, result.schedule.t_s))
    compiled = dataclasses.replace(c, schedule=result.schedule)
    assert_meets_targets(flown_leg_end_errors(compiled, result))


#: Issue #23's tracking target: the flown path within 5 cm of the planned one on every
#: shipped mission (the full survey's was 10 cm until its side transects came to 48 mm).
TRACKING_TARGET_M = 5 * CM


@pytest.mark.parametrize("path", MISSIONS)
def test_simulate_reports_every_leg_end_and_the_flown_clearance(path):
    """``odinc simulate --method shooting`` of every shipped mission: simulate's own account
    of the leg ends (flight.compare, on the plan's clock) meets the targets, and around a bulb
    the flown hull keeps the mission's clearance margin (the flown path, not the plan)."""
    c = shipped(path)
    flight = fly(c, "pwc")
    ends = flight.comparison.leg_ends
    assert len(ends) == len(c.plan.legs)
    assert max(e.position_error_m for e in ends) < 1 * MM
    assert max(e.attitude_error_deg for e in ends) < 0.05 * DEG
    assert max(e.speed_m_s for e in ends) < 1 * MM
    assert max(e.angular_speed_deg_s for e in ends) < 0.05 * DEG
    if c.survey is not None:
        fs = flight.flown_survey
        assert fs.clearance_min_m >= c.survey.setup.clearance_margin_m
        assert 0.0 < fs.coverage <= 1.0
    assert flight.comparison.tracking.path_deviation_m <= TRACKING_TARGET_M
