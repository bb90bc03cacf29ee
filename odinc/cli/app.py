"""The ``odinc`` command line (spec Section 6): the Typer app, its commands (one module each)
and the one error boundary that turns odinc's errors into messages and exit codes.

Exit codes: 0 success; 1 a valid mission that cannot be flown as asked; 2 invalid input
(unreadable or malformed file, schema violation, bad option). Errors go to stderr as
``FILE:LINE:COL: FIELD.PATH: message``, one line per problem, never a traceback.
"""

# No ``from __future__ import annotations`` in the cli modules: Typer reads the commands'
# annotations on every run, and string annotations would make it evaluate every option of
# every command (see odinc/cli/options.py, whose aliases come before the commands).
import contextlib
import functools
import importlib
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Annotated, TypeVar

import typer

from odinc import __version__
from odinc.cli.usage import OdincCommand, OdincGroup
from odinc.errors import InfeasibleError, OdincError

if TYPE_CHECKING:
    #: The app with every command (built on first use: see :func:`__getattr__`).
    app: typer.Typer


def _version(value: bool) -> None:
    if value:
        typer.echo(f"odinc {__version__}")
        raise typer.Exit(0)


def _main(
    version: Annotated[
        bool | None,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit."),
    ] = None,
) -> None:
    """odinc: compile, tabulate and check ODIN missions."""


def _fail(exc: OdincError) -> None:
    from odinc.cli.missions import echo  # each line fitted to 100 columns, its head kept whole

    for line in str(exc).splitlines():
        echo(line, err=True)
    if isinstance(exc, InfeasibleError):
        for detail in exc.details:
            echo(str(detail), err=True)
    raise typer.Exit(exc.exit_code)


class Terminated(BaseException):
    """A termination signal (SIGTERM, SIGHUP) turned into an exception in the main thread,
    so that the ``finally`` clauses run (the atomic writer removes its temporary files) as
    they do for SIGINT's KeyboardInterrupt. A BaseException: no ``except Exception`` in
    the program can swallow it."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


#: The signals handled like SIGINT: what ``timeout``, a job scheduler and a closed terminal send.
TERMINATION_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


def handle_termination_signals() -> None:
    """Raise :class:`Terminated` on SIGTERM and SIGHUP in this process (the command line's
    entry point calls it; a program using odinc.api keeps its own handlers). A worker
    process forked from it dies of the signal as if no handler were installed."""
    main_pid = os.getpid()

    def terminate(signum: int, frame: object) -> None:
        if os.getpid() != main_pid:  # a forked worker: the default action, at once
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        raise Terminated(signum)

    for signum in TERMINATION_SIGNALS:
        signal.signal(signum, terminate)


def signal_exit_code(signum: int) -> int:
    """The shell's exit status of a command ended by signal ``signum``: 128 + signum."""
    return 128 + signum


#: Exit code of a bug in odinc itself (an extension of spec Section 6, whose 1 and 2 are
#: about the mission): never 1, which would read as "this mission cannot be flown".
INTERNAL_ERROR_EXIT = 3

_Command = TypeVar("_Command", bound=Callable[..., None])


def _guarded(command: _Command) -> _Command:
    """The command, run inside the error boundary: odinc's errors become messages and exit
    codes, a bug one line (a traceback with ODINC_DEBUG set). Typer reads the command's
    signature and docstring through ``functools.wraps``."""

    @functools.wraps(command)
    def run(*args, **kwargs) -> None:
        try:
            command(*args, **kwargs)
        except OdincError as exc:
            _fail(exc)
        except KeyboardInterrupt:
            typer.echo("interrupted", err=True)
            raise typer.Exit(signal_exit_code(signal.SIGINT)) from None
        except Terminated as exc:
            typer.echo(f"odinc: terminated by {signal.Signals(exc.signum).name}", err=True)
            raise typer.Exit(signal_exit_code(exc.signum)) from None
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

    return run  # type: ignore[return-value]  # same signature, through functools.wraps


#: The commands in the order of `odinc --help`, the order of the pipeline (validate, look,
#: compile, fly, verify before the upload; the format's schema last): name -> (module,
#: function, run inside the error boundary). Each module is imported only when its command
#: is registered.
COMMANDS: dict[str, tuple[str, str, bool]] = {
    "check": ("odinc.cli.check", "check", True),
    "table": ("odinc.cli.table", "table", True),
    "plan": ("odinc.cli.plan", "plan", True),
    "compile": ("odinc.cli.compile", "compile_mission", True),
    "simulate": ("odinc.cli.simulate", "simulate", True),
    "verify": ("odinc.cli.verify", "verify", True),
    "schema": ("odinc.cli.schema", "schema", False),
}

#: Click's settings for the app and (inherited) every command: ``-h`` as ``--help``, and
#: help laid out at the 100 columns of odinc's other output whatever the terminal's width
#: or COLUMNS says, so that the help is the same everywhere (the docs quote it).
CONTEXT_SETTINGS = {"help_option_names": ["-h", "--help"], "terminal_width": 100,
                    "max_content_width": 100}


def build_app(commands: Sequence[str] = tuple(COMMANDS)) -> typer.Typer:
    """The Typer app with the named ``commands`` (default: all, in :data:`COMMANDS` order).

    Typer reads every registered command's signature when the app runs, and importing a
    command's module imports what it needs (the simulator's options, ...): the command
    line registers only the command it runs (:func:`main`), ``odinc.cli.app.app`` has
    them all."""
    built = typer.Typer(
        name="odinc",
        cls=OdincGroup,
        help="Mission compiler for the ODIN AUV: YAML mission -> planned motion, Eq. 15 controls, "
        "ODIN's piecewise-constant upload schedule (Eq. 18).",
        add_completion=False,
        no_args_is_help=True,
        pretty_exceptions_enable=False,
        rich_markup_mode=None,
        context_settings=CONTEXT_SETTINGS,
    )
    built.callback()(_main)
    for name in commands:
        module, function, guarded = COMMANDS[name]
        command = getattr(importlib.import_module(module), function)
        built.command(name, cls=OdincCommand)(_guarded(command) if guarded else command)
    return built


def __getattr__(name: str) -> typer.Typer:
    """``odinc.cli.app.app``: the app with every command, built on first use (PEP 562)."""
    if name == "app":
        built = globals()["app"] = build_app()
        return built
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def main() -> None:
    """Console-script entry point: the app with only the command named first on the
    command line when there is one (the same parsing, help and messages for it), else
    with all of them (``odinc --help``, a mistyped command)."""
    handle_termination_signals()
    argv = sys.argv[1:]
    try:
        build_app((argv[0],) if argv and argv[0] in COMMANDS else tuple(COMMANDS))()
    except Terminated as exc:  # outside a command (while parsing the options)
        sys.exit(signal_exit_code(exc.signum))
    except BrokenPipeError:  # `odinc table ... | head`
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 -- kept open: the interpreter flushes it at exit
        sys.exit(0)
