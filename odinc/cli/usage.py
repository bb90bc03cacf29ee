"""How the command line speaks about itself: plain ``--help`` (``MISSION...``, not
``{missions}... <list[Path]>``) and one-line usage errors on stderr,
``odinc: --control: 'pcw' is not one of continuous, pwc, thrusters``, exit 2, never a box;
:class:`OptionError`, the same for a value only the command can check.

:class:`OdincGroup` is the app's group class and :class:`OdincCommand` each command's;
Typer parses, these only format.
"""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import re
import sys
from typing import Any

import typer

# Typer vendors click; its exceptions are the ones raised while parsing.
from typer._click import exceptions as click_exceptions
from typer.core import TyperCommand, TyperGroup

#: Exit code of a usage error (spec 6: invalid input).
USAGE_EXIT = 2


class OptionError(Exception):
    """A bad option value, found by a command before any work: printed by the error boundary
    (:func:`odinc.cli.app._guarded`) as ``odinc: --option: message``, exit 2."""

    def __init__(self, option: str, message: str):
        from odinc.errors import printable  # a path in it with a line break stays on one line

        super().__init__(printable(f"{option}: {message}"))


def _argument_name(param) -> str:
    """An argument as the usage line and the help show it: ``MISSION``, ``MISSION...``."""
    name = param.metavar or param.name.upper()
    if param.nargs != 1 and not name.endswith("..."):
        name += "..."
    return name


#: The parameters (by their Python names, in every command) whose value is a path: an empty
#: one is refused (:meth:`OdincCommand.parse_args`) before Typer turns it into ``.``.
PATH_PARAMETERS = frozenset({"mission", "missions", "manifest", "out_dir", "plot", "coverage_plot",
                             "csv_file", "mc_csv"})


#: What :func:`_scanned` gives for an option's value missing at the end of the line.
MISSING = "\x00missing"


def _scanned(params: list, args: list[str]):
    """The command line ``args`` as click parses it: ``(param, spelled, value)`` for each
    option given (``value`` None for a flag, :data:`MISSING` for a value missing at the
    end), ``(None, "", word)`` for each argument word; stops at an unknown option (click
    names it, and it may take the next word; the help options are flags of the command).
    An option that takes a value consumes the next word unless given as ``--opt=VALUE``
    (or ``-oVALUE``); every word after ``--`` is an argument."""
    takes_value: dict[str, Any] = {}
    flags: dict[str, Any] = {}
    for param in params:
        if param.param_type_name == "option":
            for opt in (*param.opts, *param.secondary_opts):
                (flags if getattr(param, "is_flag", False) else takes_value)[opt] = param
    words, i, options_end = list(args), 0, False
    while i < len(words):
        word = words[i]
        if not options_end and word == "--":
            options_end = True
        elif not options_end and word.startswith("-") and len(word) > 1:
            name, eq, value = word.partition("=")
            param = takes_value.get(name)
            if param is None and not word.startswith("--") and word[:2] in takes_value:
                param, name, eq, value = takes_value[word[:2]], word[:2], "=", word[2:]
            if param is None:
                flag = flags.get(name)
                if flag is None:
                    return  # --help, or an unknown option
                yield flag, name, None
            else:
                if not eq:
                    i += 1
                    value = words[i] if i < len(words) else MISSING  # click's to say
                yield param, name, value
        else:
            yield None, "", word
        i += 1


def empty_path(params: list, args: list[str]) -> tuple[Any, str] | None:
    """The first path parameter given an empty value in the command line ``args``, and how
    it was spelled (``-o``, ``--csv``, ``MISSION``), or None.

    Typer makes ``Path("")`` of an empty value, which is ``.``: ``-o "$OUT"`` with ``OUT``
    unset would write into the current directory, ``--csv ''`` would name it
    (:func:`_scanned` follows click's parsing)."""
    arguments = [p for p in params if p.param_type_name == "argument"]
    for param, spelled, value in _scanned(params, args):
        if param is None:
            if value == "" and arguments and arguments[0].name in PATH_PARAMETERS:
                return arguments[0], _argument_name(arguments[0])
        elif value == "" and param.name in PATH_PARAMETERS:
            return param, spelled
    return None


