"""Reading a mission file: bytes → YAML 1.2 data with positions → a validated Mission.

Every failure is a :class:`~odinc.errors.MissionError` whose problems carry the file, line
and column of what is wrong (``FILE:LINE:COL: FIELD.PATH: message``).
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
from collections.abc import Iterator
from dataclasses import field
from pathlib import Path

from pydantic import ValidationError

from odinc._record import ValueRecord, record
from odinc.errors import MissionError, Problem
from odinc.mission.messages import pydantic_problems
from odinc.mission.quoting import kind_of, show
from odinc.mission.schema import Mission
from odinc.mission.yaml12 import SourceMap, compose, position, to_data

#: A larger file is no mission (and is not read further).
MAX_FILE_BYTES = 1_000_000


@record
class LoadedMission(ValueRecord):
    """A validated mission with its provenance: where each value stands in the file
    (``source``) and the file's bytes as read (``raw``)."""

    mission: Mission
    name: str
    source: SourceMap
    raw: bytes = field(repr=False)

    @property
    def sha256(self) -> str:
        """SHA-256 of the file's bytes, hex (plan.json's ``mission_sha256``). Computed when
        asked: importing hashlib loads OpenSSL, which table and check never need."""
        import hashlib

        return hashlib.sha256(self.raw).hexdigest()


def _read(path: Path) -> tuple[str, bytes]:
    """``(path as shown in messages, the file's first MAX_FILE_BYTES + 1 bytes)``."""
    display = str(path)
    try:
        if path.is_dir():
            raise MissionError(Problem((), "is a directory, not a mission file", display))
        # O_NONBLOCK: opening a FIFO (or a device) must not wait for a writer; the file is
        # then refused unless it is a regular file (stdin as /dev/stdin is a pipe: refused
        # too, a mission is a file).
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with open(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                raise MissionError(Problem((), "is not a regular file (a FIFO, a device or a "
                                           "socket): a mission is a YAML file", display))
            raw = fh.read(MAX_FILE_BYTES + 1)
    except MissionError:
        raise
    except FileNotFoundError:
        why = ("no such file (a mission is read from its file, not from standard input)"
               if str(path) == "-" else "no such file")
        raise MissionError(Problem((), why, display)) from None
    except OSError as exc:
        raise MissionError(Problem((), f"cannot read: {exc.strerror or exc}", display)) from None
    return display, raw


@contextlib.contextmanager
def _without_pydantic_plugins() -> Iterator[None]:
    """Build the mission models' validators (on their first use) without pydantic plugins.

    Looking for plugins scans the entry points of every installed distribution at the first
    schema build of the process, which costs more the larger the environment. The mission
    models are odinc's own boundary check, not an interface that instrumentation plugins
    are meant to observe; Typer builds its parameter adapters
    without plugins for the same reason. Only the process-wide ``PYDANTIC_DISABLE_PLUGINS``
    switches them off, so, as Typer does, it is set for the duration of the call only and
    the user's own setting, if any, is put back.
    """
    saved = os.environ.get("PYDANTIC_DISABLE_PLUGINS")
    os.environ["PYDANTIC_DISABLE_PLUGINS"] = "__all__"
    try:
        yield
    finally:
        if saved is None:
            del os.environ["PYDANTIC_DISABLE_PLUGINS"]
        else:
            os.environ["PYDANTIC_DISABLE_PLUGINS"] = saved


def parse_mission_text(raw: bytes | str, display: str, stem: str) -> LoadedMission:
    r"""Validate the bytes of a mission file.

    Parameters
    ----------
    raw : bytes or str
        The file's contents (UTF-8 YAML; a str is taken as its UTF-8 encoding).
    display : str
        The file as shown in error messages.
    stem : str
        The mission's name when it sets no ``name:`` (the file name without suffix).

    Raises
    ------
    MissionError
        With one located :class:`~odinc.errors.Problem` per thing wrong.

    Examples
    --------
    >>> text = b"odinc: 1\nvehicle: odin\nlegs:\n  - {kind: hold, duration_s: 2.5}\n"
    >>> loaded = parse_mission_text(text, "hover.yaml", "hover")
    >>> loaded.name, loaded.mission.legs[0].duration_s, loaded.mission.thrusters.preset
    ('hover', 2.5, 'odin8')

    An invalid value is reported at its line and column:

    >>> parse_mission_text(text.replace(b"2.5", b"-1"), "hover.yaml", "hover")
    Traceback (most recent call last):
    ...
    odinc.errors.MissionError: hover.yaml:4:30: legs[0].duration_s: -1 is out of range: must be >= 0.01
    """
    if isinstance(raw, str):  # the text of a file, from odinc.api: its UTF-8 bytes
        text = raw
        try:  # the bytes a file read with surrogateescape held
            raw = text.encode("utf-8", "surrogateescape")
        except UnicodeEncodeError:  # another lone surrogate: bytes that are not UTF-8 either
            raw = text.encode("utf-8", "surrogatepass")
    if len(raw) > MAX_FILE_BYTES:
        raise MissionError(Problem((), f"larger than {MAX_FILE_BYTES} bytes: not a mission file", display))
    wide = _wide_text(raw)
    if wide is not None:  # its NULs are half of every ASCII character: not binary, and fixable
        raise MissionError(Problem((), f"{wide} text (its byte order mark says so): a mission is "
                                   "UTF-8 YAML; save it as UTF-8", display, 1, 1))
    if b"\x00" in raw:
        raise MissionError(Problem((), "contains NUL bytes: a binary file, not a YAML mission",
                                   display, *_position(raw, raw.index(b"\x00"))))
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:  # its offset is past the BOM, which the decoder drops
        at = exc.start + (3 if raw.startswith(b"\xef\xbb\xbf") else 0)
        raise MissionError(Problem((), f"not UTF-8 text (byte {at}): a mission is a YAML "
                                   "text file; save it as UTF-8", display,
                                   *_position(raw, at))) from None
    nodes = compose(text, display)
    if len(nodes) != 1 or nodes[0] is None:
        msg = ("the file is empty" if not nodes or nodes[0] is None
               else f"holds {len(nodes)} YAML documents; a mission is one")
        mark = nodes[1].start_mark if len(nodes) > 1 else None
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        raise MissionError(Problem((), msg + ": a mission is a mapping with 'odinc: 1', "
                                   "'vehicle' and 'legs'", display, line, col))
    document = to_data(nodes[0], display)
    data, source = document.data, document.source
    if not isinstance(data, dict):
        raise MissionError(source.problem((), "a mission is a mapping with 'odinc: 1', "
                                          f"'vehicle' and 'legs', not {kind_of(data)}"))
    version = data.get("odinc")
    if type(version) is not int or version != 1:
        where = ("odinc",) if "odinc" in data else ()
        got = "missing" if "odinc" not in data else show(version)
        raise MissionError(source.problem(where, f"format version: 'odinc: 1' is required "
                                          f"(got {got}); this odinc reads format version 1"))
    try:
        with _without_pydantic_plugins():
            mission = Mission.model_validate(data)
    except ValidationError as exc:
        raise MissionError(pydantic_problems(exc, data, source)) from None
    name = mission.name or stem
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}", name):
        raise MissionError(source.problem((), f"the file name {show(stem)} cannot name the "
                                          "outputs; set 'name:' (letters, digits, '.', '_', "
                                          "'-', starting with a letter or digit, at most 64)"))
    return LoadedMission(mission, name, source, raw)


