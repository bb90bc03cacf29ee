"""The shooting fit's solves leg by leg (:mod:`odinc.compiler.shooting`): every leg end
reached in order, since a leg's entry is its predecessor's last plateau; with tracking, each
chunk of consecutive legs tracked (:mod:`odinc.compiler.shooting.tracking`) as soon as its
legs are solved, and every leg end reached again, in order, from the tracked values.

A chunk's tracking goes to the fit's pool when its last leg is solved, so that with
``--workers`` it is flown while this process solves the next legs, and the legs of a chunk
whose tracking is back are solved again in between. Which finished first changes only the
order of the work, never what a step reads: the first solves read and write the fit's
values, the second ones their own array, the chunks are fixed before the first solve, and a
chunk's tracking gets a copy of the values when it is sent; a leg split in either pass
(its last plateau in two pieces of the same value) changes the layout of its own plateaus
only, and the later legs' indices, which no pending job reads; so every pool gives the same
bits (docs/design/shooting.md, *Workers*).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from odinc.compiler.shooting.flights import leg_jacobian, relaid_leg
from odinc.compiler.shooting.layout import doubled, split_plateau
from odinc.compiler.shooting.solve import FirstStep, LegSettings, Solved, solve_leg
from odinc.integrate.executors import JobPool

if TYPE_CHECKING:
    from odinc.compiler.shooting.fit import Tolerance, _Fit

#: Extra splits of a leg that cannot reach its end with the plateaus it has.
MAX_RETRY_SPLITS = 2
#: With tracking, the first solves stop once a leg end is within this (m, or its
#: equivalent in the other residuals scaled by the aim, as
#: :data:`~odinc.compiler.shooting.solve.COARSE_ABOVE`, but no looser than the required
#: 0.05° and 0.05°/s: :func:`_first_aim`). The tracking pass moves a leg's
#: plateaus by centimetres and removes its end residual to first order with its step, and
#: the solves after the pass reach the aim from there; so the last steps to the aim are
#: taken once, after the pass, instead of before it too. On the full survey: 553 leg
#: flights instead of 666, the same deviations. Looser was worse: from 3 mm the tracking
#: starts far enough off that the worst of 25 random missions strayed 23.9 mm instead of
#: 20.5 mm, and from 1 cm TWO_LEGS's first leg 13.4 mm instead of 12.7 mm.
FIRST_AIM_M = 1e-3
#: Runs of a chunk's first tracking round at most (a chunk is one job of the pool).
CHUNK_RUNS = 600
#: The repair pass takes a leg over the deviation limit whose tracking carries at most this
#: much (column-seconds: the leg's duration times its 6 P + 1 columns of the variational
#: equations): a 20 min hold's, 1200.9 s with its entry ramp and 65 plateaus (the 64 of
#: `MAX_LEG_PLATEAUS` and its last split once more at the start), with 1 % to spare (the bound
#: first assumed 1200 s and 64 plateaus, and the 20 min hold itself fell outside it: a
#: review found it). The long legs
#: over the limit are holds whose entry ramp kicks them, barely damped at rest: an attack
#: found a two-minute hold refused (55.7 mm) when the bound was 150 columns (24 plateaus),
#: set when the tracking flew forward differences. Repaired (CPU of the compile, before →
#: after): 120 s 55.7 → 4.3 mm (0.40 → 0.86 s), 300 s 107 → 9.8 mm (0.61 → 1.56 s), 600 s
#: 124 → 8.7 mm (0.88 → 4.0 s), 1200 s 140 → 7.7 mm (1.8 → 4.9 s). A 1 h hold is left
#: alone: its repair took 13.9 s for 134 → 126 mm in the pass's six steps (20 s and 9.4 mm
#: with 14), past issue #25's 10 s for it.
REPAIR_WORK_S = 1.01 * 1200.9 * (6 * 65 + 1)


class Counters:
    """The fit's tally, shared by its phases (one fit's, so mutable, like survey_size's
    accumulator): Gauss–Newton steps and Jacobians per leg, (L,) int each; single-run
    flights and batch runs in all."""

    __slots__ = ("batch_runs", "flights", "iterations", "jacobians")

    def __init__(self, iterations: np.ndarray, jacobians: np.ndarray, flights: int,
                 batch_runs: int) -> None:
        self.iterations, self.jacobians = iterations, jacobians
        self.flights, self.batch_runs = flights, batch_runs

    def add(self, i: int, solved: Solved) -> None:
        """Count leg ``i``'s solve."""
        self.iterations[i] += solved.iterations
        self.jacobians[i] += solved.jacobians
        self.flights += solved.flights
        self.batch_runs += solved.batch_runs

    def absorb(self, other: Counters) -> None:
        """Count ``other``'s tally too (a fit that was undone)."""
        self.iterations += other.iterations
        self.jacobians += other.jacobians
        self.flights += other.flights
        self.batch_runs += other.batch_runs


