"""The files a command writes: checked before any work (regular files, .png), written
atomically, a failed write reported in one line with its exit code; the coverage plot."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import errno
from pathlib import Path

import typer

from odinc.cli.text import echo, wrote_line
from odinc.errors import MissionError, Problem


def coverage_plot_needs_a_bulb(plot: Path | None, loaded) -> None:
    """With ``--coverage-plot``, a mission without a ``bulb:`` section refused (exit 2) as
    soon as it is loaded, before its compile: a bad option is not hidden behind a mission
    that cannot be flown (exit 1), nor found after the work."""
    if plot is not None and loaded.mission.bulb is None:
        raise MissionError(Problem((), "--coverage-plot: the mission has no 'bulb:' section, so "
                                   "there is no coverage to plot").located(*loaded.source.locate(())))


def coverage_plot_file(plot: Path | None, results: list) -> dict:
    """``{plot: PNG bytes}`` for the one compiled mission, or {} without ``--coverage-plot``."""
    if plot is None:
        return {}
    png_option("--coverage-plot", plot)
    if len(results) != 1:
        echo(f"odinc: --coverage-plot: takes exactly one mission, got {len(results)}", err=True)
        raise typer.Exit(2)
    loaded, compiled = results[0]
    if compiled.survey is None:  # the commands refuse it before compiling too
        raise MissionError(Problem((), "--coverage-plot: the mission has no 'bulb:' section, so "
                                   "there is no coverage to plot").located(*loaded.source.locate(())))
    existing = next(p for p in (plot.parent, *plot.parent.parents) if p.exists())
    if not existing.is_dir():  # refused before drawing (matplotlib alone takes a second)
        import errno

        raise NotADirectoryError(errno.ENOTDIR, f"{existing} is not a directory", str(plot))
    from odinc.report.plots import coverage_plot_png

    return {plot: coverage_plot_png(compiled.survey, loaded.name)}


#: The errors of writing an output that are the user's (exit 2: the path given cannot hold a
#: file: a file where a directory must be, a directory, a name too long); every other one is
#: the environment's (exit 4: disk full, read-only file system, no permission, I/O error).
_PATH_ERRNOS = frozenset({errno.ENOTDIR, errno.EISDIR, errno.ENAMETOOLONG, errno.ELOOP,
                          errno.EINVAL, errno.EEXIST})


def file_in_the_way(path, itself: bool = False) -> Path | None:
    """The file that stands where a directory on the way to ``path`` must be (``path``
    itself too with ``itself``: an output directory), or None; mkdir says only "File
    exists" of it."""
    import os

    path = Path(path)
    for part in ((path,) if itself else ()) + tuple(path.parents):
        if os.path.exists(part) and not os.path.isdir(part):  # os.path: a name too long is no error
            return part
    return None


def write_failure(exc: OSError, option: str, fallback) -> typer.Exit:
    """Report a failed write of an output (``option`` the option that named it, ``fallback``
    the path when the error names none) in one line, and the exit to raise: 2 for an output
    path that is not a regular file or cannot hold a file (spec Section 6), 4 when the
    environment failed (disk full, read-only, permissions, I/O). Nothing was written
    (:func:`odinc.report.atomic.write_atomically`)."""
    from odinc.errors import ENVIRONMENT_EXIT
    from odinc.report.atomic import NotRegularFileError

    where = exc.filename or fallback
    if isinstance(exc, NotRegularFileError):
        echo(f"{where}: {option}: {exc.strerror}", err=True)
        return typer.Exit(2)
    if exc.errno in _PATH_ERRNOS:
        why = exc.strerror or str(exc)
        link = _link_to_nowhere(where)
        if link is not None:  # mkdir says "File exists" of a link it cannot follow
            why = f"{link} is a symbolic link that leads nowhere (a loop or a missing target)"
        else:
            blocked = file_in_the_way(where)
            if blocked is not None:  # mkdir says "File exists" of a file where a directory goes
                why = f"{blocked} is a file, not a directory"
        typer.echo(f"{where}: {option}: cannot write the outputs there: {why}", err=True)
        return typer.Exit(2)
    typer.echo(f"{where}: the environment failed: cannot write it: {exc.strerror or exc}",
               err=True)
    return typer.Exit(ENVIRONMENT_EXIT)


def _link_to_nowhere(where) -> str | None:
    """The first directory on the way to ``where`` that is a symbolic link which cannot be
    followed (a loop, a missing target), as spelled there, or None."""
    import os

    parts = os.path.normpath(os.fspath(where)).split(os.sep)
    for n in range(1, len(parts)):
        head = os.sep.join(parts[:n]) or os.sep
        if os.path.islink(head) and not os.path.exists(head):
            return head
    return None


def refuse_not_regular(option: str, path) -> None:
    """Exit 2 at once, one line, when the output ``path`` exists and is not a regular file
    (a device, a FIFO, a socket, a directory): refused before any work is done for it."""
    from odinc.report.atomic import not_regular

    if path is not None:
        why = not_regular(path)
        if why is not None:
            echo(f"{path}: {option}: {why}", err=True)
            raise typer.Exit(2)


def png_option(option: str, path) -> None:
    """Exit 2, one line, unless the plot option's ``path`` (None: not given) ends in ``.png``
    and is a new file or an existing regular file (or a symlink, replaced)."""
    if path is None:
        return
    if path.suffix.lower() != ".png":
        typer.echo(f"odinc: {option}: expected a file name ending in .png, got {str(path)!r}",
                   err=True)
        raise typer.Exit(2)
    refuse_not_regular(option, path)


def write_files(files: dict, announce: bool, options: dict | None = None) -> None:
    """Write a command's files atomically; with ``announce`` (text output) say so, one
    :func:`wrote_line` each. A failed write is one line naming the file and its option
    (``options``: path text → option, default ``--plot``; :func:`write_failure`)."""
    from odinc.report.atomic import write_atomically

    try:
        write_atomically(files)
    except OSError as exc:
        option = (options or {}).get(str(exc.filename), "--plot")
        raise write_failure(exc, option, ", ".join(str(p) for p in files)) from None
    if announce:
        for path in files:
            echo(wrote_line(path))
