"""odinc/compiler/shooting/solve.py: one leg's Gauss–Newton solve on problems whose flights are
made up here (a linear residual, a residual that never falls), so that its steps can be
derived: the minimum-norm step and its Levenberg–Marquardt shortening, the entry's predicted
effect, the steps kept in a span, the re-linearisation and the stall."""

from __future__ import annotations

import itertools
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.compiler.shooting import solve
from odinc.compiler.shooting.fit import AIM
from odinc.compiler.shooting.layout import gram_factor
from odinc.compiler.shooting.solve import LegSettings, solve_leg

#: A leg of three plateaus (18 values for 12 end conditions) entered from plateau 0.
LEG = SimpleNamespace(plateaus=np.array([1, 2, 3]), entry=0, held_end=False)
FACTOR = gram_factor(np.array([2.0, 3.5, 1.5]), 0.9)
METRIC = np.array([1.0, 2.0, 0.5, 4.0, 3.0, 1.5])
WEIGHT = np.repeat([1 / AIM.position_m, 1 / AIM.attitude_rad, 1 / AIM.speed_m_s,
                    1 / AIM.angular_speed_rad_s], 3)


def settings_with(projector=None) -> LegSettings:
    return LegSettings(model=None, metric=METRIC, aim=AIM, jacobian_tolerance=1e-5, rtol=1e-9,
                       atol=1e-9, projector=projector)


def linear(monkeypatch, jacobian: np.ndarray, values: np.ndarray, offset: np.ndarray,
           curvature: float = 0.0) -> list:
    """Flights whose end residual is offset + J (z − z0) + curvature |z − z0|² 1, z the entry's
    and the leg's values (entry first, then plateau-major) and z0 those of ``values``; the
    flights are counted, and a flight with its variational equations gives the exact
    Jacobian there too, J + 2 curvature 1 (z − z0)ᵀ."""
    z0 = np.concatenate([values[:, LEG.entry], values[:, LEG.plateaus].T.ravel()])
    flown: list = []

    def fly_leg(model, layout, leg, vals, rtol, atol, max_step_s=None):
        flown.append(vals.copy())
        dz = np.concatenate([vals[:, leg.entry], vals[:, leg.plateaus].T.ravel()]) - z0
        return offset + jacobian @ dz + curvature * (dz @ dz)

    def fly_leg_linearised(model, layout, leg, vals, rtol, atol, max_step_s=None):
        dz = np.concatenate([vals[:, leg.entry], vals[:, leg.plateaus].T.ravel()]) - z0
        return (fly_leg(model, layout, leg, vals, rtol, atol),
                jacobian + 2.0 * curvature * np.outer(np.ones(12), dz))

    monkeypatch.setattr(solve, "fly_leg", fly_leg)
    monkeypatch.setattr(solve, "fly_leg_linearised", fly_leg_linearised)
    return flown


def problem(seed: int):
    rng = np.random.default_rng(seed)
    jacobian = rng.normal(size=(12, 24))
    values = rng.normal(size=(6, 4))
    return jacobian, values


