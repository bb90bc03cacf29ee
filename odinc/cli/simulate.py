"""``odinc simulate``: fly the mission in the 6-DOF simulation and compare with the plan.

The options become one :class:`SimulateOptions` (:func:`simulate_options`, which refuses bad
values with the option's name); the flight is :func:`odinc.flight.fly.fly` or
:func:`odinc.flight.montecarlo.fly_monte_carlo`, its outputs :mod:`odinc.report.flight_views`'s.
"""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from odinc._record import ValueRecord, record
from odinc.cli.loading import load_and_compile
from odinc.cli.loops import (
    check_still_water_start,
    check_yaw_pd_gains,
    feedback_json,
    feedback_of,
    parse_loops,
    refuse_contact_options_without_a_bulb,
    refuse_yaw_pd_beside_the_loop,
    unpushable_loop,
)
from odinc.cli.options import (
    ControlKind,
    LostDofOpt,
    MethodOpt,
    MissionArg,
    ReportFormat,
    ReportFormatOpt,
    Uncertainty,
    check_range,
    numbers,
    parallel_options,
)
from odinc.cli.outputs import write_failure
from odinc.cli.text import echo, wrote_line
from odinc.cli.usage import OptionError
from odinc.cli.verdicts import (
    accepted_line,
    contact_line,
    monte_carlo_contact,
    tolerance_failures,
)
from odinc.errors import ENVIRONMENT_EXIT, WorkerError
from odinc.integrate.defaults import (
    DEFAULT_TOLERANCE,
    MAX_CURRENT_M_S,
    MAX_GAIN,
    MAX_MONTE_CARLO_RUNS,
    MAX_SCALE,
    MONTE_CARLO_TOLERANCE,
    SAMPLE_RATE_HZ,
    SPREADS,
)

if TYPE_CHECKING:
    from odinc.flight.fly import Flight, Perturbation
    from odinc.flight.montecarlo import MonteCarloFlight, MonteCarloSpread

#: The largest --tolerance-m / --tolerance-deg.
MAX_TOLERANCE = 1e6
#: The spread options, by the :class:`~odinc.flight.montecarlo.MonteCarloSpread` field they set.
SPREAD_OPTIONS = {
    "drag_log_sd": "--mc-drag-sd",
    "added_mass_sd": "--mc-added-mass-sd",
    "yaw_sd_rad": "--mc-yaw-sd-deg",
    "current_sd_m_s": "--mc-current-sd-m-s",
}


@record
class SimulateOptions(ValueRecord):
    """The checked options of one ``odinc simulate``.

    Attributes
    ----------
    perturbation : Perturbation
    plot_controls : tuple of int, optional
        Components for the plot's first column (None: the three with the largest peak).
    runs : int, optional
        Monte-Carlo runs; None for one flight.
    seed : int, optional
        The Monte Carlo's seed (None: a fresh one).
    spread : MonteCarloSpread, optional
        With ``runs`` only.
    workers : int
    executor : str, optional
        ``tcp://HOST:PORT`` of the Dask scheduler of ``--executor dask://HOST:PORT``.
    plot, csv_file, mc_csv : Path, optional
        The files to write.
    tolerance_m, tolerance_deg : float, optional
    uncertainty : str
        The ``--uncertainty`` preset.
    max_contact_probability : float, optional
    """

    perturbation: "Perturbation"
    plot_controls: tuple[int, ...] | None
    runs: int | None
    seed: int | None
    spread: "MonteCarloSpread | None"
    workers: int
    executor: str | None
    plot: Path | None
    csv_file: Path | None
    mc_csv: Path | None
    tolerance_m: float | None
    tolerance_deg: float | None
    uncertainty: str = "pool"
    max_contact_probability: float | None = None


