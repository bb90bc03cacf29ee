"""odinc/report/atomic.py: the atomic writer (issue #13).

Every outcome is checked on the directory itself: which files exist, their bytes, and that
no temporary file of odinc's naming (``.NAME.odinc-PID-TOKEN.tmp``) is left behind.
"""

from __future__ import annotations

import errno
import io
import os
import re
import signal
import stat
import subprocess
import threading
import time
from pathlib import Path

import pytest

from odinc.report.atomic import (
    _TEMPORARY,
    STALE_TEMPORARY_S,
    DirectoryInTheWayError,
    NotRegularFileError,
    check_regular,
    not_regular,
    remove_stale_temporaries,
    temporary_name,
    write_atomically,
)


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


# --- what may not be replaced, checked before anything is written -----------------------------
def test_what_is_not_a_regular_file_is_named_and_what_is_replaceable_is_none(tmp_path):
    """A FIFO, a socket, a character device and a directory are named; a missing path, a
    regular file and a symlink (even a dangling one: replaced, never followed) are None.
    The FIFO is only ``lstat``-ed: opening it would wait for a writer."""
    import socket

    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "dir").mkdir()
    (tmp_path / "file").write_text("x")
    (tmp_path / "link").symlink_to(tmp_path / "nowhere")
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(tmp_path / "sock"))
        tail = ", not a regular file; odinc replaces only regular files"
        assert not_regular(tmp_path / "fifo") == "is a FIFO" + tail
        assert not_regular(tmp_path / "sock") == "is a socket" + tail
        assert not_regular(tmp_path / "dir") == "is a directory" + tail
        assert not_regular(Path(os.devnull)) == "is a character device" + tail
        assert [not_regular(tmp_path / n) for n in ("missing", "file", "link")] == [None, None, None]
    finally:
        sock.close()


def test_check_regular_raises_the_error_of_its_kind(tmp_path):
    (tmp_path / "dir").mkdir()
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(DirectoryInTheWayError) as info:
        check_regular(tmp_path / "dir")
    assert isinstance(info.value, IsADirectoryError) and info.value.filename == str(tmp_path / "dir")
    with pytest.raises(NotRegularFileError) as info:
        check_regular(tmp_path / "fifo")
    assert not isinstance(info.value, IsADirectoryError) and info.value.errno == errno.EEXIST
    assert info.value.strerror.startswith("is a FIFO") and info.value.filename == str(tmp_path / "fifo")
    check_regular(tmp_path / "missing")


