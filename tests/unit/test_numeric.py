"""odinc._numeric: frozen arrays, records of named rows, angle wrapping, time grids merged
at the one tolerance of "the same instant".

Oracles: numpy's own ``np.unique`` and ``np.remainder``, brute-force loops over the grids,
and the module's stated ranges ([−π, π) and (−π, π]). The doctests in the module run too
(``--doctest-modules``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc._numeric import (
    SAME_INSTANT_S,
    NamedRows,
    euler_difference,
    frozen,
    merged_times,
    off_event_samples,
    readonly,
    sorted_unique,
    wrap_angle,
    wrap_angle_float,
)
from odinc._record import record

finite = st.floats(-1e6, 1e6, allow_nan=False)
#: Times on a coarse binary grid (2⁻³³ s ≈ 0.12 ns steps, exact in binary), so that
#: near-coincident instants, and gaps of exactly the tolerance, are drawn often.
STEP_S = 2.0**-33
TOL_S = 2 * STEP_S
instants = st.integers(-50, 50).map(lambda k: k * STEP_S)


@settings(max_examples=60)
@given(st.lists(st.one_of(finite, st.sampled_from([0.0, -0.0, 1.0, math.nan, math.inf])),
                max_size=12), st.booleans())
def test_sorted_unique_is_np_unique(values, as_matrix):
    """Any shape is flattened; −0.0 and 0.0 are one value, and so are all NaNs (sorted
    last), as for np.unique."""
    a = np.array(values, dtype=float)
    if as_matrix and a.size % 2 == 0:
        a = a.reshape(2, -1)
    got = sorted_unique(a)
    assert got.shape == np.unique(a).shape
    assert np.array_equal(got, np.unique(a), equal_nan=True)
    assert sorted_unique(np.array([3, 1, 3], dtype=int)).tolist() == [1, 3]


def test_frozen_checks_the_shape_and_the_values():
    assert frozen([[1, 2, 3]], (1, None)).shape == (1, 3)
    with pytest.raises(ValueError, match=r"^array: expected shape \(2, N, 4\), got \(2, 3\)$"):
        frozen(np.zeros((2, 3)), (2, None, 4))
    assert frozen(np.zeros((2, 3, 5)), (2, None), batch=True).shape == (2, 3, 5)
    with pytest.raises(ValueError, match=r"^x: expected shape \(3, N\) \(\+ batch\), got \(2, 3\)$"):
        frozen(np.zeros((2, 3)), (3, None), batch=True, name="x")
    with pytest.raises(ValueError, match=r"^v: every value must be finite, got \[1.0, inf\]$"):
        frozen([1.0, np.inf], finite=True, name="v")
    assert frozen([1.0, np.nan]).shape == (2,)  # finite only when asked
    ints = frozen([1.7, 2.2], dtype=int)
    assert ints.dtype.kind == "i" and ints.tolist() == [1, 2]


def test_frozen_copies_unless_the_array_can_be_kept():
    """A copy, read-only, that the source's later changes do not reach; with
    ``reuse_readonly`` the array itself only when no writable view of it can exist."""
    source = np.arange(4.0)
    copy = frozen(source)
    source[0] = 9.0
    assert copy[0] == 0.0 and not copy.flags.writeable
    with pytest.raises(ValueError):
        copy[1] = 5.0
    assert frozen(copy, reuse_readonly=True) is copy
    assert frozen(copy, reuse_readonly=True, dtype=int) is not copy
    assert frozen(source, reuse_readonly=True) is not source  # writable
    view = copy[:2]
    assert frozen(view, reuse_readonly=True) is not view  # a view: its base may be written
    assert frozen(copy) is not copy
    r = readonly([1, 2])
    assert r.dtype == float and not r.flags.writeable


@record
class _Rows(NamedRows):
    NAMES = "who"
    WHAT = "rows"
    INTS = frozenset({"count"})

    who: tuple
    count: np.ndarray
    value: np.ndarray


def test_named_rows_are_checked_and_frozen():
    rows = _Rows(["a", "b"], [1, 2], [0.5, 1])
    assert rows.who == ("a", "b") and len(rows) == 2
    assert rows.count.dtype.kind == "i" and rows.value.dtype == float
    assert not rows.count.flags.writeable and not rows.value.flags.writeable
    with pytest.raises(ValueError, match=r"^rows: value: expected shape \(2\), got \(3,\)$"):
        _Rows(["a", "b"], [1, 2], [0.5, 1, 2])
    assert len(_Rows((), [], [])) == 0


@settings(max_examples=80)
@given(st.floats(-1e4, 1e4))
def test_wrapped_angles_are_in_range_and_the_same_angle(a):
    """[−π, π) element-wise, (−π, π] for one float; both differ from the angle by whole
    turns (to rounding)."""
    w, f = float(wrap_angle(a)), wrap_angle_float(a)
    assert -math.pi <= w < math.pi and -math.pi < f <= math.pi
    for x in (w, f):
        turns = (a - x) / (2 * math.pi)
        assert abs(turns - round(turns)) < 1e-9
    assert wrap_angle(np.full((2, 3), a)).shape == (2, 3)


def test_the_ends_of_the_wrapped_ranges():
    assert float(wrap_angle(math.pi)) == -math.pi and float(wrap_angle(-math.pi)) == -math.pi
    assert wrap_angle_float(-math.pi) == math.pi and wrap_angle_float(math.pi) == math.pi
    assert wrap_angle_float(3 * math.pi) == math.pi and float(wrap_angle(3 * math.pi)) == -math.pi


angles = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)


@settings(max_examples=200)
@given(st.tuples(angles, angles, angles), st.tuples(angles, angles, angles))
def test_the_euler_difference_is_of_one_rotation_and_the_plain_one_under_90_deg(a, b):
    """b + euler_difference(a, b) is a's rotation (R(φ, θ, ψ) = R(φ + π, π − θ, ψ + π), Eq. 1's
    ZYX angles), each component within ±π; and it is the plain wrapped difference where
    that is under 90° in every component (the other triple's roll and yaw differences are
    then over 90°)."""
    from odinc.model.kinematics import rotation_from_euler

    a, b = np.array(a), np.array(b)
    d = euler_difference(a, b)
    plain = wrap_angle(a - b)
    assert np.all(np.abs(d) <= math.pi)
    np.testing.assert_allclose(rotation_from_euler(b + d), rotation_from_euler(a), atol=1e-9)
    if np.abs(plain).max() < 0.5 * math.pi:
        assert np.array_equal(d, plain)


def test_a_pitch_past_90_deg_is_compared_in_the_equivalent_triple():
    """The integrator's angles keep |θ| ≤ 90°: a flown pitch of 66.5° against a planned 91°,
    written (180°, 89°, 180°), is 24.5° off in pitch, not 180° in roll and yaw; element-wise
    on (3, N) arrays, each column in its own triple."""
    flown = np.radians([[0.0, 0.0], [66.5, 10.0], [0.0, 0.0]])
    planned = np.radians([[180.0, 0.0], [89.0, 20.0], [180.0, 0.0]])
    d = np.degrees(euler_difference(flown, planned))
    np.testing.assert_allclose(d, [[0.0, 0.0], [24.5, -10.0], [0.0, 0.0]], atol=1e-9)


def _merged_brute_force(grids, tol):
    """Sorted distinct instants; each within ``tol`` of the one before it (a chain) is the
    earlier one's."""
    out, previous = [], None
    for t in sorted({x for g in grids for x in g}):
        if previous is None or t - previous > tol:
            out.append(t)
        previous = t
    return out


