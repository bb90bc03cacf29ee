"""Bulbous-bow geometry: the solid, its surface samples, camera coverage, clearance.

Section 4 of the paper approximates a bulbous bow by "a cylindrical solid capped by a
hemisphere" (Figs. 4–8) and surveys it with "a forward facing camera ... mounted at the
equator of the spherical hull" (Section 2.1). This module is the numerical kernel for such
surveys: where the bulb is, which part of its surface a camera sees along a planned
trajectory, and how close the vehicle comes to it. Frames and shapes are those of
:mod:`odinc.model.kinematics` (earth z down; rotation stacks ``(3, 3, N)``, positions ``(3, N)``).

The solid
---------
Let c be the centre of the nose hemisphere, â the unit axis (horizontal, from the hull
towards the nose), r the radius and L the length of the cylinder. A point p has the axial
coordinate a = (p − c)·â and the radial distance ρ = |(p − c) − a â|. The bulb is

    S = {ρ ≤ r, −L ≤ a ≤ 0}  ∪  {|p − c| ≤ r, a ≥ 0},

closed at a = −L by the disk where it joins the hull. S is **convex**: it is the
intersection of the half-space a ≥ −L with the set of points within r of the ray
{c − s â : s ≥ 0}. The surface to survey is the hemisphere and the cylinder's side, area
2πr² + 2πrL; the junction disk lies against the hull and is not surveyed.

Exact signed distance (negative inside). Write d_c = |p − c| − r for a ≥ 0 and
d_c = ρ − r for a < 0 (the signed distance to the semi-infinite capsule) and
d_h = −L − a (the signed distance to the half-space). Then

    d = hypot(a + L, ρ − r)   where a < −L and ρ > r   (nearest point on the rim)
    d = max(d_c, d_h)         elsewhere.

Inside, the distance to the boundary of an intersection is the smaller of the distances to
the two boundaries, hence the max; outside, the nearest point of S lies on one face
except behind the junction plane and beyond the radius, where it is on the rim.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from odinc.spec.presets import ODIN_RADIUS_M

# Pairs (pose, sample) per chunk of coverage: 2¹⁵ pairs make 256 kB float64 work arrays,
# which stay in the L2 cache; measured 5–10× faster than chunks of 2²⁰ pairs.
_COVERAGE_CHUNK_PAIRS = 1 << 15

# Fewer samples than this is always allowed; more would take gigabytes downstream.
_MAX_SAMPLES = 10_000_000

# Samples further than this from the bulb's surface are not samples of that bulb.
_ON_SURFACE_TOL_M = 1e-6


def _frozen(value, shape: tuple[int, ...], name: str, dtype=float) -> np.ndarray:
    """A read-only copy of ``value`` with exactly ``shape``; floats must be finite."""
    arr = np.array(value, dtype=dtype)
    if arr.shape != shape:
        raise ValueError(f"{name}: expected an array of shape {shape}, got {arr.shape}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every component must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _finite_float(value, name: str, low: float, *, strict: bool) -> float:
    """``value`` as a float, finite and > low (``strict``) or ≥ low."""
    x = float(value)
    if not np.isfinite(x) or (x <= low if strict else x < low):
        bound = f"> {low}" if strict else f">= {low}"
        raise ValueError(f"{name} must be finite and {bound}, got {x}")
    return x


@dataclass(frozen=True, eq=False)
class Bulb:
    """A bulbous bow: a horizontal cylinder capped by a hemisphere (Section 4, Fig. 4).

    Attributes
    ----------
    radius_m : float
        Radius r of the cylinder and of the nose hemisphere, > 0.
    length_m : float
        Length L ≥ 0 of the cylinder, from the hull junction to the start of the
        hemispherical nose (the overall protrusion from the hull is L + r).
    nose_m : (3,)
        Centre c of the nose hemisphere, earth frame (z down), m.
    heading_rad : float
        Direction in which the bulb points (from the hull to the nose), measured in the
        horizontal plane from earth x towards earth y. The axis is horizontal.

    Presets: :func:`full_scale_bulb`, :func:`pool_scale_bulb`; move one with
    ``dataclasses.replace(pool_scale_bulb(), nose_m=...)``.
    """

    radius_m: float
    length_m: float
    nose_m: np.ndarray
    heading_rad: float

    def __post_init__(self) -> None:
        radius = _finite_float(self.radius_m, "radius_m", 0.0, strict=True)
        length = _finite_float(self.length_m, "length_m", 0.0, strict=False)
        object.__setattr__(self, "radius_m", radius)
        object.__setattr__(self, "length_m", length)
        heading = float(self.heading_rad)
        if not np.isfinite(heading):
            raise ValueError(f"heading_rad must be finite, got {heading}")
        object.__setattr__(self, "heading_rad", heading)
        object.__setattr__(self, "nose_m", _frozen(self.nose_m, (3,), "nose_m"))

    @property
    def axis(self) -> np.ndarray:
        """Unit axis â from the hull towards the nose, earth frame, (3,)."""
        return np.array([np.cos(self.heading_rad), np.sin(self.heading_rad), 0.0])

    @property
    def surface_area_m2(self) -> float:
        """Area of the surface to survey, 2πr² (hemisphere) + 2πrL (cylinder side)."""
        r, length = self.radius_m, self.length_m
        return 2.0 * np.pi * r * r + 2.0 * np.pi * r * length

    def _radial_basis(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors (û, v̂) ⟂ â: û = earth up (0, 0, −1), v̂ = â × û (horizontal).

        The azimuth φ about the axis is measured from û towards v̂; for a bulb pointing
        along +x, v̂ = +y.
        """
        up = np.array([0.0, 0.0, -1.0])
        return up, np.cross(self.axis, up)

    def _nearest(self, points: np.ndarray):
        """Signed distance (N,), nearest surface point (3, N), outward normal (3, N)."""
        axis = self.axis
        r, length = self.radius_m, self.length_m
        rel = points - self.nose_m[:, None]
        up, side = self._radial_basis()
        # Radial components in the frame ⟂ â, so that e_ρ is ⟂ â even where ρ is rounding.
        u, v = up @ rel, side @ rel
        a = axis @ rel
        rho = np.hypot(u, v)
        # On the axis the radial direction is arbitrary: every choice is a nearest point.
        on_axis = rho == 0.0
        safe_rho = np.where(on_axis, 1.0, rho)
        e_rho = np.where(on_axis, up[:, None], (u * up[:, None] + v * side[:, None]) / safe_rho)
        q = np.linalg.norm(rel, axis=0)
        at_centre = q == 0.0
        e_q = np.where(at_centre, e_rho, rel / np.where(at_centre, 1.0, q))

        d_curved = np.where(a >= 0.0, q - r, rho - r)
        d_plane = -length - a
        rim = (a < -length) & (rho > r)
        distance = np.where(rim, np.hypot(a + length, rho - r), np.maximum(d_curved, d_plane))

        centre = self.nose_m[:, None]
        rim_point = centre - length * axis[:, None] + r * e_rho
        sphere_point = centre + r * e_q
        side_point = points + (r - rho) * e_rho
        plane_point = points + d_plane * axis[:, None]
        curved = d_curved >= d_plane
        nose_side = a >= 0.0
        closest = np.where(
            rim,
            rim_point,
            np.where(curved, np.where(nose_side, sphere_point, side_point), plane_point),
        )
        # Beyond the rim the gradient points from the rim circle to p. In components, not
        # as p − rim_point, so that it stays nonzero where rounding makes the two equal.
        rim_dir = (a + length) * axis[:, None] + (rho - r) * e_rho
        normal = np.where(
            rim,
            rim_dir / np.where(rim, distance, 1.0),
            np.where(curved, np.where(nose_side, e_q, e_rho), -axis[:, None]),
        )
        return distance, closest, normal

    def _apply(self, points: np.ndarray, which: int) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        if p.shape[:1] != (3,) or p.ndim > 2:
            raise ValueError(f"points: expected shape (3,) or (3, N), got {p.shape}")
        out = self._nearest(p.reshape(3, -1))[which]
        return out.reshape(out.shape[:-1] + p.shape[1:])

    def signed_distance_m(self, points: np.ndarray) -> np.ndarray:
        """Exact distance from each point to the bulb's surface, negative inside, m.

        The solid includes the junction disk at a = −L (see the module docstring).

        Parameters
        ----------
        points : (3,) or (3, N)
            Earth frame, m.

        Returns
        -------
        () or (N,)
        """
        return self._apply(points, 0)

    def closest_point(self, points: np.ndarray) -> np.ndarray:
        """Nearest point of the bulb's boundary (junction disk included), earth frame, m.

        Parameters
        ----------
        points : (3,) or (3, N)

        Returns
        -------
        (3,) or (3, N)
            For a point on the axis, where the choice is free, the nearest point in the
            earth-up direction from the axis.
        """
        return self._apply(points, 1)

    def outward_normal(self, points: np.ndarray) -> np.ndarray:
        """Unit gradient of the signed distance: the outward normal at the nearest point.

        On a face it is the face's normal (radial on the cylinder, from the centre on the
        hemisphere, −â on the junction disk); off the rim it points from the rim to the
        point.

        Parameters
        ----------
        points : (3,) or (3, N)

        Returns
        -------
        (3,) or (3, N)
        """
        return self._apply(points, 2)


