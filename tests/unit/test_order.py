"""odinc/compiler/shooting/order.py: the fit's solves leg by leg, the tracking chunks sent to the
pool as their last leg is solved, and the legs solved again when a chunk's tracking is back:
the chunks, and the same bits whenever the tracking comes back."""

from __future__ import annotations

import functools
import pickle
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import MM, NEWTON, mission, two_legs_compiled

from odinc.compiler.shooting import order
from odinc.compiler.shooting.fit import AIM, REQUIRED, refine_schedule
from odinc.integrate.executors import JobPool


def test_chunks_are_consecutive_legs_of_at_most_chunk_runs_first_tracking_runs():
    """A leg of P plateaus costs 6 P + 1 runs: legs of 30, 30, 40, 5 and 120 plateaus cost
    181, 181, 241, 31 and 721; within 600 runs the first two go together, the third and
    fourth, and the fifth, over the bound alone, on its own. Six legs of 99 plateaus in all
    cost 600 runs exactly: one chunk. Each leg's chunk is known before its solve, with the
    legs settled only up to the next one (whose size tells whether the chunk closes)."""
    def chunks(*plateaus):
        fit = SimpleNamespace(legs=[SimpleNamespace(plateaus=np.zeros(p)) for p in plateaus])
        settled: list = []
        laid = order._Chunks(fit, settled.append)
        closed = []
        for i in range(len(plateaus)):
            closed.append(laid.closed_by(i))
            assert settled == list(range(min(i + 2, len(plateaus))))
        assert [c for c in closed if c is not None] == laid.chunks
        assert [i for i, c in enumerate(closed) if c] == [c[-1] for c in laid.chunks]
        return laid.chunks

    assert order.CHUNK_RUNS == 600
    assert chunks(30, 30, 40, 5, 120) == [[0, 1], [2, 3], [4]]
    assert chunks(20, 20, 20, 20, 10, 9) == [[0, 1, 2, 3, 4, 5]]
    assert chunks() == []


def test_the_second_solves_values_must_be_set_up_first():
    with pytest.raises(RuntimeError, match="the second solves' values are not set up"):
        order._again(SimpleNamespace(again=None))


class Late(JobPool):
    """A pool whose submitted jobs are computed only when their result is asked for: every
    chunk's tracking comes back after all the legs are solved (a slow worker's order)."""

    def submit(self, fn, job):
        return SimpleNamespace(done=lambda: False, result=functools.partial(fn, job))


def test_the_fit_is_the_same_whenever_a_chunks_tracking_comes_back(monkeypatch):
    """Each leg its own chunk (CHUNK_RUNS 1): in process, leg 0 is tracked and solved again
    before leg 1 is solved; with the late pool, both legs are solved first and the tracked
    legs solved again at the end. The fitted schedule and the tally are the same bits; the
    progress says which came first."""
    monkeypatch.setattr(order, "CHUNK_RUNS", 1)
    c = two_legs_compiled()
    runs = {}
    for name, pool in (("now", JobPool()), ("late", Late())):
        seen: list = []
        result = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0, pool=pool,
                                 progress=lambda *a, seen=seen: seen.append(a))
        runs[name] = (result, seen)
    (now, now_seen), (late, late_seen) = runs["now"], runs["late"]
    assert now_seen == [(0.5, 1, 2), (0.5, 1, 2), (1.0, 2, 2), (1.0, 2, 2)]
    assert late_seen == [(0.25, 0, 2), (0.5, 0, 2), (0.75, 1, 2), (1.0, 2, 2)]
    assert pickle.dumps(now.schedule) == pickle.dumps(late.schedule)
    for field in ("plateau_change", "iterations", "jacobians", "path_deviation_m",
                  "position_error_m", "flights", "batch_runs"):
        assert pickle.dumps(getattr(now, field)) == pickle.dumps(getattr(late, field)), field
    # The tracking pass did move the legs (with track=False they stray 24.4 and 16.6 mm).
    assert np.all(now.path_deviation_m < [0.75 * 24.4 * MM, 0.75 * 16.6 * MM])


