"""ODIN's upload file flies what the shooting fit verified (odinc.report.tables,
``UPLOAD_DECIMALS``): the fit judges its schedule as computed, the vehicle flies the file's
text. Found by an attack: written with six decimals, a 600 s translation's file ended
73 mm and 0.27° from its planned end, while `compile` and `simulate` reported 1e-8 m.
"""

from __future__ import annotations

import io
import math

import numpy as np
from conftest import DEG, MM, mission

from odinc.compiler.pipeline import compile_mission
from odinc.flight.compare import leg_end_times
from odinc.integrate.controls import PiecewiseLinearControl
from odinc.integrate.kernel import simulate
from odinc.model.kinematics import rotation_from_euler, rotation_log
from odinc.report.tables import UPLOAD_DECIMALS, schedule_csv

#: An earth-frame translation of 300 s from a 30° yaw: the fit holds the heading with a yaw
#: moment of about 1e-4 N·m, and ODIN has no restoring moment in yaw.
LONG_LEG = [{"kind": "translate", "frame": "earth", "delta_m": [30, -7.5, 1.5],
             "duration_s": 300}]
START = {"position_m": [0, 0, 3], "attitude_deg": [0, 0, 30]}


def _read(text: str) -> tuple[np.ndarray, np.ndarray]:
    """The upload file's knot times (K,) and wrenches (6, K), as a reader of the file has
    them."""
    rows = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    return rows[:, 0], rows[:, 1:].T


def test_the_values_read_back_within_half_a_unit_of_the_last_decimal():
    """Closed form: a value written to d decimals reads back within 0.5·10⁻ᵈ of it (and
    within a few ulps of the decimal: 2⁻⁵² relative)."""
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.01, 3.0, 50))
    wrench = rng.normal(0.0, 1.0, (6, 50)) * 10.0 ** rng.integers(-9, 2, (6, 50))
    t_read, w_read = _read(schedule_csv(t, wrench))
    bound = 0.5 * 10.0 ** -UPLOAD_DECIMALS
    assert np.all(np.abs(t_read - t) <= bound + 4e-16 * np.abs(t))
    assert np.all(np.abs(w_read - wrench) <= bound + 4e-16 * np.abs(wrench))


def test_the_file_as_written_reaches_the_leg_end():
    """The file's text, read back and flown from the planned start with the integrator the
    fit uses, ends where the plan ends, within the required 1 mm and 0.05° (issue 9's
    bounds). Its yaw moment's rounding δN, held for the leg's T, turns the heading by about
    δN T² / (2 J_z) (J_z about 5 kg·m² with added inertia, the yaw drag negligible at these
    rates): up to 5e-7 N·m at six decimals is 0.26° at 300 s, the heading that turns the
    30 m move off by centimetres; at twelve decimals, 5e-13 N·m, it is 3e-7°."""
    compiled = compile_mission(mission(LONG_LEG, start=START,
                                       discretise={"method": "shooting"}),
                               coverage=False, allocate=False)
    sched = compiled.schedule
    t, wrench = _read(schedule_csv(sched.t_s, sched.wrench))
    position, attitude = compiled.plan.start_pose()
    end_s = float(leg_end_times(sched, compiled.plan)[0])
    run = simulate(compiled.model, PiecewiseLinearControl(t, wrench), end_s, position,
                   attitude, np.array([end_s]))
    rot, pos = compiled.plan.legs[0].end_pose()
    flown = rotation_from_euler(run.attitude_rad[:, -1])
    assert np.linalg.norm(run.position_m[:, -1] - pos) < 1 * MM
    assert math.degrees(np.linalg.norm(rotation_log(rot.T @ flown))) < 0.05 * DEG