def full_scale_bulb() -> Bulb:
    """The typical full-size bulb of the paper's Fig. 4, pointing towards −x.

    Sources and readings (our interpretation; the text of the figure keeps only the labels
    13 m, 10 m, 10 m, 2.5 m and "LWL", not the drawing):

    * radius 2.5 m — "the 2.5 m radius of the hemisphere" (Section 4);
    * length 10 m — "the 10 m length of the bulb" (Section 4), read as the cylinder's
      length; the 13 m label would then be the overall protrusion from the hull,
      L + r = 12.5 m ≈ 13 m;
    * the other 10 m is "the height of the bulb" (Section 4), which we cannot place on the
      drawing; the nose depth follows instead from "positioned to sit just below the
      design water line" (Section 1): centre 3.0 m below the LWL, so the bulb's top is
      0.5 m below it. An interpretation, not a number from the paper;
    * heading π and the horizontal origin above the nose centre: a convention, shared with
      :func:`pool_scale_bulb` (the vehicle at yaw 0 faces the ship's bow).
    """
    return Bulb(radius_m=2.5, length_m=10.0, nose_m=(0.0, 0.0, 3.0), heading_rad=np.pi)


def pool_scale_bulb() -> Bulb:
    """The bulb of the paper's pool experiments (Section 4), placed for Strategies 1–3.

    Sources: "We scale the height of the bulb from 10 m to 2.5 m, which implies that the
    2.5 m radius of the hemisphere scales to approximately 0.5 m. For the motion parallel
    to the free surface, we scale the 10 m length of the bulb to 5 m." Radius 0.5 m;
    length 5 m read, as in :func:`full_scale_bulb`, as the cylinder's length.

    The pool had no bulb, so the placement is ours, chosen so that the paper's motions from
    η_init = (0, 0, 1.5, 0, 0, 0) are meaningful (Section 4.3: the vehicle "begins above
    the bulb and close to the bow", surveys the top moving −5 m in x pitched −20°, then
    flies the semi-circle in front of the nose). The bulb points towards −x (heading π),
    so the camera at yaw 0 faces it:

    * nose centre depth 2.75 m, the middle of Strategy One's heave from 1.5 m to 4.0 m, so
      the arc passes symmetrically; the top (2.25 m) and bottom (3.25 m) of the bulb then
      leave ODIN (radius 0.32 m) 0.43 m of clearance at 1.5 m and at 4.0 m depth;
    * nose centre x = −4.0 m: the top pass ends at x = −5 m, 0.5 m beyond the tip
      (x = −4.5 m), where the arc starts; at mid-arc, after the −0.5 m surge, the camera
      is 0.68 m from the tip. The cylinder runs from x = −4.0 m to the hull at
      x = +1.0 m, 1 m behind the start point. The top pass sees the top up to 0.1 m from
      the nose; the arc sees the front of the nose and that last 0.1 m.

    For Strategy One flown alone from η_init, move the nose to (1.0, 0, 2.75).
    """
    return Bulb(radius_m=0.5, length_m=5.0, nose_m=(-4.0, 0.0, 2.75), heading_rad=np.pi)


