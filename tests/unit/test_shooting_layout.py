"""odinc/compiler/shooting/layout.py: the shooting fit's plateau layout, mostly on schedules
made up here with round numbers (ramps of 1 s): held intervals cut into equal or graded
parts with ramps between (split_held, split_parts); the plateaus to fit (plateau_layout:
the schedule's own, those held longer than ``max_plateau_s`` split, a leg's single plateau
split in two, at most MAX_LEG_PLATEAUS a leg, the parts' values from their own plan
intervals, the held ends exactly the schedule's knots); a plateau split during the fit
(split_plateau, doubled); the knots of a ramp into plateaus (ramp_knots) and the schedule
of a layout (layout_schedule); the Gram matrix of the plateaus' trapezoids (gram_factor)
and a Jacobian acting on a projector's range (restricted).

Times are compared to 1e-12 s where they are sums of a few round numbers and exactly where
the module promises the schedule's own knots.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import NEWTON, SECOND, mission
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc._numeric import readonly
from odinc.compiler.build import mission_record, vehicle_model
from odinc.compiler.plan.planner import plan_mission
from odinc.compiler.schedule.plateaus import Plateau, Schedule, discretise
from odinc.compiler.shooting.cost import fit_cost
from odinc.compiler.shooting.layout import (
    MAX_LEG_PLATEAUS,
    MIN_SPLIT_HELD_S,
    PlateauLayout,
    doubled,
    gram_factor,
    layout_schedule,
    plateau_layout,
    ramp_knots,
    restricted,
    split_held,
    split_parts,
    split_plateau,
)
from odinc.mission.schema import Mission

T_TOL = 1e-12 * SECOND


def wrenches(n: int) -> np.ndarray:
    """(6, n) distinct plateau values, N and N m: column i is 10 i + (1, ..., 6)."""
    return np.arange(1.0, 7.0)[:, None] + 10.0 * np.arange(n)[None, :]


def schedule(durations, legs, ramp_s: float = 1.0, mode: str = "insert") -> Schedule:
    """A schedule of plateaus lasting ``durations`` (s of plan time) one after another,
    plateau i in leg ``legs[i]`` with the value column i of :func:`wrenches`, knots where
    discretise puts them: ``insert`` holds plateau i from t0 + (i + 1) ramp_s for its
    duration, ``centred`` from t0 + ramp_s to t1; a ramp from zero before the first and
    one to zero after the last."""
    durations = np.asarray(durations, dtype=float)
    t1 = np.cumsum(durations)
    t0 = t1 - durations
    values = wrenches(durations.size)
    if mode == "insert":
        start = t0 + ramp_s * np.arange(1, durations.size + 1)
        held = np.stack([start, start + durations], axis=1)
    else:
        held = np.stack([t0 + ramp_s, t1], axis=1)
    t = np.concatenate([[0.0], held.ravel(), [held[-1, 1] + ramp_s]])
    w = np.concatenate([np.zeros((6, 1)), np.repeat(values, 2, axis=1), np.zeros((6, 1))], axis=1)
    plateaus = tuple(Plateau(float(a), float(b), readonly(values[:, i]), int(leg))
                     for i, (a, b, leg) in enumerate(zip(t0, t1, legs)))
    return Schedule(readonly(t), readonly(w), plateaus, float(ramp_s), mode)


def held_s(layout: PlateauLayout) -> np.ndarray:
    return layout.end_s - layout.start_s


# --- split_held, split_parts --------------------------------------------------------------


def test_split_held_cuts_equal_parts_with_a_ramp_between_each():
    """[0, 10] in 3 parts with 0.5 s ramps: each held (10 − 2 × 0.5) / 3 = 3 s; one part is
    the interval itself."""
    np.testing.assert_allclose(split_held(0.0, 10.0, 3, 0.5), [(0, 3), (3.5, 6.5), (7, 10)],
                               rtol=0, atol=T_TOL)
    assert split_held(2.0, 5.0, 1, 0.9) == [(2.0, 5.0)]


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 1000.0), st.floats(0.1, 500.0), st.integers(1, 40), st.floats(0.0, 2.0))
def test_split_held_parts_are_equal_joined_by_ramps_and_end_exactly_as_given(
        start, length, pieces, ramp_s):
    """Any interval, parts and ramp: ``pieces`` parts of (length − (pieces − 1) ramp) /
    pieces, a ramp between neighbours, the first starting and the last ending exactly at
    the given ends (knots of the schedule)."""
    ramp_s = min(ramp_s, 0.9 * length / max(pieces - 1, 1))  # something is held
    end = start + length
    parts = np.array(split_held(start, end, pieces, ramp_s))
    assert parts.shape == (pieces, 2)
    assert parts[0, 0] == start and parts[-1, 1] == end
    tol = 1e-12 * (1.0 + end)
    np.testing.assert_allclose(parts[:, 1] - parts[:, 0], (length - (pieces - 1) * ramp_s) / pieces,
                               rtol=0, atol=tol)
    np.testing.assert_allclose(parts[1:, 0] - parts[:-1, 1], ramp_s, rtol=0, atol=tol)


def test_split_parts_are_graded_when_equal_parts_would_be_longer_than_the_maximum():
    """[0, 100] in 5 parts, ramps 1 s, at most 2 s: equal parts would be held 19.2 s, so
    two parts of 2 s at the start, two at the end and the rest between (6 to 94 s); with 4
    parts the odd one out goes to the end (one at the start, two at the end)."""
    assert split_parts(0.0, 100.0, 5, 1.0, 2.0) == [(0, 2), (3, 5), (6, 94), (95, 97), (98, 100)]
    assert split_parts(0.0, 100.0, 4, 1.0, 2.0) == [(0, 2), (3, 94), (95, 97), (98, 100)]


@pytest.mark.parametrize("pieces, max_plateau_s", [(3, 3.0), (3, None), (2, 0.5), (1, 0.5)])
def test_split_parts_are_equal_within_the_maximum_without_one_or_in_at_most_two(
        pieces, max_plateau_s):
    """[0, 10] with 0.5 s ramps: 3 equal parts of 3 s are within a maximum of 3 s (and
    without a maximum); two parts or one are equal whatever the maximum."""
    assert split_parts(0.0, 10.0, pieces, 0.5, max_plateau_s) == split_held(0.0, 10.0, pieces, 0.5)


# --- plateau_layout -------------------------------------------------------------------------


@pytest.mark.parametrize("mode, start, end", [
    ("insert", [1, 8, 12, 14.5], [7, 11, 13.5, 16]),
    ("centred", [1, 7, 10, 12], [6, 9, 11, 13]),
])
def test_the_layout_is_the_schedules_plateaus_a_legs_single_one_split_in_two(mode, start, end):
    """Plateaus of 6 s and 3 s in leg 0, 4 s in leg 1, ramps of 1 s. Insert holds them on
    [1, 7], [8, 11], [12, 16]; centred on [1, 6], [7, 9], [10, 13]. Leg 1's single plateau
    (6 values for 12 end conditions) is split in two by a centred ramp: insert (4 − 1) / 2 =
    1.5 s each, centred (3 − 1) / 2 = 1 s each; both halves keep its value and source."""
    layout = plateau_layout(schedule([6, 3, 4], [0, 0, 1], mode=mode), 2, None)
    np.testing.assert_allclose(layout.start_s, start, rtol=0, atol=T_TOL)
    np.testing.assert_allclose(layout.end_s, end, rtol=0, atol=T_TOL)
    assert layout.leg.tolist() == [0, 0, 1, 1] and layout.source.tolist() == [0, 1, 2, 2]
    assert np.array_equal(layout.value, wrenches(3)[:, [0, 1, 2, 2]])
    assert layout.ramp_s == 1.0


@pytest.mark.parametrize("duration_s, parts", [(1.09, 1), (1.11, 2)])
def test_a_single_plateau_is_split_only_if_each_half_keeps_the_shortest_hold(duration_s, parts):
    """With ramps of 1 s, halves of a plateau held h are held (h − 1) / 2: 0.045 s for
    1.09 s, under MIN_SPLIT_HELD_S = 0.05 s (left whole), 0.055 s for 1.11 s (split)."""
    assert MIN_SPLIT_HELD_S == 0.05
    layout = plateau_layout(schedule([duration_s], [0]), 1, None)
    assert layout.source.tolist() == [0] * parts
    assert layout.start_s[0] == 1.0 and layout.end_s[-1] == 1.0 + duration_s


def test_plateaus_longer_than_the_maximum_are_split_into_equal_parts_within_it():
    """At most 2 s with ramps of 1 s: a plateau held h > 2 s needs ceil((h + 1) / 3) parts
    (parts plus the ramps between them fill h): 10 s → 4 parts of (10 − 3) / 4 = 1.75 s,
    2 s → 1 (not longer than the maximum), 2.5 s → 2 parts of 0.75 s. None longer than 2 s;
    the parts of one plateau are its value (no ``means``) and its source."""
    layout = plateau_layout(schedule([10, 2, 2.5], [0, 0, 0]), 1, 2.0)
    assert layout.source.tolist() == [0, 0, 0, 0, 1, 2, 2]
    np.testing.assert_allclose(held_s(layout), [1.75] * 4 + [2.0] + [0.75] * 2, rtol=0, atol=T_TOL)
    assert np.array_equal(layout.value, wrenches(3)[:, layout.source])


def test_no_part_of_a_split_is_held_less_than_the_shortest_hold():
    """Held 1.2 s, ramps of 1 s, at most 0.01 s: ceil(2.2 / 1.01) = 3 parts would be held
    (1.2 − 2) / 3 < 0; at most floor(2.2 / 1.05) = 2 parts keep 0.05 s each: 2 parts of
    0.1 s."""
    layout = plateau_layout(schedule([1.2], [0]), 1, 0.01)
    np.testing.assert_allclose(held_s(layout), [0.1, 0.1], rtol=0, atol=T_TOL)


def test_a_legs_plateaus_are_capped_and_its_long_plateaus_share_the_room():
    """At most 2 s with ramps of 1 s. Leg 0: two plateaus held 400 s would take ceil(401 /
    3) = 134 parts each; the cap leaves 64 − 2 = 62 extra parts, 31 each: 32 parts, graded
    (15 of 2 s, one of 400 − 31 × 3 = 307 s, 16 of 2 s). Leg 1, one such plateau: all 63
    extra parts. Leg 2: 70 plateaus of 3 s (each would be 2 parts) already fill the cap:
    none is split and none merged."""
    layout = plateau_layout(schedule([400, 400, 400] + [3] * 70, [0, 0, 1] + [2] * 70), 3, 2.0)
    assert MAX_LEG_PLATEAUS == 64
    assert [int(np.sum(layout.leg == leg)) for leg in range(3)] == [64, 64, 70]
    held = held_s(layout)
    for source in (0, 1):
        mine = held[layout.source == source]
        np.testing.assert_allclose(mine, [2.0] * 15 + [307.0] + [2.0] * 16, rtol=0, atol=1e-9)
    np.testing.assert_allclose(held[layout.leg == 2], 3.0, rtol=0, atol=T_TOL)
    assert layout.source[layout.leg == 2].tolist() == list(range(3, 73))


def _hold_layout(hold_s: float):
    m = Mission.model_validate({"odinc": 1, "vehicle": "odin", "legs": [
        {"kind": "hold", "duration_s": hold_s},
        {"kind": "translate", "delta_m": [1, 0, 0], "frame": "body", "duration_s": 20}]})
    plan = plan_mission(mission_record(m))
    d = m.discretise
    s = discretise(vehicle_model(m), plan, d.ramp_s, d.ramp_mode)
    return plateau_layout(s, len(plan.legs), d.max_plateau_s), len(plan.legs)


def test_a_long_hold_is_split_into_a_bounded_number_of_plateaus():
    """The hold's plateaus are at most MAX_LEG_PLATEAUS whatever its length (2 s parts up to
    the cap: a 60 s hold keeps its ceil(60.9 / 2.9) = 21 parts; beyond, 63 parts of 2 s and
    one long one, held for the rest less 63 ramps of 0.9 s), so the Jacobian and the batch
    memory of a 12 h hold are those of a 10 min one."""
    short, _ = _hold_layout(60.0)
    assert np.sum(short.leg == 0) == 21
    costs = {}
    for hold_s in (600.0, 3600.0, 43200.0):
        layout, n = _hold_layout(hold_s)
        assert np.sum(layout.leg == 0) == MAX_LEG_PLATEAUS
        held = layout.end_s[layout.leg == 0] - layout.start_s[layout.leg == 0]
        # Graded: 2 s parts at both ends (31 + 32), one long part between.
        assert np.sum(np.abs(held - 2.0) < 1e-9) == MAX_LEG_PLATEAUS - 1
        assert held[31] == pytest.approx(hold_s - 63 * 2.9, abs=1e-6)
        costs[hold_s] = fit_cost(layout, n)
    assert costs[600.0].memory_b == costs[43200.0].memory_b
    assert costs[600.0].jacobian_shape == costs[43200.0].jacobian_shape == (12, 6 * 66)


@pytest.mark.parametrize("mode, cuts", [
    ("insert", [0, 2.25, 5, 7.75, 10]),
    ("centred", [0, 2.5, 5, 7.5, 10]),
])
def test_the_parts_start_from_the_means_over_their_own_plan_intervals(mode, cuts):
    """Plateaus of 10, 3.5 and 2 s, at most 2 s, ramps of 1 s. Insert holds the first on
    [1, 11]: 4 parts of 1.75 s, the ramps between centred on 3.25, 6 and 8.75 s, plan time
    1 s earlier (the plan's interval [0, 10] held from 1 s): cuts at 2.25, 5, 7.75 s.
    Centred holds it on [1, 10]: 4 parts of 1.5 s, ramps centred on 3, 5.5, 8 s, plan time
    half a ramp earlier: cuts at 2.5, 5, 7.5 s. The second, plan [10, 13.5], in 2 parts:
    insert holds it on [12, 15.5] (parts of 1.25 s, the ramp centred on 13.75 s, plan time
    2 s earlier), centred on [11, 13.5] (parts of 0.75 s, the ramp centred on 12.25 s):
    cut at 11.75 s either way. ``means`` is asked for the split plateaus only; each part
    takes its own column, the unsplit plateau its value."""
    asked = []

    def means(p, plan_cuts):
        asked.append((p, plan_cuts))
        return 100.0 * np.arange(1, 7)[:, None] + np.arange(plan_cuts.size - 1)[None, :]

    layout = plateau_layout(schedule([10, 3.5, 2], [0, 0, 0], mode=mode), 1, 2.0, means)
    assert [p for p, _ in asked] == [0, 1]
    np.testing.assert_allclose(asked[0][1], cuts, rtol=0, atol=T_TOL)
    np.testing.assert_allclose(asked[1][1], [10, 11.75, 13.5], rtol=0, atol=T_TOL)
    assert layout.source.tolist() == [0, 0, 0, 0, 1, 1, 2]
    assert np.array_equal(layout.value[:, :4], means(0, asked[0][1]))
    assert np.array_equal(layout.value[:, 4:6], means(1, asked[1][1]))
    assert np.array_equal(layout.value[:, 6], wrenches(3)[:, 2])


def test_the_held_ends_are_the_schedules_knots_when_they_differ_in_the_last_bits():
    """The layout takes a knot of the schedule for a held end within SAME_INSTANT_S (1 ns)
    of it (plateau_times_s recomputes them and may differ in the last bit), not one 1 µs
    away: a knot moved by 0.3 ns is kept to the bit, one moved by 1 µs is not used."""
    base = schedule([6, 3], [0, 0])
    t = base.t_s.copy()
    t[1] += 3e-10  # plateau 0's start
    t[2] += 1e-6  # plateau 0's end
    layout = plateau_layout(dataclasses.replace(base, t_s=readonly(t)), 1, None)
    assert layout.start_s[0] == t[1]
    assert layout.end_s[0] == base.plateau_times_s[0, 1] == 7.0


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(0.05, 300.0), st.booleans()), min_size=1, max_size=6),
       st.floats(0.1, 1.5), st.one_of(st.none(), st.floats(0.5, 20.0)),
       st.sampled_from(["insert", "centred"]))
def test_every_layout_covers_the_held_times_joined_by_ramps(plateaus, ramp_s, max_plateau_s, mode):
    """Any schedule (a new leg where the flag says), ramp, maximum and mode: the parts are
    joined by ramps (start[p + 1] = end[p] + ramp_s), each plateau's parts run in order from
    its held start to its held end, exactly the schedule's knots, a split part is held at least
    MIN_SPLIT_HELD_S, each part keeps its plateau's value and leg, and a leg has at least
    its own plateaus and at most MAX_LEG_PLATEAUS unless its own are more."""
    durations = [d + (ramp_s if mode == "centred" else 0.0) for d, _ in plateaus]
    legs = np.cumsum([int(new) for _, new in plateaus]) - int(plateaus[0][1])
    s = schedule(durations, legs, ramp_s, mode)
    layout = plateau_layout(s, int(legs[-1]) + 1, max_plateau_s)
    tol = 1e-9 * SECOND
    np.testing.assert_allclose(layout.start_s[1:] - layout.end_s[:-1], ramp_s, rtol=0, atol=tol)
    assert np.all(np.diff(layout.source) >= 0)
    for p in range(len(durations)):
        mine = np.flatnonzero(layout.source == p)
        assert mine.size >= 1
        assert layout.start_s[mine[0]] == s.t_s[1 + 2 * p]
        assert layout.end_s[mine[-1]] == s.t_s[2 + 2 * p]
        if mine.size > 1:
            assert np.all(held_s(layout)[mine] >= MIN_SPLIT_HELD_S - tol)
    assert np.array_equal(layout.value, wrenches(len(durations))[:, layout.source])
    assert np.array_equal(layout.leg, legs[layout.source])
    for leg in np.unique(legs):
        own, count = int(np.sum(legs == leg)), int(np.sum(layout.leg == leg))
        assert own <= count <= max(own, MAX_LEG_PLATEAUS)


# --- split_plateau, doubled -----------------------------------------------------------------


def _three_legs() -> PlateauLayout:
    """Insert, ramps of 1 s: leg 0 held [1, 7] and [8, 11], leg 1 [12, 13.5] and [14.5, 16]
    (its single 4 s plateau split in two)."""
    return plateau_layout(schedule([6, 3, 4], [0, 0, 1]), 2, None)


@pytest.mark.parametrize("leg, last, k, halves", [
    (0, False, 0, [(1, 3.5), (4.5, 7)]),  # the longest (6 s): halves of 2.5 s
    (0, True, 1, [(8, 9), (10, 11)]),  # the last (3 s): halves of 1 s
    (1, False, 2, [(12, 12.25), (13.25, 13.5)]),  # equal (1.5 s): the first of them
])
def test_split_plateau_splits_the_legs_longest_or_last_plateau_in_two(leg, last, k, halves):
    """The chosen plateau k becomes two halves joined by a ramp, held (h − 1) / 2 each; the
    plateaus before and after are unchanged, both halves keep k's value, leg and source."""
    layout = _three_legs()
    split, first = split_plateau(layout, leg, last=last)
    assert first == k
    np.testing.assert_allclose(np.stack([split.start_s[k:k + 2], split.end_s[k:k + 2]], axis=1),
                               halves, rtol=0, atol=T_TOL)
    others = np.r_[0:k, k + 1:4]
    shifted = np.r_[0:k, k + 2:5]
    assert np.array_equal(split.start_s[shifted], layout.start_s[others])
    assert np.array_equal(split.end_s[shifted], layout.end_s[others])
    assert np.array_equal(split.value, layout.value[:, np.r_[0:k + 1, k:4]])
    assert np.array_equal(split.leg, layout.leg[np.r_[0:k + 1, k:4]])
    assert np.array_equal(split.source, layout.source[np.r_[0:k + 1, k:4]])
    assert split.ramp_s == 1.0


@pytest.mark.parametrize("end_s, splits", [(1.09, False), (1.11, True)])
def test_split_plateau_refuses_a_plateau_whose_halves_would_be_too_short(end_s, splits):
    """Held 1.09 s with a ramp of 1 s: halves of 0.045 s < MIN_SPLIT_HELD_S, None; held
    1.11 s: halves of 0.055 s."""
    layout = PlateauLayout(start_s=np.array([0.0]), end_s=np.array([end_s]),
                           value=wrenches(1), leg=np.array([0]), source=np.array([0]), ramp_s=1.0)
    result = split_plateau(layout, 0)
    assert (result is not None) is splits
    if splits:
        np.testing.assert_allclose(held_s(result[0]), [0.055, 0.055], rtol=0, atol=T_TOL)


@pytest.mark.parametrize("k, columns", [(0, [0, 0, 1, 2]), (1, [0, 1, 1, 2]), (2, [0, 1, 2, 2])])
def test_doubled_repeats_column_k(k, columns):
    values = wrenches(3)
    assert np.array_equal(doubled(values, k), values[:, columns])


# --- ramp_knots, layout_schedule ------------------------------------------------------------


def test_ramp_knots_ramp_from_the_entry_into_each_plateau_a_zero_hold_being_one_knot():
    """From ``entry`` at t0 = 1 s into plateaus held [2, 4] and [5, 5]: knots at 0, 1, 3 s
    after t0 with values entry, a, a, then one knot of b at 4 s (held for no time)."""
    values = wrenches(2)
    entry = -np.ones(6)
    t, w = ramp_knots(np.array([2.0, 5.0]), np.array([4.0, 5.0]), values, entry, 1.0)
    assert t.tolist() == [0.0, 1.0, 3.0, 4.0]
    assert np.array_equal(w, np.stack([entry, values[:, 0], values[:, 0], values[:, 1]], axis=1))


def _surge_then_yaw_schedule(mode: str) -> tuple[Schedule, int]:
    m = mission([{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 8},
                 {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 8}],
                discretise={"ramp_mode": mode})
    plan = plan_mission(mission_record(m))
    return discretise(vehicle_model(m), plan, m.discretise.ramp_s, mode), len(plan.legs)


@pytest.mark.parametrize("mode", ["insert", "centred"])
def test_the_schedule_of_an_unsplit_layout_is_the_discretised_one(mode):
    """A surge then a yaw, two Eq. 18 plateaus each, so nothing is split: the layout's
    schedule with the Eq. 18 values has discretise's knots, values and plateaus (their plan
    intervals, values and legs), ramp and mode."""
    s, n_legs = _surge_then_yaw_schedule(mode)
    layout = plateau_layout(s, n_legs, None)
    assert layout.source.tolist() == [0, 1, 2, 3]
    back = layout_schedule(layout, layout.value, mode)
    np.testing.assert_allclose(back.t_s, s.t_s, rtol=0, atol=T_TOL)
    np.testing.assert_allclose(back.wrench, s.wrench, rtol=0, atol=1e-12 * NEWTON)
    for mine, theirs in zip(back.plateaus, s.plateaus, strict=True):
        assert mine.t0_s == pytest.approx(theirs.t0_s, abs=T_TOL)
        assert mine.t1_s == pytest.approx(theirs.t1_s, abs=T_TOL)
        assert np.array_equal(mine.wrench, theirs.wrench) and mine.leg_index == theirs.leg_index
    assert (back.ramp_s, back.mode) == (s.ramp_s, mode)


@pytest.mark.parametrize("mode", ["insert", "centred"])
def test_a_layouts_schedule_holds_its_values_where_the_layout_says(mode):
    """Split parts (at most 2 s) given new values: the schedule's plateau_times_s are the
    layout's held intervals, it holds each value over its part (the middle of each) and
    ramps from zero at 0 and to zero one ramp after the last part; its plateaus' values are
    read-only."""
    layout = plateau_layout(schedule([10, 3, 4], [0, 0, 1], mode=mode), 2, 2.0)
    values = -wrenches(layout.source.size)
    back = layout_schedule(layout, values, mode)
    np.testing.assert_allclose(back.plateau_times_s, np.stack([layout.start_s, layout.end_s], 1),
                               rtol=0, atol=T_TOL)
    mid = 0.5 * (layout.start_s + layout.end_s)
    np.testing.assert_allclose(back.at(mid), values, rtol=0, atol=1e-12 * NEWTON)
    assert back.t_s[0] == 0.0 and not back.wrench[:, [0, -1]].any()
    assert back.t_s[-1] == layout.end_s[-1] + 1.0
    assert [p.leg_index for p in back.plateaus] == layout.leg.tolist()
    assert not back.plateaus[0].wrench.flags.writeable


# --- gram_factor, restricted ----------------------------------------------------------------


def trapezoid_gram(held: np.ndarray, ramp_s: float) -> np.ndarray:
    """Oracle: ∫ φ_i φ_j dt of the plateaus' trapezoids (0 to 1 over the ramp before a
    plateau, 1 while held, 1 to 0 over the ramp after; neighbours share a ramp), by
    Simpson's rule on each piece between knots, exact for the products of linear pieces."""
    starts = ramp_s + np.concatenate([[0.0], np.cumsum(held + ramp_s)[:-1]])
    knots = np.unique(np.concatenate([starts - ramp_s, starts, starts + held,
                                      starts + held + ramp_s]))

    def phi(i, t):
        return np.interp(t, [starts[i] - ramp_s, starts[i], starts[i] + held[i],
                             starts[i] + held[i] + ramp_s], [0.0, 1.0, 1.0, 0.0])

    a, b = knots[:-1], knots[1:]
    m = 0.5 * (a + b)
    n = held.size
    g = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            g[i, j] = np.sum((b - a) / 6.0 * (phi(i, a) * phi(j, a) + 4.0 * phi(i, m) * phi(j, m)
                                              + phi(i, b) * phi(j, b)))
    return g


def test_the_gram_factor_is_the_cholesky_factor_of_the_trapezoids_gram_matrix():
    """Held 2, 3.5 and 1.5 s with ramps of 0.9 s: L lower triangular, positive diagonal,
    L Lᵀ the Gram matrix of the trapezoids (held + 2 ramp / 3 on the diagonal, ramp / 6
    between neighbours, 0 beyond), in s."""
    held = np.array([2.0, 3.5, 1.5])
    factor = gram_factor(held, 0.9)
    assert np.array_equal(factor, np.tril(factor)) and np.all(np.diag(factor) > 0)
    np.testing.assert_allclose(factor @ factor.T, trapezoid_gram(held, 0.9), rtol=0,
                               atol=1e-12 * SECOND)


def test_a_plateau_held_longer_than_long_s_weighs_the_square_of_its_ratio_more():
    """long_s = 2.5 s: the 3.5 s plateau's diagonal term is (3.5 / 2.5)² = 1.96 times its
    plain one, the others (held less than 2.5 s) and the neighbours' terms unchanged."""
    held = np.array([2.0, 3.5, 1.5])
    plain = trapezoid_gram(held, 0.9)
    expected = plain.copy()
    expected[1, 1] *= 1.96
    factor = gram_factor(held, 0.9, long_s=2.5)
    np.testing.assert_allclose(factor @ factor.T, expected, rtol=0, atol=1e-12 * SECOND)


def test_restricted_applies_the_projector_to_each_plateaus_six_columns():
    """Oracle: column block p of J (I_P ⊗ Π) is J's block p times Π (an oblique projector
    here, B (Cᵀ B)⁻¹ Cᵀ, so that Π and Πᵀ differ); without a projector, a float copy of J
    that does not share its memory."""
    rng = np.random.default_rng(3)
    jacobian = rng.normal(size=(12, 18))
    basis, dual = rng.normal(size=(6, 2)), rng.normal(size=(6, 2))
    projector = basis @ np.linalg.solve(dual.T @ basis, dual.T)
    np.testing.assert_allclose(projector @ projector, projector, rtol=0, atol=1e-12)
    out = restricted(jacobian, projector)
    for p in range(3):
        block = slice(6 * p, 6 * p + 6)
        np.testing.assert_allclose(out[:, block], jacobian[:, block] @ projector, rtol=0,
                                   atol=1e-12)
    copy = restricted(jacobian, None)
    assert np.array_equal(copy, jacobian) and not np.shares_memory(copy, jacobian)
    counts = np.arange(12 * 18).reshape(12, 18)
    assert restricted(counts, None).dtype == float


def test_a_leg_over_the_plateau_limit_by_its_own_short_plateaus_is_not_split():
    """A leg with more than MAX_LEG_PLATEAUS Eq. 18 plateaus of its own, none long enough to
    split (a parallel leg of one sequence of 100 short translates, found by a review): the
    share of the room was 0 / 0, a negative part count, and ``split_held`` an internal error
    (exit 3). Nothing is split; the cost check then refuses the leg if it is over the limit
    (exit 2), and fits it if not."""
    from odinc.compiler.shooting.layout import MAX_LEG_PLATEAUS, _split_counts

    n = MAX_LEG_PLATEAUS + 50
    starts = np.arange(n) * 1.4
    times = np.stack([starts, starts + 0.5], axis=1)  # each held 0.5 s: under 2 s, no split
    counts = _split_counts(times, [0] * n, 2.0, 0.9)
    assert counts.tolist() == [1] * n
