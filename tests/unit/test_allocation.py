"""odinc.compiler.thrusts.allocation: wrenches (6, K) to thrusts (n, K), the pinv ODIN
computes on board and the bounded least squares within every range; what cannot be
realised and what saturates.

Tolerances are physical: a residual wrench of 1 µN (or 1 µN·m) is far below anything a
thruster can resolve. Oracles: closed forms on odin8 (docs/thrusters.md: H_i along
(−sin a, cos a, 0) with +0.4 N·m of yaw per N, V_i along +z), LAPACK's minimum-norm
least squares and scipy's trust-region bounded least squares.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from odinc.compiler.thrusts.allocation import (
    SaturationReport,
    allocate,
    allocate_bounded,
    allocate_pinv,
    saturation,
    unrealisable,
    wrench_residual,
)
from odinc.model.thrusters import (
    WRENCH_COMPONENTS,
    ThrusterCurve,
    ThrusterLayout,
    lost_dofs,
    odin8_layout,
)

NEWTON = 1.0
WRENCH_TOL = 1e-6 * NEWTON  # also N·m for the moment rows

S = np.sqrt(0.5)  # sin 45° = cos 45°
ODIN8 = odin8_layout()

# --------------------------------------------------------------------------------------
# strategies
# --------------------------------------------------------------------------------------


force = st.floats(-100.0, 100.0, allow_nan=False)
moment = st.floats(-10.0, 10.0, allow_nan=False)
wrench_1 = st.tuples(force, force, force, moment, moment, moment).map(np.array)


@st.composite
def wrench_batches(draw, max_k=8):
    k = draw(st.integers(1, max_k))
    return np.stack([draw(wrench_1) for _ in range(k)], axis=1)



# --------------------------------------------------------------------------------------
# pinv allocation and lost directions
# --------------------------------------------------------------------------------------


@given(wrench_batches())
def test_pinv_realises_every_wrench(sigma):
    thrust = allocate_pinv(ODIN8, sigma)
    assert thrust.shape == (8, sigma.shape[1])
    np.testing.assert_allclose(ODIN8.thrust_matrix @ thrust, sigma, atol=WRENCH_TOL)
    np.testing.assert_allclose(wrench_residual(ODIN8, thrust, sigma), 0.0, atol=WRENCH_TOL)


@given(wrench_1, st.tuples(st.floats(-50, 50), st.floats(-50, 50)))
def test_pinv_is_the_minimum_norm_solution(sigma, c):
    """ζ ⟂ null space, so any other solution ζ + N c is longer by exactly ‖c‖²;
    and it agrees with LAPACK's minimum-norm least squares (an independent oracle)."""
    c = np.array(c)
    assume(np.linalg.norm(c) > 1e-3)
    thrust = allocate_pinv(ODIN8, sigma)
    other = thrust + ODIN8.null_space @ c
    np.testing.assert_allclose(ODIN8.thrust_matrix @ other, sigma, atol=WRENCH_TOL)
    assert np.linalg.norm(other) > np.linalg.norm(thrust)
    np.testing.assert_allclose(ODIN8.null_space.T @ thrust, 0.0, atol=1e-9 * NEWTON)
    reference = np.linalg.lstsq(ODIN8.thrust_matrix, sigma, rcond=None)[0]
    np.testing.assert_allclose(thrust, reference, atol=1e-9 * NEWTON)


def test_pinv_single_wrench_shape_and_no_negative_zero():
    thrust = allocate_pinv(ODIN8, np.array([10.0, 0, 0, 0, 0, 0]))
    assert thrust.shape == (8,)
    np.testing.assert_allclose(thrust[:4], [-10 / (4 * S)] * 2 + [10 / (4 * S)] * 2)
    # the verticals take exactly +0.0 N, not rounding noise or −0.0 (for the CSV files)
    assert np.all(thrust[4:] == 0.0) and not np.any(np.signbit(thrust[4:]))


def test_pinv_rejects_a_wrong_shape():
    with pytest.raises(ValueError, match=r"wrench: expected shape \(6,\)"):
        allocate_pinv(ODIN8, np.zeros((5, 3)))