def _wide_text(raw: bytes) -> str | None:
    """``"UTF-16"`` or ``"UTF-32"`` when ``raw`` starts with that encoding's byte order mark
    (what a Windows editor's "Unicode" saves), else None."""
    import codecs

    if raw.startswith((codecs.BOM_UTF32_LE, codecs.BOM_UTF32_BE)):
        return "UTF-32"
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        return "UTF-16"
    return None


def _position(raw: bytes, index: int):
    """Line and column of byte ``index`` as an editor shows them: a byte order mark is not a
    column (found by a review: a file with one was located a column to the right)."""
    bom = b"\xef\xbb\xbf"
    if raw.startswith(bom) and index >= len(bom):
        return position(raw[len(bom):], index - len(bom))
    return position(raw, index)


def load_mission(path: str | bytes | os.PathLike) -> LoadedMission:
    """Read, safe-parse and validate a mission file (:func:`parse_mission_text`).

    Raises
    ------
    MissionError
        With one located :class:`~odinc.errors.Problem` per thing wrong, an unreadable
        file included.

    Examples
    --------
    >>> load_mission("no-such-mission.yaml")
    Traceback (most recent call last):
    ...
    odinc.errors.MissionError: no-such-mission.yaml: no such file
    """
    # A name as the file system gives it (bytes, a bytes path-like) is read as its text.
    name = bytes(path) if isinstance(path, bytearray) else os.fspath(path)
    path = os.fsdecode(name) if isinstance(name, bytes) else name
    if os.fspath(path) == "":  # Path("") is the current directory
        raise MissionError(Problem((), "an empty file name: not a mission file", "''"))
    if "\0" in os.fspath(path):  # open() raises ValueError for it, no OSError
        raise MissionError(Problem((), "a file name with a NUL byte: not a mission file",
                                   repr(os.fspath(path))))
    p = Path(path)
    display, raw = _read(p)
    return parse_mission_text(raw, display, p.stem)
