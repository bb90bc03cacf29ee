"""odinc/compiler/shooting/start.py: the fit's start jobs, and the first solves that go with
them where a leg's entry is known before any solve."""

from __future__ import annotations

import numpy as np
from conftest import mission

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.shooting import fit, start
from odinc.compiler.shooting.fit import refine_schedule

#: A surge, a sway and a yaw: each leg but the last held at rest, so every entry is known.
THREE_LEGS = [{"kind": "translate", "delta_m": [1.5, 0, 0], "duration_s": 9},
              {"kind": "translate", "delta_m": [0, 1, 0.3], "duration_s": 7},
              {"kind": "rotate", "axis": "yaw", "angle_deg": 40, "duration_s": 6}]


def test_a_first_solve_with_its_start_is_the_solve_in_order(monkeypatch):
    """A leg whose entry is known at the start (the first's zero start, a held predecessor's
    hold) is solved in its start job, with the same inputs as the solve in order (its own
    plateaus, its entry, its Gram factor): the fitted schedule and the tally are the same,
    bit for bit, as when every leg is solved in order (``known`` all False)."""
    c = compile_mission(mission(THREE_LEGS, start={"position_m": [0, 0, 3]}), coverage=False,
                        allocate=False)
    seen = []

    def spy(job):
        seen.append(list(job[-1]))
        return start.start_job(job)
    monkeypatch.setattr(fit, "start_job", spy)
    with_starts = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=2.0)
    assert [k for group in seen for k in group] == [True, True, True]
    assert with_starts.held_end.tolist() == [True, True, False]

    def in_order(job):
        return start.start_job(job[:-1] + ([False] * len(job[-1]),))
    monkeypatch.setattr(fit, "start_job", in_order)
    ordered = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=2.0)
    assert np.array_equal(with_starts.schedule.t_s, ordered.schedule.t_s)
    assert np.array_equal(with_starts.schedule.wrench, ordered.schedule.wrench)
    assert (with_starts.flights, with_starts.batch_runs) == (ordered.flights, ordered.batch_runs)
    assert np.array_equal(with_starts.iterations, ordered.iterations)


def test_an_unsplit_legs_first_step_flies_the_entry_its_predecessor_holds(monkeypatch):
    """A leg kept unsplit (its conditioning is good) takes its first step on the unsplit
    layout, whose predecessor's last plateau is the Eq. 18 value; the step's trial flies the
    entry the start's flight had, the predecessor's hold."""
    from odinc.compiler.shooting import solve

    c = compile_mission(mission(THREE_LEGS, start={"position_m": [0, 0, 3]}), coverage=False,
                        allocate=False)
    entries = []
    real = solve.first_step

    def spy(settings, layout, leg, values, *args, **kwargs):
        if leg.entry >= 0:
            entries.append((leg.index, values[:, leg.entry].copy()))
        return real(settings, layout, leg, values, *args, **kwargs)
    monkeypatch.setattr(start, "first_step", spy)
    result = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=2.0)
    hold = np.array([0, 0, 1.3, 0, 0, 0])  # ODIN level: W − B of heave, no moment
    assert [i for i, _ in entries] == [1, 2]
    for _, entry in entries:
        np.testing.assert_allclose(entry, hold, atol=1e-12)
    assert result.position_error_m.max() < 1e-6