def solve_legs(fit: _Fit, counters: Counters, settings: LegSettings,
               starts: Callable[[int], FirstStep], max_iterations: int,
               required: Tolerance, progress: Callable[[float, int, int], None] | None,
               track: bool, pool: JobPool) -> None:
    """Every leg end reached in order from the Eq. 18 values (``starts(i)``: leg ``i``'s
    first step from them, its layout settled with those of the legs before);
    with ``track``, the tracking pass chunk by chunk and the ends reached again.
    ``fit.values`` holds the result."""
    n = len(fit.legs)
    chunks = _Chunks(fit, starts)
    # With tracking, the first solves aim at FIRST_AIM_M only; the second ones at the aim.
    first_aimed = first_settings(settings, required, track)
    if track:
        fit.again = fit.values.copy()
    pending: deque = deque()  # (chunk, future of its tracking), in the order of the legs
    measured: list = []  # (chunk, future of its legs' path deviations), in the order of the legs
    count = [0, 0]  # legs solved, legs solved again

    def report() -> None:
        if progress is not None:
            done = count[0] + count[1]
            progress(done / (2 * n if track else n), count[1] if track else count[0], n)

    def again(chunk: list, future: Any) -> None:
        tracked = pool.result(future)
        for i in chunk:
            _solve_again(fit, counters, settings, i, tracked, max_iterations,
                         first_aimed.aim, required)
            count[1] += 1
        report()
        # The chunk's legs are final now (so is the entry of its first: the chunk before
        # was solved again first): their path deviations fly while the next legs are solved.
        measured.append((chunk, pool.submit(_deviation_job, _deviation_job_of(
            fit, settings, chunk, _again(fit)))))

    for i in range(n):
        first = starts(i)
        closed = chunks.closed_by(i) if track else None  # before leg i's own splits
        _solve_first(fit, counters, first_aimed, i, first, max_iterations, required)
        count[0] += 1
        if track:
            p = fit.legs[i].plateaus
            _again(fit)[:, p] = fit.values[:, p]
            if closed is not None:
                pending.append((closed, pool.submit(_track_job, _track_job_of(
                    fit, first_aimed, closed))))
            while pending and pending[0][1].done():
                again(*pending.popleft())
        report()
    while pending:
        again(*pending.popleft())
    if track:
        fit.values, fit.again = _again(fit), None
        fit.chunks = chunks.chunks
        flown = [pool.result(future) for _, future in measured]
        # A flight that could not be integrated: measured again after the leg ends are
        # judged (refine_schedule), so that a leg that missed its end is named first.
        if all(d is not None for d in flown):
            fit.deviation = np.concatenate([d[0] for d in flown])
            fit.attitude = np.concatenate([d[1] for d in flown])
        else:
            fit.deviation = None


def first_settings(settings: LegSettings, required: Tolerance, track: bool) -> LegSettings:
    """The first solves' settings: with ``track``, their aim is :func:`_first_aim`'s."""
    return settings.with_aim(_first_aim(settings.aim, required)) if track else settings


