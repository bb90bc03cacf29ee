"""The shooting fit's tracking pass on leg kinds it used to miss (issue #23), each leg's path
deviation recorded and bounded by ``discretise.max_path_deviation_m``.

The two missions below were found by a sweep of parallel legs and tilted-start twists
(unequal added masses (90, 50, 70) kg, an earth-frame move beside a pitch-then-yaw sequence;
a quintic twist from a 13°/34°/−19° start). On main (f082eba) their fitted schedules stray
10.5 cm and 7.3 cm (the parallel legs) and 4.6 cm (the twist) from the planned path; the
tracking pass took no step that lowered its cost. The deviations are checked here against
an independent flight: scipy's ``solve_ivp`` (DOP853 at 1e-12) of the compiled schedule,
its positions every 0.05 s measured against the planned path by
:func:`odinc.flight.compare.path_deviation`.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from conftest import DEG, MM, compiled_shipped, independent_rhs, mission, unwrapped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from odinc.cli.app import app
from odinc.compiler.pipeline import compile_mission
from odinc.flight.compare import path_deviation
from odinc.flight.fly import fly
from odinc.model.kinematics import rotation_to_quaternion

#: What every leg end must meet (issue 9) and what every leg's path must (issue #23).
END_M, END_DEG, END_M_S = 1 * MM, 0.05, 1 * MM
#: The module reads the full survey's shooting fit: it is computed beside the tests
#: (tests/conftest.py, lane_fit).
pytestmark = pytest.mark.shipped_fits

DEVIATION_M = 0.05


def parallel_unequal(pitch_deg: float, yaw_deg: float, delta_m, duration_s: float) -> dict:
    return {"odinc": 1, "vehicle": {"preset": "odin", "added_mass_kg": [90, 50, 70]},
            "start": {"position_m": [0, 0, 3], "attitude_deg": [0, 0, 0]},
            "discretise": {"method": "shooting"},
            "legs": [{"kind": "parallel", "legs": [
                {"kind": "translate", "delta_m": list(delta_m), "frame": "earth",
                 "duration_s": duration_s},
                {"kind": "sequence", "legs": [
                    {"kind": "rotate", "axis": "pitch", "angle_deg": pitch_deg,
                     "duration_s": duration_s / 2},
                    {"kind": "rotate", "axis": "yaw", "angle_deg": yaw_deg,
                     "duration_s": duration_s / 2}]}]}]}


TILTED_TWIST = {"odinc": 1, "vehicle": "odin",
                "start": {"position_m": [0, 0, 3], "attitude_deg": [13, 34, -19]},
                "discretise": {"method": "shooting"},
                "legs": [{"kind": "twist", "linear_m": [1.8, -0.2, 0.9],
                          "angular_deg": [23, -24, -87], "duration_s": 13, "profile": "quintic"}]}

#: name → (mission data, deviation on main f082eba, m)
CASES = {
    "parallel-pitch45-yaw90": (parallel_unequal(45, 90, (2, 1, 0.5), 10), 0.105),
    "parallel-pitch20-yaw45": (parallel_unequal(20, 45, (4, 1, 0), 15), 0.073),
    "twist-tilted-quintic": (TILTED_TWIST, 0.046),
}


def _compiled(data: dict):
    from odinc.mission.schema import Mission

    return compile_mission(Mission.model_validate(data), coverage=False)


def scipy_positions(compiled, step_s: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Times (N,) and positions (3, N) of the compiled schedule flown from the plan's start
    by scipy's DOP853 at 1e-12, knot to knot (ṗ = R ν, q̇ = ½ q ⊗ (0, Ω), ν̇ =
    forward_dynamics): odinc's integrator plays no part."""
    from scipy.integrate import solve_ivp

    s, rhs = compiled.schedule, independent_rhs(compiled.model)
    first = compiled.plan.legs[0]
    y = np.concatenate([first.start_position_m, rotation_to_quaternion(first.start_rotation),
                        np.zeros(6)])
    times, points = [], []
    for a, b, wa, wb in zip(s.t_s[:-1], s.t_s[1:], s.wrench.T[:-1], s.wrench.T[1:]):
        grid = np.append(np.arange(math.ceil(a / step_s) * step_s, b, step_s), b)
        grid = grid[(grid >= a) & (grid <= b)]
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-12,
                        args=(a, b, wa, wb), t_eval=grid)
        times.append(sol.t)
        points.append(sol.y[:3])
        y = sol.y[:, -1] if sol.t.size and sol.t[-1] == b else solve_ivp(
            rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-12, args=(a, b, wa, wb)).y[:, -1]
        y[3:7] /= np.linalg.norm(y[3:7])
    return np.concatenate(times), np.concatenate(points, axis=1)


