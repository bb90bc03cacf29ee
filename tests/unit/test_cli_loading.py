"""odinc.cli.loading: load_and_compile, a mission loaded and compiled for a command: the
overrides of --method, --lost-dof and plan's preview, the hook between loading and
compiling, the errors located in the file, the progress bar of a shooting fit."""

from __future__ import annotations

import io

import pytest

from odinc.cli import progress
from odinc.cli.loading import load_and_compile
from odinc.cli.options import LostDof, Method
from odinc.compiler import pipeline
from odinc.errors import EnvironmentFailure, InfeasibleError, MissionError, Problem

#: One surge leg, the file's default method (shooting) unless ``{method}`` says otherwise.
SURGE = ("odinc: 1\nname: surge\nvehicle: odin\n{extra}"
         "legs:\n  - {{kind: translate, delta_m: [1, 0, 0], duration_s: 10}}\n")
IMPULSE = "discretise: {method: impulse}\n"
H1_H3 = "thrusters: {preset: odin8, failed: [H1, H3]}\n"


def _file(tmp_path, extra: str = ""):
    path = tmp_path / "surge.yaml"
    path.write_text(SURGE.format(extra=extra))
    return path


@pytest.fixture
def calls(monkeypatch):
    """compile_mission replaced by a recorder: the mission and keywords of each call, and
    then what ``calls.effect(mission, kwargs)`` does (raise, or return a stand-in)."""
    class Calls(list):
        effect = None

    record = Calls()

    def compile_mission(mission, **kwargs):
        record.append((mission, kwargs))
        return record.effect(mission, kwargs) if record.effect else "compiled"

    monkeypatch.setattr(pipeline, "compile_mission", compile_mission)
    return record


def test_the_preview_and_method_impulse_compile_a_shooting_file_with_eq_18(tmp_path):
    """A file that asks for the fit (shooting, the default), compiled: with ``fit=False``
    (plan's preview) or ``--method impulse``, the Eq. 18 schedule, the loaded mission
    unchanged; the preview's mission keeps its method (it is planned as for the fit)."""
    shooting = _file(tmp_path)
    loaded, compiled = load_and_compile(shooting, coverage=False, fit=False)
    assert loaded.mission.discretise.method == "shooting" and compiled.method == "impulse"
    assert compiled.shooting is None and compiled.mission.discretise.method == "shooting"
    assert load_and_compile(shooting, coverage=False, method=Method.impulse)[1].method == "impulse"


@pytest.mark.parametrize("extra, method, fit, compiled", [
    ("", None, True, "shooting"), ("", None, False, "shooting"),
    ("", Method.impulse, True, "impulse"), ("", Method.shooting, False, "shooting"),
    (IMPULSE, None, True, "impulse"), (IMPULSE, Method.shooting, True, "shooting"),
    (IMPULSE, Method.shooting, False, "shooting"), (IMPULSE, None, False, "impulse"),
])
def test_the_method_compiled_is_the_option_else_the_files_and_never_a_fit_in_a_preview(
        tmp_path, calls, extra, method, fit, compiled):
    """``--method`` replaces the file's ``discretise.method``; without ``fit`` (plan's
    preview) compile_mission is told not to fit (``fit=False``: it plans as for the method,
    and gives the Eq. 18 schedule), whoever asked for the method."""
    load_and_compile(_file(tmp_path, extra), method=method, fit=fit)
    ((mission, kwargs),) = calls
    assert mission.discretise.method == compiled and kwargs["fit"] is fit


def test_a_refusal_of_the_compiler_is_located_at_the_legs(tmp_path):
    """H1 and H3 failed, the mission says nothing (lost_dof: refuse): the InfeasibleError
    of the surge comes back located at the legs in the file."""
    path = _file(tmp_path, IMPULSE + H1_H3)
    with pytest.raises(InfeasibleError) as info:
        load_and_compile(path, coverage=False)
    assert str(info.value).startswith(f"{path}:7:3: legs: ")


@pytest.mark.parametrize("option, mission", [(None, "refuse"), (LostDof.replan, "replan"),
                                             (LostDof.refuse, "refuse")])
def test_lost_dof_replaces_the_missions(tmp_path, calls, option, mission):
    """``--lost-dof`` in place of the file's ``lost_dof`` (here ``refuse``, the default, or
    ``replan`` written in the file)."""
    load_and_compile(_file(tmp_path, IMPULSE + H1_H3), lost_dof=option)
    load_and_compile(_file(tmp_path, IMPULSE + H1_H3 + "lost_dof: replan\n"), lost_dof=option)
    assert [m.lost_dof for m, _ in calls] == [mission, "replan" if option is None else mission]


