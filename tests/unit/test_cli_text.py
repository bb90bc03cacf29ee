"""odinc.cli.text: human output at 100 columns (fit, echo), its shared summary pieces and
the error report on the terminal (echo_errors: at most MAX_ERROR_LINES lines counting the
continuation lines that the 100-column fit makes, issue #25)."""

from __future__ import annotations

import re
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.cli.text import TEXT_WIDTH, echo, echo_errors, fit, plural, schedule_note, wrote_line
from odinc.errors import MAX_ERROR_LINES

MORE = "odinc: ... and {} more lines not shown (fix the ones above first)"


def _lines(capsys, *args) -> list[str]:
    echo_errors(*args)
    captured = capsys.readouterr()
    assert captured.out == ""
    return captured.err.splitlines()


def test_fifty_short_messages_fit_and_fifty_one_do_not(capsys):
    """50 one-line messages are 50 lines; with a 51st, 49 of them and the count of the
    other 2."""
    msgs = [f"f.yaml:{i + 1}:1: legs[{i}]: bad" for i in range(51)]
    assert _lines(capsys, msgs[:50]) == msgs[:50]
    assert _lines(capsys, msgs) == msgs[:49] + [MORE.format(2)]


def test_continuation_lines_count(capsys):
    """Messages of 150 columns fit on two lines each: 24 of them (48 lines) and the count of
    the rest, 49 lines in all; problems never formatted count too."""
    msgs = [f"f.yaml:{i + 1}:1: legs[{i}]: " + "x" * 60 + " " + "y" * 60 for i in range(30)]
    lines = _lines(capsys, msgs, 7)
    assert len(lines) == 49 and lines[-1] == MORE.format(30 - 24 + 7)
    assert all(len(line) <= 100 for line in lines)


def test_one_message_taller_than_the_report_shows_its_head(capsys):
    lines = _lines(capsys, ["f.yaml:1:1: legs: " + "word " * 3000, "f.yaml:2:1: legs: short"])
    assert len(lines) == MAX_ERROR_LINES
    assert lines[0].startswith("f.yaml:1:1: legs: word") and lines[-1] == MORE.format(1)


def test_unformatted_problems_are_counted_even_when_the_shown_ones_fit(capsys):
    """One message and 3 problems never formatted: the message, then "... and 3 more"; 50
    messages that would fit alone and 2 never formatted: 49 of them and "... and 3 more",
    50 lines in all; no message at all prints nothing."""
    assert _lines(capsys, ["f.yaml:1:1: legs: bad"], 3) == ["f.yaml:1:1: legs: bad", MORE.format(3)]
    msgs = [f"f.yaml:{i + 1}:1: legs[{i}]: bad" for i in range(50)]
    assert _lines(capsys, msgs, 2) == msgs[:49] + [MORE.format(3)]
    assert _lines(capsys, []) == []


def test_plural():
    assert [plural(n, "leg") for n in (0, 1, 2)] == ["0 legs", "1 leg", "2 legs"]
    assert plural(1, "ox", "oxen") == "1 ox" and plural(3, "ox", "oxen") == "3 oxen"


def test_a_long_line_is_broken_at_spaces_its_head_kept_and_continued_four_deeper():
    """A 142-column error line of an indented block: the head ``f.yaml:3:5: legs[0]: word``
    stays on the first line, each continuation is indented 2 + 4 spaces, no line passes
    100 columns, and the words are those of the line, in order."""
    line = "  f.yaml:3:5: legs[0]: " + " ".join(f"w{i:02d}" for i in range(40))
    out = fit(line).split("\n")
    assert len(line) > TEXT_WIDTH and len(out) == 2
    assert out[0].startswith("  f.yaml:3:5: legs[0]: w00 ") and out[1].startswith("      w")
    assert all(len(x) <= TEXT_WIDTH for x in out)
    assert " ".join(out).split() == line.split()
    assert fit("short\n\n  kept as it is ") == "short\n\n  kept as it is "


def test_the_head_is_never_broken_however_long():
    """``FILE: ok: NAME`` with a 150-column path is one line (grep and an editor's jump need
    it whole); after a located head ``FILE:LINE:COL: FIELD: WORD`` only the words after it
    are moved to continuation lines."""
    path = "/p/" + "x" * 150 + ".yaml"
    assert fit(f"{path}: ok: name") == f"{path}: ok: name"
    out = fit(f"{path}:3:5: legs[0]: hold and the reason it gives").split("\n")
    assert out == [f"{path}:3:5: legs[0]: hold", "    and the reason it gives"]


_WORDS = st.lists(st.text("abcxyz:.[]/0", min_size=1, max_size=30), min_size=1, max_size=40)


#: An unbreakable first line: one word, or the leading words that end in a colon and the
#: word after them (the head of ``FILE:LINE:COL: field: message``).
_UNBREAKABLE = re.compile(r"^ *(\S+|(?:\S*: +)+\S*)$")


@settings(max_examples=60, deadline=None)
@given(words=_WORDS, indent=st.integers(0, 6), width=st.integers(20, 120))
def test_fit_keeps_the_words_and_breaks_only_where_it_must(words, indent, width):
    """Whatever the line: the same words in the same order; every continuation line
    indented four spaces deeper than the line; a line longer than ``width`` only when it is
    one unbreakable piece (a word, or the head); and greedy: the first word of each
    continuation line would not have fitted on the line above."""
    line = " " * indent + " ".join(words)
    out = fit(line, width).split("\n")
    assert " ".join(out).split() == line.split()
    for k, part in enumerate(out):
        if k:
            assert part.startswith(" " * (indent + 4)) and part[indent + 4] != " "
            assert len(out[k - 1]) + 1 + len(part.split()[0]) > width, out
        if len(part) > width:
            assert _UNBREAKABLE.match(part), out


def test_echo_fits_and_a_status_line_stays_whole(capsys):
    long = "p" * 90 + ".yaml: cannot be flown: name"  # fit alone would break it after "cannot"
    echo(long + "\n" + "word " * 30, status=True)
    out = capsys.readouterr().out.split("\n")
    assert out[0] == long and all(len(line) <= TEXT_WIDTH for line in out[1:])
    echo("a " * 60, err=True, nl=False)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == fit("a " * 60)
    echo("only the status line", status=True)
    assert capsys.readouterr().out == "only the status line\n"


def test_wrote_line():
    assert wrote_line("out/m.upload.csv") == "  wrote out/m.upload.csv"


def test_schedule_note_says_how_the_schedule_was_made():
    """The Eq. 18 schedule says nothing; a shooting fit gives its worst leg end, the maxima
    of the position (m) and attitude (deg) errors in two significant digits."""
    assert schedule_note(SimpleNamespace(shooting=None)) == ""
    fit_result = SimpleNamespace(position_error_m=np.array([3e-7, 1.234e-4, 2e-6]),
                                 attitude_error_deg=np.array([0.003, 1e-5]))
    note = schedule_note(SimpleNamespace(shooting=fit_result))
    assert note == "; shooting: leg ends within 1.2e-04 m, 3.0e-03 deg"


@pytest.mark.parametrize("width", [40, 100])
def test_fit_of_a_line_at_the_width_is_the_line(width):
    """A line of exactly ``width`` columns is left as it is, its trailing space too (at
    most, not under: textwrap would drop the space)."""
    line = ("word " * 30)[:width]
    assert len(line) == width and fit(line, width) == line