#: Bulb presets by name: constructors of :class:`Bulb`.
BULB_PRESETS = MappingProxyType({"full_scale": full_scale_bulb, "pool_scale": pool_scale_bulb})


@dataclass(frozen=True, eq=False)
class SurfaceSamples:
    """Points on the surface to survey with outward normals and the area each stands for.

    Attributes
    ----------
    points_m : (3, M)
        Earth frame, m.
    normals : (3, M)
        Unit outward normals.
    area_m2 : (M,)
        Area weights; they sum to the surface's area 2πr² + 2πrL.
    on_nose : (M,) bool
        True on the hemisphere, False on the cylinder's side.
    """

    points_m: np.ndarray
    normals: np.ndarray
    area_m2: np.ndarray
    on_nose: np.ndarray

    def __post_init__(self) -> None:
        m = np.shape(self.area_m2)[0]
        object.__setattr__(self, "points_m", _frozen(self.points_m, (3, m), "points_m"))
        object.__setattr__(self, "normals", _frozen(self.normals, (3, m), "normals"))
        object.__setattr__(self, "area_m2", _frozen(self.area_m2, (m,), "area_m2"))
        object.__setattr__(self, "on_nose", _frozen(self.on_nose, (m,), "on_nose", bool))

    @property
    def count(self) -> int:
        """Number M of samples."""
        return self.area_m2.shape[0]


