"""odinc.compiler.thrusts.schedule: the thrust schedule (spec 5), the upload schedule's
wrench at every knot and every 1/``sample_rate_hz`` allocated to the thrusters, with
voltages, saturation, usage (peaks, voltage margins) and the actuator-disk energy proxy.

Most cases are schedules made up here (knots and wrenches given, no planning) on odin8,
whose horizontal columns of T are (−sin a, cos a, 0, 0, 0, 0.4) at a = 45°, 135°, 225°,
315° (docs/thrusters.md): a pure surge force X is allocated by pinv as ζ_Hi = −X sin(a_i)/2,
|ζ_Hi| = X/(2√2), and the verticals idle. The provisional curve maps −40..0 N to
−5..−0.4 V and 0..55 N to 0.4..5 V. Tolerances are physical: 1 nN and 1 nV for closed
forms computed in floating point, times exactly (the samples are binary fractions).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import NEWTON, PAPER, SECOND, compiled_shipped, mission
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.schedule.plateaus import Schedule
from odinc.compiler.thrusts.allocation import allocate, saturation
from odinc.compiler.thrusts.schedule import (
    PROVISIONAL_DISK_DIAMETER_M,
    SEAWATER_DENSITY_KG_M3,
    actuator_disk_energy_j,
    actuator_disk_power_w,
    bounded_shortfall,
    merge_extremes,
    sample_blocks,
    sample_times,
    thrust_schedule,
    thruster_usage,
    trapezoid_terms_j,
    usage_extremes,
)
from odinc.model.thrusters import ThrusterCurve, ThrusterLayout, odin8_layout, voltages

VOLT = 1.0
JOULE = 1.0
TIME_TOL_S = 1e-9 * SECOND
#: The files' time resolution (6 decimals): a step that close to a knot is the knot.
CSV_TIME_TOL_S = 1e-6 * SECOND
ODIN8 = odin8_layout()
#: Ideal actuator-disk power of 1 N with the default disk and water, W: P(ζ) = K |ζ|^{3/2}.
K_POWER = 1.0 / math.sqrt(2.0 * SEAWATER_DENSITY_KG_M3 * math.pi
                          * PROVISIONAL_DISK_DIAMETER_M**2 / 4)

SURGE = [{"kind": "translate", "delta_m": [5, 0, 0], "duration_s": 3},
         {"kind": "rotate", "axis": [0, 0, 1], "angle_deg": 90, "duration_s": 2}]
#: Missions of tests/unit/test_summary.py's cases (``random-rate`` is its
#: ``_random_mission(11)``, the legs written out), compiled without coverage as there.
MISSIONS = {
    "random-rate": mission(
        [{"kind": "translate", "delta_m": [0.61, -2.83, -2.11], "duration_s": 5.7},
         {"kind": "translate", "delta_m": [-2.22, 2.69, 0.73], "duration_s": 3.5}],
        discretise={"sample_rate_hz": 7.3}),
    "failed": mission(SURGE, thrusters={"preset": "odin8", "failed": ["V2"]}),
}


def _compiled(name):
    if name == "example1":
        return compiled_shipped(PAPER / "example1-surge.yaml")
    return compile_mission(MISSIONS[name], coverage=False)


def made_up(t_s, wrench) -> Schedule:
    """A schedule of the given knots (K,) and wrenches (6, K), no plateaus behind it."""
    return Schedule(np.asarray(t_s, dtype=float), np.asarray(wrench, dtype=float), (), 1.0,
                    "insert")


def surge_schedule(x_n: float) -> Schedule:
    """Surge force 0 → X over [0, 1] s, X held to 3 s, back to 0 at 4 s."""
    wrench = np.zeros((6, 4))
    wrench[0] = [0.0, x_n, x_n, 0.0]
    return made_up([0.0, 1.0, 3.0, 4.0], wrench)


# --------------------------------------------------------------------------------------
# sample times and blocks
# --------------------------------------------------------------------------------------


def test_sample_times_are_the_knots_and_every_step_of_a_made_up_schedule():
    """Knots 0, 0.25, 1, 1.3 s at 4 Hz: the steps are k/4 s for k = 0 … ⌊1.3·4⌋ = 5; those at
    0, 0.25 and 1 s are knots (one row each), 0.5, 0.75 and 1.25 s are samples, and 1.3 s
    is a knot off the grid."""
    t, is_knot = sample_times(made_up([0.0, 0.25, 1.0, 1.3], np.zeros((6, 4))), 4.0)
    assert t.tolist() == [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.3]
    assert is_knot.tolist() == [True, True, False, False, True, False, True]


def test_a_step_within_a_microsecond_of_a_knot_is_the_knot():
    """The files print times to 6 decimals. At 10 Hz a knot 0.3 µs after the 0.5 s step
    stands for it (its own time, one row): both printed as 0.500000, two rows with one time
    (found by an attack, at 25.9 s). A knot 2 µs after the 0.7 s step does not, both rows
    stay, and they print apart (0.700000, 0.700002)."""
    knots = [0.0, 0.5 + 3e-7, 0.7 + 2e-6, 1.0]
    t, is_knot = sample_times(made_up(knots, np.zeros((6, 4))), 10.0)
    expected = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5 + 3e-7, 0.6, 0.7, 0.7 + 2e-6, 0.8, 0.9, 1.0]
    assert t.tolist() == expected
    assert t[is_knot].tolist() == knots
    printed = [f"{v:.6f}" for v in t]
    assert len(set(printed)) == len(printed)


@settings(max_examples=30, deadline=None)
@given(gaps=st.lists(st.floats(0.01, 3.0), min_size=1, max_size=6),
       rate=st.sampled_from([1.0, 3.0, 7.3, 10.0]))
def test_sample_times_property_every_knot_and_every_step_once(gaps, rate):
    """Random knots: the times increase strictly and print apart at 6 decimals, the knots
    are among them exactly, every other time is a step k/rate (the same quotient), and every
    step is one of the times to 1 µs (a knot that close stands for it)."""
    knots = np.concatenate([[0.0], np.cumsum(gaps)])
    t, is_knot = sample_times(made_up(knots, np.zeros((6, knots.size))), rate)
    assert np.all(np.diff(t) > 0.0)
    np.testing.assert_array_equal(t[is_knot], knots)
    steps = np.arange(math.floor(knots[-1] * rate + 1e-9) + 1) / rate
    assert np.all(np.isin(t[~is_knot], steps))
    assert np.all(np.min(np.abs(t[:, None] - steps[None, :]), axis=0) <= CSV_TIME_TOL_S)
    assert len({f"{v:.6f}" for v in t}) == t.size


@pytest.mark.parametrize("rate", [10.0, 3.0, 7.3])
def test_samples_are_the_knots_and_every_step(rate):
    c = compiled_shipped(PAPER / "strategy3-concatenated.yaml")
    t, is_knot = sample_times(c.schedule, rate)
    assert np.all(np.diff(t) > TIME_TOL_S)
    assert np.array_equal(t[is_knot], c.schedule.t_s)
    steps = np.arange(0, math.floor(c.schedule.duration_s * rate + 1e-9) + 1) / rate
    # each step is a sample, or within 1 µs of a knot (then the knot stands for it)
    nearest = np.min(np.abs(t[:, None] - steps[None, :]), axis=0)
    assert np.all(nearest <= CSV_TIME_TOL_S)
    assert np.sum(~is_knot) <= steps.size and t[0] == 0.0 and t[-1] == c.schedule.duration_s


def test_sample_blocks_of_a_made_up_schedule():
    """Knots 0, 0.25, 1, 1.3 s at 4 Hz, 6 steps in blocks of 2: block 0 (steps 0, 0.25 s)
    is the two knots; block 1 the steps 0.5, 0.75 s (the knot at 1 s is the next block's
    first step); block 2 the knot 1 s, the step 1.25 s and the last knot 1.3 s. Each
    block starts where the rows before it end."""
    blocks = list(sample_blocks(made_up([0.0, 0.25, 1.0, 1.3], np.zeros((6, 4))), 4.0, 2))
    assert [(start, t.tolist(), k.tolist()) for start, t, k in blocks] == [
        (0, [0.0, 0.25], [True, True]),
        (2, [0.5, 0.75], [False, False]),
        (4, [1.0, 1.25, 1.3], [True, False, True]),
    ]


def test_a_block_may_be_empty():
    """Knots 0, 1 − 0.5 ns, 2 s at 1 Hz in blocks of one step: the knot just before 1 s
    belongs to block 0 (it is before block 1's first step) and stands for the step 1 s,
    so block 1 has no row; block 2 is the last knot, its step dropped."""
    knots = [0.0, 1.0 - 5e-10, 2.0]
    blocks = list(sample_blocks(made_up(knots, np.zeros((6, 3))), 1.0, 1))
    assert [(start, t.tolist(), k.tolist()) for start, t, k in blocks] == [
        (0, [0.0, 1.0 - 5e-10], [True, True]),
        (2, [], []),
        (2, [2.0], [True]),
    ]


@pytest.mark.parametrize("name", ["example1", "random-rate", "failed"])
def test_sample_blocks_are_sample_times_cut_in_pieces(name):
    c = _compiled(name)
    rate = c.mission.discretise.sample_rate_hz
    t, is_knot = sample_times(c.schedule, rate)
    for block in (1, 2, 3, 10, 10_000):
        pieces = list(sample_blocks(c.schedule, rate, block))
        assert [p[0] for p in pieces] == list(np.cumsum([0] + [p[1].size for p in pieces])[:-1])
        np.testing.assert_array_equal(np.concatenate([p[1] for p in pieces]), t)
        np.testing.assert_array_equal(np.concatenate([p[2] for p in pieces]), is_knot)
    with pytest.raises(ValueError, match="block_samples"):
        next(sample_blocks(c.schedule, rate, 0))


# --------------------------------------------------------------------------------------
# the thrust schedule
# --------------------------------------------------------------------------------------


def test_thrust_schedule_of_a_surge_by_hand():
    """X = 40√2 N held 1–3 s, ramps of 1 s, 2 Hz: rows at 0, 0.5, …, 4 s (the knots 0, 1, 3,
    4 s among them); H1, H2 at −X/(2√2) = −20 N, H3, H4 at +20 N on the plateau, 10 N mid-ramp.
    Voltages: −0.4 − 4.6·20/40 = −2.7 V and 0.4 + 4.6·20/55 V. Energy, the trapezoid of
    P = K|ζ|^{3/2} with 0.5 s steps: 0.25·Σ (P_k + P_k+1) = 0.5·ΣP = 0.5 (2 P(10) + 5 P(20))
    per horizontal. Margins: H1 2.3 V (fraction 2.3/5), H3 5 − 0.4 − 4.6·20/55 V."""
    th = thrust_schedule(ODIN8, surge_schedule(40.0 * math.sqrt(2.0)), 2.0)
    assert th.names == ODIN8.names and th.method == "pinv"
    assert th.t_s.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
    assert th.is_knot.tolist() == [True, False, True, False, False, False, True, False, True]
    profile = np.array([0.0, 10.0, 20.0, 20.0, 20.0, 20.0, 20.0, 10.0, 0.0])
    np.testing.assert_allclose(th.wrench[0], profile * 2 * math.sqrt(2.0), atol=1e-9 * NEWTON)
    np.testing.assert_array_equal(th.wrench[1:], 0.0)
    np.testing.assert_allclose(th.thrust_n[:4], [-profile, -profile, profile, profile],
                               atol=1e-9 * NEWTON)
    np.testing.assert_allclose(th.thrust_n[4:], 0.0, atol=1e-9 * NEWTON)
    forward = 0.4 + 4.6 * 20.0 / 55.0
    np.testing.assert_allclose(th.voltage_v[[0, 2], 4], [-2.7, forward], atol=1e-9 * VOLT)
    assert len(th.saturation) == 0 and not th.saturated.any()
    per_h = K_POWER * 0.5 * (2 * 10.0**1.5 + 5 * 20.0**1.5)
    np.testing.assert_allclose(th.energy_j, [per_h] * 4 + [0.0] * 4, rtol=1e-12, atol=1e-9 * JOULE)
    assert th.energy_total_j == pytest.approx(4 * per_h, rel=1e-12)
    u = th.usage
    np.testing.assert_allclose(u.peak_thrust_n, [20.0] * 4 + [0.0] * 4, atol=1e-9 * NEWTON)
    np.testing.assert_allclose(u.peak_voltage_v, [-2.7, -2.7, forward, forward, 0, 0, 0, 0],
                               atol=1e-9 * VOLT)
    np.testing.assert_allclose(u.margin_v, [2.3, 2.3, 5 - forward, 5 - forward, 5, 5, 5, 5],
                               atol=1e-9 * VOLT)
    np.testing.assert_allclose(u.margin_fraction, [0.46, 0.46, (5 - forward) / 5, (5 - forward) / 5,
                                                   1, 1, 1, 1], atol=1e-12)


@pytest.mark.parametrize("method", ["pinv", "bounded"])
def test_a_surge_beyond_the_reverse_range_saturates_on_the_plateau(method):
    """X = 100√2 N asks H1, H2 for −50 N on the plateau (beyond −40 N), and no thrusts within
    the ranges give it (Σζ_H = 0 for the yaw, so X ≤ 2 sin 45°·80 N = 113 N); mid-ramp 25 N
    is within. Both methods report H1, H2 at −50 N requested at 1, 1.5, …, 3 s, and nothing
    else; bounded keeps every thrust within its range, pinv commands the −5 V end."""
    th = thrust_schedule(ODIN8, surge_schedule(100.0 * math.sqrt(2.0)), 2.0, method)
    assert th.method == method
    rep = th.saturation
    np.testing.assert_array_equal(th.t_s[th.saturated], [1.0, 1.5, 2.0, 2.5, 3.0])
    assert rep.thruster_name == ("H1", "H2") * 5
    np.testing.assert_array_equal(rep.sample_index, np.repeat(np.arange(2, 7), 2))
    np.testing.assert_allclose(rep.thrust_n, -50.0, atol=1e-9 * NEWTON)
    np.testing.assert_array_equal(rep.thrust_min_n, -40.0)
    if method == "bounded":
        assert np.all(th.thrust_n >= -40.0) and np.all(th.thrust_n <= 55.0)
    else:
        np.testing.assert_array_equal(th.voltage_v[:2, 2:7], -5.0)
        np.testing.assert_array_equal(th.usage.margin_v[:2], 0.0)


def test_the_records_arrays_are_read_only_and_checked():
    th = thrust_schedule(ODIN8, surge_schedule(10.0), 1.0)
    for arr in (th.t_s, th.is_knot, th.wrench, th.thrust_n, th.voltage_v, th.energy_j):
        with pytest.raises(ValueError):
            arr.flat[0] = 1
    with pytest.raises(ValueError,
                       match=r"thrust schedule: energy_j: expected shape \(8\), got \(3,\)"):
        replace(th, energy_j=np.zeros(3))
    with pytest.raises(ValueError, match=r"thrust schedule: thrust_n: expected shape \(8, 5\)"):
        replace(th, thrust_n=th.thrust_n[:, 1:])
    assert replace(th, names=list(th.names)).names == th.names  # a tuple again


def test_full_schedule_energy_and_usage_are_the_whole_array_formulas():
    """thrust_schedule's energy and usage, now reduced thruster by thruster, against the
    formulas on the whole (n, S) arrays."""
    c = _compiled("failed")
    th = c.thrusts
    power = np.abs(th.thrust_n) ** 1.5 / np.sqrt(2.0 * 1025.0 * np.pi * 0.1**2 / 4.0)
    expected = np.sum(0.5 * (power[:, 1:] + power[:, :-1]) * np.diff(th.t_s), axis=1)
    np.testing.assert_allclose(th.energy_j, expected, rtol=1e-12)
    np.testing.assert_array_equal(th.usage.peak_thrust_n, np.max(np.abs(th.thrust_n), axis=1))
    idle = np.array([float(curve.voltage_from_thrust(0.0)) for curve in c.layout.curves])
    far = np.argmax(np.abs(th.voltage_v - idle[:, None]), axis=1)
    np.testing.assert_array_equal(th.usage.peak_voltage_v,
                                  th.voltage_v[np.arange(th.voltage_v.shape[0]), far])


# --------------------------------------------------------------------------------------
# bounded shortfall
# --------------------------------------------------------------------------------------


def _shortfall_directly(layout, wrench, thrust):
    """(sample, thruster, requested N) of every sample whose thrusts miss its wrench by
    more than 1 µN (µN·m), with numpy's pseudo-inverse of T applied to it, per thruster
    outside its range."""
    t, pinv = layout.thrust_matrix, np.linalg.pinv(layout.thrust_matrix)
    entries = []
    for k in range(wrench.shape[1]):
        if np.max(np.abs(t @ thrust[:, k] - wrench[:, k])) > 1e-6:
            request = pinv @ wrench[:, k]
            entries += [(k, i, request[i]) for i in range(layout.count)
                        if not layout.thrust_min_n[i] <= request[i] <= layout.thrust_max_n[i]]
    return entries


@pytest.mark.parametrize("thrusts", ["bounded", "zero"])
def test_bounded_shortfall_against_a_direct_computation(thrusts):
    """Twelve random wrenches from 5 N to 200 N (the first zero): the samples the bounded
    thrusts miss, or all but the first for zero thrusts (some of them then realisable
    within the ranges: no entry), each with the requested thrusts outside a range."""
    rng = np.random.default_rng(5)
    wrench = rng.normal(size=(6, 12)) * np.geomspace(5.0, 200.0, 12)
    wrench[:, 0] = 0.0
    thrust = allocate(ODIN8, wrench, "bounded") if thrusts == "bounded" else np.zeros((8, 12))
    rep = bounded_shortfall(ODIN8, wrench, thrust)
    expected = _shortfall_directly(ODIN8, wrench, thrust)
    assert 0 < len({k for k, _, _ in expected}) < 11
    pairs = list(zip(rep.sample_index.tolist(), rep.thruster_index.tolist()))
    assert pairs == [e[:2] for e in expected]
    assert rep.thruster_name == tuple(ODIN8.names[i] for _, i, _ in expected)
    np.testing.assert_allclose(rep.thrust_n, [e[2] for e in expected], atol=1e-9 * NEWTON)
    np.testing.assert_array_equal(rep.thrust_min_n, ODIN8.thrust_min_n[rep.thruster_index])
    np.testing.assert_array_equal(rep.thrust_max_n, ODIN8.thrust_max_n[rep.thruster_index])


def test_bounded_shortfall_counts_misses_over_a_micronewton():
    """Thrusts that give their wrench to 1 µN have no shortfall, even outside the ranges
    (that is the pinv report's business); 2 µN of surge missed is one. H1 at −100 N alone
    is, least-norm, the null-space vector (1, −1, 1, −1)·25 N away: (−75, −25, 25, −25) N,
    of which H1 is outside its range."""
    thrust = np.zeros((8, 3))
    thrust[0] = [-100.0, -100.0, 100.0]
    wrench = ODIN8.thrust_matrix @ thrust
    assert len(bounded_shortfall(ODIN8, wrench, thrust)) == 0
    assert len(saturation(ODIN8, thrust)) == 3
    wrench[0] += [0.5e-6, 2e-6, 0.0]
    rep = bounded_shortfall(ODIN8, wrench, thrust)
    assert rep.thruster_name == ("H1",) and rep.sample_index.tolist() == [1]
    assert rep.thrust_n[0] == pytest.approx(-75.0, abs=1e-5 * NEWTON)  # the 2 µN moves it by 0.7 µN


# --------------------------------------------------------------------------------------
# thruster usage
# --------------------------------------------------------------------------------------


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


def test_the_peak_voltage_is_signed_and_the_first_on_a_tie():
    """+55 N and −40 N command +5 V and −5 V, both 5 V from the idle 0 V: the peak voltage
    is the earlier one's, with its sign."""
    thrust = np.zeros((8, 2))
    thrust[0] = [55.0, -40.0]
    thrust[1] = [-40.0, 55.0]
    np.testing.assert_array_equal(thruster_usage(ODIN8, thrust).peak_voltage_v[:2], [5.0, -5.0])


def test_usage_with_an_off_centre_idle_voltage_and_a_forward_only_curve():
    """Margins and fractions are measured from the idle voltage v0 = V(0 N), per branch.
    A: −4..0.5 V gives −20..0 N, a dead band 0.5..1 V (v0 = 0.5 V), 1..6 V gives 0..50 N;
    25 N → 3.5 V: forward margin 6 − 3.5 = 2.5 V (fraction 2.5/5.5), reverse 0.5 + 4 =
    4.5 V (fraction 1). B: 0..5 V gives 0..50 N, no reverse branch (v0 = 0 V is its end);
    25 N → 2.5 V: margin 2.5 V, fraction 0.5."""
    a = ThrusterCurve(np.array([-4.0, 0.5, 1.0, 6.0]), np.array([-20.0, 0.0, 0.0, 50.0]))
    b = ThrusterCurve(np.array([0.0, 5.0]), np.array([0.0, 50.0]))
    layout = ThrusterLayout(names=("A", "B"), position_m=np.zeros((3, 2)),
                            direction=np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]), curves=(a, b))
    idle = thruster_usage(layout, np.zeros(2))
    np.testing.assert_allclose(idle.peak_voltage_v, [0.5, 0.0], atol=1e-12 * VOLT)
    np.testing.assert_allclose(idle.margin_v, [4.5, 5.0], atol=1e-12 * VOLT)
    np.testing.assert_allclose(idle.margin_fraction, [1.0, 1.0], atol=1e-12)
    usage = thruster_usage(layout, np.array([[0.0, 25.0], [25.0, 0.0]]))
    np.testing.assert_allclose(usage.peak_voltage_v, [3.5, 2.5], atol=1e-12 * VOLT)
    np.testing.assert_allclose(usage.margin_v, [2.5, 2.5], atol=1e-12 * VOLT)
    np.testing.assert_allclose(usage.margin_fraction, [2.5 / 5.5, 0.5], atol=1e-12)


