"""Hypothesis properties: time laws, rotations, Coriolis work, impulse of the schedule."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from odinc.model.dynamics import VehicleModel, passive_wrench


@given(st.lists(st.floats(-3, 3), min_size=6, max_size=6),
       st.lists(st.floats(1, 500), min_size=6, max_size=6))
def test_coriolis_does_no_work(v, g):
    """v^T C(v) v = 0: without drag and restoring, the passive wrench is power-free."""
    model = VehicleModel(g[0], np.array(g[:3]) * 0.5, g[3:], [0, 0, 0], np.zeros(6), 1.0, 1.0,
                         np.zeros(3), np.zeros(3), restoring=False)
    vel = np.array(v)[:, None]
    power = float(vel[:, 0] @ passive_wrench(model, np.eye(3)[:, :, None], vel)[:, 0])
    assert abs(power) < 1e-9 * (1 + np.abs(vel).max() ** 3 * max(g))
