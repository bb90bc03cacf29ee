"""The ``odinc`` command line (spec Section 6). Parses, calls the pipeline, prints.

Exit codes: 0 success; 1 a valid mission that cannot be flown as asked; 2 invalid input
(unreadable or malformed file, schema violation, bad option). Errors go to stderr as
``FILE:LINE:COL: FIELD.PATH: message``, one line per problem, never a traceback.
"""

from __future__ import annotations

import enum
import json
import os
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from . import __version__
from .errors import InfeasibleError, MissionError, OdincError, Problem

app = typer.Typer(
    name="odinc",
    help="Mission compiler for the ODIN AUV: YAML mission -> planned motion, Eq. 15 controls, "
    "ODIN's piecewise-constant upload schedule (Eq. 18).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


class TableFormat(str, enum.Enum):
    text = "text"
    csv = "csv"
    json = "json"


class ReportFormat(str, enum.Enum):
    text = "text"
    json = "json"


MissionArg = Annotated[Path, typer.Argument(help="Mission file (YAML).", show_default=False)]
MissionsArg = Annotated[list[Path], typer.Argument(help="Mission files (YAML).", show_default=False)]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"odinc {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(
    version: Annotated[
        Optional[bool],
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit."),
    ] = None,
) -> None:
    """odinc: compile, tabulate and check ODIN missions."""


def _fail(exc: OdincError) -> None:
    for line in str(exc).splitlines():
        typer.echo(line, err=True)
    if isinstance(exc, InfeasibleError):
        for line in exc.details:
            typer.echo(f"  {line}", err=True)
    raise typer.Exit(exc.exit_code)


def _load_and_compile(path: Path):
    """Load, validate and compile one mission; errors come back located in the file."""
    from .mission import load_mission
    from .pipeline import compile_mission

    loaded = load_mission(path)
    try:
        compiled = compile_mission(loaded.mission)
    except MissionError as exc:
        raise exc.located(loaded.source.locate) from None
    return loaded, compiled


def _run(fn):
    """Run a command body; turn odinc's errors into messages and exit codes."""
    try:
        return fn()
    except OdincError as exc:
        _fail(exc)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(130) from None
    except (BrokenPipeError, typer.Exit):
        raise
    except Exception as exc:  # a bug in odinc: say so in one line, unless debugging
        if os.environ.get("ODINC_DEBUG"):
            raise
        typer.echo(
            f"odinc: internal error: {type(exc).__name__}: {exc} "
            "(set ODINC_DEBUG=1 for a traceback, and please report it)",
            err=True,
        )
        raise typer.Exit(1) from None


@app.command()
def check(missions: MissionsArg) -> None:
    """Validate missions (schema, presets, leg sequence) without writing anything."""

    def body():
        problems: list[str] = []
        for path in missions:
            try:
                loaded, compiled = _load_and_compile(path)
            except MissionError as exc:
                problems += [str(p) for p in exc.problems]
                continue
            plan, sched = compiled.plan, compiled.schedule
            typer.echo(
                f"{path}: ok: {loaded.name}: {len(plan.legs)} legs, plan {plan.duration_s:g} s, "
                f"schedule {sched.duration_s:g} s in {sched.t_s.size} knots"
            )
            for w in compiled.warnings:
                typer.echo(f"{path}: warning: {w}", err=True)
        if problems:
            for line in problems:
                typer.echo(line, err=True)
            raise typer.Exit(2)

    _run(body)


@app.command()
def schema() -> None:
    """Print the JSON Schema of the mission format."""
    from .mission import Mission

    typer.echo(json.dumps(Mission.model_json_schema(), indent=2))


@app.command()
def table(
    mission: MissionArg,
    format: Annotated[TableFormat, typer.Option("--format", "-f", help="Output format.")] = TableFormat.text,
) -> None:
    """Print the piecewise-constant schedule like the paper's Tables 2-5."""

    def body():
        from .output import num, paper_table, schedule_csv, to_json
        from .report import knots_json

        loaded, compiled = _load_and_compile(mission)
        sched = compiled.schedule
        if format is TableFormat.text:
            typer.echo(f"{loaded.name}: {sched.duration_s:g} s, {sched.t_s.size} knots "
                       f"({sched.mode} ramps of {sched.ramp_s:g} s)")
            typer.echo(paper_table(sched.t_s, sched.wrench, "Applied Thrust (6-dim.)", "N"), nl=False)
        elif format is TableFormat.csv:
            typer.echo(schedule_csv(sched.t_s, sched.wrench), nl=False)
        else:
            typer.echo(to_json({"mission": loaded.name, "duration_s": num(sched.duration_s),
                                "knots": knots_json(sched.t_s, sched.wrench)}), nl=False)

    _run(body)


