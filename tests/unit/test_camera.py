"""odinc.model.camera: the survey camera and its coverage of a bulb's surface samples.

Reference values are closed forms derived in each test's docstring (the visible cap of a
sphere, the band of a cylinder, the frustum's angles), or independent oracles written here
without the module's formulas (brute-force marching along sight lines), and invariances
(the chunking of the poses, where on the vehicle the optical centre is).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from odinc.model import camera as camera_module
from odinc.model.bulb import ODIN_RADIUS_M, Bulb, pool_scale_bulb, sample_surface
from odinc.model.camera import Camera, Coverage, coverage
from odinc.model.kinematics import rotation_from_euler

DEG = np.pi / 180.0
UNIT = 1.0  # direction vectors are dimensionless


def _axis(bulb: Bulb) -> np.ndarray:
    """The bulb's axis (nose direction), built here from the heading."""
    return np.array([np.cos(bulb.heading_rad), np.sin(bulb.heading_rad), 0.0])


#: Bulbs of radius 0.2–1 m and cylinders up to 2 m, anywhere within 3 m, any heading.
bulbs = st.builds(Bulb, radius_m=st.floats(0.2, 1.0), length_m=st.floats(0.0, 2.0),
                  nose_m=st.tuples(*(st.floats(-3.0, 3.0),) * 3),
                  heading_rad=st.floats(-np.pi, np.pi))


# --- the camera ---------------------------------------------------------------------------


