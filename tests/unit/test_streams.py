"""odinc/cli/streams.py: the command line's stdout and stderr, which drop what is written after
their reader left (EPIPE) instead of raising, so that the command keeps its exit code; other
write errors are still raised (a full disk is the environment's failure, exit 4)."""

from __future__ import annotations

import io
import os

import pytest

from odinc.cli.streams import _DroppingWriter, outliving


def test_writes_after_the_reader_left_are_dropped_and_the_stream_stays_usable():
    """A pipe whose reading end is closed: the first write finds EPIPE; it and every later
    write and flush are accepted (dropped), none raises."""
    read, write = os.pipe()
    os.close(read)
    try:
        raw = _DroppingWriter(write)
        assert raw.write(b"lost") == 4 and raw.broken
        assert raw.write(memoryview(b"more")) == 4
        text = io.TextIOWrapper(io.BufferedWriter(_DroppingWriter(write)), encoding="utf-8")
        text.write("line\n" * 10_000)  # more than a pipe's buffer
        text.flush()
    finally:
        os.close(write)


def test_what_is_written_before_reaches_the_reader():
    read, write = os.pipe()
    try:
        raw = _DroppingWriter(write)
        assert raw.write(b"kept") == 4 and not raw.broken
        assert os.read(read, 4) == b"kept"
    finally:
        os.close(read)
        os.close(write)


def test_other_write_errors_are_raised():
    """/dev/full: ENOSPC is no reader's choice: raised, as a plain stream raises it."""
    with open("/dev/full", "wb", buffering=0) as full:
        raw = _DroppingWriter(full.fileno())
        with pytest.raises(OSError) as info:
            raw.write(b"x")
        assert info.value.errno == 28 and not raw.broken


def test_the_replacement_keeps_the_streams_encoding_and_errors_and_its_descriptor():
    """The stream on the same descriptor, the same encoding and errors handler; one without
    a descriptor (a test's capture) is returned as it is; closing it leaves the descriptor
    open (the interpreter's own stream owns it)."""
    read, write = os.pipe()
    try:
        with open(write, "w", encoding="latin-1", errors="backslashreplace", closefd=False) as base:
            stream = outliving(base)
            assert (stream.fileno(), stream.encoding, stream.errors) == (
                write, "latin-1", "backslashreplace")
            stream.write("é€\n")
            stream.flush()
            assert os.read(read, 100) == "é\\u20ac\n".encode("latin-1")
            stream.close()
            os.fstat(write)  # still open
        capture = io.StringIO()
        assert outliving(capture) is capture
    finally:
        os.close(read)
        os.close(write)


def test_an_unbuffered_stream_stays_unbuffered_and_a_line_buffered_one_line_buffered():
    """python -u / PYTHONUNBUFFERED (common in containers): the interpreter's streams write
    through to the descriptor; the replacement did not, and stderr held its lines until the
    exit (found by a review). Each keeps the original's write-through and line buffering."""
    read, write = os.pipe()
    try:
        unbuffered = io.TextIOWrapper(io.FileIO(write, "w", closefd=False), encoding="utf-8",
                                      write_through=True)
        stream = outliving(unbuffered)
        assert stream.write_through and not isinstance(stream.buffer, io.BufferedWriter)
        stream.write("no newline")
        assert os.read(read, 100) == b"no newline"  # at once, as the original would
        lined = io.TextIOWrapper(io.BufferedWriter(io.FileIO(write, "w", closefd=False)),
                                 encoding="utf-8", line_buffering=True)
        stream = outliving(lined)
        stream.write("a line\n")
        assert stream.line_buffering and os.read(read, 100) == b"a line\n"
    finally:
        os.close(read)
        os.close(write)


def test_a_full_device_is_raised_once_and_then_dropped_and_an_empty_write_is_nothing():
    """After ENOSPC, later writes are dropped: the bytes left in a buffer would fail again
    at the interpreter's exit and make the exit code 120 (`2>/dev/full`; found by a
    review). An empty write (click probes streams with one) writes nothing and is no failure."""
    with open("/dev/full", "wb", buffering=0) as full:
        raw = _DroppingWriter(full.fileno())
        assert raw.write(b"") == 0 and not raw.failed
        with pytest.raises(OSError):
            raw.write(b"x")
        assert raw.failed and raw.write(b"later") == 5