def test_a_fifo_among_the_targets_stops_the_write_before_any_directory_is_made(tmp_path):
    os.mkfifo(tmp_path / "m.upload.csv")
    with pytest.raises(NotRegularFileError):
        write_atomically({tmp_path / "new" / "m.plan.json": "{}\n", tmp_path / "m.upload.csv": "t_s\n"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.upload.csv"]


def test_a_directory_that_cannot_be_made_is_reported_at_the_target(tmp_path):
    """The parent of ``sub/m.csv`` is a file: the error names the file to be written."""
    (tmp_path / "sub").write_text("a file")
    with pytest.raises(OSError) as info:
        write_atomically({tmp_path / "sub" / "m.csv": "x\n"})
    assert info.value.filename == str(tmp_path / "sub" / "m.csv")
    assert (tmp_path / "sub").read_text() == "a file"


def test_a_failed_write_removes_the_directories_it_made_and_only_those(tmp_path, monkeypatch):
    """A write that fails after its directories were made (a full disk: ENOSPC while a file
    is written; a name too long three levels down) left them behind, empty: "a failed
    command writes nothing" (found by an attack). The directories it made are removed, the
    ones that were there stay, and a directory another writer filled meanwhile stays."""
    from odinc.report import atomic

    (tmp_path / "there").mkdir()
    (tmp_path / "there" / "kept.txt").write_text("kept")

    def full(fd, content):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic, "_write_one", full)
    with pytest.raises(OSError, match="No space left"):
        write_atomically({tmp_path / "there" / "a" / "b" / "m.csv": "x\n",
                          tmp_path / "c" / "m.json": "{}\n"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["there"]
    assert [p.name for p in (tmp_path / "there").iterdir()] == ["kept.txt"]
    monkeypatch.undo()
    long_name = "d" * 300
    with pytest.raises(OSError) as info:
        write_atomically({tmp_path / "x" / long_name / "y" / "m.csv": "x\n"})
    assert info.value.errno == errno.ENAMETOOLONG
    assert sorted(p.name for p in tmp_path.iterdir()) == ["there"]

    def another_writer(fd, content):  # a concurrent odinc's file lands in a made directory
        (tmp_path / "shared" / "theirs.csv").write_text("theirs")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic, "_write_one", another_writer)
    with pytest.raises(OSError):
        write_atomically({tmp_path / "shared" / "m.csv": "x\n"})
    assert [p.name for p in (tmp_path / "shared").iterdir()] == ["theirs.csv"]


# --- the files written -------------------------------------------------------------------------
def test_temporary_names_carry_the_marker_pid_and_a_fresh_token(tmp_path):
    target = tmp_path / "m.upload.csv"
    names = {temporary_name(target) for _ in range(20)}
    assert len(names) == 20 and all(n.parent == tmp_path for n in names)
    for name in names:
        marked = re.fullmatch(_TEMPORARY, name.name)
        assert marked and marked.group(1) == "m.upload.csv" and int(marked.group(2)) == os.getpid()


def test_outputs_get_the_mode_a_plain_open_gives_and_text_is_not_translated(tmp_path):
    """The temporary files are created 0600; an output is 0666 & ~umask, as ``open``
    would make it. Text is written as given: a ``\\r\\n`` stays two bytes."""
    old = os.umask(0o027)
    try:
        write_atomically({tmp_path / "a.csv": "x\r\ny\n", tmp_path / "b.png": b"\x89PNG"})
    finally:
        os.umask(old)
    for name in ("a.csv", "b.png"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == 0o640, name
    assert (tmp_path / "a.csv").read_bytes() == b"x\r\ny\n"


def test_stale_is_older_than_stale_temporary_s_by_the_clock_given(tmp_path):
    """``now_s`` is the clock: a dead run's file STALE_TEMPORARY_S + 1 s old goes, one a
    second short of it stays. A symlink and a directory of the marker's form stay (only
    regular files are removed, and a link is not followed)."""
    child = subprocess.Popen(["true"])
    child.wait()
    stale = tmp_path / f".m.upload.csv.odinc-{child.pid}-0123456789abcdef.tmp"
    stale.write_text("x")
    mtime = os.stat(stale).st_mtime
    assert remove_stale_temporaries(tmp_path, now_s=mtime + STALE_TEMPORARY_S - 1) == []
    elsewhere = tmp_path / "precious"
    elsewhere.write_text("keep")
    link = tmp_path / f".m.plan.json.odinc-{child.pid}-0123456789abcdef.tmp"
    link.symlink_to(elsewhere)
    directory = tmp_path / f".m.x.odinc-{child.pid}-0123456789abcdef.tmp"
    directory.mkdir()
    removed = remove_stale_temporaries(tmp_path, now_s=time.time() + STALE_TEMPORARY_S + 1)
    assert removed == [stale] and not stale.exists()
    assert link.is_symlink() and directory.is_dir() and elsewhere.read_text() == "keep"


def test_a_sigterm_during_the_renames_arrives_after_the_last(tmp_path, monkeypatch):
    """SIGTERM sent (to the main thread, where odinc's handler runs) while the first file
    is renamed into place is held until every rename is done: its handler sees the whole
    new set, never half of it."""
    seen = []
    files = {tmp_path / f"f{k}": f"new {k}\n" for k in range(3)}

    def handler(signum, frame):
        seen.append(sorted(p.read_text() for p in files if p.exists()))

    real = os.replace
    sent = []

    def replace(src, dst):
        if not sent:
            sent.append(dst)
            signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)
        return real(src, dst)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        monkeypatch.setattr(os, "replace", replace)
        write_atomically(files)
        monkeypatch.setattr(os, "replace", real)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert sent == [tmp_path / "f0"] and seen == [["new 0\n", "new 1\n", "new 2\n"]]


def test_one_directory_spelled_several_ways_is_locked_once(tmp_path, monkeypatch):
    """``out`` and ``/abs/out``, ``sub/../out`` and a symlink to it are one directory: locked
    once, or the second flock waits for the first, held by the same process, for ever (a
    CLI's outputs given as ``--csv a.csv --plot $PWD/b.png`` hung with no message)."""
    out = tmp_path / "out"
    (tmp_path / "sub").mkdir()
    out.mkdir()
    (tmp_path / "link").symlink_to(out)
    monkeypatch.chdir(tmp_path)
    files = {Path("out/a.txt"): "a", out / "b.txt": "b", Path("sub/../out/c.txt"): "c",
             Path("link/d.txt"): "d"}
    done = threading.Event()
    writer = threading.Thread(target=lambda: (write_atomically(files), done.set()), daemon=True)
    writer.start()
    writer.join(timeout=30)  # a hung writer stays blocked in its daemon thread
    assert done.is_set(), "write_atomically waited on its own lock"
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt", "c.txt", "d.txt"]


@pytest.mark.parametrize("name", ["p" * 251 + ".png", "é" * 125 + ".csv", "x" * 200 + ".csv"])
def test_a_name_as_long_as_the_directory_takes_is_written(tmp_path, name):
    """A target name of up to the directory's 255 bytes: the temporary file's name (the
    target's, a dot, and the marker's 36 bytes) was too long for names past 219 bytes, and
    a valid output was refused "File name too long" (found by an attack). The target's name
    is shortened in the temporary one, which keeps odinc's marker (the stale cleanup still
    knows it) and the directory's limit."""
    target = tmp_path / name
    tmp = temporary_name(target)
    assert len(os.fsencode(tmp.name)) <= 255 and re.fullmatch(_TEMPORARY, tmp.name)
    write_atomically({target: b"data"})
    assert target.read_bytes() == b"data" and _temporaries(tmp_path) == []