def planned_path(plan) -> np.ndarray:
    eta, _, _ = plan.sample(np.linspace(0.0, plan.duration_s, int(plan.duration_s / 0.01) + 1))
    return eta[:3]


def assert_leg_ends(compiled) -> None:
    r = compiled.shooting
    assert r.position_error_m.max() <= END_M
    assert r.attitude_error_deg.max() <= END_DEG
    assert r.speed_m_s.max() <= END_M_S


@pytest.mark.parametrize("name", list(CASES))
def test_legs_that_strayed_now_track_their_path(name):
    """Each leg within 5 cm of its planned path and at most half as far as on main (4.6–10.5
    cm there; the twist was within 5 cm already, by 4 mm), its end within 1 mm,
    0.05°, 1 mm/s; the recorded deviation is what scipy's independent flight of the whole
    schedule measures (to 2 mm: the recorded one flies each leg from its planned start)."""
    data, before = CASES[name]
    compiled = _compiled(data)
    assert_leg_ends(compiled)
    recorded = compiled.shooting.path_deviation_m
    assert recorded.max() <= min(DEVIATION_M, before / 2)
    _, flown = scipy_positions(compiled)
    dev, resolution = path_deviation(planned_path(compiled.plan), flown)
    assert dev.max() <= DEVIATION_M
    assert abs(dev.max() - recorded.max()) <= 2 * MM + resolution