def min_norm_step(jacobian: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Oracle: the least Δx in Δxᵀ (G ⊗ W) Δx with J Δx = −r (J of full row rank), G = L Lᵀ:
    Δx = −M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹ r with M = G ⊗ W, as (6, P)."""
    m_inv = np.linalg.inv(np.kron(FACTOR @ FACTOR.T, np.diag(METRIC)))
    dx = -m_inv @ jacobian.T @ np.linalg.solve(jacobian @ m_inv @ jacobian.T, residual)
    return dx.reshape(-1, 6).T


def test_a_linear_leg_is_solved_in_one_minimum_norm_step(monkeypatch):
    """With the exact Jacobian of a linear residual the first step removes it; the step is the
    least change in the leg's Gram norm (the oracle), and Broyden's update leaves the
    (exact) Jacobian as it was. One flight: the residual is below COARSE_ABOVE."""
    jacobian, values = problem(1)
    r0 = 1e-5 * np.arange(1.0, 13.0)
    flown = linear(monkeypatch, jacobian, values, r0)
    solved = solve_leg(settings_with(), None, LEG, values, values[:, 0], r0, jacobian, FACTOR, 30)
    assert (solved.iterations, solved.flights, solved.jacobians, solved.stalled) == (1, 1, 0, False)
    assert len(flown) == 1 and np.abs(solved.residual).max() < 1e-15
    np.testing.assert_allclose(solved.values - values[:, 1:], min_norm_step(jacobian[:, 6:], r0),
                               atol=1e-12)
    np.testing.assert_allclose(solved.jacobian, jacobian, atol=1e-9)
    assert np.array_equal(values, problem(1)[1])  # the caller's values are not written


def test_broydens_update_meets_the_secant_condition_of_each_step(monkeypatch):
    """Given a Jacobian 30 % off, the linear leg takes several steps; each rank-one update
    makes the Jacobian map the step taken to the residual change flown, so the one returned
    maps the last step to its change exactly (the true J's)."""
    jacobian, values = problem(7)
    r0 = 1e-5 * np.arange(1.0, 13.0)
    flown = linear(monkeypatch, jacobian, values, r0)
    wrong = jacobian.copy()
    wrong[:, 6:] *= 1.3
    solved = solve_leg(settings_with(), None, LEG, values, values[:, 0], r0, wrong, FACTOR, 30)
    assert solved.iterations > 1 and AIM.scaled(solved.residual)[0] <= 1.0
    z = [v[:, LEG.plateaus].T.ravel() for v in [values, *flown]]
    residuals = [np.linalg.norm(WEIGHT * (r0 + jacobian[:, 6:] @ (b - z[0]))) for b in z]
    assert residuals == sorted(residuals, reverse=True)  # every step taken was accepted
    dz = z[-1] - z[-2]
    np.testing.assert_allclose(solved.jacobian[:, 6:] @ dz, jacobian[:, 6:] @ dz, atol=1e-12)
    assert np.array_equal(solved.jacobian[:, :6], wrong[:, :6])


def test_far_from_the_end_each_accepted_trial_gives_the_next_step_its_jacobian(monkeypatch):
    """A residual r(z) = r0 + J Δz + c |Δz|² 1 whose start is 1 m off (far above
    LINEARISE_ABOVE_M, 1 cm): the trials are flown with their variational equations
    while the residual before them is above LINEARISE_ABOVE_M (scaled by the aim), and each
    next step is the minimum-norm Newton step of the exact Jacobian at the accepted trial,
    J + 2 c 1 Δzᵀ (the oracle, from that trial's own residual and Jacobian). Once the
    residual is below it, the trials are plain flights (Broyden's updates take over) until
    the aim is met."""
    jacobian, values = problem(7)
    r0 = np.full(12, 1.0)
    flown = linear(monkeypatch, jacobian, values, r0, curvature=0.05)
    linearised = solve.fly_leg_linearised
    trials = []

    def recorded(model, layout, leg, vals, rtol, atol, max_step_s=None):
        r, j = linearised(model, layout, leg, vals, rtol, atol, max_step_s)
        trials.append((vals[:, leg.plateaus].copy(), r, j))
        return r, j

    monkeypatch.setattr(solve, "fly_leg_linearised", recorded)
    solved = solve_leg(settings_with(), None, LEG, values, values[:, 0], r0, jacobian, FACTOR, 30)
    assert float(AIM.scaled(solved.residual)[0]) <= 1.0 and not solved.stalled
    scaled = [float(np.linalg.norm(WEIGHT * r)) for _, r, _ in trials]
    assert len(trials) >= 2 and len(flown) > len(trials)  # then plain flights
    above = solve.LINEARISE_ABOVE_M / AIM.position_m
    assert all(s > above for s in scaled[:-1]) and scaled[-1] <= above
    for (x, r, j), (following, _, _) in itertools.pairwise(trials):
        np.testing.assert_allclose(following, x + min_norm_step(j[:, 6:], r), rtol=1e-9, atol=1e-12)


def test_a_moved_entry_is_predicted_from_the_entry_columns(monkeypatch):
    """The entry (plateau 0) moved since the residual and Jacobian were computed: the first
    residual is predicted as r0 + J_entry Δentry, not flown, and the step removes it; the
    residual returned is flown."""
    jacobian, values = problem(2)
    r0 = 1e-5 * np.ones(12)
    entry0 = values[:, 0].copy()
    moved = values.copy()
    moved[:, 0] += 0.01
    linear(monkeypatch, jacobian, values, r0)
    solved = solve_leg(settings_with(), None, LEG, moved, entry0, r0, jacobian, FACTOR, 30)
    assert solved.iterations == 1 and np.abs(solved.residual).max() < 1e-15
    predicted = r0 + jacobian[:, :6] @ (moved[:, 0] - entry0)
    np.testing.assert_allclose(solved.values - values[:, 1:],
                               min_norm_step(jacobian[:, 6:], predicted), atol=1e-12)


def test_the_steps_stay_in_the_span_of_the_working_thrusters(monkeypatch):
    """With a projector Π onto four wrench directions (failed thrusters), every change of the
    leg's values lies in its range, (I − Π) Δx = 0, and the end is still reached: 3 plateaus
    × 4 directions are the 12 values the 12 conditions need."""
    jacobian, values = problem(3)
    basis, _ = np.linalg.qr(np.random.default_rng(4).normal(size=(6, 4)))
    projector = basis @ basis.T
    r0 = 1e-5 * np.ones(12)
    linear(monkeypatch, jacobian, values, r0)
    solved = solve_leg(settings_with(projector), None, LEG, values, values[:, 0], r0, jacobian,
                       FACTOR, 30)
    change = solved.values - values[:, 1:]
    assert np.abs(change).max() > 1e-9
    np.testing.assert_allclose((np.eye(6) - projector) @ change, 0.0, atol=1e-15)
    assert AIM.scaled(solved.residual)[0] <= 1.0


def test_a_leg_with_no_descent_is_relinearised_once_then_stalls(monkeypatch):
    """A residual that no change of the values lowers: the first failed step sets μ to
    MU_START and each next one multiplies it by MU_FACTOR (10⁻⁴, 10⁻³, 10⁻², 10⁻¹); past
    MU_RELINEARISE (0.05) the leg is re-linearised, μ back to MU_START, and three more
    failures (10⁻³, 10⁻², 10⁻¹) pass it again: a fresh Jacobian did not help either, a
    stall. Seven flights, seven steps, one Jacobian (one flight with its variational
    equations, one run), the values left as they were."""
    jacobian, values = problem(5)
    r0 = 1e-5 * np.ones(12)
    linear(monkeypatch, np.zeros((12, 24)), values, r0)
    asked = []

    def leg_jacobian(model, layout, leg, vals, rtol):
        asked.append(vals.copy())
        return jacobian

    monkeypatch.setattr(solve, "leg_jacobian", leg_jacobian)
    solved = solve_leg(settings_with(), None, LEG, values, values[:, 0], r0, jacobian, FACTOR, 30)
    assert (solved.iterations, solved.flights, solved.jacobians, solved.batch_runs) == (7, 7, 1, 1)
    assert solved.stalled and np.array_equal(solved.values, values[:, 1:])
    assert len(asked) == 1 and np.array_equal(asked[0], values)
    assert np.array_equal(solved.residual, r0)


def test_no_step_is_taken_where_the_aim_is_met_or_none_is_allowed(monkeypatch):
    """A flown residual within the aim is returned as it is, with no flight; a predicted
    residual with no steps allowed is flown once, to be known, and one within the aim is
    flown before the leg is done."""
    jacobian, values = problem(6)
    flown = linear(monkeypatch, jacobian, values, 1e-5 * np.ones(12))
    done = solve_leg(settings_with(), None, LEG, values, values[:, 0], np.full(12, 1e-8), jacobian,
                     FACTOR, 30)
    assert (done.iterations, done.flights, len(flown)) == (0, 0, 0)
    assert np.array_equal(done.values, values[:, 1:])
    unknown = solve_leg(settings_with(), None, LEG, values, values[:, 0], np.ones(12), jacobian,
                        FACTOR, 0, predicted=True)
    assert (unknown.iterations, unknown.flights) == (0, 1)
    np.testing.assert_array_equal(unknown.residual, 1e-5 * np.ones(12))
    # A prediction within the aim is no reason to stop: the flown residual (1e-5) is not.
    trusted = solve_leg(settings_with(), None, LEG, values, values[:, 0], np.full(12, 1e-8),
                        jacobian, FACTOR, 30, predicted=True)
    assert trusted.iterations >= 1 and AIM.scaled(trusted.residual)[0] <= 1.0


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31), st.floats(1e-3, 10.0))
def test_levenberg_marquardt_shortens_the_step_and_zero_is_the_minimum_norm(seed, mu):
    """Property: _step with μ = 0 is the oracle's minimum-norm step; with μ > 0 it is the
    Tikhonov-regularised least squares step, and its Gram norm is smaller, the more so the
    larger μ."""
    jacobian, _ = problem(seed)
    residual = np.random.default_rng(seed + 1).normal(size=12)
    lt_inv = np.linalg.inv(np.kron(FACTOR, np.diag(np.sqrt(METRIC))))
    plain = solve._step(jacobian[:, 6:], lt_inv, WEIGHT, residual, 0.0)
    np.testing.assert_allclose(plain, min_norm_step(jacobian[:, 6:], residual), atol=1e-9)
    # Tikhonov's form of the same: u = −(AᵀA + (μ s₁)² I)⁻¹ Aᵀ w r, A = w J (L ⊗ W^½)⁻ᵀ,
    # Δx = (L ⊗ W^½)⁻ᵀ u.
    a = WEIGHT[:, None] * (jacobian[:, 6:] @ lt_inv.T)
    s1 = np.linalg.svd(a, compute_uv=False)[0]
    u = -np.linalg.solve(a.T @ a + (mu * s1) ** 2 * np.eye(18), a.T @ (WEIGHT * residual))
    np.testing.assert_allclose(solve._step(jacobian[:, 6:], lt_inv, WEIGHT, residual, mu),
                               (lt_inv.T @ u).reshape(-1, 6).T, atol=1e-9)

    def norm(dx):
        return float(np.linalg.norm(np.linalg.solve(lt_inv.T, dx.T.ravel())))

    assert norm(solve._step(jacobian[:, 6:], lt_inv, WEIGHT, residual, mu)) < norm(plain)
    assert (norm(solve._step(jacobian[:, 6:], lt_inv, WEIGHT, residual, 2 * mu))
            < norm(solve._step(jacobian[:, 6:], lt_inv, WEIGHT, residual, mu)))


