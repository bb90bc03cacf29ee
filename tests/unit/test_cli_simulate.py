"""odinc.cli.simulate: ``odinc simulate``, its options checked into one SimulateOptions
before any work (simulate_options), the on-board loops and the Monte Carlo's presets as
the command applies them, the contact verdicts and exit codes, the tolerance check and
the JSON report."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import DEG, MM, PAPER, ROOT, unwrapped
from typer.testing import CliRunner

from odinc.cli.app import app
from odinc.cli.simulate import MAX_TOLERANCE, simulate_options
from odinc.cli.usage import OptionError
from odinc.integrate.defaults import (
    MAX_CURRENT_M_S,
    MAX_MONTE_CARLO_RUNS,
    MAX_SCALE,
    SPREADS,
    UNCERTAINTY_PRESETS,
)

SURGE = str(ROOT / "missions" / "paper" / "example1-surge.yaml")
BULB3 = str(ROOT / "missions" / "bulb" / "strategy3-concatenated.yaml")
EX1 = PAPER / "example1-surge.yaml"
NO_SPREADS = {"drag_log_sd": None, "added_mass_sd": None, "yaw_sd_rad": None,
              "current_sd_m_s": None}


def invoke(*args):
    return CliRunner().invoke(app, ["simulate", *map(str, args)])


def _mission(tmp_path: Path, feedback: str) -> Path:
    path = tmp_path / "m.yaml"
    path.write_text("odinc: 1\nvehicle: odin\ndiscretise: {method: impulse}\n"
                    f"feedback:\n{feedback}"
                    "legs:\n  - {kind: translate, delta_m: [1, 0, 0], duration_s: 10}\n")
    return path


@pytest.mark.parametrize("args, message", [
    (["--feedback", "depth,heading"], ("unknown loop 'heading': expected none or a comma list of "
                                      "depth, roll, pitch, yaw, position")),
    (["--feedback", "position"], "the position loop needs its fix's rate"),
    (["--feedback", "depth", "--position-fix-hz", "1"], "only with the position loop on"),
    (["--feedback", "position", "--position-fix-hz", "0"], "--position-fix-hz: expected a finite"),
    (["--feedback", "position", "--position-fix-hz", "nan"], "--position-fix-hz: expected a finite"),
    (["--uncertainty", "lagoon"], "--uncertainty: 'lagoon' is not one of pool, harbour, none"),
    (["--max-contact-probability", "0.1"], "only with --monte-carlo N"),
    # The preset sets only the Monte Carlo's draws: a single flight was byte for byte the
    # same with it (found by an attack).
    (["--uncertainty", "harbour"], "--uncertainty: only with --monte-carlo N"),
    (["--uncertainty", "pool"], "--uncertainty: only with --monte-carlo N"),
    # --yaw-pd holds the start yaw, the yaw loop tracks the reference's: on a 45° turn they
    # fought and the leg ended 35° off, exit 0 (found by an attack).
    (["--feedback", "yaw,depth", "--yaw-pd", "20,20"],
     "--yaw-pd: not with the yaw loop on (--feedback): the two would fight"),
    (["--monte-carlo", "2", "--max-contact-probability", "1.5"], "--max-contact-probability"),
    # Contacts are with the bulb: without one both were accepted and did nothing (found by
    # an attack).
    (["--allow-contact"], "--allow-contact: only for a mission with a bulb: example1-surge has none"),
    (["--monte-carlo", "2", "--max-contact-probability", "0.1"],
     "--max-contact-probability: only for a mission with a bulb"),
    # Accepted and doing nothing (found by an attack): P = 0 no runs can show, P beside
    # --allow-contact (which accepts every contact), the start over the ground in still water.
    (["--monte-carlo", "2", "--max-contact-probability", "0"],
     "--max-contact-probability: expected P above 0"),
    (["--monte-carlo", "2", "--max-contact-probability", "0.1", "--allow-contact"],
     "--max-contact-probability: not with --allow-contact"),
    (["--start-over-ground"], "--start-over-ground: only in a current"),
    (["--start-over-ground", "--monte-carlo", "2", "--mc-current-sd-m-s", "0"],
     "--start-over-ground: only in a current"),
    (["--yaw-pd", "0,0"], "--yaw-pd: kp = kd = 0 holds nothing"),
])
def test_bad_options_exit_2_and_write_nothing(tmp_path, args, message):
    csv = tmp_path / "out.csv"
    r = invoke(SURGE, *args, "--csv", csv)
    assert r.exit_code == 2, r.output
    assert message in unwrapped(r.output)
    assert "Traceback" not in r.output
    assert not csv.exists()


def test_the_mission_section_turns_its_loops_on_and_the_option_overrides_it(tmp_path):
    path = _mission(tmp_path, "  loops: [depth, yaw]\n  yaw: {kp_n_m_per_rad: 4, "
                              "kd_n_m_s_per_rad: 6, rate_hz: 4}\n")
    on = json.loads(invoke(path, "--format", "json").output)
    assert on["feedback"]["loops"] == ["depth", "yaw"]
    assert on["feedback"]["yaw"]["kp_n_m_per_rad"] == 4 and on["feedback"]["yaw"]["rate_hz"] == 4
    assert on["start"] == "at rest relative to the water"
    off = json.loads(invoke(path, "--format", "json", "--feedback", "none").output)
    assert off["feedback"] == {"loops": []}
    # Nominal: the loops track the nominal flight and add nothing.
    assert on["final_error"]["position_m"] == pytest.approx(off["final_error"]["position_m"],
                                                            abs=1e-5)


def test_the_monte_carlo_counts_contacts_and_exits_1_unless_allowed(tmp_path):
    """... and ``--mc-csv`` holds every run's figures that the report's percentiles and
    contact count come from (it had the draws and four errors only, so neither the count nor
    the clearances could be traced to a run; found by an attack)."""
    args = [BULB3, "--monte-carlo", "40", "--seed", "7", "--format", "json"]
    r = invoke(*args)
    assert r.exit_code == 1
    assert "Monte-Carlo runs fly closer to the bulb or the ship's hull than clearance_margin_m" in unwrapped(
        r.output)
    allowed = invoke(*args, "--allow-contact", "--mc-csv", tmp_path / "runs.csv")
    assert allowed.exit_code == 0, allowed.output
    mc = json.loads(allowed.output)["monte_carlo"]
    import csv

    runs = list(csv.DictReader((tmp_path / "runs.csv").open(encoding="utf-8", newline="")))
    assert len(runs) == 40
    assert sum(int(row["contact"]) for row in runs) == mc["contact_runs"]
    for row in runs:
        assert (float(row["clearance_min_m"]) < mc["clearance_margin_m"]) == (row["contact"] == "1")
    for key, column in (("clearance_min_m", "clearance_min_m"),
                        ("path_deviation_m", "path_deviation_m")):
        values = np.array([float(row[column]) for row in runs])
        low, _, high = mc[key]
        assert values.min() - 1e-9 <= low <= high <= values.max() + 1e-9
    depth = np.array([float(row["final_depth_error_m"]) for row in runs])
    assert mc["final_error"]["depth_m"][1] == pytest.approx(np.median(depth), rel=1e-6)
    closest = mc["closest_approach_leg"]
    assert sum(row["closest_leg"] == closest["leg"] for row in runs) == closest["runs"]
    assert mc["uncertainty"] == "pool" and mc["feedback"] == {"loops": []}
    assert mc["contact_runs"] > 0
    assert 0.0 < mc["contact_probability_upper95"] < 1.0
    assert set(mc["final_error"]) >= {"depth_m", "horizontal_m", "position_m", "attitude_deg"}
    assert len(mc["path_deviation_m"]) == 3 and len(mc["clearance_min_m"]) == 3
    assert mc["closest_approach_leg"]["runs"] >= 1
    bound = mc["contact_probability_upper95"]
    assert invoke(*args, "--max-contact-probability", str(bound)).exit_code == 0
    assert invoke(*args, "--max-contact-probability", str(bound * 0.9)).exit_code == 1


def test_a_monte_carlo_refused_for_its_contacts_reports_whole_and_judges_the_tolerance():
    """Refused for its contacts (exit 1, no file written), the Monte Carlo's report is the
    whole one in both formats: the JSON said ``"tolerance": {"passed": true}`` with a 95th
    percentile 100 times over ``--tolerance-m``, and the text had the percentiles without
    the flight or the verdict (found by an attack)."""
    args = [BULB3, "--monte-carlo", "20", "--seed", "1", "--tolerance-m", "0.01"]
    r = invoke(*args, "--format", "json")
    assert r.exit_code == 1
    data = json.loads(r.stdout)
    assert data["monte_carlo"]["contact_runs"] > 0
    assert data["monte_carlo"]["final_error"]["position_m"][2] > 0.01
    assert data["tolerance"]["passed"] is False
    assert "exceeds --tolerance-m 0.01" in unwrapped(r.stderr)
    text = invoke(*args)
    assert text.exit_code == 1
    assert text.stdout.startswith("bulb-strategy3-concatenated: pwc control")
    assert "monte carlo" in text.stdout and "verdict: CONTACT" in unwrapped(text.stdout)


def test_a_current_that_carries_the_vehicle_into_the_ship_is_a_contact(tmp_path):
    """The flown clearance is to the ship: the bulb and the hull it joins. A hold 1 m ahead
    of the pool bulb's hull plane (x = 1 m) in 0.05 m/s towards it drifts c·T over the
    flight's T s (the vehicle starts at rest in the water): the hull's gap ends at
    1 − 0.05 T − 0.32 m, 2 m into the ship for a 60 s hold. It was reported clear at the
    bulb's 0.430 m, and a Monte Carlo of such runs counted no contact (found by an attack)."""
    path = tmp_path / "hull.yaml"
    path.write_text("odinc: 1\nvehicle: odin\nbulb: pool_scale\nstart: {position_m: [0, 0, 1.5]}\n"
                    "discretise: {method: impulse}\nlegs:\n  - {kind: hold, duration_s: 60}\n")
    current = ["--current-m-s", "0.05,0,0"]
    r = invoke(path, *current)
    assert r.exit_code == 1
    assert "overlaps the ship's hull by" in unwrapped(r.stderr)
    data = json.loads(invoke(path, *current, "--allow-contact", "--format", "json").stdout)
    assert data["flown_clearance_to"] == "hull"
    assert data["flown_clearance_min_m"] == pytest.approx(1 - 0.05 * data["duration_s"] - 0.32,
                                                          abs=1 * MM)
    mc = json.loads(invoke(path, *current, "--monte-carlo", "8", "--seed", "1", "--uncertainty",
                           "none", "--allow-contact", "--format", "json").stdout)["monte_carlo"]
    assert mc["contact_runs"] == 8
    # Refused, the Monte Carlo whose nominal flight is in contact still reports whole and
    # judges the tolerance (its runs were flown and thrown away, stdout empty: a review).
    refused = invoke(path, *current, "--monte-carlo", "8", "--seed", "1", "--uncertainty", "none",
                     "--tolerance-m", "0.001", "--format", "json")
    assert refused.exit_code == 1
    data = json.loads(refused.stdout)
    assert data["monte_carlo"]["contact_runs"] == 8 and data["tolerance"]["passed"] is False
    assert "overlaps the ship's hull" in unwrapped(refused.stderr)


