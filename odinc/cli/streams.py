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
    (exit 4), not a reader's choice; what is written after one is dropped too, so that the
    bytes left in the buffer do not fail again at the interpreter's exit and turn the exit
    code into 120 (stderr on a full device)."""

    def __init__(self, fd: int) -> None:
        super().__init__()
        self._fd = fd
        #: Whether the reader has left.
        self.broken = False
        #: Whether a write failed otherwise (raised once; later writes are dropped).
        self.failed = False

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:
        return self._fd

    def isatty(self) -> bool:
        return os.isatty(self._fd)

    def write(self, data) -> int:
        size = len(memoryview(data).cast("B"))
        if self.broken or self.failed or size == 0:
            # Nothing to write: click probes a stream with empty writes, which /dev/full
            # refuses; a refusal of nothing is no failure to remember.
            return size
        try:
            return os.write(self._fd, data)
        except BrokenPipeError:
            self.broken = True
            return size
        except OSError:
            self.failed = True
            raise


def outliving(stream):
    """``stream`` (sys.stdout or sys.stderr of the process) as a text stream on the same
    descriptor whose writes after a broken pipe are dropped (:class:`_DroppingWriter`):
    the same encoding, errors, line buffering and write-through as the interpreter's
    (stderr line-buffered, stdout on a terminal; both unbuffered under ``python -u`` or
    PYTHONUNBUFFERED, where the binary layer is the raw writer itself). A stream without a
    descriptor (a test's capture) is returned as it is."""
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return stream
    raw = _DroppingWriter(fd)
    binary = getattr(stream, "buffer", None)
    layer = raw if binary is not None and not isinstance(binary, io.BufferedIOBase) else (
        io.BufferedWriter(raw))
    return io.TextIOWrapper(layer, encoding=stream.encoding, errors=stream.errors,
                            line_buffering=bool(getattr(stream, "line_buffering", False)),
                            write_through=bool(getattr(stream, "write_through", False)))
