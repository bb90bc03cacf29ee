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
        bar = "#" * (pct // 4)
        tail = f" [{bar:<25}] {pct:3d} % {done}/{total} {self.unit} {rate} {eta}"
        self.stream.write(f"\r{_fitted(self.label, self.width - len(tail))}{tail}\033[K")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self.drawn = False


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
    return max(40, min(TEXT_WIDTH, columns - 1))


def _fitted(label: str, room: int) -> str:
    """``label`` in at most ``room`` columns: its first third and last two thirds kept
    around an ellipsis (the end says what the work is: ``NAME.yaml: shooting fit``)."""
    if len(label) <= room:
        return label
    if room < 5:
        return label[:max(0, room)]
    keep = room - 1
    return label[:keep // 3] + "…" + label[len(label) - (keep - keep // 3):]


def progress_for(label: str, unit: str = "legs", stream=None,
                 clock: Callable[[], float] | None = None,
                 total: int | None = None) -> Progress | None:
    """A :class:`Progress` on a terminal, None on a pipe or a file (nothing is printed)."""
    stream = sys.stderr if stream is None else stream
    if not getattr(stream, "isatty", lambda: False)():
        return None
    return Progress(label, unit, stream, clock, total)
