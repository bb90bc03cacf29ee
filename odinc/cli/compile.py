"""``odinc compile``: write NAME.upload.csv, NAME.thrusters.csv, NAME.reference.csv,
NAME.plan.json and NAME.manifest.json per mission."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import os
from pathlib import Path
from typing import Annotated

import typer

from odinc.cli.loading import load_and_compile
from odinc.cli.options import (
    AllowDeviationOpt,
    AllowSaturationOpt,
    CoveragePlotOpt,
    ExecutorOpt,
    LostDofOpt,
    MethodOpt,
    MissionsArg,
    ReportFormat,
    WorkersOpt,
    parallel_options,
    png_path,
)
from odinc.cli.outputs import (
    coverage_plot_file,
    coverage_plot_needs_a_bulb,
    file_in_the_way,
    png_option,
    refuse_not_regular,
    write_failure,
)
from odinc.cli.refusals import allowed_warnings, infeasible_lines, refused_lines
from odinc.cli.text import echo, echo_errors, plural, wrote_line
from odinc.errors import MAX_ERROR_LINES, InfeasibleError, MissionError, Problem

#: The outputs of one mission, NAME.<each>, in the order compile writes and lists them.
OUTPUTS = ("upload.csv", "thrusters.csv", "reference.csv", "plan.json", "manifest.json")


def _refuse_outputs(out_dir: Path, loaded) -> None:
    """Exit 2, one line, before the mission is compiled, when one of its outputs in ``-o``
    exists and is not a regular file (a fuzz mutant's device node was refused only after
    36 s of compiling); the write checks again (a FIFO made meanwhile)."""
    for ext in OUTPUTS:
        refuse_not_regular("-o", out_dir / f"{loaded.name}.{ext}")


def compile_command(
    missions: MissionsArg,
    out_dir: Annotated[Path, typer.Option("--out-dir", "-o", metavar="DIR", help="Directory for the outputs.")] = Path("build"),
    format: Annotated[ReportFormat, typer.Option("--format", "-f", help="Summary format.")] = ReportFormat.text,
    coverage_plot: CoveragePlotOpt = None,
    allow_saturation: AllowSaturationOpt = False,
    method: MethodOpt = None,
    lost_dof: LostDofOpt = None,
    allow_deviation: AllowDeviationOpt = False,
    workers: WorkersOpt = 1,
    executor: ExecutorOpt = None,
) -> None:
    """Compile missions: write NAME.upload.csv, NAME.thrusters.csv, NAME.reference.csv (the
    nominal flight the on-board loops track), NAME.plan.json and NAME.manifest.json (the
    SHA-256 of each; odinc verify checks them) per mission."""
    from odinc.report.atomic import FileContent, resolved, write_atomically
    from odinc.report.json_output import to_json

    png_option("--coverage-plot", coverage_plot)  # before any work
    for mission in missions:  # the plot must not replace a mission of this command
        png_path("--coverage-plot", coverage_plot, mission)
    if coverage_plot is not None and len(missions) != 1:
        echo(f"odinc: --coverage-plot: takes exactly one mission, got {len(missions)}", err=True)
        raise typer.Exit(2)

    def before(loaded) -> None:  # between loading and compiling: the bad options first
        _refuse_outputs(out_dir, loaded)
        coverage_plot_needs_a_bulb(coverage_plot, loaded)
    workers, address = parallel_options(workers, executor)
    results, problems, infeasible = [], [], []
    for path in missions:
        try:
            results.append(load_and_compile(path, method=method, lost_dof=lost_dof,
                                            before=before,
                                            workers=workers, dask_address=address,
                                            reference=True))
        except MissionError as exc:
            problems += exc.problems
        except InfeasibleError as exc:
            infeasible += infeasible_lines(exc)
    # Case-insensitive: `Probe` and `probe` are one file on macOS and Windows.
    names = [loaded.name.casefold() for loaded, _ in results]
    for loaded, _ in results:
        if names.count(loaded.name.casefold()) > 1:
            problems.append(Problem(
                ("name",), f"'{loaded.name}' names more than one mission of this command; "
                "their outputs would overwrite each other").located(*loaded.source.locate(("name",))))
    if problems:  # the infeasible said too; the invalid input decides the exit code (2)
        echo_errors(infeasible + [line for p in problems[:MAX_ERROR_LINES]
                                  for line in str(p).splitlines()],
                    unshown=max(0, len(problems) - MAX_ERROR_LINES))
        raise typer.Exit(2)
    infeasible += refused_lines(results, allow_saturation, allow_deviation)
    if infeasible:  # nothing is written: every mission of the command or none
        echo_errors(infeasible)
        raise typer.Exit(1)
    try:
        files: dict[Path, FileContent] = dict(coverage_plot_file(coverage_plot, results))
    except OSError as exc:  # its directory cannot be: refused before drawing
        echo(f"{exc.filename}: --coverage-plot: cannot write the outputs there: "
                   f"{exc.strerror or exc}", err=True)
        raise typer.Exit(2) from None
    plot_files = list(files)
    summaries = [_mission_outputs(loaded, compiled, out_dir, files, plot_files)
                 for loaded, compiled in results]
    inputs = {resolved(p) for p in missions}
    for loaded, _ in results:
        for path in files:
            if resolved(path) in inputs and path.name.startswith(loaded.name + "."):
                problems.append(Problem(
                    ("name",), f"output {path} would overwrite a mission file of this command; "
                    "set another 'name:' or -o DIR").located(*loaded.source.locate(("name",))))
    if problems:
        raise MissionError(problems)
    try:
        write_atomically(files)
    except OSError as exc:  # nothing was written (write_atomically): say which file stopped it
        option = ("--coverage-plot" if coverage_plot is not None and exc.filename == str(coverage_plot)
                  else "-o")
        blocked = _file_in_the_way(out_dir) if option == "-o" else None
        if blocked is not None:
            echo(f"odinc: -o: {blocked}", err=True)
            raise typer.Exit(2) from None
        raise write_failure(exc, option, out_dir) from None
    if format is ReportFormat.json:  # "wrote": the text output's `wrote` lines, plots too
        typer.echo(to_json({"missions": summaries, "wrote": [
            *(out for s in summaries for out in s["outputs"]), *map(str, plot_files)]}), nl=False)
    else:
        for s in summaries:
            echo(f"{s['mission']}: {s['duration_s']:g} s, {plural(s['knots'], 'knot')}, "
                 f"{plural(s['plateaus'], 'plateau')}", status=True)
            for out in s["outputs"]:
                echo(wrote_line(out))
            if "coverage" in s:
                echo(f"{s['mission']}: {_coverage_line(s)}")
            for line in _thruster_summary_lines(s):  # a table's rows indented, unprefixed
                echo(line if line.startswith("  ") else f"{s['mission']}: {line}")
            for w in s["warnings"]:
                echo(f"{s['mission']}: warning: {w}", err=True)
        for path in plot_files:
            echo(wrote_line(path))


def _mission_outputs(loaded, compiled, out_dir: Path, files: dict, plot_files: list) -> dict:
    """One mission's outputs added to ``files`` (its plot files copied in when ``-o`` holds
    them), and its summary."""
    from odinc.report.atomic import FileContent
    from odinc.report.json_output import json_writer
    from odinc.report.manifest import (
        OutputDigest,
        digesting,
        manifest_writer,
        mission_from_directory,
        resolved_inputs,
    )
    from odinc.report.numtext import num
    from odinc.report.plan_views import plan_json
    from odinc.report.tables import schedule_rows

    sched = compiled.schedule
    # What stderr says: the plan's warnings, then those of what --allow-saturation and
    # --allow-deviation let through; plan.json records the same.
    warnings = list(compiled.warnings) + allowed_warnings(compiled)
    # Streamed into the temporary files (report.atomic.write_atomically): no whole text
    # of a long mission is ever held in memory. Each output is hashed as it is written,
    # and the manifest, written after them, lists the digests of the exact bytes.
    outputs: dict[Path, FileContent] = {
        out_dir / f"{loaded.name}.upload.csv": schedule_rows(sched.t_s, sched.wrench),
        out_dir / f"{loaded.name}.thrusters.csv": _thrusters_rows(compiled),
        out_dir / f"{loaded.name}.reference.csv": _reference_rows(loaded, compiled),
        out_dir / f"{loaded.name}.plan.json": json_writer(plan_json(
            compiled, loaded.name, loaded.sha256,
            {"inputs": resolved_inputs(compiled), "warnings": warnings})),
    }
    outputs.update(_plot_inside({p: files[p] for p in plot_files}, out_dir))
    digests = {os.path.relpath(path, out_dir).replace(os.sep, "/"): OutputDigest()
               for path in outputs}
    for path, digest in zip(outputs, digests.values()):
        files[path] = digesting(outputs[path], digest)
    files[out_dir / f"{loaded.name}.manifest.json"] = manifest_writer(
        compiled, loaded.name, str(loaded.source.file), loaded.sha256, digests,
        mission_bytes=len(loaded.raw),
        mission_from_manifest=mission_from_directory(str(loaded.source.file), str(out_dir)))
    return {
        "mission": loaded.name,
        "file": str(loaded.source.file),
        "duration_s": num(float(sched.duration_s)),  # 32.7, as the other outputs write it
        "knots": int(sched.t_s.size),
        "plateaus": len(sched.plateaus),
        "outputs": [str(out_dir / f"{loaded.name}.{ext}") for ext in OUTPUTS],
        "warnings": warnings,
        **_survey_summary(compiled),
        **_thruster_summary(compiled),
    }


def _file_in_the_way(out_dir: Path) -> str | None:
    """Why the outputs cannot go to ``out_dir`` when a file stands where a directory must
    (not "File exists"), or None."""
    part = file_in_the_way(out_dir, itself=True)
    if part is None:
        return None
    where = "" if part == out_dir else f" (in the way of {out_dir})"
    return f"{part} is a file, not a directory{where}; give a directory"


def _plot_inside(files: dict, out_dir: Path) -> dict:
    """The --coverage-plot file when it is inside ``out_dir`` (then the manifest lists it)."""
    from odinc.report.atomic import resolved

    inside = {}
    for path, content in files.items():
        try:
            resolved(path).relative_to(resolved(out_dir))
        except ValueError:
            continue
        inside[path] = content
    return inside


def _survey_summary(compiled) -> dict:
    """Coverage and clearance for the compile summary (empty without a bulb)."""
    if compiled.survey is None:
        return {}
    from odinc.report.survey import survey_json

    return survey_json(compiled.survey, compiled.plan)


def _coverage_line(summary: dict) -> str:
    from odinc.report.survey import coverage_line

    return coverage_line(summary)


def _thrusters_rows(compiled):
    from odinc.report.tables import thrusters_rows

    th = compiled.thrusts
    return thrusters_rows(th.names, th.t_s, th.is_knot, th.thrust_n, th.voltage_v)


def _thruster_summary(compiled) -> dict:
    from odinc.report.plan_views import thruster_summary

    return thruster_summary(compiled)


def _thruster_summary_lines(summary: dict) -> list[str]:
    from odinc.compiler.auto.duration import chosen_duration_line
    from odinc.report.plan_views import thruster_summary_text

    return ([chosen_duration_line(e) for e in summary["auto_durations"]]
            + thruster_summary_text(summary))



def _reference_rows(loaded, compiled):
    """The writer of NAME.reference.csv: the nominal flight of the uploaded schedule at the
    mission's sample rate (odinc.flight.fly.reference_flight)."""
    from odinc.flight.fly import reference_flight
    from odinc.report.tables import reference_rows

    t, pose, twist = reference_flight(compiled, loaded.mission.discretise.sample_rate_hz)
    return reference_rows(t, pose, twist)
