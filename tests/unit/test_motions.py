"""odinc.compiler.failures.motions: the rotation axes that remain with failed thrusters, the
angles that turn a translation into the span, and rotations split into turns about
remaining axes (the geometry of ``lost_dof: replan``).

The spans are those of tests/unit/test_capability.py's hand derivation for ``odin8``:
H1 + H3 failed leaves S = {X = Y}, H1 + H2 S = {N = 0.4√2 X}, V1 + V3 S = {K = M}.
"""

import math

import numpy as np
import pytest

from odinc.compiler.failures.capability import judge_field, motion_family, wrench_span
from odinc.compiler.failures.motions import (
    angles,
    axes,
    axis_rotation,
    decompositions,
    forward_angle,
    translation_normals,
)
from odinc.mission.presets import ODIN
from odinc.model.dynamics import VehicleModel
from odinc.model.thrusters import odin8_layout

MODEL = VehicleModel(**ODIN)
E = np.eye(3)


def _span(*failed):
    return wrench_span(odin8_layout().with_failed(failed))


def _axes(*failed):
    span = _span(*failed)
    return span, axes(MODEL, span, motion_family(MODEL, span, "rotate"))


def _parallel(a, b) -> bool:
    return abs(abs(float(a @ b)) - 1.0) < 1e-12


def test_axis_rotation_is_right_handed():
    """A quarter turn about z takes x to y; about x, y to z."""
    np.testing.assert_allclose(axis_rotation(E[2], math.pi / 2) @ E[0], E[1], atol=1e-15)
    np.testing.assert_allclose(axis_rotation(E[0], math.pi / 2) @ E[1], E[2], atol=1e-15)


def test_remaining_axes_body_z_x_y_first_then_the_isolated_ones():
    """Every axis remains with all thrusters and with H1 + H3 (K, M, N free); with H1 + H2
    a pure yaw needs N without X, so x and y only; with V1 + V3 no roll or pitch alone
    (J₁ ≠ J₂, capability's docstring) but yaw and the two tilted axes (a, b, c) and
    (−a, −b, c) the scan found, each flyable forwards."""
    for failed in ((), ("H1", "H3")):
        found = _axes(*failed)[1]
        assert len(found) == 3 and all(np.array_equal(a, e) for a, e in zip(found, E[[2, 0, 1]]))
    found = _axes("H1", "H2")[1]
    assert len(found) == 2 and np.array_equal(found[0], E[0]) and np.array_equal(found[1], E[1])
    span, (yaw, tilt, mirror) = _axes("V1", "V3")
    assert np.array_equal(yaw, E[2])
    np.testing.assert_allclose(mirror, tilt * [-1, -1, 1], atol=1e-9)
    assert 0.1 < tilt[2] < 0.3 and not _parallel(tilt, mirror)
    for a in (tilt, mirror):
        assert np.linalg.norm(a) == pytest.approx(1.0, abs=1e-12)
        assert judge_field(MODEL, span, np.concatenate([np.zeros(3), a])).forward


def test_an_angle_is_kept_or_flown_the_long_way_round():
    """Yaw with all thrusters: as asked. The V1 + V3 tilted axis is flyable forwards only
    (its drag term does not reverse): −0.5 rad is flown as 2π − 0.5 rad about it; a
    horizontal axis (1, 1, 0)/√2 not at all."""
    assert forward_angle(MODEL, _span(), E[2], -0.5) == -0.5
    span, (_, tilt, _) = _axes("V1", "V3")
    assert forward_angle(MODEL, span, tilt, 0.5) == 0.5
    assert forward_angle(MODEL, span, tilt, -0.5) == pytest.approx(2 * math.pi - 0.5, abs=1e-15)
    assert forward_angle(MODEL, span, np.array([1.0, 1.0, 0.0]) / math.sqrt(2), 0.5) is None


