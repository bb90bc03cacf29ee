"""The paper's Strategies One to Three (Section 4, Tables 3-5) as odinc compiles them.

Where the paper's numbers depend on data it does not publish (the drag behind Tables
3-5), the tests check what is derivable (knot structure, durations, the settle plateau,
final poses) and the differences are documented in each mission file.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DEG, MM, NEWTON, SECOND

from odinc.compiler.pipeline import compile_mission
from odinc.model.kinematics import euler_from_rotation


def _final_pose(compiled):
    leg = compiled.plan.legs[-1]
    rot, pos = leg.end_pose()
    return pos, np.degrees(euler_from_rotation(rot))


def test_strategy_two_settle_plateau_is_the_hold_wrench(paper):
    """At pitch theta the hold wrench is -(f_r, m_r) with, for CG at the origin and CB at
    (0, 0, -h):  f_r = (W - B)(-sin theta, 0, cos theta),  m_r = (0, -h B sin theta, 0).
    With W = 1214.5 N, B = 1215.8 N, h = 0.007 m, theta = -20 deg:
    sigma_hold = (1.3 * 0.3420, 0, 1.3 * 0.9397, 0, 0.007 * 1215.8 * sin(-20 deg), 0)
               = (0.445, 0, 1.222, 0, -2.911, 0); Table 4 prints (0.45, 0, 1.2, 0, -2.91, 0).
    """
    c = compile_mission(paper("strategy2-top-survey").mission)
    th = math.radians(-20.0)
    expected = np.array([1.3 * -math.sin(th), 0, 1.3 * math.cos(th), 0, 0.007 * 1215.8 * math.sin(th), 0])
    settle = c.schedule.plateaus[0]
    np.testing.assert_allclose(settle.wrench, expected, atol=1e-9 * NEWTON)
    np.testing.assert_allclose(settle.wrench, [0.445, 0, 1.222, 0, -2.911, 0], atol=0.0006 * NEWTON)


def test_strategy_two_knots_as_table4(paper):
    """Table 4: 8 knots; the first at 0, 0.9, 5.9, 6.8 s; 38.6 s in all."""
    c = compile_mission(paper("strategy2-top-survey").mission)
    t = c.schedule.t_s
    assert t.size == 8
    np.testing.assert_allclose(t[:4], [0, 0.9, 5.9, 6.8], atol=1e-9 * SECOND)
    assert c.schedule.duration_s == pytest.approx(38.6, abs=1e-9)
    # The pitch moment is held through the whole translation, as in Table 4.
    np.testing.assert_allclose(c.schedule.wrench[4, 1:-1], -2.911, atol=0.001 * NEWTON)


def test_strategy_two_final_pose(paper):
    """eta_f = (-5, 0, 1.5, 0, -20, 0) (Section 4.2)."""
    pos, att = _final_pose(compile_mission(paper("strategy2-top-survey").mission))
    np.testing.assert_allclose(pos, [-5, 0, 1.5], atol=1e-9 * MM)
    np.testing.assert_allclose(att, [0, -20, 0], atol=1e-9 * DEG)


def test_strategy_one_structure(paper):
    """Table 3: five plateaus; 6.2 s of motion (read off Table 3, see the mission file) +
    6 ramps = 11.6 s; ends at eta_f = (0, 0, 4, 0, 0, 0).

    The surge-out and surge-back drives switch once each, the heave drive once, and the
    surge reverses at 3.1 s: breakpoints 0 < b_out < 3.1 < b_heave, b_back < 6.2.
    """
    c = compile_mission(paper("strategy1-semicircle").mission)
    assert len(c.schedule.plateaus) == 5
    assert c.schedule.duration_s == pytest.approx(6.2 + 6 * 0.9, abs=1e-9)
    assert 3.1 in np.round(c.breakpoints_s, 9)
    pos, att = _final_pose(c)
    np.testing.assert_allclose(pos, [0, 0, 4], atol=1e-9 * MM)
    np.testing.assert_allclose(att, [0, 0, 0], atol=1e-9 * DEG)
    # Heave pushes down first (+Z), then brakes (-Z); surge out pushes -X first.
    z = [p.wrench[2] for p in c.schedule.plateaus]
    x = [p.wrench[0] for p in c.schedule.plateaus]
    assert z[0] > 0 and z[-1] < 0 and x[0] < 0 and x[-1] < 0


def test_strategy_one_surge_column_is_table_3(paper):
    """Table 3's surge column: -32.7 N held from 0.9 to 2.8 s, 30.99 N from 3.7 to 4.9 s.

    Read off the table, the surge-out lasts 1.9 s + 1.2 s = 3.1 s of motion, the whole
    semi-circle 6.2 s (the mission file's header). The impulse means of a cubic 0.5 m surge
    out in 3.1 s on Table 1's vehicle (m + M_f = 193.8 kg, D = 231 kg/m) then come within
    1.5 % of the table's forces, and the knots within 0.05 s of its times. The heave column
    (30.04 / -24.56 N) is not reproducible from Table 1 (the file says why); not tested.
    """
    s = compile_mission(paper("strategy1-semicircle").mission).schedule
    x = [p.wrench[0] for p in s.plateaus]
    assert x[0] == pytest.approx(-32.7, rel=0.015)
    assert x[1] == pytest.approx(30.99, rel=0.015)
    np.testing.assert_allclose(s.t_s[1:5], [0.9, 2.8, 3.7, 4.9], atol=0.05 * SECOND)


def test_strategy_three_is_two_then_one(paper):
    """Concatenation through rest: the knots of Strategy Two (without its final ramp to
    zero) continue with one ramp into the semi-circle; sum T + (P + 1) ramps = 49.3 s."""
    c3 = compile_mission(paper("strategy3-concatenated").mission)
    c2 = compile_mission(paper("strategy2-top-survey").mission)
    n2 = c2.schedule.t_s.size - 1
    np.testing.assert_allclose(c3.schedule.t_s[:n2], c2.schedule.t_s[:n2], atol=1e-12)
    np.testing.assert_allclose(c3.schedule.wrench[:, :n2], c2.schedule.wrench[:, :n2], atol=1e-12)
    plateaus = len(c3.schedule.plateaus)
    assert plateaus == 8
    assert c3.schedule.duration_s == pytest.approx(5 + 30 + 6.2 + (plateaus + 1) * 0.9, abs=1e-9)
    pos, att = _final_pose(c3)
    np.testing.assert_allclose(pos, [-5, 0, 4], atol=1e-9 * MM)
    np.testing.assert_allclose(att, [0, -20, 0], atol=1e-9 * DEG)