def test_samples_and_allocate_are_passed_on(tmp_path):
    """Without samples only the thrust summary (no per-sample thrusts); without allocate,
    neither."""
    path = _file(tmp_path, IMPULSE)
    _, summary_only = load_and_compile(path, coverage=False, samples=False)
    assert summary_only.thrusts is None and summary_only.thrust_summary is not None
    _, neither = load_and_compile(path, coverage=False, allocate=False)
    assert neither.thrusts is None and neither.thrust_summary is None


def test_the_hook_runs_after_loading_and_before_compiling(tmp_path, calls):
    """``before(loaded)`` sees the loaded mission; when it refuses, nothing is compiled.
    The keywords reach compile_mission as given."""
    path = _file(tmp_path, IMPULSE)
    seen = []
    loaded, compiled = load_and_compile(path, coverage=False, samples=False, workers=3,
                                        dask_address="tcp://h:1", reference=True,
                                        before=lambda l: seen.append((l.name, len(calls))))
    assert seen == [("surge", 0)] and compiled == "compiled" and loaded.name == "surge"
    ((_, kwargs),) = calls
    assert kwargs == {"coverage": False, "samples": False, "allocate": True, "progress": None,
                      "workers": 3, "dask_address": "tcp://h:1", "reference": True, "fit": True}

    def refuse(loaded):
        raise MissionError("no")

    with pytest.raises(MissionError):
        load_and_compile(path, before=refuse)
    assert len(calls) == 1


def test_a_compilers_mission_error_is_located_at_its_field(tmp_path, calls):
    path = _file(tmp_path, IMPULSE)

    def fail(mission, kwargs):
        raise MissionError([Problem(("legs", 0, "delta_m"), "too far"), Problem((), "whole")])

    calls.effect = fail
    with pytest.raises(MissionError) as info:
        load_and_compile(path)
    assert [str(p) for p in info.value.problems] == [f"{path}:6:32: legs[0].delta_m: too far",
                                                     f"{path}:1:1: whole"]


def test_an_unreachable_dask_scheduler_is_the_environments_failure_naming_the_address(
        tmp_path, calls):
    """distributed raises OSError when it cannot connect: with --executor that is the
    cluster failing, the environment's (exit 4, naming the address; it was exit 2 until two
    attacks expected 4); without, the OSError goes on (exit 4 at the boundary, naming the
    resource)."""
    path = _file(tmp_path, IMPULSE)

    def fail(mission, kwargs):
        raise OSError("Timed out trying to connect")

    calls.effect = fail
    with pytest.raises(EnvironmentFailure) as info:
        load_and_compile(path, dask_address="tcp://sched:8786")
    assert info.value.exit_code == 4
    assert str(info.value) == ("odinc: --executor: cannot reach the Dask scheduler at "
                               "tcp://sched:8786: Timed out trying to connect")
    with pytest.raises(OSError, match="Timed out") as local:
        load_and_compile(path)
    assert not isinstance(local.value, EnvironmentFailure)


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_shooting_fit_gets_a_progress_bar_on_a_terminal_cleared_even_on_error(
        tmp_path, calls, monkeypatch):
    """On a terminal, a shooting mission's compile gets a bar labelled with the file's name,
    and the bar is cleared when the compile ends, by an error too; an impulse mission, or
    a pipe, gets none."""
    terminal = _Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    monkeypatch.setattr(progress, "DELAY_S", 0.0)

    def fail(mission, kwargs):
        kwargs["progress"](0.5, 1, 2)
        raise MissionError("stopped")

    calls.effect = fail
    with pytest.raises(MissionError):
        load_and_compile(_file(tmp_path))
    bar = calls[-1][1]["progress"]
    assert bar.label == "surge.yaml: shooting fit" and bar.stream is terminal
    assert "surge.yaml: shooting fit [############" in terminal.getvalue()
    assert terminal.getvalue().endswith("\r\033[K") and not bar.drawn
    calls.effect = None
    load_and_compile(_file(tmp_path, IMPULSE))
    assert calls[-1][1]["progress"] is None
    monkeypatch.setattr("sys.stderr", io.StringIO())
    load_and_compile(_file(tmp_path))
    assert calls[-1][1]["progress"] is None


def test_the_allocator_is_tuned_before_the_mission_is_read(tmp_path, monkeypatch, calls):
    from odinc.cli import malloc

    order = []
    monkeypatch.setattr(malloc, "tune_allocator", lambda: order.append("tuned"))
    load_and_compile(_file(tmp_path, IMPULSE), before=lambda loaded: order.append("loaded"))
    assert order == ["tuned", "loaded"]