def _perturbation(drag_scale: str, added_mass_scale: str, yaw_offset_deg: float,
                  current_m_s: str | None, yaw_pd: str | None,
                  start_over_ground: bool = False) -> "Perturbation":
    import numpy as np

    from odinc.flight.fly import Perturbation

    drag = numbers(drag_scale, "--drag-scale", (1, 6), "(factors on D1..D6)")
    added = numbers(added_mass_scale, "--added-mass-scale", (1, 6), "(factors on Mf_u,v,w and Jf_p,q,r)")
    for option, values in (("--drag-scale", drag), ("--added-mass-scale", added)):
        for v in values:
            check_range(option, v, 0.0, MAX_SCALE)
    check_range("--yaw-offset-deg", yaw_offset_deg, -180.0, 180.0, " deg")
    current = [0.0, 0.0, 0.0]
    if current_m_s is not None:
        current = numbers(current_m_s, "--current-m-s", (3,), "X,Y,Z (m/s, earth frame, z down)")
        for v in current:
            check_range("--current-m-s", v, -MAX_CURRENT_M_S, MAX_CURRENT_M_S, " m/s per component")
    gains = None
    if yaw_pd is not None:
        gains = numbers(yaw_pd, "--yaw-pd", (2,), "KP,KD (N m/rad, N m s/rad)")
        for v in gains:
            check_range("--yaw-pd", v, 0.0, MAX_GAIN)
    return Perturbation(
        drag_scale=np.array(drag[0] if len(drag) == 1 else drag),
        added_mass_scale=np.array(added[0] if len(added) == 1 else added),
        yaw_offset_rad=math.radians(yaw_offset_deg),
        current_earth_m_s=np.array(current),
        yaw_pd=None if gains is None else (gains[0], gains[1]),
        start_over_ground=start_over_ground,
    )


def _monte_carlo_options(runs: int | None, seed: int | None, workers: int, mc_csv: Path | None,
                         spreads: dict[str, float | None], executor: str | None = None,
                         uncertainty: str | None = None) -> "MonteCarloSpread | None":
    """The spread of a Monte Carlo (None without ``--monte-carlo``), its options checked:
    the ``--uncertainty`` preset's (None: pool), each ``--mc-*`` given (not None) overriding
    its value."""
    if runs is None:
        alone = {"--seed": seed, "--mc-csv": mc_csv, "--uncertainty": uncertainty}
        for option, given in alone.items():
            if given is not None:
                raise OptionError(option, "only with --monte-carlo N")
        for name, value in spreads.items():
            if value is not None:
                raise OptionError(SPREAD_OPTIONS[name], "only with --monte-carlo N")
        return None
    from odinc.flight.montecarlo import MonteCarloSpread

    if not 1 <= runs <= MAX_MONTE_CARLO_RUNS:
        raise OptionError("--monte-carlo", f"expected a number of runs in [1, "
                          f"{MAX_MONTE_CARLO_RUNS}], got {runs}")
    if seed is not None and not 0 <= seed < 2**63:
        raise OptionError("--seed", f"expected a whole number in [0, 2**63), got {seed}")
    from odinc.integrate.defaults import UNCERTAINTY_PRESETS

    preset = UNCERTAINTY_PRESETS[uncertainty or "pool"]
    values = {}
    for name, value in spreads.items():
        if value is None:  # the preset's
            values[name] = float(getattr(preset, name))
            continue
        check_range(SPREAD_OPTIONS[name], value, 0.0, SPREADS[name].maximum)
        values[name] = math.radians(value) if SPREADS[name].degrees else value
    return MonteCarloSpread(**values)


def _check_outputs(mission: Path, outputs: dict[str, Path | None]) -> None:
    """Refuse output files that are the mission, not a regular file (a directory, a device, a
    FIFO, a socket), or given twice."""
    from odinc.report.atomic import not_regular, resolved

    plot = outputs["--plot"]
    if plot is not None and plot.suffix.lower() != ".png":
        raise OptionError("--plot", f"expected a file name ending in .png, got {str(plot)!r}")
    seen: dict[Path, str] = {}
    for option, path in outputs.items():
        if path is None:
            continue
        key = resolved(path)
        if key == resolved(mission):
            raise OptionError(option, f"{path} is the mission file; choose another name")
        if key in seen:
            raise OptionError(option, f"{path} is also given to {seen[key]}")
        why = not_regular(path)
        if why is not None:
            raise OptionError(option, f"{path} {why}")
        seen[key] = option


