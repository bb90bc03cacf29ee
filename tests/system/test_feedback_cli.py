"""``simulate`` with a bad ``feedback:`` section in the mission: refused, exit 2, one located
line, nothing written. The options, the uncertainty presets and the Monte Carlo's contact
verdict are tested in tests/unit/test_cli_simulate.py, the section's models in
tests/unit/test_mission_feedback.py."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import unwrapped
from typer.testing import CliRunner

from odinc.cli.app import app


def invoke(*args):
    return CliRunner().invoke(app, ["simulate", *map(str, args)])


def _mission(tmp_path: Path, feedback: str) -> Path:
    path = tmp_path / "m.yaml"
    path.write_text("odinc: 1\nvehicle: odin\ndiscretise: {method: impulse}\n"
                    f"feedback:\n{feedback}"
                    "legs:\n  - {kind: translate, delta_m: [1, 0, 0], duration_s: 10}\n")
    return path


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