def test_presets_set_the_spreads_and_options_override_one():
    base = [SURGE, "--monte-carlo", "3", "--seed", "1", "--format", "json"]
    pool = json.loads(invoke(*base).output)["monte_carlo"]["distributions"]
    harbour = json.loads(invoke(*base, "--uncertainty", "harbour",
                                "--mc-drag-sd", "0.05").output)["monte_carlo"]
    assert pool["current_m_s"]["sd"] == 0.005 and harbour["uncertainty"] == "harbour"
    assert harbour["distributions"]["current_m_s"]["sd"] == 0.1
    assert harbour["distributions"]["drag_scale"]["log_sd"] == 0.05
    # none: every run is the nominal vehicle (the impulse schedule's own 0.335 m miss).
    none = json.loads(invoke(*base, "--uncertainty", "none").output)["monte_carlo"]
    low, _, high = none["final_error"]["position_m"]
    assert high - low < 1e-6 and high == pytest.approx(0.3352, abs=1e-3)


# --- simulate_options: the options checked, no flight ------------------------------------------
def _options(mission: Path = EX1, **given):
    """simulate_options with the command's defaults, ``given`` replacing some."""
    args = {"plot": None, "plot_controls": None, "csv_file": None, "tolerance_m": None,
            "tolerance_deg": None, "drag_scale": "1", "added_mass_scale": "1",
            "yaw_offset_deg": 0.0, "current_m_s": None, "yaw_pd": None, "monte_carlo": None,
            "seed": None, "spreads": dict(NO_SPREADS), "mc_csv": None, "workers": 1}
    args.update(given)
    return simulate_options(mission, **args)


