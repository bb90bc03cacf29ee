"""The survey camera and what it sees of a bulb (the paper's Section 2.1: "a forward facing
camera ... mounted at the equator of the spherical hull"): a rectangular frustum with a
useful range, and the coverage of a bulb's surface samples along a trajectory.
Frames and shapes are those of :mod:`odinc.model.kinematics` (rotation stacks
``(3, 3, N)``, positions ``(3, N)``).
"""

from __future__ import annotations

from dataclasses import field

import numpy as np

from odinc._numeric import frozen
from odinc._record import Record, record
from odinc.model.bulb import ODIN_RADIUS_M, Bulb, SurfaceSamples

# Pairs (pose, sample) per chunk of coverage: 2¹⁵ pairs make 256 kB float64 work arrays,
# which stay in the L2 cache; much larger chunks spill out of it and run slower.
_COVERAGE_CHUNK_PAIRS = 1 << 15

# Samples further than this from the bulb's surface are not samples of that bulb.
_ON_SURFACE_TOL_M = 1e-6


def _unit(v, name: str) -> np.ndarray:
    v = frozen(v, (3,), name=name, finite=True)
    norm = float(np.linalg.norm(v))
    if norm < 1e-9:
        raise ValueError(f"{name} must be a nonzero vector, got {v.tolist()}")
    return frozen(v / norm, (3,), name=name, finite=True)


@record
class Camera(Record):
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
        position = frozen(self.position_body_m, (3,), name="position_body_m", finite=True)
        object.__setattr__(self, "position_body_m", position)
        object.__setattr__(self, "direction_body", _unit(self.direction_body, "direction_body"))
        fov = frozen(self.fov_rad, (2,), name="fov_rad", finite=True)
        if not np.all((fov > 0.0) & (fov < np.pi)):
            raise ValueError(f"fov_rad: each full angle must lie in (0, π) rad, got {fov.tolist()}")
        object.__setattr__(self, "fov_rad", fov)
        rng = frozen(self.range_m, (2,), name="range_m", finite=True)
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


@record
class Coverage(Record):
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
        object.__setattr__(self, "seen", frozen(self.seen, (m,), name="seen", dtype=bool))
        for name in ("first_seen_index", "view_count"):
            object.__setattr__(self, name, frozen(getattr(self, name), (m,), name=name, dtype=np.int64))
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
    :mod:`odinc.model.bulb`): the tangent plane at p supports the solid, so when o lies
    strictly on its outer side the open segment from o to p lies there too and cannot
    meet the solid; when o lies on the inner side the sample faces away. A point on the
    cylinder hidden behind the nose therefore always faces away from the camera. The
    hull aft of the junction plane and the free surface are not modelled as occluders.

    Vectorised over samples × poses in chunks of poses (about 2¹⁵ pairs each): the camera
    coordinates of every sample at every pose of a chunk are one matrix product. A run of
    equal consecutive poses (a hold: a one-day hold is 864 000 of them) is judged once and
    counted as many times as it repeats, with the index of its first pose.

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

    # Runs of one pose once: ``index`` the first pose of each run, ``repeats`` its length.
    same = np.zeros(n, dtype=bool)
    if n > 1:
        same[1:] = (np.all(pos[:, 1:] == pos[:, :-1], axis=0)
                    & np.all(rot[:, :, 1:] == rot[:, :, :-1], axis=(0, 1)))
    index = np.flatnonzero(~same)
    repeats = np.diff(np.append(index, n))
    rot, pos, n = rot[:, :, index], pos[:, index], index.size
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
        first[new] = index[start + np.argmax(visible[:, new], axis=0)]
        seen |= hit
        count += repeats[sl] @ visible

    area = float(samples.area_m2[seen].sum())
    total = float(samples.area_m2.sum())
    return Coverage(
        seen=seen,
        first_seen_index=first,
        view_count=count,
        seen_area_m2=area,
        fraction=area / total if total > 0.0 else 0.0,
    )
