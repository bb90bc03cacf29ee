"""odinc.cli.table: ``odinc table``, the upload schedule like the paper's Tables 2-5 (text,
CSV, JSON), per thruster with --thrusters and --voltages, and its --plot."""

from __future__ import annotations

import csv
import json

import pytest
from conftest import NEWTON, PAPER, SECOND, unwrapped
from conftest import OdincRunner as CliRunner

from odinc.cli import table as table_module
from odinc.cli.app import app

runner = CliRunner()
EX1 = str(PAPER / "example1-surge.yaml")
NAMES = ["H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4"]
#: 5 m of surge in 3 s: H1-H4 far outside their -40 to 55 N.
SATURATING = ("odinc: 1\nname: sat\nvehicle: odin\ndiscretise: {method: impulse}\n"
              "legs:\n  - {kind: translate, delta_m: [5, 0, 0], duration_s: 3}\n")


def test_table_json_matches_spec_6_2():
    r = runner.invoke(app, ["table", EX1, "--format", "json"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert set(data) == {"mission", "duration_s", "knots"}
    assert data["mission"] == "example1-surge" and data["duration_s"] == 32.7
    assert [round(k["t_s"], 2) for k in data["knots"]] == [0, 0.9, 25.95, 26.85, 31.8, 32.7]
    assert all(len(k["wrench"]) == 6 for k in data["knots"])


def test_table_csv_is_the_upload_format():
    r = runner.invoke(app, ["table", EX1, "--format", "csv"])
    rows = list(csv.reader(r.output.splitlines()))
    assert rows[0] == ["t_s", "X_n", "Y_n", "Z_n", "K_n_m", "M_n_m", "N_n_m"]
    # Table 2's 9.98 N, to the upload file's twelve decimals at most
    assert len(rows) == 7 and float(rows[2][1]) == pytest.approx(9.979464, abs=5e-7)
    assert max(len(v.partition(".")[2]) for row in rows[1:] for v in row) <= 12


def test_the_text_table_is_table_2_under_a_line_saying_how_it_was_made():
    """Example 1 is the paper's Table 2: 9.98 N of surge from 0.9 s, -3.85 N from 26.85 s."""
    r = runner.invoke(app, ["table", EX1])
    assert r.exit_code == 0 and r.stderr == ""
    assert r.stdout.splitlines() == [
        "example1-surge: 32.7 s, 6 knots (insert ramps of 0.9 s)",
        "Time (s)  Applied Thrust (6-dim.) (N)",
        "       0  (0, 0, 0, 0, 0, 0)",
        "     0.9  (9.98, 0, 0, 0, 0, 0)",
        "   25.95  (9.98, 0, 0, 0, 0, 0)",
        "   26.85  (-3.85, 0, 0, 0, 0, 0)",
        "    31.8  (-3.85, 0, 0, 0, 0, 0)",
        "    32.7  (0, 0, 0, 0, 0, 0)"]


def test_per_thruster_tables_in_text_and_csv():
    """--thrusters: the 8 thrusts at the knots; with --voltages too, the voltages' table
    after them; CSV: one row per knot, the columns of the asked values only. Example 1's
    surge is H1-H4 alone (V1-V4 at 0 N), in opposite pairs."""
    r = runner.invoke(app, ["table", EX1, "--thrusters", "--voltages"])
    lines = r.stdout.splitlines()
    assert lines[0] == ("example1-surge: 32.7 s, 6 knots (insert ramps of 0.9 s); thrusters "
                        "H1, H2, H3, H4, V1, V2, V3, V4 (pinv allocation)")
    assert lines[1] == "Time (s)  Thrust (8-dim.) (N)" and lines[8] == ""
    assert lines[9] == "Time (s)  Voltage (8-dim.) (V)"
    assert lines[3] == "     0.9  (-3.53, -3.53, 3.53, 3.53, 0, 0, 0, 0)" and len(lines) == 16
    only = runner.invoke(app, ["table", EX1, "--voltages"]).stdout
    assert "Voltage (8-dim.)" in only and "Thrust (8-dim.)" not in only
    rows = list(csv.reader(runner.invoke(app, ["table", EX1, "--voltages", "-f", "csv"]).stdout
                           .splitlines()))
    assert rows[0] == ["t_s", "knot"] + [f"{n}_v" for n in NAMES]
    assert len(rows) == 7 and {row[1] for row in rows[1:]} == {"1"}


def test_per_thruster_json_has_the_allocated_wrench_and_the_asked_values():
    """Each knot: its time, the wrench the thrusts make (the schedule's: rank 6, nothing
    saturates, to 1e-6 N) and the thrusts (8) and voltages (8) asked for."""
    schedule = json.loads(runner.invoke(app, ["table", EX1, "-f", "json"]).stdout)
    both = json.loads(runner.invoke(app, ["table", EX1, "-f", "json", "--thrusters",
                                          "--voltages"]).stdout)
    assert both["thrusters"] == NAMES and both["duration_s"] == 32.7
    assert both["mission"] == "example1-surge"
    for mine, theirs in zip(both["knots"], schedule["knots"], strict=True):
        assert mine["t_s"] == pytest.approx(theirs["t_s"], abs=1e-9 * SECOND)
        assert mine["wrench"] == pytest.approx(theirs["wrench"], abs=1e-6 * NEWTON)
        assert len(mine["thrust_n"]) == len(mine["voltage_v"]) == 8
    thrusts = json.loads(runner.invoke(app, ["table", EX1, "-f", "json", "--thrusters"]).stdout)
    assert all("voltage_v" not in k and len(k["thrust_n"]) == 8 for k in thrusts["knots"])


def test_only_a_per_thruster_table_allocates_the_thrusters(monkeypatch):
    """The 6-D table shows nothing of the thrusters: compiled without them (nor coverage);
    --thrusters or --voltages asks for them."""
    asked = []
    real = table_module.load_and_compile

    def spy(path, **kwargs):
        asked.append((kwargs["allocate"], kwargs["coverage"]))
        return real(path, **kwargs)

    monkeypatch.setattr(table_module, "load_and_compile", spy)
    for extra in ([], ["--thrusters"], ["--voltages"]):
        assert runner.invoke(app, ["table", EX1, *extra]).exit_code == 0
    assert asked == [(False, False), (True, False), (True, False)]


def test_saturated_knots_are_warned_of_per_thruster_only(tmp_path):
    """A saturating mission is tabled (exit 0: table is a look, compile refuses); with
    --thrusters a warning lists the knots where a thrust is outside H1-H4's -40 to 55 N,
    the knots read from the same command's JSON; the 6-D table allocates nothing and
    says nothing of thrusters."""
    path = tmp_path / "sat.yaml"
    path.write_text(SATURATING)
    plain = runner.invoke(app, ["table", str(path)])
    assert plain.exit_code == 0 and plain.stderr == ""
    r = runner.invoke(app, ["table", str(path), "--thrusters", "-f", "json"])
    assert r.exit_code == 0
    over = [k["t_s"] for k in json.loads(r.stdout)["knots"]
            if any(not -40.0 <= f <= 55.0 for f in k["thrust_n"][:4])]
    assert len(over) == 4
    assert r.stderr == (f"sat: warning: thrusters saturate at the knots t = "
                        f"{', '.join(f'{t:g}' for t in over)} s (odinc compile refuses it "
                        "without --allow-saturation)\n")


@pytest.fixture
def drawn(monkeypatch):
    """table_plot replaced by a stub (no matplotlib): the calls, and b"PNG" as the image."""
    calls = []
    monkeypatch.setattr(table_module, "table_plot",
                        lambda compiled, name, per: calls.append((name, per)) or b"PNG")
    return calls


def test_the_plot_is_written_before_the_table_and_announced_after_it_in_text(tmp_path, drawn):
    png = tmp_path / "t.png"
    r = runner.invoke(app, ["table", EX1, "--plot", str(png)])
    assert r.exit_code == 0 and png.read_bytes() == b"PNG"
    assert r.stdout.splitlines()[0].startswith("example1-surge: 32.7 s")
    assert r.stdout.splitlines()[-1] == f"  wrote {png}"
    csv_out = runner.invoke(app, ["table", EX1, "--plot", str(png), "-f", "csv", "--thrusters"])
    assert csv_out.exit_code == 0 and "wrote" not in csv_out.stdout
    assert csv_out.stdout.startswith("t_s,knot,H1_n")
    runner.invoke(app, ["table", EX1, "--plot", str(png), "--voltages"])
    assert drawn == [("example1-surge", False), ("example1-surge", True), ("example1-surge", True)]


def test_a_plot_that_cannot_be_written_prints_no_table(tmp_path, drawn):
    """A file where the plot's directory must be: exit 2, the plot named, stdout empty."""
    (tmp_path / "file").write_text("")
    png = tmp_path / "file" / "t.png"
    r = runner.invoke(app, ["table", EX1, "--plot", str(png)])
    assert r.exit_code == 2 and r.stdout == ""
    # mkdir's "File exists" named the file in the way (found by an attack).
    assert unwrapped(r.stderr) == (f"{png}: --plot: cannot write the outputs there: "
                                   f"{tmp_path / 'file'} is a file, not a directory\n")


def test_table_plot_draws_the_schedule_or_each_thruster_against_its_range(monkeypatch):
    """The figure functions get the schedule (6-D) with the method in the title, or the
    thrusters' samples with each curve's thrust and voltage range and the failed ones."""
    from conftest import compiled_shipped

    from odinc.report import plots

    compiled = compiled_shipped(EX1)
    seen = {}
    monkeypatch.setattr(plots, "figure_png", lambda figure: figure)
    monkeypatch.setattr(plots, "schedule_plot_figure",
                        lambda t, w, name, note: seen.setdefault("schedule", (t, w, name, note)))
    monkeypatch.setattr(plots, "thrusters_plot_figure", lambda *args: seen.setdefault(
        "thrusters", args))
    t, w, name, note = table_module.table_plot(compiled, "ex1", False)
    assert t is compiled.schedule.t_s and w is compiled.schedule.wrench
    assert (name, note) == ("ex1", ", impulse")
    names, ts, thrust, volt, thrust_range, voltage_range, failed, name = table_module.table_plot(
        compiled, "ex1", True)
    th = compiled.thrusts
    assert (names, ts, thrust, volt) == (th.names, th.t_s, th.thrust_n, th.voltage_v)
    assert thrust_range.shape == voltage_range.shape == (8, 2) and name == "ex1"
    assert thrust_range[0].tolist() == [-40.0, 55.0] and voltage_range[0].tolist() == [-5.0, 5.0]
    assert failed is compiled.layout.failed