def _refused(**given) -> str:
    with pytest.raises(OptionError) as info:
        _options(**given)
    return str(info.value)


def test_the_defaults_are_the_nominal_vehicle_flown_once():
    opts = _options()
    p = opts.perturbation
    assert p.drag_scale.tolist() == p.added_mass_scale.tolist() == [1.0] * 6
    assert p.yaw_offset_rad == 0.0
    assert p.current_earth_m_s.tolist() == [0.0, 0.0, 0.0] and p.yaw_pd is None
    assert not p.start_over_ground
    assert (opts.runs, opts.seed, opts.spread, opts.workers, opts.executor) == (None, None, None,
                                                                                1, None)
    assert (opts.uncertainty, opts.max_contact_probability, opts.plot_controls) == ("pool", None,
                                                                                    None)


def test_the_perturbation_options_in_si():
    """Six drag factors as given, one added-mass factor for all six, the yaw offset in radians,
    the current in the earth frame, the yaw PD's two gains."""
    p = _options(drag_scale="1,2,3,4,5,6", added_mass_scale="0.5", yaw_offset_deg=-30.0,
                 current_m_s="0.1, -0.2, 0", yaw_pd="20,5", start_over_ground=True).perturbation
    assert p.drag_scale.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert p.added_mass_scale.tolist() == [0.5] * 6
    assert math.degrees(p.yaw_offset_rad) == pytest.approx(-30.0, abs=1e-12 * DEG)
    assert p.current_earth_m_s.tolist() == [0.1, -0.2, 0.0] and p.yaw_pd == (20.0, 5.0)
    assert p.start_over_ground


