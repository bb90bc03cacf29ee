"""odinc.compiler.thrusts.schedule: the thrust schedule (spec 5), the upload schedule's
wrench at every knot and every 1/``sample_rate_hz`` allocated to the thrusters, with
voltages, saturation, usage (peaks, voltage margins) and the actuator-disk energy proxy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import PAPER, SECOND, compiled_shipped, mission

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.thrusts.schedule import (
    PROVISIONAL_DISK_DIAMETER_M,
    SEAWATER_DENSITY_KG_M3,
    actuator_disk_energy_j,
    actuator_disk_power_w,
    sample_blocks,
    sample_times,
    thruster_usage,
)
from odinc.model.thrusters import odin8_layout

JOULE = 1.0
TIME_TOL_S = 1e-9 * SECOND
ODIN8 = odin8_layout()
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


# --------------------------------------------------------------------------------------
# sample times and blocks
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("rate", [10.0, 3.0, 7.3])
def test_samples_are_the_knots_and_every_step(rate):
    c = compiled_shipped(PAPER / "strategy3-concatenated.yaml")
    t, is_knot = sample_times(c.schedule, rate)
    assert np.all(np.diff(t) > TIME_TOL_S)
    assert np.array_equal(t[is_knot], c.schedule.t_s)
    steps = np.arange(0, math.floor(c.schedule.duration_s * rate + 1e-9) + 1) / rate
    # each step is a sample, or within 1 ns of a knot (then the knot stands for it)
    nearest = np.min(np.abs(t[:, None] - steps[None, :]), axis=0)
    assert np.all(nearest <= TIME_TOL_S)
    assert np.sum(~is_knot) <= steps.size and t[0] == 0.0 and t[-1] == c.schedule.duration_s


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