def _first_aim(aim: Tolerance, required: Tolerance) -> Tolerance:
    """The first solves' aim with tracking: :data:`FIRST_AIM_M` (the aim scaled alike in
    every component), but in each component no looser than ``required`` and no tighter
    than ``aim``."""
    from dataclasses import astuple

    loose = aim.times(FIRST_AIM_M / aim.position_m)
    return type(aim)(*(max(a, min(f, r)) for a, f, r in zip(
        astuple(aim), astuple(loose), astuple(required))))


def _deviation_job_of(fit: _Fit, settings: LegSettings, chunk: list, values: np.ndarray) -> tuple:
    """The path deviation flights of the chunk's legs with ``values`` (copied)."""
    return (settings.model, fit.plan, fit.layout, [fit.legs[i] for i in chunk], values.copy(),
            settings.jacobian_tolerance)


def _deviation_job(job: tuple) -> tuple | None:
    """:func:`odinc.compiler.shooting.deviation.leg_deviations` of one chunk's legs, their
    path (L_c,), m, and attitude deviations (L_c,), deg, or None when a flight could not be
    integrated (module level: pickled)."""
    from odinc.compiler.shooting import deviation

    model, plan, layout, legs, values, rtol = job
    try:
        return deviation.leg_deviations(model, plan, layout, legs, values, rtol, attitude=True)
    except RuntimeError:
        return None


def chunk_deviations(fit: _Fit, settings: LegSettings, pool: JobPool) -> tuple:
    """Every leg's path deviation (L,), m, and attitude deviation (L,), deg, with
    ``fit.values``, measured chunk by chunk as :func:`solve_legs` measured them (the same
    batches: figures that are compared must not differ by how their flights were grouped),
    in ``pool``."""
    if fit.chunks is None:
        raise RuntimeError("shooting.order: the fit's chunks are not set up")
    flown = pool.map(_deviation_job, [_deviation_job_of(fit, settings, chunk, fit.values)
                                      for chunk in fit.chunks])
    if any(d is None for d in flown):
        raise RuntimeError("a path deviation flight could not be integrated")
    return np.concatenate([d[0] for d in flown]), np.concatenate([d[1] for d in flown])


def _again(fit: _Fit) -> np.ndarray:
    """The values of the second solves (a split replaces the array: read it each time)."""
    if fit.again is None:
        raise RuntimeError("shooting.order: the second solves' values are not set up")
    return fit.again


class _Chunks:
    """The tracking pass's chunks, laid out leg by leg as the legs' layouts are settled
    (``starts``): consecutive legs, each chunk's first tracking round (6 P_i + 1 runs per
    leg) at most one batch of the pass (:data:`CHUNK_RUNS`), with the plateaus of each
    leg's settled layout before any of its own solve's splits (so that the chunks do not
    depend on the solves). One fit's, so mutable."""

    __slots__ = ("chunks", "fit", "size", "starts")

    def __init__(self, fit: _Fit, starts: Callable[[int], Any]) -> None:
        self.fit, self.starts = fit, starts
        self.chunks: list[list[int]] = []
        self.size = 0

    def closed_by(self, i: int) -> list[int] | None:
        """The chunk whose last leg is ``i``, or None (leg ``i`` settled already: the
        next leg is settled to tell)."""
        n = len(self.fit.legs)
        for j in range(sum(map(len, self.chunks)), min(i + 2, n)):
            self.starts(j)
            runs = 6 * self.fit.legs[j].plateaus.size + 1
            if not self.chunks or self.size + runs > CHUNK_RUNS:
                self.chunks.append([])
                self.size = 0
            self.chunks[-1].append(j)
            self.size += runs
        if i == n - 1 or self.chunks[-1][0] == i + 1:
            return self.chunks[-1] if i == n - 1 else self.chunks[-2]
        return None


