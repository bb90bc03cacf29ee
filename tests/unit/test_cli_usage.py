"""odinc.cli.usage: plain ``--help`` (OdincCommand), usage errors in one line on stderr,
exit 2 (OdincGroup, usage_line, _tidy), and OptionError."""

from __future__ import annotations

from typing import Annotated

import pytest
import typer
from conftest import PAPER
from conftest import OdincRunner as CliRunner
from typer._click import exceptions as click_exceptions  # Typer's vendored click

from odinc.cli.app import app
from odinc.cli.usage import USAGE_EXIT, OdincCommand, OdincGroup, OptionError, _tidy

runner = CliRunner()
EX1 = str(PAPER / "example1-surge.yaml")
COMMANDS = ("check", "schema", "table", "compile", "plan", "simulate", "verify")


@pytest.mark.parametrize("command", ("",) + COMMANDS)
def test_help_is_plain(command):
    args = [command, "--help"] if command else ["--help"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0 and r.stderr == ""
    text = r.stdout
    for placeholder in ("<bool>", "{", "<list[", "<path>", "<str>", "<int>", "<float>", "│", "╭"):
        assert placeholder not in text, (placeholder, text)
    assert max(len(line) for line in r.physical.stdout.splitlines()) <= 100
    usage = text.splitlines()[0]
    argument = {"": "COMMAND [ARGS]...", "schema": "", "verify": " MANIFEST",
                "check": " MISSION...", "compile": " MISSION..."}.get(command, " MISSION")
    assert usage.endswith(f"[OPTIONS]{argument}" if command else "[OPTIONS] COMMAND [ARGS]..."), usage


def test_no_arguments_prints_the_help():
    r = runner.invoke(app, [])
    assert r.exit_code == 2 and "Commands:" in r.stderr and "verify" in r.stderr


def test_the_arguments_come_first_by_their_metavar_then_the_options():
    """``check --help``: an "Arguments:" section naming MISSION... with its help, before
    "Options:"; a command without arguments (schema) has no such section."""
    text = runner.invoke(app, ["check", "--help"]).stdout
    arguments, options = text.index("\nArguments:\n"), text.index("\nOptions:\n")
    assert arguments < options
    assert text[arguments:options].split() == ["Arguments:", "MISSION...", "Mission", "files",
                                               "(YAML)."]
    assert "Arguments:" not in runner.invoke(app, ["schema", "--help"]).stdout


@pytest.mark.parametrize("args, line", [
    (["table", EX1, "--format", "xml"], "odinc: --format: 'xml' is not one of text, csv, json"),
    (["simulate", EX1, "-c", "pcw"], "odinc: --control: 'pcw' is not one of continuous, pwc, thrusters"),
    (["tabel"], "odinc: tabel: no such command (did you mean table?); see odinc --help"),
    (["chek"], "odinc: chek: no such command (did you mean check or schema?); see odinc --help"),
    (["xyzzy"], "odinc: xyzzy: no such command; see odinc --help"),
    (["check", EX1, "--allow-saturaton"], ("odinc: --allow-saturaton: no such option (did you "
     "mean --allow-deviation or --allow-saturation?); see odinc check --help")),
    (["table", EX1, "-x"], "odinc: -x: no such option; see odinc table --help"),
    (["--nope"], "odinc: --nope: no such option; see odinc --help"),
    (["table"], "odinc: MISSION: missing argument; see odinc table --help"),
    (["compile"], "odinc: MISSION...: missing argument; see odinc compile --help"),
    (["verify"], "odinc: MANIFEST: missing argument; see odinc verify --help"),
    (["simulate", EX1, "--seed"], "odinc: --seed: requires an argument"),
    (["table", EX1, "extra", "more"], ("odinc: extra more: unexpected extra argument; "
     "see odinc table --help")),
    (["schema", "x"], "odinc: x: unexpected extra argument; see odinc schema --help"),
    (["simulate", EX1, "--monte-carlo", "x"], "odinc: --monte-carlo: expected a whole number, got 'x'"),
    (["table", EX1, "--workers", "1.5"], "odinc: --workers: expected a whole number, got '1.5'"),
    (["simulate", EX1, "--tolerance-m", "abc"], "odinc: --tolerance-m: expected a number, got 'abc'"),
])
def test_a_usage_error_is_one_line_naming_the_option_exit_2(args, line):
    """Each kind of click usage error as odinc says it: the option or argument first, no
    quotes around choices, no full stop, a pointer to the command's help where it helps;
    nothing on stdout, nothing compiled (the mission is never read)."""
    r = runner.invoke(app, args)
    assert (r.exit_code, r.stderr, r.stdout) == (USAGE_EXIT, line + "\n", "")


@pytest.mark.parametrize("message, tidy", [
    ("Value error, spacing must be positive.", "spacing must be positive"),
    ("  Input should be a valid integer, unable to parse string as an integer ",
     "expected a whole number"),
    ("Input should be a valid number, unable to parse string as a number", "expected a number"),
    ("'x' is not one of 'a', 'b c', 'd'.", "'x' is not one of a, b c, d"),
    ("already tidy", "already tidy"),
])
def test_tidy_puts_click_and_pydantic_messages_in_odincs_style(message, tidy):
    assert _tidy(message) == tidy


def test_an_option_error_reads_option_colon_message():
    exc = OptionError("--workers", "expected a number of processes in [1, 64], got 0")
    assert str(exc) == "--workers: expected a number of processes in [1, 64], got 0"


def _group(go) -> typer.Typer:
    """An app of odinc's classes whose one command ``go`` is the function ``go``."""
    demo = typer.Typer(cls=OdincGroup, add_completion=False, rich_markup_mode=None)

    @demo.callback()
    def _main() -> None:
        """A group, so that ``go`` is a subcommand as odinc's are."""

    demo.command("go", cls=OdincCommand)(go)
    return demo


def _raising(raised: BaseException):
    def go() -> None:
        raise raised

    return go


@pytest.mark.parametrize("raised, code, line", [
    (typer.Abort(), 130, "interrupted"),
    (click_exceptions.ClickException("Something broke."), 1, "odinc: Something broke"),
    (click_exceptions.UsageError("Bad usage here."), USAGE_EXIT, "odinc: bad usage here"),
])
def test_the_group_turns_other_click_errors_into_one_line(raised, code, line):
    """Ctrl-C at a click prompt (Abort) is "interrupted", exit 130; any other ClickException
    is ``odinc: MESSAGE`` (tidied) with its own exit code; a usage error of no kind odinc
    knows is ``odinc: message`` (lower case, as odinc's messages are), exit 2."""
    r = runner.invoke(_group(_raising(raised)), ["go"])
    assert (r.exit_code, r.stderr) == (code, line + "\n")


def test_an_argument_without_a_metavar_and_a_required_option():
    """A variadic argument with no metavar is named NAMES... in the usage line and the
    help, an optional one [LABEL]; a required option missing is "missing option"."""
    def go(names: list[str], label: Annotated[str | None, typer.Argument()] = None,
           level: Annotated[int, typer.Option("--level", "-l")] = ...) -> None:  # type: ignore[assignment]
        """Demo."""

    demo = _group(go)
    text = runner.invoke(demo, ["go", "--help"]).stdout
    assert text.splitlines()[0].endswith(" go [OPTIONS] NAMES... [LABEL]"), text
    assert "  NAMES..." in text and "  LABEL" in text
    r = runner.invoke(demo, ["go", "a", "b"])
    assert r.exit_code == USAGE_EXIT
    assert r.stderr == "odinc: --level: missing option; see odinc go --help\n"


def test_outside_standalone_mode_the_group_returns_the_exit_code(capsys):
    """``main(standalone_mode=False)`` returns the code instead of exiting: 0 for a command
    that ran, 2 for a usage error (said on stderr all the same)."""
    from typer.main import get_command

    group = get_command(app)
    assert isinstance(group, OdincGroup)
    assert group.main(["tabel"], prog_name="odinc", standalone_mode=False) == USAGE_EXIT
    assert capsys.readouterr().err.startswith("odinc: tabel: no such command")
    assert group.main(["schema"], prog_name="odinc", standalone_mode=False) == 0
    with pytest.raises(SystemExit) as info:
        group.main(["tabel"], prog_name="odinc")
    assert info.value.code == USAGE_EXIT


_EMPTY_DIR = ("an empty directory (an unset variable?); give one, or . for the current "
              "directory")
_EMPTY_FILE = "an empty file name (an unset variable?)"


@pytest.mark.parametrize("args, line", [
    (["compile", EX1, "-o", ""], f"odinc: --out-dir: {_EMPTY_DIR}"),
    (["compile", EX1, "--out-dir="], f"odinc: --out-dir: {_EMPTY_DIR}"),
    (["compile", EX1, "--format", "json", "--out-dir", ""], f"odinc: --out-dir: {_EMPTY_DIR}"),
    (["compile", "", EX1], f"odinc: MISSION...: {_EMPTY_FILE}"),
    (["check", EX1, "--", ""], f"odinc: MISSION...: {_EMPTY_FILE}"),
    (["table", ""], f"odinc: MISSION: {_EMPTY_FILE}"),
    (["simulate", EX1, "--csv", ""], f"odinc: --csv: {_EMPTY_FILE}"),
    (["simulate", EX1, "--plot="], f"odinc: --plot: {_EMPTY_FILE}"),
    (["simulate", EX1, "--monte-carlo", "2", "--mc-csv", ""], f"odinc: --mc-csv: {_EMPTY_FILE}"),
    (["plan", EX1, "--coverage-plot", ""], f"odinc: --coverage-plot: {_EMPTY_FILE}"),
    (["verify", ""], f"odinc: MANIFEST: {_EMPTY_FILE}"),
    (["verify", "x.manifest.json", "--mission", ""], f"odinc: --mission: {_EMPTY_FILE}"),
])
def test_an_empty_path_is_refused_not_taken_for_the_current_directory(args, line, tmp_path,
                                                                     monkeypatch):
    """Typer turns an empty value into ``Path("")``, which is ``.``: ``-o "$OUT"`` with OUT
    unset wrote every output into the current directory, ``--csv ''`` called it "a
    directory, not a regular file", ``check ''`` ".: is a directory". Each is a usage
    error naming the option, and nothing is written (found by an attack)."""
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, args)
    assert (r.exit_code, r.stderr, r.stdout) == (USAGE_EXIT, line + "\n", "")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args", [
    ["check", EX1, "--executor", ""],  # an empty executor is the local one (documented)
    ["check", EX1, "--workers=1", "--lost-dof", "refuse"],
])
def test_an_empty_value_of_an_option_that_is_no_path_is_that_options_business(args):
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.stderr


