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
import gc
import importlib
import os
import signal
import sys
from collections.abc import Callable, Sequence
from types import FrameType
from typing import TYPE_CHECKING, Annotated, TypeVar

import typer

from odinc import __version__
from odinc.cli import COMMAND
from odinc.cli.usage import USAGE_EXIT, OdincCommand, OdincGroup, OptionError
from odinc.errors import MAX_ERROR_LINES, InfeasibleError, OdincError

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
    from odinc.cli.text import echo_errors  # fitted to 100 columns, at most 50 lines
    from odinc.errors import MissionError

    unshown = 0  # problems and details past the first MAX_ERROR_LINES: counted, never formatted
    if isinstance(exc, MissionError):
        lines = [line for p in exc.problems[:MAX_ERROR_LINES] for line in str(p).splitlines()]
        unshown += max(0, len(exc.problems) - MAX_ERROR_LINES)
    else:
        lines = str(exc).splitlines()
    if isinstance(exc, InfeasibleError):
        lines += [str(d) for d in exc.details[:MAX_ERROR_LINES]]
        unshown += max(0, len(exc.details) - MAX_ERROR_LINES)
    with contextlib.suppress(BrokenPipeError):  # stderr's reader left: the exit code stands
        echo_errors(lines, unshown)
    raise typer.Exit(exc.exit_code)


def _bad_option(exc: OptionError) -> None:
    """A bad option value as ``odinc: --option: message`` on stderr (fitted to 100 columns),
    exit 2."""
    from odinc.cli.text import echo

    echo(f"odinc: {exc}", err=True)
    raise typer.Exit(USAGE_EXIT)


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


#: False once :func:`handle_termination_signals` installed its handlers, True when SIGINT
#: came since: a KeyboardInterrupt without it is no user's interrupt (numpy's import raises
#: one when it cannot start under `ulimit -v`). None where odinc's handlers are not installed.
_interrupted: bool | None = None


def handle_termination_signals() -> None:
    """Raise :class:`Terminated` on SIGTERM and SIGHUP in this process (the command line's
    entry point calls it; a program using odinc.api keeps its own handlers), and
    KeyboardInterrupt on SIGINT, noting that it came. A worker process forked from it dies
    of SIGTERM or SIGHUP as if no handler were installed."""
    global _interrupted
    main_pid = os.getpid()
    _interrupted = False

    def interrupt(signum: int, frame: FrameType | None) -> None:
        global _interrupted
        _interrupted = True
        # The first Ctrl-C ends the command; a second one (a terminal's user presses twice)
        # must not cut its way out short: the workers' ending, the temporary files'
        # removal. It killed the process by SIGINT after "interrupted" (found by an attack).
        with contextlib.suppress(ValueError):
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.default_int_handler(signum, frame)

    with contextlib.suppress(ValueError):  # not the main thread
        signal.signal(signal.SIGINT, interrupt)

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

#: Exit code of a broken pipe that reaches the error boundary: the command ends quietly,
#: with no message, and exit status 0, since nothing failed that the user asked for; output
#: files are written all or nothing before anything is printed. The command line's own
#: streams never raise it (:func:`_outlive_readers`: the command goes on without the stream
#: and keeps its exit code); a stream odinc did not replace (a caller's) can.
BROKEN_PIPE_EXIT = 0


def _internal_error(exc: Exception) -> typer.Exit:
    """Say in one line that ``exc`` is a bug in odinc; the exit to raise (3). With
    ODINC_DEBUG set, its traceback is printed on stderr first (the exit is still 3: a
    re-raised exception would end the process with Python's 1, "cannot be flown")."""
    if os.environ.get("ODINC_DEBUG"):
        import traceback

        traceback.print_exception(exc, file=sys.stderr)
    text = " ".join(str(exc).split())  # one line, whatever the message holds
    typer.echo(f"odinc: internal error: {type(exc).__name__}: {text[:300]} "
               "(set ODINC_DEBUG=1 for a traceback, and please report it)", err=True)
    return typer.Exit(INTERNAL_ERROR_EXIT)


