"""``odinc verify`` (odinc/cli/verify.py) guards the upload (issues #24 and #25, item 5): the manifest's own
SHA-256, the mission re-hashed, ``--mission``, and the refusals of what is not a regular
file inside the manifest's directory: one line, exit 1 or 2, never read, never waited on.

The refusals that would hang or eat memory if they read (a FIFO, /dev/zero) run in a
subprocess with a timeout and an address-space limit, so that a regression fails the test
instead of stopping the suite.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import subprocess
import sys

import pytest
from conftest import PAPER, unwrapped
from typer.testing import CliRunner

from odinc.cli.app import app
from odinc.report.manifest import canonical_sha256

runner = CliRunner()
EX1 = PAPER / "example1-surge.yaml"
NAME = "example1-surge"


@pytest.fixture
def out(tmp_path):
    """A fresh compile of Example 1 (its mission copied into tmp_path), and its manifest."""
    mission = tmp_path / "m.yaml"
    mission.write_bytes(EX1.read_bytes())
    out = tmp_path / "o"
    r = runner.invoke(app, ["compile", str(mission), "-o", str(out)])
    assert r.exit_code == 0, r.output
    return out, out / f"{NAME}.manifest.json", mission


class _Result:
    """A CliRunner result with its stdout and stderr :func:`unwrapped` (path-independent)."""

    def __init__(self, r):
        self.exit_code, self.output = r.exit_code, r.output
        self.stdout, self.stderr = unwrapped(r.stdout), unwrapped(r.stderr)


def _verify(*args):
    return _Result(runner.invoke(app, ["verify", *map(str, args)]))


def _rewrite(manifest, edit, rehash=True):
    """Edit the manifest's data with ``edit`` and, with ``rehash``, give it a matching
    manifest_sha256, as someone who knows the format can (integrity, not authentication)."""
    data = json.loads(manifest.read_text())
    edit(data)
    if rehash:
        data["manifest_sha256"] = canonical_sha256(data)
    manifest.write_text(json.dumps(data, indent=2))


def _limited_run(args, timeout_s=60, address_space=1 << 30):
    """``python -m odinc ARGS`` in a subprocess, at most ``timeout_s`` (generous: a loaded
    machine) and 1 GiB of address space: a verify that waited on a FIFO would time out, one
    that read /dev/zero would run out of memory (exit 4 or 3), not hang the suite."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    r = subprocess.run([sys.executable, "-m", "odinc", *map(str, args)], capture_output=True,
                       text=True, timeout=timeout_s, preexec_fn=limit, check=False)
    r.stdout, r.stderr = unwrapped(r.stdout), unwrapped(r.stderr)
    return r


def test_a_fresh_compile_verifies_and_says_what_it_checked(out):
    out, manifest, mission = out
    r = _verify(manifest)
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[0] == f"{manifest}: ok: {NAME}"  # the verdict, never wrapped
    assert "4 outputs match their SHA-256" in lines[1]
    assert "matches the file" in lines[2] and lines[3] == f"  mission: {mission}"
    assert r.stderr == ""
    data = json.loads(manifest.read_text())
    assert data["manifest_sha256"] == canonical_sha256(data)
    assert data["mission_bytes"] == mission.stat().st_size
    assert data["duration_s"] == 32.7 and data["knots"] == 6  # as plan.json writes them
    assert data["inputs"]["start"] == {"position_m": [0.0, 0.0, 0.0], "attitude_deg": [0.0, 0.0, 0.0]}


def test_an_edited_output_is_exit_1_naming_it(out):
    out, manifest, _ = out
    upload = out / f"{NAME}.upload.csv"
    upload.write_bytes(upload.read_bytes().replace(b"25.9", b"25.8", 1))
    r = _verify(manifest)
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr.startswith(f"{upload}: SHA-256 ") and len(r.stderr.splitlines()) == 1


