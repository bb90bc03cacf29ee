"""Operator-grade outputs (issue #11): thrusters.csv by name, the manifest, the start's physical
sanity, and `--plot` refused without a .png name. The help, the usage errors, the progress
bar and `check --format json` are tested in the files of their modules
(tests/unit/test_cli_*.py), the plots in tests/unit/test_plots.py."""

from __future__ import annotations

import csv
import hashlib
import json

import numpy as np
import pytest
from conftest import PAPER
from conftest import OdincRunner as CliRunner

from odinc.cli.app import app

runner = CliRunner()
EX1 = str(PAPER / "example1-surge.yaml")
NAMES = ("H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4")
#: A small bulb mission: the pool bulb's top pass, Eq. 18 schedule (no shooting fit).
TOP_PASS = """odinc: 1
name: {name}
vehicle: odin
bulb: pool_scale
discretise: {{method: impulse}}
start: {{position_m: {start}}}
legs:
  - {{kind: settle, attitude_deg: [0, -20, 0], duration_s: 4}}
  - {{kind: translate, delta_m: [-4, 0, 0], duration_s: 12}}
"""


def _top_pass(tmp_path, start="[0, 0, 1.5]", name="pass"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(TOP_PASS.format(name=name, start=start))
    return path


@pytest.fixture(scope="module")
def compiled_out(tmp_path_factory):
    """Example 1 and a mission with H2 failed, compiled once into one directory."""
    out = tmp_path_factory.mktemp("out")
    failed = out.parent / "failed.yaml"
    failed.write_text("odinc: 1\nname: h2-failed\nvehicle: odin\nthrusters: {preset: odin8, failed: [H2]}\n"
                      "discretise: {method: impulse}\n"
                      "legs: [{kind: translate, delta_m: [0, 0, 1], duration_s: 10}]\n")
    r = runner.invoke(app, ["compile", EX1, str(failed), "-o", str(out)])
    assert r.exit_code == 0, r.output
    return out, r


# --- thrusters.csv, the manifest, verify ------------------------------------------------------
@pytest.mark.parametrize("name", ["example1-surge", "h2-failed"])
def test_thrusters_csv_is_read_by_the_layouts_names(compiled_out, name):
    out, _ = compiled_out
    with open(out / f"{name}.thrusters.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    assert reader.fieldnames == ["t_s", "knot"] + [f"{n}_n" for n in NAMES] + [f"{n}_v" for n in NAMES]
    plan = json.loads((out / f"{name}.plan.json").read_text())
    samples = plan["thrusters"]["samples"]
    assert [float(r["t_s"]) for r in rows] == pytest.approx(samples["t_s"], abs=1e-6)
    # the knot rows are the upload file's rows, at its times (to the thrusters file's six
    # decimals; the upload file has twelve)
    with open(out / f"{name}.upload.csv", newline="") as fh:
        upload = list(csv.DictReader(fh))
    knots = [r for r in rows if r["knot"] == "1"]
    assert {r["knot"] for r in rows} == {"0", "1"}
    assert [float(r["t_s"]) for r in knots] == pytest.approx([float(r["t_s"]) for r in upload],
                                                             abs=5e-7)
    # H1's voltage is H1's: the column named H1_v holds thruster H1's row of the samples
    k = plan["thrusters"]["names"].index("H1")
    assert [float(r["H1_v"]) for r in rows] == pytest.approx(samples["voltage_v"][k], abs=1e-6)
    if name == "h2-failed":
        assert {float(r["H2_n"]) for r in rows} == {0.0}


def test_manifest_hashes_the_bytes_written_and_the_resolved_inputs(compiled_out):
    out, result = compiled_out
    manifest = json.loads((out / "example1-surge.manifest.json").read_text())
    assert set(manifest["outputs"]) == {"example1-surge.upload.csv", "example1-surge.thrusters.csv",
                                        "example1-surge.reference.csv", "example1-surge.plan.json"}
    for rel, entry in manifest["outputs"].items():
        data = (out / rel).read_bytes()
        assert entry == {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
    assert manifest["mission_sha256"] == hashlib.sha256((PAPER / "example1-surge.yaml").read_bytes()).hexdigest()
    inputs = manifest["inputs"]
    assert inputs == json.loads((out / "example1-surge.plan.json").read_text())["inputs"]
    # Example 1's vehicle: Table 1's mass, the file's added mass, no restoring forces
    assert inputs["vehicle"]["restoring"] == "ignore"
    assert (inputs["vehicle"]["mass_kg"], inputs["vehicle"]["added_mass_kg"]) == (126.0, [70.0, 70.0, 70.0])
    assert [u["name"] for u in inputs["thrusters"]["units"]] == list(NAMES)
    assert inputs["bulb"] is None and inputs["discretise"]["method"] == "impulse"
    failed = json.loads((out / "h2-failed.manifest.json").read_text())["inputs"]["thrusters"]["units"]
    assert [u["failed"] for u in failed] == [n == "H2" for n in NAMES]
    assert f"  wrote {out / 'example1-surge.manifest.json'}" in result.output.splitlines()


def test_manifest_lists_the_bulb_in_si(tmp_path):
    r = runner.invoke(app, ["compile", str(_top_pass(tmp_path)), "-o", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    bulb = json.loads((tmp_path / "o" / "pass.manifest.json").read_text())["inputs"]["bulb"]
    assert bulb["radius_m"] == 0.5 and bulb["nose_m"] == [-4.0, 0.0, 2.75]
    assert bulb["heading_rad"] == pytest.approx(np.pi) and bulb["vehicle_radius_m"] == 0.32


# verify: tests/system/test_verify.py


# --- the start's physical sanity --------------------------------------------------------------
@pytest.mark.parametrize("start, message", [
    ("[3, 0, 1.5]", "(3, 0, 1.5) m is 2.000 m aft of the hull plane, inside the ship"),
    ("[-3, 0, 2.75]", "(-3, 0, 2.75) m is 0.500 m inside the bulb"),
    ("[-3, 0, 2.0]", "so close that ODIN's hull (radius 0.32 m) overlaps the bulb by 0.070 m"),
    ("[0, 0, -2]", "z = -2.0 m is 2.0 m above the free surface"),
])
def test_an_impossible_start_is_invalid_at_start(tmp_path, start, message):
    path = _top_pass(tmp_path, start)
    r = runner.invoke(app, ["check", str(path)])
    assert r.exit_code == 2, r.output
    first = r.stderr.splitlines()[0]
    assert first.startswith(f"{path}:6:21: start.position_m: ") and message in first, r.stderr


def test_a_pose_aft_of_the_hull_plane_is_invalid_at_its_leg(tmp_path):
    path = tmp_path / "aft.yaml"
    path.write_text(TOP_PASS.format(name="aft", start="[0, 0, 1.5]").replace("[-4, 0, 0]", "[2, 0, 0]"))
    r = runner.invoke(app, ["check", str(path)])
    assert r.exit_code == 2
    assert r.stderr.startswith(f"{path}:9:5: legs[1]: translate: at plan time t = 16.00 s ODIN's centre "
                               "(1.879, 0.000, 2.184) m is 0.879 m aft of the hull plane, inside the ship")


def test_example1_at_the_origin_with_restoring_ignore_stays_valid(tmp_path):
    r = runner.invoke(app, ["check", EX1])
    assert r.exit_code == 0 and r.stdout.startswith(f"{EX1}: ok: example1-surge\n")
    above = (PAPER / "example1-surge.yaml").read_text()
    assert "restoring: ignore" in above and "position_m: [0, 0, 0]" in above
    (tmp_path / "up.yaml").write_text(above.replace("position_m: [0, 0, 0]", "position_m: [0, 0, -1]"))
    assert runner.invoke(app, ["check", str(tmp_path / "up.yaml")]).exit_code == 0  # no surface modelled


# --- help and usage errors ----------------------------------------------------------------------
@pytest.mark.parametrize("command, extra", [
    ("plan", ["--plot", "x.txt"]), ("table", ["--plot", "x.jpg"]), ("simulate", ["--plot", "x.pdf"]),
])
def test_plot_must_be_a_png(tmp_path, command, extra):
    r = runner.invoke(app, [command, EX1, *extra])
    assert r.exit_code == 2 and r.stderr == f"odinc: --plot: expected a file name ending in .png, got '{extra[1]}'\n"
