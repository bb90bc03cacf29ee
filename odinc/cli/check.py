"""``odinc check``: validate missions without writing anything."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import typer

from odinc.cli.missions import (
    infeasible_lines,
    load_and_compile,
    saturation_lines,
    saturation_warnings,
    schedule_note,
)
from odinc.cli.options import AllowSaturationOpt, MethodOpt, MissionsArg
from odinc.errors import InfeasibleError, MissionError


def check(missions: MissionsArg, allow_saturation: AllowSaturationOpt = False,
          method: MethodOpt = None) -> None:
    """Validate missions (schema, presets, leg sequence, thrusters) without writing anything.

    Exit 2 if any is invalid, else 1 if any cannot be flown (lost degrees of freedom,
    saturation unless --allow-saturation), else 0."""
    problems: list[str] = []
    infeasible: list[str] = []
    for path in missions:
        try:
            loaded, compiled = load_and_compile(path, coverage=False, method=method)
        except MissionError as exc:
            problems += [str(p) for p in exc.problems]
            continue
        except InfeasibleError as exc:
            infeasible += infeasible_lines(exc)
            continue
        plan, sched = compiled.plan, compiled.schedule
        refused = [] if allow_saturation else saturation_lines(loaded, compiled)
        infeasible += refused
        typer.echo(
            f"{path}: {'cannot be flown' if refused else 'ok'}: {loaded.name}: "
            f"{len(plan.legs)} legs, plan {plan.duration_s:g} s, "
            f"schedule {sched.duration_s:g} s in {sched.t_s.size} knots{schedule_note(compiled)}"
        )
        _check_thrusters(path, compiled, allow_saturation)
        for w in compiled.warnings:
            typer.echo(f"{path}: warning: {w}", err=True)
    for line in problems + infeasible:
        typer.echo(line, err=True)
    if problems or infeasible:
        raise typer.Exit(2 if problems else 1)


def _check_thrusters(path, compiled, allow_saturation: bool) -> None:
    """``odinc check``: the layout line and the auto durations on stdout; with
    --allow-saturation, a warning for saturation (else the caller refuses it)."""
    from odinc.compiler.auto_duration import chosen_duration_line, chosen_durations_json
    from odinc.report.plan import layout_line

    typer.echo(f"{path}: thrusters: {layout_line(compiled)}")
    for entry in chosen_durations_json(compiled.auto_durations):
        typer.echo(f"{path}: {chosen_duration_line(entry)}")
    if allow_saturation:
        for w in saturation_warnings(compiled):
            typer.echo(f"{path}: warning: {w}", err=True)