@pytest.mark.parametrize("edit", [
    lambda d: d["inputs"]["vehicle"].__setitem__("restoring", "full"),
    lambda d: d.__setitem__("mission_sha256", "0" * 64),
    lambda d: d["outputs"].pop(f"{NAME}.plan.json"),
])
def test_an_edited_manifest_is_exit_1(out, edit):
    """The issue's case: ``inputs.vehicle.restoring`` changed by hand gave ``ok``."""
    _, manifest, _ = out
    _rewrite(manifest, edit, rehash=False)
    r = _verify(manifest)
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr.startswith(f"{manifest}: edited after odinc wrote it: ")


def test_a_manifest_without_its_own_hash_is_exit_1(out):
    _, manifest, _ = out
    _rewrite(manifest, lambda d: d.pop("manifest_sha256"), rehash=False)
    r = _verify(manifest)
    assert r.exit_code == 1 and r.stderr.startswith(f"{manifest}: has no manifest_sha256")


def test_a_changed_mission_is_exit_1_naming_it_and_a_missing_one_a_warning(out, tmp_path):
    """The issue's case: ``duration_s: 30`` → ``20`` after the compile gave ``ok``."""
    _, manifest, mission = out
    original = mission.read_bytes()
    mission.write_bytes(original.replace(b"duration_s: 30", b"duration_s: 20"))
    assert mission.read_bytes() != original
    r = _verify(manifest)
    assert r.exit_code == 1 and r.stdout == ""
    assert r.stderr.startswith(f"{mission}: the mission changed since the compile: SHA-256 ")
    copy = tmp_path / "kept.yaml"  # --mission: a copy kept elsewhere
    copy.write_bytes(original)
    r = _verify(manifest, "--mission", copy)
    assert r.exit_code == 0 and f"  mission: {copy}\n" in r.stdout
    mission.unlink()
    r = _verify(manifest)
    assert r.exit_code == 0 and "mission not checked" in r.stdout
    assert r.stderr == (f"{mission}: warning: the mission file is not there, so it was not "
                        "checked; give a copy with --mission PATH\n")


@pytest.mark.parametrize("kind", ["missing", "directory", "device"])
def test_a_mission_option_that_is_no_readable_file_is_a_bad_option(out, tmp_path, kind):
    """``--mission`` naming no file, a directory or a device was exit 1, a difference from
    the manifest; it is a bad option (spec Section 6: exit 2), as the same paths are for
    ``check``: one line naming the option, before any work."""
    _, manifest, _ = out
    path = {"missing": tmp_path / "nope.yaml", "directory": tmp_path,
            "device": "/dev/null"}[kind]
    r = _verify(manifest, "--mission", path)
    what = {"missing": "no such file", "directory": "is a directory, not a mission file",
            "device": "is not a regular file"}[kind]
    assert r.exit_code == 2 and r.stdout == ""
    assert unwrapped(r.stderr).startswith(f"odinc: --mission: {path}: {what}")
    assert len(unwrapped(r.stderr).splitlines()) == 1


