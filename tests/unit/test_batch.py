"""odinc/compiler/plan/batch.py: the planned states of many legs in one vectorised pass, bit for
bit those of PlannedLeg.state one leg at a time; the poses chained by planning; the flow sums
in slices of their samples (a parallel of thousands of sequential members over tens of
thousands of samples took 24 GB in one pass: issue #25's second attack, a fuzz mutant of
aliased legs)."""

from __future__ import annotations

import functools

import numpy as np
from conftest import PAPER, ROOT, compiled_shipped, mission
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.compiler.build import mission_record
from odinc.compiler.legs import leg_at
from odinc.compiler.plan import batch as plan_batch
from odinc.compiler.plan.batch import end_offsets, legs_end_pose, legs_motion, legs_state
from odinc.compiler.plan.planner import plan_leg, plan_mission
from odinc.mission.load import load_mission

#: The paper's missions and the bulb survey: every leg kind (translate in both frames,
#: rotate, twist-like parallels, sequences, settle, hold; closed-form and integrated).
ALL_LEG_KINDS = [*sorted(PAPER.glob("*.yaml")),
                 ROOT / "missions" / "bulb" / "strategy3-concatenated.yaml"]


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


def test_batched_legs_give_each_leg_its_own_values_bit_for_bit():
    """Oracle: the per-leg functions (PlannedLeg.state, leg_control_and_hold, the
    single-leg drive roots and interval means) against the many-leg passes."""
    from odinc.compiler.schedule import plateaus as schedule
    from odinc.compiler.schedule.continuous import leg_control_and_hold, legs_control_and_hold

    for compiled in (compiled_shipped(path, "impulse") for path in ALL_LEG_KINDS):
        legs = list(compiled.plan.legs)
        rng = np.random.default_rng(len(legs))
        times = [np.sort(rng.uniform(leg.t0_s, leg.t1_s, int(rng.integers(1, 40)))) for leg in legs]
        for leg, t, got in zip(legs, times, legs_state(legs, times)):
            for a, b in zip(leg.state(t), got):
                assert np.array_equal(a, b), leg.label
        for leg, got in zip(legs, legs_end_pose(legs)):
            for a, b in zip(leg.end_pose(), got):
                assert np.array_equal(a, b), leg.label
        for leg, t, got in zip(legs, times, legs_control_and_hold(compiled.model, legs, times)):
            for a, b in zip(leg_control_and_hold(compiled.model, leg, t), got):
                assert np.array_equal(a, b), leg.label
        together = schedule.legs_breakpoints(compiled.model, legs)
        assert np.array_equal(np.concatenate(together), np.concatenate(
            [schedule.legs_breakpoints(compiled.model, [leg])[0] for leg in legs]))
        means = schedule.legs_interval_means(compiled.model, legs, together)
        for leg, bps, m in zip(legs, together, means):
            assert np.array_equal(m, schedule.legs_interval_means(compiled.model, [leg], [bps])[0])


#: Every way a leg is evaluated: closed-form translations in both frames (one pitched, so the
#: earth line's body velocity is R0ᵀ Δ), a hold (no flows) between them and a twist, a settle
#: (its target), a parallel whose yaw and earth line do not commute (integrated), a sequence.
MIXED = mission([
    {"kind": "settle", "attitude_deg": [0, 15, 20], "duration_s": 5},
    {"kind": "translate", "delta_m": [1.0, -0.5, 0.3], "frame": "earth", "duration_s": 9},
    {"kind": "hold", "duration_s": 3},
    {"kind": "twist", "linear_m": [1.0, 0.2, 0], "angular_deg": [0, 0, 40], "duration_s": 11,
     "profile": "quintic"},
    {"kind": "parallel", "legs": [
        {"kind": "rotate", "axis": "yaw", "angle_deg": 60, "duration_s": 6},
        {"kind": "translate", "delta_m": [2, 1, 0], "frame": "earth", "duration_s": 8}]},
    {"kind": "sequence", "legs": [
        {"kind": "translate", "delta_m": [0.5, 0, 0], "duration_s": 4},
        {"kind": "translate", "delta_m": [0, 0, -0.4], "duration_s": 4}]},
], start={"position_m": [0, 0, 4], "attitude_deg": [0, 0, 20]})