def test_the_deviations_measured_chunk_by_chunk_are_those_of_the_fitted_schedule(monkeypatch):
    """solve_legs measures each chunk's path deviations as soon as its legs are solved again
    (so that they fly beside the next legs' solves); they are the deviations of the legs
    flown, all at once, with the fitted schedule's final values (leg_deviations), to the
    batches' tolerance. Each leg its own chunk, so that a chunk's first leg has an entry
    from the chunk before."""
    from odinc.compiler.shooting import fit as fit_module
    from odinc.compiler.shooting.deviation import leg_deviations

    monkeypatch.setattr(order, "CHUNK_RUNS", 1)
    c = two_legs_compiled()
    seen = {}
    solve_legs = order.solve_legs

    def spy(fit, *args, **kwargs):
        solve_legs(fit, *args, **kwargs)
        seen["fit"] = fit
    monkeypatch.setattr(fit_module, "solve_legs", spy)
    result = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    fit = seen["fit"]
    assert fit.deviation is not None and fit.chunks == [[0], [1]]
    assert np.array_equal(result.path_deviation_m, fit.deviation)  # the figures reported
    whole = leg_deviations(c.model, c.plan, fit.layout, fit.legs, fit.values, 1e-5)
    assert result.path_deviation_m.shape == (2,)
    np.testing.assert_allclose(result.path_deviation_m, whole, rtol=0, atol=1e-3 * MM)
    assert np.all(whole > 1 * MM)  # not a pair of zeros


def test_a_deviation_flight_that_cannot_be_integrated_is_measured_again_at_the_end(monkeypatch):
    """A chunk's deviation job whose flight fails returns None rather than raising inside
    the solves (a leg that missed its end must be named first, by the check of the leg
    ends); the fit then measures every leg at once after that check, as before the chunks,
    and the repair pass compares with figures measured the same way."""
    from odinc.compiler.shooting import deviation

    monkeypatch.setattr(order, "CHUNK_RUNS", 1)
    c = two_legs_compiled()
    good = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    real = deviation.leg_deviations
    calls = []

    def flaky(*args, **kwargs):
        calls.append(len(args[3]))
        if len(calls) == 1:
            raise RuntimeError("the integrator's step size underflowed")
        return real(*args, **kwargs)
    monkeypatch.setattr(deviation, "leg_deviations", flaky)
    result = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    assert calls == [1, 1, 2]  # the two chunks, then all legs at once
    np.testing.assert_allclose(result.path_deviation_m, good.path_deviation_m, atol=1e-3 * MM)


@pytest.mark.parametrize("pool", [JobPool(), Late()], ids=["now", "late"])
def test_a_start_flight_that_cannot_be_integrated_makes_the_mission_infeasible(monkeypatch, pool):
    """The Eq. 18 flights go to the pool group by group and are read as the solves reach
    their legs: one that fails is the same InfeasibleError whether it failed before any
    solve (in process) or when its leg's turn came (the late pool), not a RuntimeError."""
    from odinc.compiler.shooting import start
    from odinc.errors import InfeasibleError

    def fail(*args, **kwargs):
        raise RuntimeError("step size underflow")
    monkeypatch.setattr(start, "fly_leg_linearised", fail)
    c = two_legs_compiled()
    with pytest.raises(InfeasibleError, match="the Eq. 18 schedule could not be flown: step size"):
        refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0, pool=pool)


def test_a_tracking_flight_that_cannot_be_integrated_leaves_the_chunk_as_first_solved(monkeypatch):
    """Tracking is optional: a chunk whose tracking flights fail keeps its legs' values as
    first solved (their deviations measured), instead of a RuntimeError out of the fit
    (exit 3); their ends are then reached from there, so the fit is that of a fit without
    tracking: the same plateaus to within 1 mN (the first solves stop at
    order.FIRST_AIM_M with tracking, so the last steps are taken elsewhere; the plateaus are
    about 1.6 N here) and every end at the aim."""
    from odinc.compiler.shooting import deviation, tracking

    c = two_legs_compiled()
    untracked = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0, track=False)

    def fail(*args, **kwargs):
        raise RuntimeError("step size underflow")
    # Every flight of the pass: with their variational equations, and plain.
    monkeypatch.setattr(tracking, "_linearised_group", fail)
    monkeypatch.setattr(tracking, "_fly_group", fail)
    monkeypatch.setattr(deviation, "leg_deviations", lambda *a, attitude=False, **k: (
        (np.zeros(2), np.zeros(2)) if attitude else np.zeros(2)))
    result = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    assert result.plateau_change.shape == untracked.plateau_change.shape
    np.testing.assert_allclose(result.plateau_change, untracked.plateau_change,
                               rtol=0, atol=1e-3 * NEWTON)
    assert np.all(result.position_error_m <= AIM.position_m)
    assert np.all(np.radians(result.attitude_error_deg) <= AIM.attitude_rad)


