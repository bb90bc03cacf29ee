"""The motions that remain with failed thrusters (odinc.compiler.failures.capability, issue #27).

Hand derivation for ``odin8`` (docs/thrusters.md): H_i at azimuth a_i = 45°, 135°, 225°,
315° pushes along (−sin a, cos a, 0) with +0.4 N·m of yaw per N, so its column of T is
(−sin a, cos a, 0, 0, 0, 0.4); V_i pushes down with moment 0.4 (sin a, −cos a, 0).

* H1 + H3 failed: H2 = (−1, −1)/√2, H4 = (1, 1)/√2 in (X, Y), both with N = 0.4: the
  horizontal wrenches are {X = Y, N free}; with the verticals (Z, K, M free) S = {X = Y}.
* H2 + H4: H1 = (−1, 1)/√2, H3 = (1, −1)/√2: S = {X = −Y}.
* H1 + H2 (adjacent): H3 = (1, −1)/√2, H4 = (1, 1)/√2: X = (f3 + f4)/√2,
  N = 0.4 (f3 + f4), Y = (f4 − f3)/√2 free, so S = {N = 0.4√2 X}.
* V1 + V3: V2 = (1, 0.2√2, 0.2√2), V4 = (1, −0.2√2, −0.2√2) in (Z, K, M): S = {K = M}.
* V1 + V2 (adjacent): V3 = (1, −0.2√2, 0.2√2), V4 = (1, −0.2√2, −0.2√2):
  Z = f3 + f4, K = −0.2√2 (f3 + f4): S = {K = −0.2√2 Z}.

Each S is the orthogonal complement of the normal n of its constraint; the test compares
odinc's complement with n/|n| (up to sign).
"""

import math

import numpy as np
import pytest
from conftest import PAPER, mission

from odinc.compiler.failures.capability import (
    LEG_SAMPLES,
    analyse,
    constraint_text,
    family_text,
    field_terms,
    hold_need_text,
    judge_field,
    leg_needs,
    leg_times,
    legs_motions,
    motion_family,
    report_json,
    report_lines,
    wrench_span,
)
from odinc.mission.presets import ODIN
from odinc.model.dynamics import VehicleModel
from odinc.model.thrusters import odin8_layout

R2 = math.sqrt(2.0)
HAND = {
    ("H1", "H3"): [1, -1, 0, 0, 0, 0],  # X − Y = 0
    ("H2", "H4"): [1, 1, 0, 0, 0, 0],  # X + Y = 0
    ("H1", "H2"): [0.4 * R2, 0, 0, 0, 0, -1],  # 0.4√2 X − N = 0
    ("H3", "H4"): [0.4 * R2, 0, 0, 0, 0, 1],  # H1, H2 left: N = −0.4√2 X
    ("V1", "V3"): [0, 0, 0, 1, -1, 0],  # K − M = 0
    ("V1", "V2"): [0, 0, 0.2 * R2, 1, 0, 0],  # K + 0.2√2 Z = 0
}


@pytest.mark.parametrize("failed", list(HAND))
def test_span_matches_the_hand_derivation(failed):
    span = wrench_span(odin8_layout().with_failed(failed))
    n = np.array(HAND[failed], float)
    n /= np.linalg.norm(n)
    assert span.rank == 5 and span.complement.shape == (6, 1)
    assert abs(abs(float(span.complement[:, 0] @ n)) - 1.0) < 1e-12
    # and the basis of S is orthogonal to n
    assert np.max(np.abs(span.basis.T @ n)) < 1e-12


@pytest.mark.parametrize("failed", [(a,) for a in odin8_layout().names]
                         + [("H1", "V1"), ("H2", "V4")])
def test_one_failed_thruster_or_one_per_bank_keeps_rank_six(failed):
    """Each bank has four thrusters for three components; any three of them are
    independent (the 3 × 3 minors of the bank's columns are non-zero)."""
    assert wrench_span(odin8_layout().with_failed(failed)).rank == 6


def odin() -> VehicleModel:
    return VehicleModel(**ODIN)