@pytest.mark.parametrize("given, message", [
    ({"drag_scale": "1,2"}, "--drag-scale: expected 1 or 6 finite numbers (factors on D1..D6)"),
    ({"drag_scale": "-1"}, f"--drag-scale: expected a finite value in [0, {MAX_SCALE:g}], got -1"),
    ({"added_mass_scale": "1,1,1,1,1,101"},
     f"--added-mass-scale: expected a finite value in [0, {MAX_SCALE:g}], got 101"),
    ({"yaw_offset_deg": 180.5}, "--yaw-offset-deg: expected a finite value in [-180, 180] deg"),
    ({"current_m_s": "0,0"}, "--current-m-s: expected 3 finite numbers X,Y,Z"),
    ({"current_m_s": f"0,{MAX_CURRENT_M_S * 1.01},0"},
     f"--current-m-s: expected a finite value in [-{MAX_CURRENT_M_S:g}, {MAX_CURRENT_M_S:g}] m/s"),
    ({"yaw_pd": "20"}, "--yaw-pd: expected 2 finite numbers KP,KD"),
    ({"yaw_pd": "20,-1"}, "--yaw-pd: expected a finite value in [0, 100000], got -1"),
    ({"tolerance_m": -0.1}, f"--tolerance-m: expected a finite value in [0, {MAX_TOLERANCE:g}] m"),
    ({"tolerance_deg": math.inf}, "--tolerance-deg: expected a finite value in [0, 1e+06] deg"),
    ({"plot_controls": "X,Z"}, "--plot-controls: only with --plot"),
    ({"plot_controls": "X,Q", "plot": Path("p.png")},
     "--plot-controls: expected 1 to 3 distinct names from X,Y,Z,K,M,N"),
    ({"monte_carlo": 0},
     f"--monte-carlo: expected a number of runs in [1, {MAX_MONTE_CARLO_RUNS}], got 0"),
    ({"monte_carlo": 2, "seed": -1}, "--seed: expected a whole number in [0, 2**63), got -1"),
    ({"monte_carlo": 2, "seed": 2**63}, "--seed: expected a whole number in [0, 2**63)"),
    ({"seed": 1}, "--seed: only with --monte-carlo N"),
    ({"mc_csv": Path("mc.csv")}, "--mc-csv: only with --monte-carlo N"),
    ({"spreads": {**NO_SPREADS, "yaw_sd_rad": 1.0}}, "--mc-yaw-sd-deg: only with --monte-carlo N"),
    ({"monte_carlo": 2, "spreads": {**NO_SPREADS, "drag_log_sd": 2.5}},
     "--mc-drag-sd: expected a finite value in [0, 2], got 2.5"),
    ({"monte_carlo": 2, "max_contact_probability": -0.1},
     "--max-contact-probability: expected a finite value in [0, 1], got -0.1"),
    ({"workers": 0}, "--workers: expected a number of processes in [1, 64], got 0"),
    ({"plot": Path("p.jpg")}, "--plot: expected a file name ending in .png, got 'p.jpg'"),
])
def test_each_bad_value_is_refused_naming_its_option(given, message):
    assert _refused(**given).startswith(message)