def test_a_zero_jacobian_gives_no_step():
    lt_inv = np.linalg.inv(np.kron(FACTOR, np.diag(np.sqrt(METRIC))))
    step = solve._step(np.zeros((12, 18)), lt_inv, WEIGHT, np.ones(12), 0.0)
    assert step.shape == (6, 3) and not step.any()


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("scale", [1e150, 1e300, np.inf])
def test_a_jacobian_past_the_floats_range_gives_no_step_and_no_warning(scale):
    """Derivatives of a tumbling flight: the scaled Jacobian, or its singular values
    squared, leave the floats' range. No step (not a NaN one, nor SVD's LinAlgError)."""
    lt_inv = np.linalg.inv(np.kron(FACTOR, np.diag(np.sqrt(METRIC))))
    jacobian, _ = problem(3)
    step = solve._step(scale * jacobian[:, 6:], lt_inv, WEIGHT, np.ones(12), 1e-4)
    assert step.shape == (6, 3) and not step.any()


def test_a_solve_with_no_step_takes_a_fresh_jacobian_then_stalls_with_no_flight(monkeypatch):
    """Where the linear model gives no step (a zero Jacobian), the solve takes a fresh
    Jacobian once; where that gives none either, it stalls where it is: no trial is flown,
    and no Broyden update divides by the step's zero length."""
    _, values = problem(4)
    flown = linear(monkeypatch, np.zeros((12, 24)), values, 1e-3 * np.ones(12))
    monkeypatch.setattr(solve, "leg_jacobian", lambda *a: np.zeros((12, 24)))
    solved = solve_leg(settings_with(), None, LEG, values, values[:, 0], 1e-3 * np.ones(12),
                       np.zeros((12, 24)), FACTOR, 30)
    assert solved.stalled and (solved.iterations, solved.flights, len(flown)) == (0, 0, 0)
    assert (solved.jacobians, solved.batch_runs) == (1, 1)
    assert np.isfinite(solved.jacobian).all()


