"""``odinc plan``: the expanded legs and, with a bulb, coverage and clearance; the planned
path in 3-D with ``--plot``."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
from pathlib import Path
from typing import Annotated

import typer

from odinc.cli.loading import load_and_compile
from odinc.cli.options import (
    CoveragePlotOpt,
    ExecutorOpt,
    LostDofOpt,
    MethodOpt,
    MissionArg,
    PlotOpt,
    ReportFormat,
    ReportFormatOpt,
    WorkersOpt,
    parallel_options,
    png_path,
)
from odinc.cli.outputs import coverage_plot_file, coverage_plot_needs_a_bulb, write_files
from odinc.cli.text import echo, wrote_line


def plan(
    mission: MissionArg,
    format: ReportFormatOpt = ReportFormat.text,
    coverage_plot: CoveragePlotOpt = None,
    plot: PlotOpt = None,
    method: MethodOpt = None,
    lost_dof: LostDofOpt = None,
    fit: Annotated[bool, typer.Option(
        "--fit", help="Run the shooting fit and show its figures (leg ends, knots); without "
        "it, plan previews the Eq. 18 schedule, which compile, table and simulate fit.")] = False,
    workers: WorkersOpt = 1,
    executor: ExecutorOpt = None,
) -> None:
    """Show the expanded legs (start and end poses) and, with a bulb, coverage and clearance.

    A preview: with method shooting, the schedule is not fitted (one line says so; --fit
    fits it). --plot draws the planned path in 3-D with the vehicle's attitude every 5 s,
    the free surface and, with a bulb, the bulb and the hull plane."""
    from odinc.report.json_output import to_json
    from odinc.report.plan_views import plan_view_json, plan_view_text
    from odinc.report.survey import survey_summary_text

    plot = png_path("--plot", plot, mission)
    workers, address = parallel_options(workers, executor)
    coverage_plot = png_path("--coverage-plot", coverage_plot, mission)  # before any work
    if plot is not None and coverage_plot is not None and _same_file(plot, coverage_plot):
        from odinc.cli.usage import OptionError

        raise OptionError("--coverage-plot", f"{coverage_plot} is also given to --plot")
    loaded, compiled = load_and_compile(
        mission, method=method, lost_dof=lost_dof, fit=fit, workers=workers,
        dask_address=address,
        before=lambda loaded: coverage_plot_needs_a_bulb(coverage_plot, loaded))
    declared = method.value if method is not None else loaded.mission.discretise.method
    unfitted = declared == "shooting" and not fit
    try:  # its directory cannot be: refused before drawing
        files = coverage_plot_file(coverage_plot, [(loaded, compiled)])
    except OSError as exc:
        echo(f"{exc.filename or coverage_plot}: --coverage-plot: cannot write the plot "
                   f"there: {exc.strerror or exc}", err=True)
        raise typer.Exit(2) from None
    if plot is not None:
        files[plot] = plan_plot(compiled, loaded.name)
    view = plan_view_json(compiled, loaded.name)
    notes = [PREVIEW_NOTE]
    if unfitted:  # "method" stays that of the schedule shown (impulse: Eq. 18)
        from odinc.compiler.pipeline import plan_depends_on_fit

        asked = loaded.mission.with_discretise(method=declared)  # as compiled, `auto` kept
        if lost_dof is not None:
            asked = asked.with_lost_dof(lost_dof.value)
        if plan_depends_on_fit(asked):
            notes.append(PREVIEW_AUTO_NOTE)
        view["fitted"] = False
        view["note"] = " ".join(notes)
    text = format is ReportFormat.text
    write_files(files, announce=False,  # before the view: a failed write prints no table
                options={str(coverage_plot): "--coverage-plot"})
    if not text:
        if files:  # the text output's `wrote` lines
            view["wrote"] = [str(path) for path in files]
        typer.echo(to_json(view), nl=False)
        return
    summary = (survey_summary_text(compiled.survey, compiled.plan)
               if compiled.survey is not None else None)
    body = plan_view_text(view, summary)
    if unfitted:
        head, rest = body.split("\n", 1)
        body = "\n".join([head, *notes, rest])
    echo(body, nl=False)
    for path in files:
        echo(wrote_line(path))


#: ``odinc plan``'s line for a shooting mission previewed without the fit (issue #23).
PREVIEW_NOTE = ("not fitted: the Eq. 18 schedule is shown; compile, table and simulate fit it "
                "(plan --fit fits it here)")
#: The preview's second line where the plan itself depends on the fit
#: (:func:`odinc.compiler.pipeline.plan_depends_on_fit`).
PREVIEW_AUTO_NOTE = ("the auto durations are those of the Eq. 18 plateaus: the fit lengthens "
                     "a leg whose fitted plateaus leave the thrusters' margin (plan --fit)")


def _same_file(a: Path, b: Path) -> bool:
    """Whether two output paths name one file, however spelled (a path that cannot be
    resolved, through a symlink loop, by its absolute spelling: ``atomic.resolved``)."""
    from odinc.report.atomic import resolved

    return resolved(a) == resolved(b)


def plan_plot(compiled, name: str) -> bytes:
    """The PNG of ``odinc plan --plot``."""
    from odinc.compiler.survey.clearance import sample_poses
    from odinc.report.plots import plan_plot_png

    t, rotation, position, _ = sample_poses(compiled.plan)
    bulb = compiled.survey.setup.bulb if compiled.survey is not None else None
    return plan_plot_png(t, rotation, position, name, bulb)
