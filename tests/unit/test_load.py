"""odinc/mission/load.py: a file read (or refused) before any YAML, the bytes checked before
decoding, the mission named, its provenance kept; pydantic plugins off while validating.

The bad contents of a mission file (each problem located) are tests/system/test_bad_input.py's.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest
from conftest import PAPER

from odinc.errors import MissionError
from odinc.mission.load import (
    MAX_FILE_BYTES,
    _without_pydantic_plugins,
    load_mission,
    parse_mission_text,
)

GOOD = "odinc: 1\nname: probe\nvehicle: odin\nlegs:\n  - kind: translate\n    delta_m: [1, 0, 0]\n    duration_s: 10\n"


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _load_problem(path) -> str:
    with pytest.raises(MissionError) as info:
        load_mission(path)
    (problem,) = info.value.problems
    return str(problem)


def _parse_problem(raw: bytes, stem: str = "m") -> str:
    with pytest.raises(MissionError) as info:
        parse_mission_text(raw, "m.yaml", stem)
    (problem,) = info.value.problems
    return str(problem)


def test_paper_missions_still_load():
    for path in sorted(PAPER.glob("*.yaml")):
        assert load_mission(path).name == path.stem


# --- files that are not mission files ---------------------------------------------------------------
def test_missing_file(tmp_path, monkeypatch):
    assert _load_problem(tmp_path / "nope.yaml") == f"{tmp_path / 'nope.yaml'}: no such file"
    # "-" is no file here: a user who meant standard input is told it is not read (found by
    # an attack: "-: no such file" alone).
    monkeypatch.chdir(tmp_path)
    assert _load_problem("-") == ("-: no such file (a mission is read from its file, not from "
                                  "standard input)")


def test_directory_instead_of_file(tmp_path):
    assert _load_problem(tmp_path) == f"{tmp_path}: is a directory, not a mission file"


def test_huge_file(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_bytes(GOOD.encode() + b"#" * MAX_FILE_BYTES)
    assert _load_problem(big).endswith(f": larger than {MAX_FILE_BYTES} bytes: not a mission file")


def test_binary_file(tmp_path):
    exe = tmp_path / "odinc.yaml"
    exe.write_bytes(b"\x7fELF\x02\x01\x01\x00" + bytes(range(256)))
    assert _load_problem(exe) == f"{exe}:1:8: contains NUL bytes: a binary file, not a YAML mission"


def test_read_error_is_reported_not_raised(tmp_path, monkeypatch):
    """What chmod 000 does for a user other than root, simulated so that it runs as root."""
    import odinc.mission.load

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    path = _write(tmp_path, "m.yaml", GOOD)
    monkeypatch.setattr(odinc.mission.load, "open", refuse, raising=False)
    assert _load_problem(path) == f"{path}: cannot read: Permission denied"


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root reads files whatever their mode")
def test_unreadable_file(tmp_path):
    locked = tmp_path / "locked.yaml"
    locked.write_text(GOOD)
    locked.chmod(0)
    try:
        assert _load_problem(locked) == f"{locked}: cannot read: Permission denied"
    finally:
        locked.chmod(0o600)


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    """Opened non-blocking: a FIFO nobody writes into is refused at once (a blocking open
    would hang this test)."""
    fifo = tmp_path / "m.yaml"
    os.mkfifo(fifo)
    assert _load_problem(fifo) == (f"{fifo}: is not a regular file (a FIFO, a device or a socket): "
                                   "a mission is a YAML file")


def test_the_size_limit_is_inclusive(tmp_path):
    """A file of exactly MAX_FILE_BYTES bytes is read; one byte more is not a mission."""
    padded = GOOD.encode() + b"#" * (MAX_FILE_BYTES - len(GOOD) - 1) + b"\n"
    assert len(padded) == MAX_FILE_BYTES
    path = tmp_path / "padded.yaml"
    path.write_bytes(padded)
    assert load_mission(path).raw == padded
    assert _parse_problem(padded + b"#") == f"m.yaml: larger than {MAX_FILE_BYTES} bytes: not a mission file"


# --- the bytes before the YAML ----------------------------------------------------------------
def test_nul_and_non_utf8_bytes_are_located_in_characters():
    """The first NUL byte, or the first byte that is not UTF-8, at its line and column
    counted in characters (é is two bytes and one column)."""
    assert _parse_problem(b"odinc: 1\nna\x00me: x\n") == (
        "m.yaml:2:3: contains NUL bytes: a binary file, not a YAML mission")
    assert _parse_problem(b"odinc: 1\ndescription: \xc3\xa9\xff\n") == (
        "m.yaml:2:15: not UTF-8 text (byte 24): a mission is a YAML text file; save it as UTF-8")


@pytest.mark.parametrize("encoding, name", [("utf-16", "UTF-16"), ("utf-16-be", "UTF-16"),
                                            ("utf-32", "UTF-32")])
def test_utf16_and_utf32_text_is_named_not_called_binary(encoding, name):
    """What a Windows editor saves as "Unicode": its NULs are half of each ASCII character,
    and "a binary file" would send a tired user looking for the wrong thing."""
    raw = GOOD.encode(encoding)
    if encoding == "utf-16-be":
        raw = b"\xfe\xff" + raw
    assert _parse_problem(raw) == (
        f"m.yaml:1:1: {name} text (its byte order mark says so): a mission is UTF-8 YAML; save "
        "it as UTF-8")


def test_a_byte_order_mark_is_not_part_of_the_text():
    """A UTF-8 byte order mark is no character of the first line (editors do not show it):
    neither the first key nor the columns of line 1 count it."""
    loaded = parse_mission_text(b"\xef\xbb\xbf" + GOOD.encode(), "m.yaml", "m")
    assert loaded.name == "probe" and loaded.source.values[("odinc",)] == (1, 8)
    assert _parse_problem(b"\xef\xbb\xbfodinc: 1\x07\n").startswith(
        "m.yaml:1:9: character '\\x07' (U+0007) is not allowed in YAML")


# --- the mission's name and provenance -----------------------------------------------------
def test_the_name_is_the_files_unless_the_mission_sets_one(tmp_path):
    unnamed = GOOD.replace("name: probe\n", "")
    assert load_mission(_write(tmp_path, "from-stem.yaml", unnamed)).name == "from-stem"
    assert load_mission(_write(tmp_path, "other.yaml", GOOD)).name == "probe"
    assert _parse_problem(unnamed.encode(), stem="my mission") == (
        "m.yaml:1:1: the file name 'my mission' cannot name the outputs; set 'name:' "
        "(letters, digits, '.', '_', '-', starting with a letter or digit, at most 64)")


def test_a_loaded_mission_keeps_the_bytes_it_was_read_from(tmp_path):
    """``raw`` is the file's bytes as read, ``sha256`` their digest (plan.json's
    ``mission_sha256``), the file shown as the path given, str or Path."""
    text = GOOD + "# a comment, é\r\n"
    path = tmp_path / "m.yaml"
    path.write_bytes(text.encode())
    for given in (path, str(path)):
        loaded = load_mission(given)
        assert loaded.raw == text.encode()
        assert loaded.sha256 == hashlib.sha256(text.encode()).hexdigest()
        assert loaded.source.file == str(path)


# --- pydantic's plugins ------------------------------------------------------------------------
@pytest.mark.parametrize("users", [None, "logfire"])
def test_plugins_are_off_only_while_loading(monkeypatch, users):
    """PYDANTIC_DISABLE_PLUGINS is odinc's only while it validates a mission file."""
    if users is None:
        monkeypatch.delenv("PYDANTIC_DISABLE_PLUGINS", raising=False)
    else:
        monkeypatch.setenv("PYDANTIC_DISABLE_PLUGINS", users)
    with _without_pydantic_plugins():
        assert os.environ["PYDANTIC_DISABLE_PLUGINS"] == "__all__"
    assert os.environ.get("PYDANTIC_DISABLE_PLUGINS") == users
    with pytest.raises(ValueError), _without_pydantic_plugins():
        raise ValueError
    assert os.environ.get("PYDANTIC_DISABLE_PLUGINS") == users


