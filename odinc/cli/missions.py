"""Loading a mission for a command, and the lines and files several commands share
(saturation refusals and warnings, the coverage plot)."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import errno
import re
from pathlib import Path

import typer

from odinc.errors import InfeasibleError, MissionError, Problem


def load_and_compile(path: Path, *, coverage: bool = True, method=None, samples: bool = True,
                     allocate: bool = True, lost_dof=None, fit: bool = True, before=None,
                     workers: int = 1, dask_address: str | None = None):
    """Load, validate and compile one mission; errors come back located in the file.

    ``method`` (a :class:`odinc.cli.options.Method`, or None for the mission's own) replaces
    ``discretise.method`` (``--method``), ``lost_dof`` (an :class:`odinc.cli.options.LostDof`)
    the mission's ``lost_dof`` (``--lost-dof``); ``coverage``, ``samples`` and ``allocate`` are
    :func:`odinc.compiler.pipeline.compile_mission`'s (without ``samples``, only the thrust
    summary: ``compiled.thrusts`` is None; without ``allocate``, neither). Without ``fit``, a
    mission whose method is ``shooting`` is compiled with ``impulse`` (the Eq. 18 schedule
    the fit starts from: ``odinc plan``'s preview). ``before(loaded)``, when given, runs
    between the two (compile refuses its outputs that are not regular files there).
    ``workers`` and ``dask_address`` (``--workers``, ``--executor``, checked by
    :func:`odinc.cli.options.parallel_options`) are where the shooting fit's flights go."""
    from odinc.cli.allocator import tune_allocator
    from odinc.compiler.pipeline import compile_mission
    from odinc.mission.load import load_mission

    tune_allocator()  # before the arrays: glibc's thresholds for batches of a few MB
    loaded = load_mission(path)
    if before is not None:
        before(loaded)
    mission = loaded.mission
    if method is not None:
        mission = mission.with_discretise(method=method.value)
    if lost_dof is not None:
        mission = mission.with_lost_dof(lost_dof.value)
    if not fit and mission.discretise.method == "shooting":
        mission = mission.with_discretise(method="impulse")
    from odinc.cli.progress import progress_for

    bar = progress_for(f"{path.name}: shooting fit") if mission.discretise.method == "shooting" else None
    try:
        compiled = compile_mission(mission, coverage=coverage, samples=samples, allocate=allocate,
                                   progress=bar, workers=workers, dask_address=dask_address)
    except MissionError as exc:
        raise exc.located(loaded.source.locate) from None
    except InfeasibleError as exc:  # rank lost, or no `auto` duration fits (issue #3)
        raise exc.located(str(loaded.source.file), loaded.source.locate) from None
    except OSError as exc:
        if dask_address is None:
            raise
        from odinc.errors import WorkerError  # distributed raises OSError: exit 2, like simulate

        raise WorkerError(f"odinc: --executor: cannot reach the Dask scheduler at {dask_address}: "
                          f"{exc}") from None
    finally:
        if bar is not None:
            bar.close()
    return loaded, compiled


def plural(count: int, noun: str, plural_form: str | None = None) -> str:
    """``"1 leg"``, ``"2 legs"``."""
    return f"{count} {noun if count == 1 else (plural_form or noun + 's')}"


#: The widest line of human (text) output; longer ones are wrapped with an indent.
TEXT_WIDTH = 100

#: A line's locatable head: the leading words that end in a colon (``FILE:LINE:COL:``,
#: ``legs[2].kind:``, ``ok:``) and the word after them. It is never broken, whatever the
#: width, so that ``grep 'FILE: ok: NAME'`` and an editor's jump to FILE:LINE:COL work.
_HEAD = re.compile(r"^( *(?:\S*: +)+\S*)")


def fit(text: str, width: int = TEXT_WIDTH) -> str:
    """Human output with every line at most ``width`` columns where it can be: a longer line
    is broken at spaces, its continuation lines indented by four more spaces than the line.
    The line's head (:data:`_HEAD`) stays on its first line, however long the path in it.

    >>> print(fit("f.yaml:3:5: legs[0].kind: " + "word " * 30, 40))
    f.yaml:3:5: legs[0].kind: word word word
        word word word word word word word
        word word word word word word word
        word word word word word word word
        word word word word word word
    >>> fit("/a/very/long/path/" + "x" * 100 + ".yaml: ok: name", 40).count(chr(10))
    0
    """
    import textwrap

    out = []
    for line in text.split("\n"):
        if len(line) <= width:
            out.append(line)
            continue
        indent = " " * (len(line) - len(line.lstrip(" ")) + 4)
        head = _HEAD.match(line)
        glued = line
        if head:  # the head's spaces made unbreakable for textwrap, restored below
            glued = head.group(1).replace(" ", "\0") + line[head.end():]
        out += [part.replace("\0", " ") for part in
                textwrap.wrap(glued, width, subsequent_indent=indent, break_long_words=False,
                              break_on_hyphens=False, drop_whitespace=True)]
    return "\n".join(out)


def echo(text: str = "", *, err: bool = False, nl: bool = True, status: bool = False) -> None:
    """``typer.echo`` of human output, fitted to :data:`TEXT_WIDTH` columns (:func:`fit`).

    With ``status``, the first line is a status line (``FILE: cannot be flown: NAME``,
    ``NAME: pwc control ...``) that scripts grep: it is printed whole, however long its
    path or name, and only the lines after it are fitted."""
    if status:
        first, _, rest = text.partition("\n")
        text = first + ("\n" + fit(rest) if rest else "")
        typer.echo(text, err=err, nl=nl)
        return
    typer.echo(fit(text), err=err, nl=nl)


def echo_errors(lines: list[str], unshown: int = 0) -> None:
    """Error lines on stderr, each fitted to 100 columns (:func:`fit`), at most
    :data:`odinc.errors.MAX_ERROR_LINES` lines on the terminal in all (issue #25: a long
    message continued on indented lines counts each of them): the messages that fit whole,
    then one ``odinc: ... and N more lines not shown``. ``unshown`` more messages were
    never formatted (problems past the first MAX_ERROR_LINES) and count in N."""
    from odinc.errors import MAX_ERROR_LINES

    texts = [fit(line) for line in lines]
    heights = [t.count("\n") + 1 for t in texts]
    if unshown == 0 and sum(heights) <= MAX_ERROR_LINES:
        shown = len(texts)
    else:
        shown, used = 0, 0
        while shown < len(texts) and used + heights[shown] <= MAX_ERROR_LINES - 1:
            used += heights[shown]
            shown += 1
        if shown == 0 and texts:  # one message taller than the report: its head, cut
            texts[0] = "\n".join(texts[0].split("\n")[:MAX_ERROR_LINES - 1])
            shown = 1
    for text in texts[:shown]:
        typer.echo(text, err=True)
    rest = len(texts) - shown + unshown
    if rest:
        typer.echo(f"odinc: ... and {rest} more lines not shown (fix the ones above first)",
                   err=True)


def wrote_line(path) -> str:
    """How every command announces a file it wrote (stdout, text output only)."""
    return f"  wrote {path}"


def schedule_note(compiled) -> str:
    """How the upload schedule was made, for a summary line: "" for the Eq. 18 schedule,
    "; shooting: leg ends within X m, Y deg" for the shooting fit."""
    r = compiled.shooting
    if r is None:
        return ""
    return (f"; shooting: leg ends within {float(r.position_error_m.max()):.1e} m, "
            f"{float(r.attitude_error_deg.max()):.1e} deg")


def coverage_plot_file(plot: Path | None, results: list) -> dict:
    """``{plot: PNG bytes}`` for the one compiled mission, or {} without ``--coverage-plot``."""
    if plot is None:
        return {}
    png_option("--coverage-plot", plot)
    if len(results) != 1:
        echo(f"odinc: --coverage-plot: takes exactly one mission, got {len(results)}", err=True)
        raise typer.Exit(2)
    loaded, compiled = results[0]
    if compiled.survey is None:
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


def write_failure(exc: OSError, option: str, fallback) -> typer.Exit:
    """Report a failed write of an output (``option`` the option that named it, ``fallback``
    the path when the error names none) in one line, and the exit to raise: 2 for an output
    path that is not a regular file or cannot hold a file (spec Section 6), 4 when the
    environment failed (disk full, read-only, permissions, I/O). Nothing was written
    (:func:`odinc.report.files.write_atomically`)."""
    from odinc.errors import ENVIRONMENT_EXIT
    from odinc.report.files import NotRegularFileError

    where = exc.filename or fallback
    if isinstance(exc, NotRegularFileError):
        echo(f"{where}: {option}: {exc.strerror}", err=True)
        return typer.Exit(2)
    if exc.errno in _PATH_ERRNOS:
        typer.echo(f"{where}: {option}: cannot write the outputs there: {exc.strerror or exc}",
                   err=True)
        return typer.Exit(2)
    typer.echo(f"{where}: the environment failed: cannot write it: {exc.strerror or exc}",
               err=True)
    return typer.Exit(ENVIRONMENT_EXIT)


def refuse_not_regular(option: str, path) -> None:
    """Exit 2 at once, one line, when the output ``path`` exists and is not a regular file
    (a device, a FIFO, a socket, a directory): refused before any work is done for it."""
    from odinc.report.files import not_regular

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
    from odinc.report.files import write_atomically

    try:
        write_atomically(files)
    except OSError as exc:
        option = (options or {}).get(str(exc.filename), "--plot")
        raise write_failure(exc, option, ", ".join(str(p) for p in files)) from None
    if announce:
        for path in files:
            echo(wrote_line(path))


def option_error(exc) -> None:
    """An :class:`odinc.cli.options.OptionError` as ``odinc: --option: message``, exit 2."""
    echo(f"odinc: {exc}", err=True)
    raise typer.Exit(2)


def infeasible_lines(exc: InfeasibleError) -> list[str]:
    """An InfeasibleError as stderr lines: its message, then one line per detail."""
    return str(exc).splitlines() + [str(d) for d in exc.details]


def saturation_lines(loaded, compiled) -> list[str]:
    """The saturation error of a compiled mission as stderr lines ([] when none)."""
    from odinc.compiler.feasibility import saturation_error

    exc = saturation_error(compiled.thrust_summary, compiled.plan, compiled.schedule)
    if exc is None:
        return []
    return infeasible_lines(exc.located(str(loaded.source.file), loaded.source.locate))


def deviation_lines(loaded, compiled) -> list[str]:
    """The path-deviation error of a shooting fit as stderr lines ([] when every leg is
    within discretise.max_path_deviation_m, or without a fit)."""
    if compiled.shooting is None:
        return []
    from odinc.compiler.shooting_tracking import deviation_error

    exc = deviation_error(compiled.shooting, compiled.plan,
                          compiled.mission.discretise.max_path_deviation_m)
    if exc is None:
        return []
    return infeasible_lines(exc.located(str(loaded.source.file), loaded.source.locate))


def deviation_warnings(compiled) -> list[str]:
    """A warning for a mission compiled with --allow-deviation although it strays."""
    r = compiled.shooting
    limit = compiled.mission.discretise.max_path_deviation_m
    if r is None or not (r.path_deviation_m > limit).any():
        return []
    over = int((r.path_deviation_m > limit).sum())
    return [(f"deviation allowed: {over} of {len(r.path_deviation_m)} legs stray up to "
            f"{float(r.path_deviation_m.max()):.3g} m from the planned path "
            f"(discretise.max_path_deviation_m {limit:g} m); each leg's in plan.json "
            "(shooting.leg_ends[].path_deviation_m)")]


def saturation_warnings(compiled) -> list[str]:
    """A warning for a mission compiled with --allow-saturation although it saturates."""
    th = compiled.thrust_summary
    if not len(th.saturation):
        return []
    names = ", ".join(dict.fromkeys(th.saturation.thruster_name))
    return [(f"saturation allowed: {th.saturated_sample_count} of {th.sample_count} samples saturate "
             f"({names}); marked in plan.json (\"saturation\", thrusters.samples.saturated)")]

