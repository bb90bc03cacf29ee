"""odinc.integrate.dop853: the Dormand–Prince 8(5,3) pair, generic over its Stepper.

References, each independent of the module: scipy's DOP853 (``solve_ivp``, one step of a
forced size, its dense output and its acceptance), closed forms (a forcing that jumps and
bends only at restart times is integrated exactly by an 8th-order step; the harmonic
oscillator), a brute-force per-run evaluation of the error norm, and numpy's sum.

The module knows no vehicle: :class:`Generic` below is a Stepper for any ẏ = f(y, σ),
written from the Stepper protocol with the module's own stage and dense-output
functions, as odinc.integrate.vehicle_rhs is for the vehicle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SECOND
from scipy.integrate import solve_ivp

from odinc._numeric import SAME_INSTANT_S
from odinc.integrate import dop853

UNIT = 1.0  # the states of these test equations are dimensionless


class Generic:
    """ẏ = f(y, σ) on (n, K) arrays, f a function of numpy arrays; no drag kinks."""

    def __init__(self, f, n: int, runs: int = 1):
        self.f = f
        self.evaluations = 0
        self.k = np.empty((16, n, runs))
        self._buffer = np.empty(n * runs)
        self._sigmas = np.zeros((0, 16))

    def __call__(self, y, sigma, out):
        self.evaluations += 1
        out[...] = self.f(y, sigma)
        return out

    def state(self, y0):
        return y0.copy()

    def column(self, y):
        return y

    def derivative(self, y, sigma):
        return self(y, sigma, np.empty_like(y))

    def initial_step(self, y, f, sigma, t_span, rtol, atol):
        return dop853.initial_step(self, y, f, sigma, t_span, rtol, atol)

    def attempt(self, y, f, t, h, segment, rtol, atol):
        self._sigmas = sigmas = segment(t + dop853.C * h)
        k = self.k
        k[0] = f
        rows = k.reshape(16, -1)
        for s in range(1, dop853.N_STAGES):
            self(dop853.stage(rows, s, h, y, self._buffer), sigmas[:, s:s + 1], k[s])
        y_new = y + h * dop853.combine(dop853.B, rows[:dop853.N_STAGES]).reshape(y.shape)
        self(y_new, sigmas[:, dop853.N_STAGES:dop853.N_STAGES + 1], k[dop853.N_STAGES])
        err, worst = dop853.error_norm(k[:dop853.N_STAGES + 1], h, y, y_new, rtol, atol)
        return y_new, err, worst

    def kink(self, y, y_new, f, h, run, atol):
        return None

    def dense(self, y, y_new, h, x):
        rows = self.k.reshape(16, -1)
        for s in range(dop853.N_STAGES + 1, 16):
            self(dop853.stage(rows, s, h, y, self._buffer), self._sigmas[:, s:s + 1], self.k[s])
        return dop853.dense(dop853.dense_coefficients(self.k, h, y, y_new), y, x)

    def predicted_crossing(self, y, h, horizon, atol):
        return None

    def accept(self, y_new):
        return y_new, self.k[dop853.N_STAGES].copy()


def van_der_pol(y, sigma):
    """A forced Van der Pol oscillator: ẍ = (1 − x²) ẋ − x + σ(t), y = (x, ẋ)."""
    return np.array([y[1], (1.0 - y[0] ** 2) * y[1] - y[0] + sigma[0]])


def cosine(t):
    """σ(t) = cos t, (1, n)."""
    return np.cos(np.asarray(t, dtype=float))[None, :]


def scipy_one_step(h: float, y0: np.ndarray, rtol: float = 1e3, atol: float = 1e3):
    """scipy's DOP853 from t = 0 with its first step forced to h (max_step = h)."""
    return solve_ivp(lambda t, y: van_der_pol(y[:, None], cosine([t]))[:, 0], (0.0, h), y0,
                     method="DOP853", first_step=h, max_step=h, rtol=rtol, atol=atol,
                     dense_output=True)