def simulate_options(
    mission: Path, *, plot: Path | None, plot_controls: str | None, csv_file: Path | None,
    tolerance_m: float | None, tolerance_deg: float | None, drag_scale: str,
    added_mass_scale: str, yaw_offset_deg: float, current_m_s: str | None, yaw_pd: str | None,
    monte_carlo: int | None, seed: int | None, spreads: dict[str, float | None],
    mc_csv: Path | None, workers: int, executor: str | None = None, uncertainty: str | None = None,
    start_over_ground: bool = False, max_contact_probability: float | None = None,
    allow_contact: bool = False,
) -> SimulateOptions:
    """The options of ``odinc simulate``, checked in the order they are reported.

    ``spreads`` are the values of the spread options by :data:`SPREAD_OPTIONS` field (in
    the command line's units). Raises :class:`~odinc.cli.usage.OptionError`.
    """
    perturbation = _perturbation(drag_scale, added_mass_scale, yaw_offset_deg, current_m_s, yaw_pd,
                                 start_over_ground)
    chosen = None
    if plot_controls is not None:
        from odinc.report.flight_views import parse_control_names

        try:
            chosen = parse_control_names(plot_controls)
        except ValueError as exc:
            raise OptionError("--plot-controls", str(exc)) from None
        if plot is None:
            raise OptionError("--plot-controls", "only with --plot")
    for option, value, unit in (("--tolerance-m", tolerance_m, " m"),
                                ("--tolerance-deg", tolerance_deg, " deg")):
        if value is not None:
            check_range(option, value, 0.0, MAX_TOLERANCE, unit)
    spread = _monte_carlo_options(monte_carlo, seed, workers, mc_csv, spreads, executor,
                                  uncertainty)
    if max_contact_probability is not None:
        check_range("--max-contact-probability", max_contact_probability, 0.0, 1.0)
        if monte_carlo is None:
            raise OptionError("--max-contact-probability", "only with --monte-carlo N")
        if max_contact_probability == 0.0:
            raise OptionError("--max-contact-probability", "expected P above 0: no number of "
                              "runs bounds the contact probability at 0 (without the option "
                              "every contact run is refused)")
        if allow_contact:
            raise OptionError("--max-contact-probability", "not with --allow-contact, which "
                              "accepts every contact: give one of them")
    check_still_water_start(perturbation, spread)
    workers, address = parallel_options(workers, executor)
    _check_outputs(mission, {"--plot": plot, "--csv": csv_file, "--mc-csv": mc_csv})
    return SimulateOptions(perturbation=perturbation, plot_controls=chosen, runs=monte_carlo,
                           seed=seed, spread=spread, workers=workers, executor=address, plot=plot,
                           csv_file=csv_file, mc_csv=mc_csv, tolerance_m=tolerance_m,
                           tolerance_deg=tolerance_deg, uncertainty=uncertainty or "pool",
                           max_contact_probability=max_contact_probability)


_MC_HELP = (
    "Fly N randomly perturbed vehicles (in vectorised chunks of 256 runs) and report the 5/50/95 % "
    "percentiles of the final errors (at the last leg end: position, depth, horizontal, "
    "attitude), the path deviation and, with a bulb, the clearance, with a one-line verdict; "
    "with a bulb, exit 1 when a run flies closer than clearance_margin_m. Per run, "
    "independently, with the --uncertainty preset's sds: each drag coefficient x lognormal "
    "(median --drag-scale, sd of the log --mc-drag-sd); each added mass and inertia x normal "
    "(mean --added-mass-scale, sd --mc-added-mass-sd, clipped at 0); initial yaw offset normal "
    "(mean --yaw-offset-deg, sd --mc-yaw-sd-deg); current x and y each normal (mean "
    "--current-m-s, sd --mc-current-sd-m-s), z as given; the loops' sensor noise. The "
    "summary's planned/simulated final pose is the nominal run's."
)



def _tolerance_option(option: str, what: str) -> Any:
    """``--tolerance-m`` / ``--tolerance-deg``."""
    return typer.Option(option, metavar="M" if option.endswith("-m") else "DEG", help=f"Exit 1 when the final {what} error exceeds this (with "
                        "--monte-carlo: its 95th percentile).", show_default=False)


def _spread_option(field: str, metavar: str, what: str) -> Any:
    """The ``--mc-*`` option that sets the spread ``field`` (its name from
    :data:`SPREAD_OPTIONS`): the sd of ``what``, the preset's by default."""
    return typer.Option(SPREAD_OPTIONS[field], metavar=metavar,
                        help=f"Sd of {what} (default: the preset's).", show_default=False)