def test_the_scan_follows_clicks_parsing():
    """A value that looks empty only to a naive scan: the value of a non-path option, a word
    after an option's ``=``, an option's value that starts with a dash."""
    from typer.main import get_command

    from odinc.cli.usage import empty_path

    params = get_command(app).commands["simulate"].params  # type: ignore[attr-defined]
    assert empty_path(params, [EX1, "--yaw-offset-deg", "-5", "--executor", ""]) is None
    assert empty_path(params, [EX1, "--csv=a.csv", "--plot", "b.png"]) is None
    found = empty_path(params, [EX1, "--yaw-offset-deg", "-5", "--csv", ""])
    assert found is not None and found[1] == "--csv"
    assert empty_path(params, [EX1, "--csv"]) is None  # click says "requires an argument"
    assert empty_path(params, [EX1, "--bogus", ""]) is None  # click says "no such option"
    r = runner.invoke(app, ["check", EX1, "--bogus", ""])
    assert r.exit_code == USAGE_EXIT and r.stderr.startswith("odinc: --bogus: no such option")


def test_help_wins_over_an_empty_path():
    """``compile -o '' --help`` shows the help, as click does for any other bad value
    (found by a review); after ``--`` a ``--help`` is a file name."""
    r = runner.invoke(app, ["compile", "-o", "", "--help"])
    assert r.exit_code == 0 and r.stdout.startswith("Usage: ")
    r = runner.invoke(app, ["check", "--", "", "--help"])
    assert (r.exit_code, r.stderr) == (USAGE_EXIT, f"odinc: MISSION...: {_EMPTY_FILE}\n")