def test_a_jacobian_past_the_floats_range_is_refreshed_not_the_end(monkeypatch):
    """A Jacobian whose step the floats cannot hold (a stale one grown past their range)
    gives no step; the fresh one the solve then takes is the leg's own, and a linear leg
    is solved in one step from it."""
    jacobian, values = problem(7)
    r0 = 1e-2 * np.ones(12)
    linear(monkeypatch, jacobian, values, r0)
    monkeypatch.setattr(solve, "leg_jacobian", lambda *a: jacobian)
    solved = solve_leg(settings_with(), None, LEG, values, values[:, 0], r0, 1e300 * jacobian,
                       FACTOR, 30)
    assert not solved.stalled and solved.jacobians == 1 and solved.iterations == 1
    assert AIM.scaled(solved.residual)[0] <= 1.0



def test_the_first_step_is_the_solves_first_iteration_and_none_within_the_aim(monkeypatch):
    """first_step (the fit's start takes it in the pool) from a flown residual 1 m off: the
    minimum-norm step of the given Jacobian (the oracle), flown with its variational
    equations, taken since it lowers the residual, with the trial's Jacobian; a solve from
    there goes on to the aim. From a residual within the aim: no step, nothing flown."""
    jacobian, values = problem(8)
    r0 = np.full(12, 1.0)
    flown = linear(monkeypatch, jacobian, values, r0, curvature=0.05)
    step = solve.first_step(settings_with(), None, LEG, values, r0, jacobian, FACTOR)
    np.testing.assert_allclose(step.values, values[:, 1:] + min_norm_step(jacobian[:, 6:], r0),
                               rtol=1e-9, atol=1e-12)
    dz = np.concatenate([np.zeros(6), (step.values - values[:, 1:]).T.ravel()])
    np.testing.assert_allclose(step.residual, r0 + jacobian @ dz + 0.05 * (dz @ dz), rtol=1e-12)
    np.testing.assert_allclose(step.jacobian, jacobian + 0.1 * np.outer(np.ones(12), dz),
                               rtol=1e-12)
    assert step.steps == 1 and len(flown) == 1
    moved = values.copy()
    moved[:, 1:] = step.values
    solved = solve_leg(settings_with(), None, LEG, moved, values[:, 0], step.residual,
                       step.jacobian, FACTOR, 30)
    assert float(AIM.scaled(solved.residual)[0]) <= 1.0
    flown.clear()
    within = solve.first_step(settings_with(), None, LEG, values, np.full(12, 1e-9), jacobian,
                              FACTOR)
    assert within.steps == 0 and not flown and np.array_equal(within.values, values[:, 1:])


