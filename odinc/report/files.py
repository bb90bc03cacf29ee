"""Output files (spec Section 6): numbers for JSON, JSON text, and the atomic writer.

Every file is written atomically: all of a command's files go to temporary names in the
target directory first and are renamed into place only when all of them are complete,
so a failed command leaves nothing behind. The CSV and text tables are in
:mod:`odinc.report.tables`.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import re
import stat
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TextIO


def num(x: float, digits: int = 9) -> float:
    """A float for JSON: rounded to ``digits`` significant digits, −0 as 0."""
    x = float(x)
    if x == 0.0 or not math.isfinite(x):
        return 0.0 if x == 0.0 else x
    return float(f"{x:.{digits}g}")


def to_json(data) -> str:
    """JSON text of plain data, NaN/Inf refused (they are never valid output)."""
    import json  # here: the text tables (`odinc table`, `check`) need no JSON

    return json.dumps(data, indent=2, allow_nan=False) + "\n"


#: What :func:`write_atomically` writes for a path: text, bytes (written as is: a PNG), or a
#: function that writes the text into the open temporary file (large CSV and JSON streamed).
FileContent = str | bytes | Callable[[TextIO], None]

#: A temporary file of :func:`write_atomically`: ``.NAME.XXXXXXXX.tmp`` (``tempfile.mkstemp``'s
#: eight characters), in the target's directory.
_TEMPORARY = re.compile(r"\..+\.[a-z0-9_]{8}\.tmp")

#: A temporary file of odinc's naming older than this is left from a killed run (SIGKILL, a
#: power cut) and removed by the next write into its directory; a live run's own temporary
#: files are seconds old, so two concurrent runs never remove each other's.
STALE_TEMPORARY_S = 300.0


def remove_stale_temporaries(directory: Path, *, now_s: float | None = None) -> list[Path]:
    """Remove the temporary files of odinc's naming (``.NAME.XXXXXXXX.tmp``) older than
    :data:`STALE_TEMPORARY_S` in ``directory``; the paths removed. Never follows symlinks,
    never touches anything else; what cannot be removed stays."""
    now_s = time.time() if now_s is None else now_s
    removed: list[Path] = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for entry in entries:
        if not _TEMPORARY.fullmatch(entry.name):
            continue
        with contextlib.suppress(OSError):
            info = entry.stat(follow_symlinks=False)
            if stat.S_ISREG(info.st_mode) and now_s - info.st_mtime > STALE_TEMPORARY_S:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
    return removed


def _write_one(fd: int, content: FileContent) -> None:
    """Write ``content`` into the open file ``fd``, flush and fsync it; closes ``fd``."""
    if isinstance(content, bytes):
        with os.fdopen(fd, "wb") as raw:
            raw.write(content)
            raw.flush()
            os.fsync(raw.fileno())
        return
    with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
        if isinstance(content, str):
            fh.write(content)
        else:
            content(fh)
        fh.flush()
        os.fsync(fh.fileno())


def write_atomically(files: Mapping[Path, FileContent]) -> None:
    """Write every ``path → content`` or none of them.

    Each content (text; ``bytes``, written as is: a PNG; or a function writing text into the
    open file, for large CSV and JSON) goes to a temporary file ``.NAME.XXXXXXXX.tmp`` in
    its target directory (created if needed), is flushed and fsynced, and only then are all
    renamed into place. So a ``kill -9`` at any moment leaves each target either as it was
    or complete, never partial. The renames are all-or-nothing too: a target that is a
    directory stops the write before any rename, and if a rename still fails, the targets
    already replaced get their old contents back (kept under a hard link until the end)
    and the ones that did not exist are removed. An existing target that is a symlink is
    replaced by the file, never followed. Temporary files of odinc's naming older than
    :data:`STALE_TEMPORARY_S` in a target directory (a killed run's) are removed first.

    Raises
    ------
    OSError
        When a file cannot be written or renamed (``filename`` names it); nothing is left
        behind and every target is as it was.
    """
    staged: list[tuple[str, Path]] = []
    backups: list[tuple[str, Path]] = []
    replaced: list[Path] = []
    # mkstemp creates 0600 files; give the outputs the mode a plain open() would (0666 & ~umask).
    umask = os.umask(0)
    os.umask(umask)
    try:
        for directory in dict.fromkeys(path.parent for path in files):
            remove_stale_temporaries(directory)
        for path, content in files.items():
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                if path.is_dir() and not path.is_symlink():
                    raise IsADirectoryError(errno.EISDIR, "is a directory", str(path))
                fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            except OSError as exc:  # name the target, not a temporary file
                raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
            staged.append((tmp, path))
            _write_one(fd, content)
            os.chmod(tmp, 0o666 & ~umask)
        for _, path in staged:  # keep the old contents until every rename has succeeded
            if os.path.lexists(path):
                fd, keep = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
                os.close(fd)
                os.unlink(keep)
                try:
                    os.link(path, keep, follow_symlinks=False)
                except OSError:  # no hard links on this file system: no rollback for it
                    continue
                backups.append((keep, path))
        for tmp, path in staged:
            os.replace(tmp, path)
            replaced.append(path)
        staged = []
        replaced = []
    finally:
        kept = dict((path, keep) for keep, path in backups)
        for path in replaced:  # a rename failed: put back what was there
            with contextlib.suppress(OSError):
                if path in kept:
                    os.replace(kept.pop(path), path)
                else:
                    os.unlink(path)
        for tmp in [tmp for tmp, _ in staged] + list(kept.values()):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