def test_validation_runs_with_the_plugins_off(monkeypatch):
    """The mission's models validate inside _without_pydantic_plugins (where pydantic
    looks for plugins, the first time a schema is built)."""
    from odinc.mission import load

    seen = []
    real = load.Mission.model_validate

    def spy(data):
        seen.append(os.environ.get("PYDANTIC_DISABLE_PLUGINS"))
        return real(data)

    monkeypatch.delenv("PYDANTIC_DISABLE_PLUGINS", raising=False)
    monkeypatch.setattr(load.Mission, "model_validate", spy)
    parse_mission_text(GOOD.encode(), "m.yaml", "m")
    assert seen == ["__all__"] and "PYDANTIC_DISABLE_PLUGINS" not in os.environ


def test_an_unknown_preset_is_one_problem_among_the_files_others():
    """`vehicle: odinx` (or `thrusters: odin9`) was the only problem reported: the shorthand
    was expanded before the mission's own validation, and its error stopped it. Each preset
    is now its section's own validator: every problem of the file, located."""
    raw = (b"odinc: 1\nvehicle: odinx\nthrusters: odin9\nlegs:\n  - kind: translate\n"
           b"    delta_m: [1, 0, 0]\n    duration_s: -10\n    frmae: body\n")
    with pytest.raises(MissionError) as info:
        parse_mission_text(raw, "m.yaml", "m")
    lines = [str(p) for p in info.value.problems]
    assert [line.split(": ")[0] for line in lines] == [
        "m.yaml:2:10", "m.yaml:3:12", "m.yaml:7:17", "m.yaml:8:5"]
    assert lines[0].startswith("m.yaml:2:10: vehicle: unknown vehicle preset 'odinx': did you "
                               "mean 'odin'?")
    assert lines[1].startswith("m.yaml:3:12: thrusters: unknown thrusters preset 'odin9': did "
                               "you mean 'odin8'?")
    assert "legs[0].duration_s" in lines[2] and "legs[0].frmae" in lines[3]
    # The shorthands themselves still mean their presets.
    loaded = parse_mission_text(GOOD.replace("vehicle: odin\n", "vehicle: odin\nthrusters: odin8\n")
                                .encode(), "m.yaml", "m")
    assert loaded.mission.vehicle.preset == "odin" and loaded.mission.thrusters.preset == "odin8"


