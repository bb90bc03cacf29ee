"""odinc.flight.compare: a flight against its plan (leg ends, tracking, release, survey).

The flights here are made up from the plan itself, offset by known amounts, so that every
figure the comparison reports has a closed form: a flight on the plan's clock is perfect,
a sideways offset is its own path deviation, a yaw offset its attitude error. The path
deviation is checked against a brute force over every chord of the polyline, the flown
clearance against the distance ahead of a bulb's nose.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import DEG, MM, SECOND, mission

from odinc._numeric import merged_times
from odinc.compiler.pipeline import compile_mission
from odinc.compiler.schedule.plateaus import plan_clock
from odinc.compiler.survey.legs import SurveySetup
from odinc.flight.compare import (
    PATH_STEP_S,
    FlownSurvey,
    compare,
    flown_survey,
    leg_end_times,
    path_deviation,
)
from odinc.model.bulb import ODIN_RADIUS_M, pool_scale_bulb, sample_surface
from odinc.model.camera import Camera

M = 1.0
LEGS = [{"kind": "translate", "delta_m": [2, 0, 0], "duration_s": 10},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 6}]


@pytest.fixture(scope="module")
def compiled():
    """A 2 m surge in 10 s (cubic: at most 1.5 · 2 / 10 = 0.3 m/s), then a 30° yaw in
    6 s, from 2 m depth; the Eq. 18 schedule with inserted ramps of 0.9 s."""
    return compile_mission(mission(LEGS, start={"position_m": [0, 0, 2]}))


def _times(duration_s: float, events) -> np.ndarray:
    return merged_times(np.arange(math.floor(duration_s * 10) + 1) / 10, np.asarray(events))


def test_leg_ends_are_where_their_last_plateau_ends(compiled):
    """Inserted ramps shift plateau i by i + 1 ramps, so a leg ends r · (the plateaus up
    to it) after its planned end; centred ramps hold the last plateau to the planned end;
    without a schedule (the continuous control) the leg ends where it is planned to."""
    schedule = compiled.eq18_schedule
    assert schedule.mode == "insert" and schedule.ramp_s == pytest.approx(0.9)
    owners = np.array([p.leg_index for p in schedule.plateaus])
    through = np.cumsum([np.sum(owners == leg.index) for leg in compiled.plan.legs])
    planned = np.array([leg.t1_s for leg in compiled.plan.legs])
    np.testing.assert_allclose(leg_end_times(schedule, compiled.plan), planned + 0.9 * through,
                               atol=1e-12 * SECOND)
    np.testing.assert_array_equal(leg_end_times(None, compiled.plan), [10.0, 16.0])
    centred = compile_mission(mission(LEGS, start={"position_m": [0, 0, 2]},
                                      discretise={"ramp_mode": "centred"}))
    np.testing.assert_allclose(leg_end_times(centred.eq18_schedule, centred.plan), [10.0, 16.0],
                               atol=1e-12 * SECOND)


def test_a_flight_on_the_plans_clock_is_perfect(compiled):
    """A flight that is the plan at τ(t), the plan's clock mapped through the inserted
    ramps, has no error on that clock: leg ends, tracking and the release, which lasts
    the final ramp (0.9 s). Compared at the same t instead, the plan would be seconds
    ahead of it, decimetres away."""
    schedule = compiled.eq18_schedule
    ends = leg_end_times(schedule, compiled.plan)
    t = _times(compiled.schedule.duration_s, ends)
    tau = plan_clock(schedule, compiled.plan.duration_s, t)
    flown = compiled.plan.sample(tau)[0]
    still = np.zeros((6, t.size))
    got = compare(compiled.plan, schedule, t, flown, still)
    np.testing.assert_array_equal(got.plan_time_s, tau)
    np.testing.assert_array_equal(got.planned_on_plan_clock, flown)
    for end, t_end in zip(got.leg_ends, ends):
        assert end.t_s == t_end
        assert end.position_error_m < 1e-12 * M and end.attitude_error_deg < 1e-9 * DEG
        assert end.speed_m_s == 0.0 and end.angular_speed_deg_s == 0.0
    assert [end.leg for end in got.leg_ends] == [leg.label for leg in compiled.plan.legs]
    tracking = got.tracking
    assert tracking.mapped_position_error_m < 1e-12 * M
    assert tracking.mapped_attitude_error_deg < 1e-12 * DEG
    assert tracking.path_deviation_m < 1e-12 * M
    assert got.release.t_s == ends[-1]
    assert got.release.duration_s == pytest.approx(0.9, abs=1e-12 * SECOND)
    assert np.max(np.abs(got.release.position_drift_m)) < 1e-12 * M
    same_t = compare(compiled.plan, None, t, flown, still)
    assert same_t.tracking.mapped_position_error_m > 0.1 * M


def test_offsets_of_a_flight_are_its_errors_in_closed_form(compiled):
    """The plan flown 5 cm to starboard and 2° off in yaw, moving at ν = (0.1 m/s, 0, 0)
    and r = 0.02 rad/s (continuous control: τ = t). The surge's path is the segment from
    (0, 0, 2) to (2, 0, 2) and the yaw adds no point to it, so every flown position is
    5 cm from it: the path deviation, the mapped error and each leg end's error are 5 cm,
    the attitude errors 2° (the angle of R_endᵀ R is the yaw offset), the leg ends' speeds
    0.1 m/s and 1.146°/s; the release (none: the flight ends with the plan) moves it by
    nothing. The deviation is exact to half the longest chord of the path sampled every
    10 ms: 0.3 m/s · 10 ms / 2 = 1.5 mm."""
    ends = leg_end_times(None, compiled.plan)
    t = _times(compiled.plan.duration_s, ends)
    flown = compiled.plan.sample(t)[0].copy()
    flown[1] += 0.05
    flown[5] += math.radians(2.0)
    twist = np.repeat(np.array([[0.1], [0.0], [0.0], [0.0], [0.0], [0.02]]), t.size, axis=1)
    got = compare(compiled.plan, None, t, flown, twist)
    tracking = got.tracking
    assert tracking.path_deviation_m == pytest.approx(0.05, abs=1e-12 * M)
    assert tracking.path_resolution_m == pytest.approx(0.0015, abs=1e-6 * M)
    assert tracking.mapped_position_error_m == pytest.approx(0.05, abs=1e-12 * M)
    assert tracking.mapped_attitude_error_deg == pytest.approx(2.0, abs=1e-9 * DEG)
    for end in got.leg_ends:
        assert end.position_error_m == pytest.approx(0.05, abs=1e-12 * M)
        assert end.attitude_error_deg == pytest.approx(2.0, abs=1e-9 * DEG)
        assert end.speed_m_s == pytest.approx(0.1)
        assert end.angular_speed_deg_s == pytest.approx(math.degrees(0.02))
    release = got.release
    assert release.t_s == 16.0 and release.duration_s == 0.0
    np.testing.assert_array_equal(release.position_drift_m, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(release.attitude_change_deg, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(release.velocity, twist[:, -1])
    assert release.speed_m_s == pytest.approx(0.1)
    assert release.angular_speed_deg_s == pytest.approx(math.degrees(0.02))
    assert PATH_STEP_S == 0.01


def test_a_leg_end_must_be_one_of_the_samples(compiled):
    t = np.array([0.0, 5.0, 16.0])
    flown = compiled.plan.sample(t)[0]
    with pytest.raises(ValueError, match=r"no sample at t = 10.0 s \(nearest 5.0 s\)"):
        compare(compiled.plan, None, t, flown, np.zeros((6, 3)))


# --- the path deviation -----------------------------------------------------------------


def brute_force_distance(path: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The distance of each point (3, S) to the polyline (3, N), over every chord."""
    out = np.full(points.shape[1], np.inf)
    for a, b in zip(path.T[:-1], path.T[1:]):
        ab = (b - a)[:, None]
        length2 = float(ab[:, 0] @ ab[:, 0])
        u = np.zeros(points.shape[1]) if length2 == 0.0 else np.clip(
            ab[:, 0] @ (points - a[:, None]) / length2, 0.0, 1.0)
        out = np.minimum(out, np.linalg.norm(points - (a[:, None] + u * ab), axis=0))
    return out


