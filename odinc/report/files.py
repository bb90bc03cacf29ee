"""Output files (spec Section 6): numbers for JSON, JSON text, and the atomic writer.

Every file is written atomically: all of a command's files go to temporary names in the
target directory first and are renamed into place only when all of them are complete,
so a failed command leaves nothing behind. The CSV and text tables are in
:mod:`odinc.report.tables`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import stat
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TextIO

import numpy as np

from odinc._record import Record, record
from odinc.report.numtext import distinct, json_text, num

#: Values formatted and written per block by the streaming writers (bounds their memory).
BLOCK_VALUES = 1 << 16

def formatted_all(values: np.ndarray, fmt_all: Callable[[list[float]], list[str]]) -> np.ndarray:
    """Like :func:`formatted`, with a function that formats a list of distinct values."""
    a = np.asarray(values, dtype=np.float64)
    if a.size == 0:
        return np.empty(a.shape, dtype=object)
    d, inverse, counts = distinct(a)
    texts = np.array(fmt_all(d.tolist()) + [""], dtype=object)[:-1]
    return texts[np.repeat(inverse, counts)].reshape(a.shape)


def formatted(values: np.ndarray, fmt: Callable[[float], str]) -> np.ndarray:
    """``fmt`` of every value, the shape of ``values``, dtype object.

    ``fmt`` is called once per distinct value (``np.unique`` of the bit patterns, so −0
    and 0 stay apart and the text is exactly ``fmt``'s): a schedule's thrusts are constant
    on its plateaus, so a long leg has few distinct values.
    """
    return formatted_all(values, lambda distinct: [fmt(v) for v in distinct])


@record
class JsonNumbers(Record):
    """A 1-D array that plan.json writes as one compact line of JSON numbers
    (``[1.5, 2.0, ...]``), in blocks, without a Python list of it ever being built.

    Attributes
    ----------
    values : (K,)
        Floats (each written as :func:`odinc.report.numtext.json_num`) or booleans (``true``/``false``).
    """

    values: np.ndarray

    def to_list(self) -> list:
        """The plain list ``json.dumps`` would be given (for :func:`to_json`)."""
        if self.values.dtype == bool:
            return self.values.tolist()
        return [num(x) for x in self.values.tolist()]

    def chunks(self) -> Iterator[str]:
        """The JSON text, ``[`` ... ``]``, in pieces of at most :data:`BLOCK_VALUES` values."""
        a = np.asarray(self.values)
        yield "["
        for start in range(0, a.size, BLOCK_VALUES):
            block = a[start:start + BLOCK_VALUES]
            if a.dtype == bool:
                text = ", ".join(np.where(block, "true", "false").tolist())
            else:
                text = json_text(block)
            yield (", " if start else "") + text
        yield "]"


def _plain(obj):
    if isinstance(obj, JsonNumbers):
        return obj.to_list()
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")


def to_json(data) -> str:
    """JSON text of plain data, NaN/Inf refused (they are never valid output)."""
    import json  # here: the text tables (`odinc table`, `check`) need no JSON

    return json.dumps(data, indent=2, allow_nan=False, default=_plain) + "\n"


#: What :func:`write_atomically` writes for a path: text, bytes (written as is: a PNG), or a
#: function that writes the text into the open temporary file (large CSV and JSON streamed).
FileContent = str | bytes | Callable[[TextIO], None]

#: A temporary file of :func:`write_atomically`: ``.NAME.XXXXXXXX.tmp`` (``tempfile.mkstemp``'s
#: eight characters), in the target's directory.
_TEMPORARY = r"\..+\.[a-z0-9_]{8}\.tmp"  # a pattern: compiled (and cached) by re when first used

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
        if not re.fullmatch(_TEMPORARY, entry.name):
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


#: The tokens of compact JSON (``separators=(",", ":")``): a string (a key with the colon
#: after it), an array of scalars (no string, array or object inside; ``[]`` too), ``{}``,
#: one structural character, or a scalar.
_TOKEN = (r'"(?:[^"\\]|\\.)*":?|\[[^\[\]{}"]*\]|\{\}|[\[\]{},]|[^\[\]{},:"]+')  # compiled by re when first used


def _indented(compact: str) -> str:
    """``compact`` JSON laid out as ``json.dumps(indent=2)`` lays it out, except that
    arrays of scalars stay on one line with ``", "`` between items.

    ``json.dumps`` with an indent runs its pure-Python encoder (3.11), slow on a plan of
    a thousand legs; the C encoder writes the compact text and this loop only walks its
    structural tokens.
    """
    out: list[str] = []
    append = out.append
    pads = ["\n"]  # pads[d]: a line break and the indent of depth d
    depth = 0
    for token in re.findall(_TOKEN, compact):
        c = token[0]
        if c == '"':  # a string; a key carries its colon
            append(token[:-1] + ": " if token[-1] == ":" else token)
        elif token == ",":
            append("," + pads[depth])
        elif c == "{" or c == "[":
            if token == "{}" or token[-1] == "]":  # {} or an array of scalars on one line
                append(token.replace(",", ", ") if c == "[" else token)
                continue
            depth += 1
            if depth == len(pads):
                pads.append(pads[-1] + "  ")
            append(token + pads[depth])
        elif c == "}" or c == "]":
            depth -= 1
            append(pads[depth] + token)
        else:
            append(token)
    return "".join(out)


def write_json(fh: TextIO, data) -> None:
    """Stream ``data`` as JSON into ``fh``: the text of :func:`to_json` except that every
    array of numbers, booleans and nulls (a list of them, or a :class:`JsonNumbers`) is
    written on one line, ``[1.5, 2.0, true]`` (the documented whitespace of plan.json).

    The structure is written by ``json.dumps`` (compact, its C encoder) with a placeholder
    string for each :class:`JsonNumbers` and laid out by :func:`_indented`; the arrays
    are written in blocks where their placeholders stand.
    """
    import json
    import secrets

    token = f"odinc-array-{secrets.token_hex(8)}-"
    arrays: list[JsonNumbers] = []

    def placeholder(obj):
        if isinstance(obj, JsonNumbers):
            arrays.append(obj)
            return f"{token}{len(arrays) - 1}"
        raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")

    text = _indented(json.dumps(data, separators=(",", ":"), allow_nan=False, default=placeholder))
    pieces = re.split(f'"{token}([0-9]+)"', text)
    for i, piece in enumerate(pieces):
        if i % 2:
            fh.writelines(arrays[int(piece)].chunks())
        else:
            fh.write(piece)
    fh.write("\n")


def json_writer(data) -> Callable[[TextIO], None]:
    """The writer of ``data`` by :func:`write_json`, for :func:`write_atomically`."""
    return lambda fh: write_json(fh, data)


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
        kept = {path: keep for keep, path in backups}
        for path in replaced:  # a rename failed: put back what was there
            with contextlib.suppress(OSError):
                if path in kept:
                    os.replace(kept.pop(path), path)
                else:
                    os.unlink(path)
        for tmp in [tmp for tmp, _ in staged] + list(kept.values()):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
