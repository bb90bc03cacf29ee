"""odinc.cli.app: the Typer app (its commands in the pipeline's order, ``-h``, --version),
the one error boundary (_guarded: every exception to its message and exit code), the
termination signals, and the console script's entry point (main)."""

from __future__ import annotations

import errno
import io
import os
import re
import signal
import sys
import time

import pytest
import typer
from conftest import OdincRunner

from odinc import __version__
from odinc.cli import app as cli_app
from odinc.cli.app import (
    BROKEN_PIPE_EXIT,
    COMMANDS,
    INTERNAL_ERROR_EXIT,
    START_ADDRESS_SPACE_B,
    Terminated,
    app,
    build_app,
    handle_termination_signals,
    signal_exit_code,
)
from odinc.cli.usage import OptionError
from odinc.errors import (
    ENVIRONMENT_EXIT,
    MAX_ERROR_LINES,
    InfeasibleError,
    MissionError,
    Problem,
    WorkerError,
)

runner = OdincRunner()
HANDLED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@pytest.fixture
def handlers(monkeypatch):
    """The signal handlers and the module's SIGINT note as they were, restored after."""
    saved = {s: signal.getsignal(s) for s in HANDLED}
    monkeypatch.setattr(cli_app, "_interrupted", cli_app._interrupted)
    yield
    for signum, handler in saved.items():
        signal.signal(signum, handler)


def test_version():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and __version__ in r.output


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_dash_h_is_help(command):
    args = [command] if command else []
    short, long = runner.invoke(app, [*args, "-h"]), runner.invoke(app, [*args, "--help"])
    assert short.exit_code == long.exit_code == 0
    assert short.physical.stdout == long.physical.stdout and "Usage: odinc" in short.stdout


def test_commands_are_listed_in_pipeline_order():
    text = runner.invoke(app, ["--help"]).stdout
    listed = re.findall(r"^  (\w+)  ", text.split("Commands:")[1], flags=re.MULTILINE)
    assert listed == ["check", "table", "plan", "compile", "simulate", "verify", "schema"]


def test_build_app_registers_the_commands_asked_for_only():
    """``build_app(("schema",))`` has schema and nothing else (main builds the app of the
    command it runs); ``app`` is built on first use with all of them."""
    from typer.main import get_command

    assert list(get_command(build_app(("schema",))).commands) == ["schema"]
    assert list(get_command(app).commands) == list(COMMANDS)
    with pytest.raises(AttributeError, match="has no attribute 'apps'"):
        cli_app.apps  # noqa: B018 -- the module's __getattr__


def test_signal_exit_code_is_the_shells():
    assert signal_exit_code(signal.SIGTERM) == 143 and signal_exit_code(signal.SIGINT) == 130


def _raising(exc: BaseException):
    def command() -> None:
        raise exc

    return command


def _guarded_exit(capsys, exc: BaseException) -> tuple[int, str]:
    """The exit code and stderr of a command raising ``exc`` inside the error boundary."""
    with pytest.raises(typer.Exit) as info:
        cli_app._guarded(_raising(exc))()
    captured = capsys.readouterr()
    assert captured.out == ""
    return info.value.exit_code, captured.err


@pytest.mark.parametrize("exc, code, err", [
    (MissionError(Problem(("legs", 0), "bad", "m.yaml", 3, 5)), 2, "m.yaml:3:5: legs[0]: bad\n"),
    (InfeasibleError("m.yaml:1:1: legs: saturates", ["detail one", Problem(("legs", 1), "two")]),
     1, "m.yaml:1:1: legs: saturates\ndetail one\n<mission>: legs[1]: two\n"),
    (WorkerError("odinc: --workers: cannot be sent"), 2, "odinc: --workers: cannot be sent\n"),
    (OptionError("--seed", "expected a whole number"), 2, "odinc: --seed: expected a whole number\n"),
    (Terminated(signal.SIGTERM), 143, "odinc: terminated by SIGTERM\n"),
    (Terminated(signal.SIGHUP), 129, "odinc: terminated by SIGHUP\n"),
    (MemoryError(), ENVIRONMENT_EXIT,
     "odinc: the environment failed: out of memory (the machine's, or a limit: ulimit -v?)\n"),
    (ImportError("libopenblas.so: failed to map segment from shared object"), ENVIRONMENT_EXIT,
     "odinc: the environment failed: a library could not be loaded (out of memory or ulimit -v?)\n"),
    (OSError(errno.EIO, "Input/output error", "/dev/sdz"), ENVIRONMENT_EXIT,
     "odinc: the environment failed: /dev/sdz: Input/output error\n"),
    (OSError(errno.EAGAIN, "Resource temporarily unavailable"), ENVIRONMENT_EXIT,
     "odinc: the environment failed: Resource temporarily unavailable\n"),
    (typer.Exit(5), 5, ""),
])
def test_the_boundary_turns_each_error_into_its_exit_code_and_one_message(capsys, exc, code, err):
    assert _guarded_exit(capsys, exc) == (code, err)