def test_thruster_usage_takes_the_callers_voltages():
    """Given voltages are used as they are (not the thrusts' own): −5 V on H1 at 0 N gives
    it no margin; a single (n,) sample is a column."""
    volt = np.zeros((8, 1))
    volt[0] = -5.0
    usage = thruster_usage(ODIN8, np.zeros(8), volt)
    assert usage.peak_voltage_v[0] == -5.0 and usage.margin_v[0] == 0.0 and usage.margin_v[1] == 5.0


@settings(max_examples=25, deadline=None)
@given(data=st.data(), k=st.integers(2, 8))
def test_merged_extremes_are_those_of_the_joined_samples(data, k):
    """The extremes of two consecutive runs, merged, are those of all the samples, to the
    bit, ties (thrusts from a few values, ±5 V from the idle one) to the earlier sample."""
    values = st.sampled_from([-50.0, -40.0, -20.0, 0.0, 10.0, 55.0, 60.0])
    thrust = np.array(data.draw(st.lists(st.lists(values, min_size=k, max_size=k),
                                         min_size=8, max_size=8)))
    cut = data.draw(st.integers(1, k - 1))
    volt = voltages(ODIN8, thrust)
    whole = usage_extremes(ODIN8, thrust, volt)
    first = usage_extremes(ODIN8, thrust[:, :cut], volt[:, :cut])
    later = usage_extremes(ODIN8, thrust[:, cut:], volt[:, cut:])
    np.testing.assert_array_equal(merge_extremes(first, later), whole)
    assert merge_extremes(None, later) is later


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


