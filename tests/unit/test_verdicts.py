"""odinc/cli/verdicts.py: a flight's verdicts on the command line, a line each: the flown
contact with the bulb, the Monte Carlo's contacts against --max-contact-probability, and the
--tolerance-* exceeded (the commands' exits: tests/unit/test_cli_simulate.py)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from odinc.cli.verdicts import (
    accepted_line,
    contact_line,
    monte_carlo_contact,
    runs_without_contact,
    tolerance_failures,
)
from odinc.flight.montecarlo import clopper_pearson_upper


def _flown(**survey):
    return SimpleNamespace(control_kind="pwc", flown_survey=None if not survey else
                           SimpleNamespace(**{"contact": True, "clearance_margin_m": 0.1,
                                              "clearance_t_s": 12.5, "clearance_to_hull": False,
                                              "clearance_position_m": [-3.0, 0.25, 2.0],
                                              **survey}))


def test_the_contact_line_says_how_close_when_and_where():
    assert contact_line(_flown()) is None  # no bulb
    assert contact_line(_flown(contact=False, clearance_min_m=0.5)) is None
    assert contact_line(_flown(clearance_min_m=-0.05)) == (
        "the flown (pwc) path overlaps the bulb by 0.050 m at t = 12.5 s (centre at (-3.000, "
        "0.250, 2.000) m); bulb.clearance_margin_m = 0.1 m")
    assert contact_line(_flown(clearance_min_m=0.04)).startswith(
        "the flown (pwc) path comes within 0.040 m of the bulb at t = 12.5 s")
    # Carried past the bulb towards the ship (found by an attack: a current did it unseen).
    assert contact_line(_flown(clearance_min_m=-2.0, clearance_to_hull=True)).startswith(
        "the flown (pwc) path overlaps the ship's hull by 2.000 m at t = 12.5 s")


def test_the_monte_carlos_contacts_fail_unless_their_bound_is_within_the_limit():
    """No Monte Carlo or no contact run: nothing. Contacts: refused, unless the 95 %
    Clopper-Pearson bound is at or below --max-contact-probability."""
    mc = SimpleNamespace(contact_runs=3, runs=200, contact_probability_upper95=0.0385,
                         clearance_margin_m=0.1)
    assert monte_carlo_contact(None, 0.5) is None
    assert monte_carlo_contact(SimpleNamespace(contact_runs=0), None) is None
    assert monte_carlo_contact(mc, 0.0385) is None and monte_carlo_contact(mc, 0.05) is None
    assert monte_carlo_contact(mc, 0.01) == (
        "3 of 200 Monte-Carlo runs fly closer to the bulb or the ship's hull than "
        "clearance_margin_m = 0.1 m; the "
        "95 % upper bound 0.0385 on the contact probability exceeds --max-contact-probability 0.01")
    assert monte_carlo_contact(mc, None).endswith(
        "clearance_margin_m = 0.1 m; upper 95 % bound on the contact probability 0.0385")


def test_the_tolerances_apply_to_the_final_error_or_the_monte_carlos_95th_percentile():
    """One flight: its final errors. A Monte Carlo: the 95th percentile (linear
    interpolation) of the runs' final errors, here of 0, 0.01, ..., 1 m: 0.95 m."""
    flight = SimpleNamespace(final_position_error_m=0.4,
                             final_attitude_error_rad=math.radians(2.0))
    assert tolerance_failures(flight, None, None, None) == []
    assert tolerance_failures(flight, None, 0.4, 2.5) == []  # at the tolerance: passes
    assert tolerance_failures(flight, None, 0.3, 1.0) == [
        "final position error 0.4 m exceeds --tolerance-m 0.3",
        "final attitude error 2 deg exceeds --tolerance-deg 1"]
    runs = np.linspace(0.0, 1.0, 101)
    mc = SimpleNamespace(final_position_error_m=runs, final_attitude_error_rad=np.radians(runs))
    (line,) = tolerance_failures(flight, mc, 0.9, 0.96)
    assert line == ("95th percentile (at the last leg end) of the final position error 0.95 m "
                    "exceeds --tolerance-m 0.9")


def test_a_refusal_prints_the_figure_above_the_limit_it_exceeds():
    """The bound 0.209742… was said to exceed --max-contact-probability 0.2097 as
    "0.2097 … exceeds … 0.2097" (found by an attack): the figure gets the digits it takes."""
    mc = SimpleNamespace(contact_runs=3, runs=300, clearance_margin_m=0.1,
                         contact_probability_upper95=0.20974201)
    line = monte_carlo_contact(mc, 0.2097)
    assert line is not None and line.endswith(
        "the 95 % upper bound 0.20974 on the contact probability exceeds "
        "--max-contact-probability 0.2097")
    flight = SimpleNamespace(final_position_error_m=0.30000004, final_attitude_error_rad=0.0)
    assert tolerance_failures(flight, None, 0.3, None) == [
        "final position error 0.30000004 m exceeds --tolerance-m 0.3"]


def test_a_limit_the_runs_cannot_show_fails_without_a_contact_run():
    """With --max-contact-probability P and no contact run, the bound of 0 in N runs is
    1 − 0.05^(1/N) (0.1391 for 20): above P the command fails, naming the runs that would
    show P, ln 0.05 / ln(1 − P) rounded up (2995 for 0.001; found by an attack: 20 runs said
    clear against P = 0.001). Accepted, the line says so."""
    mc = SimpleNamespace(contact_runs=0, runs=20, clearance_margin_m=0.1,
                         contact_probability_upper95=clopper_pearson_upper(0, 20))
    assert mc.contact_probability_upper95 == pytest.approx(1.0 - 0.05 ** (1 / 20), abs=1e-12)
    assert monte_carlo_contact(mc, 0.2) is None
    assert accepted_line(mc, 0.2) == ("accepted: the 95 % upper bound 0.1391 on the contact "
                                      "probability is within --max-contact-probability 0.2")
    assert accepted_line(mc, None) is None
    line = monte_carlo_contact(mc, 0.001)
    assert line == ("no Monte-Carlo run of 20 flies closer to the bulb or the ship's hull than "
                    "clearance_margin_m = 0.1 m, but the 95 % upper bound 0.1391 on the contact "
                    "probability exceeds --max-contact-probability 0.001: 2995 runs without "
                    "contact would show it")
    for p in (0.001, 0.0149, 0.05, 0.5, 0.9, 1e-6):
        n = runs_without_contact(p)
        assert n == math.ceil(math.log(0.05) / math.log(1 - p))
        assert clopper_pearson_upper(0, n) <= p < clopper_pearson_upper(0, n - 1)
    assert runs_without_contact(1.0) == 1
    # A P no Monte Carlo here can show: said, not an internal error (a review found P =
    # 1e-30 crashed in scipy, 1e-320 in math.ceil of inf).
    assert runs_without_contact(1e-30) == pytest.approx(2.9957e30, rel=1e-4)
    assert runs_without_contact(1e-320) == math.inf
    assert monte_carlo_contact(mc, 1e-30).endswith(
        "it takes 3e+30 runs without contact, more than --monte-carlo allows (1000000)")
    assert monte_carlo_contact(mc, 1e-320).endswith("no number of runs shows a P this small")
