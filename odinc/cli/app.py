"""The ``odinc`` command line (spec Section 6). Parses, calls the pipeline, prints.

Exit codes: 0 success; 1 a valid mission that cannot be flown as asked; 2 invalid input
(unreadable or malformed file, schema violation, bad option). Errors go to stderr as
``FILE:LINE:COL: FIELD.PATH: message``, one line per problem, never a traceback.
"""

# No ``from __future__ import annotations`` here: Typer reads the commands' annotations on
# every run, and string annotations would make it evaluate every option of every command
# (about 6 ms per run). Hence the shared aliases below come before the commands.
import contextlib
import enum
import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from odinc import __version__
from odinc.errors import InfeasibleError, MissionError, OdincError, Problem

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
# --coverage-plot on plan and compile (issue #5, the bulb survey)
CoveragePlotOpt = Annotated[
    Path | None,
    typer.Option("--coverage-plot", help="Write a PNG of the bulb coloured by what the camera saw, "
                 "with the planned path (one mission with a 'bulb:').", show_default=False),
]
# --allow-saturation on check and compile (issue #3, thrusters and voltages)
AllowSaturationOpt = Annotated[
    bool,
    typer.Option("--allow-saturation", help="Write the outputs (or pass the check) although "
                 "thrusters saturate; the saturated samples are marked in plan.json."),
]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"odinc {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(
    version: Annotated[
        bool | None,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit."),
    ] = None,
) -> None:
    """odinc: compile, tabulate and check ODIN missions."""


def _fail(exc: OdincError) -> None:
    for line in str(exc).splitlines():
        typer.echo(line, err=True)
    if isinstance(exc, InfeasibleError):
        for line in exc.details:
            typer.echo(str(line), err=True)
    raise typer.Exit(exc.exit_code)


def _load_and_compile(path: Path, *, coverage: bool = True):
    """Load, validate and compile one mission; errors come back located in the file."""
    from odinc.spec.schema import load_mission
    from odinc.compiler.pipeline import compile_mission

    loaded = load_mission(path)
    try:
        compiled = compile_mission(loaded.mission, coverage=coverage)
    except MissionError as exc:
        raise exc.located(loaded.source.locate) from None
    except InfeasibleError as exc:  # rank lost, or no `auto` duration fits (issue #3)
        raise exc.located(str(loaded.source.file), loaded.source.locate) from None
    return loaded, compiled


#: Exit code of a bug in odinc itself (an extension of spec Section 6, whose 1 and 2 are
#: about the mission): never 1, which would read as "this mission cannot be flown".
INTERNAL_ERROR_EXIT = 3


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
        raise typer.Exit(INTERNAL_ERROR_EXIT) from None


@app.command()
def check(missions: MissionsArg, allow_saturation: AllowSaturationOpt = False) -> None:
    """Validate missions (schema, presets, leg sequence, thrusters) without writing anything.

    Exit 2 if any is invalid, else 1 if any cannot be flown (lost degrees of freedom,
    saturation unless --allow-saturation), else 0."""

    def body():
        problems: list[str] = []
        infeasible: list[str] = []
        for path in missions:
            try:
                loaded, compiled = _load_and_compile(path, coverage=False)
            except MissionError as exc:
                problems += [str(p) for p in exc.problems]
                continue
            except InfeasibleError as exc:
                infeasible += _infeasible_lines(exc)
                continue
            plan, sched = compiled.plan, compiled.schedule
            refused = [] if allow_saturation else _saturation_lines(loaded, compiled)
            infeasible += refused
            typer.echo(
                f"{path}: {'cannot be flown' if refused else 'ok'}: {loaded.name}: "
                f"{len(plan.legs)} legs, plan {plan.duration_s:g} s, "
                f"schedule {sched.duration_s:g} s in {sched.t_s.size} knots"
            )
            _check_thrusters(path, compiled, allow_saturation)
            for w in compiled.warnings:
                typer.echo(f"{path}: warning: {w}", err=True)
        for line in problems + infeasible:
            typer.echo(line, err=True)
        if problems or infeasible:
            raise typer.Exit(2 if problems else 1)

    _run(body)


