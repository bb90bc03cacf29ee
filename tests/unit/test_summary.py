"""odinc.compiler.thrusts.summary: the thrust summary reduced block by block (odinc check's
bounded-memory path, issue #12) against the summary of the whole thrust schedule.

The blocks' sample times are the whole schedule's bit for bit; the thrusts of a block may
differ from the whole array's by rounding (another BLAS kernel for a one-column block), so
peaks, margins and requested thrusts are compared to 1e-12 relative, and the energy (the
same terms summed in another order) too. Blocks of 1, 2 and 5 samples put boundaries
everywhere: knots at a block's start, empty blocks, the trapezoid across each boundary.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import PAPER, ROOT, compiled_shipped, mission

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.thrusts.summary import summary_of, thrust_summary
from odinc.mission.load import load_mission

#: The module reads the full survey's shooting fit: it is computed beside the tests
#: (tests/conftest.py, lane_fit).
pytestmark = pytest.mark.shipped_fits

REL = 1e-12


def _random_mission(seed: int, **top):
    """A few translations and rotations of random size and duration (some saturate)."""
    rng = np.random.default_rng(seed)
    legs = []
    for _ in range(int(rng.integers(2, 5))):
        if rng.random() < 0.5:
            legs.append({"kind": "translate", "delta_m": rng.uniform(-3, 3, 3).round(2).tolist(),
                         "duration_s": round(float(rng.uniform(2.0, 6.0)), 1)})
        else:
            legs.append({"kind": "rotate", "axis": [0, 0, 1],
                         "angle_deg": round(float(rng.uniform(-120, 120)), 1),
                         "duration_s": round(float(rng.uniform(2.0, 5.0)), 1)})
    return mission(legs, **top)


SURGE = [{"kind": "translate", "delta_m": [5, 0, 0], "duration_s": 3},
         {"kind": "rotate", "axis": [0, 0, 1], "angle_deg": 90, "duration_s": 2}]
CASES = {
    "example1": load_mission(PAPER / "example1-surge.yaml").mission,
    "random": _random_mission(7),
    "random-rate": _random_mission(11, discretise={"sample_rate_hz": 7.3}),
    "saturating": mission(SURGE),
    "saturating-bounded": mission(SURGE, thrusters={"preset": "odin8", "allocation": "bounded"}),
    "failed": mission(SURGE, thrusters={"preset": "odin8", "failed": ["V2"]}),
    "failed-bounded": mission([{"kind": "translate", "delta_m": [4, 0, 0], "duration_s": 3}],
                              thrusters={"preset": "odin8", "failed": ["V2", "H3"],
                                         "allocation": "bounded"}),
}


def _assert_same(blocked, whole):
    assert blocked.names == whole.names and blocked.method == whole.method
    assert (blocked.sample_count, blocked.knot_count) == (whole.sample_count, whole.knot_count)
    a, b = blocked.saturation, whole.saturation
    assert a.thruster_name == b.thruster_name
    np.testing.assert_array_equal(a.thruster_index, b.thruster_index)
    np.testing.assert_array_equal(a.sample_index, b.sample_index)
    np.testing.assert_array_equal(blocked.saturation_t_s, whole.saturation_t_s)
    np.testing.assert_allclose(a.thrust_n, b.thrust_n, rtol=REL, atol=0)
    np.testing.assert_array_equal(a.thrust_min_n, b.thrust_min_n)
    assert blocked.saturated_sample_count == whole.saturated_sample_count
    for field in ("peak_thrust_n", "peak_voltage_v", "margin_v", "margin_fraction"):
        np.testing.assert_allclose(getattr(blocked.usage, field), getattr(whole.usage, field),
                                   rtol=REL, atol=1e-15, err_msg=field)
    np.testing.assert_allclose(blocked.energy_j, whole.energy_j, rtol=REL, atol=0)


def _compiled(name):
    return compile_mission(CASES[name], coverage=False)


@pytest.mark.parametrize("name", sorted(CASES))
def test_blocked_summary_equals_the_whole_schedules(name):
    c = _compiled(name)
    whole = summary_of(c.thrusts)
    if name.startswith(("saturating", "failed")):
        assert len(whole.saturation)  # the cases do exercise saturation
    rate = c.mission.discretise.sample_rate_hz
    # bounded solves each saturated sample again per run: fewer runs of it (the test's cost)
    for block in (1, 7) if "bounded" in name else (1, 5, 1 << 15):
        _assert_same(thrust_summary(c.layout, c.schedule, rate, c.mission.thrusters.allocation,
                                    block_samples=block), whole)


@pytest.mark.parametrize("path", sorted((ROOT / "missions").glob("*/*.yaml")), ids=lambda p: p.stem)
def test_blocked_summary_of_each_shipped_mission(path):
    """As their files say (the session's cached compiles); blocks of 257 samples, so that a
    few dozen boundaries fall anywhere in the schedule."""
    c = compiled_shipped(path)
    _assert_same(thrust_summary(c.layout, c.schedule, c.mission.discretise.sample_rate_hz,
                                c.mission.thrusters.allocation, block_samples=257),
                 c.thrust_summary)


def test_compile_without_samples_keeps_only_the_summary():
    m = CASES["saturating-bounded"]
    full, light = compile_mission(m, coverage=False), compile_mission(m, coverage=False, samples=False)
    assert light.thrusts is None and full.thrusts is not None
    _assert_same(light.thrust_summary, full.thrust_summary)
    # the summary of the full compile is the schedule's own figures
    assert full.thrust_summary.usage is full.thrusts.usage
    np.testing.assert_array_equal(full.thrust_summary.saturation_t_s,
                                  full.thrusts.t_s[full.thrusts.saturation.sample_index])


def test_the_summarys_counts_and_checked_arrays():
    """The saturated samples are the distinct samples of the entries (the schedule's own
    per-sample marks); the total energy is the thrusters' sum; the arrays are read-only and
    one per entry or thruster, checked as the record is made."""
    c = _compiled("saturating")
    s = c.thrust_summary
    assert 0 < s.saturated_sample_count == int(np.count_nonzero(c.thrusts.saturated)) < len(s.saturation)
    assert s.energy_total_j == pytest.approx(float(np.sum(c.thrusts.energy_j)), rel=REL)
    with pytest.raises(ValueError):
        s.energy_j[0] = 0.0
    with pytest.raises(ValueError, match=r"thrust summary: energy_j: expected shape \(8\), got \(3,\)"):
        replace(s, energy_j=np.zeros(3))
    with pytest.raises(ValueError, match=r"thrust summary: saturation_t_s: expected shape"):
        replace(s, saturation_t_s=s.saturation_t_s[1:])
    assert replace(s, names=list(s.names)).names == s.names  # a tuple again
