"""One leg's shooting problem (:mod:`odinc.compiler.shooting`): Gauss–Newton with
Levenberg–Marquardt backtracking on the leg's plateau values, its entry fixed, and the
minimum-norm step; Newton steps (each trial's Jacobian from its variational equations)
while the leg end is far, Broyden's updates near it. The fit's settings that every leg
shares are one frozen record (:class:`LegSettings`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from odinc._record import Record, record
from odinc.compiler.shooting.flights import (
    ShootingLeg,
    fitted_columns,
    fitted_step,
    fly_leg,
    fly_leg_linearised,
    leg_jacobian,
)
from odinc.compiler.shooting.layout import PlateauLayout
from odinc.integrate.defaults import DEFAULT_MAX_STEP_S
from odinc.model.dynamics import VehicleModel

if TYPE_CHECKING:
    from odinc.compiler.shooting.fit import Tolerance

#: Relative cut-off of the singular values in the minimum-norm steps.
RCOND = 1e-10
#: A leg whose scaled residual does not fall below this fraction of the last one after a
#: step is re-linearised.
PROGRESS = 0.9
#: Levenberg–Marquardt after a failed step: μ (relative to the largest singular value)
#: starts at MU_START and grows by MU_FACTOR per failure, shrinks by it per success; past
#: MU_RELINEARISE the leg is re-linearised (a flight with its variational equations costs
#: about two plain flights).
MU_START = 1e-4
MU_FACTOR = 10.0
MU_RELINEARISE = 0.05
#: Trial flights while a leg end is off by more than COARSE_ABOVE (m, or its equivalent in
#: the other residuals scaled by the aim) use COARSE_TOLERANCE and COARSE_MAX_STEP_S
#: (their own error is then about 3e-5 m on a 50 s mission: 3 % of the residual at most).
COARSE_ABOVE = 1e-3
COARSE_TOLERANCE = 1e-5
COARSE_MAX_STEP_S = 3.0
#: A trial from a leg end off by more than this (m, or its equivalent in the other residuals
#: scaled by the aim, as COARSE_ABOVE) is flown with its variational equations (about twice
#: a plain flight's cost), and an accepted one gives the next step its Jacobian (Newton);
#: nearer the end, Broyden's secant updates of that Jacobian take the last steps. On the
#: full survey's fit: 687 flights instead of 989, and 13 % less CPU (31.8 s against 36.4 s
#: in four alternated pairs); with 1 mm, 675 flights but more CPU than with no Newton steps.
LINEARISE_ABOVE_M = 1e-2


@record
class LegSettings(Record):
    """What every leg's solve of one fit shares.

    Attributes
    ----------
    model : VehicleModel
        The nominal model (unbatched).
    metric : (6,)
        W of the minimum-norm steps, 1/N² and 1/(N·m)².
    aim : Tolerance
        A leg's iteration stops once its end meets this.
    jacobian_tolerance : float
        rtol = atol of the re-linearisations' flights (the trials fly at ``rtol``).
    rtol, atol : float
        The integrator's tolerances for the residual flights.
    projector : (6, 6) or None
        The steps stay in its range (failed thrusters); None: all of R⁶.
    """
    model: VehicleModel
    metric: np.ndarray
    aim: Tolerance
    jacobian_tolerance: float
    rtol: float
    atol: float
    projector: np.ndarray | None

    def with_aim(self, aim: Tolerance) -> LegSettings:
        """The same settings with another aim."""
        return LegSettings(model=self.model, metric=self.metric, aim=aim,
                           jacobian_tolerance=self.jacobian_tolerance, rtol=self.rtol,
                           atol=self.atol, projector=self.projector)


@record
class Solved(Record):
    """What :func:`solve_leg` found for one leg."""


    values: np.ndarray  # (6, P_i)
    residual: np.ndarray  # (12,)
    iterations: int
    jacobians: int  # re-linearisations
    flights: int
    batch_runs: int
    stalled: bool  # no descent found from the returned point
    jacobian: np.ndarray  # (12, 6 + 6 P_i) where it ends (Broyden-updated)


def solve_leg(settings: LegSettings, layout: PlateauLayout, leg: ShootingLeg, values: np.ndarray,
              entry0: np.ndarray, residual0: np.ndarray, jacobian: np.ndarray, factor: np.ndarray,
              max_iterations: int, predicted: bool = False, mu: float = 0.0) -> Solved:
    """One leg's shooting problem, its entry (``values[:, leg.entry]``) fixed.

    ``residual0`` (12,) and ``jacobian`` (12, 6 + 6 P_i) are those of the Eq. 18 values with
    the Eq. 18 entry ``entry0``; the first residual is predicted from them for the actual
    entry. Gauss–Newton with backtracking: while the residual is above
    :data:`LINEARISE_ABOVE_M` (scaled by the aim), each trial is flown with its variational
    equations and an accepted one gives the next step its Jacobian (Newton's method); nearer
    the end, Broyden's rank-one updates of that Jacobian. A step that does not lower the
    residual is undone and shortened (its secant information is kept), and a leg that keeps
    failing, or progresses too slowly, is re-linearised on its own. ``settings.projector`` (6, 6):
    the steps stay in its range (:func:`~odinc.compiler.shooting.flights.fitted_columns`); ``factor``: the leg's Gram factor.
    """
    model, metric, aim, projector = settings.model, settings.metric, settings.aim, settings.projector
    weight = _weight(aim)
    p = leg.plateaus
    vals = values.copy()
    x = vals[:, p].copy()
    entry = vals[:, leg.entry] if leg.entry >= 0 else np.zeros(6)
    jac = fitted_columns(leg, jacobian[:, 6:], projector)
    residual = residual0 + jacobian[:, :6] @ (entry - entry0)  # predicted
    # Whether ``residual`` was flown (at the flights' tolerance): not when the entry moved,
    # nor when the caller says ``residual0`` is itself a prediction.
    known = not predicted and not np.any(entry != entry0)
    # ``mu``: the Levenberg–Marquardt parameter, relative to the largest singular value (a
    # first step taken elsewhere that failed passes on its own: first_step).
    iterations = relinearised = flights = batch_runs = 0
    at_linearisation = math.inf  # the merit where the Jacobian was last re-computed
    stalled = False
    # (L ⊗ W^½)⁻¹ of the minimum-norm steps, the same for all of them.
    lt_inv = np.linalg.inv(np.kron(factor, np.diag(np.sqrt(metric))))
    flights_of = _LegFlights(settings, layout, leg, vals)
    fly, fly_linearised = flights_of.plain, flights_of.linearised
    # Far from the end (a residual above COARSE_ABOVE), trial flights are coarse: their
    # error is a few 1e-5 of the residual. Below it, the point is flown again at the
    # flights' tolerance and every later flight is.
    coarse = bool(known and np.isfinite(residual).all()
                  and float(np.linalg.norm(weight * residual)) > COARSE_ABOVE / aim.position_m)

    flown_coarse = False  # whether ``residual`` came from a coarse flight (the start's did not)

    while iterations < max_iterations:
        if known and float(aim.scaled(residual)[0]) <= 1.0:
            if not flown_coarse:
                break
            # Within an aim as loose as COARSE_ABOVE (the first solves' with tracking) on a
            # coarse flight: the point flown again at the flights' tolerance decides.
            coarse = flown_coarse = False
            residual = fly(x)
            flights += 1
            continue
        dx = _step(jac, lt_inv, weight, residual, mu)
        dx = fitted_step(leg, dx, projector)
        # No step the linear model can give: a fresh Jacobian, or a stall where it is fresh.
        zero = not dx.any()
        if not zero:
            before = float(np.linalg.norm(weight * residual))
            if before > LINEARISE_ABOVE_M / aim.position_m:
                trial, trial_jac = fly_linearised(x + dx, coarse)
            else:
                trial, trial_jac = fly(x + dx, coarse), None
            flights += 1
            iterations += 1
            dr = trial - residual
            dz = dx.T.ravel()
            # Broyden's (good) rank-one secant update; not from a predicted residual, whose
            # error (that of the entry's effect) is no part of this step.
            if known and np.all(np.isfinite(dr)):
                jac = jac + np.outer(dr - jac @ dz, dz) / (dz @ dz)
            after = float(np.linalg.norm(weight * trial))
            if after < before:
                slow = after > PROGRESS * before
                x, residual, known, flown_coarse = x + dx, trial, True, coarse
                if trial_jac is not None:
                    if slow and after > PROGRESS * at_linearisation:
                        stalled = True  # a step from a fresh Jacobian was slow: no better one
                        break
                    # The next step has the exact Jacobian at x: nothing to re-linearise.
                    jac, slow, at_linearisation = trial_jac, False, after
                mu = mu / MU_FACTOR if mu > MU_START else 0.0
                if coarse and after <= COARSE_ABOVE / aim.position_m:
                    coarse, slow, flown_coarse = False, False, False
                    residual = fly(x)
                    flights += 1
            else:
                slow = False
                mu = max(MU_START, mu * MU_FACTOR)
                if not known:  # the prediction was wrong: fly the point itself
                    residual, known, flown_coarse = fly(x, coarse), True, coarse
                    flights += 1
        if (zero or slow or mu > MU_RELINEARISE) and iterations < max_iterations:
            now = float(np.linalg.norm(weight * residual))
            if now > PROGRESS * at_linearisation:
                stalled = True  # a fresh Jacobian did not help either
                break
            at_linearisation = now
            vals[:, p] = x
            try:
                full = leg_jacobian(model, layout, leg, vals, settings.jacobian_tolerance)
            except RuntimeError:
                break
            jac = fitted_columns(leg, full[:, 6:], projector)
            relinearised += 1
            batch_runs += 1
            mu = min(mu, MU_START)
    # At the flights' tolerance: a predicted residual, or a coarse one where the steps ran
    # out (it may meet the aim, or be judged against the required bounds).
    if not known or (flown_coarse and not stalled):
        residual = fly(x)
        flights += 1
    return Solved(x, residual, iterations, relinearised, flights, batch_runs, stalled,
                   np.concatenate([jacobian[:, :6], jac], axis=1))


@record
class FirstStep(Record):
    """A leg's first Gauss–Newton step from a flown residual (:func:`first_step`).

    Attributes
    ----------
    values : (6, P_i)
        Where the leg's solve goes on from: the step's values if it lowered the residual,
        else the values it started from.
    residual : (12,)
        The end residual there (flown, with the entry the step was flown with).
    jacobian : (12, 6 + 6 P_i)
        The Jacobian there: the trial's own (its variational equations) if taken, else the
        first one with Broyden's update from the failed trial.
    steps : int
        1, or 0 where the residual met the aim already or no step was allowed (nothing
        flown).
    mu : float
        The Levenberg–Marquardt parameter the solve goes on with: MU_START after a failed
        step, as in :func:`solve_leg`, else 0.
    solved : Solved or None
        The leg's solve from here (:func:`solve_leg`), where the fit's start could take it
        (its entry known: odinc.compiler.shooting.start.start_job); None otherwise.
    continued : Solved or None
        With tracking, that solve (stopped at the first solves' aim) gone on to the fit's
        aim, as the solve after the tracking pass takes a leg the pass leaves alone; None
        where it reached the aim or needs a split first.
    """

    values: np.ndarray
    residual: np.ndarray
    jacobian: np.ndarray
    steps: int
    mu: float = 0.0
    solved: Solved | None = None
    continued: Solved | None = None


def first_step(settings: LegSettings, layout: PlateauLayout, leg: ShootingLeg,
               values: np.ndarray, residual: np.ndarray, jacobian: np.ndarray,
               factor: np.ndarray, max_iterations: int = 1) -> FirstStep:
    """The first iteration of :func:`solve_leg` from the flown ``residual`` (12,) and
    ``jacobian`` (12, 6 + 6 P_i) at ``values`` (the leg's entry as in ``values``): the
    minimum-norm step, its trial flown with its variational equations at the flights'
    tolerance, taken if it lowers the residual (scaled by the aim); none where the residual
    meets the aim already, as in :func:`solve_leg`, nor with ``max_iterations`` below 1. A
    failed step leaves the values, with Broyden's update of the Jacobian from it and μ at
    :data:`MU_START`, as :func:`solve_leg`'s first iteration would. The fit's start does it
    for every leg, in the pool, with the Eq. 18 entry; the solve in order then goes on
    from there with the entry's effect predicted (docs/design/shooting.md, *Workers*)."""
    aim = settings.aim
    weight = _weight(aim)
    p = leg.plateaus
    x = values[:, p].copy()
    if float(aim.scaled(residual)[0]) <= 1.0 or max_iterations < 1:
        return FirstStep(x, residual, jacobian, 0)
    jac = fitted_columns(leg, jacobian[:, 6:], settings.projector)
    lt_inv = np.linalg.inv(np.kron(factor, np.diag(np.sqrt(settings.metric))))
    dx = _step(jac, lt_inv, weight, residual, 0.0)
    dx = fitted_step(leg, dx, settings.projector)
    if not dx.any():  # no step (solve_leg stalls there)
        return FirstStep(x, residual, jacobian, 0)
    trial, trial_jac = _LegFlights(settings, layout, leg, values.copy()).linearised_full(x + dx)
    if float(np.linalg.norm(weight * trial)) < float(np.linalg.norm(weight * residual)):
        return FirstStep(x + dx, trial, trial_jac, 1)
    dz, dr = dx.T.ravel(), trial - residual
    if np.all(np.isfinite(dr)):
        jac = jac + np.outer(dr - jac @ dz, dz) / (dz @ dz)
    return FirstStep(x, residual, np.concatenate([jacobian[:, :6], jac], axis=1), 1, MU_START)


class _LegFlights:
    """The trial flights of one leg's solve, its plateaus set in the leg's copy of the
    values: ``plain(x, coarse)`` the residual (12,), ``linearised(x, coarse)`` the residual
    and the Jacobian there from the flight's variational equations (12, 6 P_i), restricted
    to the span; a flight that cannot be integrated is an infinite residual (and no
    Jacobian), which no step accepts."""

    __slots__ = ("layout", "leg", "settings", "values")

    def __init__(self, settings: LegSettings, layout: PlateauLayout, leg: ShootingLeg,
                 values: np.ndarray) -> None:
        self.settings, self.layout, self.leg, self.values = settings, layout, leg, values

    def _options(self, coarse: bool) -> tuple[float, float, float]:
        s = self.settings
        return ((COARSE_TOLERANCE, COARSE_TOLERANCE, COARSE_MAX_STEP_S) if coarse
                else (s.rtol, s.atol, DEFAULT_MAX_STEP_S))

    def plain(self, x: np.ndarray, coarse: bool = False) -> np.ndarray:
        self.values[:, self.leg.plateaus] = x
        try:
            return fly_leg(self.settings.model, self.layout, self.leg, self.values,
                           *self._options(coarse))
        except RuntimeError:
            return np.full(12, np.inf)

    def linearised(self, x: np.ndarray, coarse: bool = False):
        # A Newton step from the trial, where Broyden's secants would take several to learn
        # its Jacobian.
        r, full = self.linearised_full(x, coarse)
        return r, None if full is None else fitted_columns(
            self.leg, full[:, 6:], self.settings.projector)

    def linearised_full(self, x: np.ndarray, coarse: bool = False):
        """The residual and the whole Jacobian (12, 6 + 6 P_i), the entry's columns too."""
        self.values[:, self.leg.plateaus] = x
        try:
            return fly_leg_linearised(self.settings.model, self.layout, self.leg, self.values,
                                      *self._options(coarse))
        except RuntimeError:
            return np.full(12, np.inf), None


def _weight(aim: Tolerance) -> np.ndarray:
    """The residual's scale (12,): 1 over the aim's bound of each component's block."""
    return np.repeat([1.0 / aim.position_m, 1.0 / aim.attitude_rad, 1.0 / aim.speed_m_s,
                      1.0 / aim.angular_speed_rad_s], 3)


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
    none = np.zeros((6, jac.shape[1] // 6))
    # A leg that tumbles can have derivatives near the floats' range: where the scaled
    # Jacobian or the step leaves it, there is no step (the solve stalls there and names the
    # leg) rather than a NaN for the SVD or for the next Broyden update.
    with np.errstate(over="ignore", invalid="ignore"):
        a = weight[:, None] * (jac @ lt_inv.T)
        if not np.isfinite(a).all():
            return none
        u_, s, vt = np.linalg.svd(a, full_matrices=False)
        if s.size == 0 or s[0] == 0.0:
            return none
        keep = s > RCOND * s[0]
        gain = np.where(keep, s / (s * s + (mu * s[0]) ** 2 + ~keep), 0.0)
        u = -(vt.T @ (gain * (u_.T @ (weight * residual))))
        step = (lt_inv.T @ u).reshape(-1, 6).T
    return step if np.isfinite(step).all() else none
