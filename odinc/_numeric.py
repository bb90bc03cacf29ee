"""Numerical helpers every stage shares: frozen arrays, records of named rows, angle
wrapping, time grids, and the one tolerance for "the same instant"."""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from odinc._record import Record

#: Two times closer than this (s) are the same instant: knots, restarts, breakpoints and
#: sample grids are merged at this tolerance everywhere.
SAME_INSTANT_S = 1e-9
#: The output files print times to 6 decimals (odinc.report.tables): a regular sample
#: closer than this (s) to a knot or a leg end gives way to it, so that no two rows of
#: NAME.thrusters.csv, NAME.reference.csv or ``simulate --csv`` print the same time (a knot
#: 0.3 µs after a 10 Hz sample printed twice as 25.900000).
CSV_TIME_RESOLUTION_S = 1e-6


def sorted_unique(a) -> np.ndarray:
    """The distinct values of ``a`` in ascending order, as ``np.unique`` gives them.

    Written out because ``np.unique`` imports ``numpy.ma`` on first use (numpy 2.x), a
    noticeable part of the start-up of a command such as ``odinc table``.

    Parameters
    ----------
    a : array_like, any shape (flattened)

    Returns
    -------
    (U,)

    Examples
    --------
    >>> sorted_unique([3.0, 1.0, 3.0, 2.0]).tolist()
    [1.0, 2.0, 3.0]
    """
    s = np.sort(np.asarray(a).ravel())
    if s.size == 0:
        return s
    keep = np.concatenate([[True], s[1:] != s[:-1]])
    if s.dtype.kind in "fc":  # NaNs sort last and are one value, as np.unique has them
        nan = np.isnan(s)
        keep[1:] &= ~(nan[1:] & nan[:-1])
    return s[keep]


def frozen(a, shape: tuple[int | None, ...] | None = None, *, name: str = "array",
           dtype=float, finite: bool = False, batch: bool = False,
           reuse_readonly: bool = False) -> np.ndarray:
    """A read-only copy of ``a`` as ``dtype``: the arrays held by frozen stage values.

    Parameters
    ----------
    a : array_like
    shape : tuple of int or None, optional
        The shape ``a`` must have; ``None`` in a place admits any length there.
    name : str
        What the array is, for the error message.
    finite : bool
        Refuse NaN and infinite values.
    batch : bool
        ``shape`` is only the leading part of the shape (trailing batch axes follow).
    reuse_readonly : bool
        Keep ``a`` itself, not a copy, when it is already a read-only array of ``dtype``
        that owns its memory (no writable view of it can exist): the stage that made it
        froze it for the value (a one-day leg's thrusts and voltages, 55 MB each, are not
        copied).

    Raises
    ------
    ValueError
        On a wrong shape or, with ``finite``, a non-finite value (programming errors: the
        mission's values are validated at load).

    Examples
    --------
    >>> v = frozen([1, 2, 3], (3,))
    >>> v.dtype, v.flags.writeable
    (dtype('float64'), False)
    """
    if (reuse_readonly and isinstance(a, np.ndarray) and a.dtype == np.dtype(dtype)
            and not a.flags.writeable and a.base is None):
        arr = a
    else:
        arr = np.array(a, dtype=dtype)
    if shape is not None:
        head = arr.shape[: len(shape)] if batch else arr.shape
        ok = len(head) == len(shape) and all(s is None or s == n for s, n in zip(shape, head))
        if not ok:
            want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name}: expected shape {want}{' (+ batch)' if batch else ''}, "
                             f"got {arr.shape}")
    if finite and arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every value must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


class NamedRows(Record):
    """Base of a record of E named rows, ``@record class R(NamedRows)``: the field named
    :attr:`NAMES` holds E names, every other field an (E,) array, of int for the fields
    in :attr:`INTS`, of float for the rest.

    ``__post_init__`` makes the names a tuple and every array :func:`frozen` with its shape
    checked, in the fields' order, an error naming ``"{WHAT}: {field}"``; ``len(r)`` is E.
    """

    __slots__ = ()
    #: The field of the names.
    NAMES: ClassVar[str] = "names"
    #: What the record is, for the errors.
    WHAT: ClassVar[str] = "named rows"
    #: The fields of int arrays.
    INTS: ClassVar[frozenset[str]] = frozenset()

    def __post_init__(self) -> None:
        names = tuple(getattr(self, self.NAMES))
        object.__setattr__(self, self.NAMES, names)
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if f.name != self.NAMES:
                arr = frozen(getattr(self, f.name), (len(names),), name=f"{self.WHAT}: {f.name}",
                             dtype=int if f.name in self.INTS else float)
                object.__setattr__(self, f.name, arr)

    def __len__(self) -> int:
        return len(getattr(self, self.NAMES))


def readonly(a, dtype=float) -> np.ndarray:
    """A read-only copy of ``a`` as ``dtype`` (:func:`frozen` without checks)."""
    return frozen(a, dtype=dtype)