def test_the_first_bad_option_in_the_order_of_the_checks_is_reported():
    """The perturbation's first, then the plot's, the tolerances, the Monte Carlo's, the
    workers, the files."""
    assert _refused(drag_scale="-1", seed=1, workers=0).startswith("--drag-scale: ")
    assert _refused(tolerance_m=-1.0, seed=1, workers=0).startswith("--tolerance-m: ")
    assert _refused(seed=1, workers=0).startswith("--seed: ")
    assert _refused(workers=0, plot=Path("p.jpg")).startswith("--workers: ")


def test_the_spread_is_the_presets_each_option_given_overriding_its_value():
    """pool: the preset's values (SI); --mc-yaw-sd-deg 2 overrides the yaw sd, in radians;
    the harbour preset's current; runs and seed kept."""
    pool = _options(monte_carlo=10, seed=3)
    preset = UNCERTAINTY_PRESETS["pool"]
    assert (pool.runs, pool.seed) == (10, 3)
    assert (pool.spread.drag_log_sd, pool.spread.added_mass_sd, pool.spread.yaw_sd_rad,
            pool.spread.current_sd_m_s) == (preset.drag_log_sd, preset.added_mass_sd,
                                            preset.yaw_sd_rad, preset.current_sd_m_s)
    mixed = _options(monte_carlo=10, uncertainty="harbour",
                     spreads={**NO_SPREADS, "yaw_sd_rad": 2.0}).spread
    assert mixed.yaw_sd_rad == pytest.approx(math.radians(2.0), rel=1e-15)
    assert mixed.current_sd_m_s == UNCERTAINTY_PRESETS["harbour"].current_sd_m_s
    top = SPREADS["yaw_sd_rad"].maximum
    assert _options(monte_carlo=2, spreads={**NO_SPREADS, "yaw_sd_rad": top}).spread.yaw_sd_rad \
        == pytest.approx(math.radians(top), rel=1e-15)


def test_output_files_are_refused_when_they_are_the_mission_twice_given_or_not_regular(
        tmp_path):
    mission = tmp_path / "m.yaml"
    mission.write_text(EX1.read_text())
    csv = tmp_path / "a.csv"
    assert _refused(mission=mission, csv_file=mission) == (
        f"--csv: {mission} is the mission file; choose another name")
    assert _refused(mission=mission, monte_carlo=2, csv_file=csv,
                    mc_csv=tmp_path / "." / "a.csv") == (
        f"--mc-csv: {tmp_path / '.' / 'a.csv'} is also given to --csv")
    (tmp_path / "d.csv").mkdir()
    assert _refused(mission=mission, csv_file=tmp_path / "d.csv") == (
        f"--csv: {tmp_path / 'd.csv'} is a directory, not a regular file; odinc replaces only "
        "regular files")
    opts = _options(mission=mission, plot=tmp_path / "p.PNG", plot_controls="x,m",
                    monte_carlo=2, mc_csv=tmp_path / "mc.csv", csv_file=csv)
    assert (opts.plot, opts.csv_file, opts.mc_csv, opts.plot_controls) == (
        tmp_path / "p.PNG", csv, tmp_path / "mc.csv", (0, 4))


