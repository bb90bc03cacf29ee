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
import signal
import stat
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


@record
class JsonRows(Record):
    """A list of JSON objects that plan.json writes in blocks of :data:`BLOCK_ROWS`, each
    block's dicts built only while it is written: ``rows(start, stop)`` returns the plain
    dicts of rows ``start`` to ``stop`` (a saturated mission has one row per saturated
    thruster and sample, millions of them; as one list of dicts they took gigabytes).

    Attributes
    ----------
    count : int
        The number of rows.
    rows : callable
        ``rows(start, stop) -> list of dict``.
    """

    count: int
    rows: Callable[[int, int], list]

    def to_list(self) -> list:
        """The plain list ``json.dumps`` would be given (for :func:`to_json`)."""
        return self.rows(0, self.count)

    def chunks(self, depth: int) -> Iterator[str]:
        """The JSON text, laid out as :func:`write_json` lays out a list of objects whose
        key stands at indentation ``depth``, block by block."""
        import json

        if self.count == 0:
            yield "[]"
            return
        pad = "\n" + "  " * depth
        yield "["
        for start in range(0, self.count, BLOCK_ROWS):
            block = self.rows(start, min(start + BLOCK_ROWS, self.count))
            text = _indented(json.dumps(block, separators=(",", ":"), allow_nan=False))
            yield ("," if start else "") + text[1:-2].replace("\n", pad)  # without [ and \n]
        yield pad + "]"


#: Rows of a :class:`JsonRows` built and written per block.
BLOCK_ROWS = 4096


def _plain(obj):
    if isinstance(obj, (JsonNumbers, JsonRows)):
        return obj.to_list()
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")


def to_json(data) -> str:
    """JSON text of plain data, NaN/Inf refused (they are never valid output)."""
    import json  # here: the text tables (`odinc table`, `check`) need no JSON

    return json.dumps(data, indent=2, allow_nan=False, default=_plain) + "\n"


#: What :func:`write_atomically` writes for a path: text, bytes (written as is: a PNG), or a
#: function that writes the text into the open temporary file (large CSV and JSON streamed).
FileContent = str | bytes | Callable[[TextIO], None]

#: The marker of every temporary file :func:`write_atomically` creates:
#: ``.NAME.odinc-PID-TOKEN.tmp`` in the target's directory, PID the writing process and TOKEN
#: 16 random hexadecimal digits. Only odinc writes names of this form, and the PID in it says
#: whether the process that wrote it still runs; a user's ``.thesis.20240101.tmp`` never matches.
_TEMPORARY = r"\.(.+)\.odinc-([1-9][0-9]{0,9})-[0-9a-f]{16}\.tmp"  # compiled (and cached) by re when first used

#: A temporary file of odinc's marker is removed only when the process named in it no longer
#: runs on this machine and the file is older than this: a file of a run on another machine
#: sharing the directory (NFS), whose PID means nothing here, is seconds old while that run
#: lives, so two concurrent runs never remove each other's.
STALE_TEMPORARY_S = 300.0


class NotRegularFileError(OSError):
    """An output path that exists and is not a regular file (a device, a FIFO, a socket, a
    directory): odinc never replaces one (exit 2, spec Section 6). ``filename`` names it."""


class DirectoryInTheWayError(NotRegularFileError, IsADirectoryError):
    """An output path that is a directory."""


def _kind_of(mode: int) -> str | None:
    """What a file of ``mode`` (``st_mode`` of ``lstat``) is, when odinc must not replace it;
    None for a regular file or a symlink (a symlink is replaced, never followed)."""
    if stat.S_ISREG(mode) or stat.S_ISLNK(mode):
        return None
    for test, kind in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def not_regular(path: Path) -> str | None:
    """Why ``path`` must not be replaced by an output ("is a FIFO, not a regular file"), or
    None when it does not exist, is a regular file, or is a symlink (replaced, not followed).
    Never opens ``path``: a FIFO or a device is only ``lstat``-ed."""
    try:
        info = os.lstat(path)
    except OSError:
        return None
    kind = _kind_of(info.st_mode)
    return None if kind is None else f"is {kind}, not a regular file; odinc replaces only regular files"