def _not_a_signal(exc: KeyboardInterrupt) -> bool:
    """Whether ``exc`` is no user's interrupt: no SIGINT came (:data:`_interrupted` False),
    or it was raised in a module body (an import) under an address-space limit (numpy's import trips
    the SIGINT handler itself, through ``PyErr_SetInterrupt``, when its threads cannot start
    under `ulimit -v`: the handler cannot tell it from a real Ctrl-C)."""
    if _interrupted is False:
        return True
    import resource
    import traceback

    try:
        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (OSError, ValueError):
        return False
    if soft == resource.RLIM_INFINITY:
        return False
    return any(frame.name == "<module>"
               for frame in traceback.extract_tb(exc.__traceback__))


#: The streams :func:`_quiet_stdout` replaced, kept open (a TextIOWrapper closes its buffer
#: when it is collected: a test runner's buffer among them).
_REPLACED_STREAMS: list = []


def _quiet_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush is quiet."""
    _REPLACED_STREAMS.append(sys.stdout)
    with contextlib.suppress(OSError):
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 -- kept open: the interpreter flushes it at exit


def _os_error_resource(exc: OSError) -> str:
    """What failed, for the one line of an environment failure: the file the error names,
    else stdout when stdout cannot be flushed (``> /dev/full``), else the error alone."""
    what = exc.strerror or str(exc)
    if exc.filename:
        return f"{exc.filename}: {what}"
    tb = exc.__traceback__
    while tb is not None:  # raised by click.echo (typer.echo): it names the stream
        frame = tb.tb_frame
        if frame.f_code.co_name == "echo" and str(frame.f_globals.get("__name__")).endswith("click.utils"):
            stream = frame.f_locals.get("file")
            return f"cannot write {'stderr' if stream is sys.stderr else 'stdout'}: {what}"
        tb = tb.tb_next
    return what


def _environment_failed(message: str) -> None:
    """One line, ``odinc: the environment failed: MESSAGE``, and exit 4 (spec Section 6).
    When stdout is what failed, it is pointed at /dev/null first (the interpreter's final
    flush would fail again, with a traceback)."""
    from odinc.errors import ENVIRONMENT_EXIT

    if "stdout" in message:
        _quiet_stdout()
    with contextlib.suppress(OSError):
        typer.echo(f"odinc: the environment failed: {message}", err=True)
    raise typer.Exit(ENVIRONMENT_EXIT) from None


def _guarded(command: _Command) -> _Command:
    """The command, run inside the error boundary: odinc's errors become messages and exit
    codes, a bug one line (a traceback with ODINC_DEBUG set). Typer reads the command's
    signature and docstring through ``functools.wraps``."""

    @functools.wraps(command)
    def run(*args, **kwargs) -> None:
        if COMMAND and not gc.isenabled():  # start-up is over (odinc/cli/__init__.py)
            gc.freeze()
            gc.enable()
        try:
            command(*args, **kwargs)
        except OdincError as exc:
            _fail(exc)
        except OptionError as exc:  # a value the command checks itself (odinc.cli.options)
            _bad_option(exc)
        except KeyboardInterrupt as exc:
            if _not_a_signal(exc):  # numpy's import under `ulimit -v`
                _environment_failed("a library could not start (out of memory, or ulimit -v or -u)")
            typer.echo("interrupted", err=True)
            raise typer.Exit(signal_exit_code(signal.SIGINT)) from None
        except Terminated as exc:
            typer.echo(f"odinc: terminated by {signal.Signals(exc.signum).name}", err=True)
            raise typer.Exit(signal_exit_code(exc.signum)) from None
        except typer.Exit:
            raise
        except BrokenPipeError:  # the reader of stdout left (`odinc table ... | head`): quietly
            _quiet_stdout()
            raise typer.Exit(BROKEN_PIPE_EXIT) from None
        except ImportError as exc:  # a library that cannot be mapped (`ulimit -v`), else a bug
            if "failed to map segment" not in str(exc) and "allocate memory" not in str(exc):
                raise _internal_error(exc) from None
            _environment_failed("a library could not be loaded (out of memory or ulimit -v?)")
        except MemoryError:
            _environment_failed("out of memory (the machine's, or a limit: ulimit -v?)")
        except OSError as exc:  # what escapes the commands' own handling: stdout, a thread, ...
            _environment_failed(_os_error_resource(exc))
        except Exception as exc:  # noqa: BLE001 -- a bug in odinc: say so in one line, unless debugging
            raise _internal_error(exc) from None

    return run  # type: ignore[return-value]  # same signature, through functools.wraps


#: The commands in the order of `odinc --help`, the order of the pipeline (validate, look,
#: compile, fly, verify before the upload; the format's schema last): name -> (module,
#: function, run inside the error boundary). Each module is imported only when its command
#: is registered.
COMMANDS: dict[str, tuple[str, str, bool]] = {
    "check": ("odinc.cli.check", "check", True),
    "table": ("odinc.cli.table", "table", True),
    "plan": ("odinc.cli.plan", "plan", True),
    "compile": ("odinc.cli.compile", "compile_command", True),
    "simulate": ("odinc.cli.simulate", "simulate_command", True),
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


#: Address space numpy (one OpenBLAS thread), scipy and odinc take beyond the interpreter's
#: own before a small mission compiles (measured on Linux x86-64, Python 3.11, numpy 2: a
#: limit of 156 MB in all compiles missions/paper/, 137 MB fails in OpenBLAS).
START_ADDRESS_SPACE_B = 135 * 2**20


def _fit_address_space_limit() -> None:
    """Under an address-space limit (`ulimit -v`), start OpenBLAS with one thread (unless
    OPENBLAS_NUM_THREADS says otherwise): each of its threads reserves a buffer of tens of MB
    when numpy is imported, and when that fails OpenBLAS ends the process itself (exit 1,
    "Memory allocation still failed", no chance for odinc to say that the environment failed).
    Below :data:`START_ADDRESS_SPACE_B` of room, exit 4 at once, one line, rather than let
    OpenBLAS end the process. Called before numpy is imported."""
    if "numpy" in sys.modules:
        return
    import resource

    try:
        limit = resource.getrlimit(resource.RLIMIT_AS)[0]
        if limit == resource.RLIM_INFINITY:
            return
        with open("/proc/self/statm") as fh:
            used = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if limit - used < START_ADDRESS_SPACE_B:
        try:
            _environment_failed(f"ulimit -v leaves {(limit - used) / 2**20:.0f} MB of address "
                                f"space; odinc needs {START_ADDRESS_SPACE_B / 2**20:.0f} MB to start")
        except typer.Exit as done:
            sys.exit(done.exit_code)


def _outlive_readers() -> None:
    """stdout and stderr replaced by streams on the same descriptors that drop what is
    written after their reader left (odinc.cli.streams): the command goes on and exits as
    it would have. The interpreter's streams are kept (:data:`_REPLACED_STREAMS`)."""
    from odinc.cli.streams import outliving

    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is None:
            continue
        stream.flush()
        _REPLACED_STREAMS.append(stream)
        setattr(sys, name, outliving(stream))


