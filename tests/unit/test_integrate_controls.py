"""odinc.integrate.controls: the open-loop controls σ(t) and ODIN's yaw PD loop.

(Named after its package too: ``controls`` is the integrator's, and pytest imports test
files by basename.) References, each independent of the module: the schedule's values
written by hand from its knots, single-run schedules for the per-run one, closed forms of
the loop's moment and of its fades (the smootherstep S(½) = ½), the stability function
R(z) = 1 + z bᵀ (I − z A)⁻¹ 1 of DOP853 computed from its tableau for the gain ceilings,
and the messages a user of the Python API sees.
"""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import pytest
from conftest import NEWTON, SECOND
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.integrate import dop853
from odinc.integrate.controls import (
    DOP853_STABILITY_LIMIT,
    YAW_PD_STEP_S,
    PerRunPiecewiseLinearControl,
    PiecewiseLinearControl,
    SampledControl,
    YawPD,
    yaw_pd_gain_ceilings,
    yaw_pd_moment,
)

N_M = 1.0  # a moment, N·m
KNOTS = np.array([1.0, 2.0, 4.0])
WRENCH = np.array([[10.0, 20.0, -20.0], [0.0, 6.0, 6.0], [1.0, 1.0, 1.0],
                   [0.0, 0.0, 0.0], [-3.0, 0.0, 3.0], [5.0, -5.0, 5.0]])


# --- the upload schedule ----------------------------------------------------------------


def test_the_schedule_is_linear_between_knots_and_zero_outside():
    """σ is the knot value at a knot, the linear interpolation between (X at 3 s is half
    way from 20 to −20 N: 0 N) and zero before the first and after the last knot."""
    control = PiecewiseLinearControl(KNOTS, WRENCH)
    t = np.array([0.0, 0.999, 1.0, 1.5, 2.0, 3.0, 4.0, 4.001, 9.0])
    got = control.wrench(t)
    assert got.shape == (6, 9)
    np.testing.assert_array_equal(got[:, [0, 1, 7, 8]], 0.0)
    np.testing.assert_array_equal(got[:, [2, 4, 6]], WRENCH)
    np.testing.assert_allclose(got[:, 3], 0.5 * (WRENCH[:, 0] + WRENCH[:, 1]), atol=1e-15 * NEWTON)
    np.testing.assert_allclose(got[:, 5], 0.5 * (WRENCH[:, 1] + WRENCH[:, 2]), atol=1e-15 * NEWTON)
    np.testing.assert_array_equal(control.restart_times_s, KNOTS)
    assert control.wrench(1.5).shape == (6, 1)


def test_on_a_segment_the_schedule_is_one_sided_at_its_ends():
    """Inside a knot interval σ is the exact line a + b (t − lo) through its knots; a
    segment before the first knot or after the last is zero up to its end, so the jump
    from 0 to the first knot's 10 N is seen from both sides."""
    control = PiecewiseLinearControl(KNOTS, WRENCH)
    before = control.on_segment(0.0, 1.0)
    first = control.on_segment(1.0, 2.0)
    inner = control.on_segment(2.5, 3.5)  # a segment inside the interval (2, 4)
    after = control.on_segment(4.0, 6.0)
    np.testing.assert_array_equal(before(np.array([0.0, 1.0])), np.zeros((6, 2)))
    np.testing.assert_allclose(first(np.array([1.0, 2.0])), WRENCH[:, :2], atol=1e-14 * NEWTON)
    t = np.array([2.5, 3.0, 3.5])
    np.testing.assert_allclose(inner(t), control.wrench(t), atol=1e-14 * NEWTON)
    np.testing.assert_array_equal(after(np.array([4.0, 6.0])), np.zeros((6, 2)))


def test_a_single_knot_is_a_schedule_of_one_instant():
    control = PiecewiseLinearControl(np.array([2.0]), WRENCH[:, :1])
    np.testing.assert_array_equal(control.wrench(np.array([1.0, 2.0, 3.0]))[:, [0, 2]], 0.0)
    np.testing.assert_array_equal(control.wrench(np.array([2.0]))[:, 0], WRENCH[:, 0])
    np.testing.assert_array_equal(control.on_segment(2.0, 3.0)(np.array([2.0, 3.0])), 0.0)