def test_dop853_tableau_satisfies_the_quadrature_order_conditions():
    """b·c^(k−1) = 1/k for k = 1..8 and Σ_j a_ij = c_i: a mistyped coefficient fails."""
    from odinc.integrate import dop853 as sim

    c = sim.C[: sim.N_STAGES]
    for k in range(1, 9):
        assert abs(np.dot(sim.B, c ** (k - 1)) - 1.0 / k) < 1e-14
    for i in range(1, 16):
        assert abs(np.sum(sim.A[i]) - sim.C[i]) < 1e-13
    assert abs(np.sum(sim.E5)) < 1e-14 and abs(np.sum(sim.E3)) < 1e-14


def test_the_tableau_is_scipys_to_the_last_bit():
    """The module's promise: Hairer's coefficients, the same doubles as scipy's
    dop853_coefficients (a private module of scipy, hence the skip if it moves). The
    order conditions above and the step below are blind to a typo in the last digits."""
    ref = pytest.importorskip("scipy.integrate._ivp.dop853_coefficients")
    assert dop853.N_STAGES == ref.N_STAGES
    for name in ("C", "B", "E3", "E5", "D"):
        assert np.array_equal(getattr(dop853, name), getattr(ref, name)), name
    assert np.array_equal(dop853.A_MATRIX, ref.A)
    for s, row in enumerate(dop853.A):
        assert np.array_equal(row, ref.A[s, :max(s, 1)]), s


def test_one_step_and_its_dense_output_are_scipys_dop853():
    """One step of h = 0.3 on the forced Van der Pol oscillator lands where scipy's DOP853
    step of the same size lands (the same tableau: to rounding, far below the step's own
    local error of ~1e-9), and the 7th-order interpolant, which uses the three extra
    stages and the D coefficients, agrees with scipy's dense output inside the step."""
    y0 = np.array([[2.0], [0.0]])
    h = 0.3
    stepper = Generic(van_der_pol, 2)
    f0 = stepper.derivative(y0, cosine([0.0]))
    y1, _, _ = stepper.attempt(y0, f0, 0.0, h, cosine, 1e-6, 1e-6)
    x = np.array([0.1, 0.37, 0.5, 0.9])
    inside = stepper.dense(y0, y1, h, x)
    reference = scipy_one_step(h, y0[:, 0])
    assert reference.t.tolist() == [0.0, h]
    assert np.max(np.abs(y1[:, 0] - reference.y[:, -1])) < 1e-14 * UNIT
    assert inside.shape == (2, 4, 1)
    assert np.max(np.abs(inside[:, :, 0] - reference.sol(h * x))) < 1e-14 * UNIT
    # The comparison has something to compare: the state moved.
    assert np.max(np.abs(y1[:, 0] - y0[:, 0])) > 0.1 * UNIT


@pytest.mark.parametrize("ratio, accepted", [(0.9, True), (1.1, False)])
def test_the_error_norm_accepts_and_rejects_where_scipys_does(ratio, accepted):
    """The error norm scales as 1/tol when rtol = atol = tol (scale = tol (1 + |y|)), so
    the tolerance that makes odinc's norm of one h = 0.3 step equal to ``ratio`` follows
    from its norm at tol = 1. scipy accepts a step whose norm is below 1: it keeps the
    forced step at 0.9 and rejects it (and takes shorter ones) at 1.1."""
    y0 = np.array([[2.0], [0.0]])
    h = 0.3
    stepper = Generic(van_der_pol, 2)
    f0 = stepper.derivative(y0, cosine([0.0]))
    _, err_at_one, _ = stepper.attempt(y0, f0, 0.0, h, cosine, 1.0, 1.0)
    tol = err_at_one / ratio
    _, err, _ = stepper.attempt(y0, f0, 0.0, h, cosine, tol, tol)
    assert err == pytest.approx(ratio, rel=1e-9)
    reference = scipy_one_step(h, y0[:, 0], rtol=tol, atol=tol)
    assert (reference.t.tolist() == [0.0, h]) is accepted


