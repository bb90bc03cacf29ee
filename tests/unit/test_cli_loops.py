"""odinc.cli.loops: simulate's on-board loops: ``--feedback`` parsed (parse_loops), the
loops' records built from the mission's ``feedback:`` section, the provisional design and
``--position-fix-hz`` (feedback_of), and their JSON (feedback_json)."""

from __future__ import annotations

import math

import pytest
from conftest import PAPER, compiled_shipped

from odinc.cli.loops import feedback_json, feedback_of, parse_loops
from odinc.cli.usage import OptionError
from odinc.integrate.feedback import Feedback, Loop, design_gains
from odinc.mission.feedback import DEFAULT_NOISE, LOOP_NAMES, FeedbackSpec
from odinc.mission.load import load_mission

EX1 = PAPER / "example1-surge.yaml"


@pytest.fixture(scope="module")
def odin():
    """Example 1's resolved vehicle, model and thruster layout."""
    compiled = compiled_shipped(EX1)
    return load_mission(EX1).mission.vehicle.resolved(), compiled.model, compiled.layout


def _refused(call, *args) -> str:
    with pytest.raises(OptionError) as info:
        call(*args)
    return str(info.value)


@pytest.mark.parametrize("text, mission, loops", [
    (None, [], ()),
    (None, ["yaw", "depth"], ("depth", "yaw")),
    ("none", ["depth"], ()),
    ("yaw, depth", [], ("depth", "yaw")),
    ("position,pitch,roll,depth,yaw", [], LOOP_NAMES),
    ("depth", ["yaw"], ("depth",)),
])
def test_parse_loops_is_the_option_else_the_missions_in_the_canonical_order(text, mission, loops):
    """``--feedback`` replaces the mission's ``feedback.loops`` (``none``: no loop); either
    way the loops come in LOOP_NAMES order, spaces around the commas ignored."""
    assert parse_loops(text, mission) == loops


UNKNOWN = ("--feedback: unknown loop {!r}: expected none or a comma list of depth, roll, pitch, "
           "yaw, position")
OUT_OF_RANGE = "--position-fix-hz: expected a finite value in [0.0166667, 20] Hz, got {}"
ONLY_WITH = "--position-fix-hz: only with the position loop on (--feedback ...,position)"


@pytest.mark.parametrize("text, message", [
    ("depth,heading", UNKNOWN.format("heading")), ("none,depth", UNKNOWN.format("none")),
    ("", UNKNOWN.format("")), ("yaw,depth,yaw", "--feedback: a loop is listed twice in 'yaw,depth,yaw'"),
])
def test_parse_loops_refuses_what_is_not_a_set_of_loops(text, message):
    assert _refused(parse_loops, text, []) == message


def test_no_loop_is_no_feedback_and_the_json_says_none():
    assert feedback_of((), None, {}, None, None, None) is None
    assert feedback_json(None, sensor_noise=True) == {"loops": []}


def test_the_loops_without_gains_get_the_provisional_design_and_default_sensors(odin):
    """No ``feedback:`` section: each loop at its default rate (2 Hz) with the gains of
    design_gains for ODIN's model and layout and the default sensor noise."""
    vehicle, model, layout = odin
    feedback = feedback_of(("depth", "yaw"), None, vehicle, model, layout, None)
    assert isinstance(feedback, Feedback) and feedback.names == ("depth", "yaw")
    for name, loop in feedback.loops:
        kp, kd = design_gains(model, name, 2.0, layout)
        assert (loop.kp, loop.kd, loop.rate_hz) == (kp, kd, 2.0)
        assert (loop.noise, loop.rate_noise) == DEFAULT_NOISE[name]


