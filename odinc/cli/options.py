"""The options the commands share (Typer aliases and formats) and the parsing of option
values: a bad value is an :class:`~odinc.cli.usage.OptionError`, printed as
``odinc: --option: message``.
"""

# No ``from __future__ import annotations`` in the cli modules: Typer reads the commands'
# annotations on every run, and string annotations would make it evaluate every option of
# every command. Hence these aliases are defined before the commands that use them.
import enum
import math
from pathlib import Path
from typing import Annotated

import typer

from odinc.cli.usage import OptionError


class _Choice(str, enum.Enum):
    """The values of an option that takes one of a few words (Typer lists them in the help
    and refuses any other): a member declared ``= enum.auto()`` has its name as its value,
    as in Python 3.11's ``enum.StrEnum`` (odinc runs on 3.10 too)."""

    @staticmethod
    def _generate_next_value_(name: str, start: int, count: int, last_values: list) -> str:
        return name


class TableFormat(_Choice):
    text = enum.auto()
    csv = enum.auto()
    json = enum.auto()


class ReportFormat(_Choice):
    text = enum.auto()
    json = enum.auto()


class Method(_Choice):
    impulse = enum.auto()
    shooting = enum.auto()


class LostDof(_Choice):
    refuse = enum.auto()
    replan = enum.auto()


class ControlKind(_Choice):
    continuous = enum.auto()
    pwc = enum.auto()
    thrusters = enum.auto()


class Uncertainty(_Choice):
    """``simulate --uncertainty``: the presets of odinc.integrate.defaults.UNCERTAINTY_PRESETS."""

    pool = enum.auto()
    harbour = enum.auto()
    none = enum.auto()


MissionArg = Annotated[Path, typer.Argument(help="Mission file (YAML).", show_default=False, metavar="MISSION")]
MissionsArg = Annotated[list[Path], typer.Argument(help="Mission files (YAML).", show_default=False, metavar="MISSION...")]
# --coverage-plot on plan and compile (issue #5, the bulb survey)
CoveragePlotOpt = Annotated[
    Path | None,
    typer.Option("--coverage-plot", metavar="FILE.png", help="Write a PNG of the bulb coloured by what the camera saw, "
                 "with the planned path (one mission with a 'bulb:').", show_default=False),
]
# --plot on plan and table (issue #11); simulate has its own
PlotOpt = Annotated[
    Path | None,
    typer.Option("--plot", metavar="FILE.png", help="Write a PNG of it (see docs/images/).",
                 show_default=False),
]
# --allow-saturation on check and compile (issue #3, thrusters and voltages)
AllowSaturationOpt = Annotated[
    bool,
    typer.Option("--allow-saturation", help="Accept a mission although thrusters saturate: "
                 "check passes it with a warning; compile writes the outputs and marks the "
                 "saturated samples in plan.json."),
]
# --allow-deviation on check and compile (issue #23, tracking)
AllowDeviationOpt = Annotated[
    bool,
    typer.Option("--allow-deviation", help="Write the outputs (or pass the check) although "
                 "the fitted schedule strays further from the planned path than "
                 "discretise.max_path_deviation_m; each leg's deviation is in plan.json."),
]
# --method on compile, table, check, plan and simulate (issue #9, flyable schedules)
MethodOpt = Annotated[
    Method | None,
    typer.Option("--method", help="How the upload schedule is made, in place of the mission's "
                 "discretise.method: impulse (the Eq. 18 means, the paper's tables) or shooting "
                 "(fitted to reach every leg end at rest).", show_default=False),
]
# --lost-dof on every command that compiles (issue #27, failed thrusters)
LostDofOpt = Annotated[
    LostDof | None,
    typer.Option("--lost-dof", help="In place of the mission's lost_dof: refuse a leg the working "
                 "thrusters cannot fly, or replan it with the motions that remain "
                 "(docs/failures.md).", show_default=False),
]
#: The most --workers.
MAX_WORKERS = 64
# --workers and --executor on compile, table, check and simulate (issue #23, legs in parallel)
WorkersOpt = Annotated[
    int,
    typer.Option("--workers", metavar="N", help="Local processes for the shooting fit's "
                 "flights (and simulate's Monte Carlo); the same results as with 1, bit for bit."),
]
ExecutorOpt = Annotated[
    str | None,
    typer.Option("--executor", metavar="dask://HOST:PORT", help="Where those flights run: local "
                 "(default) or dask://HOST:PORT, an existing Dask scheduler (extra odinc[dask]); "
                 "the same results.", show_default=False),
]
TableFormatOpt = Annotated[TableFormat, typer.Option("--format", "-f", help="Output format.")]
ReportFormatOpt = Annotated[ReportFormat, typer.Option("--format", "-f", help="Output format.")]


