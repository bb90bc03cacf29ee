"""odinc/report/manifest.py: NAME.manifest.json written (the resolved inputs, the digest of
every output as its bytes are written, its own canonical SHA-256) and read back for
``odinc verify`` (parse_manifest's refusals, read_regular's).

What ``odinc verify`` does with a manifest is tests/system/test_verify.py's.
"""

from __future__ import annotations

import hashlib
import io
import json
import os

import numpy as np
import pytest
from conftest import PAPER, compiled_shipped, mission
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.compiler.pipeline import compile_mission
from odinc.report.atomic import write_atomically
from odinc.report.json_output import to_json
from odinc.report.manifest import (
    MANIFEST_MAX_DEPTH,
    MANIFEST_VERSION,
    ManifestError,
    OutputDigest,
    Refused,
    _depth_ok,
    canonical_sha256,
    digesting,
    manifest_json,
    manifest_writer,
    parse_manifest,
    read_regular,
    resolved_inputs,
    shown,
)

HEX = "0123456789abcdef" * 4


def test_the_canonical_sha256_is_of_the_sorted_ascii_json_without_its_own_key():
    """The text hashed, written out: keys sorted, no spaces, é as \\u00e9."""
    text = '{"a":[2.5,"\\u00e9"],"b":1}'
    expected = hashlib.sha256(text.encode("ascii")).hexdigest()
    assert canonical_sha256({"b": 1, "a": [2.5, "é"]}) == expected
    assert canonical_sha256({"a": [2.5, "é"], "manifest_sha256": "x" * 64, "b": 1}) == expected
    assert canonical_sha256({"a": [2.5, "é"], "b": 1.0}) != expected  # 1.0 is written 1.0
    with pytest.raises(ValueError):
        canonical_sha256({"a": float("nan")})


def test_a_digest_takes_the_bytes_as_they_are_written(tmp_path):
    """Text (UTF-8), bytes and a streaming writer: each file's digest is the SHA-256 and
    size of the bytes on disk, the writer's taken while it writes."""
    def stream(fh):
        fh.write("t_s,é\n")
        fh.writelines(["1,2\n", "3,4\n"])

    contents = {tmp_path / "a.csv": "x,é\n", tmp_path / "b.png": b"\x89PNG\x00", tmp_path / "c.csv": stream}
    digests = {path: OutputDigest() for path in contents}
    write_atomically({path: digesting(content, digests[path]) for path, content in contents.items()})
    for path, digest in digests.items():
        data = path.read_bytes()
        assert (digest.sha256, digest.bytes) == (hashlib.sha256(data).hexdigest(), len(data)), path.name
    assert digests[tmp_path / "c.csv"].bytes == len("t_s,é\n1,2\n3,4\n".encode())


@pytest.fixture(scope="module")
def example1():
    return compiled_shipped(PAPER / "example1-surge.yaml")


def test_the_manifest_hashes_itself_as_verify_reads_it(example1):
    """manifest_sha256 is the canonical SHA-256 of the rest as parsed back from the text
    written; parse_manifest reads the text back, and its content matches."""
    digest = OutputDigest()
    digest.update(b"t_s\n")
    data = manifest_json(example1, "example1-surge", "m.yaml", HEX, {"m.upload.csv": digest}, mission_bytes=42)
    assert next(iter(data)) == "manifest_version" and list(data)[-1] == "manifest_sha256"
    assert data["outputs"] == {"m.upload.csv": {"sha256": hashlib.sha256(b"t_s\n").hexdigest(), "bytes": 4}}
    assert data["manifest_sha256"] == canonical_sha256(json.loads(to_json(data)))
    buf = io.StringIO()
    manifest_writer(example1, "example1-surge", "m.yaml", HEX, {"m.upload.csv": digest}, mission_bytes=42)(buf)
    assert buf.getvalue() == to_json(data)
    read = parse_manifest(buf.getvalue().encode())
    assert read.content_matches() and read.outputs == {"m.upload.csv": (digest.sha256, 4)}
    assert (read.name, read.mission_file, read.mission_sha256, read.mission_bytes) == (
        "example1-surge", "m.yaml", HEX, 42)
    assert "mission_bytes" not in manifest_json(example1, "x", "m.yaml", HEX, {})
    assert "mission_file_from_manifest" not in manifest_json(example1, "x", "m.yaml", HEX, {})
    data = manifest_json(example1, "x", "m.yaml", HEX, {"m.upload.csv": digest},
                         mission_from_manifest="../m.yaml")
    assert parse_manifest(to_json(data).encode()).mission_file_from_manifest == "../m.yaml"
    assert list(data).index("mission_file_from_manifest") == list(data).index("mission_file") + 1


