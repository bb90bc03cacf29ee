"""stdout and stderr that outlive their readers: a command whose reader left (``odinc check
M | head -1``, ``2>&1 | true``) goes on without that stream and exits as it would have,
so that a broken pipe never changes the exit code (docs/reliability.md). Before, the
``BrokenPipeError`` of the first write after the reader left ended the command with exit
0: a refused compile whose error lines went to a closed pipe read as a success, and
``check``'s verdict was lost with its first line."""

from __future__ import annotations

import io
import os


class _DroppingWriter(io.RawIOBase):
    """A file descriptor's raw writer that, once a write finds the pipe broken (EPIPE),
    drops whatever is written after it (the reader left: there is no one to tell). Other
    errors (a full disk, ENOSPC) are raised as before: they are the environment's failure
    (exit 4), not a reader's choice."""

    def __init__(self, fd: int) -> None:
        super().__init__()
        self._fd = fd
        #: Whether the reader has left.
        self.broken = False

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:
        return self._fd

    def isatty(self) -> bool:
        return os.isatty(self._fd)

    def write(self, data) -> int:
        size = len(memoryview(data).cast("B"))
        if self.broken:
            return size
        try:
            return os.write(self._fd, data)
        except BrokenPipeError:
            self.broken = True
            return size

    def close(self) -> None:
        """Leaves the descriptor open (the interpreter's own stream owns it)."""
        super().close()


def outliving(stream):
    """``stream`` (sys.stdout or sys.stderr of the process) as a text stream on the same
    descriptor whose writes after a broken pipe are dropped (:class:`_DroppingWriter`):
    the same encoding, errors and newline handling, line-buffered as Python's are (stderr
    always, stdout on a terminal). A stream without a descriptor (a test's capture) is
    returned as it is."""
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return stream
    raw = _DroppingWriter(fd)
    line_buffering = bool(getattr(stream, "line_buffering", False)) or raw.isatty()
    return io.TextIOWrapper(io.BufferedWriter(raw), encoding=stream.encoding,
                            errors=stream.errors, line_buffering=line_buffering,
                            write_through=False)
