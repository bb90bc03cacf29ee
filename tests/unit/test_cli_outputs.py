"""odinc.cli.outputs: the files a command writes: refused before any work when they
cannot be (not a regular file, not a .png), written all or none, a failed write reported
in one line with its exit code (2: the path given; 4: the environment), the coverage plot
of one mission."""

from __future__ import annotations

import errno
import os
from types import SimpleNamespace

import pytest
import typer
from conftest import PAPER, unwrapped

from odinc.cli.outputs import (
    coverage_plot_file,
    png_option,
    refuse_not_regular,
    write_failure,
    write_files,
)
from odinc.errors import ENVIRONMENT_EXIT, MissionError
from odinc.mission.load import load_mission
from odinc.report.atomic import DirectoryInTheWayError, NotRegularFileError

NOT_REGULAR = "not a regular file; odinc replaces only regular files"


def _exit(capsys, call, *args) -> tuple[int, str]:
    """The exit code ``call(*args)`` raises and what it printed on stderr (nothing on
    stdout), its lines as logical lines (:func:`conftest.unwrapped`: the 100-column fit
    breaks a long temporary path's line)."""
    with pytest.raises(typer.Exit) as info:
        call(*args)
    captured = capsys.readouterr()
    assert captured.out == ""
    return info.value.exit_code, unwrapped(captured.err)


@pytest.mark.parametrize("code", ["ENOTDIR", "EISDIR", "ENAMETOOLONG", "ELOOP", "EINVAL", "EEXIST"])
def test_a_path_that_cannot_hold_the_file_is_the_users_exit_2(capsys, code):
    number = getattr(errno, code)
    exit_ = write_failure(OSError(number, os.strerror(number), "/o/m.upload.csv"), "-o", "/o")
    assert exit_.exit_code == 2
    assert capsys.readouterr().err == (f"/o/m.upload.csv: -o: cannot write the outputs there: "
                                       f"{os.strerror(number)}\n")


@pytest.mark.parametrize("code", ["ENOSPC", "EROFS", "EACCES", "EIO", "EDQUOT"])
def test_a_disk_that_fails_is_the_environments_exit_4(capsys, code):
    number = getattr(errno, code)
    exit_ = write_failure(OSError(number, os.strerror(number), "/o/m.plan.json"), "-o", "/o")
    assert exit_.exit_code == ENVIRONMENT_EXIT
    assert capsys.readouterr().err == (f"/o/m.plan.json: the environment failed: cannot write "
                                       f"it: {os.strerror(number)}\n")


def test_a_not_regular_target_is_named_with_its_option_and_an_unnamed_error_with_the_fallback(
        capsys):
    """NotRegularFileError (and its directory subclass) says what the path is, after the
    option that named it; an error without a filename names the fallback (the files)."""
    fifo = NotRegularFileError(errno.EEXIST, f"is a FIFO, {NOT_REGULAR}", "p.png")
    assert write_failure(fifo, "--plot", "x").exit_code == 2
    assert capsys.readouterr().err == f"p.png: --plot: is a FIFO, {NOT_REGULAR}\n"
    folder = DirectoryInTheWayError(errno.EISDIR, f"is a directory, {NOT_REGULAR}", "d.csv")
    assert write_failure(folder, "--csv", "x").exit_code == 2
    assert capsys.readouterr().err == f"d.csv: --csv: is a directory, {NOT_REGULAR}\n"
    assert write_failure(OSError(errno.ENOSPC, "No space left on device"), "-o",
                         "a.csv, b.png").exit_code == ENVIRONMENT_EXIT
    assert capsys.readouterr().err.startswith("a.csv, b.png: the environment failed: ")


def test_refuse_not_regular_lets_new_regular_and_linked_paths_through(tmp_path, capsys):
    (tmp_path / "old.csv").write_text("x\n")
    (tmp_path / "link.csv").symlink_to(tmp_path / "nowhere")
    for path in (None, tmp_path / "new.csv", tmp_path / "old.csv", tmp_path / "link.csv"):
        refuse_not_regular("-o", path)
    assert capsys.readouterr() == ("", "")


@pytest.mark.parametrize("kind", ["fifo", "directory"])
def test_refuse_not_regular_exits_2_at_once_naming_the_path_and_the_option(tmp_path, capsys,
                                                                           kind):
    path = tmp_path / "m.plan.json"
    os.mkfifo(path) if kind == "fifo" else path.mkdir()
    what = "a FIFO" if kind == "fifo" else "a directory"
    assert _exit(capsys, refuse_not_regular, "-o", path) == (
        2, f"{path}: -o: is {what}, {NOT_REGULAR}\n")