def test_a_tolerance_exceeded_is_exit_1_after_the_report_and_in_the_json(tmp_path):
    """Example 1's impulse schedule ends 0.353 m from its plan: --tolerance-m 0.1 fails
    (exit 1, the line on stderr, the report printed first), 1 m passes; the JSON says what
    was asked and whether it passed; --csv is written and announced."""
    csv = tmp_path / "s.csv"
    r = CliRunner().invoke(app, ["simulate", str(EX1), "--tolerance-m", "0.1", "--csv", str(csv)])
    assert r.exit_code == 1 and csv.exists()
    assert r.stdout.splitlines()[0].startswith("example1-surge: pwc control (impulse schedule)")
    assert r.stdout.splitlines()[-1] == f"  wrote {csv}"
    assert r.stderr == "example1-surge: final position error 0.352837 m exceeds --tolerance-m 0.1\n"
    data = json.loads(invoke(EX1, "--tolerance-m", "1", "--tolerance-deg", "0", "-f",
                             "json").stdout)
    assert data["final_error"]["position_m"] == pytest.approx(0.3528, abs=0.1 * MM)
    assert data["tolerance"] == {"position_m": 1.0, "attitude_deg": 0.0,
                                 "applies_to": "final error (after the release)", "passed": True}
    failed = invoke(EX1, "--tolerance-m", "0.1", "-f", "json")
    assert failed.exit_code == 1 and json.loads(failed.stdout)["tolerance"]["passed"] is False
    assert "monte_carlo" not in data and "tolerance" not in json.loads(
        invoke(EX1, "-f", "json").stdout)


def test_the_deprecated_yaw_pd_says_so_and_still_flies():
    r = invoke(EX1, "--yaw-pd", "20,20")
    assert r.exit_code == 0
    assert unwrapped(r.stderr).startswith("odinc: --yaw-pd is deprecated: it holds the start yaw "
                                          "continuously; --feedback yaw tracks the reference")


@pytest.mark.parametrize("section, where, message", [
    ("  loops: [depth]\n  depth: {kp_n_per_m: -1, kd_n_s_per_m: 10}\n",
     "feedback.depth.kp_n_per_m", "must be >= 0"),
    ("  loops: [depth]\n  depth: {kp_n_per_m: .nan, kd_n_s_per_m: 10}\n",
     "feedback.depth.kp_n_per_m", "finite"),
    ("  loops: [depth]\n  depth: {kp_n_per_m: 100, kd_n_s_per_m: 9000}\n",
     "feedback.depth", "makes the sampled loop unstable"),
    ("  loops: [yaw]\n  yaw: {noise_deg: 500}\n", "feedback.yaw.noise_deg", "<= 90"),
    ("  loops: [yaw]\n  yaw: {rate_hz: 0}\n", "feedback.yaw.rate_hz", ">= 0.0166"),
    ("  loops: [yaw]\n  yaw: {rate_hz: 1000}\n", "feedback.yaw.rate_hz", "<= 20"),
    ("  loops: [compass]\n", "feedback.loops[0]", "expected 'depth', 'roll', 'pitch', 'yaw' or"),
    ("  loops: [position]\n", "feedback.loops", "needs its fix's rate"),
])
def test_a_bad_feedback_section_is_located(tmp_path, section, where, message):
    """A bad ``feedback:`` section in the mission: refused, exit 2, one located line, nothing
    written (the section's models alone: tests/unit/test_mission_feedback.py)."""
    path = _mission(tmp_path, section)
    csv = tmp_path / "out.csv"
    r = invoke(path, "--csv", csv)
    assert r.exit_code == 2, r.output
    line = unwrapped(r.output).strip().splitlines()[0]
    assert line.startswith(f"{path}:") and f": {where}: " in line and message in line, line
    assert not csv.exists()


def test_the_yaw_pd_beside_the_yaw_loop_is_one_line_before_any_work():
    r = invoke(SURGE, "--feedback", "yaw", "--yaw-pd", "2,2")
    assert r.exit_code == 2 and r.stdout == ""
    assert len(unwrapped(r.stderr).splitlines()) == 1 and "--yaw-pd: not with the yaw loop on" in r.stderr


