"""The drive-root scan of a primitive leg from a closed form, the dynamics evaluated only
where the scan's decisions need them (issue #12).

:func:`odinc.compiler.schedule.plateaus.drive_roots` samples each drive at
:data:`~odinc.compiler.schedule.plateaus.ROOT_SCAN_SAMPLES` + 1 points, keeps those above the
rounding level (1e-12 of the largest), and brackets every sign change between kept
neighbours. For a leg of one body-frame flow V (translate, rotate or twist in the body
frame) in closed form, the body velocity is ν = V ṡ and its rate V s̈; a leg of one
earth-frame translation Δ keeps its start attitude R₀, so it is the same with
V = (R₀ᵀ Δ, 0) (and its V̂ is the drive direction (R₀ᵀ Δ̂, 0)). Then (Eq. 15, spec
Section 2) σ − σ_hold = G V s̈ − (F(R, V ṡ) − F(R, 0)); F's velocity terms (Coriolis and
the quadratic drag |ν|ν) are homogeneous of degree two and do not depend on the attitude,
and ṡ ≥ 0, so the drive is

    d(t) = α s̈(t) + β ṡ(t)²,   α = V̂·G V,   β = −V̂·(F(I, V) − F(I, 0)).

That closed form decides every sample far from zero (its sign, and that it is kept). The
samples it cannot decide (within 1e-8 of the largest, or 1e-10 N, of zero), those that
may be the largest, and both ends of every bracket are evaluated exactly, through the
dynamics as the full scan evaluates them, so the brackets, their end values and the
threshold are those of the full scan, bit for bit. Where an exactly evaluated sample
differs from the closed form by more than 1e-10 of the largest (+1e-11 N), the leg is
scanned in full.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from odinc.compiler.plan.flows import PlannedLeg, time_law
from odinc.model.dynamics import VehicleModel, passive_wrench

#: Relative and absolute (N, N·m) width of the band around zero the closed form leaves to
#: the dynamics: a thousand times the threshold's rounding level, far above both rounding
#: errors (~1e-14 of the drive, ~1e-13 N from the restoring terms that cancel).
UNDECIDED_REL, UNDECIDED_ABS = 1e-8, 1e-10
#: Largest difference between the closed form and the dynamics that confirms the form.
AGREE_REL, AGREE_ABS = 1e-10, 1e-11

Evaluate = Callable[[list, list, list], list]


def qualifies(model: VehicleModel, leg: PlannedLeg) -> bool:
    """A leg the closed form describes: one flow over the whole leg, in closed form, a
    body-frame one or an earth-frame translation (its scan grid is then the leg's plain
    ``linspace``)."""
    if len(leg.flows) != 1 or not leg.closed_form or leg.settle_rotation is not None:
        return False
    f = leg.flows[0]
    moves = bool(np.any(f.vector)) if f.frame == "body" else bool(np.any(f.vector[:3]))
    return (moves and model._coefficients.g.shape == (6, 1)
            and f.t0_s <= leg.t0_s and f.t1_s >= leg.t1_s)


def _body_vector(leg: PlannedLeg) -> np.ndarray:
    """V (6,) of a qualifying leg's flow in the body frame: the body twist ξ, or (R₀ᵀ Δ, 0)."""
    f = leg.flows[0]
    if f.frame == "body":
        return f.vector
    return np.concatenate([leg.start_rotation.T @ f.vector[:3], np.zeros(3)])


def closed_form_drives(model: VehicleModel, legs, grid: np.ndarray) -> np.ndarray:
    """d = α s̈ + β ṡ² of legs of one flow (:func:`qualifies`) on their scan grids
    ``grid`` (L, S), (L, S)."""
    vectors = np.array([_body_vector(leg) for leg in legs]).T  # (6, L)
    unit = vectors / np.linalg.norm(vectors, axis=0)
    eye = np.repeat(np.eye(3)[:, :, None], len(legs), axis=2)
    quadratic = passive_wrench(model, eye, vectors) - passive_wrench(model, eye, np.zeros_like(vectors))
    alpha = np.sum(unit * (model._coefficients.g * vectors), axis=0)
    beta = -np.sum(unit * quadratic, axis=0)
    t0 = np.array([leg.flows[0].t0_s for leg in legs])[:, None]
    dur = np.array([leg.flows[0].duration_s for leg in legs])[:, None]
    u_raw = (grid - t0) / dur
    u = np.clip(u_raw, 0.0, 1.0)
    ds, dds = np.empty(u.shape), np.empty(u.shape)
    profiles = np.array([leg.flows[0].profile for leg in legs])
    for name in sorted(set(profiles.tolist())):
        rows = profiles == name
        _, ds[rows], dds[rows] = time_law(name, u[rows])
    inside = (u_raw >= 0.0) & (u_raw <= 1.0)
    sd = np.where(inside, ds / dur, 0.0)
    sdd = np.where(inside, dds / dur**2, 0.0)
    return alpha[:, None] * sdd + beta[:, None] * sd * sd


