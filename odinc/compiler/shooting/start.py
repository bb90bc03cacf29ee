"""The shooting fit's start (:mod:`odinc.compiler.shooting.fit`): every leg's Eq. 18 flight,
its Jacobian and its first step, computed group by group in the fit's pool, and — for a leg
whose entry is known before any solve (the first leg's zero start, or a predecessor held at
rest: :func:`odinc.compiler.shooting.flights.held_end_values`) — its whole first solve
there too; then taken leg by leg, in order, as the solves in order need them
(docs/design/shooting.md, *Workers*)."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from odinc._record import Record, record
from odinc.compiler.shooting.flights import ShootingLeg, fly_leg_linearised
from odinc.compiler.shooting.layout import PlateauLayout, conditioning, gram_factor, split_plateau
from odinc.compiler.shooting.solve import FirstStep, first_step, solve_leg
from odinc.errors import InfeasibleError
from odinc.integrate.executors import JobPool

if TYPE_CHECKING:
    from odinc.compiler.shooting.fit import _Fit
    from odinc.compiler.shooting.order import Counters

#: A leg whose weighted Jacobian has σ_min/σ_max below this gets its last plateau split:
#: ODIN's 30–50 s pitched translations are near 1e-5, the other legs of the shipped
#: missions above 3e-3.
SPLIT_CONDITION = 1e-3


def leg_gram(layout: PlateauLayout, leg: ShootingLeg, long_s: float | None) -> np.ndarray:
    """The Gram factor of the leg's plateaus (:func:`odinc.compiler.shooting.layout.gram_factor`)."""
    return gram_factor(layout.end_s[leg.plateaus] - layout.start_s[leg.plateaus], layout.ramp_s,
                       long_s)


@record
class Start(Record):
    """One leg's start (:func:`start_job`): its Eq. 18 end residual ``initial`` (12,),
    whether its last plateau stays split, and its first step (a :class:`FirstStep`) on the
    layout so settled, with its first solve (``FirstStep.solved``) where its entry was
    known."""

    initial: np.ndarray
    split: bool
    first: FirstStep


def start_job(job: tuple) -> list:
    """One group of legs' start (module level: pickled), a :class:`Start` each: the leg
    flown alone with the Eq. 18 values on the trial layout (the same control), at the
    flights' tolerance, and its Jacobian from that flight's variational equations
    (:func:`odinc.compiler.shooting.flights.fly_leg_linearised`); its
    last plateau kept split if the unsplit one's conditioning is below
    :data:`SPLIT_CONDITION` (the unsplit Jacobian is the sum of the two pieces' columns:
    ∂r/∂x = ∂r/∂x₁ + ∂r/∂x₂ at x₁ = x₂ = x), or if it is held at rest; and its first step
    from there (:func:`odinc.compiler.shooting.solve.first_step`, with the Eq. 18 entry),
    so that the solves in order start one step on. Where the leg's entry is known
    (``known``: the first leg's, or a held predecessor's hold, which no solve changes),
    the leg's first solve (:func:`odinc.compiler.shooting.solve.solve_leg` with
    ``solve_settings``, the rest of the steps) goes on from the step here, as the solve in
    order would (the same inputs: the leg's own plateaus, its entry, its Gram factor), so
    that with ``--workers`` the solves are flown in the pool too. The same whoever computes
    it."""
    (settings, layout, legs, trial_layout, trial_legs, pieces, long_s, max_iterations,
     solve_settings, known) = job
    aim = settings.aim
    out = []
    for lg, tg, piece, entry_known in zip(legs, trial_legs, pieces, known):
        # One flight at the flights' tolerance gives the Eq. 18 residual and the Jacobian.
        r, jac = fly_leg_linearised(settings.model, trial_layout, tg, trial_layout.value,
                                    settings.rtol, settings.atol)
        split = False
        if piece is not None:
            c = 6 + 6 * piece
            merged = np.concatenate([jac[:, :c], jac[:, c:c + 6] + jac[:, c + 6:c + 12],
                                     jac[:, c + 12:]], axis=1)
            split = lg.held_end or conditioning(merged[:, 6:], leg_gram(layout, lg, long_s),
                                                settings.metric) < SPLIT_CONDITION
            if not split:
                jac = merged
        on, leg = (trial_layout, tg) if split else (layout, lg)
        factor = leg_gram(on, leg, long_s)
        # The entry the trial flew with (a held predecessor's hold, which the unsplit
        # layout does not hold), for the step's flights as for the Jacobian's.
        values = on.value.copy()
        if leg.entry >= 0:
            values[:, leg.entry] = trial_layout.value[:, tg.entry]
        first = first_step(settings, on, leg, values, r, jac, factor, max_iterations)
        if entry_known and solve_settings is not None:
            values[:, leg.plateaus] = first.values
            entry = values[:, leg.entry] if leg.entry >= 0 else np.zeros(6)
            solved = solve_leg(solve_settings, on, leg, values, entry, first.residual,
                               first.jacobian, factor, max_iterations - first.steps, mu=first.mu)
            continued = None
            if (solve_settings.aim != aim and solve_settings.aim.scaled(solved.residual)[0] <= 1.0
                    and aim.scaled(solved.residual)[0] > 1.0):
                # Short of the aim (the first solves' looser one): gone on to it as the solve
                # after the tracking pass takes a leg the pass leaves alone (order._solve_again).
                values[:, leg.plateaus] = solved.values
                continued = solve_leg(settings, on, leg, values, entry, solved.residual,
                                      solved.jacobian, factor, max_iterations, predicted=True)
            first = replace(first, solved=solved, continued=continued)
        out.append(Start(r, split, first))
    return out


