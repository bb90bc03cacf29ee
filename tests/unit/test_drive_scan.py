"""odinc.compiler.schedule.drive_scan: the closed-form scan gives the full scan's brackets, bit for bit."""

from __future__ import annotations

import pytest
from conftest import mission

from odinc.compiler.build import mission_record
from odinc.compiler.pipeline import vehicle_model
from odinc.compiler.plan.planner import plan_mission
from odinc.compiler.schedule import drive_scan
from odinc.compiler.schedule import plateaus as schedule

LEGS = [
    {"kind": "translate", "delta_m": [2, 0, 0], "duration_s": 30},
    {"kind": "translate", "delta_m": [-0.4, 1.3, -0.7], "duration_s": 7.3, "profile": "quintic"},
    {"kind": "rotate", "axis": "yaw", "angle_deg": -75, "duration_s": 12},
    {"kind": "rotate", "axis": [1, 2, -0.5], "angle_deg": 33, "duration_s": 4.1, "profile": "quintic"},
    {"kind": "twist", "linear_m": [1.2, -0.3, 0.4], "angular_deg": [0, 0, 25], "duration_s": 9.5},
    {"kind": "hold", "duration_s": 80000},  # the legs after it start late: times of large magnitude
    {"kind": "translate", "delta_m": [0.001, 0, 0], "duration_s": 3600},  # a drive near the rounding level
    {"kind": "translate", "delta_m": [0, 0, 3], "duration_s": 0.5, "profile": "quintic"},
    {"kind": "twist", "linear_m": [0, 0.5, 0], "angular_deg": [10, -5, 40], "duration_s": 20},
    # Earth-frame translations from the attitude the legs before left (not level):
    {"kind": "translate", "delta_m": [1.0, -0.5, 0.3], "frame": "earth", "duration_s": 11},
    {"kind": "translate", "delta_m": [0, 0, -2], "frame": "earth", "duration_s": 6.5, "profile": "quintic"},
]
VEHICLES = [{"preset": "odin"}, {"preset": "odin", "drag": [0, 0, 0, 0, 0, 0]}]


def _brackets(vehicle, restoring):
    """The closed form's and the full scan's brackets of every leg the closed form takes."""
    m = mission(LEGS, vehicle=vehicle, restoring=restoring)
    model = vehicle_model(m)
    legs = [leg for leg in plan_mission(mission_record(m)).legs if drive_scan.qualifies(model, leg)]
    assert len(legs) == len(LEGS) - 1  # all but the hold

    def evaluate(ls, ts, ks):
        return schedule._legs_drives(model, ls, ts, ks, {})

    closed = drive_scan.closed_form_brackets(model, legs, evaluate, schedule.ROOT_SCAN_SAMPLES + 1, 1 << 16)
    full = schedule._scanned_brackets(legs, [schedule._tracks(leg) for leg in legs], list(range(len(legs))),
                                      evaluate)
    return model, legs, evaluate, closed, full


@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("restoring", ["compensate", "ignore"])
def test_the_closed_form_scan_brackets_as_the_full_scan_bit_for_bit(vehicle, restoring):
    """Oracle: the full scan through the dynamics (1025 samples a leg). Without drag a
    quintic surge's drive is exactly zero at both ends and at half time (undecided samples
    the dynamics decide); a millimetre in an hour is a drive of ~1e-10 N."""
    _, _, _, (lo, hi, f_lo, f_hi, leg_of, failed), full = _brackets(vehicle, restoring)
    assert failed == []
    for got, want in zip((lo, hi, f_lo, f_hi, leg_of), (full[0], full[1], full[2], full[3], full[5])):
        assert got.tobytes() == want.tobytes()
    assert lo.size >= len(LEGS) - 1  # every motion accelerates, then brakes


def test_the_closed_form_scan_is_the_same_in_small_batches():
    """The dynamics evaluated a few samples at a time (batches of at most 5) give the same
    brackets as one batch."""
    model, legs, evaluate, whole, _ = _brackets({"preset": "odin"}, "compensate")
    small = drive_scan.closed_form_brackets(model, legs, evaluate, schedule.ROOT_SCAN_SAMPLES + 1, 5)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(small[:5], whole[:5])) and small[5] == []


def test_a_leg_the_closed_form_misdescribes_is_scanned_in_full(monkeypatch):
    """A wrong closed form (1 % off) disagrees with the dynamics where they are evaluated:
    every leg is reported failed and gives no bracket, and the roots of the whole pass are
    still the full scan's."""
    model, legs, evaluate, _, _ = _brackets({"preset": "odin"}, "compensate")
    right = drive_scan.closed_form_drives
    monkeypatch.setattr(drive_scan, "closed_form_drives", lambda *a: 1.01 * right(*a))
    lo, _, _, _, _, failed = drive_scan.closed_form_brackets(
        model, legs, evaluate, schedule.ROOT_SCAN_SAMPLES + 1, 1 << 16)
    assert failed == list(range(len(legs))) and lo.size == 0
    monkeypatch.setattr(schedule, "LEG_BATCH_POINTS", 3000)  # and the full scans in batches
    roots = schedule.legs_drive_roots(model, legs)
    monkeypatch.setattr(drive_scan, "qualifies", lambda *a: False)
    assert [r[0].tobytes() for r in roots] == [r[0].tobytes() for r in schedule.legs_drive_roots(model, legs)]