def test_png_option_wants_a_png_that_can_be_replaced(tmp_path, capsys):
    png_option("--plot", None)
    png_option("--plot", tmp_path / "FIG.PNG")
    assert capsys.readouterr() == ("", "")
    assert _exit(capsys, png_option, "--plot", tmp_path / "fig.jpg") == (
        2, f"odinc: --plot: expected a file name ending in .png, got '{tmp_path / 'fig.jpg'}'\n")
    (tmp_path / "d.png").mkdir()
    assert _exit(capsys, png_option, "--coverage-plot", tmp_path / "d.png") == (
        2, f"{tmp_path / 'd.png'}: --coverage-plot: is a directory, {NOT_REGULAR}\n")


def test_write_files_writes_all_and_announces_each_in_order(tmp_path, capsys):
    files = {tmp_path / "sub" / "b.csv": "t_s\n0\n", tmp_path / "a.png": b"\x89PNG"}
    write_files(files, announce=True)
    assert (tmp_path / "sub" / "b.csv").read_text() == "t_s\n0\n"
    assert (tmp_path / "a.png").read_bytes() == b"\x89PNG"
    assert capsys.readouterr().out == (f"  wrote {tmp_path / 'sub' / 'b.csv'}\n"
                                       f"  wrote {tmp_path / 'a.png'}\n")
    write_files({tmp_path / "c.csv": "x\n"}, announce=False)
    assert (tmp_path / "c.csv").exists() and capsys.readouterr().out == ""


def test_a_failed_write_writes_nothing_and_names_the_files_option(tmp_path, capsys):
    """One file of two cannot be written (a FIFO at its name): neither is, and the line
    names it with its option from ``options`` (``--plot`` when unlisted)."""
    os.mkfifo(tmp_path / "b.csv")
    files = {tmp_path / "a.png": b"png", tmp_path / "b.csv": "x\n"}
    code, err = _exit(capsys, write_files, files, True, {str(tmp_path / "b.csv"): "--csv"})
    assert (code, err) == (2, f"{tmp_path / 'b.csv'}: --csv: is a FIFO, {NOT_REGULAR}\n")
    assert not (tmp_path / "a.png").exists()
    code, err = _exit(capsys, write_files, files, True)
    assert (code, err) == (2, f"{tmp_path / 'b.csv'}: --plot: is a FIFO, {NOT_REGULAR}\n")


def test_the_coverage_plot_is_of_one_mission_with_a_bulb(tmp_path, capsys, monkeypatch):
    """No --coverage-plot: no file. Not a .png, or two missions: exit 2. A mission without a bulb: a
    MissionError at the file. A directory that cannot be (a file in the way): refused
    before drawing, naming the plot. Else the PNG of the mission's survey under its name."""
    from odinc.report import plots

    loaded = load_mission(PAPER / "example1-surge.yaml")
    no_bulb = SimpleNamespace(survey=None)
    assert coverage_plot_file(None, [(loaded, no_bulb)]) == {}
    jpg = tmp_path / "c.jpg"  # the name is checked first, whatever the missions
    assert _exit(capsys, coverage_plot_file, jpg, [(loaded, no_bulb)] * 2) == (
        2, f"odinc: --coverage-plot: expected a file name ending in .png, got '{jpg}'\n")
    plot = tmp_path / "c.png"
    assert _exit(capsys, coverage_plot_file, plot, [(loaded, no_bulb)] * 2) == (
        2, "odinc: --coverage-plot: takes exactly one mission, got 2\n")
    with pytest.raises(MissionError) as info:
        coverage_plot_file(plot, [(loaded, no_bulb)])
    (problem,) = info.value.problems
    assert str(problem).startswith(f"{PAPER / 'example1-surge.yaml'}:") and problem.message == (
        "--coverage-plot: the mission has no 'bulb:' section, so there is no coverage to plot")
    survey = object()
    (tmp_path / "file").write_text("")
    with pytest.raises(NotADirectoryError) as blocked:
        coverage_plot_file(tmp_path / "file" / "deeper" / "c.png", [(loaded, SimpleNamespace(
            survey=survey))])
    assert blocked.value.errno == errno.ENOTDIR
    assert blocked.value.filename == str(tmp_path / "file" / "deeper" / "c.png")
    drawn = []
    monkeypatch.setattr(plots, "coverage_plot_png", lambda s, name: drawn.append((s, name)) or b"P")
    assert coverage_plot_file(plot, [(loaded, SimpleNamespace(survey=survey))]) == {plot: b"P"}
    assert drawn == [(survey, "example1-surge")]