@app.command()
def schema() -> None:
    """Print the JSON Schema of the mission format."""
    import json

    from odinc.spec.schema import Mission

    typer.echo(json.dumps(Mission.model_json_schema(), indent=2))


@app.command()
def table(
    mission: MissionArg,
    format: Annotated[TableFormat, typer.Option("--format", "-f", help="Output format.")] = TableFormat.text,
    thrusters: Annotated[bool, typer.Option("--thrusters", help="Per thruster: the thrusts at the knots (N).")] = False,
    voltages: Annotated[bool, typer.Option("--voltages", help="Per thruster: the voltages at the knots (V).")] = False,
) -> None:
    """Print the piecewise-constant schedule like the paper's Tables 2-5, or per thruster."""

    def body():
        from odinc.report.files import num, to_json
        from odinc.report.tables import paper_table, schedule_csv
        from odinc.report.plan import knots_json

        loaded, compiled = _load_and_compile(mission, coverage=False)
        sched = compiled.schedule
        if thrusters or voltages:
            _thruster_table(loaded, compiled, format, thrusters, voltages)
        elif format is TableFormat.text:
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
    allow_saturation: AllowSaturationOpt = False,
) -> None:
    """Compile missions: write NAME.upload.csv, NAME.thrusters.csv and NAME.plan.json per mission."""

    def body():
        from odinc.report.files import to_json, write_atomically
        from odinc.report.tables import schedule_csv
        from odinc.report.plan import plan_json

        results, problems, infeasible = [], [], []
        for path in missions:
            try:
                results.append(_load_and_compile(path))
            except MissionError as exc:
                problems += exc.problems
            except InfeasibleError as exc:
                infeasible += _infeasible_lines(exc)
        # Case-insensitive: `Probe` and `probe` are one file on macOS and Windows.
        names = [loaded.name.casefold() for loaded, _ in results]
        for loaded, _ in results:
            if names.count(loaded.name.casefold()) > 1:
                problems.append(Problem(
                    ("name",), f"'{loaded.name}' names more than one mission of this command; "
                    "their outputs would overwrite each other").located(*loaded.source.locate(("name",))))
        if problems:
            for line in infeasible:  # said too; the invalid input decides the exit code (2)
                typer.echo(line, err=True)
            raise MissionError(problems)
        if not allow_saturation:
            infeasible += [line for loaded, compiled in results
                           for line in _saturation_lines(loaded, compiled)]
        if infeasible:  # nothing is written: every mission of the command or none
            for line in infeasible:
                typer.echo(line, err=True)
            raise typer.Exit(1)
        files: dict[Path, str | bytes] = _coverage_plot_file(coverage_plot, results)
        summaries = []
        for loaded, compiled in results:
            sched = compiled.schedule
            files[out_dir / f"{loaded.name}.upload.csv"] = schedule_csv(sched.t_s, sched.wrench)
            files[out_dir / f"{loaded.name}.thrusters.csv"] = _thrusters_csv(compiled)
            files[out_dir / f"{loaded.name}.plan.json"] = to_json(plan_json(compiled, loaded.name, loaded.sha256))
            summaries.append({
                "mission": loaded.name,
                "file": str(loaded.source.file),
                "duration_s": sched.duration_s,
                "knots": int(sched.t_s.size),
                "plateaus": len(sched.plateaus),
                "outputs": [str(out_dir / f"{loaded.name}.{ext}")
                            for ext in ("upload.csv", "thrusters.csv", "plan.json")],
                "warnings": list(compiled.warnings) + _saturation_warnings(compiled),
                **_survey_summary(compiled),
                **_thruster_summary(compiled),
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
                for line in _thruster_summary_lines(s):
                    typer.echo(f"{s['mission']}: {line}")
                for w in s["warnings"]:
                    typer.echo(f"{s['mission']}: warning: {w}", err=True)

    _run(body)


# --- the bulb survey (issue #5): `odinc plan`, --coverage-plot --------------------------------
def _coverage_plot_file(plot: Path | None, results: list) -> dict:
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
    from odinc.report.plots import coverage_plot_png

    return {plot: coverage_plot_png(compiled.survey, loaded.name)}


def _survey_summary(compiled) -> dict:
    """Coverage and clearance for the compile summary (empty without a bulb)."""
    if compiled.survey is None:
        return {}
    from odinc.report.survey import survey_json

    return survey_json(compiled.survey, compiled.plan)


def _coverage_line(summary: dict) -> str:
    from odinc.report.survey import coverage_line

    return coverage_line(summary)


@app.command("plan")
def plan_(
    mission: MissionArg,
    format: Annotated[ReportFormat, typer.Option("--format", "-f", help="Output format.")] = ReportFormat.text,
    coverage_plot: CoveragePlotOpt = None,
) -> None:
    """Show the expanded legs (start and end poses) and, with a bulb, coverage and clearance."""

    def body():
        from odinc.report.files import to_json, write_atomically
        from odinc.report.plan import plan_view_json, plan_view_text
        from odinc.report.survey import survey_summary_text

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


# --- the simulator (issue #4): `odinc simulate` ---------------------------------------------
class ControlKind(str, enum.Enum):
    continuous = "continuous"
    pwc = "pwc"
    thrusters = "thrusters"


class _OptionError(Exception):
    """A bad option value: printed as ``odinc: --option: message``, exit code 2."""

    def __init__(self, option: str, message: str):
        super().__init__(f"{option}: {message}")


def _numbers(text: str, option: str, counts: tuple[int, ...], what: str) -> list[float]:
    """Strictly parse ``"a,b,c"`` into finite floats; the count must be one of ``counts``."""
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = None
    if values is None or len(values) not in counts or not all(map(_finite, values)):
        n = " or ".join(str(c) for c in counts)
        raise _OptionError(option, f"expected {n} finite number{'s' if counts != (1,) else ''} "
                           f"{what} separated by commas, got {text!r}")
    return values


def _finite(x: float) -> bool:
    import math

    return math.isfinite(x)


def _check_range(option: str, value: float, lo: float, hi: float, unit: str = "", *, lo_open=False) -> float:
    ok = _finite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise _OptionError(option, f"expected a finite value in {bracket}{lo:g}, {hi:g}]{unit}, got {value:g}")
    return value


def _simulation_options(drag_scale, added_mass_scale, yaw_offset_deg, current_m_s, yaw_pd):
    from odinc.sim.flight import MAX_CURRENT_M_S, MAX_GAIN, MAX_SCALE, Perturbation

    drag = _numbers(drag_scale, "--drag-scale", (1, 6), "(factors on D1..D6)")
    added = _numbers(added_mass_scale, "--added-mass-scale", (1, 6), "(factors on Mf_u,v,w and Jf_p,q,r)")
    for option, values in (("--drag-scale", drag), ("--added-mass-scale", added)):
        for v in values:
            _check_range(option, v, 0.0, MAX_SCALE)
    _check_range("--yaw-offset-deg", yaw_offset_deg, -180.0, 180.0, " deg")
    current = [0.0, 0.0, 0.0]
    if current_m_s is not None:
        current = _numbers(current_m_s, "--current-m-s", (3,), "X,Y,Z (m/s, earth frame, z down)")
        for v in current:
            _check_range("--current-m-s", v, -MAX_CURRENT_M_S, MAX_CURRENT_M_S, " m/s per component")
    gains = None
    if yaw_pd is not None:
        gains = _numbers(yaw_pd, "--yaw-pd", (2,), "KP,KD (N m/rad, N m s/rad)")
        for v in gains:
            _check_range("--yaw-pd", v, 0.0, MAX_GAIN)
    import math

    return Perturbation(
        drag_scale=drag[0] if len(drag) == 1 else drag,
        added_mass_scale=added[0] if len(added) == 1 else added,
        yaw_offset_rad=math.radians(yaw_offset_deg),
        current_earth_m_s=current,
        yaw_pd=None if gains is None else tuple(gains),
    )


def _progress_bar(label: str):
    """A one-line progress bar on stderr when it is a terminal, else None."""
    if not sys.stderr.isatty():
        return None
    shown = [-1]

    def update(fraction: float) -> None:
        pct = int(100 * min(max(fraction, 0.0), 1.0))
        if pct != shown[0]:
            shown[0] = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r{label} [{bar:<25}] {pct:3d} %")
            sys.stderr.flush()

    return update


def _clear_progress(label: str) -> None:
    if sys.stderr.isatty():
        sys.stderr.write("\r" + " " * (len(label) + 34) + "\r")
        sys.stderr.flush()


_MC_HELP = (
    "Fly N randomly perturbed vehicles (one vectorised batch) and report the 5/50/95 % "
    "percentiles of the final (and maximum) position and attitude errors. Per run, "
    "independently: each drag coefficient x lognormal (median --drag-scale, sd of the log "
    "--mc-drag-sd); each added mass and inertia x normal (mean --added-mass-scale, sd "
    "--mc-added-mass-sd, clipped at 0); initial yaw offset normal (mean --yaw-offset-deg, sd "
    "--mc-yaw-sd-deg); current x and y each normal (mean --current-m-s, sd --mc-current-sd-m-s), "
    "z as given. The summary's planned/simulated final pose is the nominal run's."
)


@app.command("simulate")
def simulate_(
    mission: MissionArg,
    control: Annotated[ControlKind, typer.Option(
        "--control", "-c", help="continuous: the Eq. 15 control over the plan; pwc: the upload "
        "schedule (knots, linear in between); thrusters: the voltage rows of NAME.thrusters.csv "
        "through each thruster's curve (saturation and failed thrusters included), T zeta.")] = ControlKind.pwc,
    format: Annotated[ReportFormat, typer.Option("--format", "-f", help="Output format.")] = ReportFormat.text,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Write a PNG in the layout of the paper's Figs. 9-11 (with --monte-carlo: "
        "the 5-95 % envelope).", show_default=False)] = None,
    plot_controls: Annotated[str | None, typer.Option(
        "--plot-controls", help="Control components for the plot's first column, e.g. X,Z,M "
        "(default: the three with the largest peak).", show_default=False)] = None,
    csv_file: Annotated[Path | None, typer.Option(
        "--csv", help="Write the planned and simulated time series (10 Hz, knots, leg ends) "
        "and the applied control.", show_default=False)] = None,
    tolerance_m: Annotated[float | None, typer.Option(
        "--tolerance-m", help="Exit 1 when the final position error exceeds this (with "
        "--monte-carlo: its 95th percentile).", show_default=False)] = None,
    tolerance_deg: Annotated[float | None, typer.Option(
        "--tolerance-deg", help="Exit 1 when the final attitude error exceeds this (with "
        "--monte-carlo: its 95th percentile).", show_default=False)] = None,
    drag_scale: Annotated[str, typer.Option(
        "--drag-scale", help="Factor on the drag of the flown vehicle: one, or six for D1..D6.")] = "1",
    added_mass_scale: Annotated[str, typer.Option(
        "--added-mass-scale", help="Factor on the added masses and inertias: one, or six "
        "(Mf_u,v,w, Jf_p,q,r).")] = "1",
    yaw_offset_deg: Annotated[float, typer.Option(
        "--yaw-offset-deg", help="Initial yaw error of the flown vehicle, degrees.")] = 0.0,
    current_m_s: Annotated[str | None, typer.Option(
        "--current-m-s", help="Constant current X,Y,Z in m/s, earth frame (z down); drag acts on "
        "the velocity relative to the water.", show_default=False)] = None,
    yaw_pd: Annotated[str | None, typer.Option(
        "--yaw-pd", help="ODIN's yaw PD loop KP,KD (N m/rad, N m s/rad), holding the initial yaw.",
        show_default=False)] = None,
    monte_carlo: Annotated[int | None, typer.Option(
        "--monte-carlo", help=_MC_HELP, show_default=False)] = None,
    seed: Annotated[int | None, typer.Option(
        "--seed", help="Seed of the Monte-Carlo draws (default: a fresh one, printed).",
        show_default=False)] = None,
    mc_drag_sd: Annotated[float, typer.Option("--mc-drag-sd", help="Sd of the log of each drag factor.")] = 0.2,
    mc_added_mass_sd: Annotated[float, typer.Option(
        "--mc-added-mass-sd", help="Sd of each added-mass factor.")] = 0.1,
    mc_yaw_sd_deg: Annotated[float, typer.Option("--mc-yaw-sd-deg", help="Sd of the initial yaw, deg.")] = 3.0,
    mc_current_sd_m_s: Annotated[float, typer.Option(
        "--mc-current-sd-m-s", help="Sd of each horizontal current component, m/s.")] = 0.05,
    mc_csv: Annotated[Path | None, typer.Option(
        "--mc-csv", help="Write one row per Monte-Carlo run: its draws and errors.", show_default=False)] = None,
    workers: Annotated[int, typer.Option(
        "--workers", help="Processes for the Monte-Carlo batch.")] = 1,
) -> None:
    """Fly the mission in a 6-DOF simulation of the one model and compare with the plan."""

    def body():
        import math

        try:
            perturbation = _simulation_options(drag_scale, added_mass_scale, yaw_offset_deg,
                                               current_m_s, yaw_pd)
            chosen = None
            if plot_controls is not None:
                from odinc.report.flight import parse_control_names

                try:
                    chosen = parse_control_names(plot_controls)
                except ValueError as exc:
                    raise _OptionError("--plot-controls", str(exc)) from None
                if plot is None:
                    raise _OptionError("--plot-controls", "only with --plot")
            for option, value, unit in (("--tolerance-m", tolerance_m, " m"),
                                        ("--tolerance-deg", tolerance_deg, " deg")):
                if value is not None:
                    _check_range(option, value, 0.0, 1e6, unit)
            mc_options = {"--seed": seed, "--mc-csv": mc_csv, "--workers": workers if workers != 1 else None}
            mc_spreads = {"--mc-drag-sd": (mc_drag_sd, 0.2, 2.0), "--mc-added-mass-sd": (mc_added_mass_sd, 0.1, 1.0),
                          "--mc-yaw-sd-deg": (mc_yaw_sd_deg, 3.0, 90.0),
                          "--mc-current-sd-m-s": (mc_current_sd_m_s, 0.05, 1.0)}
            spread = None
            if monte_carlo is None:
                for option, value in mc_options.items():
                    if value is not None:
                        raise _OptionError(option, "only with --monte-carlo N")
                for option, (value, default, _) in mc_spreads.items():
                    if value != default:
                        raise _OptionError(option, "only with --monte-carlo N")
            else:
                from odinc.sim.flight import MAX_MONTE_CARLO_RUNS, MonteCarloSpread

                if not 1 <= monte_carlo <= MAX_MONTE_CARLO_RUNS:
                    raise _OptionError("--monte-carlo", f"expected a number of runs in [1, "
                                       f"{MAX_MONTE_CARLO_RUNS}], got {monte_carlo}")
                if seed is not None and not 0 <= seed < 2**63:
                    raise _OptionError("--seed", f"expected a whole number in [0, 2**63), got {seed}")
                if not 1 <= workers <= 64:
                    raise _OptionError("--workers", f"expected a number of processes in [1, 64], got {workers}")
                for option, (value, _, hi) in mc_spreads.items():
                    _check_range(option, value, 0.0, hi)
                spread = MonteCarloSpread(drag_log_sd=mc_drag_sd, added_mass_sd=mc_added_mass_sd,
                                          yaw_sd_rad=math.radians(mc_yaw_sd_deg),
                                          current_sd_m_s=mc_current_sd_m_s)
            outputs = [(o, p) for o, p in (("--plot", plot), ("--csv", csv_file), ("--mc-csv", mc_csv))
                       if p is not None]
            if plot is not None and plot.suffix.lower() != ".png":
                raise _OptionError("--plot", f"expected a file name ending in .png, got {str(plot)!r}")
            seen: dict = {}
            for option, path in outputs:
                key = path.resolve()
                if key == mission.resolve():
                    raise _OptionError(option, f"{path} is the mission file; choose another name")
                if key in seen:
                    raise _OptionError(option, f"{path} is also given to {seen[key]}")
                if path.is_dir():
                    raise _OptionError(option, f"{path} is a directory; give a file name")
                seen[key] = option
        except _OptionError as exc:
            typer.echo(f"odinc: {exc}", err=True)
            raise typer.Exit(2) from None

        from odinc.report.files import to_json, write_atomically
        from odinc.report.flight import flight_csv, flight_json, flight_text
        from odinc.sim.flight import fly, fly_monte_carlo

        loaded, compiled = _load_and_compile(mission)
        name = loaded.name
        kind = control.value
        files: dict[Path, str | bytes] = {}
        if monte_carlo is None:
            result = fly(compiled, kind, perturbation)
            flight = result
        else:
            run_seed = seed if seed is not None else int(__import__("secrets").randbits(32))
            label = f"{name}: {monte_carlo} runs"
            try:
                result = fly_monte_carlo(compiled, kind, perturbation, runs=monte_carlo, seed=run_seed,
                                         spread=spread, workers=workers, progress=_progress_bar(label))
            except ValueError as exc:
                if "picklable" not in str(exc):
                    raise
                typer.echo(f"odinc: --workers: the {kind} control of this mission cannot be sent to "
                           "worker processes; use --workers 1", err=True)
                raise typer.Exit(2) from None
            finally:
                _clear_progress(label)
            flight = result.nominal
        if csv_file is not None:
            files[csv_file] = flight_csv(flight)
        if plot is not None:
            from odinc.report.plots import envelope_plot_png, flight_plot_png

            files[plot] = (flight_plot_png(flight, name, chosen) if monte_carlo is None
                           else envelope_plot_png(result, name, chosen))
        if mc_csv is not None:
            from odinc.report.flight import monte_carlo_csv

            files[mc_csv] = monte_carlo_csv(result)
        try:
            write_atomically(files)
        except OSError as exc:
            typer.echo(f"odinc: cannot write the outputs: {exc.strerror or exc}: "
                       f"{exc.filename or ''}", err=True)
            raise typer.Exit(2) from None

        from odinc.sim.kernel import DEFAULT_TOLERANCE

        data = flight_json(flight, name, DEFAULT_TOLERANCE)
        if monte_carlo is not None:
            from odinc.report.flight import monte_carlo_json
            from odinc.sim.flight import MONTE_CARLO_TOLERANCE

            data["monte_carlo"] = monte_carlo_json(result, MONTE_CARLO_TOLERANCE)
        failures = _tolerance_failures(flight, result if monte_carlo is not None else None,
                                       tolerance_m, tolerance_deg)
        if tolerance_m is not None or tolerance_deg is not None:
            data["tolerance"] = {"position_m": tolerance_m, "attitude_deg": tolerance_deg,
                                 "applies_to": "final error" if monte_carlo is None
                                 else "95th percentile of the final error",
                                 "passed": not failures}
        if format is ReportFormat.json:
            typer.echo(to_json(data), nl=False)
        else:
            typer.echo(flight_text(flight, name), nl=False)
            if monte_carlo is not None:
                from odinc.report.flight import monte_carlo_text

                typer.echo(monte_carlo_text(result), nl=False)
            for path in files:
                typer.echo(f"  wrote {path}")
        for w in compiled.warnings:
            typer.echo(f"{name}: warning: {w}", err=True)
        if failures:
            for line in failures:
                typer.echo(f"{name}: {line}", err=True)
            raise typer.Exit(1)

    _run(body)


