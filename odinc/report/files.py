"""Output files (spec Section 6): numbers for JSON, JSON text, and the atomic writer.

Every file is written atomically: all of a command's files go to temporary names in the
target directory first and are renamed into place only when all of them are complete,
so a failed command leaves nothing behind. The CSV and text tables are in
:mod:`odinc.report.tables`.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from pathlib import Path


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


def write_atomically(files: dict[Path, str | bytes]) -> None:
    """Write every ``path → text`` or none of them.

    Each text (or ``bytes``, written as is: a PNG) goes to a temporary file in its target
    directory (created if needed), is flushed and fsynced, and only then are all renamed
    into place.
    """
    staged: list[tuple[str, Path]] = []
    # mkstemp creates 0600 files; give the outputs the mode a plain open() would (0666 & ~umask).
    umask = os.umask(0)
    os.umask(umask)
    try:
        for path, text in files.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            staged.append((tmp, path))
            if isinstance(text, bytes):
                with os.fdopen(fd, "wb") as raw:
                    raw.write(text)
                    raw.flush()
                    os.fsync(raw.fileno())
            else:
                with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
                    fh.write(text)
                    fh.flush()
                    os.fsync(fh.fileno())
            os.chmod(tmp, 0o666 & ~umask)
        for tmp, path in staged:
            os.replace(tmp, path)
        staged = []
    finally:
        for tmp, _ in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