def test_every_shipped_mission_is_tracked_within_its_limit():
    """Every leg of every shipped mission, fitted by shooting: ends within 1 mm, 0.05°,
    1 mm/s and the path within the mission's discretise.max_path_deviation_m, at most the
    issue's 5 cm (the full survey's side transects strayed most, 48 mm, while the transits
    before them ended braking; each leg ends on its hold now and the survey's worst leg
    strays 4.6 mm: docs/design/shooting.md, *Held ends*)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    for path in sorted(root.glob("missions/*/*.yaml")):
        compiled = compiled_shipped(path, "shooting")
        assert_leg_ends(compiled)
        limit = compiled.mission.discretise.max_path_deviation_m
        assert compiled.shooting.path_deviation_m.max() <= limit, path.name
        # And every leg keeps near its planned attitudes (at most 11.3°: the full survey's
        # bottom settle, which only approaches its attitude).
        assert compiled.shooting.attitude_deviation_deg.max() <= 12 * DEG, path.name
        assert limit <= DEVIATION_M


def test_the_recorded_deviation_agrees_with_simulate():
    """The fit's per-leg deviation (each leg flown alone) against odinc simulate's of the whole
    flight, on Strategy Three (three legs, the semicircle among them)."""
    compiled = compiled_shipped("missions/paper/strategy3-concatenated.yaml", "shooting")
    flight = fly(compiled)
    assert abs(flight.comparison.tracking.path_deviation_m
               - compiled.shooting.path_deviation_m.max()) <= 1 * MM


@settings(max_examples=4, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(-20, 20), st.floats(10, 60), st.sampled_from([-1, 1]),
       st.tuples(st.floats(0.3, 2), st.floats(-2, 2), st.floats(-0.5, 0.5)),
       st.floats(10.0, 20.0), st.sampled_from(["cubic", "quintic"]))
def test_random_missions_are_tracked(pitch, yaw, sign, delta, duration, profile):
    """Unseen missions: a settle to a pitch, then an earth-frame move beside a yaw turn, then a
    body-frame translation; every leg within 5 cm and every leg end met."""
    legs = [{"kind": "settle", "attitude_deg": [0, pitch, 0], "duration_s": 6},
            {"kind": "parallel", "legs": [
                {"kind": "translate", "delta_m": list(delta), "frame": "earth",
                 "duration_s": duration, "profile": profile},
                {"kind": "rotate", "axis": "yaw", "angle_deg": sign * yaw,
                 "duration_s": duration}]},
            {"kind": "translate", "delta_m": [1.0, 0.5, 0.0], "duration_s": 10}]
    compiled = compile_mission(mission(legs, start={"position_m": [0, 0, 3]},
                                       discretise={"method": "shooting"}), coverage=False)
    assert_leg_ends(compiled)
    assert compiled.shooting.path_deviation_m.max() <= DEVIATION_M


# --- the limit on the command line ----------------------------------------------------------

def lone_settle(attitude_deg, limit_m: float = DEVIATION_M) -> dict:
    return {"odinc": 1, "vehicle": "odin",
            "start": {"position_m": [0, 0, 2], "attitude_deg": list(attitude_deg)},
            "discretise": {"method": "shooting", "max_path_deviation_m": limit_m},
            "legs": [{"kind": "settle", "attitude_deg": [0, 0, 0], "duration_s": 15}]}


@pytest.mark.parametrize("attitude_deg", [(30, 0, 0), (25, -25, 0)])
def test_settles_that_strayed_are_brought_within_the_limit_by_the_repair_pass(attitude_deg):
    """A settle levels the vehicle on the spot. The tracking pass leaves legs without a path
    alone (their ends hold the pose, and a tracked last plateau pushes the next leg), so a
    lone 15 s settle from a roll of 30° strays 88 mm from its point, from (25°, −25°) 95 mm,
    and was refused. (Which settles stray depends on the Gauss–Newton steps' path, the least
    change being least to first order only: with the secant steps before the solves' Newton
    steps, a pitch of 20° strayed 91 mm and a roll of 30° 13 mm; now 8 and 88 mm.) The repair pass tracks the legs over
    ``discretise.max_path_deviation_m`` once more, settles among them: with the limit at
    5 cm both are within it, their ends within 1 mm, 0.05°, 1 mm/s, and scipy's independent
    flight agrees with the recorded deviation. With a limit of 1 m there is nothing to
    repair: the fit strays more than 5 cm, as before (so the repair is what brings it in)."""
    unrepaired = _compiled(lone_settle(attitude_deg, limit_m=1.0)).shooting.path_deviation_m
    assert unrepaired.max() > DEVIATION_M
    compiled = _compiled(lone_settle(attitude_deg))
    assert_leg_ends(compiled)
    recorded = compiled.shooting.path_deviation_m
    assert recorded.max() <= min(DEVIATION_M, unrepaired.max() / 2)
    _, flown = scipy_positions(compiled)
    dev, resolution = path_deviation(planned_path(compiled.plan), flown)
    assert dev.max() <= DEVIATION_M
    assert abs(dev.max() - recorded.max()) <= 2 * MM + resolution


def test_a_two_minute_hold_that_strayed_is_brought_within_the_limit_by_the_repair_pass():
    """A 120 s hold at 3 m: the ramp into it leaves ODIN (1.3 N of net buoyancy) rising at
    about 3 mm/s, which the quadratic drag barely damps at rest, and the fit that reaches
    the end alone let it rise 55.7 mm and come back (an attack found the mission refused;
    the repair pass then took legs of at most 24 plateaus). Repaired, it is within the
    5 cm limit (4.3 mm when measured), its end within 1 mm, 0.05°, 1 mm/s, and scipy's
    independent flight agrees with the recorded deviation."""
    hold = {"odinc": 1, "vehicle": "odin", "start": {"position_m": [0, 0, 3]},
            "discretise": {"method": "shooting", "max_path_deviation_m": 1.0},
            "legs": [{"kind": "hold", "duration_s": 120}]}
    unrepaired = _compiled(hold).shooting.path_deviation_m
    assert unrepaired.max() > DEVIATION_M
    hold["discretise"]["max_path_deviation_m"] = DEVIATION_M
    compiled = _compiled(hold)
    assert_leg_ends(compiled)
    recorded = compiled.shooting.path_deviation_m
    assert recorded.max() <= DEVIATION_M / 2
    _, flown = scipy_positions(compiled)
    dev, resolution = path_deviation(planned_path(compiled.plan), flown)
    assert dev.max() <= DEVIATION_M
    assert abs(dev.max() - recorded.max()) <= 2 * MM + resolution


STRAYING = """\
odinc: 1
name: straying
vehicle: {preset: odin, added_mass_kg: [90, 50, 70]}
start: {position_m: [0, 0, 3], attitude_deg: [0, 0, 0]}
discretise: {max_path_deviation_m: 0.002}
legs:
  - {kind: translate, delta_m: [2, 0, 0], duration_s: 20}
  - {kind: rotate, axis: yaw, angle_deg: 30, duration_s: 8}