def test_on_a_short_polyline_the_deviation_is_the_distance_to_it():
    """With at most 8 vertices every chord is a candidate: the distance to the polyline
    exactly, a repeated vertex (a chord of zero length) included; the resolution is half
    the longest chord, here |(3, 4, 0)| / 2 = 2.5 m."""
    path = np.array([[0.0, 3.0, 3.0, 3.0, 1.0, 1.0], [0.0, 4.0, 4.0, 2.0, 2.0, 0.5],
                     [0.0, 0.0, 0.0, 1.0, 1.0, 1.5]])
    rng = np.random.default_rng(41)
    points = rng.uniform(-1.0, 5.0, (3, 60))
    d, resolution = path_deviation(path, points)
    np.testing.assert_allclose(d, brute_force_distance(path, points), rtol=0, atol=1e-12 * M)
    assert resolution == pytest.approx(2.5)


def test_on_a_long_path_the_deviation_is_exact_to_half_the_longest_chord():
    """A random walk of 300 vertices and points near it: the reported distance is never
    below the true one (it is the distance to some chords) and at most the resolution
    above it; for most points it is the true one."""
    rng = np.random.default_rng(42)
    path = np.cumsum(rng.normal(0.0, 0.05, (3, 300)), axis=1)
    points = path[:, rng.integers(0, 300, 80)] + rng.normal(0.0, 0.1, (3, 80))
    d, resolution = path_deviation(path, points)
    true = brute_force_distance(path, points)
    assert np.all(d >= true - 1e-12 * M)
    assert np.all(d <= true + resolution)
    assert np.mean(np.abs(d - true) < 1e-12 * M) > 0.9