def _track_job_of(fit: _Fit, settings: LegSettings, chunk: list) -> tuple:
    """The tracking of the chunk's legs whose end was reached (``settings.aim``: that of the
    first solves), with a copy of the values."""
    aim = settings.aim
    reached = [fit.legs[i] for i in chunk
               if i not in fit.untracked and aim.scaled(fit.final[:, i])[0] <= 1.0]
    return (settings.model, fit.plan, fit.layout, reached, fit.values.copy(),
            settings.jacobian_tolerance, settings.projector)


def _track_job(job: tuple) -> dict:
    """:func:`odinc.compiler.shooting.tracking.track_legs` of one job (module level: pickled);
    nothing tracked when one of its flights cannot be integrated (a moved candidate: the
    chunk's legs keep their ends as first solved, and their deviations are judged as
    always)."""
    from odinc.compiler.shooting.tracking import track_legs

    model, plan, layout, legs, values, rtol, projector = job
    try:
        return track_legs(model, plan, layout, legs, values, rtol, projector=projector)
    except RuntimeError:
        return {}


def _solve_first(fit: _Fit, counters: Counters, settings: LegSettings, i: int,
                 first: FirstStep, max_iterations: int, required: Tolerance) -> None:
    """Leg ``i``'s end reached (``settings.aim``) from its first step from the Eq. 18
    values, taken with the Eq. 18 entry (its entry is final now: its predecessor is solved;
    the entry's effect is predicted from the step's Jacobian); a leg that cannot get there
    with its plateaus is split (:func:`_split_until_reached`)."""
    lg = fit.legs[i]
    # The entry its first step was flown with: the Eq. 18 value, or a held predecessor's
    # hold (which no solve changes).
    entry0 = (np.zeros(6) if lg.entry < 0 else fit.values[:, lg.entry] if i > 0 and
              fit.legs[i - 1].held_end else fit.layout.value[:, lg.entry])
    fit.values[:, lg.plateaus] = first.values
    budget = max_iterations - first.steps
    # Solved with its start in the pool where its entry was known then (start.start_job).
    solved = first.solved if first.solved is not None else solve_leg(
        settings, fit.layout, lg, fit.values, entry0, first.residual, first.jacobian,
        fit.factors[i], budget, mu=first.mu)
    fit.values[:, lg.plateaus] = solved.values
    counters.add(i, solved)
    plateaus = lg.plateaus.size
    solved, why = _split_until_reached(fit, counters, settings, i, lambda: fit.values, solved,
                                       budget - solved.iterations, max_iterations, required)
    if first.continued is not None and fit.legs[i].plateaus.size == plateaus:
        fit.continued[i] = first.continued  # (not split since: the same inputs)
    fit.final[:, i] = solved.residual
    fit.end_jacobians[i] = solved.jacobian
    fit.why[i] = why or (
        f"the residual stops falling (no descent even with a fresh Jacobian, "
        f"after {int(counters.iterations[i])} steps and "
        f"{int(np.sum(fit.layout.leg == i))} plateaus)" if solved.stalled else
        f"the {max_iterations} Gauss–Newton steps ran out")