"""


SOMERSAULT = """\
odinc: 1
name: somersault
vehicle: odin
start: {position_m: [0, 0, 2], attitude_deg: [0, 80, 0]}
legs:
  - {kind: hold, duration_s: 10}
"""


def test_a_fit_that_turns_the_vehicle_over_cannot_be_flown_unless_allowed(tmp_path):
    """A hold started at 80° pitch: the schedule starts from no wrench, ODIN falls over in its
    first ramp, and the fit reached the end pose a full loop later (the leg ends hold it
    modulo a turn; the position strays 24 mm): accepted, exit 0 (found by an attack). Its
    attitude deviation, the largest angle between the flown attitude and the leg's planned
    one, is near 180°: check and compile exit 1 naming the leg; --allow-deviation writes,
    and plan.json records it and the limit."""
    (tmp_path / "m.yaml").write_text(SOMERSAULT)
    for cmd in (["check", "m.yaml"], ["compile", "m.yaml", "-o", "out"]):
        r = run(cmd, tmp_path)
        assert r.exit_code == 1, r.stderr
        lines = unwrapped(r.stderr).splitlines()
        assert lines[0].startswith("m.yaml:6:3: legs: shooting: 1 of 1 legs turn further than "
                                   "discretise.max_attitude_deviation_deg = 30 deg"), r.stderr
        assert lines[1].startswith("m.yaml:6:5: legs[0]: hold (legs[0]): the fitted schedule "
                                   "turns the vehicle 1")  # 170-odd degrees
    assert not (tmp_path / "out").exists()
    r = run(["compile", "m.yaml", "-o", "out", "--allow-deviation"], tmp_path)
    assert r.exit_code == 0, r.stderr
    shooting = json.loads((tmp_path / "out" / "somersault.plan.json").read_text())["shooting"]
    assert shooting["max_attitude_deviation_deg"] == 30
    assert shooting["leg_ends"][0]["attitude_deviation_deg"] > 150


def run(args, cwd):
    """``odinc ARGS`` run in ``cwd``, in this process through the Typer app: its exit code and
    its stderr as printed (a subprocess added only the interpreter's start-up). An exception
    that escaped the app fails here: in a process it would have been another exit code."""
    previous = os.getcwd()
    os.chdir(cwd)
    try:
        r = CliRunner().invoke(app, args)
    finally:
        os.chdir(previous)
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    return r


def test_a_leg_over_the_limit_cannot_be_flown_unless_allowed(tmp_path):
    """A 2 mm limit that neither leg's fit meets (the surge strays a few mm, the turn on the
    spot drifts 17 mm: nothing to track there). Held at rest, the surge strays 2.4 mm and
    the turn 0.3 mm; held ends that do not fly as asked give way to the fit without them
    (pipeline._planned), so the mission is judged as it was: check and compile exit 1 naming
    each leg and its deviation, nothing written; --allow-deviation passes and writes, with a
    warning, and plan.json records every leg's deviation and the limit."""
    (tmp_path / "m.yaml").write_text(STRAYING)
    for cmd in (["check", "m.yaml"], ["compile", "m.yaml", "-o", "out"]):
        r = run(cmd, tmp_path)
        assert r.exit_code == 1, r.stderr
        lines = unwrapped(r.stderr).splitlines()
        assert lines[0].startswith("m.yaml:7:3: legs: shooting: 2 of 2 legs stray further than "
                                   "discretise.max_path_deviation_m = 0.002 m"), r.stderr
        assert lines[1].startswith("m.yaml:7:5: legs[0]: translate (legs[0]): the fitted "
                                   "schedule strays ")
        assert lines[2].startswith("m.yaml:8:5: legs[1]: rotate (legs[1]): the fitted ")
        assert all(line.endswith("discretise.max_path_deviation_m is 0.002 m") for line in lines[1:])
        # what the option does: check writes nothing either way
        assert lines[0].endswith("or pass --allow-deviation to " + (
            "pass the check" if cmd[0] == "check" else "write the schedule anyway")), lines[0]
    assert not (tmp_path / "out").exists()
    r = run(["compile", "m.yaml", "-o", "out", "--allow-deviation"], tmp_path)
    assert r.exit_code == 0, r.stderr
    assert "warning: deviation allowed: 2 of 2 legs" in unwrapped(r.stderr)
    doc = json.loads((tmp_path / "out" / "straying.plan.json").read_text())
    shooting = doc["shooting"]
    assert shooting["max_path_deviation_m"] == 0.002
    devs = [leg["path_deviation_m"] for leg in shooting["leg_ends"]]
    assert len(devs) == 2 and min(devs) > 0.002
    assert not any(leg["held_end"] for leg in shooting["leg_ends"])
    assert [w[:27] for w in doc["warnings"]] == ["deviation allowed: 2 of 2 l"]  # as on stderr
    r = run(["check", "m.yaml", "--allow-deviation"], tmp_path)
    assert r.exit_code == 0, r.stderr
    assert "warning: deviation allowed: 2 of 2 legs" in unwrapped(r.stderr)
    # The JSON report lists the warning that stderr shows, as it does saturation's.
    r = run(["check", "m.yaml", "--allow-deviation", "-f", "json"], tmp_path)
    assert r.exit_code == 0, r.stderr
    (entry,) = json.loads(r.stdout)["missions"]
    assert [w for w in entry["warnings"] if w.startswith("deviation allowed: 2 of 2 legs")]


