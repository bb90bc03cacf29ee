"""Allocation: wrenches (6, K) → thrusts (n, K) of a :class:`~odinc.model.thrusters.ThrusterLayout`
(the paper's Section 3.1, Algorithm 1 step 7; spec Section 5).

:func:`allocate_pinv` is the minimum-norm ζ = T⁺σ that ODIN computes on board;
:func:`allocate_bounded` the least-squares solution within every thruster's range. A thrust
outside its curve's range is *saturation*: reported (:func:`saturation`), never silently
clipped. Wrench norms and tolerances mix units: 1 N·m of moment weighs as 1 N of force.
"""

from __future__ import annotations

import numpy as np

from odinc._numeric import NamedRows
from odinc._record import record
from odinc.model.thrusters import (
    ThrusterLayout,
    as_columns,
    factorise,
    restore_columns,
    unreachable_wrenches,
)

#: A wrench component (N, or N·m for moments) smaller than this is nothing a thruster
#: resolves: the tolerance of "the thrusters can produce this wrench".
REACH_TOLERANCE = 1e-6

# A thrust that a solver leaves this far outside its range (N) is rounding, and clipped.
_CLIP_TOLERANCE_N = 1e-9


def allocate_pinv(layout: ThrusterLayout, wrench) -> np.ndarray:
    """Minimum-norm allocation ζ = T_w⁺ σ over the working thrusters (spec Section 5).

    T_w is T without the failed thrusters' columns; their thrusts are exactly 0. Where σ
    is in range(T_w) this is the exact solution of T ζ = σ of least ‖ζ‖ (ζ orthogonal to
    the null space), as ODIN computes on board; where it is not (a lost DOF), the
    least-squares one. Thrust ranges are ignored: see :func:`saturation`.

    Parameters
    ----------
    wrench : (6, K) or (6,)
        σ = (X, Y, Z, K, M, N), N and N·m.

    Returns
    -------
    (n, K) or (n,)
        Thrusts, N.
    """
    sigma, single = as_columns(wrench, 6, "wrench")
    working = layout.working
    pinv = factorise(layout.thrust_matrix[:, working]).pinv
    product = pinv @ sigma
    product += 0.0  # turns −0.0 into 0.0 for the CSV files (in place: no third array)
    if np.all(working):
        return restore_columns(product, single)
    thrust = np.zeros((layout.count, sigma.shape[1]))
    thrust[working] = product
    return restore_columns(thrust, single)


def allocate_bounded(layout: ThrusterLayout, wrench, *, first_sample: int = 0) -> np.ndarray:
    """Least-squares allocation within every thruster's thrust range.

    For each wrench σ this returns the ζ of least ‖ζ‖ among the minimisers of
    ‖T ζ − σ‖ subject to ``thrust_min_n ≤ ζ ≤ thrust_max_n`` for the working thrusters
    and ζ = 0 for the failed ones (spec Section 5, ``allocation: bounded``). So:

    * where the pinv solution already lies within the ranges it is returned unchanged
      (bit for bit): it minimises the residual over all ζ and has the least norm;
    * where σ is achievable within the ranges, the result realises it exactly and is the
      least-norm such thrust vector;
    * otherwise the residual T ζ − σ is the smallest possible (1 N·m weighing as 1 N),
      and :func:`wrench_residual` tells how much of σ is missing.

    The result never leaves the ranges. Columns whose pinv solution leaves a range are
    solved one by one (a small constrained least-squares problem each, not
    vectorisable): a bounded-variable least-squares solve (``scipy.optimize.lsq_linear``,
    BVLS) gives a minimiser ζ* and so the achievable wrench T ζ*; the least-norm thrust
    vector with that wrench within the ranges is then a least-distance problem over the
    null space, solved by Lawson & Hanson's NNLS reduction (*Solving Least Squares
    Problems*, ch. 23). "Exactly" means to rounding: a solver's answer up to 1e-9 N
    outside a range is clipped back. In a nearly degenerate layout (singular values of T
    near 1e-10) NNLS can be less accurate than that; the thrusts then go from ζ* towards
    its answer only as far as the ranges allow: the same wrench, a norm between the two.

    Parameters
    ----------
    wrench : (6, K) or (6,)
        N and N·m.
    first_sample : int
        The number of the first column in the whole schedule (the errors name samples
        by it: :func:`odinc.compiler.thrusts.summary.thrust_summary` allocates in blocks).

    Returns
    -------
    (n, K) or (n,)
        Thrusts, N, each within its curve's range.

    Raises
    ------
    RuntimeError
        If BVLS or NNLS reports failure (it names the sample).
    """
    sigma, single = as_columns(wrench, 6, "wrench")
    thrust = allocate_pinv(layout, sigma)
    low, high = layout.thrust_min_n[:, None], layout.thrust_max_n[:, None]
    outside = np.flatnonzero(np.any((thrust < low) | (thrust > high), axis=0))
    if outside.size:
        # A thruster whose range is the single point 0 N is as good as failed.
        active = layout.working & (layout.thrust_max_n > layout.thrust_min_n)
        matrix = layout.thrust_matrix[:, active]
        low_a, high_a = layout.thrust_min_n[active], layout.thrust_max_n[active]
        null = factorise(matrix).null_basis
        for k in outside:
            thrust[:, k] = 0.0
            if matrix.shape[1]:
                column = _bounded_column(
                    matrix, null, low_a, high_a, sigma[:, k], first_sample + int(k)
                )
                # The solvers' rounding (±1e-13 N where the thrust is 0) is no thrust: it
                # commanded the dead band's edge, ±0.4 V, flipping sign from sample to
                # sample (found by an attack). Within the tolerance they are trusted to,
                # and where 0 N is in the range, it is 0.
                tiny = (np.abs(column) <= _CLIP_TOLERANCE_N) & (low_a <= 0.0) & (high_a >= 0.0)
                column[tiny] = 0.0
                thrust[active, k] = column
    return restore_columns(thrust, single)