@contextmanager
def flown_or_infeasible():
    """A start flight that cannot be integrated: the mission cannot be fitted (exit 1)."""
    try:
        yield
    except RuntimeError as exc:
        raise InfeasibleError(f"shooting: the Eq. 18 schedule could not be flown: {exc}") from None


class Starts:
    """Every leg's start (a :class:`Start`), as the pool gives them group by group, with
    the leg's layout settled (its last plateau kept split or not) in the fit's layout in the
    order of the legs, and its first step counted. ``starts(i)`` settles the legs up to
    ``i`` (waiting for their groups) and gives leg ``i``'s first step: so the first legs are
    solved while the later groups fly (one fit's, so mutable)."""

    __slots__ = ("counters", "firsts", "fit", "futures", "group_of", "pool", "residuals",
                 "settled", "taken")

    def __init__(self, fit: _Fit, counters: Counters, pool: JobPool,
                 groups: list[list[int]], futures: list) -> None:
        self.fit, self.counters, self.pool, self.futures = fit, counters, pool, futures
        self.group_of = [g for g, legs in enumerate(groups) for _ in legs]
        #: Each leg's Eq. 18 end residual (12,), the fit's ``initial`` record.
        self.residuals: list[np.ndarray] = []
        self.firsts: list[FirstStep] = []
        self.taken: list[Start] = []
        self.settled = 0

    def __call__(self, i: int) -> FirstStep:
        while self.settled <= i:
            self.settle(self.settled)
            self.settled += 1
        return self.firsts[i]

    def settle(self, i: int) -> None:
        """Leg ``i``'s start taken (legs before it are settled)."""
        g = self.group_of[i]
        if len(self.taken) == i:  # its group not taken yet (they come whole, in order)
            with flown_or_infeasible():
                self.taken += self.pool.result(self.futures[g])
            self.futures[g] = None  # its arrays are taken
        start = self.taken[i]
        self.residuals.append(start.initial)
        self.firsts.append(start.first)
        # The Eq. 18 flight (counted with the fit's first flights) gave the Jacobian too;
        # one flight more for the first step's trial if it took one.
        self.counters.flights += start.first.steps
        self.counters.iterations[i] += start.first.steps
        if start.split:
            split = split_plateau(self.fit.layout, i, last=True) or split_plateau(self.fit.layout, i)
            if split is not None:  # always: the trial layout split this leg alike
                self.fit.split(*split)
