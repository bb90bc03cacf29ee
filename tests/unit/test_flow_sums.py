"""The flow sums of a batch of legs (odinc.compiler.plan.batch._flow_sums) in slices of their
samples: a parallel of thousands of sequential members over tens of thousands of samples
took 24 GB in one pass (issue #25's second attack: a fuzz mutant of aliased legs)."""

from __future__ import annotations

import numpy as np
from conftest import PAPER

from odinc.compiler.build import mission_record
from odinc.compiler.plan import batch as plan_batch
from odinc.compiler.plan.planner import plan_mission
from odinc.mission.load import load_mission


def _legs_and_times():
    plan = plan_mission(mission_record(load_mission(PAPER / "strategy3-concatenated.yaml").mission))
    rng = np.random.default_rng(5)
    sizes = (997, 0, 1503, 1, 250, 3)
    times = [np.sort(rng.uniform(lg.t0_s - 1.0, lg.t1_s + 1.0, sizes[k % len(sizes)]))
             for k, lg in enumerate(plan.legs)]
    return list(plan.legs), times


def test_flow_sums_in_slices_are_the_one_pass_sums_bit_for_bit(monkeypatch):
    """Each sample's sums depend on that sample alone (its time laws are elementwise), so
    summing the samples in slices of 37 (flow, sample) pairs, a leg's samples split across
    slices and slices spanning legs, gives every array of the single pass exactly; the
    parallel of Strategy Three (a heave beside a sequence of surges) has several flows."""
    legs, times = _legs_and_times()
    assert max(len(lg.flows) for lg in legs) > 1
    whole = plan_batch._flow_sums_pass(legs, times)
    monkeypatch.setattr(plan_batch, "FLOW_SAMPLES_PER_PASS", 37)
    sliced = plan_batch._flow_sums(legs, times)
    assert len(whole) == len(sliced) == 9
    for a, b in zip(whole, sliced):
        np.testing.assert_array_equal(a, b)


def test_a_long_parallel_is_summed_within_the_pass_budget(monkeypatch):
    """No pass is given more than FLOW_SAMPLES_PER_PASS (flow, sample) pairs, except a
    single sample of a leg with more flows than that (it cannot be split further)."""
    legs, times = _legs_and_times()
    seen = []
    one_pass = plan_batch._flow_sums_pass

    def counting(lgs, ts, cache=None):
        seen.append(sum(max(1, len(lg.flows)) * np.size(t) for lg, t in zip(lgs, ts)))
        return one_pass(lgs, ts, cache)

    monkeypatch.setattr(plan_batch, "_flow_sums_pass", counting)
    monkeypatch.setattr(plan_batch, "FLOW_SAMPLES_PER_PASS", 100)
    plan_batch._flow_sums(legs, times)
    assert len(seen) > 10 and max(seen) <= 100