def test_opposite_pair_keeps_the_diagonal_and_heave_and_every_rotation():
    """H1 + H3: (i) for a translation is ν₁ = ν₂ (M isotropic), C(V)V = 0 and
    D₁ = D₂ keep (ii): span{(1, 1, 0), (0, 0, 1)}; rotations need K, M, N only."""
    span = wrench_span(odin8_layout().with_failed(["H1", "H3"]))
    t = motion_family(odin(), span, "translate")
    assert t.subspace.shape == (3, 2) and t.all_decoupling
    d = np.array([1.0, 1.0, 0.0]) / R2
    assert np.linalg.norm(t.subspace @ (t.subspace.T @ d) - d) < 1e-12
    assert np.linalg.norm(t.subspace.T @ np.array([1.0, -1.0, 0.0])) < 1e-12
    r = motion_family(odin(), span, "rotate")
    assert r.subspace.shape == (3, 3) and r.all_decoupling
    assert not judge_field(odin(), span, np.array([1.0, 0, 0, 0, 0, 0])).input  # a surge


def test_adjacent_pair_keeps_sway_but_not_yaw():
    """H1 + H2: S = {N = 0.566 X}: a sway (0, 1, 0) remains; a pure yaw needs N without X."""
    span = wrench_span(odin8_layout().with_failed(["H1", "H2"]))
    assert judge_field(odin(), span, np.array([0, 1.0, 0, 0, 0, 0])).decoupling
    assert not judge_field(odin(), span, np.array([0, 0, 0, 0, 0, 1.0])).input
    r = motion_family(odin(), span, "rotate")
    assert r.subspace.shape == (3, 2)
    assert np.linalg.norm(r.subspace.T @ np.array([0.0, 0.0, 1.0])) < 1e-12


def test_vertical_opposite_pair_tilt_axis_from_inertia_and_drag():
    """V1 + V3, S = {K = M}. A rotation about ω = (a, b, c): (i) J₁a = J₂b; (ii)
    (J₃ − J₂) b c + D₄|a|a = (J₁ − J₃) c a + D₅|b|b (ω × Jω and the drag, K and M rows).
    With b = (J₁/J₂) a and a > 0: c = D₄ a (b²/a² − 1) / ((J₃ − J₂) b/a − (J₁ − J₃)),
    the only tilted axis; about a horizontal axis (c = 0) no rotation remains since
    J₁ ≠ J₂ while D₄ = D₅."""
    model = odin()
    span = wrench_span(odin8_layout().with_failed(["V1", "V3"]))
    j1, j2, j3 = model.rotational_inertia_kg_m2
    d4 = float(model.drag[3])
    ratio = j1 / j2
    c = d4 * (ratio**2 - 1.0) / ((j3 - j2) * ratio - (j1 - j3))
    axis = np.array([1.0, ratio, c])
    axis /= np.linalg.norm(axis)
    v = np.concatenate([np.zeros(3), axis])
    assert judge_field(model, span, v).forward
    assert not judge_field(model, span, -v).forward  # drag: not backwards
    r = motion_family(model, span, "rotate")
    found = [r.directions[:, k] for k in range(r.directions.shape[1])]
    assert min(np.linalg.norm(f - axis) for f in found) < 1e-9
    horizontal = np.array([1.0, 1.0, 0.0]) / R2
    assert not judge_field(model, span, np.concatenate([np.zeros(3), horizontal])).forward


def test_pitched_pose_cannot_be_held_with_an_opposite_horizontal_pair():
    """At pitch θ the buoyancy excess (W − B) Rᵀe_z = (W − B)(−sin θ, 0, cos θ) needs a
    hold X = (W − B) sin θ = −1.3 · sin(−20°) = 0.445 N with Y = 0: not X = Y."""
    from odinc.compiler.build import mission_record
    from odinc.compiler.plan.planner import plan_mission
    from odinc.mission.load import load_mission

    mission = load_mission(PAPER / "strategy2-top-survey.yaml").mission
    report = analyse(odin(), odin8_layout().with_failed(["H1", "H3"]), plan_mission(mission_record(mission)))
    start, pitched, end = report.poses
    assert start.held and not pitched.held and not end.held
    assert pitched.hold_n[0] == pytest.approx(1.3 * math.sin(math.radians(20.0)), abs=1e-9)


# --------------------------------------------------------------------------------------
# The terms of Eq. 15 on a constant twist, the span's membership test, the text blocks
# --------------------------------------------------------------------------------------


