"""Example 1 of the paper: 5 m pure surge in 30 s (Eqs. 16-19, Table 2)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import NEWTON, SECOND, mission

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.schedule.continuous import leg_control


def eq17(t):
    """The paper's Eq. 17: sigma_1(t) = 7(11t^4 - 660t^3 + 9900t^2 - 16800t + 252000)/270000."""
    return 7.0 * (11 * t**4 - 660 * t**3 + 9900 * t**2 - 16800 * t + 252000) / 270000.0


@pytest.fixture(scope="module")
def compiled():
    from conftest import PAPER

    from odinc.mission.load import load_mission

    return compile_mission(load_mission(PAPER / "example1-surge.yaml").mission)


def test_continuous_control_is_eq17(compiled):
    """sigma_1 = D1 tau'^2 + m1 tau'' with tau = t^2(45 - t)/2700, D1 = 231, m1 = 196.

    tau' = t(30 - t)/900 and tau'' = (15 - t)/450, so
    sigma_1 = 231 t^2 (30 - t)^2 / 810000 + 196 (15 - t)/450, which expands to Eq. 17.
    The other five components vanish (no restoring, no rotation).
    """
    leg = compiled.plan.legs[0]
    t = np.linspace(0.0, 30.0, 301)
    sigma = leg_control(compiled.model, leg, t)
    assert np.max(np.abs(sigma[0] - eq17(t))) < 1e-9 * NEWTON
    assert np.max(np.abs(sigma[1:])) < 1e-12 * NEWTON


def test_breakpoint_is_the_root_of_eq17(compiled):
    """The drive changes sign once, at the real root of Eq. 17 inside (0, 30): 25.05 s."""
    roots = np.roots([11, -660, 9900, -16800, 252000])
    inside = [r.real for r in roots if abs(r.imag) < 1e-9 and 0 < r.real < 30]
    assert len(inside) == 1
    assert inside[0] == pytest.approx(25.05, abs=0.005)
    bps = compiled.breakpoints_s
    assert bps.size == 3
    assert abs(bps[1] - inside[0]) < 1e-9 * SECOND


def test_plateaus_are_the_interval_means_of_eq18(compiled):
    """s1 = (1/r) int_0^r sigma_1 and s2 = (1/(30 - r)) int_r^30 sigma_1 in closed form.

    With the antiderivative F(t) = 231/810000 (t^5/5 - 15 t^4 + 300 t^3)
    + 196/450 (15 t - t^2/2) of sigma_1, s1 = F(r)/r, s2 = (F(30) - F(r))/(30 - r).
    The paper rounds them to 9.98 N and -3.84 N.
    """
    r = compiled.breakpoints_s[1]

    def big_f(t):
        return 231 / 810000 * (t**5 / 5 - 15 * t**4 + 300 * t**3) + 196 / 450 * (15 * t - t**2 / 2)

    s1 = big_f(r) / r
    s2 = (big_f(30.0) - big_f(r)) / (30.0 - r)
    p = compiled.schedule.plateaus
    assert len(p) == 2
    assert abs(p[0].wrench[0] - s1) < 1e-9 * NEWTON
    assert abs(p[1].wrench[0] - s2) < 1e-9 * NEWTON
    assert abs(s1 - 9.98) < 0.005 * NEWTON
    assert abs(s2 - (-3.845)) < 0.0051 * NEWTON  # Table 2 prints -3.84, the text -3.85


def test_table2(compiled):
    """Table 2: 0 -> 0.9 (9.98) -> 25.95 (9.98) -> 26.85 (-3.84) -> 31.8 -> 32.7 (0)."""
    s = compiled.schedule
    np.testing.assert_allclose(s.t_s, [0, 0.9, 25.95, 26.85, 31.8, 32.7], atol=0.005 * SECOND)
    x = s.wrench[0]
    np.testing.assert_allclose(x, [0, 9.98, 9.98, -3.845, -3.845, 0], atol=0.0051 * NEWTON)
    assert np.all(s.wrench[1:] == 0.0)
    assert s.duration_s == pytest.approx(30 + 3 * 0.9, abs=1e-12)


def test_table1_mass_moves_the_first_plateau_by_about_a_centinewton():
    """With Table 1's m1 = 193.8 kg instead of Eq. 17's 196 kg the plateaus barely move.

    The inertial part of s1 is m1 tau'(r)/r = m1 * 0.1378 / 25.05, i.e. 2.2 kg less mass
    lowers s1 by about 0.012 N (and moves the root slightly).
    """
    m = mission(
        [{"kind": "translate", "delta_m": [5, 0, 0], "duration_s": 30}], restoring="ignore"
    )
    c = compile_mission(m)
    x = c.schedule.plateaus[0].wrench[0]
    assert 9.95 < x < 9.98
    assert abs(x - 9.98) < 0.03 * NEWTON
