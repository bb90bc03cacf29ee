"""Bulb geometry, surface sampling and clearance (odinc/model/bulb.py; the camera coverage is
tested in test_camera.py).

Reference values are closed forms derived in each test's docstring, or independent
oracles written here without the module's formulas (dense boundary grids, brute-force
marching along sight lines).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.model.bulb import (
    BULB_PRESETS,
    ODIN_RADIUS_M,
    Bulb,
    clearance,
    full_scale_bulb,
    pool_scale_bulb,
    sample_surface,
)
from odinc.model.camera import Camera, coverage
from odinc.model.kinematics import rotation_from_euler

M = 1.0
MM = 1e-3 * M
UM = 1e-6 * M
M2 = 1.0
DEG = np.pi / 180.0


def _bulb(radius=0.5, length=2.0, nose=(1.0, -2.0, 3.0), heading=0.7) -> Bulb:
    return Bulb(radius_m=radius, length_m=length, nose_m=nose, heading_rad=heading)


def _frame(bulb: Bulb):
    """Axis, earth up and the horizontal side vector, built here from the heading."""
    axis = np.array([np.cos(bulb.heading_rad), np.sin(bulb.heading_rad), 0.0])
    up = np.array([0.0, 0.0, -1.0])
    side = np.cross(axis, up)
    return axis, up, side


def _at(bulb: Bulb, a, rho, phi=0.0):
    """Earth points at axial a, radial ρ, azimuth φ (from up towards side): (3, N)."""
    axis, up, side = _frame(bulb)
    a, rho, phi = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, float)) for v in (a, rho, phi)))
    radial = np.cos(phi) * up[:, None] + np.sin(phi) * side[:, None]
    return bulb.nose_m[:, None] + a * axis[:, None] + rho * radial


bulbs = st.builds(
    _bulb,
    radius=st.floats(0.2, 1.0),
    length=st.floats(0.0, 2.0),
    nose=st.tuples(*(st.floats(-3.0, 3.0),) * 3),
    heading=st.floats(-np.pi, np.pi),
)


# --- the solid ----------------------------------------------------------------------


def test_axis_ahead_of_nose():
    """On the axis ahead of the nose centre, at axial a ≥ r: d = a − r (sphere)."""
    b = _bulb()
    a = np.linspace(0.5, 7.0, 40)
    np.testing.assert_allclose(b.signed_distance_m(_at(b, a, 0.0)), a - 0.5, atol=UM)


def test_beside_cylinder():
    """Beside the cylinder (−L < a < 0) at radius ρ: d = ρ − r, inside and out."""
    b = _bulb(radius=0.5, length=2.0)
    a = np.linspace(-1.9, -0.1, 7)[:, None]
    rho = np.array([0.45, 0.6, 1.0, 3.0])[None, :]
    d = b.signed_distance_m(_at(b, (a + 0 * rho).ravel(), (rho + 0 * a).ravel(), 0.4))
    # Inside, the side is nearer than the disk (a + L ≥ 0.1 > r − ρ = 0.05) here.
    np.testing.assert_allclose(d, (rho - 0.5 + 0 * a).ravel(), atol=UM)


def test_inside_is_negative_with_the_nearest_face():
    """Inside, d = −min(distance to each face).

    Nose centre: −min(r, L). On the axis at a ∈ (−L, 0): −min(r, a + L). In the nose at
    a ∈ (0, r) on the axis: −min(r − a, a + L).
    """
    long = _bulb(radius=0.5, length=2.0)
    short = _bulb(radius=0.5, length=0.2)
    assert long.signed_distance_m(long.nose_m) == pytest.approx(-0.5, abs=UM)
    assert short.signed_distance_m(short.nose_m) == pytest.approx(-0.2, abs=UM)
    a = np.array([-1.9, -1.0, -0.3, 0.1, 0.4])
    for b in (long, short):
        a_in = a[a > -b.length_m]
        expected = np.where(
            a_in < 0.0,
            -np.minimum(0.5, a_in + b.length_m),
            -np.minimum(0.5 - a_in, a_in + b.length_m),
        )
        d = b.signed_distance_m(_at(b, a_in, 0.0))
        assert np.all(d < 0.0)
        np.testing.assert_allclose(d, expected, atol=UM)


def test_behind_the_junction():
    """Aft of the junction plane (a < −L): d = −L − a within the radius, the rim beyond.

    Beyond the radius the nearest point is the rim circle: d = hypot(a + L, ρ − r).
    """
    b = _bulb(radius=0.5, length=2.0)
    a = np.array([-2.5, -3.0, -4.0])
    np.testing.assert_allclose(b.signed_distance_m(_at(b, a, 0.3, 1.0)), -2.0 - a, atol=UM)
    np.testing.assert_allclose(
        b.signed_distance_m(_at(b, a, 1.5, -2.0)), np.hypot(a + 2.0, 1.0), atol=UM
    )


def test_scalar_point_returns_scalar():
    """A (3,) point gives a 0-d distance and (3,) closest point and normal."""
    b = _bulb()
    p = _at(b, 2.0, 0.0)[:, 0]
    assert np.shape(b.signed_distance_m(p)) == ()
    np.testing.assert_allclose(b.closest_point(p), _at(b, 0.5, 0.0)[:, 0], atol=UM)
    np.testing.assert_allclose(b.outward_normal(p), _frame(b)[0], atol=1e-12)


def _dense_boundary(bulb: Bulb, step_m: float) -> np.ndarray:
    """Grid on the whole boundary (hemisphere, side, junction disk), gaps ≤ step_m.

    Neighbouring grid points are at most step_m apart along both grid directions, so every
    boundary point lies within step_m of a grid point (half the cell diagonal ≤ step_m).
    """
    r, length = bulb.radius_m, bulb.length_m
    n_phi = int(np.ceil(2 * np.pi * r / step_m))
    phi = np.linspace(0, 2 * np.pi, n_phi, endpoint=False)
    beta = np.linspace(0, np.pi / 2, int(np.ceil(np.pi * r / 2 / step_m)) + 1)
    bb, pp = np.meshgrid(beta, phi)
    nose = _at(bulb, r * np.cos(bb).ravel(), r * np.sin(bb).ravel(), pp.ravel())
    aa, pp = np.meshgrid(np.linspace(-length, 0, int(np.ceil(length / step_m)) + 1), phi)
    side = _at(bulb, aa.ravel(), r, pp.ravel())
    rr, pp = np.meshgrid(np.linspace(0, r, int(np.ceil(r / step_m)) + 1), phi)
    disk = _at(bulb, -length, rr.ravel(), pp.ravel())
    return np.concatenate([nose, side, disk], axis=1)


@settings(max_examples=60, deadline=None)
@given(
    bulb=bulbs, offsets=st.lists(st.tuples(*(st.floats(-1.0, 1.0),) * 3), min_size=1, max_size=8)
)
def test_distance_matches_dense_boundary(bulb, offsets):
    """|d| equals the distance to a dense boundary grid within the grid's resolution h.

    The grid lies on the boundary, so min_j |p − g_j| ≥ |d|; every boundary point is within
    h of the grid, so min_j |p − g_j| ≤ |d| + h. The sign is checked against the defining
    inequalities of the solid, and the closest point must lie on the boundary at |d|.
    """
    h = 0.02 * M
    span = 1.5 * (bulb.length_m + 2 * bulb.radius_m)
    axis, _, _ = _frame(bulb)
    p = bulb.nose_m[:, None] - 0.5 * bulb.length_m * axis[:, None] + span * np.array(offsets).T
    grid = _dense_boundary(bulb, h)
    nearest = np.sqrt(((p[:, :, None] - grid[:, None, :]) ** 2).sum(axis=0)).min(axis=1)
    d = bulb.signed_distance_m(p)
    assert np.all(np.abs(d) <= nearest + UM)
    assert np.all(nearest <= np.abs(d) + h)

    rel = p - bulb.nose_m[:, None]
    a = axis @ rel
    rho = np.linalg.norm(rel - np.outer(axis, a), axis=0)
    inside = ((a >= -bulb.length_m) & (a <= 0) & (rho < bulb.radius_m)) | (
        (a > 0) & (np.linalg.norm(rel, axis=0) < bulb.radius_m)
    )
    clear = np.abs(d) > UM
    assert np.array_equal((d < 0)[clear], inside[clear])

    cp = bulb.closest_point(p)
    np.testing.assert_allclose(bulb.signed_distance_m(cp), 0.0, atol=UM)
    np.testing.assert_allclose(np.linalg.norm(p - cp, axis=0), np.abs(d), atol=UM)
    n = bulb.outward_normal(p)
    np.testing.assert_allclose(np.linalg.norm(n, axis=0), 1.0, atol=1e-12)
    far = np.abs(d) > MM
    np.testing.assert_allclose((p - cp)[:, far], (n * d)[:, far], atol=UM)


def test_invalid_bulbs_are_rejected():
    with pytest.raises(ValueError, match="radius_m"):
        _bulb(radius=0.0)
    with pytest.raises(ValueError, match="length_m"):
        _bulb(length=-1.0)
    with pytest.raises(ValueError, match="nose_m"):
        _bulb(nose=(0.0, 0.0))
    with pytest.raises(ValueError, match="heading_rad"):
        _bulb(heading=float("nan"))
    with pytest.raises(ValueError):
        _bulb().nose_m[0] = 1.0  # read-only


# --- presets ------------------------------------------------------------------------


def test_presets_geometry():
    """Full scale: r 2.5 m, L 10 m, top 0.5 m below the LWL; pool: r 0.5 m, L 5 m.

    Both point towards −x. The pool bulb's top is at 2.75 − 0.5 = 2.25 m depth, its hull
    junction at x = −4 + 5 = +1 m.
    """
    full, pool = BULB_PRESETS["full_scale"](), BULB_PRESETS["pool_scale"]()
    assert (full.radius_m, full.length_m) == (2.5, 10.0)
    assert (pool.radius_m, pool.length_m) == (0.5, 5.0)
    np.testing.assert_allclose(full.axis, [-1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(pool.axis, [-1.0, 0.0, 0.0], atol=1e-15)
    assert full.signed_distance_m(np.array([1.0, 0.0, 0.5])) == pytest.approx(0.0, abs=UM)
    assert pool.signed_distance_m(np.array([0.5, 0.0, 2.25])) == pytest.approx(0.0, abs=UM)
    # On the axis: 0.5 m aft of the junction plane x = 1 m, then 0.1 m inside it.
    assert pool.signed_distance_m(np.array([1.5, 0.0, 2.75])) == pytest.approx(0.5, abs=UM)
    assert pool.signed_distance_m(np.array([0.9, 0.0, 2.75])) == pytest.approx(-0.1, abs=UM)
    assert isinstance(full_scale_bulb(), Bulb) and isinstance(pool_scale_bulb(), Bulb)


def _strategy_three(n_pass=400, n_arc=400):
    """The paper's Strategy Three idealised (Section 4.3): poses (rotation, position, pass).

    Top pass: x from 0 to −5 m at 1.5 m depth pitched −20°. Arc: surge −0.5 m and back
    (x = −5 − 0.5 sin πs) while heaving 1.5 → 4.0 m (z = 1.5 + 2.5 (1 − cos πs)/2), the
    pitch relaxing from −20° to 0°. The paper's time laws differ; the path is what
    matters for geometry.
    """
    u = np.linspace(0.0, 1.0, n_pass)
    s = np.linspace(0.0, 1.0, n_arc)
    x = np.concatenate([-5.0 * u, -5.0 - 0.5 * np.sin(np.pi * s)])
    z = np.concatenate([np.full(n_pass, 1.5), 1.5 + 1.25 * (1.0 - np.cos(np.pi * s))])
    pitch = np.concatenate([np.full(n_pass, -20 * DEG), -20 * DEG * (1.0 - s)])
    position = np.array([x, np.zeros_like(x), z])
    attitude = np.array([np.zeros_like(x), pitch, np.zeros_like(x)])
    in_pass = np.arange(x.size) < n_pass
    return rotation_from_euler(attitude), position, in_pass


def test_pool_placement_makes_the_paper_strategies_meaningful():
    """With the pool preset, Strategy Three stays clear and sees the top and the front.

    Clearance closed form: the top pass at 1.5 m depth over the top at 2.25 m, and the
    end of the arc at 4.0 m under the bottom at 3.25 m, both leave 0.75 − 0.32 = 0.43 m;
    the arc is further from the nose than that. The top pass must see the whole top of
    the cylinder (normals within 25° of up) except the last 0.1 m before the nose, where
    the lowest ray of the view (20° + 22.5° below the horizon, from the camera at
    x = −4.70 m, 0.64 m above the top) meets the top just at the join, x = −4.0 m; the
    arc sees the front of the nose (normals within 25° of the axis), and the two
    together the whole top.
    """
    bulb = pool_scale_bulb()
    rotation, position, in_pass = _strategy_three()
    gap = clearance(bulb, position)
    assert gap.min_m == pytest.approx(0.75 - ODIN_RADIUS_M, abs=UM)
    assert gap.clearance_m[~in_pass].min() >= 0.43 - UM

    samples = sample_surface(bulb, 0.05)
    camera = Camera()
    top = ~samples.on_nose & (samples.normals[2] < -np.cos(25 * DEG))
    front = samples.normals.T @ bulb.axis > np.cos(25 * DEG)
    top_pass = coverage(bulb, camera, samples, rotation[..., in_pass], position[:, in_pass])
    arc = coverage(bulb, camera, samples, rotation[..., ~in_pass], position[:, ~in_pass])
    axial = bulb.axis @ (samples.points_m - bulb.nose_m[:, None])
    assert top_pass.seen[top & (axial < -0.1)].all()
    assert arc.seen[front].all()
    assert (top_pass.seen | arc.seen)[top].all()
    assert not top_pass.seen[samples.normals[2] > 0.5].any()  # the bottom is out of sight


# --- surface sampling ---------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    radius=st.floats(0.05, 3.0),
    # A cylinder shorter than rounding puts its samples on the rim, where the normal is
    # ambiguous: lengths are 0 or at least 1 mm.
    length=st.one_of(st.just(0.0), st.floats(1e-3, 12.0)),
    spacing=st.floats(0.02, 1.0),
    heading=st.floats(-np.pi, np.pi),
)
def test_sampling_weights_and_points(radius, length, spacing, heading):
    """Weights sum to 2πr² + 2πrL (hemisphere alone 2πr²) to 1e-9 relative; samples lie
    on the surface with the outward normal there; no cell exceeds s² (derived in the
    sample_surface docstring: r Δβ s for rings, π s²/4 for the cap, 2πrL/count ≤ s² on
    the cylinder)."""
    bulb = _bulb(radius=radius, length=length, heading=heading)
    if bulb.surface_area_m2 / spacing**2 > 2e5:
        spacing = np.sqrt(bulb.surface_area_m2 / 2e5)
    s = sample_surface(bulb, spacing)
    area = 2 * np.pi * radius**2 + 2 * np.pi * radius * length
    assert s.area_m2.sum() == pytest.approx(area, rel=1e-9)
    assert s.area_m2[s.on_nose].sum() == pytest.approx(2 * np.pi * radius**2, rel=1e-9)
    assert np.all(s.area_m2 > 0.0)
    assert s.area_m2.max() <= spacing**2 * (1 + 1e-9)
    np.testing.assert_allclose(bulb.signed_distance_m(s.points_m), 0.0, atol=UM)
    np.testing.assert_allclose(s.normals, bulb.outward_normal(s.points_m), atol=1e-9)
    axis = _frame(bulb)[0]
    a = axis @ (s.points_m - bulb.nose_m[:, None])
    assert np.all(a[s.on_nose] >= -UM) and np.all(a[~s.on_nose] <= UM)


@settings(max_examples=30, deadline=None)
@given(
    radius=st.floats(0.1, 1.5),
    length=st.floats(0.0, 3.0),
    spacing=st.floats(0.03, 0.5),
    seed=st.integers(0, 2**32 - 1),
)
def test_every_surface_point_has_a_sample_within_the_spacing(radius, length, spacing, seed):
    """Random points of the surveyed surface (hemisphere and side, area-uniform) each have
    a sample within s: each cell is at most s across, so its sample is within half its
    diagonal."""
    bulb = _bulb(radius=radius, length=length)
    s = sample_surface(bulb, spacing)
    rng = np.random.default_rng(seed)
    n = 300
    # Area-uniform on the hemisphere: cos β uniform in [0, 1]; on the side: a uniform.
    on_nose = rng.random(n) < radius / (radius + length)
    beta = np.arccos(rng.random(n))
    a = np.where(on_nose, radius * np.cos(beta), -length * rng.random(n))
    rho = np.where(on_nose, radius * np.sin(beta), radius)
    p = _at(bulb, a, rho, rng.uniform(0, 2 * np.pi, n))
    gap = np.sqrt(((p[:, :, None] - s.points_m[:, None, :]) ** 2).sum(axis=0)).min(axis=1)
    assert gap.max() <= spacing


def test_sampling_rejects_a_spacing_that_would_exhaust_memory():
    with pytest.raises(ValueError, match="spacing_m"):
        sample_surface(full_scale_bulb(), 1e-4)
    with pytest.raises(ValueError, match="spacing_m"):
        sample_surface(full_scale_bulb(), 0.0)


# --- clearance ----------------------------------------------------------------------


def test_clearance_closed_form():
    """A vehicle of radius R centred on the axis at distance D ahead of the nose centre
    clears by D − r − R; above the cylinder at height h over the axis by h − r − R.
    The minimum and its first index follow."""
    bulb = pool_scale_bulb()
    axis, up, _ = _frame(bulb)
    ahead = bulb.nose_m[:, None] + np.outer(axis, [2.0, 1.2, 3.0])
    above = bulb.nose_m[:, None] - 2.0 * axis[:, None] + np.outer(up, [1.0, 0.9])
    gap = clearance(bulb, np.concatenate([ahead, above], axis=1), vehicle_radius_m=0.32)
    expected = np.array([2.0, 1.2, 3.0, 1.0, 0.9]) - 0.5 - 0.32
    np.testing.assert_allclose(gap.clearance_m, expected, atol=UM)
    assert gap.min_m == pytest.approx(0.9 - 0.82, abs=UM)
    assert gap.argmin == 4
    default = clearance(bulb, ahead)
    np.testing.assert_allclose(default.clearance_m, expected[:3] - ODIN_RADIUS_M + 0.32, atol=UM)
    inside = clearance(bulb, bulb.nose_m[:, None], vehicle_radius_m=0.0)
    assert inside.min_m == pytest.approx(-0.5, abs=UM)
    with pytest.raises(ValueError, match="position_m"):
        clearance(bulb, np.zeros((3, 0)))


def test_the_least_sample_spacing_suggested_is_accepted():
    """The refusal of a too fine sample_spacing_m suggested the least spacing rounded to
    nearest: 0.00929 m, itself refused (found by an attack). It is rounded up: 0.0093 m,
    which loads."""
    from odinc.errors import MissionError
    from odinc.mission.load import parse_mission_text

    text = ("odinc: 1\nvehicle: odin\nbulb: {{preset: pool_scale, sample_spacing_m: {}}}\n"
            "legs:\n  - {{kind: hold, duration_s: 5}}\n")
    with pytest.raises(MissionError) as info:
        parse_mission_text(text.format(0.00929).encode(), "m.yaml", "m")
    (problem,) = info.value.problems
    suggested = problem.message.rsplit("use sample_spacing_m >= ", 1)[1].split()[0]
    assert suggested == "0.0093"
    assert parse_mission_text(text.format(suggested).encode(), "m.yaml", "m").mission.bulb