def sample_surface(bulb: Bulb, spacing_m: float) -> SurfaceSamples:
    """Sample the hemisphere and the cylinder's side in cells at most ``spacing_m`` across.

    Hemisphere, polar angle β from the tip (β = 0) to the join with the cylinder
    (β = π/2): n rings of equal width Δβ = (π/2)/(n + ½), with n the smallest integer
    making r Δβ ≤ s, and a polar cap of half-width Δβ/2 around the tip. The cap is one
    sample at the tip, weight 2πr²(1 − cos(Δβ/2)); ring k (β ∈ [(k − ½)Δβ, (k + ½)Δβ])
    has m_k = ⌈2πr sin(kΔβ)/s⌉ samples at β = kΔβ, evenly spaced in azimuth and
    staggered by half a step on odd rings, each standing for the ring's exact area
    2πr²(cos β_lo − cos β_hi) / m_k. Every cell is then at most s wide in β and at its
    centre line in azimuth, and no cell is larger than s².

    Cylinder: ⌈L/s⌉ rings uniform in the axial coordinate and max(3, ⌈2πr/s⌉) samples per
    ring uniform in azimuth (staggered likewise), all of weight 2πrL / count.

    The weights sum to 2πr² + 2πrL to rounding. The junction disk is not sampled.

    Parameters
    ----------
    bulb : Bulb
    spacing_m : float
        Target cell size s > 0, m.

    Returns
    -------
    SurfaceSamples
        Hemisphere samples first (tip, then rings outwards), then the cylinder from the
        nose towards the hull.
    """
    s = _finite_float(spacing_m, "spacing_m", 0.0, strict=True)
    r, length = bulb.radius_m, bulb.length_m
    estimate = bulb.surface_area_m2 / s**2
    if estimate > _MAX_SAMPLES:
        raise ValueError(
            f"spacing_m = {s} m gives about {estimate:.3g} samples on a bulb of area "
            f"{bulb.surface_area_m2:.4g} m², more than the limit {_MAX_SAMPLES}; "
            f"use spacing_m >= {np.sqrt(bulb.surface_area_m2 / _MAX_SAMPLES):.3g} m"
        )
    axis = bulb.axis
    up, side = bulb._radial_basis()

    n_rings = max(0, int(np.ceil(np.pi * r / (2.0 * s) - 0.5)))
    d_beta = (np.pi / 2.0) / (n_rings + 0.5)
    betas = [np.zeros(1)]
    phis = [np.zeros(1)]
    weights = [np.array([2.0 * np.pi * r * r * (1.0 - np.cos(d_beta / 2.0))])]
    for k in range(1, n_rings + 1):
        beta = k * d_beta
        m_k = max(1, int(np.ceil(2.0 * np.pi * r * np.sin(beta) / s)))
        ring_area = 2.0 * np.pi * r * r * (np.cos(beta - d_beta / 2) - np.cos(beta + d_beta / 2))
        betas.append(np.full(m_k, beta))
        phis.append(2.0 * np.pi * (np.arange(m_k) + 0.5 * (k % 2)) / m_k)
        weights.append(np.full(m_k, ring_area / m_k))
    beta = np.concatenate(betas)
    phi = np.concatenate(phis)
    radial = np.cos(phi) * up[:, None] + np.sin(phi) * side[:, None]
    nose_normals = np.cos(beta) * axis[:, None] + np.sin(beta) * radial
    nose_points = bulb.nose_m[:, None] + r * nose_normals
    nose_weights = np.concatenate(weights)

    n_axial = int(np.ceil(length / s))
    n_around = max(3, int(np.ceil(2.0 * np.pi * r / s)))
    ring = np.repeat(np.arange(n_axial), n_around)
    a = -(ring + 0.5) * (length / max(n_axial, 1))
    phi = 2.0 * np.pi * (np.tile(np.arange(n_around), n_axial) + 0.5 * (ring % 2)) / n_around
    cyl_normals = np.cos(phi) * up[:, None] + np.sin(phi) * side[:, None]
    cyl_points = bulb.nose_m[:, None] + a * axis[:, None] + r * cyl_normals
    cyl_weights = np.full(a.shape, 2.0 * np.pi * r * length / max(a.size, 1))

    return SurfaceSamples(
        points_m=np.concatenate([nose_points, cyl_points], axis=1),
        normals=np.concatenate([nose_normals, cyl_normals], axis=1),
        area_m2=np.concatenate([nose_weights, cyl_weights]),
        on_nose=np.concatenate([np.ones(beta.size, bool), np.zeros(a.size, bool)]),
    )


