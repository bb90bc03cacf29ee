"""Thruster kernel: thrust control matrix, allocation, voltage curves, saturation, energy.

Tolerances are physical: a residual wrench of 1 µN (or 1 µN·m) is far below anything a
thruster can resolve; voltages are compared to 1 nV.
"""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from odinc.compiler.thrusts.allocation import (
    allocate,
    allocate_bounded,
    allocate_pinv,
    saturation,
    unrealisable,
    wrench_residual,
)
from odinc.compiler.thrusts.schedule import (
    PROVISIONAL_DISK_DIAMETER_M,
    SEAWATER_DENSITY_KG_M3,
    actuator_disk_energy_j,
    actuator_disk_power_w,
    thruster_usage,
)
from odinc.model.thrusters import (
    WRENCH_COMPONENTS,
    ThrusterCurve,
    ThrusterLayout,
    lost_dofs,
    odin8_layout,
    unreachable_wrenches,
    voltages,
)

NEWTON = 1.0
NEWTON_METRE = 1.0
VOLT = 1.0
JOULE = 1.0
WRENCH_TOL = 1e-6 * NEWTON  # also N·m for the moment rows

S = np.sqrt(0.5)  # sin 45° = cos 45°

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


@st.composite
def curves(draw):
    """Random valid curves: asymmetric, with flat parts (dead bands), containing 0 N."""
    p = draw(st.integers(2, 7))
    start = draw(st.floats(-10.0, 0.0))
    gaps = draw(st.lists(st.floats(0.05, 4.0), min_size=p - 1, max_size=p - 1))
    voltage = start + np.concatenate([[0.0], np.cumsum(gaps)])
    rises = draw(
        st.lists(st.one_of(st.just(0.0), st.floats(0.5, 40.0)), min_size=p - 1, max_size=p - 1)
    )
    level = np.concatenate([[0.0], np.cumsum(rises)])
    # Zero thrust at a breakpoint level (often a dead band) or strictly inside the range.
    if draw(st.booleans()):
        zero = level[draw(st.integers(0, p - 1))]
    else:
        zero = level[0] + draw(st.floats(0.0, 1.0)) * (level[-1] - level[0])
    return ThrusterCurve(voltage_v=voltage, thrust_n=level - zero)


def preimage_nearest_zero(curve: ThrusterCurve, thrust: float) -> float:
    """Oracle, scalar and independent of the vectorised inverse: of all voltages giving
    ``thrust`` (segment by segment), the one of least magnitude."""
    v, t = curve.voltage_v, curve.thrust_n
    candidates = []
    for i in range(len(v) - 1):
        if t[i] == t[i + 1] == thrust:
            candidates += [v[i], v[i + 1]]
            if v[i] <= 0.0 <= v[i + 1]:
                candidates.append(0.0)
        elif t[i] <= thrust <= t[i + 1] and t[i] < t[i + 1]:
            candidates.append(v[i] + (thrust - t[i]) / (t[i + 1] - t[i]) * (v[i + 1] - v[i]))
    return min(candidates, key=abs)


def odin8_expected_matrix() -> np.ndarray:
    """T of odin8 from the closed form of spec 3.2 (see ``odin8_layout``'s docstring).

    Mount at azimuth a: p = 0.40 (cos a, sin a, 0). Horizontal d = (−sin a, cos a, 0):
    p × d = 0.40 (0, 0, cos²a + sin²a) = (0, 0, 0.40), i.e. +0.40 N·m of yaw per N.
    Vertical d = e_z: p × e_z = 0.40 (sin a, −cos a, 0).
    """
    a = np.deg2rad([45.0, 135.0, 225.0, 315.0])
    horizontal = [[-np.sin(x), np.cos(x), 0.0, 0.0, 0.0, 0.40] for x in a]
    vertical = [[0.0, 0.0, 1.0, 0.40 * np.sin(x), -0.40 * np.cos(x), 0.0] for x in a]
    return np.array(horizontal + vertical).T