@pytest.mark.parametrize("value, message", [
    ("0", "must be >= 0.001"), ("-1", "must be >= 0.001"),
    ("100", "must be <= 10"), ("'5 cm'", "must be a number"), (".nan", "finite"),
])
def test_the_limit_is_validated(tmp_path, value, message):
    text = STRAYING.replace("max_path_deviation_m: 0.002", f"max_path_deviation_m: {value}")
    (tmp_path / "m.yaml").write_text(text)
    r = run(["check", "m.yaml"], tmp_path)
    assert r.exit_code == 2
    assert unwrapped(r.stderr).startswith("m.yaml:5:36: discretise.max_path_deviation_m: "), r.stderr
    assert message in unwrapped(r.stderr)


def _tumbling(roll_deg, pitch_deg, yaw_deg, delta_m, move_s, back_s) -> str:
    """A move from a start rolled far over, then the roll taken back: found by an independent
    sweep (2 of 20 such random missions). Near inverted, the open-loop vehicle is an
    unstable pendulum, so a far trial of the fit tumbles. The fitted legs turn up to 177°
    from their planned attitudes (the roll taken back the other way round): refused by the
    default max_attitude_deviation_deg; the limits are lifted here, where the fit's own
    robustness is tested."""
    return (f"odinc: 1\nvehicle: odin\nstart: {{position_m: [0, 0, 3], attitude_deg: "
            f"[{roll_deg}, {pitch_deg}, {yaw_deg}]}}\nlegs:\n"
            f"  - {{kind: translate, name: mv, delta_m: {list(delta_m)}, frame: earth, "
            f"duration_s: {move_s}}}\n"
            f"  - {{kind: rotate, name: back, axis: roll, angle_deg: {-roll_deg}, "
            f"duration_s: {back_s}}}\ndiscretise: {{max_path_deviation_m: 10, "
            f"max_attitude_deviation_deg: 180}}\n")


