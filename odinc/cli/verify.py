"""``odinc verify DIR/NAME.manifest.json``: check a compile's outputs, the manifest itself and
the mission file against the SHA-256 the manifest recorded (spec 6.1, 6.3), e.g. before an
upload file goes to the vehicle.

What it reads, and how: the manifest and the outputs only as regular files inside the
manifest's directory, looked at before they are opened and opened without following a
symbolic link and without waiting (``O_NOFOLLOW | O_NONBLOCK``), each at most the size the
manifest records; a FIFO, a device, a socket or a link is refused in one line, never read
(:func:`odinc.report.manifest.read_regular`). This is integrity, not authentication: anyone
who can write the directory can write a consistent new set (README, "verify").
"""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
from pathlib import Path
from typing import Annotated, NoReturn

import typer

from odinc.cli.text import echo, plural


def verify(
    manifest: Annotated[Path, typer.Argument(help="A NAME.manifest.json written by odinc compile.",
                                             show_default=False, metavar="MANIFEST")],
    mission: Annotated[Path | None, typer.Option(
        "--mission", metavar="PATH", show_default=False,
        help="The mission file to re-hash (a copy kept elsewhere); default: the manifest's "
        "mission_file.")] = None,
) -> None:
    """Check the outputs a NAME.manifest.json lists, the manifest itself and the mission file
    against their SHA-256.

    Exit 0 when all match (the mission file not found is a warning), 1 when an output is
    missing, differs or is not a regular file, when the manifest was edited, or when the
    mission differs (each named), 2 when the manifest cannot be read or is not one odinc
    writes."""
    import os

    from odinc.errors import printable
    from odinc.mission.load import MAX_FILE_BYTES
    from odinc.report.manifest import (
        MANIFEST_MAX_BYTES,
        ManifestError,
        Refused,
        parse_manifest,
        read_regular,
        shown,
    )

    head = printable(str(manifest))  # the lines' head: one line whatever the name holds
    if mission is not None:
        _readable_mission_option(mission)

    def refuse(message: str) -> NoReturn:
        echo(f"{head}: {message}", err=True)
        raise typer.Exit(2)

    try:
        raw = read_regular(str(manifest), max_bytes=MANIFEST_MAX_BYTES)
    except FileNotFoundError:
        refuse("no such file")
    except Refused as exc:
        extra = "; give DIR/NAME.manifest.json" if "directory" in str(exc) else ""
        refuse(f"{exc}{extra}")
    except OSError as exc:
        refuse(f"cannot read it: {exc.strerror or exc}")
    try:
        m = parse_manifest(raw)
    except ManifestError as exc:
        refuse(str(exc))
    bad: list[str] = []
    if m.self_sha256 is None:
        bad.append(f"{head}: has no manifest_sha256 (written by odinc before 0.2, or the "
                   "key was removed): its content cannot be checked; compile again")
    elif not m.content_matches():
        bad.append(f"{head}: edited after odinc wrote it: its content's SHA-256 differs "
                   f"from its manifest_sha256 {m.self_sha256[:16]}…")
    directory = manifest.parent
    try:
        dir_fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError as exc:
        refuse(f"cannot open its directory: {exc.strerror or exc}")
    try:
        for name, (digest, size) in m.outputs.items():
            problem = _output_problem(directory, name, digest, size, dir_fd, manifest.name)
            if problem is not None:
                bad.append(problem)
    finally:
        os.close(dir_fd)
    warnings, mission_note = _check_mission(m, mission, bad, MAX_FILE_BYTES, directory)
    mission_note = mission_note or "mission not checked (see the warning)"
    if bad:
        for line in bad:
            echo(line, err=True)
        raise typer.Exit(1)
    # The verdict on one line a script can grep, the facts indented below it.
    own = m.self_sha256 or ""  # not None here: a manifest without one is in `bad`
    echo(f"{head}: ok: {shown(m.name)}", status=True)
    echo(f"  {plural(len(m.outputs), 'output')} match their SHA-256; the manifest's own "
         f"SHA-256 {own[:16]}… matches")
    echo(f"  {mission_note}")
    for w in warnings:
        echo(w, err=True)


