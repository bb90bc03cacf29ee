"""Shooting on the plateau values (issue 9; spec 4.7): the upload schedule, in ODIN's format
(plateaus joined by ``ramp_s`` linear ramps, the Eq. 18 knot times plus split plateaus),
whose plateau values are fitted so that, flown through the one model (Eqs. 11–12) from the
planned start, it reaches every leg's planned end pose at rest. Starts from the Eq. 18
impulse means and changes them as little as the targets allow (minimum-norm Gauss–Newton
steps, one batched Jacobian, Broyden updates). Design: docs/design/shooting.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from odinc._numeric import readonly
from odinc._record import Record, ValueRecord, record
from odinc.compiler.planning import Plan
from odinc.compiler.schedule import Schedule, interval_means
from odinc.compiler.shooting_cost import check_fit_cost
from odinc.compiler.shooting_flights import (
    ReleaseState,
    fit_failure,
    fly_leg,
    leg_jacobians,
    release_state,
    shooting_legs,
)
from odinc.compiler.shooting_layout import (
    doubled,
    gram_factor,
    layout_schedule,
    plateau_layout,
    restricted,
    split_plateau,
)
from odinc.errors import InfeasibleError
from odinc.integrate.defaults import DEFAULT_TOLERANCE
from odinc.model.dynamics import VehicleModel

METHOD = ("gauss-newton shooting on plateau values, leg by leg, acceleration-weighted "
          "L2-minimum-norm steps; batched central-difference Jacobian, then Broyden updates "
          "with Levenberg-Marquardt backtracking")
#: Central-difference perturbation of a plateau value, N or N·m.
PERTURBATION = 1e-3
#: Relative cut-off of the singular values in the minimum-norm steps.
RCOND = 1e-10
#: A leg whose scaled residual does not fall below this fraction of the last one after a
#: step is re-linearised.
PROGRESS = 0.9
#: Levenberg–Marquardt after a failed step: μ (relative to the largest singular value)
#: starts at MU_START and grows by MU_FACTOR per failure, shrinks by it per success; past
#: MU_RELINEARISE the leg is re-linearised (one batch of the leg costs several of its
#: flights, a failed step one).
MU_START = 1e-4
MU_FACTOR = 10.0
MU_RELINEARISE = 0.05
#: Trial flights while a leg end is off by more than COARSE_ABOVE (m, or its equivalent in
#: the other residuals scaled by the aim) use COARSE_TOLERANCE and COARSE_MAX_STEP_S
#: (their own error is then about 3e-5 m on a 50 s mission: 3 % of the residual at most).
COARSE_ABOVE = 1e-3
COARSE_TOLERANCE = 1e-5
COARSE_MAX_STEP_S = 3.0
#: Extra splits of a leg that cannot reach its end with the plateaus it has.
MAX_RETRY_SPLITS = 2
#: The batch integrator's tolerance for the Jacobians (its runs share their steps, so the
#: differences stay smooth; 1e-5 gives them to about 2e-5 relative on the paper missions).
JACOBIAN_TOLERANCE = 1e-5
#: A leg whose weighted Jacobian has σ_min/σ_max below this gets its last plateau split:
#: ODIN's 30–50 s pitched translations are near 1e-5, the other legs of the shipped
#: missions above 3e-3.
SPLIT_CONDITION = 1e-3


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
        Forward-difference Jacobians per leg (1, plus one per re-linearisation).
    extra_knots : (L,) int
    position_error_m, attitude_error_deg, speed_m_s, angular_speed_deg_s : (L,)
        The leg ends' residuals after refinement (single flights of each leg from its
        planned start): |p − p_end|, angle of R_endᵀ R, |ν|, |Ω|.
    initial_position_error_m, initial_attitude_error_deg, initial_speed_m_s,
    initial_angular_speed_deg_s : (L,)
        The same for the Eq. 18 values on the refined layout (before any step).
    plateau_leg : (P,) int
        Leg of each refined plateau.
    plateau_change : (6, P)
        Refined minus Eq. 18 value of every plateau, N and N·m (a split plateau's pieces
        both start from its Eq. 18 value).
    path_deviation_m : (L,)
        Each leg's path deviation: the largest distance from its planned path of the leg
        flown alone with the refined schedule (:func:`odinc.compiler.shooting_tracking.leg_deviations`).
    release : ReleaseState
    flights : int
        Single-run leg flights.
    batch_runs : int
        Runs flown in batches (all batches).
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


def _conditioning(jac: np.ndarray, factor: np.ndarray, metric: np.ndarray) -> float:
    """Smallest over largest singular value of a leg's weighted Jacobian J (L ⊗ W^½)⁻ᵀ."""
    lt = np.kron(factor, np.diag(np.sqrt(metric)))
    sv = np.linalg.svd(np.linalg.solve(lt, jac.T).T, compute_uv=False)
    return float(sv[-1] / sv[0]) if sv[0] > 0.0 else 0.0