def test_a_long_chord_is_found_from_its_end_vertex():
    """A 10 m chord, then 20 vertices creeping on from its end by up to 2 cm (a dwell).
    A point 0.1 m beside the chord, 6 m along it, has the chord's end and the dwell as its
    8 nearest vertices, not the chord's start: the chords that touch them include the one
    ending at the nearest, so the deviation is the 0.1 m to it, not the 4 m to the dwell
    (which the resolution, half the longest chord, would still allow)."""
    end = np.array([[10.0], [0.0], [0.0]])
    dwell = end + np.outer([1.0, 0.0, 0.0], np.linspace(1e-3, 2e-2, 20))
    path = np.hstack([np.zeros((3, 1)), end, dwell])
    d, resolution = path_deviation(path, np.array([[6.0], [0.1], [0.0]]))
    assert d[0] == pytest.approx(0.1, abs=1e-12 * M)
    assert resolution == pytest.approx(5.0)


def test_a_path_of_one_point_is_that_point():
    d, resolution = path_deviation(np.array([[1.0], [2.0], [3.0]]),
                                   np.array([[1.0, 4.0], [2.0, 6.0], [3.0, 3.0]]))
    np.testing.assert_allclose(d, [0.0, 5.0], atol=1e-15 * M)
    assert resolution == 0.0


#: A hang guard, not a performance figure: the call below takes well under a second; with a
#: k-d tree of the 200 000 equal points it took many minutes in one uninterruptible call.
HOLD_BOUND_S = 60.0


def test_a_long_hold_repeats_one_vertex_and_is_answered_at_once(tmp_path):
    """A 2 h hold (or a turn on the spot) plans the same point at every sample: a k-d tree
    of thousands of equal points answers its queries in quadratic time, so ``odinc
    simulate`` of a valid 2 h hold ran for minutes inside one call that SIGTERM could not
    interrupt (found by an attack). Repeated vertices add only zero-length chords: the
    distances are those to the path without them (the brute force), and the call returns
    within the guard (in a process of its own, so that a regression fails here instead
    of hanging the suite)."""
    import subprocess
    import sys

    script = tmp_path / "hold.py"
    script.write_text(
        "import numpy as np\n"
        "from odinc.flight.compare import path_deviation\n"
        "hold = np.repeat([[1.0], [2.0], [3.0]], 200_000, axis=1)\n"
        "path = np.hstack([np.zeros((3, 1)), hold, [[4.0], [2.0], [3.0]]])\n"
        "points = hold + np.random.default_rng(5).normal(0.0, 0.01, hold.shape)\n"
        "d, resolution = path_deviation(path, points)\n"
        "np.save(sys.argv[1], np.append(d[:50], resolution))\n".replace(
            "import numpy", "import sys\nimport numpy"), encoding="utf-8")
    out = tmp_path / "d.npy"
    subprocess.run([sys.executable, str(script), str(out)], check=True, timeout=HOLD_BOUND_S)
    got = np.load(out)
    hold_points = np.random.default_rng(5).normal(0.0, 0.01, (3, 200_000))[:, :50] \
        + np.array([[1.0], [2.0], [3.0]])
    short = np.array([[0.0, 1.0, 4.0], [0.0, 2.0, 2.0], [0.0, 3.0, 3.0]])
    np.testing.assert_allclose(got[:50], brute_force_distance(short, hold_points), rtol=0,
                               atol=1e-12 * M)
    assert got[50] == pytest.approx(0.5 * math.sqrt(1 + 4 + 9))


