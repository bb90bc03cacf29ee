"""``odinc plan``: the expanded legs and, with a bulb, coverage and clearance."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import typer

from odinc.cli.missions import coverage_plot_file, echo, load_and_compile
from odinc.cli.options import CoveragePlotOpt, MethodOpt, MissionArg, ReportFormat, ReportFormatOpt


def plan(
    mission: MissionArg,
    format: ReportFormatOpt = ReportFormat.text,
    coverage_plot: CoveragePlotOpt = None,
    method: MethodOpt = None,
) -> None:
    """Show the expanded legs (start and end poses) and, with a bulb, coverage and clearance."""
    from odinc.report.files import to_json, write_atomically
    from odinc.report.plan import plan_view_json, plan_view_text
    from odinc.report.survey import survey_summary_text

    loaded, compiled = load_and_compile(mission, method=method)
    write_atomically(coverage_plot_file(coverage_plot, [(loaded, compiled)]))
    view = plan_view_json(compiled, loaded.name)
    if format is ReportFormat.json:
        typer.echo(to_json(view), nl=False)
    else:
        summary = (survey_summary_text(compiled.survey, compiled.plan)
                   if compiled.survey is not None else None)
        echo(plan_view_text(view, summary), nl=False)