def _bounded_column(matrix, null, low, high, sigma, k) -> np.ndarray:
    """Least-norm minimiser of ‖A ζ − σ‖ over low ≤ ζ ≤ high, for one wrench (m,)."""
    from scipy.optimize import lsq_linear, nnls

    # BVLS stops after m iterations by default, too few for some active-set paths.
    result = lsq_linear(
        matrix, sigma, bounds=(low, high), method="bvls", tol=1e-12, max_iter=100 * len(low)
    )
    if result.status <= 0:
        raise RuntimeError(
            f"bounded allocation of sample {k}: BVLS did not converge "
            f"(status {result.status}: {result.message})"
        )
    best = np.clip(result.x, low, high)
    d = null.shape[1]
    if d == 0:
        return best + 0.0
    # All minimisers share the wrench A ζ* (the projection of σ onto the convex set of
    # achievable wrenches is unique): they are ζ_r + N w, with ζ_r = ζ* − N Nᵀζ* the
    # row-space part (computed without A⁺, which would amplify rounding by 1/s_min) and
    # ‖ζ‖² = ‖ζ_r‖² + ‖w‖². So minimise ‖w‖ subject to low ≤ ζ_r + N w ≤ high: a
    # least-distance problem G w ≥ h, reduced to NNLS (Lawson & Hanson, ch. 23).
    coords = null.T @ best
    row_part = best - null @ coords
    # w = Nᵀζ* is feasible up to rounding; the slack keeps it so.
    slack = 1e-12 * max(1.0, float(np.max(np.abs(np.concatenate([low, high])))))
    g = np.concatenate([-null, null])
    h = np.concatenate([row_part - high, low - row_part]) - slack
    e = np.vstack([g.T, h[None, :]])
    target = np.zeros(d + 1)
    target[d] = 1.0
    try:
        u, _ = nnls(e, target, maxiter=50 * e.shape[1])
    except RuntimeError as error:  # scipy raises when it runs out of iterations
        raise RuntimeError(
            f"bounded allocation of sample {k}: NNLS of the least-norm step failed: {error}"
        ) from error
    r = e @ u - target
    if abs(r[d]) < 1e-12:
        # NNLS finds the ranges infeasible around ζ*: rounding has emptied a feasible
        # set that is, to rounding, the single point ζ*.
        return best + 0.0
    # NNLS's least-norm point: within the ranges up to rounding (clip it; the wrench
    # moves by ‖A‖·1e-9 N at most), or, in a degenerate layout where NNLS is less
    # accurate than that, go from ζ* towards it along the null space (the wrench stays
    # A ζ*) as far as the ranges allow.
    step = null @ (-r[:d] / r[d] - coords)
    candidate = best + step
    if np.all(candidate >= low - _CLIP_TOLERANCE_N) and np.all(
        candidate <= high + _CLIP_TOLERANCE_N
    ):
        return np.clip(candidate, low, high) + 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(
            step > 0,
            (high + slack - best) / step,
            np.where(step < 0, (low - slack - best) / step, 1.0),
        )
    t = float(np.clip(np.min(room, initial=1.0), 0.0, 1.0))
    return np.clip(best + t * step, low, high) + 0.0