def refine_schedule(
    model: VehicleModel,
    plan: Plan,
    schedule: Schedule,
    *,
    max_plateau_s: float | None = None,
    aim: Tolerance = AIM,
    required: Tolerance = REQUIRED,
    max_iterations: int = 30,
    perturbation: float = PERTURBATION,
    wrench_weight: np.ndarray | None = None,
    jacobian_tolerance: float = JACOBIAN_TOLERANCE,
    rtol: float = DEFAULT_TOLERANCE,
    atol: float = DEFAULT_TOLERANCE,
    track: bool = True,
    span: np.ndarray | None = None,
    progress: Callable[[float, int, int], None] | None = None,
) -> ShootingResult:
    """Plateau values such that the schedule reaches every leg's planned end at rest.

    Starts from the Eq. 18 impulse means (``schedule``, from
    :func:`odinc.compiler.schedule.discretise`) and solves the 12 end conditions of every leg
    (planned end position and attitude, zero twist, judged where the leg's last plateau
    ends) leg by leg, by Gauss–Newton with L²-minimum-norm steps, one batched Jacobian
    and Broyden updates (docs/design/shooting.md). The flights are those of the ``pwc``
    control: the model of :func:`odinc.model.dynamics.forward_dynamics` (Eqs. 11–12, whose
    inverse is the Eq. 15 control the plateaus average), odinc's DOP853 integrator.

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
    perturbation : float
        Central-difference step of the plateau values, N and N·m.
    wrench_weight : (6,), optional
        Weights W of the minimum-norm steps, ‖Δσ‖² = ∫ Δσᵀ W Δσ dt, in 1/N² and 1/(N·m)²;
        by default G⁻² (the change of the commanded acceleration, see the module
        docstring). E.g. diag((T Tᵀ)⁻¹) of a thruster matrix T weighs thrust instead.
    jacobian_tolerance : float
        rtol = atol of the batch integrations for the Jacobians.
    rtol, atol : float
        The integrator's tolerances for the residual flights (those of ``fly`` by
        default).
    progress : callable, optional
        ``progress(fraction, legs_done, legs)`` as the fit goes: the legs solved, then
        (with ``track``) the tracking pass and the legs solved again.
    track : bool
        After a leg's end is reached, move its plateaus towards the plan along the leg with
        the end conditions held (:mod:`odinc.compiler.shooting_tracking`), then reach the
        end again; a leg that would not is left as it was.
    span : (6, r), optional
        Orthonormal basis of the wrenches the plateaus may take: with failed thrusters
        (issue #27) the span of the working ones. The Eq. 18 values lie in it, and every
        step is restricted to it (the Jacobians act on the span only, each step projected
        onto it), so the fitted schedule stays producible. None: all of R⁶.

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
    def means(p: int, cuts: np.ndarray) -> np.ndarray:
        return interval_means(model, plan.legs[schedule.plateaus[p].leg_index], cuts)

    layout = plateau_layout(schedule, len(plan.legs), max_plateau_s, means)
    # The fit's size before any flight: over the limits, one located line (issue #25).
    long_s = None if max_plateau_s is None else 2.0 * max_plateau_s
    check_fit_cost(layout, len(plan.legs), lambda i: plan.legs[i].label, long_s)
    legs = shooting_legs(plan, layout)
    n = len(legs)
    metric = (1.0 / model.generalized_mass) ** 2 if wrench_weight is None else np.asarray(
        wrench_weight, dtype=float)

    def gram(lay, lg):
        return gram_factor(lay.end_s[lg.plateaus] - lay.start_s[lg.plateaus], lay.ramp_s,
                           long_s)

    # The Eq. 18 schedule's leg ends, and every leg's Jacobian there, all legs at once.
    flights = n
    try:
        residual0 = [fly_leg(model, layout, lg, layout.value, rtol, atol) for lg in legs]
        # The batch flies every leg with its last plateau split in two (equal values
        # either side of the new ramp: the same control). A leg whose end conditions its
        # plateaus barely control unsplit (the lightly damped pitch and roll pendulum
        # under long plateaus) keeps the split; the others get their unsplit Jacobian by
        # adding the two pieces' columns (∂r/∂x = ∂r/∂x₁ + ∂r/∂x₂ at x₁ = x₂ = x).
        trial_layout, split_at = layout, {}
        for i in range(n):
            candidate = split_plateau(trial_layout, i, last=True) or split_plateau(trial_layout, i)
            if candidate is not None:
                trial_layout, split_at[i] = candidate
        trial_legs = shooting_legs(plan, trial_layout)
        jacobians, batch_runs = leg_jacobians(model, trial_layout, trial_legs, trial_layout.value,
                                           perturbation, jacobian_tolerance, jacobian_tolerance)
        keep = set()
        for i, k in split_at.items():
            local = k - int(trial_legs[i].plateaus[0])  # the first piece, within the leg
            jac = jacobians[i]
            c = 6 + 6 * local
            merged = np.concatenate([jac[:, :c], jac[:, c:c + 6] + jac[:, c + 6:c + 12],
                                     jac[:, c + 12:]], axis=1)
            if _conditioning(merged[:, 6:], gram(layout, legs[i]), metric) < SPLIT_CONDITION:
                keep.add(i)
            else:
                jacobians[i] = merged
        for i in sorted(keep, reverse=True):  # later legs first: indices before stay valid
            split = split_plateau(layout, i, last=True) or split_plateau(layout, i)
            if split is not None:  # always: the trial layout split this leg alike
                layout = split[0]
        legs = shooting_legs(plan, layout)
    except RuntimeError as exc:
        raise InfeasibleError(f"shooting: the Eq. 18 schedule could not be flown: {exc}") from None
    factors = [gram(layout, lg) for lg in legs]
    values = layout.value.copy()
    projector = None if span is None else np.asarray(span, float) @ np.asarray(span, float).T
    initial = np.stack(residual0, axis=1)
    final = np.empty_like(initial)
    why: dict[int, str] = {}  # why a leg did not get there (read only when it did not)
    end_jacobians: dict[int, np.ndarray] = {}  # each leg's (12, 6 + 6 P_i) where it ended
    iterations = np.zeros(n, dtype=int)
    jac_count = np.ones(n, dtype=int)
    # Leg by leg, in order: a leg's entry is then final (its predecessor is solved). A leg
    # that cannot get there with its plateaus (a fresh Jacobian finds no descent, or the
    # steps run out) gets its last plateau split, up to MAX_RETRY_SPLITS times, and
    # goes on from where it stands with the split layout's Jacobian.
    for i in range(n):
        lg = legs[i]
        entry0 = layout.value[:, lg.entry] if lg.entry >= 0 else np.zeros(6)
        residual_i, jac_i = residual0[i], jacobians[i]
        budget = max_iterations
        for attempt in range(MAX_RETRY_SPLITS + 1):
            solved = _solve_leg(model, layout, lg, values, entry0, residual_i, jac_i,
                                factors[i], metric, aim, budget, perturbation,
                                jacobian_tolerance, rtol, atol, projector=projector)
            values[:, lg.plateaus] = solved.values
            iterations[i] += solved.iterations
            jac_count[i] += solved.jacobians
            flights += solved.flights
            batch_runs += solved.batch_runs
            budget -= solved.iterations
            done = aim.scaled(solved.residual)[0] <= 1.0 or (
                not solved.stalled and required.scaled(solved.residual)[0] <= 1.0)
            if done or attempt == MAX_RETRY_SPLITS:
                break
            # Freedom near the end: the end state of the lightly damped roll/pitch
            # pendulum answers a moment long before the end barely, and alike for every
            # early plateau; so the last plateau is split (or the longest, if it is short).
            split = split_plateau(layout, i, last=True) or split_plateau(layout, i)
            if split is None or budget <= 0:
                why[i] = ("its plateaus are too short to split by another ramp of "
                          f"{layout.ramp_s:g} s" if split is None else
                          f"the {max_iterations} Gauss–Newton steps ran out")
                break
            layout, k = split
            values = doubled(values, k)
            legs = shooting_legs(plan, layout)
            lg = legs[i]
            factors = [gram(layout, g) for g in legs]
            try:
                (jac_i,), runs = leg_jacobians(model, layout, [lg], values, perturbation,
                                            jacobian_tolerance, jacobian_tolerance)
            except RuntimeError as exc:
                why[i] = f"the sensitivity flights could not be integrated: {exc}"
                break
            batch_runs += runs
            jac_count[i] += 1
            entry0 = values[:, lg.entry] if lg.entry >= 0 else np.zeros(6)
            residual_i = solved.residual
        final[:, i] = solved.residual
        end_jacobians[i] = solved.jacobian
        if progress is not None:  # the first solve is about half the fit with tracking
            progress((i + 1) / n * (0.5 if track else 1.0), i + 1, n)
        if i not in why:
            why[i] = (f"the residual stops falling (no descent even with a fresh Jacobian, "
                      f"after {int(iterations[i])} steps and {int(np.sum(layout.leg == i))} "
                      f"plateaus)" if solved.stalled else
                      f"the {max_iterations} Gauss–Newton steps ran out")
    if track:
        # The tracking pass of every reached leg (their flights share batches), then every
        # leg end reached again in order: a leg's entry is its predecessor's last plateau.
        from odinc.compiler.shooting_tracking import track_legs

        reached = [legs[i] for i in range(n) if aim.scaled(final[:, i])[0] <= 1.0]
        tracked = track_legs(model, plan, layout, reached, values, perturbation,
                             jacobian_tolerance, projector=projector)
        if progress is not None:
            progress(0.75, 0, n)
        solved_values = values.copy()
        for i, t in tracked.items():
            values[:, legs[i].plateaus] = t.values
            batch_runs += t.batch_runs
        for i in range(n):
            if progress is not None:
                progress(0.75 + 0.25 * i / n, i, n)
            lg = legs[i]
            moved_entry = lg.entry >= 0 and not np.array_equal(values[:, lg.entry],
                                                               solved_values[:, lg.entry])
            if i not in tracked and not moved_entry:
                continue
            entry0 = solved_values[:, lg.entry] if lg.entry >= 0 else np.zeros(6)
            jac = end_jacobians[i]
            # From the tracked values (their end residual from the pass's batch), else, or
            # when that fails, from the values as solved; either moved to the new entry.
            starts = [(tracked[i].values, tracked[i].end_residual, np.concatenate(
                [jac[:, :6], tracked[i].end_jacobian], axis=1))] if i in tracked else []
            starts.append((solved_values[:, lg.plateaus], final[:, i], jac))
            for x0, r0, j0 in starts:
                values[:, lg.plateaus] = x0
                redo = _solve_leg(model, layout, lg, values, entry0, r0, j0, factors[i],
                                  metric, aim, max_iterations, perturbation,
                                  jacobian_tolerance, rtol, atol, predicted=True,
                                  projector=projector)
                flights += redo.flights
                batch_runs += redo.batch_runs
                iterations[i] += redo.iterations
                jac_count[i] += redo.jacobians
                if aim.scaled(redo.residual)[0] <= 1.0:
                    break
            values[:, lg.plateaus] = redo.values
            final[:, i] = redo.residual
            if aim.scaled(redo.residual)[0] > 1.0:
                why[i] = ("after its predecessor's tracking pass, " + (
                    "the residual stops falling" if redo.stalled else
                    f"the {max_iterations} Gauss–Newton steps ran out"))
    extra = np.array([np.sum(layout.leg == i) - sum(p.leg_index == i for p in schedule.plateaus)
                      for i in range(n)]) * 2

    bad = [i for i in range(n) if required.scaled(final[:, i])[0] > 1.0]
    if bad:
        raise fit_failure(legs, {i: why[i] for i in bad}, {i: final[:, i] for i in bad})
    last = plan.legs[-1]
    end_rot, end_pos = last.end_pose()
    release = release_state(model, layout, values, end_pos, end_rot, rtol, atol)
    from odinc.compiler.shooting_tracking import leg_deviations

    deviation = leg_deviations(model, plan, layout, legs, values, jacobian_tolerance)
    f_ang, i_ang = (np.degrees(np.linalg.norm(x[3:6], axis=0)) for x in (final, initial))
    return ShootingResult(
        schedule=layout_schedule(layout, values, schedule.mode),
        method=METHOD,
        iterations=readonly(iterations, int),
        jacobians=readonly(jac_count, int),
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
        flights=flights,
        batch_runs=batch_runs,
        path_deviation_m=readonly(deviation),
    )


@record
class _Solved(Record):
    values: np.ndarray  # (6, P_i)
    residual: np.ndarray  # (12,)
    iterations: int
    jacobians: int  # re-linearisations
    flights: int
    batch_runs: int
    stalled: bool  # no descent found from the returned point
    jacobian: np.ndarray  # (12, 6 + 6 P_i) where it ends (Broyden-updated)


def _solve_leg(model, layout, leg, values, entry0, residual0, jacobian, factor, metric, aim,
               max_iterations, perturbation, jacobian_tolerance, rtol, atol,
               predicted: bool = False, projector: np.ndarray | None = None) -> _Solved:
    """One leg's shooting problem, its entry (``values[:, leg.entry]``) fixed.

    ``residual0`` (12,) and ``jacobian`` (12, 6 + 6 P_i) are those of the Eq. 18 values with
    the Eq. 18 entry ``entry0``; the first residual is predicted from them for the actual
    entry. Broyden-updated Gauss–Newton with backtracking: a step that does not lower the
    residual is undone and halved (its secant information is kept), and a leg that keeps
    failing, or progresses too slowly, is re-linearised on its own. ``projector`` (6, 6):
    the steps stay in its range (:func:`restricted`).
    """
    weight = np.repeat([1.0 / aim.position_m, 1.0 / aim.attitude_rad, 1.0 / aim.speed_m_s,
                        1.0 / aim.angular_speed_rad_s], 3)
    p = leg.plateaus
    vals = values.copy()
    x = vals[:, p].copy()
    entry = vals[:, leg.entry] if leg.entry >= 0 else np.zeros(6)
    jac = restricted(jacobian[:, 6:], projector)
    residual = residual0 + jacobian[:, :6] @ (entry - entry0)  # predicted
    # Whether ``residual`` was flown (at the flights' tolerance): not when the entry moved,
    # nor when the caller says ``residual0`` is itself a prediction.
    known = not predicted and not np.any(entry != entry0)
    mu = 0.0  # Levenberg–Marquardt parameter, relative to the largest singular value
    iterations = relinearised = flights = batch_runs = 0
    at_linearisation = math.inf  # the merit where the Jacobian was last re-computed
    stalled = False
    # (L ⊗ W^½)⁻¹ of the minimum-norm steps, the same for all of them.
    lt_inv = np.linalg.inv(np.kron(factor, np.diag(np.sqrt(metric))))

    def fly(xv, coarse=False):
        vals[:, p] = xv
        try:
            if coarse:
                return fly_leg(model, layout, leg, vals, COARSE_TOLERANCE, COARSE_TOLERANCE,
                                COARSE_MAX_STEP_S)
            return fly_leg(model, layout, leg, vals, rtol, atol)
        except RuntimeError:
            return np.full(12, np.inf)

    # Far from the end (a residual above COARSE_ABOVE), trial flights are coarse: their
    # error is a few 1e-5 of the residual. Below it, the point is flown again at the
    # flights' tolerance and every later flight is.
    coarse = bool(known and np.isfinite(residual).all()
                  and float(np.linalg.norm(weight * residual)) > COARSE_ABOVE / aim.position_m)

    while iterations < max_iterations:
        if known and float(aim.scaled(residual)[0]) <= 1.0:
            break
        dx = _step(jac, lt_inv, weight, residual, mu)
        if projector is not None:  # J Π δ = J_Π δ: the projected step solves the same model
            dx = projector @ dx
        trial = fly(x + dx, coarse)
        flights += 1
        iterations += 1
        dr = trial - residual
        dz = dx.T.ravel()
        # Broyden's (good) rank-one secant update; not from a predicted residual, whose
        # error (that of the entry's effect) is no part of this step.
        if known and np.all(np.isfinite(dr)):
            jac = jac + np.outer(dr - jac @ dz, dz) / (dz @ dz)
        before = float(np.linalg.norm(weight * residual))
        after = float(np.linalg.norm(weight * trial))
        if after < before:
            slow = after > PROGRESS * before
            x, residual, known = x + dx, trial, True
            mu = mu / MU_FACTOR if mu > MU_START else 0.0
            if coarse and after <= COARSE_ABOVE / aim.position_m:
                coarse, slow = False, False
                residual = fly(x)
                flights += 1
        else:
            slow = False
            mu = max(MU_START, mu * MU_FACTOR)
            if not known:  # the prediction was wrong: fly the point itself
                residual, known = fly(x, coarse), True
                flights += 1
        if (slow or mu > MU_RELINEARISE) and iterations < max_iterations:
            now = float(np.linalg.norm(weight * residual))
            if now > PROGRESS * at_linearisation:
                stalled = True  # a fresh Jacobian did not help either
                break
            at_linearisation = now
            vals[:, p] = x
            try:
                (full,), runs = leg_jacobians(model, layout, [leg], vals, perturbation,
                                           jacobian_tolerance, jacobian_tolerance)
            except RuntimeError:
                break
            jac = restricted(full[:, 6:], projector)
            relinearised += 1
            batch_runs += runs
            mu = min(mu, MU_START)
    if not known:
        residual = fly(x)
        flights += 1
    return _Solved(x, residual, iterations, relinearised, flights, batch_runs, stalled,
                   np.concatenate([jacobian[:, :6], jac], axis=1))


def _step(jac: np.ndarray, lt_inv: np.ndarray, weight: np.ndarray, residual: np.ndarray,
          mu: float) -> np.ndarray:
    """The Gauss–Newton step (6, P) of one leg's plateau values.

    With μ = 0, the least change in the norm ‖Δσ‖² = Δxᵀ (G ⊗ W) Δx that the linear model
    J (12, 6P) says removes the residual r (12,): with G = L Lᵀ (L the leg's Gram factor),
    W = diag(metric), ``lt_inv`` = (L ⊗ W^½)⁻¹ and A = J (L ⊗ W^½)⁻ᵀ,
    Δx = −(L ⊗ W^½)⁻ᵀ A⁺ r (singular values below :data:`RCOND` of the largest cut). With
    μ > 0, Levenberg–Marquardt on the residual scaled by ``weight`` (12,): the
    pseudo-inverse's 1/s becomes s/(s² + (μ s₁)²), which shortens the step and keeps it out
    of the directions the leg barely controls.
    """
    a = weight[:, None] * (jac @ lt_inv.T)
    u_, s, vt = np.linalg.svd(a, full_matrices=False)
    if s.size == 0 or s[0] == 0.0:
        return np.zeros((6, jac.shape[1] // 6))
    keep = s > RCOND * s[0]
    gain = np.where(keep, s / (s * s + (mu * s[0]) ** 2 + ~keep), 0.0)
    u = -(vt.T @ (gain * (u_.T @ (weight * residual))))
    return (lt_inv.T @ u).reshape(-1, 6).T