def test_the_resolved_inputs_are_the_model_in_si(example1):
    inputs = resolved_inputs(example1)
    model, layout = example1.model, example1.layout
    assert inputs["vehicle"]["mass_kg"] == float(model.mass_kg) == 126.0  # Example 1's own mass
    assert inputs["vehicle"]["drag"] == model.drag.tolist() and inputs["vehicle"]["restoring"] == "ignore"
    assert inputs["thrusters"]["preset"] == "odin8"
    assert [u["name"] for u in inputs["thrusters"]["units"]] == list(layout.names)
    assert inputs["thrusters"]["units"][0]["direction"] == pytest.approx(layout.direction[:, 0].tolist())
    assert (inputs["bulb"], inputs["camera"]) == (None, None)
    assert inputs["discretise"]["method"] == "impulse" and inputs["start"]["attitude_deg"] == [0.0, 0.0, 0.0]


def test_every_key_that_changes_the_outputs_is_resolved(example1):
    """Every ``discretise:`` key, the thrusters' ``allocation`` and ``margin`` (which sets
    ``auto`` durations), and ``lost_dof`` (which re-plans legs): the margin, the attitude
    deviation limit and ``lost_dof`` were missing (found by an attack)."""
    inputs = resolved_inputs(example1)
    d = example1.mission.discretise
    assert set(inputs["discretise"]) == set(type(d).model_fields)
    assert inputs["discretise"]["max_attitude_deviation_deg"] == d.max_attitude_deviation_deg == 30
    assert inputs["thrusters"]["margin"] == example1.mission.thrusters.margin == 0.1
    assert inputs["lost_dof"] == "refuse"


def test_the_resolved_bulb_and_camera():
    c = compile_mission(mission([{"kind": "hold", "duration_s": 1}], bulb="pool_scale",
                                start={"position_m": [-6, 0, 1.5]}))
    inputs = resolved_inputs(c)
    assert inputs["bulb"]["radius_m"] == 0.5 and inputs["bulb"]["nose_m"] == [-4.0, 0.0, 2.75]
    assert inputs["bulb"]["heading_rad"] == pytest.approx(np.pi) and inputs["bulb"]["vehicle_radius_m"] == 0.32
    assert inputs["camera"]["fov_rad"] == pytest.approx(np.radians([60.0, 45.0]).tolist())


# --- reading a manifest back -------------------------------------------------------------------
def _manifest(**changes) -> dict:
    data = {"manifest_version": MANIFEST_VERSION, "mission": "m", "mission_file": "m.yaml",
            "mission_sha256": HEX, "mission_bytes": 10, "outputs": {"m.upload.csv": {"sha256": HEX, "bytes": 5}}}
    data.update(changes)
    return data


def _refusal(raw) -> str:
    with pytest.raises(ManifestError) as info:
        parse_manifest(raw if isinstance(raw, bytes) else json.dumps(raw).encode())
    return str(info.value)


def test_a_manifest_odinc_writes_is_read():
    m = parse_manifest(json.dumps(_manifest()).encode())
    assert m.outputs == {"m.upload.csv": (HEX, 5)} and m.self_sha256 is None and not m.content_matches()
    signed = _manifest()
    signed["manifest_sha256"] = canonical_sha256(signed)
    assert parse_manifest(json.dumps(signed).encode()).content_matches()
    signed["mission_bytes"] = 11
    assert not parse_manifest(json.dumps(signed).encode()).content_matches()
    assert parse_manifest(json.dumps({k: v for k, v in _manifest().items() if k != "mission_bytes"})
                          .encode()).mission_bytes is None  # a manifest of odinc before 0.2