def _nothing_held(monkeypatch) -> None:
    """Every leg fitted to its end as before held ends (flights.held_end_values holds none):
    the paths a leg takes where it is not held (too few plateaus, a hold outside the working
    thrusters' span, or a held fit that missed)."""
    from odinc.compiler.shooting import fit as fit_module

    monkeypatch.setattr(fit_module, "held_end_values",
                        lambda model, layout, legs, span, last=-1: (np.array(layout.value), legs))


def test_a_failed_first_step_passes_its_mu_to_the_solve_in_order(monkeypatch):
    """A first step that failed in the start's job (solve.first_step: the values kept, μ at
    MU_START) hands that μ to the leg's solve in order, as a solve's own failed first
    iteration would leave it; a step taken hands 0 (here with no leg held at its end: with
    held ends, TWO_LEGS's second first step fails too). The first leg's solve goes with its
    start (its entry, the zero start, is known: start.start_job), the second's in order."""
    from odinc.compiler.shooting import solve, start

    _nothing_held(monkeypatch)

    real_first, real_solve = start.first_step, order.solve_leg
    calls = []

    def failed_first(*args, **kwargs):
        if not hasattr(failed_first, "done"):  # the first leg's: failed, as first_step says
            failed_first.done = True  # type: ignore[attr-defined]
            _, _, leg, values, residual, jacobian = args[:6]
            return solve.FirstStep(values[:, leg.plateaus].copy(), residual, jacobian, 1,
                                   solve.MU_START)
        return real_first(*args, **kwargs)

    def recorded(*args, **kwargs):
        calls.append(kwargs.get("mu", 0.0))
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(start, "first_step", failed_first)
    monkeypatch.setattr(start, "solve_leg", recorded)
    monkeypatch.setattr(order, "solve_leg", recorded)
    c = two_legs_compiled()
    result = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0, track=False)
    assert calls[:2] == [solve.MU_START, 0.0]
    assert result.position_error_m.max() < 1e-6


#: A turn on the spot: no path to track (tracking.MIN_PATH_M), no entry to move.
TURN = [{"kind": "rotate", "axis": "yaw", "angle_deg": 60, "duration_s": 10}]


@functools.cache
def _turn_compiled():
    """:data:`TURN` compiled with its Eq. 18 schedule, once per session."""
    from odinc.compiler.pipeline import compile_mission

    return compile_mission(mission(TURN, start={"position_m": [0, 0, 3]}), coverage=False,
                           allocate=False)


def test_with_tracking_the_first_solves_stop_at_the_first_aim_and_the_second_reach_the_aim(
        monkeypatch):
    """With tracking, the first solves aim at order.FIRST_AIM_M only (the tracking pass
    moves the plateaus by centimetres anyway); a leg the pass leaves alone, its entry
    unmoved, goes on from where its first solve stopped to the aim. The turn's first solve
    stops some 13 µm off (128 times the aim), its second takes one flight to the aim."""
    from odinc.compiler.shooting import start

    calls = []
    real = order.solve_leg

    def spy(settings, *args, **kwargs):
        out = real(settings, *args, **kwargs)
        calls.append((settings.aim, float(AIM.scaled(out.residual)[0])))
        return out
    monkeypatch.setattr(order, "solve_leg", spy)
    monkeypatch.setattr(start, "solve_leg", spy)  # the first solve goes with its start
    c = _turn_compiled()
    result = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    first = order._first_aim(AIM, REQUIRED)
    assert [aim for aim, _ in calls] == [first, AIM]
    assert 1.0 < calls[0][1] <= 1.0 / AIM.position_m * order.FIRST_AIM_M  # short of the aim
    assert calls[1][1] <= 1.0
    assert result.position_error_m[0] <= AIM.position_m
    assert np.radians(result.attitude_error_deg[0]) <= AIM.attitude_rad
    assert result.batch_runs == 0  # not tracked: the second solve is the continuation


