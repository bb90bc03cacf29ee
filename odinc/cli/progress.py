"""A progress bar on stderr for long work of the commands: drawn in place on a terminal only,
after the work has taken about a second, and cleared when it ends; nothing on a pipe or a
file (issue #23: the shooting fit of the full survey used to leave the terminal blank)."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import sys
import time
from collections.abc import Callable

#: Nothing is drawn before the work has taken this long, s.
DELAY_S = 1.0


class Progress:
    """``progress(fraction, done, total)`` redraws ``LABEL [####    ]  45 % 12/89 legs 3.1 legs/s
    ETA 0:12`` on ``stream`` (default stderr) when it is a terminal; :meth:`close` clears
    the line. With ``total`` given here, ``progress(fraction)`` alone counts ``done`` as
    that fraction of it (the Monte Carlo's runs). ``clock`` (default time.monotonic) is for
    tests."""

    def __init__(self, label: str, unit: str = "legs", stream=None,
                 clock: Callable[[], float] | None = None, total: int | None = None) -> None:
        from odinc.errors import printable

        # One line whatever the file's name holds (a line break, an escape sequence), and
        # no wider than the terminal, or 100 columns: a longer one wraps, and the carriage
        # return that redraws it leaves the wrapped part behind (found by an attack).
        self.label, self.unit, self.total = printable(label), unit, total
        self.stream = sys.stderr if stream is None else stream
        self.width = _width(self.stream)
        self.clock = time.monotonic if clock is None else clock
        self.started = self.clock()
        self.drawn = False
        self.shown = -1

    def __call__(self, fraction: float, done: int | None = None, total: int | None = None) -> None:
        fraction = min(max(fraction, 0.0), 1.0)
        total = int(self.total or 0) if total is None else total
        done = round(fraction * total) if done is None else done
        elapsed = self.clock() - self.started
        pct = int(100 * fraction)
        if elapsed < DELAY_S or pct == self.shown:
            return
        self.shown = pct
        if fraction > 0.0:
            left = elapsed * (1.0 - fraction) / fraction
            eta = f"ETA {int(left // 60):d}:{int(left % 60):02d}"
        else:
            eta = "ETA -:--"
        rate = f"{done / elapsed:.1f} {self.unit}/s"
        line = _line(self.label, self.width, pct, f"{pct:3d} % {done}/{total} {self.unit}",
                     rate, eta)
        self.stream.write(f"\r{line}\033[K")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self.drawn = False


#: The columns a name keeps before the bar and then the rate make room for it.
MIN_LABEL = 16
#: The bar's layouts, widest first: the bar's columns (0: none) and whether the rate and
#: the time left are shown (the count, ``45 % 12/89 legs``, always is).
LAYOUTS = ((25, True, True), (10, True, True), (10, False, True), (0, False, True),
           (0, False, False))


def _line(label: str, width: int, pct: int, count: str, rate: str, eta: str) -> str:
    """The bar's line in at most ``width`` columns: the first of :data:`LAYOUTS` that leaves
    the name :data:`MIN_LABEL` columns (or all it needs), the name shortened to what is
    left; on a terminal narrower still, the line cut to its width (found by a review: on
    60 columns the line took 65 to 78 and wrapped)."""
    for bar_cols, with_rate, with_eta in LAYOUTS:
        parts = [f"[{'#' * (pct * bar_cols // 100):<{bar_cols}}]"] if bar_cols else []
        parts += [count] + [rate] * with_rate + [eta] * with_eta
        tail = " " + " ".join(parts)
        if width - _columns(tail) >= min(_columns(label), MIN_LABEL):
            break
    return _cut(_fitted(label, max(0, width - _columns(tail))) + tail, width)


def _width(stream) -> int:
    """Columns the bar may take: the terminal's less one (a line as wide as the terminal
    wraps on some), at most :data:`odinc.cli.text.TEXT_WIDTH`."""
    import os

    from odinc.cli.text import TEXT_WIDTH

    try:
        columns = os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        columns = 0
    if columns <= 0:  # unknown (a pseudo-terminal without a size says 0)
        columns = TEXT_WIDTH + 1
    return max(1, min(TEXT_WIDTH, columns - 1))


def _char_columns(char: str) -> int:
    """Columns a character takes on a terminal: two for East Asian wide and full-width
    ones, none for combining marks, one for the others."""
    import unicodedata

    if unicodedata.combining(char):
        return 0
    return 2 if unicodedata.east_asian_width(char) in ("W", "F") else 1


def _columns(text: str) -> int:
    """Columns ``text`` takes on a terminal."""
    return len(text) if text.isascii() else sum(map(_char_columns, text))


def _cut(text: str, room: int, from_end: bool = False) -> str:
    """The longest start (or end) of ``text`` in at most ``room`` columns."""
    if _columns(text) <= room:
        return text
    chars = reversed(text) if from_end else iter(text)
    kept, used = [], 0
    for char in chars:
        used += _char_columns(char)
        if used > room:
            break
        kept.append(char)
    return "".join(reversed(kept)) if from_end else "".join(kept)


def _fitted(label: str, room: int) -> str:
    """``label`` in at most ``room`` columns: its first third and last two thirds kept
    around an ellipsis (the end says what the work is: ``NAME.yaml: shooting fit``); in
    under 5 columns its end alone."""
    if _columns(label) <= room:
        return label
    if room < 5:
        return _cut(label, room, from_end=True)
    keep = room - 1
    return _cut(label, keep // 3) + "…" + _cut(label, keep - keep // 3, from_end=True)


def progress_for(label: str, unit: str = "legs", stream=None,
                 clock: Callable[[], float] | None = None,
                 total: int | None = None) -> Progress | None:
    """A :class:`Progress` on a terminal, None on a pipe or a file (nothing is printed)."""
    stream = sys.stderr if stream is None else stream
    if not getattr(stream, "isatty", lambda: False)():
        return None
    return Progress(label, unit, stream, clock, total)