def test_error_norm_is_the_worst_run_and_infinite_where_not_finite():
    """Over K runs the norm is the largest of each run's own norm (each computed alone,
    K = 1) and names that run; a run with a stage that is not finite has an infinite norm,
    whatever the stage's weights (a NaN norm once passed for a zero one)."""
    rng = np.random.default_rng(5)
    k = rng.normal(size=(13, 4, 3))
    y = rng.normal(size=(4, 3))
    y_new = y + rng.normal(scale=0.1, size=(4, 3))
    runs = [slice(j, j + 1) for j in range(3)]
    alone = [dop853.error_norm(k[:, :, j], 0.2, y[:, j], y_new[:, j], 1e-6, 1e-8)[0] for j in runs]
    err, worst = dop853.error_norm(k, 0.2, y, y_new, 1e-6, 1e-8)
    assert worst == int(np.argmax(alone))
    assert err == pytest.approx(max(alone), rel=1e-14)
    for stage, value in ((0, np.inf), (3, np.inf), (5, np.nan)):
        # Stage 3 has no weight in either estimate: 0 · ∞ is a NaN, as is a NaN stage.
        bad = k.copy()
        bad[stage, 1, 2] = value
        with np.errstate(invalid="ignore"):
            assert dop853.error_norm(bad, 0.2, y, y_new, 1e-6, 1e-8) == (math.inf, 2), stage


