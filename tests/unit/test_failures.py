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

from odinc.compiler.failures.capability import (
    analyse,
    judge_field,
    motion_family,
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

    mission = load_mission("missions/paper/strategy2-top-survey.yaml").mission
    report = analyse(odin(), odin8_layout().with_failed(["H1", "H3"]), plan_mission(mission_record(mission)))
    start, pitched, end = report.poses
    assert start.held and not pitched.held and not end.held
    assert pitched.hold_n[0] == pytest.approx(1.3 * math.sin(math.radians(20.0)), abs=1e-9)
