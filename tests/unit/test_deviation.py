"""odinc._numeric.polyline_distance, as the shooting fit's path deviation searches it
(odinc/compiler/shooting/deviation.py): the distance of flown points to a planned polyline
against a brute-force oracle, the distance to every chord, min over them (closest point
a + clip(u, 0, 1) (b - a))."""

from __future__ import annotations

import numpy as np

from odinc._numeric import polyline_distance as _polyline_distance
from odinc.compiler.shooting.deviation import DEVIATION_NEIGHBOURS


def polyline_distance(path: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The distances as the fit's path deviation searches them."""
    return _polyline_distance(path, points, DEVIATION_NEIGHBOURS)[0]


def _brute(path: np.ndarray, points: np.ndarray) -> np.ndarray:
    a, b = path[:, :-1].T, path[:, 1:].T
    ab = b - a
    out = []
    for f in points.T:
        ll = np.einsum("ij,ij->i", ab, ab)
        u = np.clip(np.einsum("ij,ij->i", f - a, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
        out.append(np.min(np.linalg.norm(f - (a + u[:, None] * ab), axis=1)))
    return np.array(out)


def test_a_path_with_repeated_vertices_matches_the_oracle():
    """A path at rest for long stretches (repeated vertices, as a hold and the ramps give)
    and moving between them in steps of centimetres; points scattered around it."""
    rng = np.random.default_rng(3)
    moving = np.cumsum(rng.normal(0.0, 0.05, (3, 60)), axis=1)
    path = np.repeat(moving, rng.integers(1, 40, 60), axis=1)  # each vertex 1 to 39 times
    points = path[:, rng.integers(0, path.shape[1], 300)] + rng.normal(0.0, 0.03, (3, 300))
    got, exact = polyline_distance(path, points), _brute(path, points)
    # The chords searched are those touching the nearest few vertices: a nearer chord has a
    # nearer vertex up to its length, so the distance is exact or over by at most that.
    chord = np.max(np.linalg.norm(np.diff(path, axis=1), axis=0))
    assert np.all(got >= exact - 1e-12) and np.all(got <= exact + chord)
    assert np.mean(np.isclose(got, exact, rtol=0, atol=1e-12)) > 0.95


def test_a_densely_sampled_path_is_within_its_spacing():
    """The fit's paths have a vertex every 0.01 s (millimetres apart): the distance is the
    oracle's within the spacing, at rest stretches included."""
    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 1.0, 2001)
    path = np.stack([np.sin(3 * t), np.cos(2 * t), t])
    path = np.repeat(path, rng.integers(1, 5, t.size), axis=1)
    points = path[:, rng.integers(0, path.shape[1], 200)] + rng.normal(0.0, 0.05, (3, 200))
    spacing = np.max(np.linalg.norm(np.diff(path, axis=1), axis=0))
    np.testing.assert_allclose(polyline_distance(path, points), _brute(path, points), rtol=0,
                               atol=spacing)


def test_a_hold_is_the_distance_to_its_point():
    """A hold's planned path is one point repeated: the distance is to that point."""
    path = np.repeat(np.array([[1.0], [2.0], [3.0]]), 200_000, axis=1)
    points = np.array([[1.0, 4.0], [2.0, 6.0], [3.0, 3.0]])
    np.testing.assert_array_equal(polyline_distance(path, points), [0.0, 5.0])