def test_the_api_is_told_what_is_wrong_with_a_name_or_given_text():
    """Through odinc.api (found by an attack): an empty name read the current directory
    ("is a directory"), a NUL in a name raised open()'s bare ValueError, and a str given to
    parse_mission_text a TypeError of its BOM check; the first two are MissionErrors that
    say so, and a str is read as its UTF-8 bytes."""
    from odinc.mission.load import load_mission, parse_mission_text

    for name, message in (("", "'': an empty file name"), ("m\0.yaml", "a NUL byte")):
        with pytest.raises(MissionError, match=message):
            load_mission(name)
    text = "odinc: 1\nvehicle: odin\nlegs:\n  - {kind: hold, duration_s: 2.5}\n"
    assert parse_mission_text(text, "h.yaml", "h").mission.legs[0].duration_s == 2.5


def test_text_with_a_lone_surrogate_and_a_name_in_bytes(tmp_path):
    """A str holding a lone surrogate (U+D800, which no UTF-8 file can hold) raised
    UnicodeEncodeError, and a name in bytes a TypeError (found by a review): the text is
    refused as a file of the same bytes is, at the surrogate's line and column, and a
    surrogate-escaped byte (U+DCFF, what a file read with surrogateescape holds) as that
    byte; the name in bytes is the file's."""
    from odinc.mission.load import load_mission, parse_mission_text

    head = "odinc: 1\nvehicle: odin\nlegs: [{kind: hold, duration_s: 2}]\n"
    for text, where in ((head + "# \ud800\n", "h.yaml:4:3: "), (head + "# \udcff\n", "h.yaml:4:3: ")):
        with pytest.raises(MissionError, match=f"^{where}not UTF-8 text"):
            parse_mission_text(text, "h.yaml", "h")
    (tmp_path / "h.yaml").write_text(head, encoding="utf-8")
    name = os.fsencode(tmp_path / "h.yaml")

    class BytesPath:
        def __fspath__(self):
            return name

    for given in (name, bytearray(name), BytesPath()):
        assert load_mission(given).mission.legs[0].duration_s == 2


def test_a_bad_byte_after_a_bom_is_located_where_it_is():
    """The decoder's offset of a bad byte counts from after the byte order mark, so a file
    with a BOM was refused one line early (3:35 for a byte at 4:2; found by a review): the
    line, the column and the byte count the BOM's three bytes."""
    from odinc.mission.load import parse_mission_text

    body = b"odinc: 1\nvehicle: odin\nlegs: [{kind: hold, duration_s: 2}]\n#\xff\n"
    for raw, byte in ((body, len(body) - 2), (b"\xef\xbb\xbf" + body, len(body) + 1)):
        with pytest.raises(MissionError, match=rf"^m.yaml:4:2: not UTF-8 text \(byte {byte}\)"):
            parse_mission_text(raw, "m.yaml", "m")
    # On the first line the BOM is no column either (a review), for a bad byte or a NUL.
    for bad, message in ((b"\xff", "not UTF-8 text"), (b"\x00", "contains NUL bytes")):
        for head in (b"", b"\xef\xbb\xbf"):
            with pytest.raises(MissionError, match=rf"^m.yaml:1:5: {message}"):
                parse_mission_text(head + b"ab: " + bad + b"\n", "m.yaml", "m")