def wrap_angle(a):
    """Angles (rad) wrapped to [−π, π); arrays of any shape, element-wise.

    Examples
    --------
    >>> float(wrap_angle(3 * np.pi / 2)) == -np.pi / 2
    True
    """
    return np.remainder(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


def euler_difference(a, b) -> np.ndarray:
    """Roll, pitch, yaw ``a`` minus ``b`` (rad, arrays of shape (3, ...)), each wrapped to
    [−π, π), in whichever of ``a``'s two Euler triples is nearer ``b`` in its largest
    component: (φ, θ, ψ) and (φ + π, π − θ, ψ + π) are one rotation (Eq. 1's ZYX angles).

    The difference of the triples as the integrator's quaternions give them (|θ| ≤ π/2)
    and the plan's (which may pitch past ±90°) read 180° where the two rotations are a few
    degrees apart: a pitch of 91° against a flown 66.5° is (180°, 22.5°, 180°) off, and
    (0°, 24.5°, 0°) in the other triple. Where the plain difference is under 90° in every
    component it is returned unchanged (the other triple's roll and yaw differences are then
    over 90°).

    Examples
    --------
    >>> a = np.radians([[0.0], [66.5], [0.0]]); b = np.radians([[180.0], [89.0], [180.0]])
    >>> np.round(np.degrees(euler_difference(a, b)).ravel(), 6).tolist()
    [0.0, 24.5, 0.0]
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    plain = wrap_angle(a - b)
    other = wrap_angle(np.stack([a[0] + np.pi, np.pi - a[1], a[2] + np.pi]) - b)
    nearer = np.max(np.abs(other), axis=0) < np.max(np.abs(plain), axis=0)
    return np.where(nearer, other, plain)


def wrap_angle_float(angle_rad: float) -> float:
    """One angle (rad) wrapped to (−π, π] in plain float arithmetic.

    Examples
    --------
    >>> wrap_angle_float(-math.pi) == math.pi
    True
    """
    a = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if a == -math.pi else a


def merged_times(*grids, tol_s: float = SAME_INSTANT_S) -> np.ndarray:
    """The union of time grids (s), sorted, with instants closer than ``tol_s`` merged
    into the earlier one.

    Returns
    -------
    (T,)

    Examples
    --------
    >>> merged_times([0.0, 1.0], [1.0 + 1e-12, 2.0]).tolist()
    [0.0, 1.0, 2.0]
    """
    t = sorted_unique(np.concatenate([np.asarray(g, dtype=float).ravel() for g in grids]))
    if t.size == 0:
        return t
    return t[np.concatenate([[True], np.diff(t) > tol_s])]


def off_event_samples(grid_s: np.ndarray, events_s: np.ndarray,
                      tol_s: float = SAME_INSTANT_S) -> np.ndarray:
    """The times of ``grid_s`` farther than ``tol_s`` from every time of ``events_s``.

    A regular sample that close to an event (a knot, a leg end) is that event: the caller
    keeps the event's exact time in its place.

    Parameters
    ----------
    grid_s : (G,)
    events_s : (E,)
        Sorted, E ≥ 2.

    Returns
    -------
    (G',)
    """
    i = np.clip(np.searchsorted(events_s, grid_s), 1, events_s.size - 1)
    gap = np.minimum(np.abs(grid_s - events_s[i - 1]), np.abs(events_s[i] - grid_s))
    return grid_s[gap > tol_s]


def polyline_distance(path_m: np.ndarray, points_m: np.ndarray,
                      neighbours: int = 8) -> tuple[np.ndarray, float]:
    """The distance of every point to a polyline, (S,), and the resolution (half the
    longest chord, m) to which it is exact: the nearest point of the chords that touch the
    ``neighbours`` vertices nearest to the point (a nearer chord would have a nearer
    vertex, up to the chord length).

    Parameters
    ----------
    path_m : (3, N)
        The polyline's vertices, in order (N ≥ 1; a densely sampled planned path).
    points_m : (3, S)
    neighbours : int
        How many nearest vertices' chords are searched.

    Examples
    --------
    >>> path = np.array([[0.0, 1.0, 2.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    >>> d, _ = polyline_distance(path, np.array([[0.5, 3.0], [0.2, 0.0], [0.0, 0.0]]))
    >>> d.round(9).tolist()
    [0.2, 1.0]
    """
    from scipy.spatial import cKDTree

    p = np.asarray(path_m, dtype=float).T  # (N, 3)
    f = np.asarray(points_m, dtype=float).T  # (S, 3)
    # Repeated vertices (a hold, a turn on the spot: the same point at every sample) add
    # only zero-length chords, whose nearest point the neighbouring chord has too; left in,
    # a k-d tree of thousands of equal points answers in quadratic time (a 2 h hold took
    # minutes in one uninterruptible call) and they filled the nearest k with one vertex.
    repeated = np.zeros(p.shape[0], dtype=bool)
    repeated[1:] = np.all(p[1:] == p[:-1], axis=1)
    p = p[~repeated]
    if p.shape[0] == 1:
        return np.linalg.norm(f - p[0], axis=1), 0.0
    a, ab = p[:-1], p[1:] - p[:-1]  # chords (N − 1, 3)
    length2 = np.einsum("ij,ij->i", ab, ab)
    k = min(neighbours, p.shape[0])
    _, near = cKDTree(p).query(f, k=k)  # (S, k) nearest vertices
    near = np.atleast_2d(near).reshape(f.shape[0], k)
    chords = np.concatenate([near - 1, near], axis=1).clip(0, a.shape[0] - 1)  # (S, 2k)
    u = np.einsum("skj,skj->sk", f[:, None, :] - a[chords], ab[chords]) / np.where(
        length2[chords] > 0, length2[chords], 1.0)
    closest = a[chords] + np.clip(u, 0.0, 1.0)[:, :, None] * ab[chords]
    d = np.linalg.norm(f[:, None, :] - closest, axis=2).min(axis=1)
    return d, 0.5 * float(np.sqrt(length2.max()))