def simulate_command(
    mission: MissionArg,
    control: Annotated[ControlKind, typer.Option(
        "--control", "-c", help="continuous: the Eq. 15 control over the plan; pwc: the upload "
        "schedule (knots, linear in between); thrusters: the upload schedule as ODIN flies "
        "it, allocated at every instant to thrusts, voltages and back through each "
        "thruster's curve (saturation and failed thrusters included), T zeta; not the "
        "10 Hz rows of NAME.thrusters.csv.")] = ControlKind.pwc,
    format: ReportFormatOpt = ReportFormat.text,
    plot: Annotated[Path | None, typer.Option(
        "--plot", metavar="FILE.png", help="Write a PNG in the layout of the paper's Figs. 9-11 "
        "with the flown path over the plan in 3-D (with --monte-carlo: the 5-95 % envelope).",
        show_default=False)] = None,
    plot_controls: Annotated[str | None, typer.Option(
        "--plot-controls", metavar="C,C,C", help="Control components for the plot's first column, e.g. X,Z,M "
        "(default: the three with the largest peak).", show_default=False)] = None,
    csv_file: Annotated[Path | None, typer.Option(
        "--csv", metavar="FILE.csv", help=f"Write the planned and simulated time series ({SAMPLE_RATE_HZ:g} Hz, knots, leg ends) "
        "and the applied control.", show_default=False)] = None,
    tolerance_m: Annotated[float | None, _tolerance_option("--tolerance-m", "position")] = None,
    tolerance_deg: Annotated[float | None, _tolerance_option("--tolerance-deg", "attitude")] = None,
    drag_scale: Annotated[str, typer.Option(
        "--drag-scale", metavar="F[,F...]", help="Factor on the drag of the flown vehicle: one, or six for D1..D6.")] = "1",
    added_mass_scale: Annotated[str, typer.Option(
        "--added-mass-scale", metavar="F[,F...]", help="Factor on the added masses and inertias: one, or six "
        "(Mf_u,v,w, Jf_p,q,r).")] = "1",
    yaw_offset_deg: Annotated[float, typer.Option(
        "--yaw-offset-deg", metavar="DEG", help="Initial yaw error of the flown vehicle, degrees.")] = 0.0,
    current_m_s: Annotated[str | None, typer.Option(
        "--current-m-s", metavar="X,Y,Z", help="Constant current X,Y,Z in m/s, earth frame (z down); drag acts on "
        "the velocity relative to the water.", show_default=False)] = None,
    yaw_pd: Annotated[str | None, typer.Option(
        "--yaw-pd", metavar="KP,KD", help="ODIN's yaw PD loop KP,KD (N m/rad, N m s/rad), holding the initial yaw.",
        show_default=False)] = None,
    monte_carlo: Annotated[int | None, typer.Option(
        "--monte-carlo", metavar="N", help=_MC_HELP, show_default=False)] = None,
    seed: Annotated[int | None, typer.Option(
        "--seed", metavar="S", help="Seed of the Monte-Carlo draws (default: a fresh one, printed).",
        show_default=False)] = None,
    uncertainty: Annotated[Uncertainty | None, typer.Option(
        "--uncertainty", help="Every Monte-Carlo distribution at once: pool (the paper's diving "
        "well), harbour (a sheltered harbour's tidal current), none; docs/uncertainty.md gives "
        "each value and its reason. The --mc-* options override one at a time. Default: pool.",
        show_default=False)] = None,
    mc_drag_sd: Annotated[float | None, _spread_option("drag_log_sd", "SD", "the log of each drag factor")] = None,
    mc_added_mass_sd: Annotated[float | None, _spread_option("added_mass_sd", "SD", "each added-mass factor")] = None,
    mc_yaw_sd_deg: Annotated[float | None, _spread_option("yaw_sd_rad", "DEG", "the initial yaw, deg")] = None,
    mc_current_sd_m_s: Annotated[float | None, _spread_option(
        "current_sd_m_s", "M/S", "each horizontal current component, m/s")] = None,
    feedback: Annotated[str | None, typer.Option(
        "--feedback", metavar="none|LOOP,...", help="ODIN's on-board PD loops tracking the "
        "reference (the nominal flight): none or a comma list of depth, roll, pitch, yaw, "
        "position (an added horizontal fix; needs --position-fix-hz or feedback.position.rate_hz). "
        "Default: the mission's feedback.loops (none).", show_default=False)] = None,
    position_fix_hz: Annotated[float | None, typer.Option(
        "--position-fix-hz", metavar="HZ", help="Rate of the position loop's horizontal fix "
        "(USBL or DVL; ODIN has none).", show_default=False)] = None,
    start_over_ground: Annotated[bool, typer.Option(
        "--start-over-ground", help="In a current, start at rest over the ground instead of at "
        "rest in the water (the default: the vehicle has been waiting in it).")] = False,
    max_contact_probability: Annotated[float | None, typer.Option(
        "--max-contact-probability", metavar="P", help="With --monte-carlo and a bulb: pass "
        "while the one-sided 95 % Clopper-Pearson bound on the contact probability is at or "
        "below P, contact runs or not (exit 1 otherwise: too few runs cannot show a small P).",
        show_default=False)] = None,
    mc_csv: Annotated[Path | None, typer.Option(
        "--mc-csv", metavar="FILE.csv", help="Write one row per Monte-Carlo run: its draws and errors.", show_default=False)] = None,
    workers: Annotated[int, typer.Option(
        "--workers", metavar="N", help="Local processes for the shooting fit's flights and the "
        "Monte Carlo's chunks of runs; the same results as with 1, bit for bit.")] = 1,
    executor: Annotated[str | None, typer.Option(
        "--executor", metavar="dask://HOST:PORT", help="Where those run: local (default) or "
        "dask://HOST:PORT, an existing Dask scheduler (extra odinc[dask]); the same results.",
        show_default=False)] = None,
    method: MethodOpt = None,
    allow_contact: Annotated[bool, typer.Option(
        "--allow-contact", help="Write the report although the flown path comes closer to the "
        "ship (the bulb or its hull) than the bulb's clearance_margin_m (exit 1 otherwise).",
    )] = False,
    lost_dof: LostDofOpt = None,
) -> None:
    """Fly the mission in a 6-DOF simulation of the one model and compare with the plan."""
    opts = simulate_options(
        mission, plot=plot, plot_controls=plot_controls, csv_file=csv_file,
        tolerance_m=tolerance_m, tolerance_deg=tolerance_deg, drag_scale=drag_scale,
        added_mass_scale=added_mass_scale, yaw_offset_deg=yaw_offset_deg,
        current_m_s=current_m_s, yaw_pd=yaw_pd, monte_carlo=monte_carlo, seed=seed,
        spreads={"drag_log_sd": mc_drag_sd, "added_mass_sd": mc_added_mass_sd,
                 "yaw_sd_rad": mc_yaw_sd_deg, "current_sd_m_s": mc_current_sd_m_s},
        mc_csv=mc_csv, workers=workers, executor=executor, uncertainty=None if uncertainty is None else uncertainty.value,
        start_over_ground=start_over_ground, max_contact_probability=max_contact_probability,
        allow_contact=allow_contact,
    )
    loops = parse_loops(feedback, [])  # checked before compiling; the mission's list below
    refuse_yaw_pd_beside_the_loop(yaw_pd, loops, "--feedback")
    from odinc.flight.fly import fly
    from odinc.report.flight_views import monte_carlo_verdict

    # The continuous control flies no upload schedule: its shooting fit would be work for
    # nothing (three quarters of the full survey's command) and a fit that fails would
    # refuse a flight that does not need it. The Eq. 18 schedule is compiled instead (its
    # knots are comparison samples, as every schedule's are), unless the plan itself
    # depends on the fit (`auto` legs, lost_dof: replan), so that every control flies one plan.
    continuous = control is ControlKind.continuous

    def before(loaded) -> None:  # the file is read, nothing compiled yet
        refuse_contact_options_without_a_bulb(loaded, allow_contact, max_contact_probability)

    loaded, compiled = load_and_compile(mission, method=method, lost_dof=lost_dof,
                                        workers=opts.workers, dask_address=opts.executor,
                                        fit=None if continuous else True, before=before)
    declared = method.value if method is not None else loaded.mission.discretise.method
    check_yaw_pd_gains(opts.perturbation.yaw_pd, compiled.model)
    name = loaded.name
    spec = loaded.mission.feedback
    if feedback is None:  # --feedback's were checked before the compile
        loops = parse_loops(None, [] if spec is None else list(spec.loops))
        refuse_yaw_pd_beside_the_loop(yaw_pd, loops, "the mission's feedback.loops")
    if yaw_pd is not None:
        echo("odinc: --yaw-pd is deprecated: it holds the start yaw continuously; "
             "--feedback yaw tracks the reference with the mission's feedback.yaw gains", err=True)
    why = None if feedback is None else unpushable_loop(loops, compiled.layout)
    if why is not None:  # --feedback's loops (load_and_compile refused the mission's own)
        raise OptionError("--feedback", why)
    on_board = feedback_of(loops, spec, loaded.mission.vehicle.resolved(), compiled.model,
                           compiled.layout, position_fix_hz)
    if on_board is not None:
        import dataclasses

        opts = dataclasses.replace(opts, perturbation=dataclasses.replace(
            opts.perturbation, feedback=on_board))
    mc = None if opts.runs is None else _monte_carlo(compiled, control.value, opts, name)
    flight = fly(compiled, control.value, opts.perturbation) if mc is None else mc.nominal
    if continuous and declared == "shooting" and compiled.shooting is None:
        import dataclasses

        flight = dataclasses.replace(flight, notes=flight.notes + (UNFITTED_NOTE,))
    contact = contact_line(flight)
    verdict = None if mc is None else monte_carlo_verdict(mc)
    mc_contact = monte_carlo_contact(mc, opts.max_contact_probability)
    accepted = accepted_line(mc, opts.max_contact_probability) if mc_contact is None else None
    failures = tolerance_failures(flight, mc, opts.tolerance_m, opts.tolerance_deg)

    # With --max-contact-probability and no contact run the verdict says "clear" of the
    # runs; a bound above P fails the command all the same, and the report says so too.
    refused = (f"refused: {mc_contact}" if mc is not None and mc_contact is not None
               and not mc.contact_runs else None)
    lines = [line for line in (verdict, accepted if contact is None else None, refused)
             if line is not None]

    def report(files) -> None:
        _report(format, opts, flight, mc, name, failures, lines, files)

    if (mc_contact is not None or contact is not None) and not allow_contact:
        # The report is printed (its contacts are what it is for), the files are not
        # written; the tolerance is judged as always (the JSON said "passed" here). A
        # nominal flight in contact refuses it too, after its runs; a single flight alike.
        # --allow-contact is not for a Monte Carlo judged by --max-contact-probability.
        allow = "" if opts.max_contact_probability is not None else \
            "; --allow-contact writes the report anyway"
        for line in (contact, mc_contact):
            if line is not None:
                echo(f"{loaded.source.file}: {name}: {line}{allow}", err=True)
        report([])
        for line in failures:
            echo(f"{name}: {line}", err=True)
        raise typer.Exit(1)
    bulb = compiled.survey.setup.bulb if compiled.survey is not None else None
    report(_write_outputs(opts, flight, mc, name, bulb, compiled.survey))
    for w in compiled.warnings:
        echo(f"{name}: warning: {w}", err=True)
    if contact is not None:
        echo(f"{name}: warning: {contact}", err=True)
    if failures:
        for line in failures:
            echo(f"{name}: {line}", err=True)
        raise typer.Exit(1)