def _decisive(d: np.ndarray) -> np.ndarray:
    """(L, S) mask: the samples of closed-form drives to evaluate exactly."""
    scale = np.max(np.abs(d), axis=1, keepdims=True)
    band = UNDECIDED_REL * scale + UNDECIDED_ABS
    undecided = np.abs(d) < band
    need = undecided | (np.abs(d) >= scale - band)  # near zero, or maybe the largest
    # Both ends of a sign change between decided neighbours.
    signs = np.where(undecided, 0.0, np.sign(d))
    change = signs[:, 1:] * signs[:, :-1] < 0.0
    need[:, :-1] |= change
    need[:, 1:] |= change
    # Around every run of undecided samples, the decided neighbour on each side (a bracket
    # may span the run).
    edge = undecided[:, 1:] != undecided[:, :-1]
    need[:, :-1] |= edge
    need[:, 1:] |= edge
    few = np.count_nonzero(need, axis=1) < 2  # a lone sample sums otherwise (schedule._legs_drives)
    need[few, :2] = True
    return need


def closed_form_brackets(model: VehicleModel, legs, evaluate: Evaluate, samples: int,
                         batch_points: int):
    """The brackets of the scan of ``samples`` points of legs that :func:`qualifies` (see
    the module): the drive's dynamics are evaluated only where they decide.

    Returns
    -------
    lo, hi, f_lo, f_hi : (B,)
        Each bracket's ends and the drive there, leg by leg in time order.
    leg_of : (B,) int
        The bracket's leg (an index into ``legs``).
    failed : list of int
        The legs the closed form does not describe (scan them in full).
    """
    t0 = np.array([leg.t0_s for leg in legs])
    t1 = np.array([leg.t1_s for leg in legs])
    grid = np.linspace(t0, t1, samples, axis=1)  # each row np.linspace(t0, t1, samples)
    model_d = closed_form_drives(model, legs, grid)
    need = _decisive(model_d)
    picked = [row[np.flatnonzero(mask)] for row, mask in zip(grid, need)]
    exact = np.concatenate(evaluate_in_batches(evaluate, list(legs), picked,
                                     [np.zeros(t.size, dtype=int) for t in picked], batch_points))
    d = model_d.copy()
    d[need] = exact  # row by row, in order, as the picks were listed
    scale = np.max(np.abs(model_d), axis=1, keepdims=True)
    off = np.zeros(d.shape, dtype=bool)
    off[need] = np.abs(exact - model_d[need]) > (AGREE_REL * scale + AGREE_ABS)[np.nonzero(need)[0], 0]
    # A leg too short for distinct samples (sorted_unique would merge some) is scanned in full too.
    failed = np.flatnonzero(np.any(off, axis=1) | np.any(np.diff(grid, axis=1) <= 0.0, axis=1))
    # As the scan: the samples above the rounding level of the row's largest value, and a
    # bracket between each two consecutive ones of opposite sign.
    kept = np.abs(d) > 1e-12 * np.maximum(np.max(np.abs(d), axis=1, keepdims=True), 1e-300)
    kept[failed] = False
    cols = np.arange(d.shape[1])
    last = np.maximum.accumulate(np.where(kept, cols, -1), axis=1)  # last kept sample up to each
    prev = np.concatenate([np.full((d.shape[0], 1), -1), last[:, :-1]], axis=1)
    row, col = np.nonzero(kept & (prev >= 0))
    before = prev[row, col]
    change = np.sign(d[row, col]) != np.sign(d[row, before])
    row, col, before = row[change], col[change], before[change]
    return (grid[row, before], grid[row, col], d[row, before], d[row, col], row, failed.tolist())


def evaluate_in_batches(evaluate: Evaluate, legs, times: list, flow_indices: list, batch_points: int) -> list:
    """``evaluate(legs, times, flow_indices)`` in batches of at most ``batch_points``
    samples (and at least one leg), concatenated back into one list."""
    out: list = []
    first, size = 0, 0
    for j, t in enumerate(times):
        if j > first and size + t.size > batch_points:
            out += evaluate(legs[first:j], times[first:j], flow_indices[first:j])
            first, size = j, 0
        size += t.size
    if first < len(legs):
        out += evaluate(legs[first:], times[first:], flow_indices[first:])
    return out