def test_a_repeated_time_is_a_step_of_zero_length():
    """10 N for 1 s, then 20 N for 1 s, the jump at the repeated 1 s: E = P(10)·1 s +
    P(20)·1 s exactly (the trapezoid across the jump has no width)."""
    energy = actuator_disk_energy_j([0.0, 1.0, 1.0, 2.0], [[10.0, 10.0, 20.0, 20.0]])
    assert energy.shape == (1,)
    assert energy[0] == pytest.approx(K_POWER * (10.0**1.5 + 20.0**1.5), rel=1e-12)


def test_trapezoid_terms_and_the_power_left_alone():
    """Terms 0.5 (P_k + P_k+1) dt_k: (1 + 3)/2·1 s = 2 J and (3 + 5)/2·2 s = 8 J; neither
    the power nor the thrust handed in is changed (the in-place steps work on copies)."""
    power = np.array([1.0, 3.0, 5.0])
    assert trapezoid_terms_j(np.array([1.0, 2.0]), power).tolist() == [2.0, 8.0]
    assert power.tolist() == [1.0, 3.0, 5.0]
    thrust = np.array([-4.0, 9.0])
    np.testing.assert_allclose(actuator_disk_power_w(thrust), K_POWER * np.array([8.0, 27.0]),
                               rtol=1e-12)
    assert thrust.tolist() == [-4.0, 9.0]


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


