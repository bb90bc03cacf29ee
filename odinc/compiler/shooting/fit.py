"""Shooting on the plateau values (issue 9; spec 4.7): the upload schedule, in ODIN's format
(plateaus joined by ``ramp_s`` linear ramps, the Eq. 18 knot times plus split plateaus),
whose plateau values are fitted so that, flown through the one model (Eqs. 11–12) from the
planned start, it reaches every leg's planned end pose at rest. Starts from the Eq. 18
impulse means and changes them as little as the targets allow (minimum-norm Gauss–Newton
steps, a Jacobian from the variational equations along a flight, Broyden updates); each leg
but the last ends held at rest (flights.held_end_values). Design: docs/design/shooting.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from odinc._numeric import readonly
from odinc._record import Record, ValueRecord, record
from odinc.compiler.plan.flows import Plan
from odinc.compiler.schedule.plateaus import Schedule, interval_means
from odinc.compiler.shooting.cost import check_fit_cost
from odinc.compiler.shooting.flights import (
    ReleaseState,
    fit_failure,
    held_end_values,
    jacobian_groups,
    relaid_leg,
    release_state,
    shooting_legs,
)
from odinc.compiler.shooting.layout import (
    PlateauLayout,
    doubled,
    layout_schedule,
    plateau_layout,
    split_plateau,
)
from odinc.compiler.shooting.order import Counters, first_settings, repair_deviations, solve_legs
from odinc.compiler.shooting.solve import LegSettings
from odinc.compiler.shooting.start import Starts, flown_or_infeasible, leg_gram, start_job
from odinc.integrate.defaults import DEFAULT_TOLERANCE
from odinc.integrate.executors import IN_PROCESS, JobPool
from odinc.model.dynamics import VehicleModel

METHOD = ("gauss-newton shooting on plateau values, leg by leg, acceleration-weighted "
          "L2-minimum-norm steps; Jacobian from the variational equations along a flight, "
          "then Broyden updates with Levenberg-Marquardt backtracking; each leg but the last "
          "ends on a plateau held at its end pose's hold wrench")
#: The tolerance of the flights whose variational equations give the re-linearisations'
#: and the tracking pass's Jacobians (odinc.compiler.shooting.sensitivity; the start's and
#: the solves' trials fly at the fit's own tolerance and give theirs): a Jacobian is a
#: linear model, and the Broyden
#: updates and the flown residuals correct what it misses; 1e-5 gives the full survey's
#: leg-end Jacobians to a median 3e-4 of those from central differences of batches
#: (tests/unit/test_sensitivity.py pins the agreement on a small mission).
JACOBIAN_TOLERANCE = 1e-5


@record
class Tolerance(ValueRecord):
    """Bounds on a leg end's state error.

    Attributes
    ----------
    position_m : float
        |p − p_end|.
    attitude_rad : float
        Angle of R_endᵀ R.
    speed_m_s : float
        |ν|.
    angular_speed_rad_s : float
        |Ω|.
    """
    position_m: float
    attitude_rad: float
    speed_m_s: float
    angular_speed_rad_s: float

    def times(self, factor: float) -> Tolerance:
        """Every bound multiplied by ``factor``."""
        return Tolerance(self.position_m * factor, self.attitude_rad * factor,
                         self.speed_m_s * factor, self.angular_speed_rad_s * factor)

    def scaled(self, residual: np.ndarray) -> np.ndarray:
        """max over the four of error / bound for residuals (12, N) → (N,)."""
        r = np.asarray(residual, dtype=float).reshape(12, -1)
        return np.max(np.stack([
            np.linalg.norm(r[0:3], axis=0) / self.position_m,
            np.linalg.norm(r[3:6], axis=0) / self.attitude_rad,
            np.linalg.norm(r[6:9], axis=0) / self.speed_m_s,
            np.linalg.norm(r[9:12], axis=0) / self.angular_speed_rad_s,
        ]), axis=0)


#: Where the iteration stops (what it aims at): 1e-7 m, 1e-7 rad, 1e-7 m/s, 1e-7 rad/s.
AIM = Tolerance(1e-7, 1e-7, 1e-7, 1e-7)
#: What every leg end must meet, or :class:`~odinc.errors.InfeasibleError`: 1 mm, 0.05°,
#: 1 mm/s, 0.05°/s (issue 9).
REQUIRED = Tolerance(1e-3, math.radians(0.05), 1e-3, math.radians(0.05))


@record
class ShootingResult(Record):
    """A refined schedule and how it was found. Leg arrays have one entry per plan leg.

    Attributes
    ----------
    schedule : Schedule
        The refined upload schedule: the Eq. 18 knot times plus ``extra_knots`` (two per
        split plateau), the same ``ramp_s`` and ``mode``. Its plateaus carry the refined
        values; their intervals are such that :attr:`Schedule.plateau_times_s` gives
        the held times (unchanged plateaus keep their Eq. 18 intervals).
    method : str
    iterations : (L,) int
        Gauss–Newton steps taken per leg.
    jacobians : (L,) int
        Jacobians per leg from a flight's variational equations apart from the Newton steps'
        (1, the start's, plus one per re-linearisation; each trial flown with its
        variational equations gives one too, counted among the flights).
    extra_knots : (L,) int
    position_error_m, attitude_error_deg, speed_m_s, angular_speed_deg_s : (L,)
        The leg ends' residuals after refinement (single flights of each leg from its
        planned start): |p − p_end|, angle of R_endᵀ R, |ν|, |Ω|.
    initial_position_error_m, initial_attitude_error_deg, initial_speed_m_s,
    initial_angular_speed_deg_s : (L,)
        The same for the Eq. 18 values (before any step; flown on the layout with every
        leg's last plateau split, the same control).
    plateau_leg : (P,) int
        Leg of each refined plateau.
    plateau_change : (6, P)
        Refined minus Eq. 18 value of every plateau, N and N·m (a split plateau's pieces
        both start from its Eq. 18 value).
    path_deviation_m : (L,)
        Each leg's path deviation: the largest distance from its planned path of the leg
        flown alone with the refined schedule (:func:`odinc.compiler.shooting.deviation.leg_deviations`).
    attitude_deviation_deg : (L,)
        Each leg's attitude deviation: the largest angle between its flown attitude and the
        nearest of its planned ones, the leg flown alone with the refined schedule
        (:func:`odinc.compiler.shooting.deviation.leg_attitude_deviations`).
    held_end : (L,) bool
        Whether each leg ends held at rest (:func:`~odinc.compiler.shooting.flights.held_end_values`).
    release : ReleaseState
    flights : int
        Single-run leg flights of the start and the solves (with their variational
        equations or not).
    batch_runs : int
        Runs of the re-linearisations and the tracking pass: a flight with its variational
        equations counts as one run, a batch (the trust region's) as its runs.
    """
    schedule: Schedule
    method: str
    iterations: np.ndarray
    jacobians: np.ndarray
    extra_knots: np.ndarray
    position_error_m: np.ndarray
    attitude_error_deg: np.ndarray
    speed_m_s: np.ndarray
    angular_speed_deg_s: np.ndarray
    initial_position_error_m: np.ndarray
    initial_attitude_error_deg: np.ndarray
    initial_speed_m_s: np.ndarray
    initial_angular_speed_deg_s: np.ndarray
    plateau_leg: np.ndarray
    plateau_change: np.ndarray
    release: ReleaseState
    flights: int
    batch_runs: int
    path_deviation_m: np.ndarray
    attitude_deviation_deg: np.ndarray
    held_end: np.ndarray


def refine_schedule(
    model: VehicleModel,
    plan: Plan,
    schedule: Schedule,
    *,
    max_plateau_s: float | None = None,
    aim: Tolerance = AIM,
    required: Tolerance = REQUIRED,
    max_iterations: int = 30,
    wrench_weight: np.ndarray | None = None,
    jacobian_tolerance: float = JACOBIAN_TOLERANCE,
    rtol: float = DEFAULT_TOLERANCE,
    atol: float = DEFAULT_TOLERANCE,
    track: bool = True,
    max_path_deviation_m: float | None = None,
    span: np.ndarray | None = None,
    progress: Callable[[float, int, int], None] | None = None,
    pool: JobPool = IN_PROCESS,
    unheld: frozenset = frozenset(),
) -> ShootingResult:
    """Plateau values such that the schedule reaches every leg's planned end at rest.

    Starts from the Eq. 18 impulse means (``schedule``, from
    :func:`odinc.compiler.schedule.plateaus.discretise`) and solves the 12 end conditions of every leg
    (planned end position and attitude, zero twist, judged where the leg's last plateau
    ends) leg by leg, by Gauss–Newton with L²-minimum-norm steps, a Jacobian from the
    variational equations along one flight and Broyden updates (docs/design/shooting.md). The flights are those of the ``pwc``
    control: the model of :func:`odinc.model.dynamics.forward_dynamics` (Eqs. 11–12, whose
    inverse is the Eq. 15 control the plateaus average), odinc's DOP853 integrator. Each
    leg but the last ends on a plateau held at its end pose's hold wrench, not fitted
    (:func:`~odinc.compiler.shooting.flights.held_end_values`), where that reaches the ends.

    Parameters
    ----------
    model : VehicleModel
        The nominal model the schedule was computed on (unbatched).
    plan : Plan
    schedule : Schedule
        The Eq. 18 schedule of ``plan`` (either ramp mode).
    max_plateau_s : float, optional
        Split held plateaus longer than this (s) into equal parts joined by ramps before
        solving (more freedom, smaller changes). One-plateau legs, ill-conditioned legs
        and stalled legs are split regardless (docs/design/shooting.md, *Extra knots*).
    aim : Tolerance
        The iteration stops for a leg once its end meets this.
    required : Tolerance
        Every leg end must meet this after ``max_iterations`` steps.
    max_iterations : int
        Gauss–Newton steps per leg at most.
    wrench_weight : (6,), optional
        Weights W of the minimum-norm steps, ‖Δσ‖² = ∫ Δσᵀ W Δσ dt, in 1/N² and 1/(N·m)²;
        by default G⁻² (the change of the commanded acceleration, see the module
        docstring). E.g. diag((T Tᵀ)⁻¹) of a thruster matrix T weighs thrust instead.
    jacobian_tolerance : float
        rtol = atol of the flights whose variational equations give the re-linearisations'
        and the tracking pass's Jacobians (:mod:`odinc.compiler.shooting.sensitivity`),
        and of the deviation flights; the start's and the solves' trials fly at ``rtol``.
    rtol, atol : float
        The integrator's tolerances for the residual flights (those of ``fly`` by
        default).
    progress : callable, optional
        ``progress(fraction, legs_done, legs)`` as the fit goes: the legs solved, then
        (with ``track``) the tracking pass and the legs solved again.
    track : bool
        After a leg's end is reached, move its plateaus towards the plan along the leg with
        the end conditions held (:mod:`odinc.compiler.shooting.tracking`), then reach the
        end again; a leg that would not is left as it was.
    max_path_deviation_m : float, optional
        With ``track``: the legs whose path deviation is over this (m) are tracked once
        more, turns on the spot, holds and settles among them, and the legs from the first
        of them on reached again (:func:`odinc.compiler.shooting.order.repair_deviations`);
        kept if it lowers the largest deviation. None: no repair.
    span : (6, r), optional
        Orthonormal basis of the wrenches the plateaus may take: with failed thrusters
        (issue #27) the span of the working ones. The Eq. 18 values lie in it, and every
        step is restricted to it (the Jacobians act on the span only, each step projected
        onto it), so the fitted schedule stays producible. None: all of R⁶.
    unheld : frozenset of int
        Legs whose last plateau is fitted, not held at rest (held ones that saturate).
    pool : JobPool
        Where the fit's independent flights go (``--workers``, ``--executor``): every leg's
        first flight and Jacobian, the tracking pass's flights and the deviation flights. Each batch is the same whoever flies it, so the result is the same, bit for
        bit, from every pool; the solves leg by leg stay in this process (a leg's entry is
        its predecessor's last plateau: they run in order).

    Returns
    -------
    ShootingResult

    Raises
    ------
    odinc.errors.InfeasibleError
        When some leg end does not meet ``required``: the legs are named with their
        residuals and the reason (no progress, a leg whose single plateau is too short
        to split, or a flight that cannot be integrated).
    """
    if not plan.legs or not schedule.plateaus:
        raise ValueError("refine_schedule: the plan has no legs")
    settings = LegSettings(
        model=model,
        metric=(1.0 / model.generalized_mass) ** 2 if wrench_weight is None else np.asarray(
            wrench_weight, dtype=float),
        aim=aim, jacobian_tolerance=jacobian_tolerance,
        rtol=rtol, atol=atol,
        projector=None if span is None else np.asarray(span, float) @ np.asarray(span, float).T)
    phases = (settings, plan, schedule, max_plateau_s, pool, max_iterations, required, progress,
              track)
    fit, counters, starts = _fitted(*phases, unheld)
    while True:
        # A held leg (flights.held_end_values) that misses its end, or whose successor does:
        # the fit again with those fitted as before (the set only grows).
        missed = [i for i in range(len(fit.legs)) if required.scaled(fit.final[:, i])[0] > 1.0]
        more = unheld | {j for i in missed for j in (i - 1, i) if j >= 0 and fit.legs[j].held_end}
        if more == unheld:
            break
        spent, unheld = counters, frozenset(more)
        fit, counters, starts = _fitted(*phases, unheld)
        counters.absorb(spent)  # the tally counts the fit that was undone too
    initial = np.stack(starts.residuals, axis=1)
    _check_ends(fit, required)
    from odinc.compiler.shooting import deviation as measure

    # With tracking, solve_legs measured them chunk by chunk as the chunks' legs were final
    # (their attitude deviations too, from the same flights: fit.attitude).
    deviation = fit.deviation
    if deviation is None:  # all at once (and so does the repair pass)
        fit.chunks = None
        deviation, fit.attitude = measure.leg_deviations(
            settings.model, fit.plan, fit.layout, fit.legs, fit.values,
            settings.jacobian_tolerance, pool, attitude=True)
    if track and max_path_deviation_m is not None:
        deviation = repair_deviations(fit, counters, settings, deviation, max_path_deviation_m,
                                      max_iterations, required, pool)
    return _result(fit, counters, settings, schedule, initial, deviation)


def _fitted(settings: LegSettings, plan: Plan, schedule: Schedule, max_plateau_s: float | None,
            pool: JobPool, max_iterations: int, required: Tolerance,
            progress: Callable[[float, int, int], None] | None, track: bool,
            unheld: frozenset) -> tuple:
    """The fit from its start (:func:`_start`, the legs of ``unheld`` not held at rest) to
    every leg solved (:func:`solve_legs`), again untracked where tracking lost a leg: the
    fit, its counters and its starts."""
    first = first_settings(settings, required, track)
    fit, counters, starts = _start(settings, plan, schedule, max_plateau_s, pool,
                                   max_iterations, unheld, first)
    solve_legs(fit, counters, settings, starts, max_iterations, required, progress, track, pool)
    while track and fit.lost:
        # Legs whose first solve reached their end and whose solve after the tracking pass
        # did not: the pass moved them (or their entry, the leg before's last plateau) where
        # no step gets back. The fit again, from its start, with those legs and the legs
        # before them left untracked (at most every leg once: the set only grows).
        untracked = fit.untracked | {j for i in fit.lost for j in (i - 1, i) if j >= 0}
        if untracked == fit.untracked:
            break
        spent = counters
        fit, counters, starts = _start(settings, plan, schedule, max_plateau_s, pool,
                                       max_iterations, unheld, first)
        fit.untracked = frozenset(untracked)
        counters.absorb(spent)  # the tally counts the fit that was undone too
        solve_legs(fit, counters, settings, starts, max_iterations, required, progress, track,
                   pool)
    return fit, counters, starts


class _Fit:
    """The fit as it goes (one fit's, so mutable): the layout (split where legs need it),
    its legs and their Gram factors, the plateau values; per leg its end residual
    ``final`` (12, L), its end Jacobian and why it did not get there (read only when it
    did not)."""

    __slots__ = ("again", "attitude", "chunks", "continued", "deviation", "end_jacobians", "factors",
                 "final", "layout", "legs", "long_s", "lost", "plan", "retried", "untracked",
                 "values", "why")

    def __init__(self, plan: Plan, long_s: float | None, layout: PlateauLayout, legs: list,
                 factors: list, values: np.ndarray, final: np.ndarray) -> None:
        self.plan, self.long_s, self.layout, self.legs = plan, long_s, layout, legs
        self.factors, self.values, self.final = factors, values, final
        self.why: dict[int, str] = {}
        #: Per leg, the plateaus split because its end could not be reached without
        #: (odinc.compiler.shooting.order.MAX_RETRY_SPLITS at most, over both passes).
        self.retried: dict[int, int] = {}
        self.end_jacobians: dict[int, np.ndarray] = {}
        #: The values of the legs solved again after tracking (odinc.compiler.shooting.order).
        self.again: np.ndarray | None = None
        #: Each leg's path deviation (L,), m, once solve_legs measured it (with tracking),
        #: chunk by chunk (``chunks``: lists of consecutive leg indices).
        self.deviation: np.ndarray | None = None
        #: Each leg's attitude deviation (L,), deg, measured with ``deviation``.
        self.attitude: np.ndarray | None = None
        self.chunks: list[list[int]] | None = None
        #: The legs the tracking pass leaves alone (refine_schedule: those it lost once).
        self.untracked: frozenset[int] = frozenset()
        #: The legs whose first solve reached its aim and whose solve after the tracking
        #: pass missed the required bounds (odinc.compiler.shooting.order._solve_again).
        self.lost: set[int] = set()
        #: Per leg, its first solve gone on to the aim in its start job (FirstStep.continued),
        #: for the solve after the tracking pass if the pass leaves the leg alone.
        self.continued: dict = {}

    def split(self, layout: PlateauLayout, k: int) -> None:
        """Take ``layout``, in which plateau ``k`` is split in two (both pieces keep its
        value): the legs from its leg on relaid (the later ones only shifted), its leg's
        Gram factor anew."""
        self.values = doubled(self.values, k)
        if self.again is not None:
            self.again = doubled(self.again, k)
        i = int(layout.leg[k])
        self.layout = layout
        self.legs = self.legs[:i] + [relaid_leg(lg, layout) for lg in self.legs[i:]]
        self.factors[i] = leg_gram(layout, self.legs[i], self.long_s)


def _start(settings: LegSettings, plan: Plan, schedule: Schedule, max_plateau_s: float | None,
           pool: JobPool, max_iterations: int, unheld: frozenset = frozenset(),
           solve_settings: LegSettings | None = None):
    """The first phase: the plateau layout, its cost checked; the Eq. 18 schedule's leg
    ends and every leg's Jacobian there, sent to ``pool`` group by group (the fit, its
    counters, and the :class:`~odinc.compiler.shooting.start.Starts` that gives them leg by
    leg); with ``solve_settings``, the first solves of the legs whose entry is known then
    (the first's, a held predecessor's) go with their starts."""
    model = settings.model

    def means(p: int, cuts: np.ndarray) -> np.ndarray:
        return interval_means(model, plan.legs[schedule.plateaus[p].leg_index], cuts)

    layout = plateau_layout(schedule, len(plan.legs), max_plateau_s, means)
    # The fit's size before any flight: over the limits, one located line (issue #25).
    long_s = None if max_plateau_s is None else 2.0 * max_plateau_s
    from odinc.compiler.shooting.sensitivity import planned_rates_1_s

    def label(i: int) -> str:
        return plan.legs[i].label

    check_fit_cost(layout, len(plan.legs), label, long_s)  # at once, before the rates
    rates = planned_rates_1_s(model, plan.legs)
    check_fit_cost(layout, len(plan.legs), label, long_s, rates)  # their finer nodes too
    legs = shooting_legs(model, plan, layout, rates)
    n = len(legs)
    # The start's Jacobian flights fly every leg with its last plateau split in two (equal
    # values either side of the new ramp: the same control). A leg whose end conditions its
    # plateaus barely control unsplit (the lightly damped pitch and roll pendulum under long
    # plateaus) keeps the split; the others get their unsplit Jacobian by adding the two
    # pieces' columns (∂r/∂x = ∂r/∂x₁ + ∂r/∂x₂ at x₁ = x₂ = x): start.start_job.
    trial_layout, split_at = layout, {}
    for i in range(n):
        candidate = split_plateau(trial_layout, i, last=True) or split_plateau(trial_layout, i)
        if candidate is not None:
            trial_layout, split_at[i] = candidate
    trial_legs = [relaid_leg(lg, trial_layout) for lg in legs]
    # Each split leg's last piece held at rest (flights.held_end_values): those legs keep
    # their split, and the next leg's entry is that hold, known before any solve.
    # Not the last leg: nothing follows it but the release, and its end is the fit's
    # as before.
    value, held = held_end_values(model, trial_layout,
                                  [trial_legs[i] for i in split_at if i not in unheld],
                                  settings.projector, last=n - 1)
    trial_layout = replace(trial_layout, value=readonly(value))
    for i, tg in zip([i for i in split_at if i not in unheld], held):  # (in the legs' order)
        trial_legs[i] = relaid_leg(tg, trial_layout)
        legs[i] = replace(legs[i], held_end=tg.held_end)
    fit = _Fit(plan=plan, long_s=long_s, layout=layout, legs=legs,
               factors=[leg_gram(layout, lg, long_s) for lg in legs], values=layout.value.copy(),
               final=np.empty((12, n)))
    counters = Counters(iterations=np.zeros(n, dtype=int), jacobians=np.ones(n, dtype=int),
                        flights=n, batch_runs=0)
    groups = jacobian_groups(trial_legs)
    pieces = {i: k - int(trial_legs[i].plateaus[0]) for i, k in split_at.items()}
    futures = []
    with flown_or_infeasible():
        for g in groups:  # in the order of the legs: the solves need them in that order
            futures.append(pool.submit(start_job, (
                settings, layout, [legs[i] for i in g], trial_layout, [trial_legs[i] for i in g],
                [pieces.get(i) for i in g], long_s, max_iterations, solve_settings,
                [i == 0 or legs[i - 1].held_end for i in g])))
    return fit, counters, Starts(fit, counters, pool, groups, futures)


def _check_ends(fit: _Fit, required: Tolerance) -> None:
    """Every leg end judged against ``required``: an InfeasibleError naming those that miss."""
    bad = [i for i in range(len(fit.legs)) if required.scaled(fit.final[:, i])[0] > 1.0]
    if bad:
        raise fit_failure(fit.legs, {i: fit.why[i] for i in bad},
                          {i: fit.final[:, i] for i in bad})


def _result(fit: _Fit, counters: Counters, settings: LegSettings, schedule: Schedule,
            initial: np.ndarray, deviation: np.ndarray) -> ShootingResult:
    """The last phase: the release and the result, with the legs' path deviations and
    attitude deviations (``fit.attitude``)."""

    layout, values, final, n = fit.layout, fit.values, fit.final, len(fit.legs)
    extra = np.array([np.sum(layout.leg == i) - sum(p.leg_index == i for p in schedule.plateaus)
                      for i in range(n)]) * 2
    last = fit.plan.legs[-1]
    end_rot, end_pos = last.end_pose()
    release = release_state(settings.model, layout, values, end_pos, end_rot, settings.rtol,
                            settings.atol)
    f_ang, i_ang = (np.degrees(np.linalg.norm(x[3:6], axis=0)) for x in (final, initial))
    return ShootingResult(
        schedule=layout_schedule(layout, values, schedule.mode),
        method=METHOD,
        iterations=readonly(counters.iterations, int),
        jacobians=readonly(counters.jacobians, int),
        extra_knots=readonly(extra, int),
        position_error_m=readonly(np.linalg.norm(final[0:3], axis=0)),
        attitude_error_deg=readonly(f_ang),
        speed_m_s=readonly(np.linalg.norm(final[6:9], axis=0)),
        angular_speed_deg_s=readonly(np.degrees(np.linalg.norm(final[9:12], axis=0))),
        initial_position_error_m=readonly(np.linalg.norm(initial[0:3], axis=0)),
        initial_attitude_error_deg=readonly(i_ang),
        initial_speed_m_s=readonly(np.linalg.norm(initial[6:9], axis=0)),
        initial_angular_speed_deg_s=readonly(np.degrees(np.linalg.norm(initial[9:12], axis=0))),
        plateau_leg=readonly(layout.leg, int),
        plateau_change=readonly(values - layout.value),
        release=release,
        flights=counters.flights,
        batch_runs=counters.batch_runs,
        path_deviation_m=readonly(deviation),
        attitude_deviation_deg=readonly(fit.attitude),
        held_end=readonly(np.array([lg.held_end for lg in fit.legs], dtype=bool), bool),
    )
