"""odinc/report/plan_views.py: plan.json, the plan and compile views, and the thruster
summaries of a compiled mission.

The batched views (every leg's poses, flows and breakpoints in one pass) are checked
against each leg's own values; the text views against hand-made views.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import mission

from odinc import FORMAT_VERSION, __version__
from odinc._numeric import SAME_INSTANT_S
from odinc.compiler.pipeline import compile_mission
from odinc.model.kinematics import rotation_from_euler
from odinc.report.json_output import JsonNumbers, JsonRows
from odinc.report.numtext import num, nums
from odinc.report.plan_views import (
    TABLE_WIDTH,
    knots_json,
    layout_line,
    legs_json,
    plan_json,
    plan_view_json,
    plan_view_text,
    plateaus_json,
    pose_json,
    thruster_summary,
    thruster_summary_text,
    thrusters_json,
    written_by,
)

NAMES = ["H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4"]


@pytest.fixture(scope="module")
def two_legs():
    """1 m of surge in 5 s, then a quarter turn of yaw in 5 s, from the origin."""
    return compile_mission(mission([{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 5},
                                    {"kind": "rotate", "axis": "yaw", "angle_deg": 90, "duration_s": 5}]))


@pytest.fixture(scope="module")
def survey():
    """Three legs of the pool bulb's top pass expanded from one geometric leg, V2 failed."""
    return compile_mission(mission([{"kind": "top-pass", "from_m": 1.0, "to_m": 2.0}], bulb="pool_scale",
                                   start={"position_m": [-6, 0, 1.5]},
                                   thrusters={"preset": "odin8", "failed": ["V2"]}))


def test_a_pose_is_its_position_and_its_euler_angles_in_degrees():
    rotation = rotation_from_euler(np.radians([10.0, -20.0, 90.0]))
    pose = pose_json(rotation, np.array([1.0, 0.1 + 0.2, -3.0]))
    assert pose["position_m"] == [1.0, num(0.1 + 0.2), -3.0] and pose["position_m"][1] == 0.3
    assert pose["attitude_deg"] == pytest.approx([10.0, -20.0, 90.0], abs=1e-9)


def test_the_legs_closed_forms(two_legs):
    """The surge's body flow is its 1 m, the turn's its 90° (rates in degrees); the surge
    ends at (1, 0, 0), the turn at yaw 90°; each leg's breakpoints are its own plateaus'."""
    legs = legs_json(two_legs)
    assert [(leg["index"], leg["field"], leg["kind"], leg["t0_s"], leg["duration_s"]) for leg in legs] == [
        (0, "legs[0]", "translate", 0.0, 5.0), (1, "legs[1]", "rotate", 5.0, 5.0)]
    assert legs[0]["flows"] == [{"field": "legs[0]", "t0_s": 0.0, "duration_s": 5.0, "profile": "cubic",
                                 "frame": "body", "twist": [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]}]
    assert legs[1]["flows"][0]["twist"] == [0.0, 0.0, 0.0, 0.0, 0.0, 90.0]
    assert legs[0]["end"] == legs[1]["start"] == {"position_m": [1.0, 0.0, 0.0], "attitude_deg": [0.0, 0.0, 0.0]}
    assert legs[1]["end"]["attitude_deg"] == [0.0, 0.0, 90.0]
    plateaus = plateaus_json(two_legs.eq18_schedule.plateaus)
    for leg in legs:
        own = [p for p in plateaus if p["leg"] == leg["index"]]
        assert leg["breakpoints_s"] == sorted({t for p in own for t in (p["t0_s"], p["t1_s"])})


@pytest.fixture(scope="module")
def parallel():
    """A parallel of a dive and a surge (two flows in one leg, closed form: translations
    commute), then an earth-frame translation after a turn: their flows are the third and
    the fourth."""
    return compile_mission(mission([
        {"kind": "parallel", "legs": [{"kind": "translate", "delta_m": [0, 0, 1], "duration_s": 6},
                                      {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 4}]},
        {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 4},
        {"kind": "translate", "delta_m": [1, 1, 0], "frame": "earth", "duration_s": 8}]))