def _readable_mission_option(mission: Path) -> None:
    """Exit 2 before any work (an OptionError), as ``check`` does for a mission argument,
    when ``--mission`` is no file, a directory or not a regular file, or cannot be read:
    a bad option, not a difference from the manifest (spec Section 6)."""
    import os
    import stat

    from odinc.cli.usage import OptionError

    try:
        mode = os.stat(mission).st_mode
    except FileNotFoundError:
        raise OptionError("--mission", f"{mission}: no such file") from None
    except OSError as exc:
        raise OptionError("--mission", f"{mission}: cannot read it: {exc.strerror or exc}") from None
    if stat.S_ISDIR(mode):
        raise OptionError("--mission", f"{mission}: is a directory, not a mission file")
    if not stat.S_ISREG(mode):
        raise OptionError("--mission", f"{mission}: is not a regular file (a FIFO, a device or "
                          "a socket): a mission is a YAML file")
    if not os.access(mission, os.R_OK):
        raise OptionError("--mission", f"{mission}: cannot read it: permission denied")


def _output_problem(directory: Path, name: str, digest: str, size: int, dir_fd: int,
                    listed_in: str) -> str | None:
    """What is wrong with one output the manifest ``listed_in`` records (``name`` in its
    ``directory``, opened through ``dir_fd``, ``digest`` and ``size`` in bytes as
    recorded), as its stderr line, or None when the file matches."""
    import hashlib

    from odinc.report.manifest import Refused, read_regular, shown

    path = directory / name
    try:
        data = read_regular(name, dir_fd=dir_fd, max_bytes=size)
    except FileNotFoundError:
        return f"{directory / shown(name)}: missing (listed in {listed_in})"
    except Refused as exc:
        return f"{directory / shown(name)}: {exc}"
    except OSError as exc:
        return f"{path}: cannot read it: {exc.strerror or exc}"
    actual = hashlib.sha256(data).hexdigest()
    if len(data) != size:
        return f"{path}: {len(data)} bytes, the manifest says {size}"
    if actual != digest:
        return f"{path}: SHA-256 {actual[:16]}… differs from the manifest's {digest[:16]}…"
    return None


def _check_mission(m, mission: Path | None, bad: list[str], max_file_bytes: int,
                   directory: Path):
    """Re-hash the mission file (``--mission``, else the manifest's
    ``mission_file_from_manifest`` from the manifest's ``directory`` when that file is there,
    else its ``mission_file`` from here): a difference goes to ``bad``; ``(warnings, note
    for the ok line)``."""
    import hashlib
    import os

    from odinc.report.manifest import Refused, read_regular, shown

    path = mission if mission is not None else Path(m.mission_file)
    beside = m.mission_file_from_manifest
    if mission is None and beside is not None:
        # The compile's own file wherever verify runs (mission_file is relative to the
        # directory the compile ran in); a tree moved without it falls back to mission_file.
        found = os.path.join(directory, *beside.split("/"))
        if os.path.exists(found) and not (os.path.exists(path) and os.path.samefile(found, path)):
            path = Path(found)  # not the file mission_file names from here
    cap = m.mission_bytes if m.mission_bytes is not None else max_file_bytes
    try:
        # The mission lives outside the manifest's directory (it is the user's source, a
        # link to it is followed), but only a regular file is read, at most its size.
        data = read_regular(str(path), max_bytes=cap, follow_symlinks=True)
    except FileNotFoundError:
        if mission is not None:  # removed since the start (_readable_mission_option)
            bad.append(f"{shown(str(mission))}: --mission: no such file")
            return [], ""
        return [(f"{shown(str(path))}: warning: the mission file is not there, so it was not "
                 "checked; give a copy with --mission PATH")], ""
    except Refused as exc:
        bad.append(f"{shown(str(path))}: mission file {exc}")
        return [], ""
    except OSError as exc:
        bad.append(f"{shown(str(path))}: mission file: cannot read it: {exc.strerror or exc}")
        return [], ""
    actual = hashlib.sha256(data).hexdigest()
    if actual != m.mission_sha256:
        bad.append(f"{shown(str(path))}: the mission changed since the compile: SHA-256 "
                   f"{actual[:16]}… differs from the manifest's {m.mission_sha256[:16]}…")
        return [], ""
    # The path last, after a colon: the line's head, never broken (missions.fit).
    return [], f"mission SHA-256 {actual[:16]}… matches the file\n  mission: {shown(str(path))}"