def _unit(v, name: str) -> np.ndarray:
    v = _frozen(v, (3,), name)
    norm = float(np.linalg.norm(v))
    if norm < 1e-9:
        raise ValueError(f"{name} must be a nonzero vector, got {v.tolist()}")
    return _frozen(v / norm, (3,), name)


@dataclass(frozen=True, eq=False)
class Camera:
    """A camera fixed to the vehicle, with a rectangular field of view and a useful range.

    Attributes
    ----------
    position_body_m : (3,)
        Optical centre in the body frame, m. Default: forward at ODIN's equator,
        (ODIN_RADIUS_M, 0, 0) = (0.32, 0, 0) — where the paper assumes its forward-facing
        camera (Section 2.1).
    direction_body : (3,)
        Optical axis in the body frame; normalised on construction. Default body x.
    fov_rad : (2,)
        Full angles (horizontal, vertical) of the rectangular frustum, each in (0, π).
        Default (60°, 45°): a typical wide underwater lens; the paper does not say.
    range_m : (2,)
        (min, max) distance from the optical centre at which the image is useful, m.
        Default (0.2, 3.0): provisional — below 0.2 m a lens rarely focuses; beyond a few
        metres of turbid harbour water an image resolves little.

    Image axes: *up* is body −z made orthogonal to the optical axis (body x when the
    camera looks straight along body ±z), *right* = direction × up (body y when the camera
    looks forward). The horizontal angle spans *right*, the vertical one *up*.
    """

    position_body_m: np.ndarray = field(default_factory=lambda: np.array([ODIN_RADIUS_M, 0.0, 0.0]))
    direction_body: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    fov_rad: np.ndarray = field(default_factory=lambda: np.radians([60.0, 45.0]))
    range_m: np.ndarray = field(default_factory=lambda: np.array([0.2, 3.0]))

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "position_body_m", _frozen(self.position_body_m, (3,), "position_body_m")
        )
        object.__setattr__(self, "direction_body", _unit(self.direction_body, "direction_body"))
        fov = _frozen(self.fov_rad, (2,), "fov_rad")
        if not np.all((fov > 0.0) & (fov < np.pi)):
            raise ValueError(f"fov_rad: each full angle must lie in (0, π) rad, got {fov.tolist()}")
        object.__setattr__(self, "fov_rad", fov)
        rng = _frozen(self.range_m, (2,), "range_m")
        if not 0.0 <= rng[0] < rng[1]:
            raise ValueError(f"range_m: need 0 <= min < max, got min {rng[0]}, max {rng[1]}")
        object.__setattr__(self, "range_m", rng)

    @property
    def up_body(self) -> np.ndarray:
        """Image up in the body frame, unit, ⟂ the optical axis, (3,)."""
        d = self.direction_body
        up = np.array([0.0, 0.0, -1.0])
        up = up - (up @ d) * d
        if np.linalg.norm(up) < 1e-9:
            x = np.array([1.0, 0.0, 0.0])
            up = x - (x @ d) * d
        return up / np.linalg.norm(up)

    @property
    def right_body(self) -> np.ndarray:
        """Image right in the body frame, direction × up, (3,)."""
        return np.cross(self.direction_body, self.up_body)