def parallel_options(workers: int, executor: str | None) -> tuple[int, str | None]:
    """``--workers`` and ``--executor`` checked: the number of processes and the scheduler's
    ``tcp://HOST:PORT`` (None: local), or an :class:`~odinc.cli.usage.OptionError` before any work."""
    if not 1 <= workers <= MAX_WORKERS:
        raise OptionError("--workers", f"expected a number of processes in [1, {MAX_WORKERS}], "
                          f"got {workers}")
    if executor is None:  # the usual case: no import (start-up, docs/performance.md)
        return workers, None
    from odinc.integrate.executors import parse_executor

    try:
        address = parse_executor(executor)
    except ValueError as exc:
        raise OptionError("--executor", str(exc)) from None
    if address is not None:
        import importlib.util

        if importlib.util.find_spec("distributed") is None:
            raise OptionError("--executor", "needs the optional extra: pip install 'odinc[dask]'")
        _quiet_dask_logs()
    return workers, address


def _quiet_dask_logs() -> None:
    """distributed logs its own failures on stderr with their tracebacks (30 lines for a lost
    scheduler, found by a review), where the command says what failed in one line (exit 4):
    its loggers at CRITICAL for the command (after its import, which sets their levels).
    The command's alone: odinc.api leaves a program's logging as it is."""
    import logging

    try:
        import distributed  # noqa: F401
    except ImportError:  # installed but not loadable: said when the pool connects
        return
    for name in ("distributed", "distributed.client"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def png_path(option: str, path: Path | None, mission: Path) -> Path | None:
    """``path`` when it names a new or existing PNG file that is not the mission."""
    if path is None:
        return None
    if path.suffix.lower() != ".png":
        raise OptionError(option, f"expected a file name ending in .png, got {str(path)!r}")
    from odinc.report.atomic import not_regular, resolved

    why = not_regular(path)
    if why is not None:
        raise OptionError(option, f"{path} {why}")
    if resolved(path) == resolved(mission):
        raise OptionError(option, f"{path} is the mission file; choose another name")
    return path


def numbers(text: str, option: str, counts: tuple[int, ...], what: str) -> list[float]:
    """Strictly parse ``"a,b,c"`` into finite floats; the count must be one of ``counts``."""
    parts = text.split(",")
    try:
        values: list[float] | None = [float(p) for p in parts]
    except ValueError:
        values = None
    if values is None or len(values) not in counts or not all(map(math.isfinite, values)):
        n = " or ".join(str(c) for c in counts)
        raise OptionError(option, f"expected {n} finite number{'s' if counts != (1,) else ''} "
                          f"{what} separated by commas, got {text!r}")
    return values


def check_range(option: str, value: float, lo: float, hi: float, unit: str = "", *,
                lo_open: bool = False) -> float:
    """``value`` when finite and in [lo, hi] (or (lo, hi]), else an :class:`~odinc.cli.usage.OptionError`."""
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise OptionError(option, f"expected a finite value in {bracket}{lo:g}, {hi:g}]{unit}, got {value:g}")
    return value