@functools.cache
def _mixed_plan():
    plan = plan_mission(mission_record(MIXED))
    kinds = [leg.kind for leg in plan.legs]
    assert kinds == ["settle", "translate", "hold", "twist", "parallel", "translate", "translate"]
    assert [leg.closed_form for leg in plan.legs] == [True, True, True, True, False, True, True]
    return plan


def test_the_motion_of_mixed_legs_is_their_states_bit_for_bit():
    """legs_motion lays out legs_state's attitude, velocity and acceleration side by side, with
    the legs' sample counts: for a batch that mixes integrated legs, legs at rest and
    closed-form ones (its general path), for the closed-form legs alone (its fast path), and
    with one sample per leg and an empty one."""
    legs = list(_mixed_plan().legs)
    rng = np.random.default_rng(3)
    closed = [leg for leg in legs if leg.closed_form and leg.flows]
    for batch, counts in ((legs, [5, 1, 0, 7, 3, 12, 2]), (closed, [4, 9, 1, 6, 2]),
                          (legs, [1] * len(legs))):
        times = [np.sort(rng.uniform(leg.t0_s, leg.t1_s, n)) for leg, n in zip(batch, counts)]
        rot, vel, acc, sizes = legs_motion(batch, times)
        assert sizes.tolist() == counts
        start = 0
        for leg, t, (r, _, v, a) in zip(batch, times, legs_state(batch, times)):
            cols = slice(start, start + t.size)
            start += t.size
            assert rot[:, :, cols].tobytes() == r.tobytes(), leg.label
            assert vel[:, cols].tobytes() == v.tobytes(), leg.label
            assert acc[:, cols].tobytes() == a.tobytes(), leg.label
        assert rot.shape == (3, 3, sum(counts)) and vel.shape == acc.shape == (6, sum(counts))


def test_the_cache_keeps_the_slot_plans_and_changes_no_value():
    """With a cache (the drive-root refinement's), a batch of at most PLAN_CACHE_SAMPLES
    samples keeps its flow-slot plans under the legs and their sample counts: asked again
    at other times of those counts, it reuses them; other counts get plans of their own; the
    values are the uncached ones."""
    legs = [leg for leg in _mixed_plan().legs if leg.closed_form and leg.flows]
    cache: dict = {}
    for seed, count, plans in ((1, 3, 1), (2, 3, 1), (3, 2, 2)):
        rng = np.random.default_rng(seed)
        times = [np.sort(rng.uniform(leg.t0_s, leg.t1_s, count)) for leg in legs]
        cached = legs_motion(legs, times, cache)
        assert len(cache) == plans
        for a, b in zip(cached, legs_motion(legs, times)):
            assert a.tobytes() == b.tobytes()
    big = [np.linspace(leg.t0_s, leg.t1_s, plan_batch.PLAN_CACHE_SAMPLES) for leg in legs]
    legs_motion(legs, big, cache)
    assert len(cache) == 2  # too many samples to keep


def test_chained_poses_are_each_legs_own_end_pose_bit_for_bit():
    """Oracle: planning leg by leg (plan_leg from the end pose of the one before) against
    plan_mission, which plans the closed-form legs with chain_legs, their offsets relative to
    their starts from end_offsets in one pass: the same start poses, to the last bit."""
    plan, record = _mixed_plan(), mission_record(MIXED)
    rot, pos = plan.legs[0].start_rotation, plan.legs[0].start_position_m
    for leg in plan.legs:
        assert leg.start_rotation.tobytes() == rot.tobytes(), leg.label
        assert leg.start_position_m.tobytes() == pos.tobytes(), leg.label
        alone = plan_leg(leg_at(record, leg.path), leg.path, leg.index, leg.t0_s, rot, pos,
                         record.profile)
        rot, pos = alone.end_pose()
    last = plan.legs[-1].end_pose()
    assert last[0].tobytes() == rot.tobytes() and last[1].tobytes() == pos.tobytes()
    assert end_offsets([]) == []


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 50), st.integers(0, 6)), max_size=8))
def test_ranges_are_the_concatenated_aranges(pairs):
    starts = np.array([a for a, _ in pairs], dtype=int)
    counts = np.array([c for _, c in pairs], dtype=int)
    expected = [x for a, c in pairs for x in range(a, a + c)]
    assert plan_batch._ranges(starts, counts).tolist() == expected