ODIN8 = odin8_layout()


# --------------------------------------------------------------------------------------
# the odin8 layout and its matrix
# --------------------------------------------------------------------------------------


def test_odin8_matrix_is_the_closed_form():
    np.testing.assert_allclose(ODIN8.thrust_matrix, odin8_expected_matrix(), atol=1e-15)
    assert ODIN8.names == ("H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4")


def test_odin8_columns_physical_signs():
    """H1 at 45° pushes aft-to-fore along (−1, 1)/√2 and yaws starboard (+N) with
    0.40 N·m/N; V1 (fore-starboard) pushing down rolls starboard down (+K) and pitches the
    bow down (−M), 0.40·sin 45° = 0.2828 N·m/N each."""
    np.testing.assert_allclose(ODIN8.thrust_matrix[:, 0], [-S, S, 0, 0, 0, 0.40], atol=1e-15)
    np.testing.assert_allclose(
        ODIN8.thrust_matrix[:, 4], [0, 0, 1, 0.40 * S, -0.40 * S, 0], atol=1e-15
    )
    assert np.all(ODIN8.thrust_matrix[5, :4] == pytest.approx(0.40 * NEWTON_METRE))


def test_odin8_rank_six_null_two_and_the_null_vectors():
    """Null space: thrusts (1, −1, 1, −1) on the horizontals, and on the verticals."""
    assert ODIN8.rank == 6
    assert ODIN8.null_space_dim == 2
    alternating = np.array([1.0, -1.0, 1.0, -1.0])
    expected = (
        np.stack(
            [
                np.concatenate([alternating, np.zeros(4)]),
                np.concatenate([np.zeros(4), alternating]),
            ],
            axis=1,
        )
        / 2.0
    )
    t = ODIN8.thrust_matrix
    np.testing.assert_allclose(t @ expected, 0.0, atol=1e-15)
    basis = ODIN8.null_space
    assert basis.shape == (8, 2)
    np.testing.assert_allclose(basis.T @ basis, np.eye(2), atol=1e-12)
    # the same subspace: projectors agree
    np.testing.assert_allclose(basis @ basis.T, expected @ expected.T, atol=1e-12)
    assert lost_dofs(ODIN8) == ()
    assert unreachable_wrenches(ODIN8).shape == (6, 0)


def test_odin8_curve_is_the_provisional_one():
    for curve in ODIN8.curves:
        np.testing.assert_array_equal(curve.voltage_v, [-5.0, -0.4, 0.4, 5.0])
        np.testing.assert_array_equal(curve.thrust_n, [-40.0, 0.0, 0.0, 55.0])
    np.testing.assert_array_equal(ODIN8.thrust_min_n, -40.0 * np.ones(8))
    np.testing.assert_array_equal(ODIN8.thrust_max_n, 55.0 * np.ones(8))
    assert not ODIN8.failed.any()


# --------------------------------------------------------------------------------------
# pinv allocation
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


# Which components are lost, derived from the columns (s = sin 45°):
# H1+H3: H2, H4 push along ∓(1, 1, 0)/√2, both +0.4 N: X = Y and N remain → X, Y lost.
# H2+H4: H1, H3 push along ±(−1, 1, 0)/√2: X = −Y and N remain → X, Y lost.
# H1+H2: H3 = (s, −s, .4), H4 = (s, s, .4) in (X, Y, N): Y alone (H4 − H3) remains,
#        X and N only together, 0.4 X − s N = 0 → X, N lost.
# V1+V3: V2 = (1, .4s, .4s), V4 = (1, −.4s, −.4s) in (Z, K, M): Z, and K = M → K, M lost.
# V1+V2: V3 = (1, −.4s, .4s), V4 = (1, −.4s, −.4s) in (Z, K, M): M alone (V3 − V4)
#        remains, Z and K only together, 0.4s Z + K = 0 → Z, K lost.
# all V: no vertical force or roll/pitch moment at all → Z, K, M lost; all H: X, Y, N.
LOST_CASES = [
    (("H1", "H3"), ("X", "Y"), [S, -S, 0, 0, 0, 0]),
    (("H2", "H4"), ("X", "Y"), [S, S, 0, 0, 0, 0]),
    (("V1", "V3"), ("K", "M"), [0, 0, 0, S, -S, 0]),
    (("V1", "V2"), ("Z", "K"), [0, 0, 0.4 * S, 1, 0, 0]),
    (("H1", "H2"), ("X", "N"), [0.4, 0, 0, 0, 0, -S]),
]