def repeated_option(params: list, args: list[str]) -> tuple[Any, str, str, str] | None:
    """The first option that takes one value and is given twice in ``args`` (click keeps the
    last and drops the first silently: ``--csv a.csv --csv b.csv`` wrote b.csv alone, and
    ``--feedback depth --feedback yaw`` flew the yaw loop alone; found by an attack), as
    ``(param, spelled, first value, second value)``, or None. A repeated flag says the same
    thing twice and is let be."""
    seen: dict[str, str] = {}
    for param, spelled, value in _scanned(params, args):
        if param is None or value is None or getattr(param, "multiple", False):
            continue
        if value == MISSING:  # click says "requires an argument"
            return None
        if param.name in seen:
            return param, spelled, seen[param.name], value
        seen[param.name] = value
    return None


class OdincCommand(TyperCommand):
    """A command whose help names arguments by their metavar alone, without Typer's type
    labels (``{mission}``, ``<list[Path]>``), and that refuses an empty path
    (:func:`empty_path`)."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        before_dashes = args[:args.index("--")] if "--" in args else args
        # Help wins over a bad value, as click has it, by any of its names (-h too: a review).
        helping = any(word in ctx.help_option_names for word in before_dashes)
        found = None if helping else empty_path(self.get_params(ctx), args)
        if found is not None:
            param, spelled = found
            message = ("an empty directory (an unset variable?); give one, or . for the current "
                       "directory" if param.name == "out_dir" else
                       "an empty file name (an unset variable?)")
            raise click_exceptions.BadParameter(message, ctx=ctx, param=param, param_hint=spelled)
        repeated = None if helping else repeated_option(self.get_params(ctx), args)
        if repeated is not None:
            param, spelled, first, second = repeated
            from odinc.errors import printable

            raise click_exceptions.BadParameter(
                f"given twice ({printable(repr(first))}, then {printable(repr(second))}); give "
                "it once", ctx=ctx, param=param, param_hint=spelled)
        return super().parse_args(ctx, args)

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            if param.param_type_name == "argument":
                name = _argument_name(param)
                pieces.append(name if param.required else f"[{name}]")
        return pieces

    def format_options(self, ctx: Any, formatter: Any) -> None:
        args, opts = [], []
        for param in self.get_params(ctx):
            if param.param_type_name == "argument":
                args.append((_argument_name(param), getattr(param, "help", None) or ""))
            elif param.param_type_name == "option":
                record = param.get_help_record(ctx)
                if record is not None:
                    opts.append(record)
        if args:
            with formatter.section("Arguments"):
                formatter.write_dl(args)
        if opts:
            with formatter.section("Options"):
                formatter.write_dl(opts)


def _option_name(param) -> str:
    """The long name of an option (``--control``), or an argument's metavar."""
    if param.param_type_name == "argument":
        return _argument_name(param)
    longs = [o for o in param.opts if o.startswith("--")]
    return (longs or list(param.opts))[0]


def _tidy(message: str) -> str:
    """A click/Typer message in odinc's style: no "Value error, " prefix, no final full
    stop, choices without quotes."""
    message = message.strip()
    message = re.sub(r"^Value error, ", "", message)
    message = message.rstrip(".")
    message = re.sub(r"^Input should be a valid integer.*", "expected a whole number", message)
    message = re.sub(r"^Input should be a valid number.*", "expected a number", message)

    def unquote(match: re.Match) -> str:
        return ", ".join(c.strip().strip("'") for c in match.group(1).split(","))

    return re.sub(r"is not one of ((?:'[^']*'(?:, )?)+)", lambda m: "is not one of " + unquote(m), message)