@dataclass(frozen=True, eq=False)
class Coverage:
    """Which samples a camera sees along a sequence of poses.

    Attributes
    ----------
    seen : (M,) bool
        Seen from at least one pose.
    first_seen_index : (M,) int
        Index of the first pose that sees each sample; −1 if none does.
    view_count : (M,) int
        Number of poses that see each sample.
    seen_area_m2 : float
        Area of the seen samples (sum of their weights), m².
    fraction : float
        ``seen_area_m2`` over the sampled surface's area.
    """

    seen: np.ndarray
    first_seen_index: np.ndarray
    view_count: np.ndarray
    seen_area_m2: float
    fraction: float

    def __post_init__(self) -> None:
        m = np.shape(self.seen)[0]
        object.__setattr__(self, "seen", _frozen(self.seen, (m,), "seen", bool))
        for name in ("first_seen_index", "view_count"):
            object.__setattr__(self, name, _frozen(getattr(self, name), (m,), name, np.int64))
        object.__setattr__(self, "seen_area_m2", float(self.seen_area_m2))
        object.__setattr__(self, "fraction", float(self.fraction))


def _check_poses(rotation: np.ndarray, position_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rot = np.asarray(rotation, dtype=float)
    pos = np.asarray(position_m, dtype=float)
    if pos.ndim != 2 or pos.shape[0] != 3:
        raise ValueError(f"position_m: expected shape (3, N), got {pos.shape}")
    if rot.shape != (3, 3, pos.shape[1]):
        raise ValueError(
            f"rotation: expected shape (3, 3, {pos.shape[1]}) to match position_m, got {rot.shape}"
        )
    return rot, pos


def coverage(
    bulb: Bulb,
    camera: Camera,
    samples: SurfaceSamples,
    rotation: np.ndarray,
    position_m: np.ndarray,
) -> Coverage:
    """The samples of the bulb's surface that the camera sees from a sequence of poses.

    A sample p with outward normal n is seen from a pose whose camera sits at o (earth
    frame: o = b + R · position_body_m) with optical axis d, image right and up vectors
    (all rotated by R), when

    1. range: range_m[0] ≤ |p − o| ≤ range_m[1];
    2. frustum: (p − o)·d > 0, |(p − o)·right| ≤ tan(fov_h/2) (p − o)·d and
       |(p − o)·up| ≤ tan(fov_v/2) (p − o)·d;
    3. facing and not occluded: n·(o − p) > 0.

    Condition 3 is exact for occlusion by the bulb itself because the bulb is convex (see
    the module docstring): the tangent plane at p supports the solid, so when o lies
    strictly on its outer side the open segment from o to p lies there too and cannot
    meet the solid; when o lies on the inner side the sample faces away. A point on the
    cylinder hidden behind the nose therefore always faces away from the camera. The
    hull aft of the junction plane and the free surface are not modelled as occluders.

    Vectorised over samples × poses in chunks of poses (about 2¹⁵ pairs each): the camera
    coordinates of every sample at every pose of a chunk are one matrix product.

    Parameters
    ----------
    bulb : Bulb
        The bulb ``samples`` came from; checked (every sample on its surface).
    camera : Camera
    samples : SurfaceSamples
        From :func:`sample_surface`.
    rotation : (3, 3, N)
        Body-to-earth rotations of the vehicle.
    position_m : (3, N)
        Vehicle positions (body origin), earth frame, m.

    Returns
    -------
    Coverage
    """
    rot, pos = _check_poses(rotation, position_m)
    off = np.abs(bulb.signed_distance_m(samples.points_m))
    if off.size and off.max() > _ON_SURFACE_TOL_M:
        worst = int(np.argmax(off))
        raise ValueError(
            f"samples: sample {worst} is {off[worst]:.3g} m from the bulb's surface (limit "
            f"{_ON_SURFACE_TOL_M} m); sample this bulb with sample_surface(bulb, ...)"
        )
    m, n = samples.count, pos.shape[1]
    # Relative to the samples' centroid, so that coordinates stay small.
    centroid = samples.points_m.mean(axis=1) if m else np.zeros(3)
    p = samples.points_m - centroid[:, None]
    normals = samples.normals
    n_dot_p = np.einsum("im,im->m", normals, p)

    rot_t = np.moveaxis(rot, -1, 0)  # (N, 3, 3)
    origin = pos.T - centroid + rot_t @ camera.position_body_m  # (N, 3)
    # Rows: optical axis, image right, image up, in the earth frame; orthonormal, so the
    # camera coordinates of p are basis @ (p − o) and |p − o|² is their squared norm.
    camera_axes = np.stack([camera.direction_body, camera.right_body, camera.up_body])
    basis = camera_axes @ np.swapaxes(rot_t, 1, 2)  # (N, 3, 3): (R · axis_k)ᵀ as rows
    offset = np.einsum("nki,ni->nk", basis, origin)  # (N, 3)
    tan_h, tan_v = np.tan(camera.fov_rad / 2.0)
    r_min_sq, r_max_sq = camera.range_m**2

    seen = np.zeros(m, bool)
    first = np.full(m, -1, np.int64)
    count = np.zeros(m, np.int64)
    step = max(1, _COVERAGE_CHUNK_PAIRS // max(m, 1))
    for start in range(0, n, step):
        sl = slice(start, min(start + step, n))
        k = sl.stop - sl.start
        local = (basis[sl].reshape(3 * k, 3) @ p).reshape(k, 3, m)
        local -= offset[sl, :, None]
        depth, across, vertical = local[:, 0], local[:, 1], local[:, 2]
        visible = origin[sl] @ normals > n_dot_p  # facing: n·(o − p) > 0
        visible &= depth > 0.0
        visible &= np.abs(across) <= tan_h * depth
        visible &= np.abs(vertical) <= tan_v * depth
        dist_sq = np.einsum("nkm,nkm->nm", local, local)
        visible &= dist_sq >= r_min_sq
        visible &= dist_sq <= r_max_sq
        hit = visible.any(axis=0)
        new = hit & ~seen
        first[new] = start + np.argmax(visible[:, new], axis=0)
        seen |= hit
        count += visible.sum(axis=0)

    area = float(samples.area_m2[seen].sum())
    total = float(samples.area_m2.sum())
    return Coverage(
        seen=seen,
        first_seen_index=first,
        view_count=count,
        seen_area_m2=area,
        fraction=area / total if total > 0.0 else 0.0,
    )


@dataclass(frozen=True, eq=False)
class Clearance:
    """Gap between a spherical vehicle and the bulb along a sequence of positions.

    Attributes
    ----------
    clearance_m : (N,)
        Signed distance from the vehicle's centre to the bulb minus the vehicle's radius,
        m; negative means the vehicle overlaps the bulb.
    min_m : float
        Smallest clearance, m.
    argmin : int
        Index of the first position with the smallest clearance.
    """

    clearance_m: np.ndarray
    min_m: float
    argmin: int

    def __post_init__(self) -> None:
        n = np.shape(self.clearance_m)[0]
        object.__setattr__(self, "clearance_m", _frozen(self.clearance_m, (n,), "clearance_m"))
        object.__setattr__(self, "min_m", float(self.min_m))
        object.__setattr__(self, "argmin", int(self.argmin))


def clearance(
    bulb: Bulb, position_m: np.ndarray, vehicle_radius_m: float = ODIN_RADIUS_M
) -> Clearance:
    """Clearance between a spherical vehicle and the bulb at each position.

    For a ball of radius R about b outside the bulb, the nearest point of the bulb is
    d(b) from b (d: :meth:`Bulb.signed_distance_m`), so the gap between ball and bulb is
    exactly d(b) − R; a negative value is an overlap.

    Parameters
    ----------
    bulb : Bulb
    position_m : (3, N)
        Vehicle centres (ODIN's CG is its sphere's centre), earth frame, m; N ≥ 1.
    vehicle_radius_m : float
        Default ODIN's hull radius, 0.32 m.

    Returns
    -------
    Clearance
    """
    pos = np.asarray(position_m, dtype=float)
    if pos.ndim != 2 or pos.shape[0] != 3 or pos.shape[1] == 0:
        raise ValueError(f"position_m: expected shape (3, N) with N >= 1, got {pos.shape}")
    radius = _finite_float(vehicle_radius_m, "vehicle_radius_m", 0.0, strict=False)
    gap = bulb.signed_distance_m(pos) - radius
    k = int(np.argmin(gap))
    return Clearance(clearance_m=gap, min_m=float(gap[k]), argmin=k)
