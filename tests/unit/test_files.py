"""odinc/report/atomic.py: the atomic writer (issue #13).

Every outcome is checked on the directory itself: which files exist, their bytes, and that
no temporary file of odinc's naming (``.NAME.odinc-PID-TOKEN.tmp``) is left behind.
"""

from __future__ import annotations

import io
import os
import time

import pytest

from odinc.report.atomic import STALE_TEMPORARY_S, remove_stale_temporaries, write_atomically


def _temporaries(directory):
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


def test_text_bytes_and_callables_are_written(tmp_path):
    """A str is written as UTF-8 with \\n line ends, bytes as they are, and a callable
    writes into the open temporary file (the way large CSV and JSON are streamed)."""

    def stream(fh: io.TextIOBase) -> None:
        fh.writelines(f"{k},é\n" for k in range(3))

    files = {tmp_path / "a.txt": "x\ny\n", tmp_path / "b.png": b"\x89PNG\r\n\x00",
             tmp_path / "sub" / "c.csv": stream}
    write_atomically(files)
    assert (tmp_path / "a.txt").read_bytes() == b"x\ny\n"
    assert (tmp_path / "b.png").read_bytes() == b"\x89PNG\r\n\x00"
    assert (tmp_path / "sub" / "c.csv").read_bytes() == "0,é\n1,é\n2,é\n".encode()
    assert _temporaries(tmp_path) == [] and _temporaries(tmp_path / "sub") == []


def test_a_writer_that_fails_leaves_every_target_as_it_was(tmp_path):
    """A callable that raises half-way (as a full disk or a bug would): the old file keeps
    its bytes, the new one is not created, no temporary file is left."""
    old = tmp_path / "old.csv"
    old.write_text("old\n")

    def half(fh):
        fh.write("partial")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space"):
        write_atomically({tmp_path / "new.csv": "new\n", old: half})
    assert old.read_text() == "old\n" and not (tmp_path / "new.csv").exists()
    assert _temporaries(tmp_path) == []


def test_a_directory_in_the_way_stops_the_write_before_any_rename(tmp_path):
    """The issue's partial compile: NAME.plan.json an existing directory. Nothing is
    renamed (upload.csv and thrusters.csv do not appear), and the error names the target."""
    (tmp_path / "m.plan.json").mkdir()
    (tmp_path / "m.upload.csv").write_text("old upload\n")
    files = {tmp_path / "m.upload.csv": "new\n", tmp_path / "m.thrusters.csv": "new\n",
             tmp_path / "m.plan.json": "{}\n", tmp_path / "m.manifest.json": "{}\n"}
    with pytest.raises(IsADirectoryError) as info:
        write_atomically(files)
    assert info.value.filename == str(tmp_path / "m.plan.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.plan.json", "m.upload.csv"]
    assert (tmp_path / "m.upload.csv").read_text() == "old upload\n"


def test_a_failed_rename_puts_back_what_was_replaced(tmp_path, monkeypatch):
    """All-or-nothing renames for any set of files: the third of four renames fails; the
    two targets already replaced get their old bytes back, a target that did not exist is
    removed again."""
    a, b, c, d = (tmp_path / n for n in ("a", "b", "c", "d"))
    a.write_text("old a")
    for p in (c, d):
        p.write_text(f"old {p.name}")
    real = os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if len(calls) == 3:
            raise PermissionError(13, "Permission denied", str(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(PermissionError):
        write_atomically({a: "new a", b: "new b", c: "new c", d: "new d"})
    monkeypatch.setattr(os, "replace", real)
    assert [p.read_text() for p in (a, c, d)] == ["old a", "old c", "old d"]
    assert not b.exists() and _temporaries(tmp_path) == []


def test_an_existing_symlink_is_replaced_not_followed(tmp_path):
    """An output that is a symlink to a file elsewhere: the link is replaced by the new
    file; the file it pointed to is untouched."""
    elsewhere = tmp_path / "elsewhere.txt"
    elsewhere.write_text("precious\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "m.upload.csv").symlink_to(elsewhere)
    write_atomically({out / "m.upload.csv": "t_s\n"})
    assert not (out / "m.upload.csv").is_symlink()
    assert (out / "m.upload.csv").read_text() == "t_s\n" and elsewhere.read_text() == "precious\n"


def test_stale_temporaries_of_odincs_marker_are_removed_by_the_next_write(tmp_path):
    """A killed run's ``.NAME.odinc-PID-TOKEN.tmp`` (its PID no longer runs) older than
    STALE_TEMPORARY_S goes at the next write into the directory; one of a live process, a
    fresh one, and every file of another naming, old or not (a user's
    ``.thesis.20240101.tmp``, odinc's former ``.NAME.odinc-PID-TOKEN.tmp``), stay."""
    import subprocess

    child = subprocess.Popen(["true"])
    child.wait()  # a PID that no longer runs
    dead, live = child.pid, os.getppid()
    old_s = time.time() - STALE_TEMPORARY_S - 60
    stale = tmp_path / f".m.upload.csv.odinc-{dead}-0123456789abcdef.tmp"
    fresh = tmp_path / f".m.plan.json.odinc-{dead}-fedcba9876543210.tmp"
    alive = tmp_path / f".m.plan.json.odinc-{live}-00000000ffffffff.tmp"
    other = [tmp_path / ".m.upload.csv.tmp", tmp_path / "notes.tmp", tmp_path / ".x.toolong123.tmp",
             tmp_path / ".thesis.20240101.tmp", tmp_path / ".m.upload.csv.ab12cd_9.tmp",
             tmp_path / f".m.odinc-{dead}-0123456789abcdeg.tmp",
             tmp_path / f"m.odinc-{dead}-0123456789abcdef.tmp"]
    for p in (stale, fresh, alive, *other):
        p.write_text("x")
    for p in (stale, alive, *other):
        os.utime(p, (old_s, old_s))
    write_atomically({tmp_path / "m.upload.csv": "t_s\n"})
    assert not stale.exists() and fresh.exists() and alive.exists()
    assert all(p.read_text() == "x" for p in other)
    assert remove_stale_temporaries(tmp_path / "missing") == []


def test_each_file_is_fsynced_before_any_rename(tmp_path, monkeypatch):
    """The order that makes a ``kill -9`` harmless: every temporary file is written in the
    target's directory and fsynced, and only then is any renamed onto its target."""
    events = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (events.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace", lambda src, dst: (
        events.append(("replace", os.path.dirname(src) == os.path.dirname(dst))), real_replace(src, dst))[1])
    write_atomically({tmp_path / f"f{k}": f"{k}\n" for k in range(3)})
    # then the directory itself, so that the renames are on disk before "wrote" is printed
    assert events == ["fsync"] * 3 + [("replace", True)] * 3 + ["fsync"]