@pytest.mark.parametrize("data, message", [
    (_manifest(manifest_version=2), 'not an odinc manifest (expected "manifest_version": 1)'),
    (_manifest(manifest_version=True), 'not an odinc manifest (expected "manifest_version": 1)'),
    ([1], 'not an odinc manifest (expected "manifest_version": 1)'),
    (_manifest(mission=""), "mission: expected a non-empty string without NUL"),
    (_manifest(mission_file="m\0.yaml"), "mission_file: expected a non-empty string without NUL"),
    (_manifest(mission_file_from_manifest=3),
     "mission_file_from_manifest: expected a non-empty string without NUL"),
    (_manifest(mission_file_from_manifest=""),
     "mission_file_from_manifest: expected a non-empty string without NUL"),
    (_manifest(mission_sha256=HEX.upper()), "mission_sha256: expected 64 lower-case hex digits"),
    (_manifest(mission_sha256=HEX[:-1]), "mission_sha256: expected 64 lower-case hex digits"),
    (_manifest(mission_bytes=-1), "mission_bytes: expected a whole number of bytes"),
    (_manifest(mission_bytes=True), "mission_bytes: expected a whole number of bytes"),
    (_manifest(manifest_sha256="x"), "manifest_sha256: expected 64 lower-case hex digits"),
    (_manifest(outputs={}), 'not an odinc manifest: no "outputs"'),
    (_manifest(outputs={"../m.csv": {"sha256": HEX, "bytes": 1}}), "outputs.../m.csv: expected a path inside"),
    (_manifest(outputs={"..": {"sha256": HEX, "bytes": 1}}), "outputs...: expected a path inside"),
    (_manifest(outputs={"a\\b": {"sha256": HEX, "bytes": 1}}), "outputs.a\\b: expected a path inside"),
    (_manifest(outputs={"a\nb": {"sha256": HEX, "bytes": 1}}), 'outputs."a\\nb": expected a path inside'),
    (_manifest(outputs={"a": [HEX, 1]}), 'outputs.a: expected {"sha256": 64 hex digits, "bytes": N}'),
    (_manifest(outputs={"a": {"sha256": "0" * 63, "bytes": 1}}), "outputs.a.sha256: expected 64 lower-case hex"),
    (_manifest(outputs={"a": {"sha256": HEX, "bytes": 1.0}}), "outputs.a.bytes: expected a whole number of bytes"),
])
def test_what_is_not_a_manifest_odinc_writes_is_refused_in_one_line(data, message):
    assert _refusal(data).startswith(message)


def test_malformed_text_is_refused_with_its_place():
    assert _refusal(b'{"a": 1,\n "a": 2}') == "a: given twice"
    assert _refusal(b'{"a": NaN}') == "NaN: not a number JSON allows"
    assert _refusal(b'{"a": -Infinity}') == "-Infinity: not a number JSON allows"
    # Valid JSON that is no float (an internal error, exit 3, before: found by an attack)
    assert _refusal(b'{"a": 1e999}') == "1e999: beyond the range of a float"
    assert _refusal(b'{"a": 1' + b"0" * 400 + b'.5}') == "1" + "0" * 23 + "...: beyond the range of a float"
    assert _refusal(b'{"a": ' + b"7" * 101 + b"}") == "an integer of 101 digits (at most 100)"
    assert _refusal(b'{"a": ' + b"7" * 100 + b"}").startswith("not an odinc manifest")  # read
    assert _refusal(b'{"a": -' + b"7" * 100 + b"}").startswith("not an odinc manifest")  # its sign
    assert _refusal(b'{"a": \xff}') == "not UTF-8 text (byte 6)"
    assert _refusal(b'{"a": 1,\n  }') == "line 2 column 3: Expecting property name enclosed in double quotes"
    deep = b"[" * (MANIFEST_MAX_DEPTH + 1) + b"]" * (MANIFEST_MAX_DEPTH + 1)
    assert _refusal(deep) == f"nested deeper than {MANIFEST_MAX_DEPTH} levels: not an odinc manifest"
    assert _refusal(b"[" * 100_000) == f"nested deeper than {MANIFEST_MAX_DEPTH} levels: not an odinc manifest"


def _depth(value) -> int:
    if isinstance(value, dict):
        return 1 + max((_depth(v) for v in value.values()), default=0)
    if isinstance(value, list):
        return 1 + max((_depth(v) for v in value), default=0)
    return 0