def check_regular(path: Path) -> None:
    """Raise :class:`NotRegularFileError` naming ``path`` when :func:`not_regular` says why."""
    why = not_regular(path)
    if why is not None:
        if why.startswith("is a directory"):
            raise DirectoryInTheWayError(errno.EISDIR, why, str(path))
        raise NotRegularFileError(errno.EEXIST, why, str(path))


def temporary_name(target: Path) -> Path:
    """A new temporary name of odinc's marker for ``target``, in its directory."""
    import secrets

    return target.parent / f".{target.name}.odinc-{os.getpid()}-{secrets.token_hex(8)}.tmp"


def _process_runs(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it runs, as another user
        return True
    return True


def remove_stale_temporaries(directory: Path, *, now_s: float | None = None) -> list[Path]:
    """Remove the temporary files of odinc's marker (``.NAME.odinc-PID-TOKEN.tmp``) in
    ``directory`` whose process PID no longer runs and that are older than
    :data:`STALE_TEMPORARY_S` (a killed run's); the paths removed. Only regular files of
    that exact form; never follows symlinks, never touches anything else; what cannot be
    removed stays."""
    now_s = time.time() if now_s is None else now_s
    removed: list[Path] = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for entry in entries:
        m = re.fullmatch(_TEMPORARY, entry.name)
        if m is None:
            continue
        with contextlib.suppress(OSError):
            info = entry.stat(follow_symlinks=False)
            if (stat.S_ISREG(info.st_mode) and now_s - info.st_mtime > STALE_TEMPORARY_S
                    and not _process_runs(int(m.group(2)))):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
    return removed


def _create(target: Path) -> tuple[int, str]:
    """A new, empty temporary file of odinc's marker for ``target``: (fd, its path)."""
    for _ in range(100):
        tmp = temporary_name(target)
        try:
            return os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600), str(tmp)
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no unused temporary name", str(target))


@contextlib.contextmanager
def _directory_locks(directories: list[Path]) -> Iterator[None]:
    """Hold an exclusive ``flock`` on each directory (sorted: two writers never deadlock),
    so that two odinc runs writing into one directory write their sets one after the other
    and each set is renamed into place whole. A file system without locks on directories
    (some network ones) is written without."""
    import fcntl

    fds = []
    try:
        for directory in sorted(set(directories), key=str):
            try:
                fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
            except OSError:
                continue
            fds.append(fd)
            with contextlib.suppress(OSError):  # a waiting second run: SIGTERM still ends it
                fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        for fd in fds:
            os.close(fd)  # releases the lock