@pytest.mark.parametrize("name", ["survey", "parallel"])
def test_the_batched_legs_are_each_legs_own_values(request, name):
    """Oracle: every leg's poses by pose_json of its own start and end pose, its flows'
    vectors (a body twist with its rates in degrees, an earth delta) one by one, and its
    breakpoints those of the mission within SAME_INSTANT_S of it."""
    compiled = request.getfixturevalue(name)
    legs = legs_json(compiled)
    planned = compiled.plan.legs
    assert len(legs) == len(planned) >= 2 and sum(len(leg["flows"]) for leg in legs) >= 3
    bps = compiled.breakpoints_s
    for view, leg in zip(legs, planned, strict=True):
        assert view["start"] == pose_json(leg.start_rotation, leg.start_position_m)
        assert view["end"] == pose_json(*leg.end_pose())
        for f, flow in zip(view["flows"], leg.flows, strict=True):
            vector = nums(np.concatenate([flow.vector[:3], np.degrees(flow.vector[3:])]))
            assert f.get("twist", f.get("delta_m")) == (vector if flow.frame == "body" else vector[:3])
        near = (bps >= leg.t0_s - SAME_INSTANT_S) & (bps <= leg.t1_s + SAME_INSTANT_S)
        assert view["breakpoints_s"] == nums(bps[near])


def test_knots_and_plateaus_are_the_schedules_rounded(two_legs):
    s = two_legs.schedule
    assert knots_json(s.t_s, s.wrench) == [{"t_s": num(t), "wrench": [num(w) for w in s.wrench[:, k]]}
                                          for k, t in enumerate(s.t_s)]
    plateaus = two_legs.eq18_schedule.plateaus
    assert plateaus_json(plateaus) == [{"t0_s": num(p.t0_s), "t1_s": num(p.t1_s), "leg": p.leg_index,
                                        "wrench": [num(w) for w in p.wrench]} for p in plateaus]
    assert plateaus_json(()) == []


def test_plan_json_holds_everything_in_its_order(two_legs):
    data = plan_json(two_legs, "probe", "ab" * 32, extra={"note": 1})
    assert list(data)[:6] == ["mission", "odinc_version", "format_version", "mission_sha256", "description",
                              "restoring"]
    assert written_by("probe") == {"mission": "probe", "odinc_version": __version__,
                                   "format_version": FORMAT_VERSION}
    assert data["mission_sha256"] == "ab" * 32 and data["note"] == 1
    assert data["method"] == "impulse" and "shooting" not in data  # the Eq. 18 schedule
    assert data["legs"] == legs_json(two_legs) and data["lost_dof"] == two_legs.mission.lost_dof
    assert data["plan_duration_s"] == 10.0 and data["knots"] == knots_json(two_legs.schedule.t_s,
                                                                           two_legs.schedule.wrench)
    assert "survey" not in data and "coverage" not in data and data["saturation"].count == 0


def test_the_thrusters_section_names_the_layout_and_streams_the_samples(survey):
    t = thrusters_json(survey)["thrusters"]
    assert t["names"] == NAMES and t["failed"] == ["V2"] and t["allocation"] == "pinv"
    assert (t["rank"], t["null_space_dim"]) == (6, 1) and "motions" in t  # a failed thruster
    assert np.array_equal(np.array(t["thrust_matrix"]), np.array([nums(r) for r in survey.layout.thrust_matrix]))
    assert [p["name"] for p in t["per_thruster"]] == NAMES
    assert math.isclose(t["energy_total_j"], sum(p["energy_j"] for p in t["per_thruster"]), rel_tol=1e-6)
    samples = t["samples"]
    assert all(isinstance(samples[k], JsonNumbers) for k in ("t_s", "knot", "saturated"))
    assert len(samples["thrust_n"]) == len(samples["voltage_v"]) == 8
    assert np.array_equal(samples["voltage_v"][1].values, survey.thrusts.voltage_v[1])
    assert np.array_equal(samples["knot"].values, survey.thrusts.is_knot)
    assert isinstance(thrusters_json(survey)["saturation"], JsonRows)


def test_views_of_a_mission_without_thrusts_refuse():
    c = compile_mission(mission([{"kind": "hold", "duration_s": 1}]))
    for view in (thrusters_json, thruster_summary, layout_line):
        with pytest.raises(ValueError, match="build it with compile_mission"):
            view(dataclasses.replace(c, thrusts=None, thrust_summary=None))


