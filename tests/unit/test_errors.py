"""odinc.errors: errors that say what is wrong, where, and what is allowed: field paths as
the user reads them, located problems, and the exit code of each family (spec Section 6)."""

from __future__ import annotations

import pytest

from odinc.errors import (
    ENVIRONMENT_EXIT,
    EnvironmentFailure,
    InfeasibleError,
    MissionError,
    OdincError,
    Problem,
    TooLargeError,
    WorkerError,
    format_path,
)


def _locate(path):
    """A stand-in for SourceMap.locate: line 10 + the path's length, column 3; unknown for
    the whole file."""
    return ("m.yaml", 10 + len(path), 3) if path else ("m.yaml", None, None)


@pytest.mark.parametrize("path, text", [
    (("legs", 2, "duration_s"), "legs[2].duration_s"),
    ((), "(root)"),
    ((0,), "[0]"),
    (("legs", 0, "legs", 1), "legs[0].legs[1]"),
    (("bulb", "nose m"), r"bulb.nose\x20m"),  # whitespace escaped: one token
    (("\x1b[31mred",), r"\x1b[31mred"),  # a terminal escape from a hostile file, defused
    (("tab\there",), r"tab\x09here"),
    (("nb\xa0sp",), r"nb\xa0sp"),  # a no-break space is whitespace too
    (("line\u2028sep",), r"line\u2028sep"),
    (("tag\U000e0001",), r"tag\U000e0001"),
    (("é_ok",), "é_ok"),  # an identifier is kept as it is
    (("x" * 40,), "x" * 40),
    (("x" * 41,), "x" * 37 + "..."),
    (("a b" + "c" * 40,), r"a\x20b" + "c" * 34 + "..."),  # cut to 37 first, then escaped
])
def test_format_path(path, text):
    assert format_path(path) == text


def test_a_problem_prints_file_line_column_and_field():
    p = Problem(("legs", 0), "too fast")
    assert str(p) == "<mission>: legs[0]: too fast"
    here = p.located("m.yaml", 4, 7)
    assert str(here) == "m.yaml:4:7: legs[0]: too fast" and here.path == p.path and p.file is None
    assert str(p.located("m.yaml", 4, None)) == "m.yaml:4:1: legs[0]: too fast"
    assert str(p.located("m.yaml", None, None)) == "m.yaml: legs[0]: too fast"
    assert str(Problem((), "empty", "m.yaml", 1, 1)) == "m.yaml:1:1: empty"  # the whole file
    assert here == Problem(("legs", 0), "too fast", "m.yaml", 4, 7) and hash(here) == hash(
        Problem(("legs", 0), "too fast", "m.yaml", 4, 7))


def test_a_mission_error_from_a_message_a_problem_or_many():
    text = MissionError("no legs", ("legs",))
    assert text.problems == [Problem(("legs",), "no legs")] and str(text) == "<mission>: legs: no legs"
    one = MissionError(Problem(("start",), "inside the bulb"))
    assert one.problems == [Problem(("start",), "inside the bulb")]
    many = MissionError([Problem(("a",), "x"), Problem((), "y", "other.yaml", 2, 2)])
    assert str(many) == "<mission>: a: x\nother.yaml:2:2: y"
    located = many.located(_locate)
    assert [str(p) for p in located.problems] == ["m.yaml:11:3: a: x", "other.yaml:2:2: y"]  # kept
    assert isinstance(many, ValueError) and many.exit_code == 2


def test_an_infeasible_error_is_located_at_its_path_and_its_details_at_theirs():
    error = InfeasibleError("saturation: H1", ["a line of text", Problem(("legs", 1), "H1 saturates")])
    located = error.located("m.yaml", _locate)
    assert str(located) == "m.yaml:11:3: legs: saturation: H1"
    assert located.details[0] == "a line of text"
    assert str(located.details[1]) == "m.yaml:12:3: legs[1]: H1 saturates"
    assert str(error.located("m.yaml", _locate, ())) == "m.yaml:1:1: (root): saturation: H1"
    assert InfeasibleError("x").details == [] and isinstance(error, RuntimeError)


def test_exit_codes_of_each_family():
    """Spec Section 6: invalid input 2, infeasible 1, the environment 4."""
    codes = {cls: cls.exit_code for cls in (OdincError, MissionError, InfeasibleError, WorkerError,
                                            TooLargeError, EnvironmentFailure)}
    assert codes == {OdincError: 1, MissionError: 2, InfeasibleError: 1, WorkerError: 2, TooLargeError: 2,
                     EnvironmentFailure: ENVIRONMENT_EXIT}
    assert ENVIRONMENT_EXIT == 4
    assert issubclass(WorkerError, ValueError) and issubclass(TooLargeError, ValueError)
    assert not issubclass(EnvironmentFailure, (ValueError, RuntimeError))


def test_a_file_name_with_a_line_break_stays_on_its_line():
    """A mission file named ``new<LF>line.yaml`` (or with an escape sequence): its name
    heads each error line escaped, so one problem stays one located line (a raw line break
    split it, and let a file name print lines of its own)."""
    p = Problem(("legs",), "must be a list, got 5", "new\nline\x1b[2J.yaml", 3, 7)
    assert str(p) == "new\\x0aline\\x1b[2J.yaml:3:7: legs: must be a list, got 5"
    e = InfeasibleError("saturates").located("a\nb.yaml", lambda path: ("a\nb.yaml", 4, 3))
    assert str(e) == "a\\x0ab.yaml:4:3: legs: saturates"
    assert str(Problem((), "x", "plain name.yaml", 1, 1)) == "plain name.yaml:1:1: x"
