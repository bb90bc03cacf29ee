"""Bulbous-bow geometry: the solid, its presets, its surface samples and the clearance
of a spherical vehicle from it.

Section 4 of the paper approximates a bulbous bow by "a cylindrical solid capped by a
hemisphere" (Figs. 4–8). The solid is convex and its signed distance is exact (the
derivation is in docs/design/model.md). The camera that surveys it is in
:mod:`odinc.model.camera`. Frames and shapes are those of :mod:`odinc.model.kinematics`
(earth z down; positions ``(3, N)``).
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from odinc._numeric import frozen
from odinc._record import Record, record

#: ODIN's hull radius (Table 1: diameter 0.64 m), the vehicle's radius in clearance.
ODIN_RADIUS_M = 0.32

# Fewer samples than this is always allowed; more would take gigabytes downstream.
_MAX_SAMPLES = 10_000_000


def _finite_float(value, name: str, low: float, *, strict: bool) -> float:
    """``value`` as a float, finite and > low (``strict``) or ≥ low."""
    x = float(value)
    if not np.isfinite(x) or (x <= low if strict else x < low):
        bound = f"> {low}" if strict else f">= {low}"
        raise ValueError(f"{name} must be finite and {bound}, got {x}")
    return x


@record
class Bulb(Record):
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
        object.__setattr__(self, "nose_m", frozen(self.nose_m, (3,), name="nose_m", finite=True))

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

        The solid includes the junction disk at a = −L (see docs/design/model.md).

        Parameters
        ----------
        points : (3,) or (3, N)
            Earth frame, m.

        Returns
        -------
        () or (N,)
        """
        return self._apply(points, 0)

    def hull_distance_m(self, points: np.ndarray) -> np.ndarray:
        """Signed distance from each point to the hull plane, the plane ⟂ the axis where the
        cylinder joins the ship's hull (L behind the nose centre), m: positive ahead of it,
        in the water; negative aft of it, inside the ship.

        Parameters
        ----------
        points : (3,) or (3, N)
            Earth frame, m.

        Returns
        -------
        () or (N,)
        """
        p = np.asarray(points, dtype=float)
        out = self.axis @ (p.reshape(3, -1) - self.nose_m[:, None]) + self.length_m
        return out.reshape(p.shape[1:])

    def ray_distance_m(self, origin: np.ndarray, direction: np.ndarray, far_m: float) -> float:
        """Distance along a ray (``origin`` (3,), unit ``direction`` (3,)) to the bulb, by
        sphere tracing (exact for the signed distance), m; inf when it misses within
        ``far_m``."""
        t = 0.0
        for _ in range(2000):
            d = float(self.signed_distance_m(origin + t * direction))
            if d < 1e-9:
                return t
            t += d
            if t > far_m:
                return math.inf
        return t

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

        Shapes as in :meth:`closest_point`: points (3,) or (3, N), earth frame, give one
        unit vector each, (3,) or (3, N).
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

    Examples
    --------
    >>> bulb = full_scale_bulb()
    >>> bulb.radius_m, bulb.length_m, round(bulb.surface_area_m2, 2)
    (2.5, 10.0, 196.35)
    """
    return Bulb(radius_m=2.5, length_m=10.0, nose_m=np.array([0.0, 0.0, 3.0]), heading_rad=np.pi)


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

    Examples
    --------
    >>> bulb = pool_scale_bulb()
    >>> bulb.radius_m, bulb.nose_m.tolist()
    (0.5, [-4.0, 0.0, 2.75])
    """
    return Bulb(radius_m=0.5, length_m=5.0, nose_m=np.array([-4.0, 0.0, 2.75]), heading_rad=np.pi)


#: Bulb presets by name: constructors of :class:`Bulb`.
BULB_PRESETS = MappingProxyType({"full_scale": full_scale_bulb, "pool_scale": pool_scale_bulb})


