"""odinc/compiler/shooting/fit.py: refine_schedule, the shooting fit of the plateau values (issue
9, spec 4.7), on one- and two-leg missions: what it leaves alone, how little it changes, its
weights, its progress, its result record and its refusals; the end tolerances."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import MM, ROOT, compiled_shipped, mission

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.shooting.fit import AIM, REQUIRED, Tolerance, refine_schedule
from odinc.compiler.shooting.layout import conditioning
from odinc.errors import InfeasibleError
from odinc.mission.load import load_mission


def compiled(legs, **top):
    """The Eq. 18 compile of a small mission (no coverage, no thrusts needed)."""
    return compile_mission(mission(legs, **top), coverage=False, allocate=False)


def test_a_leg_that_already_arrives_is_left_alone():
    """A hold without restoring is zero wrench at rest: it arrives, so nothing moves; the
    translation after it is refined as usual."""
    legs = [{"kind": "hold", "duration_s": 5},
            {"kind": "translate", "delta_m": [2, 0, 0], "duration_s": 15}]
    c = compile_mission(mission(legs, restoring="ignore"))
    result = refine_schedule(c.model, c.plan, c.schedule, track=False)
    assert result.iterations[0] == 0
    assert np.abs(result.plateau_change[:, result.plateau_leg == 0]).max() == 0.0
    assert result.iterations[1] > 0


def test_the_change_is_small_where_the_miss_is_small():
    """Minimum norm: a leg's change is of the size its miss asks for. The Eq. 18 schedule of a
    slow surge misses by 25 mm; its plateaus move by a few hundredths of a newton."""
    c = compile_mission(mission([{"kind": "translate", "delta_m": [0.2, 0, 0], "duration_s": 30}],
                                restoring="ignore"))
    result = refine_schedule(c.model, c.plan, c.schedule, track=False)
    assert result.initial_position_error_m[0] < 30 * MM
    assert np.abs(result.plateau_change).max() < 0.05
    assert np.abs(result.plateau_change[1:]).max() < 1e-9  # nothing off the surge axis


def test_a_single_plateau_too_short_to_split_cannot_reach_rest():
    """A 0.5 s hold from the start: the schedule's first ramp rises from zero to the hold
    wrench, so the vehicle (1.3 N heavier than it floats) sinks, and the hold's one plateau
    (6 values for 12 conditions) is shorter than a ramp, so it cannot be split; the solver
    says so instead of returning a miss. (The same hold after a surge arrives now: the surge
    ends on its own hold, flights.held_end_values.)"""
    c = compile_mission(mission([{"kind": "hold", "duration_s": 0.5}]))
    with pytest.raises(InfeasibleError) as info:
        refine_schedule(c.model, c.plan, c.schedule)
    assert [d.path for d in info.value.details] == [("legs", 0)]
    assert "too short to split" in str(info.value.details[0])


def test_no_convergence_raises_naming_the_legs():
    c = compile_mission(load_mission(ROOT / "missions/paper/strategy3-concatenated.yaml").mission,
                        coverage=False)
    with pytest.raises(InfeasibleError) as info:
        refine_schedule(c.model, c.plan, c.schedule, max_iterations=1)
    assert "top-pass" in str(info.value) or "semicircle" in str(info.value)
    assert all("off by" in str(d) and "steps ran out" in str(d) for d in info.value.details)
    assert all(d.path[0] == "legs" for d in info.value.details)


def test_result_arrays_are_read_only_and_shaped():
    """Strategy Three's fit, as compile makes it (the session's cached compile)."""
    result = compiled_shipped("missions/paper/strategy3-concatenated.yaml", "shooting").shooting
    n_legs = 3
    for name in ("iterations", "jacobians", "extra_knots", "position_error_m", "attitude_error_deg",
                 "speed_m_s", "angular_speed_deg_s", "initial_position_error_m"):
        a = getattr(result, name)
        assert a.shape == (n_legs,) and not a.flags.writeable
    assert result.plateau_change.shape == (6, len(result.schedule.plateaus))
    assert not result.plateau_change.flags.writeable
    assert not result.schedule.t_s.flags.writeable
    assert "Broyden" in result.method
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.method = "x"


def test_the_tolerances_scale_each_residual_by_its_bound():
    """scaled(r) is the largest of |Δp|/p, |Δθ|/θ, |ν|/v, |Ω|/ω per column of r (12, N): the
    first column is off by 3 mm (3 × its bound) and 0.5 m/s·1e-3 (half), the second by
    0.1° in attitude (2 ×) alone; REQUIRED is issue 9's 1 mm, 0.05°, 1 mm/s, 0.05°/s and the
    aim 1e-7 of each."""
    r = np.zeros((12, 2))
    r[0:3, 0] = [3e-3, 0, 0]
    r[6:9, 0] = [0, 0.5e-3, 0]
    r[3:6, 1] = [0, math.radians(0.1), 0]
    np.testing.assert_allclose(REQUIRED.scaled(r), [3.0, 2.0], rtol=1e-12)
    assert REQUIRED == Tolerance(1e-3, math.radians(0.05), 1e-3, math.radians(0.05))
    assert AIM == Tolerance(1e-7, 1e-7, 1e-7, 1e-7)
    np.testing.assert_allclose(AIM.scaled(r[:, 0]), [3e4], rtol=1e-12)


def test_a_plan_without_legs_is_refused():
    c = compiled([{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 8}])
    with pytest.raises(ValueError, match="refine_schedule: the plan has no legs"):
        refine_schedule(c.model, dataclasses.replace(c.plan, legs=()), c.schedule)


def test_the_conditioning_is_the_weighted_jacobians_singular_value_ratio():
    """With the Gram factor I and W = 1, σ_min/σ_max of J itself: a diagonal J of 3 and 0.03
    gives 0.01; W scales the columns (W^-½): weights 1 and 1e-4 make the columns 3 and 3."""
    jac = np.zeros((12, 6))
    jac[0, 0], jac[1, 1] = 3.0, 0.03
    jac[2:6, 2:6] = np.eye(4) * 1.0
    assert conditioning(jac, np.eye(1), np.ones(6)) == pytest.approx(0.01)
    metric = np.array([1.0, 1e-4, 1.0, 1.0, 1.0, 1.0])
    assert conditioning(jac, np.eye(1), metric) == pytest.approx(1 / 3)


def test_the_wrench_weight_moves_the_change_to_the_cheaper_components():
    """Minimum norm in ∫ Δσᵀ W Δσ dt: weighing heave 10⁴ times more than by default makes the
    fit of a surge-and-heave (plateaus of 3 s at most: freedom beyond the 12 end conditions)
    move Z less than a quarter as much, the pitch and roll moments doing part of its work,
    and reach the end as well."""
    c = compiled([{"kind": "translate", "delta_m": [1.0, 0.5, 0.3], "duration_s": 10}],
                 start={"position_m": [0, 0, 3]})
    default = refine_schedule(c.model, c.plan, c.schedule, track=False, max_plateau_s=3.0)
    weight = (1.0 / c.model.generalized_mass) ** 2
    weight[2] *= 1e4
    heavy = refine_schedule(c.model, c.plan, c.schedule, track=False, max_plateau_s=3.0,
                            wrench_weight=weight)
    for result in (default, heavy):  # the Eq. 18 schedule misses by 188 mm
        assert result.initial_position_error_m[0] == pytest.approx(188.4 * MM, abs=0.1 * MM)
        assert result.position_error_m.max() < 1e-3 * MM
        # The Eq. 18 plateaus of 6.56 s and 3.44 s are each split in two: 4 extra knots.
        assert result.extra_knots.tolist() == [4]
        assert np.diff(result.schedule.plateau_times_s, axis=1).max() <= 3.0
    assert np.abs(heavy.plateau_change[2]).max() < 0.25 * np.abs(default.plateau_change[2]).max()


def test_progress_is_reported_leg_by_leg_up_to_the_whole():
    """progress(fraction, legs done, legs): after each leg's solve, and with tracking also as
    the legs are solved again (the second count), the fraction rising to 1."""
    c = compiled([{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 8},
                  {"kind": "rotate", "axis": "yaw", "angle_deg": 30, "duration_s": 8}])
    for track in (False, True):
        seen: list = []
        refine_schedule(c.model, c.plan, c.schedule, track=track,
                        progress=lambda *a, seen=seen: seen.append(a))
        if not track:
            assert seen == [(0.5, 1, 2), (1.0, 2, 2)]
        else:
            assert seen[0] == (0.25, 0, 2) and seen[-1] == (1.0, 2, 2)
        fractions = [f for f, _, _ in seen]
        assert fractions == sorted(fractions)