def _report(fmt, opts: SimulateOptions, flight: "Flight", mc: "MonteCarloFlight | None",
            name: str, failures: list[str], lines: list[str], files) -> None:
    """The report on stdout in format ``fmt``: the flight, the Monte Carlo's, the verdict
    ``lines`` (text only) and the paths written (``files``); the JSON's tolerance verdict from
    ``failures``."""
    if fmt is ReportFormat.json:
        from odinc.report.json_output import to_json

        typer.echo(to_json(_report_json(opts, flight, mc, name, failures, files)), nl=False)
        return
    from odinc.report.flight_views import flight_text, monte_carlo_text

    echo(flight_text(flight, name), nl=False, status=True)
    if mc is not None:
        echo(monte_carlo_text(mc), nl=False)
    for line in lines:
        echo(line + "\n", nl=False)
    for path in files:
        echo(wrote_line(path))


#: The note of a continuous flight of a mission whose method is shooting.
UNFITTED_NOTE = ("the continuous control flies no upload schedule: the shooting fit is not run "
                 "(-c pwc and -c thrusters fly the fitted schedule)")


def _monte_carlo(compiled, kind: str, opts: SimulateOptions, name: str) -> "MonteCarloFlight":
    """The Monte Carlo of the options, with a progress bar on a terminal."""
    import secrets

    from odinc.flight.montecarlo import fly_monte_carlo
    from odinc.integrate.executors import MissingExtraError

    assert opts.runs is not None
    seed = opts.seed if opts.seed is not None else secrets.randbits(32)
    from odinc.cli.progress import progress_for

    bar = progress_for(f"{name}: Monte Carlo", "runs", total=opts.runs)
    try:
        from odinc.integrate.defaults import UNCERTAINTY_PRESETS

        return fly_monte_carlo(compiled, kind, opts.perturbation, runs=opts.runs, seed=seed,
                               spread=opts.spread, workers=opts.workers, executor=opts.executor,
                               progress=bar,
                               sensor_noise=UNCERTAINTY_PRESETS[opts.uncertainty].sensor_noise,
                               uncertainty=opts.uncertainty)
    except WorkerError:
        echo(f"odinc: --workers: the {kind} control of this mission cannot be sent to "
                   "worker processes; use --workers 1", err=True)
        raise typer.Exit(2) from None
    except MissingExtraError as exc:  # --executor dask:// without the extra
        echo(f"odinc: {exc}", err=True)
        raise typer.Exit(2) from None
    except OSError as exc:  # the Dask scheduler cannot be reached (distributed raises OSError)
        if opts.executor is None:  # not Dask's: the command's boundary names the resource
            raise
        echo(f"odinc: --executor: cannot reach the Dask scheduler at {opts.executor}: {exc}",
                   err=True)
        raise typer.Exit(ENVIRONMENT_EXIT) from None  # the cluster is the environment
    finally:
        if bar is not None:
            bar.close()


