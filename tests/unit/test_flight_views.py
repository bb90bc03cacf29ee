"""odinc/report/flight_views.py: the simulate views of a Flight and a MonteCarloFlight
(text, JSON, CSV) and the helpers of the plots' control panels.

The text and number views are checked on a flight made by hand (three samples whose
errors are known); the views that read a comparison with the plan on Example 1 flown
(one surge, cached for the module) and a Monte Carlo of four runs of it.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import MM, PAPER, compiled_shipped
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.flight.fly import Flight, Perturbation, fly
from odinc.flight.montecarlo import PERCENTILES, fly_monte_carlo, percentiles
from odinc.integrate.dop853 import IntegrationStats
from odinc.report.flight_views import (
    _aligned,
    _split_outside_parentheses,
    comparison_text,
    flight_csv,
    flight_json,
    flight_text,
    length_text,
    monte_carlo_csv,
    monte_carlo_json,
    monte_carlo_text,
    monte_carlo_verdict,
    parse_control_names,
    perturbation_json,
    perturbation_text,
    relevant_controls,
)


def _flight(**changes) -> Flight:
    """Three samples 1 s apart: the plan surges 1 m; the flight ends 20 mm ahead of it and
    2° off in yaw; X pushes 10 N, then −0, then −5 N."""
    t = np.array([0.0, 1.0, 2.0])
    planned = np.zeros((6, 3))
    planned[0] = [0.0, 0.5, 1.0]
    simulated = planned.copy()
    simulated[0] += [0.0, 0.01, 0.02]
    simulated[5] = [0.0, 0.0, math.radians(2.0)]
    control = np.zeros((6, 3))
    control[0] = [10.0, -0.0, -5.0]
    data = {"control_kind": "pwc", "perturbation": Perturbation(), "duration_s": 2.0, "plan_duration_s": 2.0,
                "t_s": t, "planned": planned, "simulated": simulated, "velocity": np.zeros((6, 3)), "control": control,
                "position_error_m": np.abs(simulated[0] - planned[0]),
                "attitude_error_rad": simulated[3:] - planned[3:],
                "stats": IntegrationStats(steps=3, rejected_steps=1, rhs_evaluations=40)}
    return Flight(**{**data, **changes})


@pytest.fixture(scope="module")
def example1():
    compiled = compiled_shipped(PAPER / "example1-surge.yaml")
    return compiled, fly(compiled, "pwc")


# --- a flight made by hand -----------------------------------------------------------------------
def test_flight_json_of_known_errors():
    data = flight_json(_flight(), "probe")
    assert data["final_error_components"] == {"position_m": [0.02, 0.0, 0.0], "attitude_deg": [0.0, 0.0, 2.0]}
    assert data["final_error"] == {"position_m": 0.02, "attitude_deg": 2.0}
    assert data["max_error"] == {"position_m": 0.02, "attitude_deg": 2.0}
    assert data["max_error_t_s"] == {"position_m": 2.0, "attitude_deg": 2.0}
    assert data["integrator"] == {"method": "DOP853", "steps": 3, "rejected_steps": 1, "rhs_evaluations": 40}
    assert flight_json(_flight(), "probe", rtol=1e-9)["integrator"]["atol"] == 1e-9
    assert data["samples"] == 3 and data["notes"] == [] and "leg_ends" not in data  # no comparison


def test_flight_text_of_known_errors():
    lines = flight_text(_flight(notes=("a note",)), "probe").splitlines()
    assert lines[0] == "probe: pwc control (impulse schedule), 2 s flown (plan 2 s)"
    assert lines[1] == "  vehicle     nominal vehicle; open loop"
    assert lines[4] == "  simulated     1.0200   0.0000   0.0000      0.000       0.000     2.000"
    assert "  final error 20.000 mm, 2 deg (yaw) (after the release)" in lines
    assert lines[-2:] == ["  integrator  DOP853, 3 steps (1 rejected or redone), 40 evaluations of the dynamics",
                          "  note: a note"]


def test_flight_csv_has_a_column_per_name_and_a_row_per_sample():
    rows = list(csv.reader(io.StringIO(flight_csv(_flight()))))
    header = rows[0]
    assert len(header) == 21 and header[:2] == ["t_s", "planned_x_m"] and header[6] == "planned_psi_deg"
    assert header[13:19] == ["X_n", "Y_n", "Z_n", "K_n_m", "M_n_m", "N_n_m"]
    assert header[-2:] == ["position_error_m", "attitude_error_deg"]
    last = dict(zip(header, rows[-1]))
    assert (last["t_s"], last["simulated_x_m"], last["simulated_psi_deg"], last["X_n"]) == ("2", "1.02", "2", "-5")
    assert last["position_error_m"] == "0.02" and len(rows) == 4
    assert rows[2][13] == "0"  # −0 N written 0


@pytest.mark.parametrize("perturbation, text", [
    (Perturbation(), "nominal vehicle; open loop"),
    (Perturbation(drag_scale=1.2), "vehicle perturbed: drag x1.2; open loop"),
    (Perturbation(added_mass_scale=(1, 1, 1, 2, 2, 2)), "vehicle perturbed: added mass x(1, 1, 1, 2, 2, 2); open loop"),
    (Perturbation(yaw_offset_rad=math.radians(-5)), "vehicle perturbed: initial yaw offset -5 deg; open loop"),
    (Perturbation(current_earth_m_s=(0.05, 0, 0), start_over_ground=True),
     "vehicle perturbed: current (0.05, 0, 0) m/s, started at rest over the ground; open loop"),
    (Perturbation(yaw_pd=(20, 5)), "nominal vehicle; yaw PD on (kp 20 N m/rad, kd 5 N m s/rad)"),
    (Perturbation(feedback=SimpleNamespace(names=("depth", "yaw"))),
     "nominal vehicle; on-board loops depth, yaw tracking the reference"),
])
def test_the_perturbation_in_one_line(perturbation, text):
    assert perturbation_text(_flight(perturbation=perturbation)) == text


def test_the_perturbation_in_json_is_in_degrees():
    data = perturbation_json(_flight(perturbation=Perturbation(yaw_offset_rad=math.pi / 6, yaw_pd=(20, 5))))
    assert data["yaw_offset_deg"] == 30.0 and data["drag_scale"] == [1.0] * 6
    assert data["yaw_pd"] == {"kp_n_m_per_rad": 20.0, "kd_n_m_s_per_rad": 5.0}
    assert perturbation_json(_flight())["yaw_pd"] is None


@pytest.mark.parametrize("metres, text", [
    (12.3456, "12.346 m"), (0.1, "0.100 m"), (0.0999, "99.900 mm"), (1e-4, "0.100 mm"),
    (9.9e-5, "9.90e-05 m"), (3.2e-9, "3.20e-09 m"), (0.0, "0 m"),
])
def test_a_length_from_metres_down_to_nanometres(metres, text):
    assert length_text(metres) == text


def test_control_names_are_one_to_three_distinct_components():
    assert parse_control_names("X") == (0,) and parse_control_names(" x, z,M") == (0, 2, 4)
    for bad in ("", "X,Y,Z,K", "X,X", "Q", "X;Y"):
        with pytest.raises(ValueError, match="expected 1 to 3 distinct names from X,Y,Z,K,M,N separated by commas"):
            parse_control_names(bad)


def test_the_relevant_controls_are_the_largest_peaks_in_sname_order():
    """Peaks |X| 3, |Z| 7, |N| 5 (a negative peak counts by its size): Z, N, X in that
    order of size, returned as X, Z, N; components within 1e-9 of zero only fill up."""
    control = np.zeros((6, 4))
    control[0, 1], control[2, 3], control[5, 0] = 3.0, -7.0, 5.0
    control[1, 2] = 1e-10
    assert relevant_controls(control) == (0, 2, 5)
    assert relevant_controls(control, count=2) == (2, 5)
    assert relevant_controls(np.zeros((6, 3))) == (0, 1, 2)
    only_m = np.zeros((6, 2))
    only_m[4] = [0.0, -0.5]
    assert relevant_controls(only_m) == (0, 1, 4)
    only_m[5] = [1e-10, 0.0]  # round-off fills up too, before the exact zeros
    assert relevant_controls(only_m) == (0, 4, 5)


def test_splitting_keeps_what_is_inside_parentheses_whole():
    assert _split_outside_parentheses("a, b (1, (2, 3)), c", ", ") == ["a", "b (1, (2, 3))", "c"]
    assert _split_outside_parentheses("no separator", "; ") == ["no separator"]


WORDS = st.text(alphabet="abcdefgh", min_size=1, max_size=18)
PIECES = st.lists(st.one_of(WORDS, st.builds(lambda a, b: f"({a}, {b})", WORDS, WORDS)), min_size=1, max_size=4)
GROUPS = st.lists(PIECES.map(", ".join), min_size=1, max_size=6).map("; ".join)


@settings(max_examples=60, deadline=None)
@given(GROUPS)
def test_a_long_summary_line_is_broken_at_its_separators_under_the_value_column(value):
    """Joined back with single spaces the lines are the line; each continuation starts at
    the value column (14); each line fits 100 columns (every piece here does)."""
    line = "  leg ends    " + value
    out = _aligned(["head", line])
    assert out[0] == "head"
    assert " ".join(part.strip() for part in out[1:]) == line.strip()
    assert all(part.startswith(" " * 14) and part[14] != " " for part in out[2:])
    assert all(len(part) <= 100 for part in out[1:]), out
    if len(line) <= 100:
        assert out[1:] == [line]


# --- Example 1 flown ---------------------------------------------------------------------------
def test_the_comparison_lines_of_one_leg(example1):
    _, flight = example1
    lines = comparison_text(flight)
    c = flight.comparison
    assert len(lines) == 3 and lines[0].startswith(
        f"  leg ends    1 leg: worst {length_text(c.leg_ends[0].position_error_m)} at surge-5m (legs[0])")
    assert lines[2].startswith(f"  release     {c.release.duration_s:g} s after the last leg end")
    assert comparison_text(_flight()) == []


def test_flight_json_of_a_flight_compared_with_its_plan(example1):
    compiled, flight = example1
    data = flight_json(flight, "example1-surge")
    assert data["planned_final"]["position_m"] == pytest.approx([5.0, 0.0, 0.0], abs=1e-6 * MM)
    assert data["final_error"]["position_m"] == pytest.approx(flight.final_position_error_m, rel=1e-8)
    assert [e["leg"] for e in data["leg_ends"]] == ["surge-5m (legs[0])"]
    assert data["tracking"]["path_deviation_m"] == pytest.approx(flight.comparison.tracking.path_deviation_m)
    assert data["duration_s"] == pytest.approx(compiled.schedule.duration_s) and data["method"] == "impulse"
    assert "flown_coverage" not in data  # no bulb


@pytest.fixture(scope="module")
def monte_carlo(example1):
    return fly_monte_carlo(example1[0], runs=4, seed=3)


def test_the_monte_carlo_json_is_the_percentiles_of_the_runs(monte_carlo):
    mc = monte_carlo
    data = monte_carlo_json(mc, rtol=1e-8)
    assert (data["runs"], data["seed"], data["percentiles"]) == (4, 3, list(PERCENTILES))
    assert data["final_error"]["position_m"] == pytest.approx(percentiles(mc.final_position_error_m).tolist())
    assert data["final_error"]["attitude_deg"] == pytest.approx(
        np.degrees(percentiles(mc.final_attitude_error_rad)).tolist())
    assert data["integrator"]["rtol"] == 1e-8 and data["samples"] == mc.t_s.size
    assert "clearance_min_m" not in data and "saturated_fraction" not in data


def test_the_monte_carlo_csv_has_a_row_per_run(monte_carlo):
    mc = monte_carlo
    rows = list(csv.reader(io.StringIO(monte_carlo_csv(mc))))
    assert len(rows[0]) == 1 + 6 + 6 + 1 + 3 + 4 + 3 and [r[0] for r in rows[1:]] == ["0", "1", "2", "3"]
    column = dict(zip(rows[0], zip(*rows[1:])))
    assert [float(v) for v in column["drag_scale_2"]] == pytest.approx(mc.drag_factor[1], rel=1e-9)
    assert [float(v) for v in column["yaw_offset_deg"]] == pytest.approx(np.degrees(mc.yaw_offset_rad), rel=1e-9)
    assert [float(v) for v in column["final_position_error_m"]] == pytest.approx(mc.final_position_error_m, rel=1e-9)


def test_the_monte_carlo_text_and_verdict_without_a_bulb(monte_carlo):
    mc = monte_carlo
    lines = monte_carlo_text(mc).splitlines()
    assert lines[0] == "monte carlo: 4 runs, seed 3"
    assert lines[3] == "  " + " " * 24 + "       5 %      50 %      95 %"
    p = percentiles(mc.final_position_error_m)
    assert lines[4] == "  final position (m)      " + "".join(f"{v:>10.4f}" for v in p)
    assert not any("clearance" in line for line in lines)
    dev = percentiles(mc.path_deviation_m)[2]
    assert monte_carlo_verdict(mc) == (f"verdict: 95 % of the 4 runs keep within {dev:.3f} m of the planned "
                                       "path (no bulb)")


def test_the_verdict_with_a_bulb_counts_the_contacts(monte_carlo):
    """One run of four passes within the 0.1 m margin: CONTACT, its Clopper-Pearson bound;
    the closest approach is on the second leg in three runs."""
    mc = dataclasses.replace(monte_carlo, clearance_min_m=np.array([0.3, 0.05, 0.2, 0.4]),
                             clearance_leg=np.array([1, 0, 1, 1]), clearance_margin_m=0.1,
                             leg_labels=("arc (legs[0])", "pass (legs[1])"))
    low = percentiles(mc.clearance_min_m)[0]
    verdict = monte_carlo_verdict(mc)
    assert verdict.startswith(f"verdict: CONTACT: 1 of 4 runs closer than the 0.1 m margin (contact probability <= "
                              f"{mc.contact_probability_upper95:.3g} at 95 %); 5th-percentile clearance {low:.3f} m, "
                              "closest most often on pass (legs[1]);")
    data = monte_carlo_json(mc)
    assert data["contact_runs"] == 1 and data["closest_approach_leg"] == {"leg": "pass (legs[1])", "runs": 3}
    assert data["clearance_min_m"] == pytest.approx(percentiles(mc.clearance_min_m).tolist())
    clear = dataclasses.replace(mc, clearance_min_m=np.array([0.3, 0.15, 0.2, 0.4]))
    assert monte_carlo_verdict(clear).startswith("verdict: clear: 0 of 4 runs closer than the 0.1 m margin")
    assert any(line.startswith("  clearance min (m)") for line in monte_carlo_text(mc).splitlines())