def test_the_layout_line(two_legs, survey):
    assert layout_line(two_legs) == ("8 thrusters (H1, H2, H3, H4, V1, V2, V3, V4), none failed: rank 6, "
                                     "null space 2; allocation pinv")
    assert layout_line(survey).endswith("failed: V2: rank 6, null space 1; allocation pinv")


def test_plan_view_json_gives_each_leg_its_origin(survey):
    view = plan_view_json(survey, "pass")
    assert {leg["origin"] for leg in view["legs"]} == {"top-pass"}
    assert [leg["kind"] for leg in view["legs"]] == [leg.kind for leg in survey.plan.legs]
    assert view["knots"] == survey.schedule.t_s.size and "auto_durations" not in view
    assert view["clearance_min_m"] > 0.0 and view["lost_dof"] == "refuse"


def _view(**extra):
    leg = {"index": 0, "field": "legs[0]", "origin": "translate", "kind": "translate", "t0_s": 0.0,
           "duration_s": 12.5, "label": "surge (legs[0])",
           "start": {"position_m": [0.0, -1e-12, 1.5], "attitude_deg": [0.0, -1e-15, 0.0]},
           "end": {"position_m": [-3.75912, 0.0, 0.132], "attitude_deg": [0.0, -20.04, 359.96]}}
    return {"mission": "pass", "plan_duration_s": 12.5, "duration_s": 14.3, "knots": 6, "legs": [leg], **extra}


def test_the_plan_table():
    """The start, then each leg's row and its end pose; no "-0.0" from a value that
    rounds to zero; the label without its field (the field has its own column)."""
    assert plan_view_text(_view(), "a summary") == (
        "pass: 1 leg, plan 12.5 s (schedule 14.3 s)\n"
        "   #  field    origin     kind           t0_s    dur_s  name\n"
        "      poses: x y z (m) | roll pitch yaw (deg); each leg starts where the last ended\n"
        "      start (   0.000    0.000   1.500) (   0.0    0.0    0.0)\n"
        "   0  legs[0]  translate  translate      0.00    12.50  surge\n"
        "      end   (  -3.759    0.000   0.132) (   0.0  -20.0  360.0)\n"
        "a summary\n")


def test_the_plan_table_cuts_long_labels_at_its_width_and_names_the_fit():
    view = _view(method="shooting", shooting={"leg_ends": [
        {"position_error_m": 2e-7, "attitude_error_deg": 3e-5}, {"position_error_m": 1e-6, "attitude_error_deg": 0.0}]})
    view["legs"][0]["label"] = "a very long label " * 8
    lines = plan_view_text(view, None).splitlines()
    assert lines[1] == "shooting schedule of 6 knots: leg ends within 1.0e-06 m, 3.0e-05 deg"
    row = lines[5]
    assert len(row) == TABLE_WIDTH and row.endswith("…") and row.startswith("   0  legs[0]")


def test_the_thruster_table_is_blocked_to_fit_100_columns():
    """Twelve thrusters of 9-character names: columns of 10, (100 − 12) // 10 = 8 per block,
    so two blocks; every value under its name, every line within 100 columns."""
    names = [f"THRUST{k:03d}" for k in range(12)]
    summary = {"thrusters": {"names": names, "allocation": "bounded", "rank": 6, "null_space_dim": 6,
                             "failed": ["THRUST003"], "peak_thrust_n": [float(k) for k in range(12)],
                             "voltage_margin_v": [0.5] * 12, "energy_j": [10.0 * k for k in range(12)],
                             "energy_total_j": 660.0}}
    lines = thruster_summary_text(summary)
    assert lines[0] == "thrusters (bounded, rank 6, null space 6, failed: THRUST003):"
    heads = [line for line in lines if line.startswith("  thruster")]
    assert [line.split()[1:] for line in heads] == [names[:8], names[8:]]
    assert lines[2] == "  peak N    " + "".join(f"{k:>10.2f}" for k in range(8))
    assert lines[-1] == "  energy in all 660.0 J (actuator-disk proxy)"
    assert max(len(line) for line in lines) <= TABLE_WIDTH


def test_the_compile_summary_of_thrusters(survey):
    summary = thruster_summary(survey)["thrusters"]
    ts = survey.thrust_summary
    assert summary["names"] == NAMES and summary["failed"] == ["V2"]
    assert summary["samples"] == ts.sample_count and summary["saturated_samples"] == ts.saturated_sample_count
    assert summary["peak_thrust_n"] == nums(ts.usage.peak_thrust_n)
