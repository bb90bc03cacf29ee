"""``odinc table``: the piecewise-constant schedule like the paper's Tables 2-5, or per thruster."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
from typing import Annotated

import typer

from odinc.cli.loading import load_and_compile
from odinc.cli.options import (
    ExecutorOpt,
    LostDofOpt,
    MethodOpt,
    MissionArg,
    PlotOpt,
    TableFormat,
    TableFormatOpt,
    WorkersOpt,
    parallel_options,
    png_path,
)
from odinc.cli.outputs import write_files
from odinc.cli.text import echo, schedule_note, wrote_line


def table(
    mission: MissionArg,
    format: TableFormatOpt = TableFormat.text,
    thrusters: Annotated[bool, typer.Option("--thrusters", help="Per thruster: the thrusts at the knots (N).")] = False,
    voltages: Annotated[bool, typer.Option("--voltages", help="Per thruster: the voltages at the knots (V).")] = False,
    method: MethodOpt = None,
    plot: PlotOpt = None,
    lost_dof: LostDofOpt = None,
    workers: WorkersOpt = 1,
    executor: ExecutorOpt = None,
) -> None:
    """Print the piecewise-constant schedule like the paper's Tables 2-5, or per thruster.

    --plot draws the 6-D schedule; with --thrusters or --voltages, each thruster's thrust
    and voltage at every sample against its range (failed thrusters marked, saturation
    shaded)."""
    from odinc.report.tables import paper_table, schedule_csv

    plot = png_path("--plot", plot, mission)
    workers, address = parallel_options(workers, executor)
    # The thrusters only for --thrusters/--voltages: the 6-D table shows nothing of them.
    loaded, compiled = load_and_compile(mission, coverage=False, method=method,
                                        allocate=thrusters or voltages, lost_dof=lost_dof,
                                        workers=workers, dask_address=address)
    sched = compiled.schedule
    if plot is not None:  # written first: a failed write prints no table
        write_files({plot: table_plot(compiled, loaded.name, thrusters or voltages)},
                    announce=False)
    wrote = [] if plot is None else [str(plot)]  # --format json lists it, csv says it on stderr
    if thrusters or voltages:
        _thruster_table(loaded, compiled, format, thrusters, voltages, wrote)
    elif format is TableFormat.text:
        echo(f"{loaded.name}: {sched.duration_s:g} s, {sched.t_s.size} knots "
                   f"({sched.mode} ramps of {sched.ramp_s:g} s{schedule_note(compiled)})")
        echo(paper_table(sched.t_s, sched.wrench, "Applied Thrust (6-dim.)", "N"), nl=False)
    elif format is TableFormat.csv:
        typer.echo(schedule_csv(sched.t_s, sched.wrench), nl=False)
    else:
        from odinc.report.json_output import to_json
        from odinc.report.numtext import num
        from odinc.report.plan_views import knots_json  # plan.json's writer: only for --format json

        typer.echo(to_json({"mission": loaded.name, "duration_s": num(sched.duration_s),
                            "knots": knots_json(sched.t_s, sched.wrench), **_wrote(wrote)}),
                   nl=False)
    if plot is not None and format is not TableFormat.json:  # after the table it draws
        echo(wrote_line(plot), err=format is TableFormat.csv)


def _wrote(paths: list[str]) -> dict:
    """The ``wrote`` key of a ``--format json`` document: the files the command wrote (the
    text output's ``wrote`` lines), when it wrote any."""
    return {"wrote": paths} if paths else {}


def _thruster_table(loaded, compiled, format, thrusts: bool, volts: bool,
                    wrote: list[str]) -> None:
    """``odinc table --thrusters/--voltages``: per-thruster values at the knots."""
    from odinc.report.json_output import to_json
    from odinc.report.numtext import num
    from odinc.report.plan_views import knots_json
    from odinc.report.tables import paper_table, thrusters_csv

    th, sched = compiled.thrusts, compiled.schedule
    knot = th.is_knot
    t = th.t_s[knot]
    thrust = th.thrust_n[:, knot] if thrusts else None
    volt = th.voltage_v[:, knot] if volts else None
    n = len(th.names)
    if format is TableFormat.text:
        echo(f"{loaded.name}: {sched.duration_s:g} s, {sched.t_s.size} knots "
                   f"({sched.mode} ramps of {sched.ramp_s:g} s{schedule_note(compiled)}); thrusters {', '.join(th.names)} "
                   f"({th.method} allocation)")
        blocks = [(thrust, f"Thrust ({n}-dim.)", "N"), (volt, f"Voltage ({n}-dim.)", "V")]
        echo("\n".join(paper_table(t, values, title, unit)
                              for values, title, unit in blocks if values is not None), nl=False)
    elif format is TableFormat.csv:
        typer.echo(thrusters_csv(th.names, t, knot[knot], thrust, volt), nl=False)
    else:
        knots = knots_json(t, th.wrench[:, knot])
        for k, entry in enumerate(knots):
            if thrust is not None:
                entry["thrust_n"] = [num(v) for v in thrust[:, k]]
            if volt is not None:
                entry["voltage_v"] = [num(v) for v in volt[:, k]]
        typer.echo(to_json({"mission": loaded.name, "duration_s": num(sched.duration_s),
                            "thrusters": list(th.names), "knots": knots, **_wrote(wrote)}),
                   nl=False)
    saturated = th.saturated[knot]
    if saturated.any():
        times = ", ".join(f"{x:g}" for x in t[saturated])
        echo(f"{loaded.name}: warning: thrusters saturate at the knots t = {times} s "
                   "(odinc compile refuses it without --allow-saturation)", err=True)



def table_plot(compiled, name: str, per_thruster: bool) -> bytes:
    """The PNG of ``odinc table --plot`` (with ``per_thruster``: ``--thrusters``)."""
    import numpy as np

    from odinc.report.plots import figure_png, schedule_plot_figure, thrusters_plot_figure

    sched = compiled.schedule
    if not per_thruster:
        return figure_png(schedule_plot_figure(sched.t_s, sched.wrench, name,
                                               f", {compiled.method}"))
    th, layout = compiled.thrusts, compiled.layout
    thrust_range = np.array([[c.thrust_min_n, c.thrust_max_n] for c in layout.curves])
    voltage_range = np.array([[c.voltage_min_v, c.voltage_max_v] for c in layout.curves])
    return figure_png(thrusters_plot_figure(th.names, th.t_s, th.thrust_n, th.voltage_v,
                                            thrust_range, voltage_range, layout.failed, name))
