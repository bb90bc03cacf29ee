"""The simulate stage (odinc.flight.fly, odinc simulate): flights compared with the plan.

References, each independent of what it checks:

* the plan itself (an Eq. 15 control flown through the same model must reproduce it);
* a fixed-step classical RK4 written below on the upload schedule's knots;
* labelled regression snapshots of the physics odinc reports (the settle shortfall, the
  pwc drift), so a change of them is seen and explained.

The flight's own functions (the yaw offset's invariance, perturbations, the moving frame)
are tested in test_fly.py, the Monte Carlo in test_montecarlo.py.
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest
from conftest import DEG, LEGS, MM, PAPER, ROOT, mission
from conftest import OdincRunner as CliRunner

from odinc.cli.app import app
from odinc.compiler.pipeline import compile_mission
from odinc.flight.fly import fly
from odinc.mission.load import load_mission
from odinc.model.dynamics import forward_dynamics
from odinc.model.kinematics import quaternion_to_rotation, rotation_to_quaternion

runner = CliRunner()
UM = 1e-6
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def compiled(stem: str, folder=PAPER):
    return compile_mission(load_mission(folder / f"{stem}.yaml").mission)


def errors_deg(flight):
    return math.degrees(flight.final_attitude_error_rad), math.degrees(flight.max_attitude_error[0])


# --- continuous control: the plan, flown ----------------------------------------------------


@pytest.mark.parametrize("name", sorted(LEGS))
def test_continuous_control_flies_every_eq15_leg_kind(name):
    """Every leg kind whose control is Eq. 15 (all but settle), from a tilted start pose:
    the flight ends within 1 mm and 0.01° of the plan and never strays further."""
    m = mission(LEGS[name], start={"position_m": [0, 0, 3], "attitude_deg": [5, -12, 30]})
    f = fly(compile_mission(m), "continuous")
    final_deg, max_deg = errors_deg(f)
    assert f.final_position_error_m < 1 * MM and final_deg < 0.01 * DEG
    assert f.max_position_error[0] < 1 * MM and max_deg < 0.01 * DEG
    assert f.duration_s == pytest.approx(f.plan_duration_s)


@pytest.mark.parametrize("path", [PAPER / "example1-surge.yaml", PAPER / "strategy1-semicircle.yaml",
                                  ROOT / "missions" / "bulb" / "strategy1-front-arc.yaml"])
def test_continuous_control_flies_the_paper_missions_without_settle(path):
    f = fly(compile_mission(load_mission(path).mission), "continuous")
    final_deg, max_deg = errors_deg(f)
    assert f.final_position_error_m < 1 * MM and final_deg < 0.01 * DEG
    assert f.max_position_error[0] < 1 * MM and max_deg < 0.01 * DEG


@pytest.mark.parametrize("stem, position_m, pitch_deg", [
    # Regression snapshot (odinc 0.x, DOP853 at its default tolerance): the open-loop settle
    # pitches ODIN under the constant hold moment of -20 deg; with the small righting arm
    # and little rotational drag it swings to about -36 deg and keeps oscillating, so the
    # translation starts neither at -20 deg nor at rest. README "Simulating a mission".
    ("strategy2-top-survey", 0.0695, 1.909),
    ("strategy3-concatenated", 0.0767, 3.707),  # its semi-circle 6.2 s since Table 3 was re-read
])
def test_settle_falls_short_open_loop(stem, position_m, pitch_deg):
    c = compiled(stem)
    f = fly(c, "continuous")
    assert f.final_position_error_m == pytest.approx(position_m, abs=0.5 * MM)
    assert math.degrees(f.final_attitude_error_rad) == pytest.approx(pitch_deg, abs=0.005)
    assert abs(f.attitude_error_rad[1, -1]) == pytest.approx(f.final_attitude_error_rad)  # it is pitch
    settle_end = c.plan.legs[0].t1_s
    k = int(np.argmin(np.abs(f.t_s - settle_end)))
    assert f.t_s[k] == settle_end
    # At the settle's end the vehicle is 12.8 deg short of -20 deg, swinging back.
    assert math.degrees(f.simulated[4, k]) == pytest.approx(-7.22, abs=0.02)
    assert math.degrees(f.max_attitude_error[0]) > 20.0
    assert any("settle" in n for n in f.notes)


# --- pwc: the upload schedule, against an RK4 written here ----------------------------------


def rk4_on_knots(c, step_s: float) -> np.ndarray:
    """Classical fixed-step RK4 on the upload schedule (σ linear between knots), restarted
    at every knot with equal steps of at most ``step_s``; state (position, unit quaternion,
    body twist), the same forward_dynamics as right-hand side. Returns the final state (13,)."""
    model, s = c.model, c.schedule

    def rhs(y, sigma):
        q = y[3:7] / np.linalg.norm(y[3:7])
        rot = quaternion_to_rotation(q)
        v = y[7:]
        w, x, yq, z = q
        p, qq, r = v[3:]
        qdot = 0.5 * np.array([-x * p - yq * qq - z * r, w * p + yq * r - z * qq,
                               w * qq + z * p - x * r, w * r + x * qq - yq * p])
        vdot = forward_dynamics(model, rot[:, :, None], v[:, None], sigma[:, None])[:, 0]
        return np.concatenate([rot @ v[:3], qdot, vdot])

    first = c.plan.legs[0]
    y = np.concatenate([first.start_position_m, rotation_to_quaternion(first.start_rotation), np.zeros(6)])
    for a, b, wa, wb in zip(s.t_s[:-1], s.t_s[1:], s.wrench.T[:-1], s.wrench.T[1:]):
        n = math.ceil((b - a) / step_s - 1e-9)
        h = (b - a) / n

        def sigma(t, a=a, b=b, wa=wa, wb=wb):
            return wa + (wb - wa) * ((t - a) / (b - a))

        for i in range(n):
            t = a + i * h
            k1 = rhs(y, sigma(t))
            k2 = rhs(y + 0.5 * h * k1, sigma(t + 0.5 * h))
            k3 = rhs(y + 0.5 * h * k2, sigma(t + 0.5 * h))
            k4 = rhs(y + h * k3, sigma(t + h))
            y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y


def test_pwc_example1_drift_and_an_independent_rk4_agree():
    """Example 1 flown on its Table 2 knots: the discretisation drifts (the inserted ramps add
    impulse, so ODIN overshoots the 5 m), and a 10 ms RK4 on the same knots lands within 1 µm
    of the simulator (the integrator's own error, not the model, is under test). The RK4's
    own error is far below that bound: its 10 ms end lies 4e-12 m from its 1 ms one (σ is
    linear between knots, so it converges at h⁴), the simulator 6e-10 m from either."""
    c = compiled("example1-surge")
    f = fly(c, "pwc")
    assert f.duration_s == pytest.approx(32.7)
    # Regression snapshot: 0.353 m past the planned 5 m at the schedule's end, still moving.
    assert f.final_position_error_m == pytest.approx(0.3528, abs=0.5 * MM)
    assert f.simulated[0, -1] == pytest.approx(5.3528, abs=0.5 * MM)
    assert f.velocity[0, -1] > 0.01
    y = rk4_on_knots(c, 0.01)
    assert np.linalg.norm(y[:3] - f.simulated[:3, -1]) < 1 * UM
    assert np.abs(y[7:] - f.velocity[:, -1]).max() < 1e-7


# --- the command line -----------------------------------------------------------------------

EX1 = str(PAPER / "example1-surge.yaml")
S2 = str(PAPER / "strategy2-top-survey.yaml")


def invoke(*args):
    return runner.invoke(app, ["simulate", *map(str, args)])


def test_json_follows_spec_6_2():
    r = invoke(EX1, "--control", "continuous", "--format", "json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    spec_keys = {"mission", "control", "duration_s", "planned_final", "simulated_final",
                 "final_error", "max_error"}
    assert spec_keys <= set(data)
    assert data["mission"] == "example1-surge" and data["control"] == "continuous"
    assert data["duration_s"] == 30
    for key in ("planned_final", "simulated_final"):
        assert len(data[key]["position_m"]) == 3 and len(data[key]["attitude_deg"]) == 3
    for key in ("final_error", "max_error"):
        assert set(data[key]) == {"position_m", "attitude_deg"}
        assert all(isinstance(v, float | int) for v in data[key].values())
    assert data["planned_final"]["position_m"] == [5, 0, 0]
    assert data["final_error"]["position_m"] < 1 * MM


def test_json_default_control_is_pwc_and_reports_the_drift():
    data = json.loads(invoke(EX1, "--format", "json").output)
    assert data["control"] == "pwc" and data["duration_s"] == 32.7
    assert data["final_error"]["position_m"] == pytest.approx(0.3528, abs=0.5 * MM)


def test_csv_has_planned_and_simulated_series(tmp_path):
    out = tmp_path / "s2.csv"
    r = invoke(S2, "--csv", out)
    assert r.exit_code == 0, r.output
    rows = list(csv.reader(io.StringIO(out.read_text())))
    header = rows[0]
    assert header[:7] == ["t_s", "planned_x_m", "planned_y_m", "planned_z_m", "planned_phi_deg",
                          "planned_theta_deg", "planned_psi_deg"]
    assert header[7:13] == ["simulated_x_m", "simulated_y_m", "simulated_z_m", "simulated_phi_deg",
                            "simulated_theta_deg", "simulated_psi_deg"]
    assert header[13:19] == ["X_n", "Y_n", "Z_n", "K_n_m", "M_n_m", "N_n_m"]
    table = np.array(rows[1:], dtype=float)
    t = table[:, 0]
    assert t[0] == 0 and t[-1] == pytest.approx(38.6) and np.all(np.diff(t) > 0)
    assert len(t) >= 387  # 10 Hz, plus knots and leg ends
    assert table[-1, 1:4] == pytest.approx([-5, 0, 1.5])
    assert table[-1, 5] == pytest.approx(-20)
    at_2s = table[np.argmin(np.abs(t - 2.0))]
    assert at_2s[17] == pytest.approx(-2.9108, abs=1e-4)  # the settle plateau's pitch moment


def test_plot_and_envelope_are_pngs(tmp_path):
    r = invoke(S2, "--plot", tmp_path / "f.png", "--yaw-offset-deg", "5")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "f.png").read_bytes().startswith(PNG_SIGNATURE)
    r = invoke(S2, "--plot", tmp_path / "e.png", "--monte-carlo", "8", "--seed", "1",
               "--plot-controls", "X,M", "--mc-csv", tmp_path / "runs.csv")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "e.png").read_bytes().startswith(PNG_SIGNATURE)
    runs = list(csv.reader(io.StringIO((tmp_path / "runs.csv").read_text())))
    assert len(runs) == 9 and runs[0][0] == "run" and "final_position_error_m" in runs[0]


def test_monte_carlo_json_percentiles(tmp_path):
    args = (EX1, "--monte-carlo", "20", "--seed", "7", "--format", "json")
    a, b = json.loads(invoke(*args).output), json.loads(invoke(*args).output)
    assert a == b
    mc = a["monte_carlo"]
    assert mc["runs"] == 20 and mc["seed"] == 7 and mc["percentiles"] == [5, 50, 95]
    for key in ("final_error", "max_error"):
        for values in mc[key].values():
            assert values == sorted(values)
    assert mc["distributions"]["drag_scale"]["log_sd"] == 0.2
    # The spec keys describe the nominal run.
    assert a["final_error"]["position_m"] == pytest.approx(0.3528, abs=0.5 * MM)


def test_tolerance_exit_code_names_what_failed(tmp_path):
    ok = invoke(EX1, "--control", "continuous", "--tolerance-m", "0.001", "--tolerance-deg", "0.01")
    assert ok.exit_code == 0, ok.output
    plot = tmp_path / "drift.png"
    bad = invoke(EX1, "--tolerance-m", "0.05", "--tolerance-deg", "1", "--plot", plot)
    assert bad.exit_code == 1
    assert "final position error 0.35" in bad.output and "--tolerance-m 0.05" in bad.output
    assert "attitude" not in bad.output.split("exceeds")[-1]
    assert plot.read_bytes().startswith(PNG_SIGNATURE)  # the evidence is kept
    data = json.loads(invoke(EX1, "--tolerance-m", "0.05", "--format", "json").stdout)
    assert data["tolerance"]["passed"] is False


@pytest.mark.parametrize("args, message", [
    (["--current-m-s", "1,2"], "--current-m-s: expected 3 finite numbers"),
    (["--current-m-s", "a,b,c"], "--current-m-s: expected 3"),
    (["--current-m-s", "nan,0,0"], "--current-m-s: expected 3"),
    (["--current-m-s", "0,9,0"], "--current-m-s: expected a finite value in [-5, 5]"),
    (["--yaw-pd", "20"], "--yaw-pd: expected 2"),
    (["--yaw-pd", "20,-1"], "--yaw-pd: expected a finite value in [0"),
    (["--drag-scale", "-1"], "--drag-scale: expected a finite value in [0, 100]"),
    (["--drag-scale", "1,1"], "--drag-scale: expected 1 or 6"),
    (["--added-mass-scale", "inf"], "--added-mass-scale"),
    (["--yaw-offset-deg", "270"], "--yaw-offset-deg: expected a finite value in [-180, 180]"),
    (["--seed", "3"], "--seed: only with --monte-carlo"),
    (["--mc-drag-sd", "0.5"], "--mc-drag-sd: only with --monte-carlo"),
    (["--monte-carlo", "0"], "--monte-carlo: expected a number of runs"),
    (["--monte-carlo", "5", "--mc-yaw-sd-deg", "-1"], "--mc-yaw-sd-deg"),
    (["--plot", "out.jpg"], "--plot: expected a file name ending in .png"),
    (["--plot-controls", "X,Q", "--plot", "p.png"], "--plot-controls: expected 1 to 3"),
    (["--plot-controls", "X"], "--plot-controls: only with --plot"),
    (["--tolerance-m", "-1"], "--tolerance-m"),
    (["--csv", EX1], "--csv: "),
])
def test_bad_options_exit_2_and_write_nothing(tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    r = invoke(EX1, *args)
    assert r.exit_code == 2, r.output
    assert message in r.output
    assert "Traceback" not in r.output
    assert list(tmp_path.iterdir()) == []


def test_bad_control_kind_is_refused():
    r = invoke(EX1, "--control", "thrust")
    assert r.exit_code == 2


# --- thrusters (the on-board model: tests/unit/test_thruster_chain.py) -------------------------


def test_cli_thrusters_control():
    r = invoke(S2, "--control", "thrusters", "--format", "json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["control"] == "thrusters" and data["duration_s"] == pytest.approx(38.6)


def test_monte_carlo_in_worker_processes(tmp_path):
    r = invoke(EX1, "--monte-carlo", "6", "--seed", "3", "--workers", "2", "--format", "json")
    assert r.exit_code == 0, r.output
    one = json.loads(invoke(EX1, "--monte-carlo", "6", "--seed", "3", "--format", "json").output)
    two = json.loads(r.output)
    # Each worker integrates its own batch: equal at the Monte Carlo's accuracy.
    for a, b in zip(one["monte_carlo"]["final_error"]["position_m"], two["monte_carlo"]["final_error"]["position_m"]):
        assert a == pytest.approx(b, abs=1e-4)


# --- honest comparisons (issue 9): the plan's clock, leg ends, flown clearance --------------

CONTACT = """odinc: 1
name: contact
vehicle: odin
bulb: {preset: pool_scale, nose_m: [6.0, 0, 2.75]}
start: {position_m: [0, 0, 2.75]}
discretise: {method: impulse}
legs:
  - {kind: translate, delta_m: [5, 0, 0], duration_s: 30}
"""


def test_flown_contact_with_the_bulb_is_exit_1_unless_allowed(tmp_path):
    """Example 1's surge aimed at the pool bulb: the plan ends 0.18 m from it (margin
    0.1 m), but the Eq. 18 schedule, flown, overshoots by 0.35 m (Table 2's drift) and the
    hull overlaps the bulb. simulate says when and by how much, exit 1, writes nothing but
    the report on stdout (as a Monte Carlo refused for its contacts does; it printed nothing,
    found by an attack); --allow-contact writes the report and warns. The shooting schedule
    keeps the margin."""
    path = tmp_path / "c.yaml"
    path.write_text(CONTACT)
    csv_file = tmp_path / "flight.csv"
    bad = invoke(path, "--csv", csv_file)
    assert bad.exit_code == 1
    assert "the flown (pwc) path overlaps the bulb by 0.169 m at t = 32.7 s" in bad.stderr
    assert not csv_file.exists()
    assert "final error" in bad.stdout and "wrote" not in bad.stdout
    refused = json.loads(invoke(path, "--format", "json").stdout)
    assert refused["flown_clearance_min_m"] == pytest.approx(-0.169, abs=1 * MM)
    allowed = invoke(path, "--allow-contact", "--csv", csv_file, "--format", "json")
    assert allowed.exit_code == 0 and csv_file.exists()
    data = json.loads(allowed.stdout)
    assert data["flown_clearance_min_m"] == pytest.approx(-0.169, abs=1 * MM)
    assert "warning: the flown (pwc) path overlaps" in allowed.stderr
    shot = json.loads(invoke(path, "--method", "shooting", "--format", "json").stdout)
    assert shot["method"] == "shooting" and shot["flown_clearance_min_m"] >= 0.1
    assert 0.0 < shot["flown_coverage"] < 1.0


def test_json_reports_leg_ends_tracking_and_release_on_the_plans_clock():
    """Example 1 (impulse, insert ramps): the leg is judged where its last plateau ends
    (31.8 s, 0.335 m short of... past its end); on the plan's clock the tracking error is
    the flight alone, and the path deviation is the overshoot along the line (no clock)."""
    data = json.loads(invoke(EX1, "--format", "json").stdout)
    assert data["method"] == "impulse"
    (end,) = data["leg_ends"]
    assert end["t_s"] == pytest.approx(31.8, abs=1e-9)
    assert end["position_error_m"] == pytest.approx(0.335, abs=1 * MM)
    assert end["attitude_error_deg"] == 0.0
    tracking = data["tracking"]
    assert tracking["path_deviation_m"] == pytest.approx(data["final_error"]["position_m"], abs=1e-6)
    assert tracking["mapped_error"]["position_m"] <= data["max_error"]["position_m"] + 1e-9
    assert data["release"]["duration_s"] == pytest.approx(0.9, abs=1e-9)
    shot = json.loads(invoke(EX1, "--method", "shooting", "--format", "json").stdout)
    assert shot["method"] == "shooting"
    assert shot["leg_ends"][0]["position_error_m"] < 1e-6
    assert shot["leg_ends"][0]["speed_m_s"] < 1e-6