def test_a_coverage_plot_without_a_bulb_is_refused_before_the_compile(tmp_path):
    """`compile SATURATING.yaml --coverage-plot c.png` printed only the saturation (exit 1):
    the bad option, found after the compile, was hidden behind the mission that cannot be
    flown. Refused as the mission is loaded (exit 2, at the file), for compile and plan
    alike, and so are two missions for one plot; nothing is written."""
    from conftest import invoke_app

    sat = tmp_path / "sat.yaml"
    sat.write_text("odinc: 1\nvehicle: odin\nstart: {position_m: [0, 0, 2]}\n"
                   "discretise: {method: impulse}\n"
                   "legs:\n  - {kind: translate, delta_m: [3, 0, 0], duration_s: 3}\n")
    plot, out = tmp_path / "c.png", tmp_path / "out"
    message = "--coverage-plot: the mission has no 'bulb:' section, so there is no coverage to plot"
    for args in (["compile", sat, "--coverage-plot", plot, "-o", out],
                 ["plan", sat, "--coverage-plot", plot]):
        r = invoke_app(args)
        assert r.exit_code == 2, r.output
        assert unwrapped(r.stderr).splitlines() == [f"{sat}:1:1: {message}"]
    r = invoke_app(["compile", sat, PAPER / "example1-surge.yaml", "--coverage-plot", plot,
                    "-o", out])
    assert r.exit_code == 2 and r.stderr == "odinc: --coverage-plot: takes exactly one mission, got 2\n"
    assert not plot.exists() and not out.exists()


def test_every_file_written_is_announced_in_every_format(tmp_path):
    """README: every file a command writes is announced. With --format json the document's
    `wrote` lists them (stdout is the document alone), with `table -f csv` stderr says
    `  wrote FILE`; before, neither said anything of the files."""
    import json

    from conftest import invoke_app

    m = PAPER / "example1-surge.yaml"
    png, csv = tmp_path / "t.png", tmp_path / "s.csv"
    r = invoke_app(["table", m, "-f", "json", "--plot", png])
    assert r.exit_code == 0 and json.loads(r.stdout)["wrote"] == [str(png)]
    r = invoke_app(["table", m, "-f", "csv", "--plot", png])
    assert r.exit_code == 0 and r.stderr == f"  wrote {png}\n" and "wrote" not in r.stdout
    r = invoke_app(["table", m, "-f", "json"])
    assert "wrote" not in json.loads(r.stdout)  # nothing written, no key
    r = invoke_app(["simulate", m, "-f", "json", "--csv", csv, "--plot", png])
    assert r.exit_code == 0 and json.loads(r.stdout)["wrote"] == [str(csv), str(png)]
    r = invoke_app(["plan", m, "-f", "json", "--plot", png])
    assert r.exit_code == 0 and json.loads(r.stdout)["wrote"] == [str(png)]
    out = tmp_path / "out"
    r = invoke_app(["compile", m, "-o", out, "-f", "json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["wrote"] == [
        str(out / f"example1-surge.{ext}") for ext in
        ("upload.csv", "thrusters.csv", "reference.csv", "plan.json", "manifest.json")]
    assert all(os.path.exists(p) for p in json.loads(r.stdout)["wrote"])


def test_a_file_where_a_directory_goes_is_named(tmp_path, capsys):
    """``--plot afile/x.png`` with ``afile`` a regular file: mkdir's "File exists" read as
    if x.png existed (found by an attack); the line names the file in the way."""
    (tmp_path / "afile").write_text("")
    target = tmp_path / "afile" / "sub" / "x.png"
    exit_ = write_failure(OSError(errno.EEXIST, os.strerror(errno.EEXIST), str(target)),
                          "--plot", target)
    assert exit_.exit_code == 2
    assert unwrapped(capsys.readouterr().err) == (
        f"{target}: --plot: cannot write the outputs there: {tmp_path / 'afile'} is a file, "
        "not a directory\n")