def test_the_sections_gains_rate_and_noise_are_used_as_given(odin):
    """Yaw's own gains, 4 Hz and 0.5 deg of noise (radians in the record); a depth loop
    with only kp given is designed whole (a half-given PD is not mixed with the design),
    its given rate noise kept and its noise the default."""
    vehicle, model, layout = odin
    spec = FeedbackSpec.model_validate({"loops": ["depth", "yaw"], "depth": {"kp_n_per_m": 50,
                                                                        "rate_noise_m_s": 0.05},
                                        "yaw": {"kp_n_m_per_rad": 4, "kd_n_m_s_per_rad": 6,
                                                "rate_hz": 4, "noise_deg": 0.5}})
    feedback = feedback_of(("depth", "yaw"), spec, vehicle, model, layout, None)
    depth, yaw = (loop for _, loop in feedback.loops)
    assert (depth.kp, depth.kd) == design_gains(model, "depth", 2.0, layout)
    assert (depth.noise, depth.rate_noise) == (DEFAULT_NOISE["depth"][0], 0.05)
    assert (yaw.kp, yaw.kd, yaw.rate_hz) == (4.0, 6.0, 4.0)
    assert yaw.noise == pytest.approx(math.radians(0.5), rel=1e-15)
    assert yaw.rate_noise == DEFAULT_NOISE["yaw"][1]


def test_the_position_loop_needs_a_fix_rate_from_the_option_or_the_section(odin):
    """No default for the position fix (ODIN has none): the option's rate or the
    section's; the option wins over the section."""
    vehicle, model, layout = odin
    assert _refused(feedback_of, ("position",), None, vehicle, model, layout, None).startswith(
        "--feedback: the position loop needs its fix's rate: --position-fix-hz HZ or "
        "feedback.position.rate_hz in the mission")
    spec = FeedbackSpec.model_validate({"position": {"rate_hz": 1}})
    assert feedback_of(("position",), spec, vehicle, model, layout, None).loops[0][1].rate_hz == 1.0
    loop = feedback_of(("position",), spec, vehicle, model, layout, 0.5).loops[0][1]
    assert loop.rate_hz == 0.5 and (loop.kp, loop.kd) == design_gains(model, "position", 0.5,
                                                                          layout)


@pytest.mark.parametrize("hz, names, message", [
    (0.0, ("position",), OUT_OF_RANGE.format(0)), (21.0, ("position",), OUT_OF_RANGE.format(21)),
    (1.0, ("depth",), ONLY_WITH), (1.0, (), ONLY_WITH),
])
def test_the_position_fix_rate_is_checked_first(odin, hz, names, message):
    vehicle, model, layout = odin
    assert _refused(feedback_of, names, None, vehicle, model, layout, hz) == message


def test_gains_unstable_at_the_rate_flown_are_refused_naming_the_loop(odin):
    """Stable gains at the section's 1 Hz fix, flown at the option's 1/60 Hz: T = 60 s,
    kd T = 6000 ≥ 2 m = 2 × 123.8 kg: refused at --position-fix-hz. A depth loop's
    unstable gains (the mission's own check bypassed here) at --feedback."""
    vehicle, model, layout = odin
    spec = FeedbackSpec.model_validate({"position": {"kp_n_per_m": 1, "kd_n_s_per_m": 100,
                                                     "rate_hz": 1}})
    assert feedback_of(("position",), spec, vehicle, model, layout, None) is not None
    assert _refused(feedback_of, ("position",), spec, vehicle, model, layout, 1 / 60).startswith(
        "--position-fix-hz: position: kd = 100 with a measurement every 60 s makes the sampled "
        "loop unstable")
    depth = FeedbackSpec.model_validate({"depth": {"kp_n_per_m": 100, "kd_n_s_per_m": 9000}})
    assert _refused(feedback_of, ("depth",), depth, vehicle, model, layout, None).startswith(
        "--feedback: depth: kd = 9000 with a measurement every 0.5 s makes the sampled loop "
        "unstable")


def test_the_json_is_si_with_the_attitude_loops_noise_in_degrees():
    feedback = Feedback((("depth", Loop(1.0, 2.0, 2.0, 0.01, 0.02)),
                         ("yaw", Loop(3.0, 4.0, 4.0, math.radians(0.5), math.radians(0.25)))))
    out = feedback_json(feedback, sensor_noise=True)
    assert out["loops"] == ["depth", "yaw"] and out["sensor_noise"] is True
    assert out["depth"] == {"kp_n_per_m": 1.0, "kd_n_s_per_m": 2.0, "rate_hz": 2.0,
                            "noise_m": 0.01, "rate_noise_m_s": 0.02}
    assert out["yaw"] == pytest.approx({"kp_n_m_per_rad": 3.0, "kd_n_m_s_per_rad": 4.0,
                                        "rate_hz": 4.0, "noise_deg": 0.5,
                                        "rate_noise_deg_s": 0.25}, rel=1e-15)