@app.command("compile")
def compile_(
    missions: MissionsArg,
    out_dir: Annotated[Path, typer.Option("--out-dir", "-o", help="Directory for the outputs.")] = Path("build"),
    format: Annotated[ReportFormat, typer.Option("--format", "-f", help="Summary format.")] = ReportFormat.text,
    coverage_plot: CoveragePlotOpt = None,
) -> None:
    """Compile missions: write NAME.upload.csv and NAME.plan.json per mission."""

    def body():
        from .output import schedule_csv, to_json, write_atomically
        from .report import plan_json

        results, problems = [], []
        for path in missions:
            try:
                results.append(_load_and_compile(path))
            except MissionError as exc:
                problems += exc.problems
        # Case-insensitive: `Probe` and `probe` are one file on macOS and Windows.
        names = [loaded.name.casefold() for loaded, _ in results]
        for loaded, _ in results:
            if names.count(loaded.name.casefold()) > 1:
                problems.append(Problem(
                    ("name",), f"'{loaded.name}' names more than one mission of this command; "
                    "their outputs would overwrite each other").located(*loaded.source.locate(("name",))))
        if problems:
            raise MissionError(problems)
        files: dict[Path, str | bytes] = _coverage_plot_file(coverage_plot, results)
        summaries = []
        for loaded, compiled in results:
            sched = compiled.schedule
            files[out_dir / f"{loaded.name}.upload.csv"] = schedule_csv(sched.t_s, sched.wrench)
            files[out_dir / f"{loaded.name}.plan.json"] = to_json(plan_json(compiled, loaded.name, loaded.sha256))
            summaries.append({
                "mission": loaded.name,
                "file": str(loaded.source.file),
                "duration_s": sched.duration_s,
                "knots": int(sched.t_s.size),
                "plateaus": len(sched.plateaus),
                "outputs": [str(out_dir / f"{loaded.name}.{ext}") for ext in ("upload.csv", "plan.json")],
                "warnings": list(compiled.warnings),
                **_survey_summary(compiled),
            })
        inputs = {p.resolve() for p in missions}
        for loaded, _ in results:
            for path in files:
                if path.resolve() in inputs and path.name.startswith(loaded.name + "."):
                    problems.append(Problem(
                        ("name",), f"output {path} would overwrite a mission file of this command; "
                        "set another 'name:' or -o DIR").located(*loaded.source.locate(("name",))))
        if problems:
            raise MissionError(problems)
        try:
            write_atomically(files)
        except OSError as exc:
            typer.echo(f"{out_dir}: -o: cannot write the outputs there: {exc.strerror or exc}", err=True)
            raise typer.Exit(2) from None
        if format is ReportFormat.json:
            typer.echo(to_json({"missions": summaries}), nl=False)
        else:
            for s in summaries:
                typer.echo(f"{s['mission']}: {s['duration_s']:g} s, {s['knots']} knots, "
                           f"{s['plateaus']} plateaus -> {', '.join(s['outputs'])}")
                if "coverage" in s:
                    typer.echo(f"{s['mission']}: {_coverage_line(s)}")
                for w in s["warnings"]:
                    typer.echo(f"{s['mission']}: warning: {w}", err=True)

    _run(body)


# --- the bulb survey (issue #5): `odinc plan`, --coverage-plot --------------------------------
CoveragePlotOpt = Annotated[
    Optional[Path],
    typer.Option("--coverage-plot", help="Write a PNG of the bulb coloured by what the camera saw, "
                 "with the planned path (one mission with a 'bulb:').", show_default=False),
]


def _coverage_plot_file(plot: Optional[Path], results: list) -> dict:
    """``{plot: PNG bytes}`` for the one compiled mission, or {} without ``--coverage-plot``."""
    if plot is None:
        return {}
    if len(results) != 1:
        typer.echo(f"odinc: --coverage-plot: takes exactly one mission, got {len(results)}", err=True)
        raise typer.Exit(2)
    loaded, compiled = results[0]
    if compiled.survey is None:
        raise MissionError(Problem((), "--coverage-plot: the mission has no 'bulb:' section, so "
                                   "there is no coverage to plot").located(*loaded.source.locate(())))
    from .survey import coverage_plot_png

    return {plot: coverage_plot_png(compiled.survey, loaded.name)}


def _survey_summary(compiled) -> dict:
    """Coverage and clearance for the compile summary (empty without a bulb)."""
    if compiled.survey is None:
        return {}
    from .survey import survey_json

    return survey_json(compiled.survey, compiled.plan)


def _coverage_line(summary: dict) -> str:
    from .survey import coverage_line

    return coverage_line(summary)


@app.command("plan")
def plan_(
    mission: MissionArg,
    format: Annotated[ReportFormat, typer.Option("--format", "-f", help="Output format.")] = ReportFormat.text,
    coverage_plot: CoveragePlotOpt = None,
) -> None:
    """Show the expanded legs (start and end poses) and, with a bulb, coverage and clearance."""

    def body():
        from .output import to_json, write_atomically
        from .report import plan_view_json, plan_view_text
        from .survey import survey_summary_text

        loaded, compiled = _load_and_compile(mission)
        write_atomically(_coverage_plot_file(coverage_plot, [(loaded, compiled)]))
        view = plan_view_json(compiled, loaded.name)
        if format is ReportFormat.json:
            typer.echo(to_json(view), nl=False)
        else:
            summary = (survey_summary_text(compiled.survey, compiled.plan)
                       if compiled.survey is not None else None)
            typer.echo(plan_view_text(view, summary), nl=False)

    _run(body)


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except BrokenPipeError:  # `odinc table ... | head`
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        sys.exit(0)
