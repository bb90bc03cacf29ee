"""The drive roots' refinement (Eq. 18's breakpoints): regula falsi (Illinois) on many
sign-changing brackets at once, or on a few one float at a time, with the same iterates bit
for bit."""

from __future__ import annotations

import math

import numpy as np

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