def test_the_json_reports_the_noise_as_used():
    """A flight without sensor noise (the single flight, a Monte Carlo with ``--uncertainty
    none``) reports every noise as 0: it said the declared 0.01 m where every run came out
    the same (found by an attack); the gains and rates are as used either way."""
    feedback = Feedback((("depth", Loop(1.0, 2.0, 2.0, 0.01, 0.02)),
                         ("yaw", Loop(3.0, 4.0, 4.0, math.radians(0.5), math.radians(0.25)))))
    out = feedback_json(feedback, sensor_noise=False)
    assert out["sensor_noise"] is False
    assert out["depth"] == {"kp_n_per_m": 1.0, "kd_n_s_per_m": 2.0, "rate_hz": 2.0,
                            "noise_m": 0.0, "rate_noise_m_s": 0.0}
    assert out["yaw"] == {"kp_n_m_per_rad": 3.0, "kd_n_m_s_per_rad": 4.0, "rate_hz": 4.0,
                          "noise_deg": 0.0, "rate_noise_deg_s": 0.0}


@pytest.mark.parametrize("uncertainty, noisy", [("none", False), ("pool", True)])
def test_simulate_json_says_which_flights_drew_the_noise(uncertainty, noisy):
    import json

    from conftest import OdincRunner

    from odinc.cli.app import app

    r = OdincRunner().invoke(app, ["simulate", str(EX1), "--feedback", "depth", "-f", "json",
                                   "--monte-carlo", "2", "--uncertainty", uncertainty])
    assert r.exit_code in (0, 1), r.stderr
    data = json.loads(r.stdout)
    assert data["feedback"]["sensor_noise"] is False
    assert data["feedback"]["depth"]["noise_m"] == 0.0
    mc = data["monte_carlo"]["feedback"]
    assert mc["sensor_noise"] is noisy
    assert mc["depth"]["noise_m"] == (DEFAULT_NOISE["depth"][0] if noisy else 0.0)


def _without(layout, names: set[str]):
    """``layout`` with the thrusters ``names`` failed."""
    import dataclasses

    import numpy as np

    failed = np.array([n in names for n in layout.names])
    return dataclasses.replace(layout, failed=failed)


def test_a_loop_on_an_axis_no_working_thruster_pushes_is_refused_not_reported_on(odin):
    """With V1–V4 failed, ODIN's horizontal thrusters (in the plane of its centre) give no
    heave, roll or pitch: the allocation's projection B B⁺ e_z is zero. The capacity was
    the minimum over the pseudo-inverse's column of hi/ζ, a column of zeros, so every
    quotient was inf and the depth loop was designed at the rate cap (kp 212.5 N/m, above
    the intact vehicle's 160), reported on, and lost whole in the allocation: the same final
    depth with and without it (found by an attack). It is 0 now, and the loop is refused;
    the loops the horizontal thrusters serve are not."""
    from odinc.cli.loops import unpushable_loop
    from odinc.integrate.feedback import axis_capacity

    _, _, layout = odin
    no_vertical = _without(layout, {"V1", "V2", "V3", "V4"})
    for name in ("depth", "roll", "pitch"):
        assert axis_capacity(no_vertical, name) == 0.0
        assert axis_capacity(layout, name) > 0.0  # the intact layout's, as before
    for name in ("yaw", "position"):
        assert 0.0 < axis_capacity(no_vertical, name) < math.inf
    why = unpushable_loop(("depth", "yaw"), no_vertical)
    assert why == ("the depth loop cannot act: no working thruster pushes in heave "
                   "(failed: V1, V2, V3, V4); leave it out")
    assert unpushable_loop(("yaw", "position"), no_vertical) is None
    assert unpushable_loop(LOOP_NAMES, layout) is None
    everything = _without(layout, set(layout.names))
    assert axis_capacity(everything, "yaw") == 0.0
    assert "no working thruster pushes in yaw" in unpushable_loop(("yaw",), everything)