#: The signals the command line turns into exceptions (:mod:`odinc.cli.app`): held back while
#: a set of files is renamed into place, so that a SIGTERM lands before or after, never between.
_HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Block SIGINT, SIGTERM and SIGHUP (in this thread) for the block; a signal that came
    meanwhile is delivered when it ends."""
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD_SIGNALS)
    except (AttributeError, OSError, ValueError):  # no pthread_sigmask on this platform
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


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
    arrays: list[JsonNumbers | JsonRows] = []

    def placeholder(obj):
        if isinstance(obj, (JsonNumbers, JsonRows)):
            arrays.append(obj)
            return f"{token}{len(arrays) - 1}"
        raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")

    text = _indented(json.dumps(data, separators=(",", ":"), allow_nan=False, default=placeholder))
    pieces = re.split(f'"{token}([0-9]+)"', text)
    depth = 0
    for i, piece in enumerate(pieces):
        if i % 2:
            array = arrays[int(piece)]
            fh.writelines(array.chunks() if isinstance(array, JsonNumbers) else array.chunks(depth))
        else:
            fh.write(piece)
            line = piece[piece.rfind("\n") + 1:]
            depth = (len(line) - len(line.lstrip(" "))) // 2 if "\n" in piece else depth
    fh.write("\n")


def json_writer(data) -> Callable[[TextIO], None]:
    """The writer of ``data`` by :func:`write_json`, for :func:`write_atomically`."""
    return lambda fh: write_json(fh, data)


def write_atomically(files: Mapping[Path, FileContent]) -> None:
    """Write every ``path → content`` or none of them.

    Each content (text; ``bytes``, written as is: a PNG; or a function writing text into the
    open file, for large CSV and JSON) goes to a temporary file ``.NAME.odinc-PID-TOKEN.tmp``
    in its target directory (created if needed), is flushed and fsynced, and only then are
    all renamed into place. So a ``kill -9`` while the files are written leaves each target
    as it was, never partial. The renames are all-or-nothing too:

    * a target that exists and is not a regular file (a device, a FIFO, a socket, a
      directory) stops the write before anything is created (:class:`NotRegularFileError`);
      an existing symlink is replaced by the file, never followed;
    * the set is written under an exclusive lock on each target directory, so a second odinc
      writing into the same directory waits, then writes its whole set: the directory holds
      one run's set or the other's, never a mix;
    * SIGINT, SIGTERM and SIGHUP are held back while the files are renamed (microseconds), so
      a signal leaves the old set or the new one; and if a rename still fails, the targets
      already replaced get their old contents back (kept under a hard link until the end)
      and the ones that did not exist are removed.

    Temporary files of odinc's marker left by a killed run (:func:`remove_stale_temporaries`)
    in a target directory are removed first.

    Raises
    ------
    NotRegularFileError
        When a target exists and is not a regular file; nothing was written.
    OSError
        When a file cannot be written or renamed (``filename`` names it); nothing is left
        behind and every target is as it was.
    """
    for path in files:  # before any directory is created or any byte drawn
        check_regular(path)
    directories = list(dict.fromkeys(path.parent for path in files))
    for path in files:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:  # name the target, not a directory above it
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    staged: list[tuple[str, Path]] = []
    backups: list[tuple[str, Path]] = []
    # The temporary files are created 0600; give the outputs the mode a plain open() would
    # (0666 & ~umask).
    umask = os.umask(0)
    os.umask(umask)
    with _directory_locks(directories):
        try:
            for directory in directories:
                remove_stale_temporaries(directory)
            for path, content in files.items():
                try:
                    check_regular(path)  # again, under the lock
                    fd, tmp = _create(path)
                except NotRegularFileError:
                    raise
                except OSError as exc:  # name the target, not a temporary file
                    raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
                staged.append((tmp, path))
                _write_one(fd, content)
                os.chmod(tmp, 0o666 & ~umask)
            with _signals_held():
                _rename_all(staged, backups)
            staged = []
        finally:
            for tmp in [tmp for tmp, _ in staged] + [keep for keep, _ in backups]:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)
        for directory in directories:  # the renames on disk before the command says "wrote"
            with contextlib.suppress(OSError):
                fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)


def _rename_all(staged: list[tuple[str, Path]], backups: list[tuple[str, Path]]) -> None:
    """Rename every staged ``(temporary, target)`` into place, or put every target back as it
    was; ``backups`` gets the hard links that keep the old contents (the caller removes them)."""
    for _, path in staged:  # keep the old contents until every rename has succeeded
        check_regular(path)
        if os.path.lexists(path):
            keep = str(temporary_name(path))
            try:
                os.link(path, keep, follow_symlinks=False)
            except OSError:  # no hard links on this file system: no rollback for it
                continue
            backups.append((keep, path))
    replaced: list[Path] = []
    try:
        for tmp, path in staged:
            os.replace(tmp, path)
            replaced.append(path)
        replaced = []
    finally:
        kept = {path: keep for keep, path in backups}
        for path in replaced:  # a rename failed: put back what was there
            with contextlib.suppress(OSError):
                if path in kept:
                    os.replace(kept.pop(path), path)
                else:
                    os.unlink(path)