@pytest.mark.parametrize("t_s, wrench, message", [
    ([0.0, 1.0, 1.0], np.zeros((6, 3)),
     r"t_s: knot times must increase strictly; knot 2 at 1.0 s follows knot 1 at 1.0 s"),
    ([0.0, 2.0, 1.0], np.zeros((6, 3)), r"knot 2 at 1.0 s follows knot 1 at 2.0 s"),
    ([], np.zeros((6, 0)), r"t_s: a schedule needs at least one knot"),
    ([0.0, np.nan], np.zeros((6, 2)), r"t_s"),
    ([0.0, 1.0], np.full((6, 2), np.inf), r"wrench_n"),
    ([0.0, 1.0], np.zeros((5, 2)), r"wrench_n"),
])
def test_a_bad_schedule_is_refused_with_what_is_wrong(t_s, wrench, message):
    with pytest.raises(ValueError, match=message):
        PiecewiseLinearControl(np.array(t_s), wrench)


# --- a sampled function -------------------------------------------------------------------

JUMP_S = 1.5


def _jumping(t):
    """X = 1 N before 1.5 s, 7 N from it on (the instant itself is the second phase's)."""
    out = np.zeros((6, np.size(t)))
    out[0] = np.where(np.asarray(t) < JUMP_S, 1.0, 7.0)
    return out