def _write_outputs(opts: SimulateOptions, flight: "Flight", mc: "MonteCarloFlight | None",
                   name: str, bulb=None, survey=None) -> dict[Path, str | bytes]:
    """Write --csv, --plot and --mc-csv (all or none); the files written."""
    from odinc.report.atomic import write_atomically
    from odinc.report.flight_views import flight_csv, monte_carlo_csv

    files: dict[Path, str | bytes] = {}
    if opts.csv_file is not None:
        files[opts.csv_file] = flight_csv(flight)
    if opts.plot is not None:
        from odinc.report.plots import envelope_plot_png, flight_plot_png

        files[opts.plot] = (flight_plot_png(flight, name, opts.plot_controls, bulb) if mc is None
                            else envelope_plot_png(mc, name, opts.plot_controls, survey))
    if opts.mc_csv is not None and mc is not None:
        files[opts.mc_csv] = monte_carlo_csv(mc)
    options = {str(path): option for option, path in (
        ("--csv", opts.csv_file), ("--plot", opts.plot), ("--mc-csv", opts.mc_csv)) if path is not None}
    try:
        write_atomically(files)
    except OSError as exc:
        raise write_failure(exc, options.get(str(exc.filename), "--csv"),
                            ", ".join(map(str, files))) from None
    return files