def test_a_leg_that_stalls_in_its_second_solve_is_split_as_in_its_first(monkeypatch):
    """A leg whose solve after the tracking pass finds no descent short of the aim gets its
    last plateau split and goes on with the split layout's Jacobian, as in its first solve
    (order._split_until_reached), instead of missing its end. The stall is injected: the
    second solve's first call returns at once, stalled, where it started (the leg's first
    solve went on to the aim in its start job: start.start_job, FirstStep.continued)."""
    from odinc.compiler.shooting import start
    from odinc.compiler.shooting.solve import Solved

    c = _turn_compiled()
    plain = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    stalled = []
    real = order.solve_leg

    def stall(settings, layout, leg, values, entry0, residual0, jacobian, *args, **kwargs):
        if settings.aim == AIM and not stalled:
            stalled.append(leg.index)
            return Solved(values[:, leg.plateaus].copy(), residual0, 1, 0, 1, 0, True, jacobian)
        return real(settings, layout, leg, values, entry0, residual0, jacobian, *args, **kwargs)
    monkeypatch.setattr(order, "solve_leg", stall)
    monkeypatch.setattr(start, "solve_leg", stall)  # the second solve goes with its start
    fit = _spy_fit(monkeypatch)
    result = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    assert stalled == [0]
    assert result.extra_knots[0] == plain.extra_knots[0] + 2
    assert result.position_error_m[0] <= AIM.position_m
    assert np.radians(result.attitude_error_deg[0]) <= AIM.attitude_rad
    # Its end Jacobian is the split layout's (the repair pass starts from it).
    assert fit["fit"].end_jacobians[0].shape == (12, 6 + 6 * fit["fit"].legs[0].plateaus.size)


def test_a_split_whose_jacobian_flight_fails_is_not_made(monkeypatch):
    """A leg to be split whose split layout's Jacobian flight fails stays as it was, its
    values and Jacobians of its own width (it was split first, and the repair pass then
    failed on the Jacobian of the unsplit leg), and says why; here its end is within 1 mm
    (the stall is injected where the first solve stopped), so the fit goes on."""
    from odinc.compiler.shooting import start
    from odinc.compiler.shooting.solve import Solved

    c = _turn_compiled()
    plain = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    real = order.solve_leg

    def stall(settings, layout, leg, values, entry0, residual0, jacobian, *args, **kwargs):
        if settings.aim == AIM:
            return Solved(values[:, leg.plateaus].copy(), residual0, 1, 0, 1, 0, True, jacobian)
        return real(settings, layout, leg, values, entry0, residual0, jacobian, *args, **kwargs)

    def fail(*args, **kwargs):
        raise RuntimeError("step size underflow")
    monkeypatch.setattr(order, "solve_leg", stall)
    monkeypatch.setattr(start, "solve_leg", stall)
    monkeypatch.setattr(order, "leg_jacobian", fail)
    fit = _spy_fit(monkeypatch)
    result = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    f = fit["fit"]
    assert result.extra_knots[0] == plain.extra_knots[0]
    assert f.end_jacobians[0].shape == (12, 6 + 6 * f.legs[0].plateaus.size)
    assert f.why[0] == "the sensitivity flights could not be integrated: step size underflow"
    assert result.position_error_m[0] <= 1 * MM


def test_a_leg_that_missed_its_first_aim_keeps_the_reason(monkeypatch):
    """A leg whose first solve fails (here a translate after a turn, every solve of it
    stalled where it starts) fails again in every fit (the held one, and the one with it and
    the turn fitted to their ends alone, where its entry moves as the turn's second solve
    goes on to the aim); it is named with the reason its first solve found, not one about
    a tracking pass that its predecessor never had."""
    from odinc.compiler.pipeline import compile_mission
    from odinc.compiler.shooting import start
    from odinc.compiler.shooting.solve import Solved
    from odinc.errors import InfeasibleError

    legs = TURN + [{"kind": "translate", "delta_m": [1, 0.5, 0], "duration_s": 8}]
    c = compile_mission(mission(legs, start={"position_m": [0, 0, 3]}), coverage=False,
                        allocate=False)
    real = order.solve_leg

    def stall(settings, layout, leg, values, entry0, residual0, jacobian, *args, **kwargs):
        if leg.index == 1:
            entry = values[:, leg.entry]
            return Solved(values[:, leg.plateaus].copy(),
                          residual0 + jacobian[:, :6] @ (entry - entry0), 1, 0, 1, 0, True,
                          jacobian)
        return real(settings, layout, leg, values, entry0, residual0, jacobian, *args, **kwargs)
    monkeypatch.setattr(order, "solve_leg", stall)
    monkeypatch.setattr(start, "solve_leg", stall)
    with pytest.raises(InfeasibleError) as info:
        refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    (detail,) = info.value.details
    assert "the residual stops falling (no descent even with a fresh Jacobian" in str(detail)
    assert "tracking pass" not in str(detail)