def test_simulate_refuses_such_a_loop_from_the_option_or_the_mission(tmp_path):
    from conftest import OdincRunner

    from odinc.cli.app import app

    path = tmp_path / "m.yaml"
    path.write_text(
        "odinc: 1\nname: nov\nvehicle: odin\nrestoring: ignore\n"
        "thrusters: {preset: odin8, failed: [V1, V2, V3, V4]}\n"
        "feedback:\n  loops: [yaw, depth]\n"
        "legs:\n  - {kind: translate, delta_m: [1, 0, 0], duration_s: 10}\n", encoding="utf-8")
    runner = OdincRunner()
    for command in ("simulate", "check", "compile"):  # check passed it (found by a review)
        r = runner.invoke(app, [command, str(path), *(["-o", str(tmp_path / "o")]
                                                     if command == "compile" else [])])
        assert r.exit_code == 2 and r.stdout == "", (command, r.stdout)
        assert r.stderr.startswith(f"{path}:7:10: feedback.loops: the depth loop cannot act: ")
    assert not (tmp_path / "o").exists()
    # The mission's loops are the mission's: --feedback does not make it valid. Without them:
    plain = tmp_path / "plain.yaml"
    plain.write_text(path.read_text(encoding="utf-8").replace("feedback:\n  loops: [yaw, depth]\n", ""),
                     encoding="utf-8")
    assert runner.invoke(app, ["check", str(plain)]).exit_code == 0
    r = runner.invoke(app, ["simulate", str(plain), "--feedback", "pitch"])
    assert r.exit_code == 2 and r.stderr.startswith("odinc: --feedback: the pitch loop cannot act")
    r = runner.invoke(app, ["simulate", str(plain), "--feedback", "yaw"])
    assert r.exit_code == 0, r.stderr


def test_a_position_loop_acts_through_whichever_of_surge_and_sway_can_be_pushed(odin):
    """A layout whose horizontal thrusters all push fore and aft has no sway, but its
    position loop still acts (its earth force goes through the allocation in the body frame:
    surge carries it as the vehicle turns; a review measured, on a torpedo-like layout
    without sway in a current, 1.60 m of final error open loop and 1.14 m with the loop).
    Its capacity is surge's, and the loop is not refused; it was. Closed form: H1–H4 sit
    symmetrically at (±0.283, ±0.283, 0) m, so the minimum-norm allocation of a unit surge
    is a quarter on each; each thruster gives −40 … 55 N, so 4 · min(40, 55) = 160 N. A layout that pushes along neither refuses it,
    and with no thruster failed the message says so without an empty "failed:" list."""
    import dataclasses

    import numpy as np

    from odinc.cli.loops import unpushable_loop
    from odinc.integrate.feedback import axis_capacity

    _, _, layout = odin
    direction = np.array(layout.direction, dtype=float)
    horizontal = [i for i, n in enumerate(layout.names) if n.startswith("H")]
    surge_only = direction.copy()
    for i in horizontal:
        surge_only[:, i] = [1.0, 0.0, 0.0]
    no_sway = dataclasses.replace(layout, direction=surge_only)
    surge = axis_capacity(no_sway, "position")
    assert surge == pytest.approx(4 * 40.0, rel=1e-12)
    assert unpushable_loop(("position",), no_sway) is None
    vertical_only = direction.copy()
    vertical_only[:, horizontal] = [[0.0], [0.0], [1.0]]
    no_horizontal = dataclasses.replace(layout, direction=vertical_only)
    assert axis_capacity(no_horizontal, "position") == 0.0
    assert unpushable_loop(("depth", "position"), no_horizontal) == (
        "the position loop cannot act: no working thruster pushes in surge or sway (the "
        "layout's thrusters); leave it out")
