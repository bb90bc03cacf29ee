"""The current as a moving frame (spec 2.1; Fossen 2011, Sec. 10.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import MM

from odinc.flight.montecarlo import batched_model
from odinc.integrate.controls import PiecewiseLinearControl
from odinc.integrate.kernel import simulate, simulate_batch
from odinc.mission.presets import ODIN
from odinc.model.dynamics import VehicleModel, hold_wrench

CURRENT = np.array([0.1, 0.1, 0.0])
DEG = math.pi / 180.0


def _unequal_odin() -> VehicleModel:
    return VehicleModel(**{**ODIN, "added_mass_kg": (90.0, 50.0, 70.0)})


def _hold(model: VehicleModel, seconds: float) -> PiecewiseLinearControl:
    sigma = hold_wrench(model, np.eye(3)[:, :, None])[:, 0]
    return PiecewiseLinearControl(np.array([0.0, seconds]), np.stack([sigma, sigma], axis=1))


@pytest.mark.parametrize("batch", [False, True])
def test_a_vehicle_at_rest_in_the_water_drifts_with_it_and_does_not_turn(batch):
    """ODIN with unequal added masses (90, 50, 70) kg, level at 2 m, holding its restoring
    wrench, starts at rest relative to a uniform current c = (0.1, 0.1, 0) m/s.

    In the water's frame nothing acts on it: ν_r = 0 and Ω = 0 make every hydrodynamic
    term vanish (drag, added-mass Coriolis, the Munk moment (M₁ − M₂) u_r v_r), the hold
    wrench cancels the restoring one, and the transport term −Ω × Rᵀc is zero with Ω. So
    the closed form is p(t) = p₀ + c t, R(t) = R₀: after 60 s it is 6 m east and 6 m north
    of its start, yaw 0. (With the inertial terms on ν over the ground, the Munk moment
    (M₁ − M₂) u v = 40 kg · 0.01 m²/s² ≠ 0 turns it by several degrees.)"""
    model, t_end = _unequal_odin(), 60.0
    p0, att0 = np.array([0.0, 0.0, 2.0]), np.zeros(3)
    v0 = np.concatenate([CURRENT, np.zeros(3)])  # level, yaw 0: Rᵀc = c
    times = np.linspace(0.0, t_end, 13)
    if batch:
        run = simulate_batch(batched_model(model, 3), _hold(model, t_end), t_end, p0, att0, times,
                             start_velocity=v0, current_earth_m_s=CURRENT)
        position, attitude = run.position_m[:, :, 1], run.attitude_rad[:, :, 1]
    else:
        one = simulate(model, _hold(model, t_end), t_end, p0, att0, times, start_velocity=v0,
                       current_earth_m_s=CURRENT)
        position, attitude = one.position_m, one.attitude_rad
    expected = p0[:, None] + CURRENT[:, None] * times
    assert np.max(np.abs(position - expected)) <= 1 * MM
    assert np.max(np.abs(attitude)) <= 0.01 * DEG