# --- the flown survey ---------------------------------------------------------------------


def _report():
    """What flown_survey reads of a SurveyReport: the setup and the bulb's samples."""
    bulb = pool_scale_bulb()
    setup = SurveySetup(bulb=bulb, camera=Camera(), clearance_margin_m=0.1, min_depth_m=0.5,
                        sample_spacing_m=0.1)
    return SimpleNamespace(setup=setup, samples=sample_surface(bulb, 0.1))


def test_the_flown_clearance_is_the_gap_ahead_of_the_nose_and_contact_is_below_the_margin():
    """The pool bulb's nose points along −x from (−4, 0, 2.75) with radius 0.5 m: a centre
    on its axis D ahead of the tip (x = −4.5 − D) leaves D − 0.32 m to ODIN's hull. Of
    D = 1, 0.35 and 0.6 m the closest is 0.03 m, below the 0.1 m margin: a contact, at the
    time of that position. Seen from 1 m ahead looking at the nose the camera covers part
    of the bulb; looking away, nothing."""
    report = _report()
    dense_t = np.array([0.0, 0.5, 1.0])
    dense = np.array([[-5.5, -4.85, -5.1], [0.0, 0.0, 0.0], [2.75, 2.75, 2.75]])
    poses = np.array([[-5.5, -5.5], [0.0, 0.0], [2.75, 2.75], [0.0, 0.0], [0.0, 0.0],
                      [0.0, math.pi]])  # looking at the nose, then away
    got = flown_survey(report, dense_t, dense, np.array([0.0, 1.0]), poses)
    assert got.clearance_min_m == pytest.approx(0.35 - ODIN_RADIUS_M, abs=1e-9 * M)
    assert got.clearance_t_s == 0.5
    np.testing.assert_array_equal(got.clearance_position_m, dense[:, 1])
    assert got.clearance_margin_m == 0.1 and got.contact
    assert 0.0 < got.coverage < 0.5
    away = flown_survey(report, dense_t, dense, np.array([0.0]), poses[:, 1:])
    assert away.coverage == 0.0
    clear = flown_survey(report, dense_t[:1], dense[:, :1], np.array([0.0]), poses[:, :1])
    assert clear.clearance_min_m == pytest.approx(1.0 - ODIN_RADIUS_M, abs=1e-9 * M)
    assert not clear.contact


def test_a_gap_of_exactly_the_margin_is_no_contact():
    def survey(gap):
        return FlownSurvey(clearance_min_m=gap, clearance_t_s=0.0, clearance_position_m=np.zeros(3),
                           clearance_margin_m=0.1, coverage=0.0)

    assert not survey(0.1).contact
    assert survey(0.1 - 1 * MM).contact


def test_the_release_is_what_the_vehicle_does_after_the_last_leg_end(compiled):
    """The Eq. 18 schedule's flight: the last leg ends where its last plateau ends, and
    the final ramp to zero (0.9 s) follows. A flight 5 cm to starboard and 2° off in yaw of
    the plan on the schedule's clock up to there, that then moves 1 cm ahead and turns 0.5°
    more over the ramp, drifts 1 cm and turns 0.5° in its release, whatever its error at the
    leg end (that is the final error's). The release said the error against the planned
    end (5.1 cm, 2.5°): an Eq. 18 schedule misses the end by far more than the ramp moves
    it, and "drifts 0.383 m" was Strategy Two's final error, not the 19 mm it drifted
    (found by an attack)."""
    schedule = compiled.eq18_schedule
    ends = leg_end_times(schedule, compiled.plan)
    t = _times(float(schedule.t_s[-1]), ends)
    assert float(t[-1] - ends[-1]) == pytest.approx(0.9)
    tau = plan_clock(schedule, compiled.plan.duration_s, t)
    flown = compiled.plan.sample(tau)[0].copy()
    flown[1] += 0.05
    flown[5] += math.radians(2.0)
    after = np.clip((t - ends[-1]) / 0.9, 0.0, 1.0)
    flown[0] += 0.01 * after
    flown[5] += math.radians(0.5) * after
    got = compare(compiled.plan, schedule, t, flown, np.zeros((6, t.size))).release
    assert got.t_s == pytest.approx(float(ends[-1])) and got.duration_s == pytest.approx(0.9)
    np.testing.assert_allclose(got.position_drift_m, [0.01, 0.0, 0.0], atol=1e-12 * M)
    np.testing.assert_allclose(got.attitude_change_deg, [0.0, 0.0, 0.5], atol=1e-9 * DEG)
