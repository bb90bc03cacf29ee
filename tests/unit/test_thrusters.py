"""The thruster model, odinc/model/thrusters.py: the thrust control matrix, the layouts, the
voltage curves and their inverse, failed thrusters (allocation, saturation and energy have
their own files: test_allocation.py, test_feasibility.py, test_thrusts_schedule.py).

Tolerances are physical: a residual wrench of 1 µN (or 1 µN·m) is far below anything a
thruster can resolve; voltages are compared to 1 nV.
"""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from odinc.model.thrusters import (
    ZERO_THRUST_N,
    ThrusterCurve,
    ThrusterLayout,
    factorise,
    lost_dofs,
    odin8_layout,
    unreachable_wrenches,
    voltages,
)

NEWTON = 1.0
NEWTON_METRE = 1.0
VOLT = 1.0

S = np.sqrt(0.5)  # sin 45° = cos 45°

# --------------------------------------------------------------------------------------
# strategies
# --------------------------------------------------------------------------------------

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
# failed thrusters and lost degrees of freedom
# --------------------------------------------------------------------------------------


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


def test_with_failed_rejects_unknown_names_and_accumulates():
    with pytest.raises(ValueError, match=r"\['V9'\] are not in the layout"):
        ODIN8.with_failed(["V9"])
    layout = ODIN8.with_failed(["H1"]).with_failed("V2")
    np.testing.assert_array_equal(layout.failed, [1, 0, 0, 0, 0, 1, 0, 0])
    assert not ODIN8.failed.any()  # the original is unchanged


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
    # Within ZERO_THRUST_N of zero a thrust is rounding: the voltage of 0 N (test below).
    expected = preimage_nearest_zero(curve, 0.0 if abs(f) <= ZERO_THRUST_N else f)
    assert abs(curve.voltage_from_thrust(f) - expected) <= 1e-9 * VOLT


@given(curves(), st.data())
def test_curve_inverse_round_trips_voltage_on_rising_segments(curve, data):
    rising = np.flatnonzero(np.diff(curve.thrust_n) > 0)
    assume(rising.size > 0)
    i = data.draw(st.sampled_from(list(rising)))
    u = data.draw(st.floats(0.0, 1.0))
    v = curve.voltage_v[i] + u * (curve.voltage_v[i + 1] - curve.voltage_v[i])
    f = curve.thrust_from_voltage(v)
    # the preimage of f is the single point v unless f is a flat part's level; within
    # ZERO_THRUST_N of zero f is rounding, commanded as 0 N
    assume(f not in set(curve.thrust_n.tolist()) and abs(f) > ZERO_THRUST_N)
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


def test_a_nearly_singular_layout_keeps_its_well_conditioned_thrusts():
    """T0 and T1 heave, T2 and T3 sway, T3 5e-14 m below the CG (a roll arm of 5e-14 m):
    singular values √2, √2, 3.5e-14. A heave of 1 N is 0.5 N each of T0 and T1 (T ζ = σ,
    least norm); a sway of 1 N is T2's alone, since T3's roll arm must give no roll.
    The clean-up of the pseudo-inverse's rounding zeroed entries below 1e-13 of its largest
    (2.8e13 here): every other entry went, and the heave got 0 N (hypothesis found it)."""
    position = np.zeros((3, 4))
    position[2, 3] = 5e-14
    direction = np.array([[0.0, 0, 0, 0], [0, 0, 1, 1], [1, 1, 0, 0]])
    curve = ThrusterCurve(voltage_v=np.array([-5.0, 5.0]), thrust_n=np.array([-1.0, 1.0]))
    layout = ThrusterLayout(names=("T0", "T1", "T2", "T3"), position_m=position,
                            direction=direction, curves=(curve,) * 4)
    pinv = factorise(layout.thrust_matrix).pinv
    np.testing.assert_allclose(pinv @ np.array([0, 0, 1.0, 0, 0, 0]), [0.5, 0.5, 0, 0], atol=1e-12)
    # A sway with no roll: T3's 5e-14 m arm, kept in the rank, must give no roll: T3 = 0.
    np.testing.assert_allclose(pinv @ np.array([0, 1.0, 0, 0, 0, 0]), [0, 0, 1.0, 0], atol=1e-12)
    # ODIN's structural zeros stay exact (a vertical thruster's share of a surge).
    odin = factorise(odin8_layout().thrust_matrix).pinv
    assert np.all(odin[4:, 0] == 0.0) and np.all(odin[:4, 2] == 0.0)


def test_a_rounding_thrust_commands_zero_volts():
    """A fitted schedule's 1e-21 N of sway, allocated, is a thrust of about 1e-21 N: the
    curve's exact inverse gave the dead band's edge, ±0.4 V, flipping sign between samples
    (found by attacks). Within ZERO_THRUST_N of zero it is 0 V; 1 µN is not rounding."""
    curve = odin8_layout().curves[0]
    volts = curve.voltage_from_thrust([1e-21, -1e-13, 1e-9, 0.0, -0.0, 1e-6])
    assert volts[:5].tolist() == [0.0] * 5
    assert volts[5] > 0.4