def test_translation_normals():
    """Condition (i) for a translation, Bᵀ(Mν, 0) = 0 with M isotropic: nothing with all
    thrusters; ν ⟂ (1, −1, 0)/√2 with H1 + H3 (X = Y); ν ⟂ e_x with H1 + H2 (a surge needs
    a yaw moment with it); with H4 the only horizontal thruster, ν ⟂ e_x and e_y: its force
    comes with a yaw moment, so only a heave remains."""
    assert translation_normals(MODEL, _span()).shape == (3, 0)
    n = translation_normals(MODEL, _span("H1", "H2", "H3"))
    assert n.shape == (3, 2)
    np.testing.assert_allclose(n @ n.T, np.diag([1.0, 1.0, 0.0]), atol=1e-12)
    for failed, normal in ((("H1", "H3"), [1.0, -1.0, 0.0]), (("H1", "H2"), [1.0, 0.0, 0.0])):
        n = translation_normals(MODEL, _span(*failed))
        assert n.shape == (3, 1)
        assert _parallel(n[:, 0], np.array(normal) / np.linalg.norm(normal))


def test_angles_that_turn_translations_into_the_span():
    """H1 + H3, n = (1, −1, 0)/√2, turning by ψ about z. A body delta (1, 0, 0) becomes
    Rot(z, ψ)ᵀ(1, 0, 0) = (cos ψ, −sin ψ, 0): n· = 0 at tan ψ = −1, ψ = −45° or 135°. An
    earth delta (0, 1, 0) from R₀ = I becomes (sin ψ, cos ψ, 0): ψ = 45° or −135°; from
    R₀ = Rot(z, 45°) it is R₀ᵀ(0, 1, 0) = (1, 1, 0)/√2 in the body, turned to
    (cos ψ + sin ψ, cos ψ − sin ψ, 0)/√2: n· = 0 at sin ψ = 0, ψ = 0 or 180°. Both
    deltas together have no common root."""
    n = translation_normals(MODEL, _span("H1", "H3"))
    x, y = E[0], E[1]
    turned = axis_rotation(E[2], math.pi / 4)
    cases = [([x], [], np.eye(3), [-45.0, 135.0]), ([], [y], np.eye(3), [45.0, -135.0]),
             ([], [y], turned, [0.0, 180.0]), ([x], [y], np.eye(3), [])]
    for body, earth, rotation, expected in cases:
        got = angles(n, E[2], body, earth, rotation)
        np.testing.assert_allclose(np.abs(np.degrees(got)) if expected[:1] == [0.0] else np.degrees(got),
                                   expected, atol=1e-9)
    assert angles(n, E[2], [np.zeros(3)], [], np.eye(3)) == []  # nothing to turn
    assert angles(np.zeros((3, 0)), E[2], [x], [], np.eye(3)) == []  # every translation flies


def test_rotations_split_into_turns_about_remaining_axes():
    """No turn for the identity; a yaw with all thrusters about its own axis; a 30° roll
    with V1 + V3 (no roll axis remains) as turns u–w–u about the remaining axes, each
    composing to the roll and each angle flyable forwards."""
    assert decompositions(MODEL, _span(), [], np.eye(3)) == [[]]
    span, remaining = _axes()
    (own, angle), = decompositions(MODEL, span, remaining, axis_rotation(E[2], 0.7))[0]
    np.testing.assert_allclose(own, E[2], atol=1e-12)
    assert angle == pytest.approx(0.7, abs=1e-12)
    span, remaining = _axes("V1", "V3")
    roll = axis_rotation(E[0], math.radians(30.0))
    found = decompositions(MODEL, span, remaining, roll)
    assert len(found) >= 2
    for parts in found:
        assert len(parts) == 3 and not _parallel(parts[0][0], E[0])
        product = np.eye(3)
        for axis, a in parts:
            assert any(axis is r for r in remaining)
            assert forward_angle(MODEL, span, axis, a) == a
            product = product @ axis_rotation(axis, a)
        np.testing.assert_allclose(product, roll, atol=1e-9)