def _tolerance_failures(flight, mc, tolerance_m, tolerance_deg) -> list[str]:
    """One line per exceeded ``--tolerance-*`` (final error; with a Monte Carlo, its 95th
    percentile)."""
    import math

    from odinc.sim.flight import percentiles

    if mc is None:
        pos, att, what = flight.final_position_error_m, math.degrees(flight.final_attitude_error_rad), "final"
    else:
        pos = float(percentiles(mc.final_position_error_m)[2])
        att = math.degrees(float(percentiles(mc.final_attitude_error_rad)[2]))
        what = "95th percentile of the final"
    out = []
    if tolerance_m is not None and pos > tolerance_m:
        out.append(f"{what} position error {pos:.6g} m exceeds --tolerance-m {tolerance_m:g}")
    if tolerance_deg is not None and att > tolerance_deg:
        out.append(f"{what} attitude error {att:.6g} deg exceeds --tolerance-deg {tolerance_deg:g}")
    return out


# --- thrusters and voltages (issue #3): --allow-saturation, table --thrusters/--voltages ------
def _infeasible_lines(exc: InfeasibleError) -> list[str]:
    """An InfeasibleError as stderr lines: its message, then one line per detail."""
    return str(exc).splitlines() + [str(d) for d in exc.details]


def _saturation_lines(loaded, compiled) -> list[str]:
    """The saturation error of a compiled mission as stderr lines ([] when none)."""
    from odinc.compiler.feasibility import saturation_error

    exc = saturation_error(compiled.thrusts, compiled.plan, compiled.schedule)
    if exc is None:
        return []
    return _infeasible_lines(exc.located(str(loaded.source.file), loaded.source.locate))


