"""The stages in order, as pure functions: mission → model → plan → controls → schedule
→ thrusts (or only their summary).

No I/O here: :func:`compile_mission` takes a validated mission and returns every
intermediate product in a :class:`CompiledMission`; the CLI writes and prints them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from odinc._numeric import readonly
from odinc._record import Record, record
from odinc.compiler.build import (
    mission_record,
    model_warnings,
    surface_warnings,
    thruster_layout,
    vehicle_model,
    with_durations,
)
from odinc.compiler.legs import leg_at
from odinc.compiler.plan.flows import Plan
from odinc.compiler.plan.planner import plan_mission
from odinc.compiler.schedule.plateaus import Schedule, discretise
from odinc.compiler.thrusts.feasibility import check_reachable, saturating_legs
from odinc.errors import InfeasibleError, MissionError, Problem
from odinc.mission.limits import auto_legs, ramps_lower_bound_s, size_problem
from odinc.model.dynamics import VehicleModel
from odinc.model.thrusters import ThrusterLayout

if TYPE_CHECKING:
    from odinc.compiler.auto.duration import ChosenDuration
    from odinc.compiler.failures.capability import MotionsReport
    from odinc.compiler.failures.replan import Replan
    from odinc.compiler.legs import MissionRecord
    from odinc.compiler.shooting.fit import ShootingResult
    from odinc.compiler.survey.clearance import SurveyReport
    from odinc.compiler.thrusts.schedule import ThrustSchedule
    from odinc.compiler.thrusts.summary import ThrustSummary
    from odinc.mission.schema import Mission


@record
class CompiledMission(Record):
    """Everything odinc derives from a mission.

    Attributes
    ----------
    mission : Mission
    model : VehicleModel
    plan : Plan
    schedule : Schedule
        The upload schedule: the Eq. 18 one (``discretise.method: impulse``) or the
        shooting fit of it (``shooting``, spec 4.7).
    warnings : tuple of str
    survey : odinc.compiler.survey.clearance.SurveyReport or None
        Clearance and camera coverage around the mission's ``bulb:`` (None without one).
    layout : odinc.model.thrusters.ThrusterLayout or None
        The thrusters, failed ones marked (:func:`thruster_layout`).
    thrusts : odinc.compiler.thrusts.schedule.ThrustSchedule or None
        Thrusts and voltages at the knots and samples, saturation, peaks, energy (spec 5);
        None from ``compile_mission(..., samples=False)``.
    auto_durations : tuple of odinc.compiler.auto.duration.ChosenDuration
        The durations chosen for ``duration_s: auto`` legs; ``mission`` holds them in place
        of ``auto``.
    impulse_schedule : Schedule or None
        The Eq. 18 schedule (spec 4.1-4.6) the upload schedule comes from; its plateaus
        carry the plan intervals, which give the plan's clock (odinc.flight.compare).
    shooting : odinc.compiler.shooting.ShootingResult or None
        How the shooting fit went (iterations, leg-end residuals, plateau changes, the
        release), with ``method: shooting``.
    thrust_summary : odinc.compiler.thrusts.summary.ThrustSummary or None
        Saturation, peaks, margins and energy over the samples: ``thrusts``'s own
        (:func:`~odinc.compiler.thrusts.summary.summary_of`), or reduced block by block
        without per-sample arrays with ``samples=False``. Always set by compile_mission.
    replan : odinc.compiler.failures.replan.Replan or None
        With ``lost_dof: replan`` and a layout of rank < 6: the legs replaced by motions
        that remain (possibly none); None otherwise.
    reference : NominalFlight or None
        The nominal flight of ``schedule`` at ``discretise.sample_rate_hz``
        (NAME.reference.csv) when ``compile_mission(reference=True)`` asked for it and it
        could be integrated; None otherwise.
    """

    mission: Mission
    model: VehicleModel
    plan: Plan
    schedule: Schedule
    warnings: tuple
    survey: SurveyReport | None = None
    layout: ThrusterLayout | None = None
    thrusts: ThrustSchedule | None = None
    auto_durations: tuple[ChosenDuration, ...] = ()
    impulse_schedule: Schedule | None = None
    shooting: ShootingResult | None = None
    thrust_summary: ThrustSummary | None = None
    replan: Replan | None = None
    reference: NominalFlight | None = None

    @property
    def method(self) -> str:
        """``impulse`` or ``shooting``: how the upload schedule was made."""
        return "impulse" if self.shooting is None else "shooting"

    @property
    def eq18_schedule(self) -> Schedule:
        """The Eq. 18 schedule (the upload schedule itself with ``method: impulse``)."""
        return self.schedule if self.impulse_schedule is None else self.impulse_schedule

    @property
    def breakpoints_s(self) -> np.ndarray:
        """Plan-time breakpoints of the schedule (plateau boundaries, spec 4.3), (P + 1,)."""
        p = self.eq18_schedule.plateaus
        return np.array([p[0].t0_s] + [q.t1_s for q in p])


@record
class NominalFlight(Record):
    """The nominal flight of an upload schedule (NAME.reference.csv, spec 6.1).

    Attributes
    ----------
    rate_hz : float
    t_s : (S,)
        k / rate over [0, duration], and the schedule's end.
    pose : (6, S)
        Position (m, earth frame) and roll, pitch, yaw (rad).
    twist : (6, S)
        Body velocity, m/s and rad/s.
    """

    rate_hz: float
    t_s: np.ndarray
    pose: np.ndarray
    twist: np.ndarray


def nominal_flight(model: VehicleModel, schedule: Schedule, plan: Plan,
                   rate_hz: float) -> NominalFlight:
    """``schedule`` (its knots joined linearly, the ``pwc`` control) flown through the
    nominal model (Eqs. 11–12) from the plan's start at rest, in still water, at the
    single-run tolerance, sampled at ``rate_hz``.

    Raises
    ------
    RuntimeError
        When the flight cannot be integrated.
    """
    from odinc._numeric import SAME_INSTANT_S
    from odinc.integrate.controls import PiecewiseLinearControl
    from odinc.integrate.kernel import simulate

    duration = schedule.duration_s
    t = np.arange(math.floor(duration * rate_hz + 1e-9) + 1) / rate_hz
    t = t[t <= duration]
    if duration - t[-1] > SAME_INSTANT_S:
        t = np.append(t, duration)
    position, attitude = plan.start_pose()
    run = simulate(model, PiecewiseLinearControl(schedule.t_s, schedule.wrench), duration,
                   position, attitude, t)
    return NominalFlight(float(rate_hz), t, np.concatenate([run.position_m, run.attitude_rad]),
                         run.velocity)


def _nominal_job(job: tuple) -> NominalFlight | None:
    """:func:`nominal_flight` of one job tuple, or None when it cannot be integrated (the
    command that writes it flies it again and says why: odinc.flight.fly.reference_flight).
    Module level: pickled."""
    try:
        return nominal_flight(*job)
    except RuntimeError:
        return None


def _allocated(spec: MissionRecord, layout: ThrusterLayout, schedule: Schedule, rate_hz: float,
               allocate: bool, samples: bool) -> tuple:
    """The thrust schedule (with ``samples``) and its summary, or their summary alone, or
    neither (``allocate``; :func:`compile_mission`)."""
    if allocate and samples:
        from odinc.compiler.thrusts.schedule import thrust_schedule  # here: `table` needs none
        from odinc.compiler.thrusts.summary import summary_of

        thrusts = thrust_schedule(layout, schedule, rate_hz, spec.allocation)
        return thrusts, summary_of(thrusts)
    if allocate:
        from odinc.compiler.thrusts.summary import thrust_summary

        return None, thrust_summary(layout, schedule, rate_hz, spec.allocation)
    return None, None


def _span_basis(layout: ThrusterLayout) -> np.ndarray:
    """(6, rank): orthonormal basis of the wrenches the working thrusters make."""
    from odinc.compiler.failures.capability import wrench_span

    return wrench_span(layout).basis


def _check_size(plan_s: float, rate_hz: float, ramps_s: float) -> None:
    """The size limits (:func:`odinc.mission.limits.size_problem`) on the planned legs lasting
    ``plan_s`` and a schedule adding ``ramps_s`` of ramps, before anything is sampled."""
    problem = size_problem(plan_s, rate_hz, planned=True, ramps_s=ramps_s)
    if problem is not None:
        raise MissionError(Problem(*problem))


#: The most flow samples a mission's planned legs may have: the sum over the legs of the
#: leg's flows (a parallel's members and their sequences) times its samples. The control
#: and the Eq. 18 stages evaluate every flow's time law at every sample of its leg, about
#: five passes of 100 ns each: 10 million is about 5 s of work. A parallel of 2000
#: sequential members over 6200 s at 10 Hz (a fuzz mutant of aliased legs) is 124 million
#: and took minutes.
MAX_FLOW_SAMPLES = 10_000_000


def _check_flow_samples(plan, rate_hz: float) -> None:
    """Refuse, located at the leg with the most, a plan over :data:`MAX_FLOW_SAMPLES` (after
    planning, before anything is sampled)."""
    counts = [(len(lg.flows) * max(1.0, lg.duration_s * rate_hz), lg) for lg in plan.legs]
    total = sum(c for c, _ in counts)
    if total <= MAX_FLOW_SAMPLES:
        return
    _, leg = max(counts, key=lambda c: c[0])
    raise MissionError(Problem(leg.path, (
        f"{leg.label}: {len(leg.flows)} flows (a parallel's members and their sequences) over "
        f"{leg.duration_s * rate_hz:.0f} samples; the legs come to {total / 1e6:.3g} million flow "
        f"samples, at most {MAX_FLOW_SAMPLES / 1e6:g} million (every flow's time law is "
        "evaluated at every sample of its leg): split the parallel into legs, or lower "
        "discretise.sample_rate_hz")))


def _check_fit_length(plan) -> None:
    """The shooting fit's bound on a leg's length (:data:`odinc.compiler.shooting.cost.
    MAX_FIT_LEG_S`) on the planned legs, before the survey's coverage and the Eq. 18 stage,
    whose cost grows with the legs too (a 12 h hold after a survey pass was refused only
    after 13 s of coverage); the fit checks it again with the ramps."""
    from odinc.compiler.shooting.cost import MAX_FIT_LEG_S

    for leg in plan.legs:
        if leg.duration_s > MAX_FIT_LEG_S:
            raise MissionError(Problem(("discretise", "method"), (
                f"shooting: {leg.label} lasts {leg.duration_s:.0f} s; a leg fitted by shooting "
                f"may last at most {MAX_FIT_LEG_S:g} s: split the leg, or use discretise.method: "
                "impulse (--method impulse), which fits nothing")))


def compile_mission(mission: Mission, *, coverage: bool = True, samples: bool = True,
                    allocate: bool = True,
                    progress: Callable[[float, int, int], None] | None = None,
                    workers: int = 1, dask_address: str | None = None,
                    reference: bool = False, fit: bool = True) -> CompiledMission:
    """Plan, control, discretise and allocate a validated mission (Algorithm 1, steps 2–8).

    ``duration_s: auto`` legs get their durations first; the returned ``mission`` holds
    them. Saturation does not raise here: it is in ``thrust_summary.saturation``, and
    ``compile`` decides (:func:`odinc.compiler.thrusts.feasibility.saturation_error`).

    Raises
    ------
    odinc.errors.MissionError
        When the legs are inconsistent in sequence (with the field path of the leg), or
        the planned path comes closer to the mission's bulb than its clearance margin.
    odinc.errors.InfeasibleError
        When the working thrusters cannot produce a wrench the mission needs (failed
        thrusters; the lost degrees of freedom and the legs are named), no duration
        satisfies an ``auto`` leg, or (``method: shooting``) no schedule of ODIN's format
        reaches some leg's end at rest (the leg and the reason are named).

    Parameters
    ----------
    coverage : bool
        Measure the camera's coverage of the bulb (``survey``); commands that do not report
        it skip the cost (clearance is checked either way).
    samples : bool
        Keep the thrust schedule's per-sample arrays (``thrusts``: times, wrench, thrusts,
        voltages at every sample), as the commands that write or fly them need. Without,
        ``thrusts`` is None and only ``thrust_summary`` is computed, block by block, in
        memory independent of the schedule's length (``odinc check``; a one-day leg's
        arrays take over 300 MB while they are built).
    allocate : bool
        Allocate the schedule to the thrusters at every sample (``thrusts`` or
        ``thrust_summary``). Without, both are None: the six-dimensional schedule alone,
        for ``odinc table`` without ``--thrusters`` or ``--voltages``, which shows nothing
        of them. Whether the thrusters can produce what the plan needs is checked either
        way (``InfeasibleError``).
    progress : callable, optional
        ``progress(fraction, legs_done, legs)`` during the shooting fit
        (:func:`odinc.compiler.shooting.fit.refine_schedule`); not called with ``impulse``.
    workers : int
        Local worker processes for the shooting fit's independent flights (``--workers``):
        a whole number ≥ 1, or ValueError.
    dask_address : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler for them instead (``--executor``). Either
        way the result is the same, bit for bit (:class:`odinc.integrate.executors.JobPool`).
    reference : bool
        Fly the final schedule's nominal flight too (``reference``, NAME.reference.csv:
        ``odinc compile``). With ``--workers`` it flies in a worker while this process
        measures the coverage.
    fit : bool
        With ``method: shooting``, fit the schedule. Without, the mission is planned as for
        the fit (the pieces ``lost_dof: replan`` inserts are as long as the fit needs,
        :func:`odinc.compiler.failures.replan.fit_floor_s`) and its schedule is the Eq. 18
        one the fit would start from (``shooting`` None): ``odinc plan``'s preview, and
        ``simulate -c continuous``, which flies no schedule. What only the fit decides (an
        ``auto`` leg lengthened for the fitted plateaus, the fit's own size limits) is not.
    """
    from odinc.integrate.executors import checked_workers

    workers = checked_workers(workers)  # before any work, whatever the method
    spec = mission_record(mission)
    if spec.survey is not None:  # geometric legs: their size before any is built (issue #13)
        from odinc.compiler.survey.size import check_expansion_size

        check_expansion_size(spec)
    model = vehicle_model(mission)
    layout = thruster_layout(mission)
    auto_durations: tuple[ChosenDuration, ...] = ()
    replan, replaced_autos = None, ()
    written = spec
    if spec.lost_dof == "replan" and layout.rank < 6:  # issue #27: before `auto`
        from odinc.compiler.failures.replan import replan_mission

        spec, replan, replaced_autos = replan_mission(spec, model, layout)
    if any(auto_legs(spec.legs)):  # the search and its module only for `auto` legs
        from odinc.compiler.auto.duration import resolve_auto_durations

        spec, auto_durations = resolve_auto_durations(spec, model, layout)
    auto_durations += replaced_autos
    rewrite = replan.rewrite() if replan and replan.replaced else None
    d = spec.discretise
    rate = d.sample_rate_hz
    survey, flown = None, None
    from odinc.integrate.executors import IN_PROCESS, JobPool

    fitted = d.method == "shooting" and fit
    undone = (0, 0)  # flights and batch runs of the fits an `auto` leg's lengthening redid
    with JobPool(workers, dask_address) if fitted else nullcontext(IN_PROCESS) as pool:
        for refits in itertools.count():
            plan, nearest, impulse, shooting = _planned(spec, model, layout, rewrite, pool,
                                                        progress, fitted, uploaded=fit)
            if shooting is None or not auto_durations:
                break
            # `auto` legs judged on the fitted plateaus: lengthened (and all fitted again)
            # where those leave the margin the search kept on Eq. 18's.
            from odinc.compiler.auto.duration import (
                MAX_AUTO_REFITS,
                lengthened_for_the_deviation,
                lengthened_for_the_fit,
            )
            from odinc.compiler.auto.duration import with_durations as with_record_durations

            auto_durations, longer = lengthened_for_the_fit(
                auto_durations, plan, np.stack([p.wrench for p in shooting.schedule.plateaus], axis=1),
                shooting.plateau_leg, layout, spec.margin, spec.allocation)
            # ... and where the fitted schedule strays over the deviation limits.
            auto_durations, longer = lengthened_for_the_deviation(
                auto_durations, plan, shooting.path_deviation_m, shooting.attitude_deviation_deg,
                d.max_path_deviation_m, d.max_attitude_deviation_deg, longer)
            if not longer or refits == MAX_AUTO_REFITS:
                shooting = replace(shooting, flights=shooting.flights + undone[0],
                                   batch_runs=shooting.batch_runs + undone[1])
                break
            undone = (undone[0] + shooting.flights, undone[1] + shooting.batch_runs)
            spec = with_record_durations(spec, longer)
            auto_durations = tuple(replace(c, duration_s=longer[c.path]) if c.path in longer
                                   else c for c in auto_durations)
        schedule = impulse if shooting is None else shooting.schedule
        thrusts, summary = _allocated(spec, layout, schedule, rate, allocate, samples)
        # The nominal flight goes to the pool (with --workers, a worker flies it while this
        # process measures the coverage: 0.29 s and 0.25 s on the full survey); not for a
        # schedule the command refuses unless told (saturation, deviation: exit 1), whose
        # outputs are seldom written (reference_flight flies it then).
        refused = (summary is not None and len(summary.saturation) > 0) or (
            shooting is not None and bool(
                np.any(shooting.path_deviation_m > d.max_path_deviation_m)
                or np.any(shooting.attitude_deviation_deg > d.max_attitude_deviation_deg)))
        nominal = (pool.submit(_nominal_job, (model, schedule, plan, rate))
                   if reference and not refused else None)
        if spec.survey is not None and coverage:
            from odinc.compiler.survey.clearance import survey_report  # surveys only

            survey = survey_report(spec.survey, plan, nearest)
        if nominal is not None:
            flown = pool.result(nominal)
    return CompiledMission(_as_compiled(mission, written, spec), model, plan, schedule,
                           tuple(model_warnings(mission, model) + surface_warnings(plan)),
                           survey=survey, layout=layout, thrusts=thrusts,
                           auto_durations=auto_durations,
                           impulse_schedule=None if shooting is None else impulse,
                           shooting=shooting, thrust_summary=summary, replan=replan,
                           reference=flown)


def _planned(spec: MissionRecord, model: VehicleModel, layout: ThrusterLayout,
             rewrite: Callable | None, pool: Any,
             progress: Callable[[float, int, int], None] | None, fitted: bool,
             uploaded: bool = True) -> tuple:
    """The plan of ``spec`` (its size, flow samples and clearance checked), its Eq. 18
    schedule, and when ``fitted`` (``discretise.method: shooting``, not a preview) its fit
    (:func:`compile_mission`'s steps 2–5, before any allocation): (plan, nearest approach
    to the bulb or None, impulse schedule, ShootingResult or None). ``uploaded``: the
    schedule is what the command makes (not ``plan``'s preview, nor the continuous control
    ``simulate -c continuous`` flies), so an Eq. 18 one that cannot turn a settle is refused."""
    plan = plan_mission(spec, rewrite=rewrite)
    d = spec.discretise
    rate = d.sample_rate_hz
    _check_size(plan.duration_s, rate, ramps_lower_bound_s(len(plan.legs), d))  # geometric, auto legs
    _check_flow_samples(plan, rate)
    if fitted:
        _check_fit_length(plan)
    if spec.survey_problem is not None:
        raise MissionError(spec.survey_problem)
    nearest = None
    if spec.survey is not None:  # clearance is validation: before any flight (coverage after)
        from odinc.compiler.survey.clearance import check_clearance  # surveys only

        nearest = check_clearance(spec.survey, plan)
    if d.method == "impulse" and uploaded:  # the fit would turn it with moments of its own
        _check_settles_turn(model, plan)
    impulse = discretise(model, plan, d.ramp_s, d.ramp_mode)
    _check_size(plan.duration_s, rate, impulse.duration_s - plan.duration_s)  # before any sample
    check_reachable(layout, plan, impulse)  # what the plan itself needs of the thrusters
    if not fitted:
        return plan, nearest, impulse, None
    from odinc.compiler.shooting.fit import refine_schedule  # flies the model: only here

    # With failed thrusters (rank < 6) the fit stays in their span (issue #27).
    span = None if layout.rank == 6 else _span_basis(layout)

    def fit_with(unheld: frozenset, undone: ShootingResult | None) -> ShootingResult:
        out = refine_schedule(model, plan, impulse, max_plateau_s=d.max_plateau_s,
                              track=d.track_path, max_path_deviation_m=d.max_path_deviation_m,
                              span=span, progress=progress, pool=pool, unheld=unheld)
        return out if undone is None else replace(  # the tally counts the fit undone too
            out, flights=out.flights + undone.flights,
            batch_runs=out.batch_runs + undone.batch_runs,
            iterations=readonly(out.iterations + undone.iterations, int),
            jacobians=readonly(out.jacobians + undone.jacobians, int))

    def saturating(fit: ShootingResult, held_only: bool) -> frozenset:
        legs = np.flatnonzero(fit.held_end) if held_only else np.arange(len(plan.legs))
        return saturating_legs(layout, spec.allocation, fit.schedule, legs.tolist())

    failure: InfeasibleError | None = None
    shooting: ShootingResult | None = None
    try:
        shooting = fit_with(frozenset(), None)
        # A held end (a leg ending on its hold wrench) brakes a ramp earlier, harder: where
        # that asks more than the thrusters have, those legs are fitted to their ends alone,
        # with the legs the fit did not hold (until no held leg saturates: freed, a leg's
        # braking is its successor's entry, which may then saturate in turn).
        over = saturating(shooting, True)
        for _ in range(HELD_SATURATION_REFITS):
            if not over:
                break
            shooting = fit_with(over | frozenset(np.flatnonzero(~shooting.held_end).tolist()),
                                shooting)
            over = saturating(shooting, True)
    except InfeasibleError as exc:
        failure = exc
    # Held ends are kept where they fly as asked; where they do not (a leg end missed, a
    # limit passed, saturation), the fit is the one without them, every leg fitted to its
    # end alone (as before held ends, so that `auto` legs are lengthened and the mission is
    # judged as it was), unless that one cannot reach the leg ends either.
    if len(plan.legs) > 1 and (shooting is None or failure is not None or (
            shooting.held_end.any() and not _flies(shooting, d, saturating))):
        try:
            alone: ShootingResult | None = fit_with(frozenset(range(len(plan.legs))), shooting)
        except InfeasibleError:
            alone = None  # it reaches no more leg ends: the held fit and its failure stand
        if alone is not None:
            shooting, failure = alone, None
    if failure is not None:
        raise _with_saturation(failure, spec, layout, impulse) from None
    assert shooting is not None  # (a fit that raised left its failure)
    check_reachable(layout, plan, shooting.schedule)  # and what the fit asks of them
    # shooting's splits add ramps
    _check_size(plan.duration_s, rate, shooting.schedule.duration_s - plan.duration_s)
    return plan, nearest, impulse, shooting


#: Fits again at most with saturating held legs freed before the fit without held ends is
#: the result (a freed leg's braking is its successor's entry, and a review found a chain
#: of two; each refit is a whole fit, and a mission refused either way paid for them all:
#: an attack's took 17.4 s instead of 3.5 s).
HELD_SATURATION_REFITS = 2


def _flies(shooting: ShootingResult, d, saturating: Callable) -> bool:
    """Whether the fit flies as asked: every leg within discretise's path and attitude
    deviation limits, and no leg's plateaus past a thruster's range (``saturating(fit,
    False)``, every leg's)."""
    return not (np.any(shooting.path_deviation_m > d.max_path_deviation_m)
                or np.any(shooting.attitude_deviation_deg > d.max_attitude_deviation_deg)
                or saturating(shooting, False))


def _check_settles_turn(model: VehicleModel, plan: Plan) -> None:
    """Refuse the Eq. 18 schedule of ``settle`` legs that it cannot bring to their attitude
    (:func:`odinc.compiler.schedule.continuous.unturned_settles`): exit 1, one line a leg."""
    from odinc.compiler.schedule.continuous import unturned_settles

    unturned = unturned_settles(model, plan)
    if not unturned:
        return
    arm = (np.asarray(model.weight_n, float) * np.asarray(model.cg_m, float)
           - np.asarray(model.buoyancy_n, float) * np.asarray(model.cb_m, float))
    none = ("restoring: ignore: no restoring moment" if not model.restoring else
            "W r_G = B r_B: no restoring moment" if not np.any(arm) else None)

    def why(reason: str) -> str:
        if none is not None:
            return f"nothing turns it here ({none})"
        if reason == "start":
            return ("nothing turns it from its start, an equilibrium of that control too "
                    "(the restoring moment is the same there as at the attitude)")
        return ("its attitude is no stable equilibrium of that control: the restoring moment "
                "turns the vehicle away from it (past 90 deg of tilt it rights itself instead)")

    raise InfeasibleError(
        f"settle: {len(unturned)} settle leg{'s' if len(unturned) > 1 else ''} cannot be flown "
        f"to its attitude with discretise.method: impulse",
        [Problem(leg.path, (
            f"{leg.label}: a settle turns the vehicle by its restoring moment alone (its control "
            f"is the hold wrench of its attitude), and {why(reason)}: its Eq. 18 schedule does "
            f"not bring the vehicle the {math.degrees(angle):.3g} deg to the attitude; use a "
            "'rotate', or discretise.method: shooting (whose fit turns it)"))
         for leg, angle, reason in unturned])


def _with_saturation(exc: InfeasibleError, spec: MissionRecord, layout: ThrusterLayout,
                     impulse: Schedule) -> InfeasibleError:
    """A failed fit's error, with a line saying so when the Eq. 18 schedule it started from
    already saturates thrusters: then what the legs ask of the thrusters (a hold against an
    offset centre of gravity, a fast leg) is the likelier cause, which no fit and no
    lengthening of the leg that failed may cure (found by an attack: a 0.5 m offset's
    600 N·m, a fit "off by 170 deg" with the advice to lengthen the leg)."""
    from odinc.compiler.thrusts.summary import thrust_summary

    summary = thrust_summary(layout, impulse, spec.discretise.sample_rate_hz, spec.allocation)
    if not len(summary.saturation):
        return exc
    names = list(dict.fromkeys(summary.saturation.thruster_name))
    line = (f"the Eq. 18 schedule the fit starts from already saturates {len(names)} "
            f"thruster{'s' if len(names) > 1 else ''} ({', '.join(names)}) at "
            f"{summary.saturated_sample_count} of {summary.sample_count} samples: the legs may "
            "ask more of the thrusters than they give, which no fit changes; "
            "--method impulse shows where (check, table --thrusters)")
    return InfeasibleError(str(exc), [*exc.details, Problem(("legs",), line)], exc.mission)


def _as_compiled(mission: Mission, written: MissionRecord, compiled: MissionRecord) -> Mission:
    """``mission`` with the durations the compiler chose (``compiled``'s legs) in place of
    the ``auto`` of ``written``'s (the same object when it has none)."""
    paths = [path for path, _ in auto_legs(written.legs)]
    if not paths:
        return mission
    return with_durations(mission, {path: leg_at(compiled, path).duration_s for path in paths})


def plan_depends_on_fit(mission: Mission) -> bool:
    """Whether the plan of a validated mission depends on its shooting fit, so that
    :func:`compile_mission` without ``fit`` would plan other legs than with it: a shooting
    mission with an ``auto`` leg (lengthened where the fitted plateaus leave the margin) or
    with ``lost_dof: replan`` and a failed thruster (its inserted pieces are ``auto``)."""
    spec = mission_record(mission)
    if spec.discretise.method != "shooting":
        return False
    return any(auto_legs(spec.legs)) or (spec.lost_dof == "replan"
                                         and thruster_layout(mission).rank < 6)


def mission_motions(mission: Mission) -> MotionsReport | None:
    """What the working thrusters of a validated mission can still do along its legs as
    planned (:func:`odinc.compiler.failures.capability.legs_motions`, ``odinc check``'s
    block); None when no thruster has failed."""
    from odinc.compiler.failures.capability import legs_motions

    layout = thruster_layout(mission)
    if not np.any(layout.failed):
        return None
    return legs_motions(mission_record(mission), vehicle_model(mission), layout)