def test_a_relative_mission_file_is_found_from_the_manifest_wherever_verify_runs(tmp_path,
                                                                                 monkeypatch):
    """``compile missions/m.yaml -o build`` run in a directory records ``mission_file``
    relative to it, which ``verify`` run elsewhere (in build/, say) resolved against its own
    directory: "not there", or another file of that name compared (a false "changed"). The
    manifest now also records the mission's path from its own directory
    (``mission_file_from_manifest``), looked at first; a manifest without it, or a tree
    moved without its mission, falls back to ``mission_file``."""
    work = tmp_path / "work"
    (work / "missions").mkdir(parents=True)
    (work / "missions" / "m.yaml").write_bytes(EX1.read_bytes())
    monkeypatch.chdir(work)
    r = runner.invoke(app, ["compile", "missions/m.yaml", "-o", "build"])
    assert r.exit_code == 0, r.output
    data = json.loads((work / "build" / f"{NAME}.manifest.json").read_text())
    assert data["mission_file"] == "missions/m.yaml"
    assert data["mission_file_from_manifest"] == "../missions/m.yaml"
    # From the compile's directory: mission_file names the same file, and is shown.
    r = _verify("build/" + NAME + ".manifest.json")
    assert r.exit_code == 0 and r.stderr == "" and "  mission: missions/m.yaml\n" in r.stdout
    # From the output directory, with an unrelated missions/m.yaml there.
    monkeypatch.chdir(work / "build")
    (work / "build" / "missions").mkdir()
    (work / "build" / "missions" / "m.yaml").write_text("odinc: 1\n", encoding="utf-8")
    r = _verify(f"{NAME}.manifest.json")
    assert r.exit_code == 0 and r.stderr == "", r.stderr
    assert "  mission: ../missions/m.yaml\n" in r.stdout
    # From elsewhere altogether.
    monkeypatch.chdir(tmp_path)
    r = _verify(work / "build" / f"{NAME}.manifest.json")
    assert r.exit_code == 0 and r.stderr == "", r.stderr
    # The tree moved without its mission: mission_file from here, as before the key.
    moved = tmp_path / "elsewhere" / "build"
    moved.parent.mkdir()
    os.rename(work / "build", moved)
    monkeypatch.chdir(work)
    r = _verify(moved / f"{NAME}.manifest.json")
    assert r.exit_code == 0 and r.stderr == "" and "  mission: missions/m.yaml\n" in r.stdout
    monkeypatch.chdir(tmp_path)
    r = _verify(moved / f"{NAME}.manifest.json")
    assert r.exit_code == 0 and "mission not checked" in r.stdout
    assert r.stderr.startswith("missions/m.yaml: warning: the mission file is not there")


@pytest.mark.parametrize("target", ["/etc/passwd", "copy"])
def test_an_output_replaced_by_a_symlink_is_refused_not_followed(out, target):
    """Even when the manifest's hash, size and own SHA-256 are edited to match the target
    (``/etc/passwd``, or a link to an identical copy of the output itself)."""
    out, manifest, _ = out
    upload = out / f"{NAME}.upload.csv"
    if target == "copy":
        target = str(out.parent / "copy.csv")
        (out.parent / "copy.csv").write_bytes(upload.read_bytes())
    with open(target, "rb") as fh:
        content = fh.read()
    upload.unlink()
    upload.symlink_to(target)
    _rewrite(manifest, lambda d: d["outputs"].__setitem__(
        upload.name, {"sha256": hashlib.sha256(content).hexdigest(), "bytes": len(content)}))
    r = _verify(manifest)
    assert r.exit_code == 1
    assert r.stderr == f"{upload}: is a symbolic link: refused, not read\n"


@pytest.mark.parametrize("kind", ["fifo", "dev-zero-link", "fifo-link"])
def test_an_output_replaced_by_a_fifo_or_a_link_to_a_device_is_refused_at_once(out, kind):
    out, manifest, _ = out
    upload = out / f"{NAME}.upload.csv"
    upload.unlink()
    if kind == "fifo":
        os.mkfifo(upload)
        expected = "is a FIFO: refused, not read"
    elif kind == "fifo-link":
        os.mkfifo(out.parent / "pipe")
        upload.symlink_to(out.parent / "pipe")
        expected = "is a symbolic link: refused, not read"
    else:
        upload.symlink_to("/dev/zero")
        expected = "is a symbolic link: refused, not read"
    r = _limited_run(["verify", manifest])
    assert r.returncode == 1 and r.stderr == f"{upload}: {expected}\n"


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "link", "big"])
def test_a_manifest_that_is_not_a_regular_file_is_refused_at_once(tmp_path, out, kind):
    _, manifest, _ = out
    if kind == "fifo":
        path = tmp_path / "fifo.manifest.json"
        os.mkfifo(path)
        message = "is a FIFO: refused, not read"
    elif kind == "dev-zero":
        path, message = "/dev/zero", "is a character device: refused, not read"
    elif kind == "link":
        path = tmp_path / "link.manifest.json"
        path.symlink_to(manifest)
        message = "is a symbolic link: refused, not read"
    else:
        path = tmp_path / "big.manifest.json"
        with open(path, "wb") as fh:
            fh.truncate(5 << 20)  # sparse: its size alone refuses it
        message = f"is {5 << 20} bytes, more than the {4 << 20} expected: refused, not read"
    r = _limited_run(["verify", path])
    assert r.returncode == 2 and r.stderr == f"{path}: {message}\n" and r.stdout == ""