def test_camera_image_axes():
    """Forward camera: image up = body −z, right = body y; looking down: up = body x."""
    cam = Camera()
    np.testing.assert_allclose(cam.position_body_m, [ODIN_RADIUS_M, 0.0, 0.0])
    np.testing.assert_allclose(cam.up_body, [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(cam.right_body, [0.0, 1.0, 0.0], atol=1e-15)
    down = Camera(direction_body=(0.0, 0.0, 2.0))
    np.testing.assert_allclose(down.direction_body, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(down.up_body, [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(down.right_body, [0.0, 1.0, 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="fov_rad"):
        Camera(fov_rad=(np.pi, 1.0))
    with pytest.raises(ValueError, match="range_m"):
        Camera(range_m=(2.0, 1.0))
    with pytest.raises(ValueError, match="direction_body"):
        Camera(direction_body=(0.0, 0.0, 0.0))


def test_looking_up_the_image_up_is_the_bow_and_right_is_port():
    """Along body −z, −z made orthogonal to the axis vanishes: up is body x, and right =
    direction × up = (0, 0, −1) × (1, 0, 0) = (0, −1, 0)."""
    up = Camera(direction_body=(0.0, 0.0, -1.0))
    np.testing.assert_allclose(up.up_body, [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(up.right_body, [0.0, -1.0, 0.0], atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(st.tuples(*(st.floats(-1.0, 1.0),) * 3))
def test_the_image_axes_are_an_orthonormal_frame_with_up_towards_the_surface(direction):
    """For any optical axis d off the vertical: up is unit, ⟂ d, with a component along
    body −z (it is −z made orthogonal to d), and right = d × up is unit too."""
    d = np.array(direction)
    assume(np.linalg.norm(d) > 1e-3 and np.linalg.norm(d[:2]) > 1e-3 * np.linalg.norm(d))
    cam = Camera(direction_body=d)
    up, right = cam.up_body, cam.right_body
    assert abs(np.linalg.norm(up) - 1.0) < 1e-12 * UNIT
    assert abs(up @ cam.direction_body) < 1e-12 * UNIT
    assert up[2] < 0.0
    np.testing.assert_allclose(right, np.cross(cam.direction_body, up), atol=1e-15)
    assert abs(np.linalg.norm(right) - 1.0) < 1e-12 * UNIT


@pytest.mark.parametrize("kwargs, message", [
    ({"fov_rad": (0.0, 0.5)}, r"fov_rad: each full angle must lie in \(0, π\) rad"),
    ({"fov_rad": (0.5, 0.5, 0.5)}, "fov_rad"),
    ({"range_m": (-0.1, 1.0)}, r"range_m: need 0 <= min < max, got min -0.1, max 1.0"),
    ({"range_m": (1.0, 1.0)}, r"range_m: need 0 <= min < max"),
    ({"position_body_m": (0.3, np.nan, 0.0)}, "position_body_m"),
    ({"direction_body": (1e-12, 0.0, 0.0)}, "direction_body must be a nonzero vector"),
])
def test_a_bad_camera_is_refused_with_what_is_wrong(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Camera(**kwargs)


# --- coverage -----------------------------------------------------------------------------

NOSE_R = 0.5
NOSE_D = 2.0


def _nose_on(yaw=0.0, pitch=0.0, camera=None, spacing=0.005):
    """A camera at distance D = 2 m from the nose centre on the axis of a pool bulb
    (L = 1 m), the vehicle turned by (pitch, yaw) about the camera. Returns the coverage
    and the samples."""
    bulb = Bulb(radius_m=NOSE_R, length_m=1.0, nose_m=(-4.0, 0.0, 2.75), heading_rad=np.pi)
    camera = camera or Camera()
    samples = sample_surface(bulb, spacing)
    rotation = rotation_from_euler(np.array([0.0, pitch, yaw]))
    eye = bulb.nose_m + NOSE_D * bulb.axis
    position = eye - rotation @ camera.position_body_m
    return coverage(bulb, camera, samples, rotation[..., None], position[:, None]), samples


def _ring_area_at(beta: float, spacing: float) -> float:
    """Area of one hemisphere ring of width Δβ ≤ s/r at polar angle β: 2πr² sin β Δβ."""
    return 2 * np.pi * NOSE_R**2 * np.sin(beta) * (spacing / NOSE_R)


def test_nose_on_sees_the_spherical_cap_to_the_horizon():
    """From a point at distance D from a sphere's centre, the visible part is the cap
    cos β ≥ r/D (tangent lines touch at β₀ = acos(r/D)), area 2πr²(1 − r/D).

    Here r = 0.5 m, D = 2 m: β₀ = 75.5°, inside the hemisphere; the cap subtends
    asin(r/D) = 14.5° < 22.5° half-FOV, and its points lie 1.5–1.94 m away, within
    0.2–3 m. So only the horizon limits it; the cylinder faces away (n·(o − p) = −r).
    Samples fall on whole rings, so the error is below one ring at β₀.
    """
    seen, samples = _nose_on()
    beta0 = np.arccos(NOSE_R / NOSE_D)
    expected = 2 * np.pi * NOSE_R**2 * (1 - NOSE_R / NOSE_D)
    assert seen.seen_area_m2 == pytest.approx(expected, abs=_ring_area_at(beta0, 0.005))
    assert not seen.seen[~samples.on_nose].any()
    assert seen.fraction == pytest.approx(seen.seen_area_m2 / samples.area_m2.sum(), rel=1e-12)


def test_range_limits_the_cap():
    """With range (ρ₀, ρ₁) a sample at polar angle β is |p − o|² = D² + r² − 2Dr cos β
    away, so it is seen for cos β ≥ (D² + r² − ρ₁²)/(2Dr) =: c₁ (and cos β ≥ r/D). With
    ρ₁ = 1.7 m: c₁ = 0.68, area 2πr²(1 − c₁). With ρ₀ = 1.7 m, ρ₁ = 3 m the rest of the
    horizon cap: 2πr²(c₁ − r/D).
    """
    c1 = (NOSE_D**2 + NOSE_R**2 - 1.7**2) / (2 * NOSE_D * NOSE_R)
    near, _ = _nose_on(camera=Camera(range_m=(0.2, 1.7)))
    far, _ = _nose_on(camera=Camera(range_m=(1.7, 3.0)))
    tol = _ring_area_at(np.arccos(c1), 0.005)
    assert near.seen_area_m2 == pytest.approx(2 * np.pi * NOSE_R**2 * (1 - c1), abs=tol)
    tol += _ring_area_at(np.arccos(NOSE_R / NOSE_D), 0.005)
    assert far.seen_area_m2 == pytest.approx(2 * np.pi * NOSE_R**2 * (c1 - 0.25), abs=tol)


def test_frustum_horizontal_and_vertical_angles():
    """The nose subtends a cone of half-angle asin(r/D) = 14.48°. Turned by 12° in yaw it
    still fits the 30° horizontal half-angle (12 + 14.48 < 30): the full horizon cap is
    seen. Turned 12° in pitch it overflows the 22.5° vertical half-angle: less is seen.
    Turned 50° in yaw (50 − 14.48 > 30) or looking away, nothing is.
    """
    full, _ = _nose_on()
    yawed, _ = _nose_on(yaw=12 * DEG)
    pitched, _ = _nose_on(pitch=12 * DEG)
    assert yawed.seen_area_m2 == pytest.approx(full.seen_area_m2, rel=1e-12)
    assert pitched.seen_area_m2 < 0.95 * full.seen_area_m2
    assert pitched.seen_area_m2 > 0.3 * full.seen_area_m2
    assert not _nose_on(yaw=50 * DEG)[0].seen.any()
    assert not _nose_on(yaw=np.pi)[0].seen.any()


def _away_then_at_the_nose(camera: Camera):
    """Three poses looking away from a pool bulb's nose, then two looking at it from 2 m."""
    bulb = pool_scale_bulb()
    samples = sample_surface(bulb, 0.05)
    yaw = np.array([np.pi, np.pi, np.pi, 0.0, 0.0])
    rotation = rotation_from_euler(np.array([0 * yaw, 0 * yaw, yaw]))
    eye = bulb.nose_m + 2.0 * bulb.axis
    position = eye[:, None] - np.einsum("ijn,j->in", rotation, camera.position_body_m)
    return bulb, samples, rotation, position


def test_first_seen_index_and_view_count():
    """Three poses looking away, then two looking at the nose: every seen sample is first
    seen at pose 3 and seen twice."""
    camera = Camera()
    bulb, samples, rotation, position = _away_then_at_the_nose(camera)
    cov = coverage(bulb, camera, samples, rotation, position)
    assert cov.seen.any()
    assert np.all(cov.first_seen_index[cov.seen] == 3)
    assert np.all(cov.first_seen_index[~cov.seen] == -1)
    assert np.all(cov.view_count == 2 * cov.seen)


def test_runs_of_one_pose_count_as_often_as_they_repeat():
    """A run of equal poses is judged once (a one-day hold of a fuzz mutant was 864 000
    poses, 14 s of the coverage) and counted as often as it repeats, from its first pose:
    at the nose, away twice, at the nose twice, is first seen at pose 0 and seen 3 times,
    as the same five poses judged one by one."""
    camera = Camera()
    bulb, samples, rotation, position = _away_then_at_the_nose(camera)
    order = [3, 0, 1, 4, 3]
    cov = coverage(bulb, camera, samples, rotation[:, :, order], position[:, order])
    alone = [coverage(bulb, camera, samples, rotation[:, :, [k]], position[:, [k]]) for k in order]
    assert cov.seen.any()
    np.testing.assert_array_equal(cov.view_count, sum(c.view_count for c in alone))
    np.testing.assert_array_equal(cov.first_seen_index, np.where(cov.seen, 0, -1))


def test_the_poses_chunks_do_not_change_the_coverage(monkeypatch):
    """The poses are taken in chunks of about 2¹⁵ (pose, sample) pairs: with one pose per
    chunk the first index, the counts and the area are the same as with all five in one."""
    camera = Camera()
    bulb, samples, rotation, position = _away_then_at_the_nose(camera)
    one_chunk = coverage(bulb, camera, samples, rotation, position)
    monkeypatch.setattr(camera_module, "_COVERAGE_CHUNK_PAIRS", 1)
    chunked = coverage(bulb, camera, samples, rotation, position)
    for name in ("seen", "first_seen_index", "view_count"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(one_chunk, name))
    assert chunked.seen_area_m2 == one_chunk.seen_area_m2 > 0.0


def test_the_optical_centre_is_carried_by_the_vehicle():
    """A camera 0.32 m ahead of a vehicle's centre sees what a camera at the centre of a
    vehicle 0.32 m further along its (pitched, yawed) bow sees: o = b + R · position."""
    bulb = pool_scale_bulb()
    samples = sample_surface(bulb, 0.05)
    rotation = rotation_from_euler(np.array([[0.1, -0.05], [0.15, -0.1], [0.05, 0.2]]))
    centre = bulb.nose_m[:, None] + 2.0 * bulb.axis[:, None] + np.array([[0.0, 0.3], [0.1, -0.2],
                                                                        [0.0, 0.1]])
    ahead = Camera()
    at_centre = dataclasses.replace(ahead, position_body_m=np.zeros(3))
    offset = np.einsum("ijn,j->in", rotation, ahead.position_body_m)
    got = coverage(bulb, ahead, samples, rotation, centre)
    same = coverage(bulb, at_centre, samples, rotation, centre + offset)
    np.testing.assert_array_equal(got.view_count, same.view_count)
    assert got.seen.any()
    moved = coverage(bulb, at_centre, samples, rotation, centre)
    assert not np.array_equal(moved.view_count, got.view_count)


def test_no_poses_see_nothing():
    bulb = pool_scale_bulb()
    samples = sample_surface(bulb, 0.2)
    cov = coverage(bulb, Camera(), samples, np.zeros((3, 3, 0)), np.zeros((3, 0)))
    assert isinstance(cov, Coverage)
    assert not cov.seen.any() and cov.fraction == 0.0 and cov.seen_area_m2 == 0.0
    np.testing.assert_array_equal(cov.first_seen_index, -1)
    np.testing.assert_array_equal(cov.view_count, 0)


def test_far_side_of_the_cylinder_is_hidden():
    """A camera 2 m from the axis, beside the middle of a 5 m cylinder, looking across it
    with a 170° × 170° view and a 100 m range: every sample is in range and in the frustum,
    so only the bulb itself can hide any. A point at azimuth φ from the camera's side
    faces it iff D cos φ > r, so the seen part of the side is the band |φ| < acos(r/D):
    area 2 r L acos(r/D). The far side (normals pointing away) is never seen. Samples
    fall on whole columns, so the error is below one column (2πrL/n) at each edge.
    """
    r, length, dist = 0.5, 5.0, 2.0
    bulb = Bulb(radius_m=r, length_m=length, nose_m=(0.0, 0.0, 3.0), heading_rad=0.0)
    samples = sample_surface(bulb, 0.02)
    camera = Camera(
        position_body_m=(0.0, 0.0, 0.0), fov_rad=(170 * DEG, 170 * DEG), range_m=(0.0, 100.0)
    )
    eye = np.array([-length / 2, dist, 3.0])  # starboard of the axis (+y)
    rotation = rotation_from_euler(np.array([0.0, 0.0, -np.pi / 2]))  # body x → −y
    cov = coverage(bulb, camera, samples, rotation[..., None], eye[:, None])
    side = ~samples.on_nose
    far = side & (samples.normals[1] < 0.0)
    assert not cov.seen[far].any()
    n_around = int(np.ceil(2 * np.pi * r / 0.02))
    column = 2 * np.pi * r * length / n_around
    seen_side = samples.area_m2[cov.seen & side].sum()
    assert seen_side == pytest.approx(2 * r * length * np.arccos(r / dist), abs=2 * column)


def _cube_poses(eye: np.ndarray):
    """Six poses at one point looking along ±x, ±y, ±z; with 100° × 100° views they cover
    every direction (the largest component of a unit vector is ≥ the others, tan 45° < tan 50°)."""
    attitudes = np.array(
        [
            [0, 0, 0],
            [0, 0, np.pi],
            [0, 0, np.pi / 2],
            [0, 0, -np.pi / 2],
            [0, np.pi / 2, 0],
            [0, -np.pi / 2, 0],
        ],
        dtype=float,
    ).T
    return rotation_from_euler(attitudes), np.repeat(eye[:, None], 6, axis=1)


@settings(max_examples=40, deadline=None)
@given(bulb=bulbs, offset=st.tuples(*(st.floats(-1.0, 1.0),) * 3))
def test_visibility_matches_brute_force_sight_lines(bulb, offset):
    """Independent occlusion oracle: march along the segment from the camera to each
    sample; the sample is unoccluded iff the bulb's signed distance stays positive up to
    the sample. Samples seen at a grazing angle (|cos| < 0.05) are skipped, where the
    marching step cannot decide. With every direction in view and unlimited range, the
    coverage's verdict must agree for every other sample — including cylinder points
    behind the nose, which the convexity argument of ``coverage`` says always face away.
    The camera is kept ahead of the junction plane (aft of it is the ship): from there,
    sight lines to the side of a short cylinder cross the junction disk in slivers thinner
    than the marching step.
    """
    # As in test_bulb's test_sampling_weights_and_points: a cylinder shorter than rounding
    # (Hypothesis found 1.1e-304 m) is a junction disk no marching step can resolve; 0 or >= 1 mm.
    assume(bulb.length_m == 0.0 or bulb.length_m >= 1e-3)
    axis = _axis(bulb)
    span = 1.2 * (bulb.length_m + 2 * bulb.radius_m)
    eye = bulb.nose_m - 0.5 * bulb.length_m * axis + span * np.array(offset)
    assume(bulb.signed_distance_m(eye) > 0.05 and axis @ (eye - bulb.nose_m) > -bulb.length_m)
    samples = sample_surface(bulb, bulb.radius_m / 3)
    camera = Camera(
        position_body_m=(0.0, 0.0, 0.0), fov_rad=(100 * DEG, 100 * DEG), range_m=(0.0, 1e3)
    )
    rotation, position = _cube_poses(eye)
    seen = coverage(bulb, camera, samples, rotation, position).seen

    to_eye = eye[:, None] - samples.points_m
    cos = np.einsum("im,im->m", samples.normals, to_eye) / np.linalg.norm(to_eye, axis=0)
    t = np.linspace(0.0, 1.0 - 1e-3, 400)
    line = eye[:, None, None] + (samples.points_m - eye[:, None])[:, :, None] * t
    clear = bulb.signed_distance_m(line.reshape(3, -1)).reshape(samples.count, t.size)
    unoccluded = (clear > 0.0).all(axis=1)
    decided = np.abs(cos) >= 0.05
    assert np.array_equal(seen[decided], unoccluded[decided])


def test_coverage_rejects_samples_of_another_bulb():
    bulb = pool_scale_bulb()
    other = dataclasses.replace(bulb, nose_m=(1.0, 0.0, 2.75))
    rotation, position = _cube_poses(np.zeros(3))
    with pytest.raises(ValueError, match="surface"):
        coverage(bulb, Camera(), sample_surface(other, 0.2), rotation, position)
    with pytest.raises(ValueError, match="rotation"):
        coverage(bulb, Camera(), sample_surface(bulb, 0.2), rotation[..., :2], position)


def test_poses_of_the_wrong_shape_are_refused():
    bulb = pool_scale_bulb()
    samples = sample_surface(bulb, 0.2)
    with pytest.raises(ValueError, match=r"position_m: expected shape \(3, N\), got \(3,\)"):
        coverage(bulb, Camera(), samples, np.eye(3)[:, :, None], np.zeros(3))
    with pytest.raises(ValueError, match=r"rotation: expected shape \(3, 3, 2\) to match"):
        coverage(bulb, Camera(), samples, np.eye(3)[:, :, None], np.zeros((3, 2)))