def _saturation_warnings(compiled) -> list[str]:
    """A warning for a mission compiled with --allow-saturation although it saturates."""
    th = compiled.thrusts
    if not len(th.saturation):
        return []
    names = ", ".join(dict.fromkeys(th.saturation.thruster_name))
    return [(f"saturation allowed: {int(th.saturated.sum())} of {th.t_s.size} samples saturate "
             f"({names}); marked in plan.json (\"saturation\", thrusters.samples.saturated)")]


def _check_thrusters(path, compiled, allow_saturation: bool) -> None:
    """``odinc check``: the layout line and the auto durations on stdout; with
    --allow-saturation, a warning for saturation (else the caller refuses it)."""
    from odinc.compiler.auto_duration import chosen_duration_line, chosen_durations_json
    from odinc.report.plan import layout_line

    typer.echo(f"{path}: thrusters: {layout_line(compiled)}")
    for entry in chosen_durations_json(compiled.auto_durations):
        typer.echo(f"{path}: {chosen_duration_line(entry)}")
    if allow_saturation:
        for w in _saturation_warnings(compiled):
            typer.echo(f"{path}: warning: {w}", err=True)


def _thrusters_csv(compiled) -> str:
    from odinc.report.tables import thrusters_csv

    th = compiled.thrusts
    return thrusters_csv(th.t_s, th.thrust_n, th.voltage_v)