def _manifest_text(outputs):
    return json.dumps({"manifest_version": 1, "mission": "m", "mission_file": "m.yaml",
                       "mission_sha256": "0" * 64, "outputs": outputs})


GOOD = {"sha256": "0" * 64, "bytes": 1}


@pytest.mark.parametrize("text, message", [
    ("{not json", "line 1 column 2: Expecting property name enclosed in double quotes"),
    ('{"manifest_version": 7}', 'not an odinc manifest (expected "manifest_version": 1)'),
    ('{"manifest_version": true}', 'not an odinc manifest (expected "manifest_version": 1)'),
    ("[" * 100_000 + "]" * 100_000, "nested deeper than 16 levels: not an odinc manifest"),
    ('{"a": 1, "a": 2}', "a: given twice"),
    ('{"manifest_version": NaN}', "NaN: not a number JSON allows"),
    ('{"manifest_version": 1e999}', "1e999: beyond the range of a float"),
    ('{"a": -1e400}', "-1e400: beyond the range of a float"),  # exit 3 in a field, before
    ('{"a": ' + "9" * 5000 + "}", "an integer of 5000 digits (at most 100)"),  # Python's limit
    (b"\xff\xfe{}", "not UTF-8 text (byte 0)"),
    (_manifest_text({"../x": GOOD}), "outputs.../x: expected a path inside the manifest's directory"),
    (_manifest_text({"/etc/passwd": GOOD}), "outputs./etc/passwd: expected a path inside"),
    (_manifest_text({"a\u0000b": GOOD}), 'outputs."a\\u0000b": expected a path inside'),
    (_manifest_text({"sub/x": GOOD}), "outputs.sub/x: expected a path inside"),
    (_manifest_text({"x": {"sha256": "0" * 63, "bytes": 1}}), "outputs.x.sha256: expected 64"),
    (_manifest_text({"x": {"sha256": "0" * 64, "bytes": "1"}}), "outputs.x.bytes: expected a whole"),
    (_manifest_text({"x": {"sha256": "0" * 64, "bytes": -1}}), "outputs.x.bytes: expected a whole"),
    (_manifest_text({"x": [1]}), 'outputs.x: expected {"sha256"'),
    (_manifest_text({}), 'not an odinc manifest: no "outputs"'),
    ('{"manifest_version": 1, "mission": 3}', "mission: expected a non-empty string"),
])
def test_a_malformed_manifest_is_exit_2_in_one_line(tmp_path, text, message):
    path = tmp_path / "m.manifest.json"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    r = _verify(path)
    assert r.exit_code == 2 and r.stdout == ""
    assert r.stderr.startswith(f"{path}: {message}") and len(r.stderr.splitlines()) == 1


def test_missing_and_directory_manifests(tmp_path):
    r = _verify(tmp_path / "nope.json")
    assert r.exit_code == 2 and r.stderr == f"{tmp_path / 'nope.json'}: no such file\n"
    r = _verify(tmp_path)
    assert r.exit_code == 2
    assert r.stderr == f"{tmp_path}: is a directory: refused, not read; give DIR/NAME.manifest.json\n"


def test_a_missing_output_and_a_size_mismatch_are_named(out):
    out, manifest, _ = out
    (out / f"{NAME}.plan.json").unlink()
    upload = out / f"{NAME}.upload.csv"
    size = upload.stat().st_size
    upload.write_bytes(upload.read_bytes()[:-1])
    r = _verify(manifest)
    assert r.exit_code == 1
    assert r.stderr.splitlines() == [
        f"{upload}: {size - 1} bytes, the manifest says {size}",
        f"{out / (NAME + '.plan.json')}: missing (listed in {manifest.name})"]