def _split_until_reached(fit: _Fit, counters: Counters, settings: LegSettings, i: int,
                         values_of: Callable[[], np.ndarray], solved: Solved, budget: int,
                         max_iterations: int, required: Tolerance) -> tuple[Solved, str | None]:
    """Leg ``i`` as ``solved`` (its values in ``values_of()``, the array the solve writes),
    and, while its end misses ``settings.aim`` (a fresh Jacobian found no descent, or the
    steps ran out) and is not within ``required`` at a point that still descends, its last
    plateau split (or the longest, if it is short), up to :data:`MAX_RETRY_SPLITS` times in
    all for the leg, the solve going on from where it stands with the split layout's
    Jacobian. Returns the last solve and why it could split no further (None if it did
    not need to)."""
    aim = settings.aim
    while not (aim.scaled(solved.residual)[0] <= 1.0 or (
            not solved.stalled and required.scaled(solved.residual)[0] <= 1.0)):
        if fit.retried.get(i, 0) >= MAX_RETRY_SPLITS:
            return solved, None
        # Freedom near the end: the end state of the lightly damped roll/pitch pendulum
        # answers a moment long before the end barely, and alike for every early plateau;
        # so the last plateau is split (or the longest, if it is short).
        split = split_plateau(fit.layout, i, last=True) or split_plateau(fit.layout, i)
        if split is None:
            return solved, ("its plateaus are too short to split by another ramp of "
                            f"{fit.layout.ramp_s:g} s")
        if budget <= 0:
            return solved, f"the {max_iterations} Gauss–Newton steps ran out"
        layout, k = split
        # The split layout's Jacobian first: a leg left unsplit when its flight fails keeps
        # values and Jacobians of its own width.
        try:
            jac = leg_jacobian(settings.model, layout, relaid_leg(fit.legs[i], layout),
                               doubled(values_of(), k), settings.jacobian_tolerance)
        except RuntimeError as exc:
            return solved, f"the sensitivity flights could not be integrated: {exc}"
        fit.split(layout, k)
        fit.retried[i] = fit.retried.get(i, 0) + 1
        lg, values = fit.legs[i], values_of()
        counters.batch_runs += 1
        counters.jacobians[i] += 1
        entry0 = values[:, lg.entry] if lg.entry >= 0 else np.zeros(6)
        solved = solve_leg(settings, layout, lg, values, entry0, solved.residual, jac,
                           fit.factors[i], budget)
        values[:, lg.plateaus] = solved.values
        counters.add(i, solved)
        budget -= solved.iterations
    return solved, None


def _solve_again(fit: _Fit, counters: Counters, settings: LegSettings, i: int, tracked: dict,
                 max_iterations: int, first_aim: Tolerance | None = None,
                 required: Tolerance | None = None) -> None:
    """Leg ``i``'s end reached again after the tracking pass, in ``fit.again``: from its
    tracked values (their end residual from the pass's batch) or, when that fails, from
    its values as first solved (``fit.values``); either moved to its predecessor's final
    last plateau (its entry). A leg neither tracked nor with a moved entry keeps its
    values, unless its first solve stopped at ``first_aim`` (:data:`FIRST_AIM_M`) short of
    the aim: it goes on from there. With ``required`` (the pass after the first solves, not
    the repair pass, which may undo its work), a leg that misses the aim is split as in its
    first solve (:func:`_split_until_reached`)."""
    aim, lg = settings.aim, fit.legs[i]
    values, first = _again(fit), fit.values
    moved_entry = lg.entry >= 0 and not np.array_equal(values[:, lg.entry], first[:, lg.entry])
    # Whether its first solve got where it aimed (a leg that did not keeps why it did not).
    reached = (first_aim or aim).scaled(fit.final[:, i])[0] <= 1.0
    short = first_aim is not None and reached and aim.scaled(fit.final[:, i])[0] > 1.0
    if i not in tracked and not moved_entry and not short:
        return
    entry0 = first[:, lg.entry] if lg.entry >= 0 else np.zeros(6)
    jac = fit.end_jacobians[i]
    starts = []
    if i in tracked:
        t = tracked[i]
        counters.batch_runs += t.batch_runs
        starts.append((t.values, t.end_residual, t.end_jacobian))
    starts.append((first[:, lg.plateaus], fit.final[:, i], jac))
    for x0, r0, j0 in starts:
        values[:, lg.plateaus] = x0
        # A leg left alone: its first solve gone on to the aim in its start job (the same
        # inputs: the values, entry, residual and Jacobian it stopped at), or here.
        redo = fit.continued[i] if len(starts) == 1 and i in fit.continued else solve_leg(
            settings, fit.layout, lg, values, entry0, r0, j0, fit.factors[i], max_iterations,
            predicted=True)
        counters.add(i, redo)
        if aim.scaled(redo.residual)[0] <= 1.0:
            break
    values[:, lg.plateaus] = redo.values
    why = None
    if required is not None:
        plateaus = lg.plateaus.size
        redo, why = _split_until_reached(fit, counters, settings, i, lambda: _again(fit), redo,
                                         max_iterations - redo.iterations, max_iterations,
                                         required)
        if fit.legs[i].plateaus.size != plateaus:  # split: the repair pass starts from it
            fit.end_jacobians[i] = redo.jacobian
    fit.final[:, i] = redo.residual
    if required is not None and reached and required.scaled(redo.residual)[0] > 1.0:
        fit.lost.add(i)  # refine_schedule fits again with it untracked
    if aim.scaled(redo.residual)[0] > 1.0 and reached:
        fit.why[i] = why or ("in its solve after the tracking pass, " + (
            "the residual stops falling" if redo.stalled else
            f"the {max_iterations} Gauss–Newton steps ran out"))