def test_field_terms_are_the_closed_forms():
    """G V = (M ν, J ω); C(V)V = (ω × Mν, ω × Jω + ν × Mν), whose rotation rows for a
    diagonal J are ((J₃ − J₂)ω₂ω₃, (J₁ − J₃)ω₃ω₁, (J₂ − J₁)ω₁ω₂) plus ν × Mν = 0 for an
    isotropic M (ODIN); D(V)V = D_k |v_k| v_k, odd in each component."""
    model = odin()
    v = np.array([0.3, -0.2, 0.1, 0.5, -0.4, 0.7])
    m = np.asarray(model.translational_mass_kg, float)
    j1, j2, j3 = model.rotational_inertia_kg_m2
    nu, (w1, w2, w3) = v[:3], v[3:]
    gv, cv, dv = field_terms(model, v)
    np.testing.assert_allclose(gv, np.concatenate([m * nu, np.multiply(model.rotational_inertia_kg_m2, v[3:])]),
                               rtol=1e-15)
    np.testing.assert_allclose(cv[:3], np.cross(v[3:], m * nu), rtol=1e-15)
    np.testing.assert_allclose(cv[3:], [(j3 - j2) * w2 * w3, (j1 - j3) * w3 * w1, (j2 - j1) * w1 * w2],
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(dv, np.asarray(model.drag, float) * np.abs(v) * v, rtol=1e-15)
    assert np.all(np.sign(dv) == np.sign(v))


def test_contains_and_outside_at_the_stated_tolerance():
    """H1 + H3, S = {X = Y}, n = (1, −1, 0, 0, 0, 0)/√2: a wrench (X, Y) is off S by
    (X − Y)/2 in each of X and Y; 1e-6 N per component is the tolerance."""
    span = wrench_span(odin8_layout().with_failed(["H1", "H3"]))
    wrench = np.array([[10.0, 10.0, 1, 2, 3, 4], [10.0, 10.0 + 1.9e-6, 0, 0, 0, 0],
                       [10.0, 10.0 + 2.1e-6, 0, 0, 0, 0], [4.0, 0, 0, 0, 0, 0]]).T
    np.testing.assert_array_equal(span.contains(wrench), [True, True, False, False])
    np.testing.assert_allclose(span.outside(wrench)[:, 3], [2.0, -2.0, 0, 0, 0, 0], atol=1e-12)
    assert span.contains(np.array([5.0, 5.0, 0, 0, 0, 9.0])).tolist() == [True]  # one (6,) wrench


def test_every_thruster_failed_leaves_no_wrench_and_no_motion():
    layout = odin8_layout()
    span = wrench_span(layout.with_failed(layout.names))
    assert span.rank == 0 and span.basis.shape == (6, 0) and span.failed == layout.names
    np.testing.assert_array_equal(span.complement, np.eye(6))
    assert span.constraints == ("X = 0", "Y = 0", "Z = 0", "K = 0", "M = 0", "N = 0")
    assert span.lost == ("X", "Y", "Z", "K", "M", "N")
    for kind, what in (("translate", "directions"), ("rotate", "axes")):
        family = motion_family(odin(), span, kind)
        assert family.subspace.shape == (3, 0) and not family.all_forward
        assert family_text(family) == f"{kind}: none (no body {what} with G V in the span)"


def test_the_texts_of_a_family_a_constraint_and_a_hold():
    """H1 + H3: the translations span{(1, 1, 0)/√2, e_z} (module docstring); V1 + V3: four
    rotation axes (±yaw and the two tilted ones of the test above) and "..." past four."""
    model = odin()
    span = wrench_span(odin8_layout().with_failed(["H1", "H3"]))
    assert family_text(motion_family(model, span, "translate")) == (
        "translate: body directions in span{(0.707, 0.707, 0), (0, 0, 1)}; all decoupling with drag "
        "and Coriolis")
    assert family_text(motion_family(model, span, "rotate")) == (
        "rotate: every body axis; all decoupling with drag and Coriolis")
    tilt = motion_family(model, wrench_span(odin8_layout().with_failed(["V1", "V3"])), "rotate")
    assert family_text(tilt).startswith(
        "rotate: body axes in span{(0.696, 0.718, 0), (0, 0, 1)}; with drag and Coriolis only 4 axes: "
        "(0, 0, 1), (0, 0, -1), ")
    assert not family_text(tilt).endswith("...")
    assert constraint_text(["X = 1.77 N", "K = M", "Z = 0"]) == "X = 1.77·N, K = M, Z = 0"
    assert hold_need_text(span, np.array([0.4446, -0.0, 1.2, 0.0, -2.9, 0.0])) == "needs X = 0.445 N, Y = 0 N"


def _pitched_hold_then_surge(**top):
    """A 5 s hold then a 1 m surge, from a −20° pitch, with H1 and H3 failed."""
    return mission([{"kind": "hold", "duration_s": 5},
                    {"kind": "translate", "name": "surge", "delta_m": [1, 0, 0], "duration_s": "auto"}],
                   start={"position_m": [0, 0, 1], "attitude_deg": [0, -20, 0]},
                   thrusters={"preset": "odin8", "failed": ["H1", "H3"]}, **top)


def test_a_pitched_hold_fails_on_its_restoring_wrench_alone_and_a_surge_on_its_own():
    """At pitch θ = −20° the hold wrench has X = −1.3 N · sin θ = 0.4446 N and Y = 0,
    off S = {X = Y} by X/2 = 0.2223 N in X and Y: the hold leg is unflyable only because
    of the restoring compensation, the surge because of its own X; with ``restoring:
    ignore`` the hold is flyable and nothing needs holding. The ``auto`` surge is judged
    at its least duration (legs_motions)."""
    from odinc.compiler.build import mission_record, vehicle_model

    m = _pitched_hold_then_surge()
    report = legs_motions(mission_record(m), vehicle_model(m), odin8_layout().with_failed(["H1", "H3"]))
    hold, surge = report.legs
    assert (hold.flyable, hold.restoring_only) == (False, True)
    np.testing.assert_allclose(hold.outside_n[:2], 0.5 * 1.3 * math.sin(math.radians(20.0)), atol=1e-9)
    assert (surge.flyable, surge.restoring_only) == (False, False)
    assert [p.held for p in report.poses] == [False] * 3 and report.restoring
    assert [p.where for p in report.poses] == ["start", "end of hold (legs[0])", "end of surge (legs[1])"]
    lines = report_lines(report)
    assert lines[0] == ("motions with H1, H3 failed: rank 5 of 6 (singular values below 1e-09 of "
                        "the largest are zero)")
    assert "  legs: 0 of 2 flyable as planned" in lines
    assert "    hold (legs[0]): the restoring compensation along it leaves the span (X 0.222, Y 0.222)" in lines
    assert ("    start (0.000, 0.000, 1.000) m, (0.0, -20.0, 0.0) deg: needs X = 0.445 N, Y = 0 N"
            in lines)
    ignore = _pitched_hold_then_surge(restoring="ignore")
    quiet = legs_motions(mission_record(ignore), vehicle_model(ignore), odin8_layout().with_failed(["H1", "H3"]))
    assert quiet.legs[0].flyable and not quiet.legs[1].flyable and not quiet.restoring
    assert report_lines(quiet)[-1] == "  poses: 3 planned, restoring: ignore (nothing to hold)"
    data = report_json(quiet)
    assert [p["held"] for p in data["poses"]] == [True] * 3  # nothing to hold
    assert [leg["field"] for leg in data["legs"]] == ["legs[0]", "legs[1]"]
    assert data["constraints"] == ["X = Y"] and data["lost"] == ["X", "Y"] and data["rank"] == 5


def test_a_leg_is_judged_on_an_even_grid_and_at_its_flows_ends():
    """leg_times: LEG_SAMPLES even times from t0 to t1 and every flow boundary, sorted and
    distinct; an empty plan has no legs or poses to judge."""
    from odinc.compiler.build import mission_record
    from odinc.compiler.plan.planner import plan_mission

    m = mission([{"kind": "hold", "duration_s": 2},
                 {"kind": "parallel", "legs": [
                     {"kind": "translate", "delta_m": [0, 0, 1], "duration_s": 3},
                     {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 1.3}]}])
    leg = plan_mission(mission_record(m)).legs[1]
    t = leg_times(leg)
    ends = {x for f in leg.flows for x in (f.t0_s, f.t1_s)}
    assert 3.3 in {round(x, 12) for x in ends}  # the rotation ends inside the leg
    assert ends <= set(t.tolist()) and set(np.linspace(leg.t0_s, leg.t1_s, LEG_SAMPLES)) <= set(t.tolist())
    assert np.all(np.diff(t) > 0) and t[0] == leg.t0_s and t[-1] == leg.t1_s
    span = wrench_span(odin8_layout())
    assert leg_needs(odin(), span, []) == []