@pytest.mark.parametrize("text", [
    # Its tracked second solve flew a trial whose variational equations overflowed: a NaN
    # Jacobian, then "SVD did not converge" (exit 3) with numpy's warnings on stderr.
    _tumbling(129.25, 8.57, 42.11, [0.91, -0.91, 0.28], 9.73, 24.38),
    # Derivatives near the floats' range: the step's scaled Jacobian overflowed (exit 3);
    # once that was no step, the solve after the tracking pass stalled on "back" (exit 1),
    # which its first solve had reached: the fit is made again with both legs untracked.
    _tumbling(174.31, -19.2, 11.58, [-0.13, -0.48, -0.2], 5.11, 18.3),
], ids=["overflowed-derivatives", "lost-to-tracking"])
@pytest.mark.filterwarnings("error::RuntimeWarning")  # numpy's would reach the user's stderr
def test_a_tumbling_trial_is_a_failed_flight_and_a_leg_lost_to_tracking_is_fitted_untracked(
        tmp_path, text):
    """A flight whose derivatives leave the floats' range is one that cannot be linearised
    (a failed trial, as one that cannot be integrated), and a step the floats cannot hold is
    no step. A leg whose first solve reached its end and whose solve after the tracking pass
    does not is fitted again untracked, with the leg before it. Both missions compile, every
    leg end within the required bounds, and the same bits with --workers 2."""
    path = tmp_path / "tumble.yaml"
    path.write_text(text, encoding="utf-8")
    outputs = []
    for workers in ("1", "2"):
        out = tmp_path / workers
        r = CliRunner().invoke(app, ["compile", str(path), "-o", str(out), "--allow-saturation",
                                     "--workers", workers])
        assert r.exit_code == 0, r.output
        outputs.append({p.name: p.read_bytes() for p in out.iterdir()})
    assert outputs[0] == outputs[1]
    ends = json.loads(outputs[0]["tumble.plan.json"])["shooting"]["leg_ends"]
    assert len(ends) == 2
    for end in ends:
        assert end["position_error_m"] <= END_M and end["attitude_error_deg"] <= END_DEG, end


def test_a_leg_after_a_braking_transit_starts_from_rest_and_keeps_its_line(monkeypatch):
    """The full survey's transit then side transect (ODIN yawed 90°, 0.866 m along −x in
    3.465 s, then 5 m up in 20 s). Fitted to its end pose at rest alone, the transit ends on
    its braking plateau (−27.7 N of sway, the cubic law's strongest deceleration), and the
    transect's entry ramp starts from it: the vehicle, 193.8 kg with added mass, is pushed
    across the transect's line for most of a ramp, some 27.7 N · (0.9 s)² / (3 · 193.8 kg)
    ≈ 3.9 cm over the ramp alone, and no plateau of the transect undoes it (48.8 mm). Held
    at rest (flights.held_end_values), the transit ends on ODIN's hold wrench (1.3 N of
    heave) and the transect strays under 1 mm."""
    from odinc.compiler.shooting import fit as fit_module

    m = mission([{"kind": "translate", "delta_m": [-0.866, 0, 0], "frame": "earth",
                  "duration_s": 3.465},
                 {"kind": "translate", "delta_m": [0, 0, -5], "frame": "earth", "duration_s": 20}],
                start={"position_m": [0, 0, 5.5], "attitude_deg": [0, 0, 90]},
                discretise={"method": "shooting"})
    held = compile_mission(m, coverage=False, allocate=False)
    assert held.shooting.held_end.tolist() == [True, False]
    assert held.shooting.path_deviation_m[1] <= 1 * MM
    last = [p for p in held.schedule.plateaus if p.leg_index == 0][-1]
    np.testing.assert_allclose(last.wrench, [0, 0, 1.3, 0, 0, 0], atol=1e-9)
    monkeypatch.setattr(fit_module, "held_end_values",
                        lambda model, layout, legs, span, last=-1: (np.array(layout.value), legs))
    braking = compile_mission(m, coverage=False, allocate=False)
    assert not braking.shooting.held_end.any()
    assert braking.shooting.path_deviation_m[1] >= 40 * MM