@pytest.mark.parametrize("args, line", [
    (["simulate", EX1, "--feedback", "depth", "--feedback", "yaw"],
     "odinc: --feedback: given twice ('depth', then 'yaw'); give it once"),
    (["simulate", EX1, "--csv", "a1.csv", "--csv=a2.csv"],
     "odinc: --csv: given twice ('a1.csv', then 'a2.csv'); give it once"),
    (["simulate", EX1, "--current-m-s", "0.1,0,0", "--current-m-s", "0.2,0,0"],
     "odinc: --current-m-s: given twice ('0.1,0,0', then '0.2,0,0'); give it once"),
    (["compile", EX1, "-o", "d1", "-o", "d2"],
     "odinc: --out-dir: given twice ('d1', then 'd2'); give it once"),
    (["table", EX1, "--format", "csv", "--format", "json"],
     "odinc: --format: given twice ('csv', then 'json'); give it once"),
])
def test_an_option_given_twice_is_refused_not_the_first_value_dropped(args, line, tmp_path,
                                                                     monkeypatch):
    """click keeps an option's last value and drops the earlier ones silently: ``--csv
    a1.csv --csv a2.csv`` wrote a2.csv alone, ``--feedback depth --feedback yaw`` flew the
    yaw loop alone (found by an attack). A usage error naming both values, nothing
    written; a repeated flag says the same thing twice and is accepted."""
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, args)
    assert (r.exit_code, r.stderr, r.stdout) == (USAGE_EXIT, line + "\n", "")
    assert list(tmp_path.iterdir()) == []
    r = runner.invoke(app, ["check", EX1, "--allow-deviation", "--allow-deviation"])
    assert r.exit_code == 0, r.stderr


def test_help_by_either_name_wins_and_a_missing_value_is_clicks_to_say():
    """``-h`` is a help option as ``--help`` is: it wins over a repeated option and an empty
    path (only ``--help`` did); a value missing at the end is "requires an argument", not a
    repetition of a placeholder (found by a review)."""
    for args in (["table", EX1, "-f", "text", "-f", "json", "-h"],
                 ["simulate", EX1, "--csv", "", "-h"]):
        r = runner.invoke(app, args)
        assert r.exit_code == 0 and r.stdout.startswith("Usage: "), r.stderr
    r = runner.invoke(app, ["table", EX1, "-f", "json", "-f"])
    assert r.exit_code == USAGE_EXIT and r.stderr == "odinc: -f: requires an argument\n"