def test_a_sampled_control_is_evaluated_just_inside_each_segment():
    """The function is called 1e-9 of the segment inside its ends: the segment that ends at
    the jump sees 1 N there though the function gives 7 N at 1.5 s itself; times outside
    the segment are clipped to it."""
    control = SampledControl(_jumping, restart_times_s=[JUMP_S, 0.5, JUMP_S])
    np.testing.assert_array_equal(control.restart_times_s, [0.5, JUMP_S])
    assert not control.restart_times_s.flags.writeable
    np.testing.assert_array_equal(control.wrench(np.array([JUMP_S]))[0], [7.0])
    left = control.on_segment(0.5, JUMP_S)
    right = control.on_segment(JUMP_S, 3.0)
    np.testing.assert_array_equal(left(np.array([0.5, JUMP_S, 2.0]))[0], [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(right(np.array([JUMP_S, 3.0, 0.0]))[0], [7.0, 7.0, 7.0])


def test_a_sampled_control_refuses_what_is_not_a_function_of_time():
    with pytest.raises(TypeError, match="function: expected a callable σ"):
        SampledControl(np.zeros((6, 1)))
    wrong = SampledControl(lambda t: np.zeros((3, np.size(t))))
    with pytest.raises(ValueError, match=r"returned shape \(3, 2\) for 2 times; expected \(6, 2\)"):
        wrong.wrench(np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="restart_times_s"):
        SampledControl(_jumping, restart_times_s=[0.0, np.inf])


# --- one schedule per run -----------------------------------------------------------------


def _per_run():
    schedules = [(KNOTS, WRENCH), (np.array([0.5, 3.0]), WRENCH[:, :2] * -2.0),
                 (np.array([0.0, 1.0, 2.5, 3.5]), np.hstack([WRENCH, WRENCH[:, :1]]))]
    return schedules, PerRunPiecewiseLinearControl.from_knots(schedules)


def test_per_run_schedules_are_each_runs_own_schedule():
    """Run k's σ is its own PiecewiseLinearControl's, at any time, shorter schedules
    padded with inf; the restart times are the union of every run's knots; on a segment
    between two of them every run's σ is its own exact line, one-sided at the ends (run
    2 jumps from 0 to 10 N at its first knot, 0 s)."""
    schedules, control = _per_run()
    assert control.runs == 3 and control.t_s.shape == (3, 4)
    assert np.isinf(control.t_s[1, 2:]).all()
    t = np.linspace(-0.5, 5.0, 23)
    got = control.wrench(t)
    assert got.shape == (6, 23, 3)
    for k, (knots, wrench) in enumerate(schedules):
        np.testing.assert_array_equal(got[:, :, k], PiecewiseLinearControl(knots, wrench).wrench(t))
    union = np.unique(np.concatenate([s[0] for s in schedules]))
    np.testing.assert_array_equal(control.restart_times_s, union)
    bounds = np.concatenate([[-1.0], union, [6.0]])
    for lo, hi in pairwise(bounds.tolist()):
        inside = np.linspace(lo, hi, 5)[1:-1]
        np.testing.assert_allclose(control.on_segment(lo, hi)(inside), control.wrench(inside),
                                   atol=1e-13 * NEWTON)
    assert control.on_segment(-1.0, 0.0)(np.array([0.0]))[0, 0, 2] == 0.0
    assert control.on_segment(0.0, 0.5)(np.array([0.0]))[0, 0, 2] == pytest.approx(10.0)
    np.testing.assert_allclose(control.on_segment(3.0, 3.5)(np.array([3.5]))[:, 0, 2],
                               WRENCH[:, 0], atol=1e-13 * NEWTON)


@pytest.mark.parametrize("t_s, wrench, message", [
    ([[0.0, np.inf, 1.0]], np.zeros((6, 1, 3)), "finite, then only inf padding"),
    ([[np.inf, 1.0]], np.zeros((6, 1, 2)), "finite, then only inf padding"),
    ([[0.0, 1.0], [1.0, 1.0]], np.zeros((6, 2, 2)), "must increase strictly"),
    ([[0.0, 1.0]], np.zeros((6, 2, 2)), r"t_s \(K, N\) and wrench_n \(6, K, N\) expected"),
    ([[0.0, 1.0]], np.full((6, 1, 2), np.nan), "wrench_n: every value must be finite"),
])
def test_bad_per_run_schedules_are_refused(t_s, wrench, message):
    with pytest.raises(ValueError, match=message):
        PerRunPiecewiseLinearControl(np.array(t_s), wrench)


# --- ODIN's yaw PD ------------------------------------------------------------------------


def test_the_yaw_moment_is_the_pd_law_on_the_wrapped_error():
    """N = −k_p wrap(ψ − ψ_ref) − k_d r, the error wrapped to [−π, π): ψ − ψ_ref = 2π − 0.3
    is an error of −0.3 rad; level and well away from a half turn no fade applies. One
    reference per run, or one for all."""
    pd = YawPD(4.0, 3.0, 0.2)
    assert pd.moment(0.2 + 2 * math.pi - 0.3, 0.1) == pytest.approx(4.0 * 0.3 - 0.3,
                                                                   abs=1e-12 * N_M)
    runs = YawPD(4.0, 3.0, np.array([0.0, 1.0]))
    np.testing.assert_allclose(runs.moment(np.array([0.5, 0.5]), np.array([0.0, -0.2])),
                               [-2.0, 4.0 * 0.5 + 0.6], atol=1e-12 * N_M)


def test_the_proportional_term_fades_towards_the_vertical_and_towards_a_half_turn():
    """f = S(cos² θ / cos² 60°) and g = S((π − |e|) / 10°), S the smootherstep, S(½) = ½:
    half the proportional moment at cos θ = cos 60° / √2 (θ = 69.3°) and at an error of
    175°; none at θ = 90° and at an error of π; all of it at 60° and 170°. The derivative
    term never fades."""
    kp, kd = 10.0, 2.0
    full = -kp * 1.0

    def moment(error, horizontal=1.0, rate=0.0):
        return yaw_pd_moment(kp, kd, 0.0, error, rate, horizontal)

    assert moment(1.0, math.cos(math.radians(60.0))) == pytest.approx(full, rel=1e-12)
    assert moment(1.0, 0.5 / math.sqrt(2.0)) == pytest.approx(0.5 * full, rel=1e-12)
    assert moment(1.0, 0.0) == 0.0
    assert moment(1.0, 0.0, rate=0.3) == pytest.approx(-kd * 0.3)
    e175, e170 = math.radians(175.0), math.radians(170.0)
    assert moment(e175) == pytest.approx(-kp * e175 * 0.5, rel=1e-12)
    assert moment(-e175) == pytest.approx(kp * e175 * 0.5, rel=1e-12)
    assert moment(e170) == pytest.approx(-kp * e170, rel=1e-12)
    assert moment(math.pi) == 0.0 and moment(-math.pi) == 0.0


@settings(max_examples=60, deadline=None)
@given(st.floats(-10.0, 10.0), st.floats(-3.0, 3.0), st.floats(-1.0, 1.0), st.floats(0.0, 1.0))
def test_the_float_and_the_array_moments_are_one_law(yaw, ref, rate, horizontal):
    """The single run calls the law on floats, a batch on arrays: the same values."""
    floats = yaw_pd_moment(7.0, 3.0, ref, yaw, rate, horizontal)
    arrays = yaw_pd_moment(7.0, 3.0, np.array([ref]), np.array([yaw]), np.array([rate]),
                           np.array([horizontal]))
    assert isinstance(floats, float)
    assert floats == pytest.approx(float(arrays[0]), rel=1e-12, abs=1e-12 * N_M)


@pytest.mark.parametrize("kwargs, message", [
    ({"kp_n_m_per_rad": -1.0, "kd_n_m_s_per_rad": 0.0},
     r"YawPD.kp_n_m_per_rad: expected a finite gain ≥ 0"),
    ({"kp_n_m_per_rad": 1.0, "kd_n_m_s_per_rad": math.inf}, r"YawPD.kd_n_m_s_per_rad"),
    ({"kp_n_m_per_rad": 1.0, "kd_n_m_s_per_rad": 1.0, "yaw_ref_rad": np.zeros((2, 2))},
     r"YawPD.yaw_ref_rad: expected a finite scalar or \(K,\)"),
    ({"kp_n_m_per_rad": 1.0, "kd_n_m_s_per_rad": 1.0, "yaw_ref_rad": math.nan},
     r"YawPD.yaw_ref_rad"),
])
def test_bad_yaw_gains_are_refused_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        YawPD(**kwargs)


def _stability(z: complex) -> complex:
    """DOP853's stability function R(z) = 1 + z bᵀ (I − z A)⁻¹ 1 from the 12-stage tableau."""
    a = dop853.A_MATRIX[: dop853.N_STAGES, : dop853.N_STAGES]
    return 1.0 + z * dop853.B @ np.linalg.solve(np.eye(dop853.N_STAGES) - z * a,
                                                np.ones(dop853.N_STAGES))


def test_the_stability_limit_is_inside_dop853s_region_on_both_axes():
    """|R| ≤ 1 on the negative real axis up to z = −6.39 and on the imaginary axis up to
    5.96i (just beyond, it exceeds 1), so the limit ρ = 5.9 used for the gain ceilings is
    stable on both."""
    real = [abs(_stability(-x)) for x in np.linspace(0.0, 6.39, 200)]
    imaginary = [abs(_stability(1j * y)) for y in np.linspace(0.0, 5.96, 200)]
    assert max(real) <= 1.0 + 1e-12 and max(imaginary) <= 1.0 + 1e-12
    assert abs(_stability(-6.40)) > 1.0 and abs(_stability(5.97j)) > 1.0
    assert DOP853_STABILITY_LIMIT <= 5.96


def test_the_gain_ceilings_for_odins_yaw_inertia():
    """k_d ≤ ρ J / h and k_p ≤ J (ρ / h)² with ρ = 5.9, h = 0.1 s: for J = 5.72 kg·m²
    337.48 N·m·s/rad and 19 911.32 N·m/rad (the docstring's 337 and 19 900)."""
    assert YAW_PD_STEP_S == pytest.approx(0.1 * SECOND)
    kp, kd = yaw_pd_gain_ceilings(5.72)
    assert kd == pytest.approx(5.72 * 59.0, rel=1e-12)
    assert kp == pytest.approx(5.72 * 59.0**2, rel=1e-12)
    assert kp == pytest.approx(19911.32, abs=0.01) and kd == pytest.approx(337.48, abs=0.01)