@pytest.mark.parametrize("name", ODIN8.names)
@given(sigma=wrench_batches(max_k=4))
@settings(max_examples=25)
def test_one_failed_thruster_gives_nothing_and_the_rest_still_realise(name, sigma):
    """Any single failure keeps rank 6: e.g. without H1, H2–H4's (X, Y, N) rows
    [[s, −s, −s], [−s, −s, s], [.4, .4, .4]] have determinant 0.4·4s² ≠ 0."""
    layout = ODIN8.with_failed([name])
    i = ODIN8.names.index(name)
    assert layout.rank == 6 and layout.null_space_dim == 1
    for thrust in (allocate_pinv(layout, sigma), allocate(layout, sigma, "pinv")):
        assert np.all(thrust[i] == 0.0)
        np.testing.assert_allclose(ODIN8.thrust_matrix @ thrust, sigma, atol=WRENCH_TOL)
    assert not unrealisable(layout, sigma).any()


def test_all_failed_loses_everything_and_allocates_zero():
    layout = ODIN8.with_failed(ODIN8.names)
    assert layout.rank == 0 and layout.null_space_dim == 0
    assert lost_dofs(layout) == WRENCH_COMPONENTS
    sigma = np.array([1.0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(allocate_pinv(layout, sigma), np.zeros(8))
    np.testing.assert_array_equal(allocate_bounded(layout, sigma), np.zeros(8))
    assert unrealisable(layout, sigma)


def test_unrealisable_flags_exactly_the_lost_directions():
    """H1, H3 failed: X = Y is the only horizontal force left; yaw and all vertical
    components remain."""
    layout = ODIN8.with_failed(["H1", "H3"])
    sigma = np.array(
        [
            [10.0, 0, 0, 0, 0, 0],  # pure surge: lost
            [10.0, 10.0, 0, 0, 0, 0],  # X = Y: fine
            [0, 0, 5.0, 1.0, -1.0, 2.0],  # Z, K, M, N: fine
            [10.0, 10.0 + 1e-3, 0, 0, 0, 0],  # 1 mN off: lost
            [10.0, 10.0 + 1e-9, 0, 0, 0, 0],  # 1 nN off: within the tolerance
        ]
    ).T
    np.testing.assert_array_equal(unrealisable(layout, sigma), [True, False, False, True, False])
    thrust = allocate_pinv(layout, sigma)
    residual = wrench_residual(layout, thrust, sigma)
    np.testing.assert_allclose(residual[:, [1, 2]], 0.0, atol=WRENCH_TOL)
    # pure surge: the least-squares answer makes X = Y = 5 N, missing (−5, 5) N
    np.testing.assert_allclose(residual[:, 0], [-5.0, 5.0, 0, 0, 0, 0], atol=WRENCH_TOL)
    assert np.all(thrust[[0, 2]] == 0.0)


# --------------------------------------------------------------------------------------
# bounded allocation
# --------------------------------------------------------------------------------------


def test_bounded_closed_form_when_pinv_leaves_the_range_but_the_wrench_is_achievable():
    """ζ_p = (−42, −10, 20, −12) on H1–H4 is orthogonal to the null vector n = (1, −1, 1,
    −1), so pinv returns it, H1 below −40 N. The exact solutions are ζ_p + t n with norm²
    ‖ζ_p‖² + 4t²; H1 ≥ −40 needs t ≥ 2 and the others allow t ≤ 28, so the least-norm
    feasible one is t = 2: (−40, −12, 22, −14)."""
    zeta_p = np.array([-42.0, -10.0, 20.0, -12.0, 0, 0, 0, 0])
    sigma = ODIN8.thrust_matrix @ zeta_p
    np.testing.assert_allclose(allocate_pinv(ODIN8, sigma), zeta_p, atol=1e-12 * NEWTON)
    thrust = allocate_bounded(ODIN8, sigma)
    np.testing.assert_allclose(thrust, [-40, -12, 22, -14, 0, 0, 0, 0], atol=1e-9 * NEWTON)
    assert thrust[0] >= -40.0
    np.testing.assert_allclose(ODIN8.thrust_matrix @ thrust, sigma, atol=WRENCH_TOL)
    np.testing.assert_array_equal(allocate(ODIN8, sigma, "bounded"), thrust)


def test_bounded_closed_form_beyond_capacity():
    """X = 200 N is beyond reach: the best is H1, H2 at −40 N and H3, H4 at 55 N
    (d‖r‖²/da < 0 at a = 55 N for H3 = H4 = a), giving X = s·190 N and N = 12 N·m."""
    sigma = np.array([200.0, 0, 0, 0, 0, 0])
    thrust = allocate_bounded(ODIN8, sigma)
    np.testing.assert_allclose(thrust, [-40, -40, 55, 55, 0, 0, 0, 0], atol=1e-9 * NEWTON)
    np.testing.assert_allclose(
        wrench_residual(ODIN8, thrust, sigma), [190 * S - 200, 0, 0, 0, 0, 12.0], atol=1e-9
    )


def test_bounded_takes_the_least_norm_of_the_best_thrusts():
    """Forces only: A and C push +X, B along (−1, 1, 0)/√2; B ∈ [−9, 6] N, A ∈ [−4, 8] N,
    C ∈ [−1, 8] N. For σ = (5, 30, 0, ...) Y cannot reach 30 N, so B sits at 6 N
    (Y = 6/√2 N) and X = A + C − 6/√2 = 5 N is met by a whole segment of (A, C); the
    least-norm point on it is A = C = 5/2 + 3/√2 N. (BVLS alone stops at another point,
    (1.24, 6, 8) N, with the same wrench: the least-norm step is what makes it unique.)"""
    curves = tuple(
        ThrusterCurve(voltage_v=[-1.0, 1.0], thrust_n=[lo, hi])
        for lo, hi in ((-4.0, 8.0), (-9.0, 6.0), (-1.0, 8.0))
    )
    layout = ThrusterLayout(
        names=("A", "B", "C"),
        position_m=np.zeros((3, 3)),
        direction=np.array([[1.0, -1.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]),
        curves=curves,
    )
    sigma = np.array([5.0, 30.0, 0, 0, 0, 0])
    share = 2.5 + 3.0 / np.sqrt(2.0)
    thrust = allocate_bounded(layout, sigma)
    np.testing.assert_allclose(thrust, [share, 6.0, share], atol=1e-9 * NEWTON)
    np.testing.assert_allclose(
        wrench_residual(layout, thrust, sigma), [0, 6 / np.sqrt(2) - 30, 0, 0, 0, 0], atol=1e-9
    )


small_wrench = st.tuples(*[st.floats(-20.0, 20.0)] * 3, *[st.floats(-2.0, 2.0)] * 3).map(np.array)


@given(st.lists(small_wrench, min_size=1, max_size=6).map(lambda w: np.stack(w, axis=1)))
def test_bounded_is_pinv_bit_for_bit_when_pinv_is_inside(sigma):
    pinv = allocate_pinv(ODIN8, sigma)
    assert np.all((pinv >= -40.0) & (pinv <= 55.0))  # small wrenches: always inside
    np.testing.assert_array_equal(allocate_bounded(ODIN8, sigma), pinv)


big_wrench = st.tuples(*[st.floats(-250.0, 250.0)] * 3, *[st.floats(-40.0, 40.0)] * 3).map(np.array)


@st.composite
def random_layouts(draw):
    """n = 3…8 thrusters anywhere within 0.5 m, pointing anywhere, ranges [−lo, hi]."""
    n = draw(st.integers(3, 8))
    unit = st.floats(-1.0, 1.0)
    direction = np.array(draw(st.lists(st.tuples(unit, unit, unit), min_size=n, max_size=n))).T
    assume(np.all(np.linalg.norm(direction, axis=0) > 0.1))
    position = 0.5 * np.array(draw(st.lists(st.tuples(unit, unit, unit), min_size=n, max_size=n))).T
    if draw(st.booleans()):
        position = np.zeros((3, n))  # forces only: rank ≤ 3, large null spaces
    limit = st.floats(0.5, 60.0)
    ranges = draw(st.lists(st.tuples(limit, limit), min_size=n, max_size=n))
    return ThrusterLayout(
        names=tuple(f"T{i}" for i in range(n)),
        position_m=position,
        direction=direction,
        curves=tuple(ThrusterCurve(voltage_v=[-5.0, 5.0], thrust_n=[-lo, hi]) for lo, hi in ranges),
    )


def assert_bounded_optimal(layout, sigma, thrust):
    """(1) in range, failed exactly 0; (2) residual no larger than scipy's trust-region
    solver's (an independent method); (3) no feasible null-space step shortens ζ (the
    problem is convex, so local optimality is global). In a nearly degenerate layout (a
    singular value of T below 1e-9 of the largest), allocate_bounded documents that its
    least-distance step may stop short of the least norm: there (3) holds to a physical
    0.01 N, not to rounding (a random layout whose sway arm was 2.7e-11 came out 3.6 µN
    longer than a null-space step: hypothesis found it)."""
    from scipy.optimize import lsq_linear

    w = layout.working
    low, high = layout.thrust_min_n, layout.thrust_max_n
    assert np.all(thrust >= low) and np.all(thrust <= high)
    assert np.all(thrust[~w] == 0.0)
    t = layout.thrust_matrix
    reference = lsq_linear(
        t[:, w], sigma, bounds=(low[w], high[w]), method="trf", tol=1e-13, lsq_solver="exact"
    ).x
    residual = np.linalg.norm(t @ thrust - sigma)
    assert residual <= np.linalg.norm(t[:, w] @ reference - sigma) + WRENCH_TOL
    null = layout.null_space
    if null.shape[1] == 0:
        return
    values = np.linalg.svd(t[:, w], compute_uv=False)
    slack = 0.01 * NEWTON if values[-1] < 1e-9 * values[0] else 1e-9  # nearly degenerate
    steps = np.random.default_rng(0).normal(size=(null.shape[1], 32))
    for c in (steps / np.linalg.norm(steps, axis=0)).T:
        for step in (1e-3, 1e-1, 1.0):
            trial = thrust + step * (null @ c)
            if np.all(trial >= low) and np.all(trial <= high):
                assert np.linalg.norm(trial) >= np.linalg.norm(thrust) - slack


@pytest.mark.parametrize("failed", [(), ("H1",), ("V2", "H3"), ("H1", "H3")])
@given(sigma=big_wrench)
@settings(max_examples=40, deadline=None)
def test_bounded_stays_in_range_and_is_optimal(failed, sigma):
    layout = ODIN8.with_failed(failed)
    assert_bounded_optimal(layout, sigma, allocate_bounded(layout, sigma))


@given(random_layouts(), big_wrench)
@settings(max_examples=150, deadline=None)
def test_bounded_is_optimal_for_any_layout(layout, sigma):
    assert_bounded_optimal(layout, sigma, allocate_bounded(layout, sigma))


@pytest.mark.parametrize("sigma", [[0, 0, 0, 0, 1.0, 0], [0, 0, 1.0, 0, 1.0, 0]])
def test_bounded_on_a_nearly_singular_layout(sigma):
    """A nearly singular layout, of the kind the property above found: a 0.5 nm moment
    arm gives T a singular value of 4e-10, so pinv asks for 2e9 N; bounded must still
    stay in range, match the best residual and be least-norm."""
    position = np.zeros((3, 5))
    position[0, 1] = 5e-10
    layout = ThrusterLayout(
        names=("A", "B", "C", "D", "E"),
        position_m=position,
        direction=np.array([[1.0, 0, 0, 1, 0], [0, 0, 1, 0, 0], [1, 1, 0, 0, 1]]),
        curves=(ThrusterCurve(voltage_v=[-5.0, 5.0], thrust_n=[-1.0, 1.0]),) * 5,
    )
    sigma = np.array(sigma)
    assert np.max(np.abs(allocate_pinv(layout, sigma))) > 1e8 * NEWTON
    assert_bounded_optimal(layout, sigma, allocate_bounded(layout, sigma))


def test_bounded_with_a_zero_range_thruster():
    """A thruster whose curve gives only 0 N is as good as failed for bounded."""
    dead = ThrusterCurve(voltage_v=[-1.0, 1.0], thrust_n=[0.0, 0.0])
    layout = ThrusterLayout(
        names=ODIN8.names,
        position_m=ODIN8.position_m,
        direction=ODIN8.direction,
        curves=(dead,) + ODIN8.curves[1:],
    )
    sigma = np.array([30.0, 0, 0, 0, 0, 0])
    assert allocate_pinv(layout, sigma)[0] != 0.0
    thrust = allocate_bounded(layout, sigma)
    assert thrust[0] == 0.0
    np.testing.assert_allclose(layout.thrust_matrix @ thrust, sigma, atol=WRENCH_TOL)


def test_allocate_rejects_an_unknown_method():
    with pytest.raises(ValueError, match="'pinv' or 'bounded', got 'qp'"):
        allocate(ODIN8, np.zeros(6), "qp")


# --------------------------------------------------------------------------------------
# saturation
# --------------------------------------------------------------------------------------


def test_saturation_lists_exactly_the_entries_outside():
    thrust = np.zeros((8, 3))
    thrust[0, 1] = 60.0  # H1, sample 1: above 55 N
    thrust[5, 0] = -41.0  # V2, sample 0: below −40 N
    thrust[7, 2] = -40.0  # exactly at the limit: not saturated
    thrust[3, 2] = 55.0  # exactly at the limit: not saturated
    thrust[2, 2] = 55.0 + 1e-9  # just above: saturated
    report = saturation(ODIN8, thrust)
    assert len(report) == 3
    assert report.thruster_name == ("V2", "H1", "H3")  # chronological
    np.testing.assert_array_equal(report.thruster_index, [5, 0, 2])
    np.testing.assert_array_equal(report.sample_index, [0, 1, 2])
    np.testing.assert_array_equal(report.thrust_n, [-41.0, 60.0, 55.0 + 1e-9])
    np.testing.assert_array_equal(report.thrust_min_n, [-40.0] * 3)
    np.testing.assert_array_equal(report.thrust_max_n, [55.0] * 3)
    assert len(saturation(ODIN8, np.clip(thrust, -40.0, 55.0))) == 0


def test_saturation_of_a_strong_surge_under_pinv():
    """X = 4s·45 N = 127.3 N: pinv gives ∓45 N on H1, H2 / H3, H4; only the reverse
    (weaker, −40 N) ones saturate."""
    sigma = np.zeros((6, 3))
    sigma[0] = [10.0, 4 * S * 45.0, 4 * S * 45.0]
    report = saturation(ODIN8, allocate_pinv(ODIN8, sigma))
    assert report.thruster_name == ("H1", "H2", "H1", "H2")
    np.testing.assert_array_equal(report.sample_index, [1, 1, 2, 2])
    np.testing.assert_allclose(report.thrust_n, -45.0, atol=1e-9)


# --------------------------------------------------------------------------------------
# what the module's docstrings promise besides
# --------------------------------------------------------------------------------------


def test_failed_thrusters_produce_nothing_whatever_their_entry():
    """wrench_residual counts the working thrusters only: 30 N asked of a failed H1 changes
    nothing; with H1 working the same entry adds its column, 30 N · (−s, s, 0, 0, 0, 0.4)."""
    layout = ODIN8.with_failed(["H1"])
    thrust = np.zeros(8)
    thrust[0] = 30.0
    np.testing.assert_array_equal(wrench_residual(layout, thrust, np.zeros(6)), np.zeros(6))
    np.testing.assert_allclose(wrench_residual(ODIN8, thrust, np.zeros(6)),
                               30.0 * np.array([-S, S, 0, 0, 0, 0.4]), atol=1e-12)
    assert wrench_residual(ODIN8, np.zeros((8, 3)), np.ones((6, 3))).shape == (6, 3)


def test_unrealisable_of_one_wrench_is_a_bool_and_the_tolerance_is_the_callers():
    """H1 + H3: σ = (10, 10 + δ, 0, ...) is off X = Y by δ/2 per component."""
    layout = ODIN8.with_failed(["H1", "H3"])
    sigma = np.array([10.0, 10.0 + 1e-3, 0, 0, 0, 0])
    assert unrealisable(layout, sigma) is True
    assert unrealisable(layout, sigma, tolerance_n=6e-4) is False
    assert unrealisable(layout, sigma, tolerance_n=4e-4) is True


def test_saturation_checks_failed_thrusters_too():
    """An entry for a failed thruster means the thrusts are not this layout's allocation."""
    thrust = np.zeros((8, 2))
    thrust[2, 1] = 60.0
    report = saturation(ODIN8.with_failed(["H3"]), thrust)
    assert report.thruster_name == ("H3",) and report.sample_index.tolist() == [1]
    one = saturation(ODIN8, thrust[:, 1])  # a single (n,) vector is sample 0
    assert one.sample_index.tolist() == [0] and len(saturation(ODIN8, np.zeros(8))) == 0


def test_saturation_report_checks_its_rows():
    """Every array has one entry per name; the indices are ints, the thrusts floats, all
    read-only."""
    report = SaturationReport(np.array([1]), ("H2",), np.array([4]), np.array([60]), np.array([-40]),
                              np.array([55]))
    assert len(report) == 1 and report.thruster_index.dtype.kind == "i" and report.thrust_n.dtype == float
    with pytest.raises(ValueError):
        report.thrust_n[0] = 0.0
    with pytest.raises(ValueError, match=r"saturation report: thrust_n: expected shape \(1\), got \(2,\)"):
        SaturationReport(np.array([1]), ("H2",), np.array([4]), np.array([60.0, 61.0]), np.array([-40]),
                         np.array([55]))


def test_bounded_of_one_wrench_and_an_all_zero_range_layout():
    """A single (6,) wrench gives (n,) thrusts, within range; with every range the point
    0 N there is nothing to allocate and the thrusts are exactly 0."""
    thrust = allocate_bounded(ODIN8, np.array([200.0, 0, 0, 0, 0, 0]))
    assert thrust.shape == (8,) and np.all(thrust >= -40.0) and np.all(thrust <= 55.0)
    dead = ThrusterCurve(voltage_v=[-1.0, 1.0], thrust_n=[0.0, 0.0])
    layout = ThrusterLayout(names=ODIN8.names, position_m=ODIN8.position_m, direction=ODIN8.direction,
                            curves=(dead,) * 8)
    zero = allocate(layout, np.array([[30.0, 0, 0, 0, 0, 0], [0, 0, 5.0, 0, 0, 0]]).T, "bounded",
                    first_sample=7)
    np.testing.assert_array_equal(zero, np.zeros((8, 2)))


def test_bounded_rounding_on_a_zero_thrust_is_zero_thrust_and_zero_volts():
    """odin8 with V2 failed, surges past the horizontal thrusters' range (bounded solves
    these samples): V4's thrust is exactly 0 (V1 = V3 carry the heave), but the solvers
    left 7e-14 N and 1.7e-14 N there, which commanded the dead band's edge, 0.4 V (found
    by an attack: ±0.4 V flipping sign between samples). Zero thrust is 0 N and 0 V."""
    from odinc.model.thrusters import voltages

    layout = ODIN8.with_failed(("V2",))
    sigma = np.array([[200.0, 0.0, -1.3, 0.0, 0.0, 0.0], [150.0, 20.0, -1.3, 0.0, 0.0, 3.0]]).T
    thrust = allocate_bounded(layout, sigma)
    pinv = allocate_pinv(layout, sigma)
    assert np.any(pinv < layout.thrust_min_n[:, None]) or np.any(pinv > layout.thrust_max_n[:, None])
    v4 = layout.names.index("V4")
    assert np.all(thrust[v4] == 0.0)
    assert np.all(voltages(layout, thrust)[v4] == 0.0)
