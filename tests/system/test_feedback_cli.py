"""``simulate`` with the on-board loops and the uncertainty presets: the options and the
mission's ``feedback:`` section, bad input refused (exit 2, one located line, nothing
written), and the Monte Carlo's contact verdict and exit code."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import ROOT, unwrapped
from typer.testing import CliRunner

from odinc.cli.app import app

SURGE = str(ROOT / "missions" / "paper" / "example1-surge.yaml")
BULB3 = str(ROOT / "missions" / "bulb" / "strategy3-concatenated.yaml")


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
    (["--monte-carlo", "2", "--max-contact-probability", "1.5"], "--max-contact-probability"),
])
def test_bad_options_exit_2_and_write_nothing(tmp_path, args, message):
    csv = tmp_path / "out.csv"
    r = invoke(SURGE, *args, "--csv", csv)
    assert r.exit_code == 2, r.output
    assert message in unwrapped(r.output)
    assert "Traceback" not in r.output
    assert not csv.exists()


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
    path = _mission(tmp_path, section)
    csv = tmp_path / "out.csv"
    r = invoke(path, "--csv", csv)
    assert r.exit_code == 2, r.output
    line = unwrapped(r.output).strip().splitlines()[0]
    assert line.startswith(f"{path}:") and f": {where}: " in line and message in line, line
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


def test_the_monte_carlo_counts_contacts_and_exits_1_unless_allowed():
    args = [BULB3, "--monte-carlo", "40", "--seed", "7", "--format", "json"]
    r = invoke(*args)
    assert r.exit_code == 1
    assert "Monte-Carlo runs fly closer to the bulb than clearance_margin_m" in r.output
    allowed = invoke(*args, "--allow-contact")
    assert allowed.exit_code == 0, allowed.output
    mc = json.loads(allowed.output)["monte_carlo"]
    assert mc["uncertainty"] == "pool" and mc["feedback"] == {"loops": []}
    assert mc["contact_runs"] > 0
    assert 0.0 < mc["contact_probability_upper95"] < 1.0
    assert set(mc["final_error"]) >= {"depth_m", "horizontal_m", "position_m", "attitude_deg"}
    assert len(mc["path_deviation_m"]) == 3 and len(mc["clearance_min_m"]) == 3
    assert mc["closest_approach_leg"]["runs"] >= 1
    bound = mc["contact_probability_upper95"]
    assert invoke(*args, "--max-contact-probability", str(bound)).exit_code == 0
    assert invoke(*args, "--max-contact-probability", str(bound * 0.9)).exit_code == 1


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