def test_combine_is_the_same_sum_on_either_side_of_the_blas_threshold():
    """Σ_j c_j rows_j through np.dot (small) and through einsum (9216 elements or more)."""
    rng = np.random.default_rng(2)
    coeffs = rng.normal(size=12)
    for n in (100, 9216 // 12, 5000):
        rows = rng.normal(size=(12, n))
        expected = np.sum(coeffs[:, None] * rows, axis=0)
        np.testing.assert_allclose(dop853.combine(coeffs, rows), expected, rtol=1e-12, atol=1e-12)
        out = np.empty(n)
        assert dop853.combine(coeffs, rows, out=out) is out


def test_segment_bounds_keep_the_restarts_inside_and_merge_coincident_ones():
    """0, the restarts strictly inside (0, t_end), t_end; restarts outside, or within
    SAME_INSTANT_S of an end or of each other, are one boundary; the last is t_end exactly."""
    eps = 0.1 * SAME_INSTANT_S
    restarts = np.array([-1.0, 0.0, eps, 2.0, 1.0, 1.0 + eps, 1.0, 3.0 - eps, 4.0])
    b = dop853.segment_bounds(restarts, 3.0)
    assert b.tolist() == [0.0, 1.0, 2.0, 3.0]
    assert dop853.segment_bounds(np.zeros(0), 2.5).tolist() == [0.0, 2.5]
    apart = dop853.segment_bounds(np.array([1.0, 1.0 + 10 * SAME_INSTANT_S]), 3.0)
    assert apart.size == 4


#: A forcing that jumps at 1.3 s and bends at 2.1 s (restart times): a cubic, a quadratic
#: and a line, so y = ∫σ is a polynomial of degree ≤ 4 on each piece.
JUMP_S, BEND_S, END_S = 1.3, 2.1, 3.0


def _pieces(t):
    t = np.asarray(t, dtype=float)
    first = 1.0 + t - 0.5 * t**3
    second = -2.0 + 0.25 * t**2
    third = -2.0 + 0.25 * BEND_S**2 + 0.7 * (t - BEND_S)
    return first, second, third


def _forcing_on(lo, hi):
    """σ on [lo, hi] (no restart inside): the piece of the midpoint, one-sided at the ends;
    two components, the second −3 times the first."""
    piece = int(np.searchsorted([JUMP_S, BEND_S], 0.5 * (lo + hi)))

    def sigma(t):
        value = _pieces(t)[piece]
        return np.stack([value, -3.0 * value])

    return sigma


def _integral(t):
    """y(t) = ∫₀ᵗ σ for the first component, written from the antiderivatives."""
    t = np.asarray(t, dtype=float)

    def first(s):
        return s + s**2 / 2 - s**4 / 8

    def second(s):
        return -2.0 * s + s**3 / 12

    def third(s):
        return (-2.0 + 0.25 * BEND_S**2) * s + 0.35 * (s - BEND_S) ** 2

    at_jump = first(JUMP_S)
    at_bend = at_jump + second(BEND_S) - second(JUMP_S)
    return np.where(t < JUMP_S, first(t),
                    np.where(t < BEND_S, at_jump + second(t) - second(JUMP_S),
                             at_bend + third(t) - third(BEND_S)))


def test_restarts_integrate_a_jumping_forcing_exactly_and_samples_use_the_dense_output():
    """ẏ = σ(t) with σ polynomial of degree ≤ 3 between the restart times: every step of
    an 8th-order method (the quadrature conditions b·c^(k−1) = 1/k, k ≤ 8) is exact for
    it, so y is the closed form to rounding, at step ends and at samples between them (the
    7th-order interpolant reproduces a quartic). A step across the jump at 1.3 s would be
    off by about the jump (4.2 − 1.6) times a fraction of the step. No step straddles a
    restart time: the step ends (reported through ``progress``) include both. Samples at
    0 are the start, samples past the last step the end."""
    ends = []
    samples = np.array([0.0, 0.0, 0.4, JUMP_S, 1.7, 1.7, BEND_S, 2.55, END_S])
    done = dop853.integrate(Generic(lambda y, s: np.broadcast_to(s, y.shape), 2), _forcing_on,
                            np.array([JUMP_S, BEND_S]), np.zeros((2, 1)), END_S, samples,
                            rtol=1e-9, atol=1e-9, max_step_s=0.5, max_steps=1000,
                            progress=lambda fraction: ends.append(fraction * END_S))
    exact = _integral(samples)
    assert done.states.shape == (2, samples.size, 1)
    assert np.max(np.abs(done.states[0, :, 0] - exact)) < 1e-13 * UNIT
    assert np.max(np.abs(done.states[1, :, 0] + 3.0 * exact)) < 1e-13 * UNIT
    np.testing.assert_array_equal(done.final, done.states[:, -1])
    assert done.states[0, 0, 0] == done.states[0, 1, 0] == 0.0
    assert np.min(np.abs(np.array(ends) - JUMP_S)) < 1e-12 * SECOND
    assert np.min(np.abs(np.array(ends) - BEND_S)) < 1e-12 * SECOND
    assert ends[-1] == pytest.approx(END_S, abs=1e-12 * SECOND)
    assert np.all(np.diff(ends) > 0.0) and np.all(np.diff(ends) <= 0.5 * SECOND + 1e-15)
    assert done.stats.steps == len(ends) and done.stats.rejected_steps == 0
    assert done.stats.rhs_evaluations > 12 * done.stats.steps


def test_the_harmonic_oscillator_is_followed_to_its_tolerance_over_several_periods():
    """ẍ = −x from (1, 0): x = cos t, ẋ = −sin t. Over five periods at rtol = atol = 1e-10
    the global error stays within a few hundred local tolerances, at the samples between
    steps (the dense output) as at the end."""
    t = np.linspace(0.0, 10.0 * math.pi, 101)
    done = dop853.integrate(Generic(lambda y, s: np.array([y[1], -y[0]]), 2),
                            lambda lo, hi: (lambda times: np.zeros((1, np.size(times)))),
                            np.zeros(0), np.array([[1.0], [0.0]]), t[-1], t,
                            rtol=1e-10, atol=1e-10, max_step_s=10.0, max_steps=10_000)
    assert np.max(np.abs(done.states[0, :, 0] - np.cos(t))) < 1e-8 * UNIT
    assert np.max(np.abs(done.states[1, :, 0] + np.sin(t))) < 1e-8 * UNIT
    assert done.stats.steps < t.size  # the samples cost no steps


def _blow_up(y, sigma):
    return y * y


def test_a_finite_time_blow_up_is_a_step_size_underflow():
    """ẏ = y² from y(0) = 1 is 1/(1 − t): it leaves every bound before t = 1, and the steps
    shrink to nothing there. The error names the time reached and the step."""
    message = r"step size underflow at t = (0\.99\d*|1) s \(h = .* s\); the dynamics are stiff"
    with pytest.raises(RuntimeError, match=message + " or not finite there"):
        dop853.integrate(Generic(_blow_up, 1), lambda lo, hi: cosine, np.zeros(0),
                         np.ones((1, 1)), 2.0, np.array([2.0]), rtol=1e-8, atol=1e-8,
                         max_step_s=1.0, max_steps=100_000)


@pytest.mark.parametrize("power", [2, 3, 5])
def test_a_blow_up_at_a_loose_tolerance_is_an_error_not_a_nan(power):
    """ẏ = yᵖ from y(0) = 1 blows up before t = 1. At rtol = atol = 0.1 a step reaches
    the overflow, whose stages give a NaN error estimate: the step is rejected, as a step
    with an infinite estimate is, and the integration ends in the underflow error (it
    used to accept the step and return NaN)."""
    with np.errstate(all="ignore"), pytest.raises(RuntimeError, match="step size underflow"):
        dop853.integrate(Generic(lambda y, s: y**power, 1), lambda lo, hi: cosine, np.zeros(0),
                         np.ones((1, 1)), 2.0, np.array([2.0]), rtol=0.1, atol=0.1,
                         max_step_s=1.0, max_steps=100_000)


def test_more_steps_than_allowed_is_an_error_naming_the_limit():
    """The guard is max_steps beyond 4 × the steps the span forces (here one segment and
    one largest step: 5 + 4 × 2 = 13); a harmonic oscillator at 1e-10 over 10 s needs more."""
    with pytest.raises(RuntimeError, match=r"more than 13 integration steps before t = .* s "
                       r"of 10 s \(the schedule's 1 segments need about 2\): the dynamics "
                       "are stiff or not finite there"):
        dop853.integrate(Generic(lambda y, s: np.array([y[1], -y[0]]), 2),
                         lambda lo, hi: cosine, np.zeros(0), np.array([[1.0], [0.0]]), 10.0,
                         np.array([10.0]), rtol=1e-10, atol=1e-10, max_step_s=10.0, max_steps=5)


def test_a_long_span_of_many_segments_is_not_a_runaway():
    """A 1000 s span at a largest step of 1 s under 500 restarts needs some 1500 steps,
    whatever max_steps says: the guard counts only the steps beyond those (a legitimate 20 h
    survey of 25 000 knots needed over 100 000 and its compile was refused, found by an
    attack). ẏ = 0: every step is accepted at the largest size."""
    restarts = np.linspace(1.0, 999.0, 500)
    result = dop853.integrate(Generic(lambda y, s: np.zeros_like(y), 1), lambda lo, hi: cosine,
                              restarts, np.ones((1, 1)), 1000.0, np.array([1000.0]), rtol=1e-8,
                              atol=1e-8, max_step_s=1.0, max_steps=100)
    assert result.stats.steps >= 1000
    np.testing.assert_array_equal(result.final, [[1.0]])


@pytest.mark.parametrize("bad", [math.inf, math.nan])
def test_a_start_whose_rate_of_change_is_not_finite_is_an_integration_failure(bad):
    """The starting-step heuristic divides by the derivative's norm: an infinite one made
    the first trial step 0 and the next division a ZeroDivisionError (odinc's own bug, exit
    3); a NaN gave a NaN step. Either is a flight that cannot be integrated, the
    RuntimeError the callers turn into their located errors."""
    rhs = Generic(lambda y, sigma: np.array([np.full(y.shape[1], bad), y[0]]), 2)
    y0, f0 = np.array([[1.0], [0.0]]), np.array([[bad], [1.0]])
    with pytest.raises(RuntimeError, match="rate of change is not finite"):
        dop853.initial_step(rhs, y0, f0, np.zeros(1), 1.0, 1e-8, 1e-8)