@settings(max_examples=60)
@given(st.lists(st.lists(instants, max_size=8), min_size=1, max_size=3))
def test_merged_times_is_the_brute_force_union(grids):
    """A gap of exactly the tolerance is not closer than it: both instants are kept."""
    assert merged_times(*grids, tol_s=TOL_S).tolist() == _merged_brute_force(grids, TOL_S)


def test_merged_times_chains_near_instants_into_the_first():
    """0, 0.6 ns, 1.2 ns are one instant at 1 ns (each close to the one before), kept as 0;
    the default tolerance is SAME_INSTANT_S."""
    assert merged_times([0.0, 0.6e-9], [1.2e-9, 5.0]).tolist() == [0.0, 5.0]
    assert merged_times([0.0, 2 * SAME_INSTANT_S]).tolist() == [0.0, 2 * SAME_INSTANT_S]
    assert merged_times([], []).size == 0


@settings(max_examples=60)
@given(st.lists(instants, max_size=10), st.lists(instants, min_size=2, max_size=5, unique=True))
def test_off_event_samples_keeps_what_no_event_is_near(grid, events):
    """Farther than the tolerance from every event: exactly the tolerance away is kept."""
    events = sorted(events)
    expected = [g for g in grid if min(abs(g - e) for e in events) > TOL_S]
    got = off_event_samples(np.array(grid, dtype=float), np.array(events), tol_s=TOL_S)
    assert got.tolist() == expected