def allocate(layout: ThrusterLayout, wrench, method: str = "pinv", *,
             first_sample: int = 0) -> np.ndarray:
    """Allocate with the mission's method: ``"pinv"`` or ``"bounded"`` (spec 3.2).

    Parameters
    ----------
    wrench : (6, K) or (6,)
    method : {"pinv", "bounded"}
    first_sample : int
        See :func:`allocate_bounded`.

    Returns
    -------
    (n, K) or (n,)
        Thrusts, N.
    """
    if method == "pinv":
        return allocate_pinv(layout, wrench)
    if method == "bounded":
        return allocate_bounded(layout, wrench, first_sample=first_sample)
    raise ValueError(f"allocation method must be 'pinv' or 'bounded', got {method!r}")


def wrench_residual(layout: ThrusterLayout, thrust_n, wrench) -> np.ndarray:
    """T ζ − σ: what the thrusts produce minus what was asked, N and N·m.

    Failed thrusters contribute nothing whatever their entry in ``thrust_n``.

    Parameters
    ----------
    thrust_n : (n, K) or (n,)
    wrench : (6, K) or (6,)

    Returns
    -------
    (6, K) or (6,)
    """
    thrust, single = as_columns(thrust_n, layout.count, "thrust_n")
    sigma, _ = as_columns(wrench, 6, "wrench")
    produced = layout.thrust_matrix[:, layout.working] @ thrust[layout.working]
    return restore_columns(produced - sigma, single)


def unrealisable(layout: ThrusterLayout, wrench, tolerance_n: float = 1e-6) -> np.ndarray | bool:
    """True for each wrench the working thrusters cannot produce at any thrust.

    A wrench is unrealisable when its component outside range(T_w) — the residual of the
    pinv allocation, equivalently its projection on :func:`unreachable_wrenches` —
    exceeds ``tolerance_n`` in some component. Thrust ranges are not considered here
    (that is saturation); the caller names the lost components with :func:`lost_dofs`.

    Parameters
    ----------
    wrench : (6, K) or (6,)
        N and N·m.
    tolerance_n : float
        Per component: N for X, Y, Z and N·m for K, M, N.

    Returns
    -------
    (K,) bool, or a bool for a single wrench
    """
    sigma, single = as_columns(wrench, 6, "wrench")
    basis = unreachable_wrenches(layout)
    missing = basis @ (basis.T @ sigma)
    bad = np.any(np.abs(missing) > tolerance_n, axis=0)
    return bool(bad[0]) if single else bad


@record
class SaturationReport(NamedRows):
    """Every (thruster, sample) where a requested thrust is outside its curve's range.

    Entries are in chronological order (by sample, then thruster). All arrays have the
    same length E (0 when nothing saturates).

    Attributes
    ----------
    thruster_index : (E,) int
    thruster_name : tuple of str, length E
    sample_index : (E,) int
        Column of the thrust array (the caller maps it to a time).
    thrust_n : (E,)
        Requested thrust, N.
    thrust_min_n, thrust_max_n : (E,)
        The range the thruster's curve can produce, N.
    """

    NAMES = "thruster_name"
    WHAT = "saturation report"
    INTS = frozenset({"thruster_index", "sample_index"})

    thruster_index: np.ndarray
    thruster_name: tuple[str, ...]
    sample_index: np.ndarray
    thrust_n: np.ndarray
    thrust_min_n: np.ndarray
    thrust_max_n: np.ndarray


def saturation(layout: ThrusterLayout, thrust_n) -> SaturationReport:
    """List every thrust outside its curve's range (spec Section 5).

    Failed thrusters are checked too: an allocation never gives them thrust, so an entry
    for one means the thrusts did not come from this layout's allocation.

    Parameters
    ----------
    thrust_n : (n, K) or (n,)
        N; a single ``(n,)`` vector is sample 0.

    Returns
    -------
    SaturationReport
    """
    thrust, _ = as_columns(thrust_n, layout.count, "thrust_n")
    low, high = layout.thrust_min_n, layout.thrust_max_n
    mask = (thrust < low[:, None]) | (thrust > high[:, None])
    sample, index = np.nonzero(mask.T)  # transposed: chronological order
    return SaturationReport(
        thruster_index=index,
        thruster_name=tuple(layout.names[i] for i in index),
        sample_index=sample,
        thrust_n=thrust[index, sample],
        thrust_min_n=low[index],
        thrust_max_n=high[index],
    )
