"""odinc.cli.progress: the progress bar on stderr, drawn on a terminal only, after DELAY_S,
cleared when the work ends."""

from __future__ import annotations

import io
import os

import pytest

from odinc.cli import progress
from odinc.cli.progress import DELAY_S, Progress, progress_for


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self):
        return True


def _bar(total=None, unit="legs"):
    """A bar on a fresh terminal and its clock (a one-element list, in seconds)."""
    clock = [0.0]
    term = Terminal()
    return Progress("m", unit, term, lambda: clock[0], total=total), term, clock


def _last(term: Terminal) -> str:
    return term.getvalue().split("\r")[-1]


def test_progress_bar_has_rate_and_eta_on_a_terminal_only():
    """After 5 s at half of 200 runs: 100 runs done, 20 runs/s, 5 s left; nothing before
    the first second (DELAY_S), nothing at all on a pipe, and close() clears the line."""
    clock = [0.0]
    term = Terminal()
    bar = progress_for("m: Monte Carlo", "runs", term, lambda: clock[0], total=200)
    clock[0] = 0.5
    bar(0.25)
    assert term.getvalue() == ""  # under a second: not drawn
    clock[0] = 5.0
    bar(0.5)
    last = term.getvalue().split("\r")[-1]
    assert last == "m: Monte Carlo [############             ]  50 % 100/200 runs 20.0 runs/s ETA 0:05\033[K"
    bar(0.75, 3, 4)  # the shooting fit's form: legs done of the total
    assert term.getvalue().split("\r")[-1].startswith("m: Monte Carlo [##################       ]  75 % 3/4 runs")
    bar.close()
    assert term.getvalue().endswith("\r\033[K")
    assert progress_for("m", stream=io.StringIO()) is None  # a pipe: nothing at all


def test_the_eta_is_minutes_and_seconds_of_the_time_left_at_the_rate_so_far():
    """At 25 % after 50 s the rest takes 50 × 0.75 / 0.25 = 150 s: "ETA 2:30"; 7 of 28
    legs in 50 s are 0.14 legs/s."""
    bar, term, clock = _bar()
    clock[0] = 50.0
    bar(0.25, 7, 28)
    assert _last(term) == "m [######                   ]  25 % 7/28 legs 0.1 legs/s ETA 2:30\033[K"


def test_no_fraction_done_yet_has_no_eta():
    bar, term, clock = _bar(total=10, unit="runs")
    clock[0] = 2.0
    bar(0.0)
    assert _last(term) == "m [                         ]   0 % 0/10 runs 0.0 runs/s ETA -:--\033[K"


@pytest.mark.parametrize("fraction, shown", [(-0.5, "  0 %"), (1.7, "100 %")])
def test_a_fraction_outside_0_1_is_clamped(fraction, shown):
    """A fraction past the end (a rounding in the caller) draws a full bar, not 42 #s."""
    bar, term, clock = _bar(total=4)
    clock[0] = DELAY_S
    bar(fraction)
    assert shown in _last(term) and _last(term).count("#") == (25 if fraction > 1 else 0)


def test_the_same_percent_is_drawn_once():
    """Redrawing is per whole percent: a second call at 50.4 % writes nothing more."""
    bar, term, clock = _bar(total=1000)
    clock[0] = 2.0
    bar(0.5)
    drawn = term.getvalue()
    clock[0] = 2.5
    bar(0.504)
    assert term.getvalue() == drawn
    bar(0.51)
    assert term.getvalue() != drawn and "51 % 510/1000" in _last(term)


def test_close_before_anything_was_drawn_writes_nothing():
    """Work that ended within DELAY_S leaves the terminal as it was; a second close after a
    drawn one clears only once."""
    bar, term, clock = _bar()
    bar(0.5, 1, 2)
    bar.close()
    assert term.getvalue() == ""
    clock[0] = DELAY_S + 0.5
    bar(0.6, 1, 2)
    bar.close()
    bar.close()
    assert term.getvalue().endswith("\033[K\r\033[K") and term.getvalue().count("\r\033[K") == 1


def test_the_default_stream_is_stderr_and_the_default_clock_monotonic(monkeypatch):
    """progress_for() with no stream looks at sys.stderr when it is called (a pipe under
    pytest: None; a terminal: a bar drawing on it)."""
    monkeypatch.setattr("sys.stderr", io.StringIO())
    assert progress_for("m") is None
    term = Terminal()
    monkeypatch.setattr("sys.stderr", term)
    bar = progress_for("m")
    assert bar is not None and bar.stream is term and bar.clock is progress.time.monotonic


def test_the_bar_is_one_line_of_at_most_100_columns_whatever_the_name():
    """A file name with a line break or an escape sequence, and one of 200 characters: the
    bar's line is one line (the name escaped, as in error lines) and at most 100 columns,
    the name shortened around an ellipsis; a longer line wrapped on the terminal and the
    carriage return that redraws it left the wrapped part behind (found by an attack)."""
    def drawn(name, *progress):
        clock = [0.0]
        term = Terminal()
        bar = Progress(name, "legs", term, lambda: clock[0])
        clock[0] = 5.0
        bar(*progress)
        return term

    for name, shown in (("big\nnl.yaml: shooting fit", "big\\x0anl.yaml: shooting fit"),
                        ("e\x1b[2Jx.yaml: shooting fit", "e\\x1b[2Jx.yaml: shooting fit")):
        term = drawn(name, 0.5, 1, 2)
        assert _last(term).startswith(shown + " [") and "\n" not in term.getvalue()
    term = drawn("a" * 200 + ".yaml: shooting fit", 0.5, 15, 30)
    line = _last(term).removesuffix("\033[K")
    assert len(line) == 100 and "…" in line and line.endswith("% 15/30 legs 3.0 legs/s ETA 0:05")
    assert line.split(" [")[0].endswith(".yaml: shooting fit")


@pytest.mark.parametrize("columns", [120, 80, 60, 40, 12])
def test_the_bar_fits_a_narrow_terminal_and_keeps_the_names_end(monkeypatch, columns):
    """On 60 columns the line took 65 to 78 (the bar, the rate and the time left alone took
    65) and wrapped, and on 80 the Monte Carlo's name was cut to its first letter (found by
    a review). Now the bar narrows and the rate, the bar and the time left are dropped, in
    that order, before the name goes under 16 columns; the line is at most the terminal's
    width less one, and the name keeps its end (what the work is). A name of wide (CJK)
    characters counts two columns each."""
    monkeypatch.setattr("os.get_terminal_size",
                        lambda fd: os.terminal_size((columns, 24)))

    class Sized(Terminal):
        def fileno(self):
            return 2

    for name, done, total in (("full-survey.yaml: shooting fit", 15, 30),
                              ("strategy3-concatenated.yaml: Monte Carlo", 123456, 1000000),
                              ("船体調査の任務.yaml: shooting fit", 15, 30)):
        clock = [0.0]
        term = Sized()
        bar = Progress(name, "legs", term, lambda clock=clock: clock[0])
        clock[0] = 5.0
        bar(done / total, done, total)
        line = _last(term).removesuffix("\033[K")
        assert progress._columns(line) <= min(100, columns - 1), (columns, line)
        label = line.split(" [")[0].split(f" {int(100 * done / total):3d} %")[0]
        if columns >= 40:
            assert f"{done}/{total} legs" in line
            assert label.endswith(name[-6:]) and progress._columns(label) >= min(
                progress._columns(name), 12), (columns, line)
    assert progress._columns("船体") == 4 and progress._cut("船体調査", 5) == "船体"