@pytest.mark.parametrize("exc", [ImportError("No module named 'odinc.nope'"),
                                 ZeroDivisionError("float division\nby zero"), KeyError("k")])
def test_a_bug_is_one_line_exit_3_and_a_traceback_with_odinc_debug(capsys, monkeypatch, exc):
    """Any other exception is odinc's bug: one line naming its type and message (on one
    line, whatever the message holds), exit 3 (never 1, "cannot be flown"); with
    ODINC_DEBUG set, its traceback before that line, and still exit 3."""
    code, err = _guarded_exit(capsys, exc)
    text = " ".join(str(exc).split())
    line = (f"odinc: internal error: {type(exc).__name__}: {text} (set ODINC_DEBUG=1 for "
            "a traceback, and please report it)\n")
    assert code == INTERNAL_ERROR_EXIT
    assert err == line
    monkeypatch.setenv("ODINC_DEBUG", "1")
    code, err = _guarded_exit(capsys, exc)
    assert code == INTERNAL_ERROR_EXIT
    assert err.startswith("Traceback (most recent call last):") and err.endswith(line)
    assert f"{type(exc).__name__}: " in err.removesuffix(line)


def test_a_bugs_message_is_cut_at_300_characters(capsys):
    _, err = _guarded_exit(capsys, RuntimeError("x" * 1000))
    assert "x" * 300 + " (set ODINC_DEBUG" in err and "x" * 301 not in err


def test_a_mission_error_of_many_problems_shows_the_first_and_counts_the_rest(capsys):
    """60 problems: 49 shown and "... and 11 more" (the 10 never formatted count), 50 lines."""
    problems = [Problem(("legs", i), "bad", "m.yaml", i + 1, 1) for i in range(60)]
    code, err = _guarded_exit(capsys, MissionError(problems))
    lines = err.splitlines()
    assert code == 2 and len(lines) == MAX_ERROR_LINES
    assert lines[:49] == [str(p) for p in problems[:49]]
    assert lines[-1] == "odinc: ... and 11 more lines not shown (fix the ones above first)"


def test_stdout_that_cannot_be_written_is_named_and_then_silenced(capsys, monkeypatch):
    """An echo to a full stdout (``> /dev/full``) is ``cannot write stdout``, exit 4, and
    stdout is pointed at /dev/null (the interpreter's last flush would fail again)."""
    class Full(io.StringIO):
        def write(self, text):
            raise OSError(errno.ENOSPC, "No space left on device")

    def command() -> None:
        typer.echo("a table", file=Full())

    monkeypatch.setattr(sys, "stdout", sys.stdout)  # restored after _quiet_stdout replaced it
    with pytest.raises(typer.Exit) as info:
        cli_app._guarded(command)()
    assert info.value.exit_code == ENVIRONMENT_EXIT
    assert capsys.readouterr().err == ("odinc: the environment failed: cannot write stdout: "
                                       "No space left on device\n")
    assert sys.stdout.name == os.devnull