def test_the_solve_after_the_pass_predicts_the_moved_entry_with_the_pass_s_own_columns(
        monkeypatch):
    """The pass moves a leg's entry (its predecessor's last plateau: up to 2.6 N on the full
    survey's transects); the re-solve after it starts from the end Jacobian of the pass's
    last flight of the leg, its entry columns included (TrackedLeg.end_jacobian, 12 × (6 +
    6 P)), not the first solve's, whose entry columns come from the start's linearisation.
    Here TWO_LEGS's second leg: tracked, its entry moved (no leg held at its end: a held
    entry never moves)."""
    from odinc.compiler.shooting import tracking

    _nothing_held(monkeypatch)

    c = two_legs_compiled()
    passed, seen = {}, []
    real_track, real_solve = tracking.track_legs, order.solve_leg

    def track(*args, **kwargs):
        out = real_track(*args, **kwargs)
        passed.update(out)
        return out

    def solve(settings, layout, leg, values, entry0, residual0, jacobian, *args, **kwargs):
        if settings.aim == AIM:
            seen.append((leg.index, residual0, jacobian))
        return real_solve(settings, layout, leg, values, entry0, residual0, jacobian, *args,
                          **kwargs)
    monkeypatch.setattr(tracking, "track_legs", track)
    monkeypatch.setattr(order, "solve_leg", solve)
    fit = _spy_fit(monkeypatch)
    refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    assert 1 in passed
    (_, residual0, jacobian), *_ = [s for s in seen if s[0] == 1]
    assert np.array_equal(residual0, passed[1].end_residual)
    assert np.array_equal(jacobian, passed[1].end_jacobian)
    assert jacobian.shape == (12, 6 + 6 * fit["fit"].legs[1].plateaus.size)
    assert not np.allclose(jacobian[:, :6], fit["fit"].end_jacobians[1][:, :6])


def test_the_first_aim_is_no_looser_than_required_nor_tighter_than_the_aim():
    """order._first_aim: FIRST_AIM_M in every component (1 mm, 1 mrad, 1 mm/s, 1 mrad/s for
    the aim of 1e-7 in each), but 0.05° and 0.05°/s where REQUIRED is tighter than 1 mrad;
    an aim looser than that is its own first aim."""
    from odinc.compiler.shooting.fit import Tolerance

    first = order._first_aim(AIM, REQUIRED)
    assert first == Tolerance(order.FIRST_AIM_M, REQUIRED.attitude_rad, order.FIRST_AIM_M,
                              REQUIRED.angular_speed_rad_s)
    loose = Tolerance(1e-2, 1e-2, 1e-2, 1e-2)
    assert order._first_aim(loose, REQUIRED) == loose


def _spy_fit(monkeypatch) -> dict:
    """The fit of the next refine_schedule, once solve_legs is done with it."""
    from odinc.compiler.shooting import fit as fit_module

    seen: dict = {}
    solve_legs = order.solve_legs

    def spy(fit, *args, **kwargs):
        seen["fit"] = fit
        solve_legs(fit, *args, **kwargs)
    monkeypatch.setattr(fit_module, "solve_legs", spy)
    return seen


def test_the_repair_takes_legs_up_to_a_20_min_holds_work():
    """The repair pass tracks a leg whose duration times its 6 P + 1 columns is at most a
    20 min hold's: 1200.9 s with its entry ramp, 65 plateaus (1200.9 × 391; a review found
    the bound first set from 1200 s and 64 plateaus, which left the hold itself out): a 2 min
    hold of 60 plateaus (120 × 361) and the 20 min hold are taken, a 1 h hold of 65 plateaus
    (3600.9 × 391) is not; a compiled 20 min hold: tests/system/test_shooting_cost.py."""
    from odinc.compiler.shooting.order import REPAIR_WORK_S, repair_work_s

    def leg(duration_s: float, plateaus: int) -> SimpleNamespace:
        return SimpleNamespace(t0_s=10.0, t1_s=10.0 + duration_s, plateaus=np.arange(plateaus))

    assert repair_work_s(leg(120.0, 60)) == 120.0 * 361
    assert repair_work_s(leg(120.0, 60)) <= REPAIR_WORK_S
    assert repair_work_s(leg(1200.9, 65)) <= REPAIR_WORK_S
    assert repair_work_s(leg(3600.9, 65)) > REPAIR_WORK_S