def test_the_yaw_pd_is_refused_beside_the_missions_yaw_loop_too(tmp_path):
    path = _mission(tmp_path, "  loops: [yaw]\n")
    r = invoke(path, "--yaw-pd", "2,2")
    assert r.exit_code == 2
    assert ("--yaw-pd: not with the yaw loop on (the mission's feedback.loops)"
            in unwrapped(r.output))
    assert invoke(path, "--yaw-pd", "2,2", "--feedback", "none").exit_code == 0


def test_a_pitch_past_90_deg_reads_its_true_final_attitude_error(tmp_path):
    """A rotate from pitch 89° to 91°: the plan's end is written (180°, 89°, 180°), the flown
    final attitude (the release drops the pitch) has |θ| ≤ 90° from the quaternion. The final
    error is the Euler difference in the equivalent triple, which for this pure pitch is the
    rotation angle between the two attitudes (the oracle, from their matrices), about 24°;
    the plain wrapped difference read 180° and failed ``--tolerance-deg 30``. The release's
    turn is the same angle (the leg end is reached to 1e-6°)."""
    from odinc.model.kinematics import rotation_from_euler

    path = tmp_path / "pitch.yaml"
    path.write_text("odinc: 1\nvehicle: odin\nstart:\n  position_m: [0, 0, 2]\n"
                    "  attitude_deg: [0, 89, 0]\nlegs:\n  - kind: rotate\n    axis: pitch\n"
                    "    angle_deg: 2\n    duration_s: 10\n", encoding="utf-8")
    r = invoke(path, "--format", "json", "--tolerance-deg", 30)
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    planned = rotation_from_euler(np.radians(out["planned_final"]["attitude_deg"]))
    flown = rotation_from_euler(np.radians(out["simulated_final"]["attitude_deg"]))
    angle_deg = math.degrees(math.acos(min(1.0, (np.trace(planned.T @ flown) - 1.0) / 2.0)))
    assert 10 < angle_deg < 30
    assert out["final_error"]["attitude_deg"] == pytest.approx(angle_deg, abs=0.01 * DEG)
    assert max(map(abs, out["release"]["attitude_change_deg"])) == pytest.approx(
        angle_deg, abs=0.01 * DEG)


def test_the_continuous_control_is_flown_without_a_shooting_fit(tmp_path):
    """``-c continuous`` flies the Eq. 15 control, no upload schedule: the mission's shooting
    fit is not run, so a mission whose fit fails (a settle to roll −180° from level: the
    hold wrench there has no roll moment, and near inverted the open-loop vehicle is an
    unstable pendulum; ``compile`` and ``-c pwc`` refuse it) is flown, with a note saying so,
    and the report is that of ``--method impulse`` (whose Eq. 18 knots are comparison
    samples, as the compiled schedule's are) but for that note."""
    from odinc.cli.simulate import UNFITTED_NOTE

    path = tmp_path / "roll.yaml"
    path.write_text("odinc: 1\nvehicle: odin\nstart: {position_m: [0, 0, 2]}\nlegs:\n"
                    "  - kind: settle\n    attitude_deg: [-180, 0, 0]\n    duration_s: 10\n",
                    encoding="utf-8")
    r = invoke(path, "-c", "continuous", "-f", "json")
    assert r.exit_code == 0, r.output
    shot = json.loads(r.stdout)
    assert shot["notes"][-1] == UNFITTED_NOTE
    impulse = json.loads(invoke(path, "-c", "continuous", "-f", "json", "--method",
                                "impulse").stdout)
    assert UNFITTED_NOTE not in impulse["notes"]
    shot["notes"] = shot["notes"][:-1]
    assert shot == impulse
    assert invoke(path, "-c", "pwc").exit_code == 1  # the fit fails: the schedule is refused
    # A note about the schedule's saturation names the one compiled: Eq. 18's, not fitted
    fast = tmp_path / "fast.yaml"
    fast.write_text("odinc: 1\nvehicle: odin\nstart: {position_m: [0, 0, 2]}\nlegs:\n"
                    "  - {kind: translate, delta_m: [5, 0, 0], duration_s: 7}\n", encoding="utf-8")
    notes = json.loads(invoke(fast, "-c", "continuous", "-f", "json").stdout)["notes"]
    assert any(n.startswith("the Eq. 18 schedule (not fitted) saturates thrusters (H1, H2, H3, "
                            "H4)") for n in notes), notes


