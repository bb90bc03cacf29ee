"""Errors that say what is wrong, where, and what is allowed.

Three families, matching the exit codes of spec Section 6:

* :class:`MissionError` (also a :class:`ValueError`): the input is invalid (unreadable
  file, malformed YAML, schema violation, a plan that is inconsistent). Exit code 2.
* :class:`InfeasibleError` (also a :class:`RuntimeError`): the mission is valid but cannot
  be flown as asked (saturation, a simulation outside a requested tolerance). Exit 1.
* :class:`EnvironmentFailure`: the machine failed the command (out of memory, disk full, a
  read-only or unwritable target, a closed pipe other than stdout's). Exit 4.

A :class:`Problem` names the :data:`FieldPath` inside the mission (``legs[2].duration_s``);
the loader attaches the file, line and column of that field so the CLI can print
``FILE:LINE:COL: FIELD.PATH: message``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import ClassVar, TypeAlias

from odinc._record import ValueRecord, record

#: A field path inside the mission: str keys and int list indices, outermost first
#: (``("legs", 2, "duration_s")``); ``()`` is the whole file.
FieldPath: TypeAlias = tuple[str | int, ...]

#: Where a field path stands: ``locate(path) -> (file, line, column)``, 1-based, ``None``
#: where unknown (:meth:`odinc.mission.yaml12.SourceMap.locate`).
Locate: TypeAlias = Callable[[FieldPath], tuple[str, int | None, int | None]]


def format_path(path: FieldPath) -> str:
    """``('legs', 2, 'duration_s')`` → ``legs[2].duration_s``; the root is ``(root)``.

    Whitespace and unprintable characters in a key (a typo, or a control character from
    a hostile file) are escaped (``\\x1b``), so the path is one token that is safe to
    print on a terminal; long keys are cut to 40 characters."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            text = str(part)
            if not (len(text) <= 40 and text.isidentifier()):  # an identifier is kept as it is
                text = text if len(text) <= 40 else text[:37] + "..."
                text = "".join(c if c.isprintable() and not c.isspace() else _escape(c) for c in text)
            out += ("." if out else "") + text
    return out or "(root)"


def printable(text: str) -> str:
    """``text`` with its unprintable characters escaped (``\\n``, ``\\x1b``): a file name in
    the head of an error line, which must stay one line whatever the name holds."""
    return text if text.isprintable() else "".join(
        c if c.isprintable() else _escape(c) for c in text)


def _escape(char: str) -> str:
    code = ord(char)
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}"


@record
class Problem(ValueRecord):
    """One thing wrong with the input.

    Attributes
    ----------
    path : FieldPath
        Field path inside the mission; empty for the whole file.
    message : str
        What is wrong and what is allowed.
    file : str, optional
    line, column : int, optional
        1-based position of the offending value in ``file``.
    """

    path: FieldPath
    message: str
    file: str | None = None
    line: int | None = None
    column: int | None = None

    def located(self, file: str, line: int | None, column: int | None) -> Problem:
        """A copy at ``line``, ``column`` (1-based) of ``file``."""
        return replace(self, file=file, line=line, column=column)

    def __str__(self) -> str:
        where = printable(self.file) if self.file else "<mission>"
        if self.line is not None:
            where += f":{self.line}:{self.column or 1}"
        if not self.path:  # the whole file: no field to name
            return f"{where}: {self.message}"
        return f"{where}: {format_path(self.path)}: {self.message}"


class OdincError(Exception):
    """Base of every error odinc raises on purpose; ``exit_code`` is the CLI's exit status
    for it (spec Section 6)."""

    exit_code: ClassVar[int] = 1


class MissionError(OdincError, ValueError):
    """Invalid input; carries one :class:`Problem` per thing wrong (exit code 2)."""

    exit_code: ClassVar[int] = 2

    def __init__(self, problems: list[Problem] | Problem | str, path: FieldPath = ()):
        """One problem per thing wrong; a plain message is one problem at ``path``."""
        if isinstance(problems, str):
            problems = [Problem(path, problems)]
        elif isinstance(problems, Problem):
            problems = [problems]
        self.problems: list[Problem] = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))

    def located(self, locate: Locate) -> MissionError:
        """A copy whose problems carry positions from ``locate(path) -> (file, line, col)``."""
        return MissionError([p if p.file else p.located(*locate(p.path)) for p in self.problems])


class InfeasibleError(OdincError, RuntimeError):
    """A valid mission that cannot be flown as asked (exit code 1).

    ``details`` are the lines printed under the message: text, or a :class:`Problem` when a
    line is about a place in the file (a leg)."""

    exit_code: ClassVar[int] = 1

    def __init__(self, message: str, details: list[str | Problem] | None = None,
                 mission: str | None = None):
        # A detail is a line of text, or a Problem when it is about a place in the file (a
        # leg), so that it can be located like a MissionError's problems.
        self.details: list[str | Problem] = list(details or [])
        #: The name of the mission that cannot be flown, once known (``located``).
        self.mission = mission
        super().__init__(message)

    def located(self, file: str, locate: Locate, path: FieldPath = ("legs",),
                mission: str | None = None) -> InfeasibleError:
        """A copy whose message is located at ``path`` in ``file`` (``FILE:LINE:COL: legs:
        ...``, like every error line) and whose Problem details carry positions from
        ``locate(path) -> (file, line, col)``; ``mission``: the mission's name."""
        details = [d.located(*locate(d.path)) if isinstance(d, Problem) and not d.file else d
                   for d in self.details]
        _, line, col = locate(path)
        return InfeasibleError(f"{printable(file)}:{line or 1}:{col or 1}: {format_path(path)}: "
                               f"{self}", details, mission or self.mission)


class WorkerError(OdincError, ValueError):
    """Work that cannot be sent to worker processes (a control that does not pickle).

    Exit code 2, like the bad option (``--workers``) that asked for them."""

    exit_code = 2


class TooLargeError(OdincError, ValueError):
    """Work whose estimated memory or time would not fit, refused before it is allocated
    (exit code 2, like the option or the mission that asked for it)."""

    exit_code = 2


#: Exit code of :class:`EnvironmentFailure` (spec Section 6).
ENVIRONMENT_EXIT = 4


class EnvironmentFailure(OdincError):
    """The environment failed the command, not the input nor odinc: out of memory, disk
    full, a read-only or unwritable target (exit code 4). The message is one line naming the
    resource: ``PATH: the environment failed: ...`` or ``odinc: the environment failed: ...``."""

    exit_code = ENVIRONMENT_EXIT


#: The most lines of one command's error report on stderr: a mission of 5000 bad legs is
#: told about its first ones and how many more there are, not in 15 000 lines.
MAX_ERROR_LINES = 50
