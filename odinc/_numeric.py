"""Numerical helpers every stage shares: frozen arrays, angle wrapping, time grids, and the
one tolerance for "the same instant"."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

#: Two times closer than this (s) are the same instant: knots, restarts, breakpoints and
#: sample grids are merged at this tolerance everywhere.
SAME_INSTANT_S = 1e-9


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
    return s[np.concatenate([[True], s[1:] != s[:-1]])]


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


def freeze_named_rows(record, names_field: str, what: str, dtypes: Mapping[str, type]) -> None:
    """In a record's ``__post_init__``: a tuple of E names and one (E,) array per name.

    ``names_field`` becomes a tuple; each field of ``dtypes`` becomes ``frozen`` as that
    dtype with shape (E,), its errors named ``"{what}: {field}"``.
    """
    names = tuple(getattr(record, names_field))
    object.__setattr__(record, names_field, names)
    for field, dtype in dtypes.items():
        arr = frozen(getattr(record, field), (len(names),), name=f"{what}: {field}", dtype=dtype)
        object.__setattr__(record, field, arr)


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


#: Up to this many brackets, :func:`refine_roots` iterates on floats (:func:`_refine_few`).
FEW_BRACKETS = 32


def refine_roots(fun, lo, hi, f_lo, f_hi, tol: float, max_iter: int = 200, groups=None) -> np.ndarray:
    """Roots of ``fun`` in sign-changing brackets [lo, hi], all brackets at once.

    ``fun(x, which)`` is the function at the points ``x`` of the brackets ``which`` (a
    mask of the brackets). Each bracket's iterates do not depend on the others, so the
    brackets of many legs may be refined together: with ``groups`` (a group id per
    bracket, e.g. its leg) every bracket of a group that still has an open one is
    evaluated, as when the group is refined alone; without, only the open ones.

    The Illinois variant of regula falsi (superlinear, never leaves its bracket); a
    bisection step replaces any step that would not shrink the bracket, so the worst
    case is bisection. A bracket is done when it is narrower than ``tol`` (s),
    when its iterate moves by less than that, or when the value there is exactly zero.
    """
    lo, hi, f_lo, f_hi = (np.array(a, dtype=float) for a in (lo, hi, f_lo, f_hi))
    if lo.size <= FEW_BRACKETS:
        return _refine_few(fun, lo.tolist(), hi.tolist(), f_lo.tolist(), f_hi.tolist(), tol, max_iter,
                           None if groups is None else np.asarray(groups).tolist())
    if groups is not None:  # group ids 0..G-1, so that a group's "still open" is a table lookup
        _, group = np.unique(groups, return_inverse=True)
        group = group.reshape(-1)
        still_open = np.zeros(int(group.max(initial=-1)) + 1, dtype=bool)
    done = np.zeros(lo.size, dtype=bool)
    root = 0.5 * (lo + hi)
    last = np.zeros(lo.size, dtype=int)  # -1: lo was replaced last, +1: hi
    for _ in range(max_iter):
        done |= (hi - lo) <= tol
        if np.all(done):
            break
        with np.errstate(divide="ignore", invalid="ignore"):  # closed brackets: unused
            c = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        c = np.where((c > lo) & (c < hi), c, 0.5 * (lo + hi))
        active = ~done
        if groups is None:
            which = active
        else:  # np.isin(groups, groups[active])
            still_open[:] = False
            still_open[group[active]] = True
            which = still_open[group]
        f_c = np.zeros(lo.size)
        f_c[which] = fun(c[which], which)
        moved = np.abs(c - root)
        root = np.where(active, c, root)
        done |= active & ((f_c == 0.0) | (moved <= tol))
        active &= ~done
        to_lo = active & (np.sign(f_c) == np.sign(f_lo))
        to_hi = active & ~to_lo
        f_hi = np.where(to_lo & (last == -1), 0.5 * f_hi, f_hi)
        f_lo = np.where(to_hi & (last == 1), 0.5 * f_lo, f_lo)
        lo = np.where(to_lo, c, lo)
        f_lo = np.where(to_lo, f_c, f_lo)
        hi = np.where(to_hi, c, hi)
        f_hi = np.where(to_hi, f_c, f_hi)
        last = np.where(to_lo, -1, np.where(to_hi, 1, last))
    else:
        raise RuntimeError("drive root refinement did not converge")
    return root


def _refine_few(fun, lo: list, hi: list, f_lo: list, f_hi: list, tol: float, max_iter: int,
                groups: list | None) -> np.ndarray:
    """:func:`refine_roots` on a few brackets, one float at a time: each step is the array
    version's arithmetic on each bracket (the same IEEE operations, so the same iterates,
    bit for bit, and the same points passed to ``fun``), without numpy's cost per call."""
    n = len(lo)
    done = [False] * n
    root = [0.5 * (a + b) for a, b in zip(lo, hi)]
    last = [0] * n  # -1: lo was replaced last, +1: hi
    for _ in range(max_iter):
        done = [d or (b - a) <= tol for d, a, b in zip(done, lo, hi)]
        if all(done):
            break
        c = []
        for a, b, fa, fb in zip(lo, hi, f_lo, f_hi):
            den = fb - fa
            x = (a * fb - b * fa) / den if den != 0.0 else math.nan  # numpy: ±inf or nan
            c.append(x if a < x < b else 0.5 * (a + b))
        active = [not d for d in done]
        if groups is None:
            which = active
        else:
            still_open = {g for g, on in zip(groups, active) if on}
            which = [g in still_open for g in groups]
        mask = np.array(which, dtype=bool)
        f_c = [0.0] * n
        values = fun(np.array([x for x, w in zip(c, which) if w], dtype=float), mask)
        for i, v in zip(np.flatnonzero(mask).tolist(), np.asarray(values, dtype=float).tolist()):
            f_c[i] = v
        for i in range(n):
            if not active[i]:
                continue
            x, fx = c[i], f_c[i]
            moved = abs(x - root[i])
            root[i] = x
            if fx == 0.0 or moved <= tol:
                done[i] = True
                continue
            if _sign(fx) == _sign(f_lo[i]):  # to lo
                if last[i] == -1:
                    f_hi[i] = 0.5 * f_hi[i]
                lo[i], f_lo[i], last[i] = x, fx, -1
            else:
                if last[i] == 1:
                    f_lo[i] = 0.5 * f_lo[i]
                hi[i], f_hi[i], last[i] = x, fx, 1
    else:
        raise RuntimeError("drive root refinement did not converge")
    return np.array(root, dtype=float)


def _sign(x: float) -> float:
    """np.sign of a float (nan for nan, which equals nothing)."""
    return 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0 if x == 0.0 else math.nan