def main() -> None:
    """Console-script entry point: the app with only the command named first on the
    command line when there is one (the same parsing, help and messages for it), else
    with all of them (``odinc --help``, a mistyped command)."""
    handle_termination_signals()
    _fit_address_space_limit()
    argv = sys.argv[1:]
    if sys.stdout is None:  # fd 1 closed (`odinc table m.yaml >&-`): Python gives no stream
        try:
            _environment_failed("stdout is closed: nothing could be printed")
        except typer.Exit as done:
            sys.exit(done.exit_code)
    _outlive_readers()
    try:
        build_app((argv[0],) if argv and argv[0] in COMMANDS else tuple(COMMANDS))()
    except Terminated as exc:  # outside a command (while parsing the options)
        sys.exit(signal_exit_code(exc.signum))
    except BrokenPipeError:  # `odinc table ... | head`
        _quiet_stdout()
        sys.exit(BROKEN_PIPE_EXIT)
    except typer.Exit as exc:  # from _environment_failed outside a command
        sys.exit(exc.exit_code)
    except (MemoryError, KeyboardInterrupt, OSError) as exc:  # importing a command's modules
        if isinstance(exc, KeyboardInterrupt) and not _not_a_signal(exc):
            typer.echo("interrupted", err=True)
            sys.exit(signal_exit_code(signal.SIGINT))
        try:
            _environment_failed(_os_error_resource(exc) if isinstance(exc, OSError) else
                                "out of memory while starting (or ulimit -v or -u)")
        except typer.Exit as done:
            sys.exit(done.exit_code)
