"""odinc.model.dynamics: the balance on floats for a few samples is the array path, bit for bit.

Oracle: the same functions with POINTWISE_SAMPLES = 0, which takes the array path for
every size (numpy's elementwise ufuncs, the code the pointwise path replaces).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.mission.presets import ODIN
from odinc.model import dynamics
from odinc.model.dynamics import (
    VehicleModel,
    hold_wrench,
    inverse_dynamics,
    passive_wrench,
    restoring_wrench,
)

_VALUES = st.one_of(st.floats(-1e3, 1e3, allow_nan=False), st.sampled_from([0.0, -0.0, 1e-300, -1e-300]),
                    st.sampled_from([np.inf, -np.inf]))


def _array_path(monkeypatch, fn, *args):
    monkeypatch.setattr(dynamics, "POINTWISE_SAMPLES", 0)
    try:
        return fn(*args)
    finally:
        monkeypatch.undo()


@settings(max_examples=200, deadline=None)
@given(st.integers(1, dynamics.POINTWISE_SAMPLES), st.data())
def test_pointwise_is_the_array_path_bit_for_bit(n, data):
    """Random attitudes (not only rotations: the balance is elementwise in d = R[2]),
    velocities and accelerations with signed zeros, tiny values and infinities; with and
    without a current."""
    model = VehicleModel(**ODIN)
    rot = np.array(data.draw(st.lists(_VALUES, min_size=9 * n, max_size=9 * n))).reshape(3, 3, n)
    vel = np.array(data.draw(st.lists(_VALUES, min_size=6 * n, max_size=6 * n))).reshape(6, n)
    acc = np.array(data.draw(st.lists(_VALUES, min_size=6 * n, max_size=6 * n))).reshape(6, n)
    flow = np.array(data.draw(st.lists(_VALUES, min_size=3 * n, max_size=3 * n))).reshape(3, n)
    mp = pytest.MonkeyPatch()
    with np.errstate(all="ignore"):
        for fn, args in ((restoring_wrench, (model, rot)), (hold_wrench, (model, rot)),
                         (passive_wrench, (model, rot, vel)), (passive_wrench, (model, rot, vel, flow)),
                         (inverse_dynamics, (model, rot, vel, acc))):
            got = fn(*args)
            want = _array_path(mp, fn, *args)
            assert got.shape == want.shape and got.dtype == want.dtype and got.flags.c_contiguous
            # NaNs (inf - inf) may differ in their sign bit only; every other bit agrees.
            same = (got.view(np.uint64) == want.view(np.uint64)) | (np.isnan(got) & np.isnan(want))
            assert same.all(), fn.__name__


def test_other_shapes_and_types_take_the_array_path(monkeypatch):
    """float32 stays float32, a current of more samples broadcasts, a rotation with a
    further axis keeps it, a batch of vehicles broadcasts: as the array path gives."""
    model = VehicleModel(**ODIN)
    rot = np.eye(3)[:, :, None]
    vel = np.full((6, 1), 0.3)
    cases = [(passive_wrench, (model, rot.astype(np.float32), vel.astype(np.float32))),
             (passive_wrench, (model, rot, vel, np.full((3, 5), 0.1))),
             (restoring_wrench, (model, np.eye(3)[:, :, None, None])),
             (passive_wrench, (VehicleModel(**{**ODIN, "mass_kg": np.array([100.0, 120.0])}), rot, vel))]
    for fn, args in cases:
        got = fn(*args)
        monkeypatch.setattr(dynamics, "POINTWISE_SAMPLES", 0)
        want = fn(*args)
        monkeypatch.undo()
        assert got.shape == want.shape and got.dtype == want.dtype
        assert got.tobytes() == want.tobytes()
