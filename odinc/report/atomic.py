"""The atomic writer of output files (spec Section 6).

Every file is written atomically: all of a command's files go to temporary names in the
target directory first and are renamed into place only when all of them are complete,
so a failed command leaves nothing behind.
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
    None when it does not exist, is a regular file, or is a symlink to a regular file or
    to nowhere (a missing target, a loop): the link is replaced, not followed. A symlink to
    anything else is refused like its target: ``--csv /dev/stdout`` (a link to
    /proc/self/fd/1, a pipe or a terminal) would have replaced the system's /dev/stdout
    with a file. Never opens ``path``: a FIFO or a device is only ``stat``-ed."""
    try:
        info = os.lstat(path)
    except OSError:
        return None
    kind = _kind_of(info.st_mode)
    if kind is None and stat.S_ISLNK(info.st_mode):
        try:
            target = os.stat(path)
        except OSError:  # a link to nowhere: replaced
            return None
        kind = _kind_of(target.st_mode)
        if kind is not None:
            return (f"is a symbolic link to {kind}, not to a regular file; odinc replaces only "
                    "regular files (and links to them)")
    return None if kind is None else f"is {kind}, not a regular file; odinc replaces only regular files"


def resolved(path: Path) -> Path:
    """``path`` resolved (links followed, ``..`` taken), as the commands compare outputs
    with each other and with the mission; a path that cannot be resolved (a symlink loop:
    RuntimeError before Python 3.13; a directory that cannot be searched) is its absolute
    spelling, and the write itself then says what is wrong with it. Never raises.

    >>> resolved(Path("/a/b/../c")) == Path("/a/c")
    True
    """
    try:
        return path.resolve()
    except (OSError, RuntimeError):
        return Path(os.path.abspath(path))


def check_regular(path: Path) -> None:
    """Raise :class:`NotRegularFileError` naming ``path`` when :func:`not_regular` says why."""
    why = not_regular(path)
    if why is not None:
        if why.startswith("is a directory"):
            raise DirectoryInTheWayError(errno.EISDIR, why, str(path))
        raise NotRegularFileError(errno.EEXIST, why, str(path))


def temporary_name(target: Path) -> Path:
    """A new temporary name of odinc's marker for ``target``, in its directory; the target's
    name in it shortened where the whole would pass the directory's longest name (255
    bytes: the marker's 36 or so refused valid names of 220 to 255 bytes as "File name too
    long", found by an attack)."""
    import secrets

    mark = f".odinc-{os.getpid()}-{secrets.token_hex(8)}.tmp"
    name = os.fsencode(target.name)
    room = _name_max(target.parent) - 1 - len(mark)
    if len(name) > room:
        name = name[:max(1, room)]
    return target.parent / f".{os.fsdecode(name)}{mark}"


def _name_max(directory: Path) -> int:
    """The longest file name ``directory`` takes, bytes (255 where it cannot be asked)."""
    try:
        return int(os.pathconf(directory, "PC_NAME_MAX"))
    except (OSError, ValueError, TypeError):
        return 255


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
    """Hold an exclusive ``flock`` on each directory (each once, however it is spelled:
    ``out`` and ``/abs/out``, ``sub/..`` or a symlink to it are one directory, whose second
    lock would wait for the first for ever; in the order of their device and inode, so that
    two writers never deadlock), so that two odinc runs writing into one directory write
    their sets one after the other and each set is renamed into place whole. A file system
    without locks on directories (some network ones) is written without."""
    import fcntl

    fds: dict[tuple[int, int], int] = {}  # (device, inode) -> descriptor
    try:
        for directory in directories:
            try:
                fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
            except OSError:
                continue
            st = os.fstat(fd)
            if (st.st_dev, st.st_ino) in fds:
                os.close(fd)
            else:
                fds[st.st_dev, st.st_ino] = fd
        for key in sorted(fds):
            with contextlib.suppress(OSError):  # a waiting second run: SIGTERM still ends it
                fcntl.flock(fds[key], fcntl.LOCK_EX)
        yield
    finally:
        for fd in fds.values():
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
    made = _missing_directories(directories)
    try:
        for path in files:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:  # name the target, not a directory above it
                raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        _write_in(files, directories)
    except BaseException:  # a failed write leaves no directory it made either
        for directory in made:
            with contextlib.suppress(OSError):
                os.rmdir(directory)
        raise


def _missing_directories(directories: list[Path]) -> list[Path]:
    """The directories that creating ``directories`` would make (those not there yet, and
    their missing parents), deepest first: what a failed write removes again (only if
    still empty: a concurrent writer's files keep theirs)."""
    missing: set[Path] = set()
    for directory in directories:
        while not os.path.lexists(directory) and directory != directory.parent:
            missing.add(directory)
            directory = directory.parent
    return sorted(missing, key=lambda d: len(d.parts), reverse=True)


def _write_in(files: Mapping[Path, FileContent], directories: list[Path]) -> None:
    """:func:`write_atomically` once the directories are there."""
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