def test_a_curve_with_flat_ends_has_no_margin_when_saturated():
    """A curve flat from 4 V to 5 V (30 N, then no more): a thruster saturated at 30 N is
    commanded 4 V, the least voltage giving its end thrust. Its margin was measured from 5 V
    and read 1 V while it was saturated (found by an attack); it is 0 V, and a thruster at
    15 N (2 V) has 2 V of margin, a fraction 0.5 of the 4 V branch."""
    flat = ThrusterCurve(np.array([-5.0, -4.0, 0.0, 4.0, 5.0]), np.array([-30.0, -30.0, 0.0, 30.0, 30.0]))
    layout = replace(odin8_layout(), curves=(flat,) * 8)
    thrust = np.zeros((8, 2))
    thrust[0] = (40.0, 15.0)  # H1 past its range (saturated), then half of it
    thrust[1] = (15.0, -15.0)
    usage = thruster_usage(layout, thrust)
    assert usage.margin_v[0] == 0.0 and usage.margin_fraction[0] == 0.0
    assert usage.margin_v[1] == pytest.approx(2.0, abs=1e-12)
    assert usage.margin_fraction[1] == pytest.approx(0.5, abs=1e-12)
    assert usage.margin_v[2] == pytest.approx(4.0, abs=1e-12)  # idle