@pytest.mark.parametrize("failed, lost, constraint", LOST_CASES)
def test_two_failures_lose_the_right_dofs(failed, lost, constraint):
    layout = ODIN8.with_failed(failed)
    assert layout.rank == 5 and layout.null_space_dim == 1
    assert lost_dofs(layout) == lost
    basis = unreachable_wrenches(layout)
    assert basis.shape == (6, 1)
    b = np.array(constraint) / np.linalg.norm(constraint)
    assert abs(abs(b @ basis[:, 0]) - 1.0) < 1e-12
    # the constraint b·σ = 0 holds for everything the working thrusters make
    np.testing.assert_allclose(b @ layout.thrust_matrix[:, layout.working], 0.0, atol=1e-15)


@pytest.mark.parametrize(
    "failed, lost",
    [(("V1", "V2", "V3", "V4"), ("Z", "K", "M")), (("H1", "H2", "H3", "H4"), ("X", "Y", "N"))],
)
def test_a_whole_bank_failed(failed, lost):
    layout = ODIN8.with_failed(failed)
    assert layout.rank == 3
    assert lost_dofs(layout) == lost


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


def test_with_failed_rejects_unknown_names_and_accumulates():
    with pytest.raises(ValueError, match=r"\['V9'\] are not in the layout"):
        ODIN8.with_failed(["V9"])
    layout = ODIN8.with_failed(["H1"]).with_failed("V2")
    np.testing.assert_array_equal(layout.failed, [1, 0, 0, 0, 0, 1, 0, 0])
    assert not ODIN8.failed.any()  # the original is unchanged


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
    problem is convex, so local optimality is global)."""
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
    steps = np.random.default_rng(0).normal(size=(null.shape[1], 32))
    for c in (steps / np.linalg.norm(steps, axis=0)).T:
        for step in (1e-3, 1e-1, 1.0):
            trial = thrust + step * (null @ c)
            if np.all(trial >= low) and np.all(trial <= high):
                assert np.linalg.norm(trial) >= np.linalg.norm(thrust) - 1e-9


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
# curves
# --------------------------------------------------------------------------------------


@given(curves(), st.floats(0.0, 1.0))
def test_curve_inverse_round_trips_thrust(curve, fraction):
    f = curve.thrust_min_n + fraction * (curve.thrust_max_n - curve.thrust_min_n)
    v = curve.voltage_from_thrust(f)
    assert curve.voltage_min_v <= v <= curve.voltage_max_v
    assert abs(curve.thrust_from_voltage(v) - f) <= 1e-9 * NEWTON
    assert not curve.saturated(f)


@given(curves(), st.data())
def test_curve_inverse_picks_the_smallest_magnitude_voltage(curve, data):
    levels = list(curve.thrust_n) + [0.0]
    f = data.draw(
        st.one_of(
            st.sampled_from(levels),
            st.floats(curve.thrust_min_n, curve.thrust_max_n),
        )
    )
    expected = preimage_nearest_zero(curve, f)
    assert abs(curve.voltage_from_thrust(f) - expected) <= 1e-9 * VOLT


@given(curves(), st.data())
def test_curve_inverse_round_trips_voltage_on_rising_segments(curve, data):
    rising = np.flatnonzero(np.diff(curve.thrust_n) > 0)
    assume(rising.size > 0)
    i = data.draw(st.sampled_from(list(rising)))
    u = data.draw(st.floats(0.0, 1.0))
    v = curve.voltage_v[i] + u * (curve.voltage_v[i + 1] - curve.voltage_v[i])
    f = curve.thrust_from_voltage(v)
    # the preimage of f is the single point v unless f is a flat part's level
    assume(f not in set(curve.thrust_n.tolist()))
    assert abs(curve.voltage_from_thrust(f) - v) <= 1e-9 * VOLT


@given(curves(), st.floats(1e-3, 1e3))
def test_curve_beyond_the_range_commands_the_end_and_is_saturated(curve, excess):
    high, low = curve.thrust_max_n + excess, curve.thrust_min_n - excess
    assert curve.saturated(high) and curve.saturated(low)
    assert curve.voltage_from_thrust(high) == curve.voltage_from_thrust(curve.thrust_max_n)
    assert curve.voltage_from_thrust(low) == curve.voltage_from_thrust(curve.thrust_min_n)


def test_odin8_curve_values():
    """Linear pieces: 0.4 V + (f/55 N)·4.6 V forward, −0.4 V + (f/40 N)·4.6 V reverse."""
    curve = ODIN8.curves[0]
    f = np.array([-100.0, -40.0, -20.0, 0.0, 27.5, 55.0, 100.0, np.nan])
    np.testing.assert_allclose(
        curve.voltage_from_thrust(f), [-5.0, -5.0, -2.7, 0.0, 2.7, 5.0, 5.0, np.nan], atol=1e-12
    )
    np.testing.assert_array_equal(curve.saturated(f), [1, 0, 0, 0, 0, 0, 1, 0])
    np.testing.assert_allclose(
        curve.thrust_from_voltage([-9.0, -2.7, -0.3, 0.0, 0.2, 2.7, 9.0]),
        [-40.0, -20.0, 0, 0, 0, 27.5, 55.0],
        atol=1e-12,
    )
    assert (curve.voltage_min_v, curve.voltage_max_v) == (-5.0, 5.0)
    assert (curve.thrust_min_n, curve.thrust_max_n) == (-40.0, 55.0)


@pytest.mark.parametrize(
    "voltage, thrust, expected",
    [
        ([-5.0, -0.4, 0.4, 5.0], [-40.0, 0.0, 0.0, 55.0], 0.0),  # 0 V in the dead band
        ([-5.0, 0.2, 0.5, 5.0], [-40.0, 0.0, 0.0, 55.0], 0.2),  # band right of 0 V
        ([-5.0, -0.7, -0.3, 5.0], [-40.0, 0.0, 0.0, 55.0], -0.3),  # band left of 0 V
        ([-5.0, 5.0], [-40.0, 60.0], -1.0),  # no band: the crossing point
        ([0.0, 5.0], [0.0, 55.0], 0.0),  # forward-only thruster
        ([1.0, 2.0, 5.0], [0.0, 0.0, 55.0], 1.0),  # band entirely at positive voltage
    ],
)
def test_zero_thrust_voltage(voltage, thrust, expected):
    curve = ThrusterCurve(voltage_v=voltage, thrust_n=thrust)
    assert curve.voltage_from_thrust(0.0) == pytest.approx(expected, abs=1e-12)
    # The idle voltage the usage figures use is that value, kept with the curve (which
    # stays immutable, and copies and pickles as before).
    assert curve.idle_voltage_v == float(curve.voltage_from_thrust(0.0))
    assert pickle.loads(pickle.dumps(curve)).idle_voltage_v == curve.idle_voltage_v
    with pytest.raises(dataclasses.FrozenInstanceError):
        curve.voltage_v = np.zeros(2)


def test_flat_nonzero_segments_take_the_voltage_nearest_zero():
    curve = ThrusterCurve(
        voltage_v=[-5.0, -3.0, -2.0, -1.0, 1.0, 2.0, 3.0, 5.0],
        thrust_n=[-40.0, -20.0, -20.0, 0.0, 0.0, 10.0, 10.0, 50.0],
    )
    np.testing.assert_allclose(curve.voltage_from_thrust([10.0, -20.0]), [2.0, -2.0])


def test_flat_ends_command_the_first_voltage_of_the_limit():
    curve = ThrusterCurve(voltage_v=[-5.0, -4.0, 0.0, 4.0, 5.0], thrust_n=[-40, -40, 0, 50, 50])
    np.testing.assert_allclose(curve.voltage_from_thrust([60.0, 50.0, -50.0]), [4.0, 4.0, -4.0])


@pytest.mark.parametrize(
    "voltage, thrust, message",
    [
        ([-5.0, 5.0, 4.0], [-1.0, 0.0, 1.0], "strictly increasing"),
        ([-5.0, 0.0, 5.0], [-1.0, 1.0, 0.5], "non-decreasing"),
        ([-5.0, 5.0], [1.0, 2.0], "must contain 0 N"),
        ([-5.0, 5.0], [-2.0, -1.0], "must contain 0 N"),
        ([-5.0, 0.0, 5.0], [-1.0, 1.0], "equal length"),
        ([1.0], [0.0], "at least 2 points"),
        ([-5.0, np.nan], [-1.0, 1.0], "finite"),
    ],
)
def test_curve_validation(voltage, thrust, message):
    with pytest.raises(ValueError, match=message):
        ThrusterCurve(voltage_v=voltage, thrust_n=thrust)


def test_arrays_are_read_only():
    with pytest.raises(ValueError):
        ODIN8.curves[0].thrust_n[0] = 1.0
    with pytest.raises(ValueError):
        ODIN8.position_m[0, 0] = 1.0
    with pytest.raises(ValueError):
        ODIN8.failed[0] = True


# --------------------------------------------------------------------------------------
# layout validation
# --------------------------------------------------------------------------------------


def _two(**overrides):
    curve = ODIN8.curves[0]
    args = {
        "names": ("A", "B"),
        "position_m": np.zeros((3, 2)),
        "direction": np.array([[2.0, 0.0], [0.0, 0.0], [0.0, 3.0]]),
        "curves": (curve, curve),
    }
    args.update(overrides)
    return ThrusterLayout(**args)


def test_layout_normalises_directions():
    np.testing.assert_allclose(_two().direction, [[1, 0], [0, 0], [0, 1]])


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"names": ("A", "A")}, "duplicate thruster names"),
        ({"position_m": np.zeros((3, 3))}, r"position_m must have shape \(3, 2\)"),
        ({"direction": np.zeros((3, 2))}, "is a zero vector"),
        ({"curves": (ODIN8.curves[0],)}, "curves must be 2 ThrusterCurve"),
        ({"failed": np.array([0, 1])}, "bool array"),
        (
            {
                "names": (),
                "position_m": np.zeros((3, 0)),
                "direction": np.zeros((3, 0)),
                "curves": (),
            },
            "at least one thruster",
        ),
    ],
)
def test_layout_validation(overrides, message):
    with pytest.raises(ValueError, match=message):
        _two(**overrides)


# --------------------------------------------------------------------------------------
# voltages, saturation, margins
# --------------------------------------------------------------------------------------


def test_voltages_per_thruster():
    thrust = np.zeros((8, 3))
    thrust[0] = [27.5, -20.0, 0.0]
    thrust[7] = [55.0, -40.0, 80.0]
    volt = voltages(ODIN8, thrust)
    assert volt.shape == (8, 3)
    np.testing.assert_allclose(volt[0], [2.7, -2.7, 0.0], atol=1e-12)
    np.testing.assert_allclose(volt[7], [5.0, -5.0, 5.0], atol=1e-12)
    np.testing.assert_array_equal(volt[1:7], 0.0)
    assert voltages(ODIN8, thrust[:, 0]).shape == (8,)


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


def test_thruster_usage_peaks_and_margins():
    """H1 peaks at 27.5 N → 2.7 V: 2.3 V left of the forward 5 V, 2.3/5 = 0.46 of the
    branch; H2 reaches −40 N → −5 V: no margin; idle thrusters keep all 5 V (fraction 1).
    A saturated request (V4 at 80 N) is reported as its request with margin 0."""
    thrust = np.zeros((8, 2))
    thrust[0] = [27.5, -10.0]
    thrust[1] = [5.0, -40.0]
    thrust[7] = [80.0, 0.0]
    usage = thruster_usage(ODIN8, thrust)
    assert usage.names == ODIN8.names
    np.testing.assert_allclose(usage.peak_thrust_n, [27.5, 40, 0, 0, 0, 0, 0, 80.0])
    np.testing.assert_allclose(usage.peak_voltage_v[[0, 1, 7]], [2.7, -5.0, 5.0], atol=1e-12)
    np.testing.assert_allclose(usage.margin_v, [2.3, 0, 5, 5, 5, 5, 5, 0], atol=1e-12)
    np.testing.assert_allclose(usage.margin_fraction, [0.46, 0, 1, 1, 1, 1, 1, 0], atol=1e-12)


def test_thruster_usage_needs_samples():
    with pytest.raises(ValueError, match="at least one sample"):
        thruster_usage(ODIN8, np.zeros((8, 0)))


# --------------------------------------------------------------------------------------
# energy proxy
# --------------------------------------------------------------------------------------


def test_energy_of_a_constant_thrust_is_power_times_time():
    """E = F^{3/2}/√(2ρA)·T, A = π(0.05 m)²; the trapezoid rule is exact for constants;
    reverse thrust costs the same. 30 N for 10 s: 164.3/√16.10 W · 10 s = 409.5 J."""
    t = np.linspace(0.0, 10.0, 11)
    thrust = np.array([30.0, -30.0, 0.0])[:, None] * np.ones(11)
    energy = actuator_disk_energy_j(t, thrust)
    area = np.pi * (PROVISIONAL_DISK_DIAMETER_M / 2) ** 2
    expected = 30.0**1.5 / np.sqrt(2 * SEAWATER_DENSITY_KG_M3 * area) * 10.0
    assert expected == pytest.approx(409.5, abs=0.1)  # magnitude check of the formula
    np.testing.assert_allclose(energy, [expected, expected, 0.0], rtol=1e-12)


def test_energy_of_a_ramp_converges_to_the_integral():
    """ζ = a t on [0, T]: ∫ (a t)^{3/2} dt = a^{3/2} T^{5/2} / (5/2)."""
    a, duration = 4.0, 10.0
    t = np.linspace(0.0, duration, 4001)
    energy = actuator_disk_energy_j(t, (a * t)[None, :], disk_diameter_m=0.2)
    area = np.pi * 0.1**2
    exact = a**1.5 * duration**2.5 / 2.5 / np.sqrt(2 * SEAWATER_DENSITY_KG_M3 * area)
    assert energy[0] == pytest.approx(exact, abs=1e-3 * JOULE)


def test_power_scales_with_density_and_area():
    p = actuator_disk_power_w(10.0, disk_diameter_m=0.1, water_density_kg_m3=1000.0)
    assert p == pytest.approx(2 * actuator_disk_power_w(10.0, 0.2, 1000.0))
    assert p == pytest.approx(10.0**1.5 / np.sqrt(2 * 1000.0 * np.pi * 0.05**2))


@pytest.mark.parametrize(
    "t, thrust, message",
    [
        (np.array([0.0, 2.0, 1.0]), np.zeros((8, 3)), "non-decreasing"),
        (np.array([0.0, 1.0]), np.zeros((8, 3)), "expected t_s"),
        (np.array([0.0, np.inf]), np.zeros((8, 2)), "finite"),
    ],
)
def test_energy_validation(t, thrust, message):
    with pytest.raises(ValueError, match=message):
        actuator_disk_energy_j(t, thrust)


def test_power_validation():
    with pytest.raises(ValueError, match="disk_diameter_m must be > 0"):
        actuator_disk_power_w(1.0, disk_diameter_m=0.0)