def test_a_first_step_that_fails_keeps_the_values_and_passes_on_its_secant_and_mu(monkeypatch):
    """A residual that no change lowers (r = 1 m + |Δz|² 1: every step raises it): the first
    step is flown and rejected; the values stay, the Jacobian gets Broyden's update from the
    failed trial (its secant condition: J' Δz = r(z + Δz) − r(z)) and μ is MU_START, as the
    solve's own first iteration leaves them. With no iteration allowed, no step at all."""
    jacobian, values = problem(9)
    r0 = np.full(12, 1.0)
    jacobian[:, 6:] *= 0.0
    jacobian[:, 6] = 1.0  # a first column that promises a descent the residual never gives
    flown = linear(monkeypatch, np.zeros((12, 24)), values, r0, curvature=1.0)
    step = solve.first_step(settings_with(), None, LEG, values, r0, jacobian, FACTOR)
    assert step.steps == 1 and step.mu == solve.MU_START and len(flown) == 1
    assert np.array_equal(step.values, values[:, 1:]) and np.array_equal(step.residual, r0)
    dz = (flown[0][:, 1:] - values[:, 1:]).T.ravel()
    np.testing.assert_allclose(step.jacobian[:, 6:] @ dz, np.full(12, dz @ dz), rtol=1e-12)
    assert solve.first_step(settings_with(), None, LEG, values, r0, jacobian, FACTOR,
                            max_iterations=0).steps == 0 and len(flown) == 1