TEXT = st.text(alphabet='ab"\\[]{}', max_size=5)
NESTED = st.recursive(st.none() | st.integers() | TEXT,
                      lambda inner: st.lists(inner, max_size=3) | st.dictionaries(TEXT, inner, max_size=3),
                      max_leaves=12)


@settings(max_examples=80, deadline=None)
@given(NESTED, st.integers(0, 6))
def test_the_depth_is_counted_outside_strings(value, limit):
    """Oracle: the depth of the parsed structure; brackets, quotes and backslashes inside
    strings do not count."""
    assert _depth_ok(json.dumps(value).encode(), limit) == (_depth(value) <= limit)


def test_names_from_a_file_are_shown_on_one_line():
    assert shown("m.upload.csv") == "m.upload.csv" and shown("é") == "é"
    assert shown("a\nb") == '"a\\nb"' and shown("\x1b[2J") == '"\\u001b[2J"'


# --- reading a file that must be a regular file ------------------------------------------------
def test_read_regular_allocates_what_it_reads_not_its_cap(tmp_path):
    """The cap is a manifest's recorded size, which an edited manifest can make a petabyte:
    read(cap + 1) allocated that at once (MemoryError: verify said exit 4, out of memory).
    A small file under a huge cap is read as it is."""
    (tmp_path / "m.json").write_bytes(b"12345")
    assert read_regular(str(tmp_path / "m.json"), max_bytes=10**15) == b"12345"
    big = bytes(range(256)) * 9000  # over one piece of 1 MiB
    (tmp_path / "big").write_bytes(big)
    assert read_regular(str(tmp_path / "big"), max_bytes=10**15) == big


def test_read_regular_reads_a_regular_file_up_to_its_cap(tmp_path):
    (tmp_path / "m.json").write_bytes(b"12345")
    assert read_regular(str(tmp_path / "m.json"), max_bytes=5) == b"12345"
    with pytest.raises(Refused, match="is 5 bytes, more than the 4 expected: refused, not read"):
        read_regular(str(tmp_path / "m.json"), max_bytes=4)
    fd = os.open(tmp_path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        assert read_regular("m.json", dir_fd=fd, max_bytes=10) == b"12345"
    finally:
        os.close(fd)
    with pytest.raises(FileNotFoundError):
        read_regular(str(tmp_path / "missing"), max_bytes=10)


def test_read_regular_refuses_what_is_not_a_regular_file_without_reading_it(tmp_path):
    """A symlink is refused (not followed) unless asked to follow; a FIFO is refused
    without being opened (nothing writes into this one: an open would wait); a
    directory is refused."""
    (tmp_path / "real").write_bytes(b"data")
    (tmp_path / "link").symlink_to(tmp_path / "real")
    os.mkfifo(tmp_path / "fifo")
    for name, kind in (("link", "a symbolic link"), ("fifo", "a FIFO"), (".", "a directory")):
        with pytest.raises(Refused) as info:
            read_regular(str(tmp_path / name), max_bytes=100)
        assert str(info.value) == f"is {kind}: refused, not read"
    assert read_regular(str(tmp_path / "link"), max_bytes=100, follow_symlinks=True) == b"data"


def test_a_file_swapped_between_the_look_and_the_open_is_refused(tmp_path, monkeypatch):
    """What a swap after the ``stat`` looks like, made by a ``stat`` that reports another
    file: a symlink put there is not followed (O_NOFOLLOW), and a regular file that is not
    the one looked at (another inode) is not read."""
    (tmp_path / "real").write_bytes(b"data")
    (tmp_path / "other").write_bytes(b"else")
    (tmp_path / "link").symlink_to(tmp_path / "real")
    real_stat = os.stat
    looked_at = {str(tmp_path / "link"): tmp_path / "real", str(tmp_path / "real"): tmp_path / "other"}

    def stat(path, *args, **kwargs):
        return real_stat(looked_at.get(str(path), path), *args, **kwargs)

    monkeypatch.setattr(os, "stat", stat)
    with pytest.raises(Refused, match="is a symbolic link: refused, not followed"):
        read_regular(str(tmp_path / "link"), max_bytes=100)
    with pytest.raises(Refused, match="changed while it was opened: refused, not read"):
        read_regular(str(tmp_path / "real"), max_bytes=100)