def test_a_continuous_flight_flies_the_plan_of_the_fit_where_the_plan_depends_on_it(tmp_path):
    """An ``auto`` leg of a shooting mission is lengthened where the fitted plateaus leave
    the thrusters' margin (5 m of surge: 9.38 s on Eq. 18's plateaus, 10.52 s on the fit's),
    so ``-c continuous`` fits it, and flies the plan that ``-c pwc`` and ``compile`` fly,
    without the note (found by a review: it flew the 9.38 s plan)."""
    from odinc.cli.simulate import UNFITTED_NOTE

    path = tmp_path / "auto.yaml"
    path.write_text("odinc: 1\nvehicle: odin\nstart: {position_m: [0, 0, 2]}\nlegs:\n"
                    "  - {kind: translate, delta_m: [5, 0, 0], duration_s: auto}\n",
                    encoding="utf-8")
    continuous = json.loads(invoke(path, "-c", "continuous", "-f", "json").stdout)
    fitted = json.loads(invoke(path, "-c", "pwc", "-f", "json").stdout)
    assert continuous["plan_duration_s"] == fitted["plan_duration_s"] == pytest.approx(10.52,
                                                                                     abs=0.01)
    assert UNFITTED_NOTE not in continuous["notes"]


def test_a_loop_with_both_gains_zero_is_refused_at_its_key_when_on(tmp_path):
    """kp = kd = 0 adds nothing while the report says the loop is on (found by an attack:
    the depth loop's final error was the open loop's, 2.179 m): refused when the mission's
    loops or --feedback turn it on, not when it is off (a review found it refused off)."""
    path = _mission(tmp_path, "  loops: [depth]\n  depth: {kp_n_per_m: 0, kd_n_s_per_m: 0}\n")
    r = invoke(path)
    assert r.exit_code == 2
    assert "feedback.depth: kp = kd = 0: the loop is listed on and would add nothing" in unwrapped(r.output)
    off = _mission(tmp_path, "  loops: []\n  depth: {kp_n_per_m: 0, kd_n_s_per_m: 0}\n")
    assert invoke(off).exit_code == 0
    assert invoke(off, "--feedback", "yaw").exit_code == 0
    r = invoke(off, "--feedback", "depth")
    assert r.exit_code == 2 and "depth: kp = kd = 0: the loop is listed on" in unwrapped(r.output)


def test_the_start_over_the_ground_is_taken_in_a_current_or_a_drawn_one(tmp_path):
    """In a current (given, or drawn by a Monte Carlo's preset) the option is accepted."""
    for extra in (["--current-m-s", "0.1,0,0"], ["--monte-carlo", "2", "--seed", "1"]):
        r = invoke(SURGE, "--start-over-ground", *extra, "--format", "json")
        assert r.exit_code == 0, r.output
        assert json.loads(r.output)["start"] == "at rest over the ground"


def test_a_bound_above_p_without_a_contact_run_fails_and_the_report_says_so(tmp_path):
    """20 runs of a hold clear of the pool bulb: 0 contacts, a bound of 1 − 0.05^(1/20) =
    0.139. Against P = 0.001 the command fails (exit 1) and the text report, whose verdict
    says clear of the runs, says why in a line of its own (found by a review: it ended
    "verdict: clear" on a failing run); against P = 0.2 it passes and says it was accepted."""
    path = tmp_path / "bh.yaml"
    path.write_text("odinc: 1\nname: bh\nvehicle: odin\nbulb: pool_scale\n"
                    "start: {position_m: [0, 0, 1.2]}\nlegs:\n  - {kind: hold, duration_s: 30}\n")
    r = invoke(path, "--monte-carlo", "20", "--seed", "1", "--max-contact-probability", "0.001")
    assert r.exit_code == 1
    assert "refused: no Monte-Carlo run of 20 flies closer" in unwrapped(r.stdout)
    assert "2995 runs without contact would show it" in unwrapped(r.stderr)
    ok = invoke(path, "--monte-carlo", "20", "--seed", "1", "--max-contact-probability", "0.2")
    assert ok.exit_code == 0
    assert ("accepted: the 95 % upper bound 0.1391 on the contact probability is within "
            "--max-contact-probability 0.2") in unwrapped(ok.stdout)