def test_newton_steps_that_keep_gaining_little_stall_without_flying_jacobians_again(monkeypatch):
    """Trials flown with their variational equations (the residual 1 m off, far above
    LINEARISE_ABOVE_M) whose residual falls by 5 % a step whatever the step: each gives a
    fresh Jacobian, so a slow step from one is a stall, as a slow step after a
    re-linearisation is (PROGRESS): the leg stops after its second step (the first from a
    fresh Jacobian of its own), with no re-linearisation flown, instead of spending every
    iteration."""
    jacobian, values = problem(10)
    r0 = np.full(12, 1.0)
    flown: list = []

    def fly_leg_linearised(model, layout, leg, vals, rtol, atol, max_step_s=None):
        flown.append(vals.copy())
        return r0 * 0.95 ** len(flown), jacobian

    def leg_jacobian(*args, **kwargs):
        raise AssertionError("no re-linearisation: the trials gave their Jacobians")

    monkeypatch.setattr(solve, "fly_leg_linearised", fly_leg_linearised)
    monkeypatch.setattr(solve, "leg_jacobian", leg_jacobian)
    solved = solve_leg(settings_with(), None, LEG, values, values[:, 0], r0, jacobian, FACTOR, 30)
    assert solved.stalled and solved.iterations == 2 and len(flown) == 2
    np.testing.assert_allclose(solved.residual, r0 * 0.95 ** 2)


@pytest.mark.parametrize("max_iterations", [30, 1], ids=["in-the-loop", "steps-ran-out"])
def test_a_loose_aim_met_on_a_coarse_flight_is_judged_on_the_point_flown_again(
        monkeypatch, max_iterations):
    """With an aim as loose as COARSE_ABOVE (the first solves' with tracking,
    order.FIRST_AIM_M), a coarse trial can meet it block by block while the whole residual
    is still over COARSE_ABOVE in the norm by which the coarse flights end (0.9 mm and
    0.9 mrad: 1.27 mm); the point is then flown again at the flights' tolerance, and that
    residual is the solve's, not the coarse flight's own error (made up here: 0.9 mm and
    0.9 mrad on every coarse flight of an otherwise linear leg, solved in one step)."""
    jacobian, values = problem(3)
    offset = np.zeros(12)
    offset[0] = 5e-3  # 5 mm off: the trials are coarse
    linear(monkeypatch, jacobian, values, offset)
    exact = solve.fly_leg
    bias = np.zeros(12)
    bias[0], bias[3] = 0.9e-3, 0.9e-3
    tolerances = []

    def fly_leg(model, layout, leg, vals, rtol, atol, max_step_s=None):
        tolerances.append(rtol)
        r = exact(model, layout, leg, vals, rtol, atol, max_step_s)
        return r + bias if rtol == solve.COARSE_TOLERANCE else r
    monkeypatch.setattr(solve, "fly_leg", fly_leg)
    loose = settings_with().with_aim(AIM.times(1e4))
    solved = solve_leg(loose, None, LEG, values, values[:, LEG.entry], offset, jacobian,
                       FACTOR, max_iterations)
    assert tolerances == [solve.COARSE_TOLERANCE, loose.rtol]
    assert np.abs(solved.residual).max() < 1e-9
    assert solved.flights == 2


def test_a_flown_residual_that_meets_a_loose_aim_needs_no_flight(monkeypatch):
    """The residual a solve starts from was flown at the flights' tolerance (the start's, a
    first step's): where it meets the aim already, nothing is flown, even if its whole norm
    (0.9 mm and 0.9 mrad: 1.27 mm) would have the next trials flown coarse."""
    jacobian, values = problem(3)
    offset = np.zeros(12)
    offset[0], offset[3] = 0.9e-3, 0.9e-3
    flown = linear(monkeypatch, jacobian, values, offset)
    loose = settings_with().with_aim(AIM.times(1e4))
    solved = solve_leg(loose, None, LEG, values, values[:, LEG.entry], offset, jacobian,
                       FACTOR, 30)
    assert flown == [] and solved.flights == 0 and solved.iterations == 0
    np.testing.assert_array_equal(solved.residual, offset)
