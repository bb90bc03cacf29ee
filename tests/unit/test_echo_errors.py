"""Error reports on the terminal (odinc.cli.text.echo_errors): at most MAX_ERROR_LINES
lines counting the continuation lines that the 100-column fit makes (issue #25)."""

from __future__ import annotations

from odinc.cli.text import echo_errors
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