def repair_work_s(leg) -> float:
    """What the repair's tracking of ``leg`` carries, column-seconds: its duration times the
    6 P + 1 columns of its variational equations (:data:`REPAIR_WORK_S`)."""
    return float(leg.t1_s - leg.t0_s) * (6 * leg.plateaus.size + 1)


def repair_deviations(fit: _Fit, counters: Counters, settings: LegSettings,
                      deviation: np.ndarray, limit_m: float, max_iterations: int,
                      required: Tolerance, pool: JobPool) -> np.ndarray:
    """The legs whose path deviation (``deviation`` (L,), m) is over ``limit_m``
    (``discretise.max_path_deviation_m``) tracked once more, turns on the spot, holds and
    settles among them (the first pass leaves those alone: their ends hold the pose, and a
    tracked last plateau pushes the next leg), if their tracking is small
    (:data:`REPAIR_WORK_S`), until they are within half the limit at every checkpoint (or
    1 cm, the first pass's aim, if that is nearer), and every leg from the first of them on
    reached again in order. Kept only if the largest deviation falls and no leg within the
    limit goes over it; ``fit.values``, ``fit.final`` and ``fit.attitude`` are then the
    repaired ones.
    Returns the deviations (L,) of the values kept. A fit whose legs are all within the
    limit is not touched (no flight)."""
    from odinc.compiler.shooting import deviation as measure
    from odinc.compiler.shooting.tracking import TRACKING_ENOUGH_M, track_legs

    over = np.flatnonzero(deviation > limit_m)
    if over.size == 0:
        return deviation
    aim = settings.aim
    legs = [fit.legs[i] for i in over if aim.scaled(fit.final[:, i])[0] <= 1.0
            and repair_work_s(fit.legs[i]) <= REPAIR_WORK_S]
    if not legs:
        return deviation
    tracked = track_legs(settings.model, fit.plan, fit.layout, legs, fit.values,
                         settings.jacobian_tolerance, settings.projector, pool, min_path_m=0.0,
                         enough_m=min(TRACKING_ENOUGH_M, limit_m / 2))
    if not tracked:
        return deviation
    values, final, why = fit.values, fit.final.copy(), dict(fit.why)
    fit.again = fit.values.copy()
    for i in range(int(over[0]), len(fit.legs)):
        _solve_again(fit, counters, settings, i, tracked, max_iterations)
    fit.values, fit.again = _again(fit), None
    # Measured as the deviations it is compared with were: by the same function on the
    # same chunks when solve_legs measured them, otherwise all at once.
    repaired, turned = (chunk_deviations(fit, settings, pool) if fit.chunks is not None else
                        measure.leg_deviations(settings.model, fit.plan, fit.layout, fit.legs,
                                               fit.values, settings.jacobian_tolerance, pool,
                                               attitude=True))
    within = deviation <= limit_m
    reached = all(required.scaled(fit.final[:, i])[0] <= 1.0 for i in range(len(fit.legs)))
    if reached and repaired.max() < deviation.max() and np.all(repaired[within] <= limit_m):
        fit.attitude = turned
        return repaired
    fit.values, fit.final, fit.why = values, final, why
    return deviation