def test_a_broken_pipe_ends_quietly_with_exit_0(capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdout", sys.stdout)
    assert _guarded_exit(capsys, BrokenPipeError()) == (BROKEN_PIPE_EXIT, "")
    assert sys.stdout.name == os.devnull


def test_a_keyboard_interrupt_is_the_users_only_after_sigint(capsys, monkeypatch):
    """Ctrl-C after the handlers are installed: "interrupted", 130. A KeyboardInterrupt with
    no SIGINT (numpy's import under ``ulimit -v`` raises one itself): the environment failed,
    exit 4. Where the handlers were never installed (a library), without an address-space
    limit: the user's."""
    monkeypatch.setattr(cli_app, "_interrupted", True)
    assert _guarded_exit(capsys, KeyboardInterrupt()) == (130, "interrupted\n")
    monkeypatch.setattr(cli_app, "_interrupted", False)
    assert _guarded_exit(capsys, KeyboardInterrupt()) == (ENVIRONMENT_EXIT, (
        "odinc: the environment failed: a library could not start (out of memory, or ulimit -v "
        "or -u)\n"))
    monkeypatch.setattr(cli_app, "_interrupted", None)
    import resource

    monkeypatch.setattr(resource, "getrlimit", lambda _: (resource.RLIM_INFINITY,) * 2)
    assert _guarded_exit(capsys, KeyboardInterrupt()) == (130, "interrupted\n")


def test_under_an_address_space_limit_an_interrupt_raised_by_an_import_is_not_a_signal(
        monkeypatch, tmp_path):
    """With no note either way (handlers not installed), a KeyboardInterrupt raised in a
    module body under ``ulimit -v`` is numpy's, not the user's; one raised in a function is
    the user's, and so is any without an address-space limit."""
    import importlib
    import resource

    (tmp_path / "interrupting_import.py").write_text("raise KeyboardInterrupt\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(cli_app, "_interrupted", None)
    monkeypatch.setattr(resource, "getrlimit", lambda _: (1 << 30, 1 << 30))

    def interrupt() -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as in_import:
        importlib.import_module("interrupting_import")
    with pytest.raises(KeyboardInterrupt) as in_function:
        interrupt()
    assert cli_app._not_a_signal(in_import.value)
    assert not cli_app._not_a_signal(in_function.value)
    monkeypatch.setattr(resource, "getrlimit", lambda _: (resource.RLIM_INFINITY,) * 2)
    assert not cli_app._not_a_signal(in_import.value)


def test_sighup_is_handled_like_sigterm(handlers):
    """In process: the handlers turn SIGHUP and SIGTERM into Terminated(signum)."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        handle_termination_signals()
        for signum in saved:
            with pytest.raises(Terminated) as info:
                os.kill(os.getpid(), signum)
                time.sleep(1.0)  # the handler runs at the next bytecode; never reached
            assert info.value.signum == signum
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)


def test_sigint_is_keyboard_interrupt_and_is_noted(handlers):
    handle_termination_signals()
    assert cli_app._interrupted is False
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)  # never reached
    assert cli_app._interrupted is True


def test_a_forked_worker_dies_of_sigterm_as_without_the_handler(handlers):
    """The handler is inherited by a forked worker: there it restores the default action
    and dies of the signal (its parent sees it killed by SIGTERM), not Terminated."""
    handle_termination_signals()
    pid = os.fork()
    if pid == 0:  # the child: killed by the signal, or exit 7 if the handler let it live
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5.0)
        finally:
            os._exit(7)
    _, status = os.waitpid(pid, 0)
    assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGTERM


def _main(monkeypatch, argv, run=None):
    """``main()`` with ``sys.argv = ["odinc", *argv]``: the commands it built the app with
    and its SystemExit code. ``run``, when given, replaces running the built app."""
    built = []
    real = cli_app.build_app

    def spy(commands):
        built.append(tuple(commands))
        return run if run is not None else real(commands)

    monkeypatch.setattr(cli_app, "build_app", spy)
    monkeypatch.setattr(sys, "argv", ["odinc", *argv])
    with pytest.raises(SystemExit) as info:
        cli_app.main()
    return built, info.value.code


def test_main_builds_the_app_of_the_command_it_runs(monkeypatch, capsys, handlers):
    """``odinc schema``: an app with schema alone, exit 0; ``odinc --help`` or a mistyped
    command: every command (the list, the suggestion)."""
    assert _main(monkeypatch, ["schema"]) == ([("schema",)], 0)
    assert '"additionalProperties"' in capsys.readouterr().out
    assert _main(monkeypatch, ["--help"]) == ([tuple(COMMANDS)], 0)
    assert _main(monkeypatch, ["tabel"]) == ([tuple(COMMANDS)], 2)
    assert "did you mean table?" in capsys.readouterr().err


def _raising_app(exc: BaseException):
    def run() -> None:
        raise exc

    return run


@pytest.mark.parametrize("exc, code, err", [
    (Terminated(signal.SIGTERM), 143, ""),
    (BrokenPipeError(), BROKEN_PIPE_EXIT, ""),
    (MemoryError(), ENVIRONMENT_EXIT,
     "odinc: the environment failed: out of memory while starting (or ulimit -v or -u)\n"),
    (OSError(errno.EMFILE, "Too many open files", "odinc/cli/check.py"), ENVIRONMENT_EXIT,
     "odinc: the environment failed: odinc/cli/check.py: Too many open files\n"),
])
def test_main_outside_a_command_exits_as_the_boundary_does(monkeypatch, capsys, handlers, exc,
                                                         code, err):
    """What escapes while the options are parsed or a command's modules are imported (no
    boundary yet): a signal's code, a quiet broken pipe, an environment failure in one line."""
    monkeypatch.setattr(sys, "stdout", sys.stdout)
    assert _main(monkeypatch, ["check"], _raising_app(exc))[1] == code
    assert capsys.readouterr().err == err


def test_main_an_interrupt_while_importing_is_the_users_after_sigint(monkeypatch, capsys,
                                                                    handlers):
    def interrupted() -> None:
        cli_app._interrupted = True  # as the SIGINT handler notes it
        raise KeyboardInterrupt

    assert _main(monkeypatch, ["check"], interrupted)[1] == 130
    assert capsys.readouterr().err == "interrupted\n"
    # No SIGINT came: numpy's import under `ulimit -v` (the environment's failure).
    assert _main(monkeypatch, ["check"], _raising_app(KeyboardInterrupt()))[1] == ENVIRONMENT_EXIT


def test_too_little_address_space_to_start_is_exit_4_at_once(monkeypatch, capsys):
    """Under ``ulimit -v`` with less than START_ADDRESS_SPACE_B of room left (checked before
    numpy is imported): one line saying how much there is, exit 4; with room, OpenBLAS is
    asked for one thread (OPENBLAS_NUM_THREADS, unless set) and the command goes on. Once
    numpy is imported (a library user's process) it does nothing."""
    import resource

    page = os.sysconf("SC_PAGE_SIZE")

    def used() -> int:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[0]) * page

    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    room = 100 * 2**20
    monkeypatch.setattr(resource, "getrlimit", lambda _: (used() + room,) * 2)
    cli_app._fit_address_space_limit()  # numpy imported already: too late to choose, returns
    assert "OPENBLAS_NUM_THREADS" not in os.environ
    monkeypatch.delitem(sys.modules, "numpy")
    with pytest.raises(SystemExit) as info:
        cli_app._fit_address_space_limit()
    assert info.value.code == ENVIRONMENT_EXIT
    assert capsys.readouterr().err == (
        f"odinc: the environment failed: ulimit -v leaves 100 MB of address space; odinc needs "
        f"{START_ADDRESS_SPACE_B / 2**20:.0f} MB to start\n")
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    monkeypatch.setattr(resource, "getrlimit", lambda _: (used() + 4 * START_ADDRESS_SPACE_B,) * 2)
    cli_app._fit_address_space_limit()  # room enough: returns
    assert os.environ["OPENBLAS_NUM_THREADS"] == "4" and capsys.readouterr().err == ""


def test_a_closed_stdout_is_a_failing_environment_not_a_silent_success():
    """With file descriptor 1 closed (``odinc --version >&-``) Python gives no sys.stdout
    and every echo was dropped: exit 0 with nothing printed. It is exit 4, in one line on
    stderr, before any work."""
    import subprocess

    env = {k: v for k, v in os.environ.items() if k != "ODINC_DEBUG"}
    done = subprocess.run(["sh", "-c", f'"{sys.executable}" -m odinc --version >&-'],
                          capture_output=False, stderr=subprocess.PIPE, text=True, env=env,
                          timeout=60, check=False)
    assert done.returncode == 4, done.stderr
    assert done.stderr == "odinc: the environment failed: stdout is closed: nothing could be printed\n"
