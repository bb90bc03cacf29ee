"""The refined schedule's layout: plateaus held on the schedule's clock, their splits, the
knots of a ramp-and-plateau schedule, and the Gram matrix of the plateaus' trapezoids
(the minimum-norm metric of :mod:`odinc.compiler.shooting`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from odinc._numeric import SAME_INSTANT_S, readonly
from odinc._record import Record, record
from odinc.compiler.schedule.plateaus import Plateau, Schedule

#: Shortest held part of a split plateau, s.
MIN_SPLIT_HELD_S = 0.05
#: At most this many plateaus in a leg from ``max_plateau_s`` splits (a leg's own Eq. 18
#: plateaus are never merged; the fit's extra splits come on top, a few at most). A leg's
#: unknowns are 6 per plateau, its Jacobian batch flew (until the variational equations of
#: issue #23) 12 runs per plateau over the whole leg, each run carrying two knots per
#: plateau: bounded here, the fit's memory is linear in the leg's length and its time too (a one-hour hold is split into 64 parts of 55 s,
#: not 1242 of 2 s: 31 parts of 2 s at either end and one long part between). 64 parts keep
#: 2 s parts throughout up to a 3 min leg at the default ramp.
MAX_LEG_PLATEAUS = 64


@record
class PlateauLayout(Record):
    """The plateaus to solve for: held on [start_s[p], end_s[p]] (schedule time), joined
    by ramps (start_s[p + 1] = end_s[p] + ramp_s), the first after a ramp from zero at 0
    and the last followed by a ramp to zero."""

    start_s: np.ndarray  # (P,)
    end_s: np.ndarray  # (P,)
    value: np.ndarray  # (6, P) Eq. 18 values
    leg: np.ndarray  # (P,) int
    source: np.ndarray  # (P,) int: the Eq. 18 plateau it comes from
    ramp_s: float


def split_held(start: float, end: float, pieces: int, ramp_s: float) -> list[tuple[float, float]]:
    """A held interval cut into ``pieces`` equal held parts with ramps between."""
    held = (end - start - (pieces - 1) * ramp_s) / pieces
    out = [(start + k * (held + ramp_s), start + k * (held + ramp_s) + held) for k in range(pieces)]
    out[-1] = (out[-1][0], end)  # the ends exactly as given (knots of the schedule)
    return out


def plateau_layout(schedule: Schedule, n_legs: int, max_plateau_s: float | None,
                   means: Callable[[int, np.ndarray], np.ndarray] | None = None) -> PlateauLayout:
    """The plateaus to fit: the schedule's, those held longer than ``max_plateau_s`` split
    into equal parts joined by ramps, and a leg's single plateau split in two.

    ``means(p, cuts)`` gives the Eq. 18 values (6, n) of plateau p's plan interval cut at
    ``cuts`` (n + 1,); with it, the parts of a ``max_plateau_s`` split start from the means
    of σ over their own plan intervals (the split ramps centred on the cuts, which keeps
    each part's impulse), without it from the plateau's value.
    """
    r = schedule.ramp_s
    # The held times, exactly as knots of the schedule (plateau_times_s recomputes them
    # and may differ in the last bit).
    times = schedule.plateau_times_s
    knots = schedule.t_s
    near = np.clip(np.searchsorted(knots, times), 1, knots.size - 1)
    closer = np.where(np.abs(knots[near - 1] - times) <= np.abs(knots[near] - times), near - 1, near)
    times = np.where(np.abs(knots[closer] - times) <= SAME_INSTANT_S, knots[closer], times)
    counts = _split_counts(times, [p.leg_index for p in schedule.plateaus], max_plateau_s, r)
    pieces = []  # (start, end, source)
    for p, (a, b) in enumerate(times):
        n = int(counts[p])
        parts = split_parts(float(a), float(b), n, r, max_plateau_s)
        if n > 1 and means is not None:
            plateau = schedule.plateaus[p]
            # Schedule time -> plan time on the held interval: insert holds the plan's
            # interval with the same length, centred runs ramp_s/2 behind the plan.
            shift = (plateau.t0_s - a) if schedule.mode == "insert" else -0.5 * r
            inner = [0.5 * (parts[k][1] + parts[k + 1][0]) + shift for k in range(n - 1)]
            cuts = np.array([plateau.t0_s, *inner, plateau.t1_s])
            values = means(p, cuts)
            pieces += [(s, e, p, values[:, k]) for k, (s, e) in enumerate(parts)]
        else:
            pieces += [(s, e, p, schedule.plateaus[p].wrench) for s, e in parts]
    legs = np.array([schedule.plateaus[src].leg_index for _, _, src, _ in pieces])
    # A leg with one plateau has 6 unknowns for 12 end conditions: split it in two.
    by_leg: dict[int, list] = {}  # each leg's pieces in order (one pass: 5000 legs took 1.9 s)
    for pc, lg in zip(pieces, legs.tolist()):
        by_leg.setdefault(lg, []).append(pc)
    out = []
    for leg in range(n_legs):
        mine = by_leg.get(leg, [])
        if len(mine) == 1:
            s, e, src, value = mine[0]
            if e - s - r >= 2.0 * MIN_SPLIT_HELD_S:
                mine = [(a, b, src, value) for a, b in split_held(s, e, 2, r)]
        out += mine
    sources = np.array([p for _, _, p, _ in out], dtype=int)
    return PlateauLayout(
        start_s=np.array([a for a, _, _, _ in out]),
        end_s=np.array([b for _, b, _, _ in out]),
        value=np.stack([v for _, _, _, v in out], axis=1),
        leg=np.array([schedule.plateaus[p].leg_index for p in sources], dtype=int),
        source=sources,
        ramp_s=r,
    )


def _pieces(held_s: np.ndarray, max_plateau_s: float, ramp_s: float) -> np.ndarray:
    """Parts (P,) int of plateaus held ``held_s`` (P,) split to at most ``max_plateau_s``
    each (ramps carved out of the held time, no part held less than MIN_SPLIT_HELD_S)."""
    n = np.where(held_s > max_plateau_s,
                 np.ceil((held_s + ramp_s) / (max_plateau_s + ramp_s)), 1.0)
    # The most parts that keep MIN_SPLIT_HELD_S each: held − (n − 1) r ≥ n MIN_SPLIT_HELD_S.
    most = np.floor((held_s + ramp_s) / (MIN_SPLIT_HELD_S + ramp_s))
    return np.maximum(1, np.minimum(n, most)).astype(int)


def split_parts(start: float, end: float, pieces: int, ramp_s: float,
                max_plateau_s: float | None) -> list[tuple[float, float]]:
    """A held interval cut into ``pieces`` parts with ramps between: equal parts when that
    keeps them within ``max_plateau_s`` (or without it), else graded: parts of
    ``max_plateau_s`` at both ends (half of them at each) and one long part between.

    Graded parts keep a long leg's ends as finely controlled as a short leg's (its end
    conditions answer the last seconds most, the entry ramp's transient the first) while
    the leg's unknowns stay bounded (:data:`MAX_LEG_PLATEAUS`); the long part keeps its Eq.
    18 mean, which :func:`gram_factor` makes costly to change."""
    equal = (end - start - (pieces - 1) * ramp_s) / pieces
    if pieces <= 2 or max_plateau_s is None or equal <= max_plateau_s:
        return split_held(start, end, pieces, ramp_s)
    fine = pieces - 1
    head = fine // 2
    step = max_plateau_s + ramp_s
    out = [(start + k * step, start + k * step + max_plateau_s) for k in range(head)]
    middle_end = end - (fine - head) * step
    out.append((start + head * step, middle_end))
    out += [(middle_end + ramp_s + k * step, middle_end + ramp_s + k * step + max_plateau_s)
            for k in range(fine - head)]
    out[-1] = (out[-1][0], end)
    return out


def _split_counts(times: np.ndarray, legs: list, max_plateau_s: float | None,
                  ramp_s: float) -> np.ndarray:
    """How many parts (P,) each plateau held over ``times`` (P, 2) is split into: parts of at
    most ``max_plateau_s``, and at most :data:`MAX_LEG_PLATEAUS` plateaus in a leg (where a
    leg would have more, its long plateaus get graded parts, :func:`split_parts`: the fit's
    unknowns per leg, and with them the size of its Jacobians and the runs that give them,
    stay bounded, so that the fit's cost and memory grow linearly with a leg's length;
    issue #25)."""
    held = np.asarray(times[:, 1] - times[:, 0], dtype=float) if len(times) else np.zeros(0)
    if max_plateau_s is None:
        return np.ones(held.size, dtype=int)
    counts = _pieces(held, max_plateau_s, ramp_s)
    legs_arr = np.asarray(legs, dtype=int)
    for leg in np.unique(legs_arr):
        mine = np.flatnonzero(legs_arr == leg)
        extra = counts[mine] - 1
        room = MAX_LEG_PLATEAUS - mine.size  # parts beyond the leg's own Eq. 18 plateaus
        if extra.sum() <= room or extra.sum() == 0:  # nothing to split, or room for it all:
            continue  # a leg over the limit by its own plateaus is refused by the cost check
        # Each long plateau keeps its share of the room (none when the leg's Eq. 18
        # plateaus fill it already).
        share = np.floor(extra * max(room, 0) / extra.sum()).astype(int)
        counts[mine] = 1 + np.minimum(extra, share)
    return counts


def split_plateau(layout: PlateauLayout, leg_index: int, last: bool = False) -> tuple[PlateauLayout, int] | None:
    """The layout with the leg's longest held plateau (or its last one) split in two by a
    centred ramp, and the index of the first piece; None when it is too short (held less
    than ``ramp_s`` + 2 :data:`MIN_SPLIT_HELD_S`)."""
    mine = np.flatnonzero(layout.leg == leg_index)
    held = layout.end_s[mine] - layout.start_s[mine]
    j = held.size - 1 if last else int(np.argmax(held))
    k = int(mine[j])
    if held[j] - layout.ramp_s < 2.0 * MIN_SPLIT_HELD_S:
        return None
    (a0, b0), (a1, b1) = split_held(float(layout.start_s[k]), float(layout.end_s[k]), 2, layout.ramp_s)

    def twice(arr, first, second):
        return np.concatenate([arr[:k], [first, second], arr[k + 1:]])

    return PlateauLayout(
        start_s=twice(layout.start_s, a0, a1),
        end_s=twice(layout.end_s, b0, b1),
        value=doubled(layout.value, k),
        leg=twice(layout.leg, layout.leg[k], layout.leg[k]),
        source=twice(layout.source, layout.source[k], layout.source[k]),
        ramp_s=layout.ramp_s,
    ), k


def doubled(values: np.ndarray, k: int) -> np.ndarray:
    """(6, P + 1): column k twice."""
    return np.concatenate([values[:, :k + 1], values[:, k:]], axis=1)


def ramp_knots(start_s, end_s, values, entry, t0_s):
    """Knot times (relative to t0) and values (6, N) of a ramp from ``entry`` at t0 into
    plateaus held on [start_s, end_s]; a plateau held for no time is one knot."""
    t, w = [0.0], [entry]
    for a, b, x in zip(start_s, end_s, values.T):
        t.append(a - t0_s)
        w.append(x)
        if b - a > 1e-12:
            t.append(b - t0_s)
            w.append(x)
    return np.array(t), np.array(w).T


def knot_owners(layout: PlateauLayout, leg) -> np.ndarray:
    """The value each knot of :func:`ramp_knots` holds for ``leg`` (a ShootingLeg): 0 for
    the entry knot (the predecessor's last plateau, −1 for the first leg's zero start),
    then 1 + k for plateau k of the leg's, once or twice (a plateau held for no time is one
    knot)."""
    p = leg.plateaus
    held = (layout.end_s[p] - layout.start_s[p]) > 1e-12
    return np.concatenate([[0 if leg.entry >= 0 else -1],
                           np.repeat(np.arange(1, p.size + 1), np.where(held, 2, 1))])


def layout_schedule(layout: PlateauLayout, values: np.ndarray, mode: str) -> Schedule:
    r = layout.ramp_s
    t, w = ramp_knots(layout.start_s, layout.end_s, values, np.zeros(6), 0.0)
    t = np.append(t, layout.end_s[-1] + r)
    w = np.concatenate([w, np.zeros((6, 1))], axis=1)
    shift = r * np.arange(1, layout.start_s.size + 1) if mode == "insert" else np.full(
        layout.start_s.size, r)
    # Plateau intervals as Schedule.plateau_times_s reads them: insert holds plateau i
    # from t0 + (i + 1) ramp_s for t1 − t0, centred from t0 + ramp_s to t1.
    t0 = layout.start_s - shift
    t1 = t0 + (layout.end_s - layout.start_s) if mode == "insert" else layout.end_s.copy()
    plateaus = tuple(Plateau(float(a), float(b), readonly(values[:, k]), int(layout.leg[k]))
                     for k, (a, b) in enumerate(zip(t0, t1)))
    return Schedule(readonly(t), readonly(w), plateaus, float(r), mode)


def gram_factor(held_s: np.ndarray, ramp_s: float, long_s: float | None = None) -> np.ndarray:
    """Lower Cholesky factor L (P, P) of the Gram matrix of the plateaus' trapezoids.

    With ``long_s``, a plateau held longer than it (the long middle part of a graded split)
    weighs (held / long_s)² times more: at the low speeds of a hold the drag is quadratic
    and barely damps, so a small change held for an hour drifts the vehicle far (a 0.01 N
    imbalance settles at about 7 mm/s on ODIN), and the least change in the plain L² norm
    spread a leg end's correction over it (a 1 h hold strayed 1.1 m). The weight keeps the
    correction in the fine parts."""
    weight = np.ones_like(held_s) if long_s is None else np.maximum(1.0, held_s / long_s) ** 2
    g = np.diag(weight * (held_s + 2.0 * ramp_s / 3.0))
    idx = np.arange(held_s.size - 1)
    g[idx, idx + 1] = g[idx + 1, idx] = ramp_s / 6.0
    return np.linalg.cholesky(g)


def conditioning(jac: np.ndarray, factor: np.ndarray, metric: np.ndarray) -> float:
    """Smallest over largest singular value of a leg's weighted Jacobian J (L ⊗ W^½)⁻ᵀ
    (``factor`` L its :func:`gram_factor`, ``metric`` W the wrench weight (6,))."""
    lt = np.kron(factor, np.diag(np.sqrt(metric)))
    sv = np.linalg.svd(np.linalg.solve(lt, jac.T).T, compute_uv=False)
    return float(sv[-1] / sv[0]) if sv[0] > 0.0 else 0.0


def restricted(jacobian: np.ndarray, projector: np.ndarray | None) -> np.ndarray:
    """A Jacobian (m, 6P) of plateau values (plateau-major, six components each) acting on
    the range of ``projector`` (6, 6) only: J (I_P ⊗ Π); a copy of J when None."""
    if projector is None:
        return np.array(jacobian, dtype=float)
    plateaus = jacobian.shape[1] // 6
    return jacobian @ np.kron(np.eye(plateaus), projector)
