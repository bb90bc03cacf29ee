"""``odinc check``: validate missions without writing anything."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import typer

from odinc.cli.loading import load_and_compile
from odinc.cli.options import (
    AllowDeviationOpt,
    AllowSaturationOpt,
    ExecutorOpt,
    LostDofOpt,
    MethodOpt,
    MissionsArg,
    ReportFormat,
    ReportFormatOpt,
    WorkersOpt,
    parallel_options,
)
from odinc.cli.refusals import (
    deviation_warnings,
    infeasible_lines,
    refused_lines,
    saturation_warnings,
)
from odinc.cli.text import echo, echo_errors, plural, schedule_note
from odinc.errors import InfeasibleError, MissionError, printable


def check(missions: MissionsArg, allow_saturation: AllowSaturationOpt = False,
          method: MethodOpt = None, format: ReportFormatOpt = ReportFormat.text,
          lost_dof: LostDofOpt = None, allow_deviation: AllowDeviationOpt = False,
          workers: WorkersOpt = 1, executor: ExecutorOpt = None) -> None:
    """Validate missions (schema, presets, leg sequence, thrusters) without writing anything.

    Exit 2 if any is invalid, else 1 if any cannot be flown (lost degrees of freedom,
    saturation unless --allow-saturation, a shooting fit straying further from the path
    than discretise.max_path_deviation_m unless --allow-deviation), else 0. With --format json, stdout is one JSON
    document: "missions", one entry per file with its "status" and "problems";
    stderr keeps the error lines."""
    problems: list[str] = []
    infeasible: list[str] = []
    entries: list[dict] = []
    text = format is ReportFormat.text
    workers, address = parallel_options(workers, executor)
    for path in missions:
        shown = printable(str(path))  # the head of its lines: one line whatever the name holds
        motions = _motions(path, lost_dof)
        try:
            # Only the thrust summary: a one-day leg's per-sample arrays take over 300 MB (#12).
            loaded, compiled = load_and_compile(path, coverage=False, method=method, samples=False,
                                                lost_dof=lost_dof, workers=workers,
                                                dask_address=address)
        except MissionError as exc:
            problems += [str(p) for p in exc.problems]
            entries.append({"file": str(path), "status": "invalid",
                            "problems": [str(p) for p in exc.problems]})
            continue
        except InfeasibleError as exc:
            infeasible += infeasible_lines(exc)
            entries.append({"file": str(path), "status": "cannot be flown",
                            **({"mission": exc.mission} if exc.mission else {}),
                            "problems": infeasible_lines(exc), **_motions_json(motions)})
            if text and motions is not None:
                echo(f"{shown}: cannot be flown" + (f": {exc.mission}" if exc.mission else ""),
                     status=True)
                _echo_motions(motions)
            continue
        plan, sched = compiled.plan, compiled.schedule
        refused = refused_lines([(loaded, compiled)], allow_saturation, allow_deviation,
                                check=True)
        infeasible += refused
        status = "cannot be flown" if refused else "ok"
        if text:
            # The file and its verdict first (one grep-able line), the facts indented below:
            # every line fits 100 columns.
            echo(f"{shown}: {status}: {loaded.name}", status=True)
            echo(f"  {plural(len(plan.legs), 'leg')}, plan {plan.duration_s:g} s, "
                       f"schedule {sched.duration_s:g} s in {plural(sched.t_s.size, 'knot')}")
            note = schedule_note(compiled).removeprefix("; ")
            if note:
                echo(f"  {note}")
        entries.append(_check_json(path, loaded, compiled, status, refused, allow_saturation,
                                   allow_deviation))
        entries[-1].update(_motions_json(motions))
        _check_thrusters(path, compiled, allow_saturation, text)
        if text and motions is not None:
            _echo_motions(motions)
        if compiled.replan is not None:  # lost_dof: replan (issue #27)
            from odinc.compiler.failures.replan import replan_json, replan_view_lines

            entries[-1]["replanned"] = replan_json(compiled.replan)
            if text:
                for line in replan_view_lines(entries[-1]["replanned"]):
                    echo(f"  {line}")
        for w in compiled.warnings + tuple(deviation_warnings(compiled) if allow_deviation else ()):
            echo(f"{shown}: warning: {w}", err=True)
    if not text:
        from odinc.report.json_output import to_json

        typer.echo(to_json({"missions": entries}), nl=False)
    echo_errors(problems + infeasible)
    if problems or infeasible:
        raise typer.Exit(2 if problems else 1)


def _check_json(path, loaded, compiled, status: str, refused: list[str], allow_saturation: bool,
                allow_deviation: bool) -> dict:
    """One mission of ``odinc check --format json``: its warnings are those stderr shows."""
    from odinc.compiler.auto.duration import chosen_durations_json
    from odinc.report.numtext import num
    from odinc.report.plan_views import layout_line

    plan, sched = compiled.plan, compiled.schedule
    entry = {"file": str(path), "status": status, "mission": loaded.name,
             "mission_sha256": loaded.sha256, "legs": len(plan.legs),
             "plan_duration_s": num(plan.duration_s), "duration_s": num(sched.duration_s),
             "knots": int(sched.t_s.size), "method": compiled.method,
             "thrusters": layout_line(compiled),
             "auto_durations": chosen_durations_json(compiled.auto_durations),
             "warnings": list(compiled.warnings)
             + (saturation_warnings(compiled) if allow_saturation else [])
             + (deviation_warnings(compiled) if allow_deviation else []),
             "problems": refused}
    if compiled.shooting is not None:
        r = compiled.shooting
        entry["shooting"] = {"position_error_m": num(float(r.position_error_m.max())),
                             "attitude_error_deg": num(float(r.attitude_error_deg.max()))}
    return entry


def _check_thrusters(path, compiled, allow_saturation: bool, text: bool = True) -> None:
    """``odinc check``: the layout line and the auto durations on stdout; with
    --allow-saturation, a warning for saturation (else the caller refuses it)."""
    from odinc.compiler.auto.duration import chosen_duration_line, chosen_durations_json
    from odinc.report.plan_views import layout_line

    if text:
        echo(f"  thrusters: {layout_line(compiled)}")
        for entry in chosen_durations_json(compiled.auto_durations):
            echo(f"  {chosen_duration_line(entry)}")
    if allow_saturation:
        for w in saturation_warnings(compiled):
            echo(f"{printable(str(path))}: warning: {w}", err=True)



def _motions(path, lost_dof=None):
    """The motions analysis of a mission with failed thrusters (issue #27), or None (none
    failed, or a mission that does not load or plan: its error comes from the compile)."""
    from odinc.compiler.pipeline import mission_motions
    from odinc.errors import OdincError
    from odinc.mission.load import load_mission

    try:
        mission = load_mission(path).mission
        return mission_motions(mission if lost_dof is None else mission.with_lost_dof(lost_dof.value))
    except OdincError:
        return None


def _motions_json(motions) -> dict:
    from odinc.compiler.failures.capability import report_json

    return {} if motions is None else {"motions": report_json(motions)}


def _echo_motions(motions) -> None:
    from odinc.compiler.failures.capability import report_lines

    for line in report_lines(motions):
        echo(f"  {line}")