def _thruster_summary(compiled) -> dict:
    from odinc.report.plan import thruster_summary

    return thruster_summary(compiled)


def _thruster_summary_lines(summary: dict) -> list[str]:
    from odinc.compiler.auto_duration import chosen_duration_line
    from odinc.report.plan import thruster_summary_text

    return ([chosen_duration_line(e) for e in summary["auto_durations"]]
            + thruster_summary_text(summary))


def _thruster_table(loaded, compiled, format, thrusts: bool, volts: bool) -> None:
    """``odinc table --thrusters/--voltages``: per-thruster values at the knots."""
    from odinc.report.files import num, to_json
    from odinc.report.tables import paper_table, thrusters_csv
    from odinc.report.plan import knots_json

    th, sched = compiled.thrusts, compiled.schedule
    knot = th.is_knot
    t = th.t_s[knot]
    thrust = th.thrust_n[:, knot] if thrusts else None
    volt = th.voltage_v[:, knot] if volts else None
    n = len(th.names)
    if format is TableFormat.text:
        typer.echo(f"{loaded.name}: {sched.duration_s:g} s, {sched.t_s.size} knots "
                   f"({sched.mode} ramps of {sched.ramp_s:g} s); thrusters {', '.join(th.names)} "
                   f"({th.method} allocation)")
        blocks = [(thrust, f"Thrust ({n}-dim.)", "N"), (volt, f"Voltage ({n}-dim.)", "V")]
        typer.echo("\n".join(paper_table(t, values, title, unit)
                              for values, title, unit in blocks if values is not None), nl=False)
    elif format is TableFormat.csv:
        typer.echo(thrusters_csv(t, thrust, volt), nl=False)
    else:
        knots = knots_json(t, th.wrench[:, knot])
        for k, entry in enumerate(knots):
            if thrust is not None:
                entry["thrust_n"] = [num(v) for v in thrust[:, k]]
            if volt is not None:
                entry["voltage_v"] = [num(v) for v in volt[:, k]]
        typer.echo(to_json({"mission": loaded.name, "duration_s": num(sched.duration_s),
                            "thrusters": list(th.names), "knots": knots}), nl=False)
    saturated = th.saturated[knot]
    if saturated.any():
        times = ", ".join(f"{x:g}" for x in t[saturated])
        typer.echo(f"{loaded.name}: warning: thrusters saturate at the knots t = {times} s "
                   "(odinc compile refuses it without --allow-saturation)", err=True)


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except BrokenPipeError:  # `odinc table ... | head`
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 -- kept open: the interpreter flushes it at exit
        sys.exit(0)