def _report_json(opts: SimulateOptions, flight: "Flight", mc: "MonteCarloFlight | None",
                 name: str, failures: list[str], wrote=()) -> dict:
    """The ``--format json`` report: the flight, the Monte Carlo, the tolerance, the files."""
    from odinc.report.flight_views import flight_json, monte_carlo_json

    data = flight_json(flight, name, DEFAULT_TOLERANCE)
    p = opts.perturbation
    data["start"] = ("at rest over the ground" if p.start_over_ground
                     else "at rest relative to the water")
    data["feedback"] = feedback_json(p.feedback, sensor_noise=False)  # the nominal flight
    if flight.saturated_fraction is not None:
        data["feedback"]["saturated_fraction"] = flight.saturated_fraction
    if mc is not None:
        from odinc.integrate.defaults import UNCERTAINTY_PRESETS

        data["monte_carlo"] = monte_carlo_json(mc, MONTE_CARLO_TOLERANCE)
        data["monte_carlo"]["uncertainty"] = opts.uncertainty
        data["monte_carlo"]["feedback"] = feedback_json(
            p.feedback, sensor_noise=UNCERTAINTY_PRESETS[opts.uncertainty].sensor_noise)
        if opts.max_contact_probability is not None:
            data["monte_carlo"]["max_contact_probability"] = opts.max_contact_probability
    if opts.tolerance_m is not None or opts.tolerance_deg is not None:
        data["tolerance"] = {"position_m": opts.tolerance_m, "attitude_deg": opts.tolerance_deg,
                             "applies_to": "final error (after the release)" if mc is None
                             else "95th percentile of the final error (at the last leg end)",
                             "passed": not failures}
    data.update({"wrote": [str(path) for path in wrote]} if wrote else {})  # `wrote` lines
    return data