def _got(exc: Exception) -> str:
    """", got VALUE" for a value Typer could not convert ("expected a whole number, got
    '1e3'"), when the conversion's error says what it was given (Typer's coercion raises
    from a pydantic error carrying the input), else "" (the message names it already)."""
    from odinc.errors import printable

    cause = exc.__cause__ or exc.__context__
    errors = getattr(cause, "errors", None)
    if not callable(errors):
        return ""
    try:
        given = [e["input"] for e in errors() if isinstance(e.get("input"), str)]
    except (TypeError, KeyError, AttributeError):
        return ""
    if not given or (given[0] and given[0] in str(getattr(exc, "message", ""))):
        return ""
    shown = given[0] if len(given[0]) <= 60 else given[0][:57] + "..."
    return f", got {printable(repr(shown))}"


def usage_line(exc: Exception, command: str | None) -> str:
    """One line for a usage error: ``odinc: --option: message``."""
    ctx = getattr(exc, "ctx", None)
    cmd = command or (ctx.info_name if ctx is not None and ctx.parent is not None else None)
    see = f"; see odinc {cmd} --help" if cmd else "; see odinc --help"
    if isinstance(exc, click_exceptions.MissingParameter) and exc.param is not None:
        kind = "argument" if exc.param.param_type_name == "argument" else "option"
        return f"odinc: {_option_name(exc.param)}: missing {kind}{see}"
    if isinstance(exc, click_exceptions.BadParameter) and exc.param is not None:
        return f"odinc: {_option_name(exc.param)}: {_tidy(exc.message)}{_got(exc)}"
    if isinstance(exc, click_exceptions.NoSuchOption):
        hint = ""
        if exc.possibilities:
            hint = f" (did you mean {' or '.join(sorted(exc.possibilities))}?)"
        return f"odinc: {exc.option_name}: no such option{hint}{see}"
    if isinstance(exc, click_exceptions.BadOptionUsage):
        message = re.sub(r"^Option '[^']*' requires", "requires", _tidy(exc.message))
        return f"odinc: {exc.option_name}: {message}"
    message = _tidy(exc.format_message() if hasattr(exc, "format_message") else str(exc))
    match = re.match(r"No such command '(.*?)'(?:\. Did you mean (.*)\?)?$", message)
    if match:  # Typer lists its suggestions quoted: 'check', 'schema'
        close = re.findall(r"'([^']*)'", match.group(2) or "")
        hint = f" (did you mean {' or '.join(close)}?)" if close else ""
        return f"odinc: {match.group(1)}: no such command{hint}; see odinc --help"
    match = re.match(r"Got unexpected extra argument\S* \((.*)\)", message)
    if match:
        return f"odinc: {match.group(1)}: unexpected extra argument{see}"
    return f"odinc: {message[:1].lower() + message[1:]}"


class OdincGroup(TyperGroup):
    """The app's group: parses as Typer does, and reports usage errors in one line."""

    def main(self, args: Any = None, prog_name: Any = None, complete_var: Any = None,
             standalone_mode: bool = True, windows_expand_args: bool = True, **extra: Any) -> Any:
        try:
            rv = super().main(args=args, prog_name=prog_name, complete_var=complete_var,
                              standalone_mode=False, windows_expand_args=windows_expand_args,
                              **extra)
        except click_exceptions.NoArgsIsHelpError as exc:  # `odinc`, `odinc table`: the help
            typer.echo(exc.format_message(), err=True)
            code = exc.exit_code
        except click_exceptions.UsageError as exc:
            typer.echo(usage_line(exc, None), err=True)
            code = USAGE_EXIT
        except click_exceptions.ClickException as exc:
            typer.echo(f"odinc: {_tidy(exc.format_message())}", err=True)
            code = exc.exit_code
        except typer.Abort:
            typer.echo("interrupted", err=True)
            code = 130
        else:
            code = rv if isinstance(rv, int) else 0
        if not standalone_mode:
            return code
        sys.exit(code)