@record
class SurfaceSamples(Record):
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
        for name, shape in (("points_m", (3, m)), ("normals", (3, m)), ("area_m2", (m,))):
            object.__setattr__(self, name, frozen(getattr(self, name), shape, name=name, finite=True))
        object.__setattr__(self, "on_nose", frozen(self.on_nose, (m,), name="on_nose", dtype=bool))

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

    Examples
    --------
    The pool bulb in cells of 5 cm: the weights add up to its area 2πr² + 2πrL:

    >>> samples = sample_surface(pool_scale_bulb(), 0.05)
    >>> samples.count, round(float(samples.area_m2.sum()), 6)
    (6968, 17.27876)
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
        beta_k = k * d_beta
        m_k = max(1, int(np.ceil(2.0 * np.pi * r * np.sin(beta_k) / s)))
        ring_area = 2.0 * np.pi * r * r * (np.cos(beta_k - d_beta / 2) - np.cos(beta_k + d_beta / 2))
        betas.append(np.full(m_k, beta_k))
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


@record
class Clearance(Record):
    """Gap between a spherical vehicle and the ship along a sequence of positions: the bulb,
    and the hull it joins, modelled as the hull plane (:meth:`Bulb.hull_distance_m`).

    Attributes
    ----------
    clearance_m : (N,)
        The smaller of the signed distances from the vehicle's centre to the bulb and to the
        hull plane, minus the vehicle's radius, m; negative means the vehicle overlaps the
        ship.
    min_m : float
        Smallest clearance, m.
    argmin : int
        Index of the first position with the smallest clearance.
    to_hull : bool
        Whether that smallest gap is to the hull plane (nearer than the bulb there).
    """

    clearance_m: np.ndarray
    min_m: float
    argmin: int
    to_hull: bool = False

    def __post_init__(self) -> None:
        n = np.shape(self.clearance_m)[0]
        gap = frozen(self.clearance_m, (n,), name="clearance_m", finite=True)
        object.__setattr__(self, "clearance_m", gap)
        object.__setattr__(self, "min_m", float(self.min_m))
        object.__setattr__(self, "argmin", int(self.argmin))
        object.__setattr__(self, "to_hull", bool(self.to_hull))


def clearance(
    bulb: Bulb, position_m: np.ndarray, vehicle_radius_m: float = ODIN_RADIUS_M
) -> Clearance:
    """Clearance between a spherical vehicle and the ship at each position: the bulb and
    the hull it joins.

    For a ball of radius R about b outside the bulb, the nearest point of the bulb is
    d(b) from b (d: :meth:`Bulb.signed_distance_m`), so the gap between ball and bulb is
    exactly d(b) − R; a negative value is an overlap. The ship's hull is the half-space aft
    of the hull plane, h(b) from b (:meth:`Bulb.hull_distance_m`), and the gap to the ship
    is min(d(b), h(b)) − R: a vehicle carried past the bulb into the ship (a current setting
    towards it) is a contact too, as the plan's own rule has it (the survey legs keep ODIN's
    hull the margin ahead of that plane).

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

    Examples
    --------
    ODIN 1 m ahead of the pool bulb's tip (x = −4.5 m), level with its axis:

    >>> gap = clearance(pool_scale_bulb(), np.array([[-5.5], [0.0], [2.75]]))
    >>> round(gap.min_m, 6)
    0.68

    Beside the cylinder 0.5 m ahead of the hull plane (x = 1 m), 2 m to starboard of it:
    the hull is the nearer, 0.5 − 0.32 m away.

    >>> gap = clearance(pool_scale_bulb(), np.array([[0.5], [2.0], [2.75]]))
    >>> round(gap.min_m, 6), gap.to_hull
    (0.18, True)
    """
    pos = np.asarray(position_m, dtype=float)
    if pos.ndim != 2 or pos.shape[0] != 3 or pos.shape[1] == 0:
        raise ValueError(f"position_m: expected shape (3, N) with N >= 1, got {pos.shape}")
    radius = _finite_float(vehicle_radius_m, "vehicle_radius_m", 0.0, strict=False)
    to_bulb = bulb.signed_distance_m(pos) - radius
    to_hull = bulb.hull_distance_m(pos) - radius
    gap = np.minimum(to_bulb, to_hull)
    k = int(np.argmin(gap))
    return Clearance(clearance_m=gap, min_m=float(gap[k]), argmin=k,
                     to_hull=bool(to_hull[k] < to_bulb[k]))
