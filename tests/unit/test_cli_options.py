"""odinc.cli.options: the shared options' values and the parsing of option values
(parallel_options, png_path, numbers, check_range), each refusal an OptionError that the
user reads as ``odinc: --option: message``."""

from __future__ import annotations

import enum
import importlib.util
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.cli import options
from odinc.cli.options import (
    MAX_WORKERS,
    ControlKind,
    LostDof,
    Method,
    ReportFormat,
    TableFormat,
    Uncertainty,
    check_range,
    numbers,
    parallel_options,
    png_path,
)
from odinc.cli.usage import OptionError


def _refused(call, *args, **kwargs) -> str:
    """The text of the OptionError that ``call(*args, **kwargs)`` raises."""
    with pytest.raises(OptionError) as info:
        call(*args, **kwargs)
    return str(info.value)


@pytest.mark.parametrize("choice, values", [
    (TableFormat, ["text", "csv", "json"]), (ReportFormat, ["text", "json"]),
    (Method, ["impulse", "shooting"]), (LostDof, ["refuse", "replan"]),
    (ControlKind, ["continuous", "pwc", "thrusters"]), (Uncertainty, ["pool", "harbour", "none"]),
])
def test_each_choice_is_its_names_as_strings(choice, values):
    """A member's value is its name (the word on the command line, what the compiler and
    the mission take): ``Method.shooting.value == "shooting"``, a str, in declared order."""
    assert [m.value for m in choice] == values == [m.name for m in choice]
    assert all(isinstance(m, str) and m == m.value for m in choice)
    assert issubclass(choice, enum.Enum)


def test_the_uncertainty_choices_are_the_presets():
    from odinc.integrate.defaults import UNCERTAINTY_PRESETS

    assert [m.value for m in Uncertainty] == list(UNCERTAINTY_PRESETS)


@pytest.mark.parametrize("workers", [1, 7, MAX_WORKERS])
def test_parallel_options_pass_a_number_of_workers_and_local(workers):
    assert parallel_options(workers, None) == (workers, None)
    assert parallel_options(workers, "local") == (workers, None)


@pytest.mark.parametrize("workers", [0, -1, MAX_WORKERS + 1])
def test_parallel_options_refuse_workers_out_of_range(workers):
    assert _refused(parallel_options, workers, None) == (
        f"--workers: expected a number of processes in [1, {MAX_WORKERS}], got {workers}")


@pytest.mark.parametrize("text, message", [
    ("tcp://h:1", "--executor: expected 'local' or dask://HOST:PORT, got 'tcp://h:1'"),
    *((bad, ("--executor: expected dask://HOST:PORT with a host name, an IPv4 address or "
             f"[an IPv6 one] and a port in 1..65535, got {bad!r}"))
      for bad in ("dask://h", "dask://h:0", "dask://tcp://h:8786")),
])
def test_parallel_options_refuse_a_bad_executor(text, message):
    assert _refused(parallel_options, 2, text) == message


def test_a_dask_executor_is_the_schedulers_tcp_address_and_needs_the_extra(monkeypatch):
    """``dask://HOST:PORT`` becomes ``tcp://HOST:PORT`` with distributed installed; without
    it, the option is refused before any work, naming the extra to install."""
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: object() if name == "distributed" else real(name, *a))
    assert parallel_options(3, "dask://sched.local:8786") == (3, "tcp://sched.local:8786")
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "distributed" else real(name, *a))
    assert _refused(parallel_options, 3, "dask://sched.local:8786") == (
        "--executor: needs the optional extra: pip install 'odinc[dask]'")


def test_png_path_takes_a_new_or_existing_png_that_is_not_the_mission(tmp_path):
    """None stays None; a new or an existing regular ``.png`` (any case of the suffix) is
    the path; anything else is refused with what was given."""
    mission = tmp_path / "m.yaml"
    mission.write_text("odinc: 1\n")
    assert png_path("--plot", None, mission) is None
    assert png_path("--plot", tmp_path / "new.png", mission) == tmp_path / "new.png"
    (tmp_path / "old.PNG").write_bytes(b"old")
    assert png_path("--plot", tmp_path / "old.PNG", mission) == tmp_path / "old.PNG"
    assert _refused(png_path, "--plot", tmp_path / "x.jpg", mission) == (
        f"--plot: expected a file name ending in .png, got '{tmp_path / 'x.jpg'}'")
    (tmp_path / "d.png").mkdir()
    assert _refused(png_path, "--plot", tmp_path / "d.png", mission) == (
        f"--plot: {tmp_path / 'd.png'} is a directory, not a regular file; odinc replaces "
        "only regular files")


def test_png_path_refuses_the_mission_itself_by_any_name(tmp_path, monkeypatch):
    """The mission named ``m.png`` and given again through a relative path: refused (the
    plot would replace the mission)."""
    mission = tmp_path / "m.png"
    mission.write_text("odinc: 1\n")
    monkeypatch.chdir(tmp_path)
    assert _refused(png_path, "--coverage-plot", options.Path("sub/../m.png"), mission) == (
        "--coverage-plot: sub/../m.png is the mission file; choose another name")


@pytest.mark.parametrize("text, counts, values", [
    ("1", (1, 6), [1.0]),
    ("1,2,3,4,5,6", (1, 6), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
    ("-0.5, 2e-3,1E2", (3,), [-0.5, 0.002, 100.0]),
])
def test_numbers_parses_a_comma_list_of_an_allowed_count(text, counts, values):
    assert numbers(text, "--x", counts, "(what)") == values


@pytest.mark.parametrize("text, counts, expected", [
    ("1,2", (1, 6), "1 or 6 finite numbers"), ("1,,2", (3,), "3 finite numbers"),
    ("1,nan,2", (3,), "3 finite numbers"), ("inf", (1,), "1 finite number"),
    ("one", (1,), "1 finite number"), ("", (1,), "1 finite number"),
])
def test_numbers_refuses_a_wrong_count_and_what_is_not_a_finite_number(text, counts, expected):
    """The message says how many numbers the option takes ("number" alone for one) and
    what the user gave, quoted."""
    assert _refused(numbers, text, "--drag-scale", counts, "(factors)") == (
        f"--drag-scale: expected {expected} (factors) separated by commas, got {text!r}")


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=6))
def test_numbers_reads_back_what_repr_writes(values):
    """Any finite floats written with repr and joined by commas come back exactly."""
    assert numbers(",".join(map(repr, values)), "--x", (len(values),), "") == values


@pytest.mark.parametrize("value, lo, hi, lo_open, ok", [
    (0.0, 0.0, 1.0, False, True), (1.0, 0.0, 1.0, False, True), (0.0, 0.0, 1.0, True, False),
    (1e-300, 0.0, 1.0, True, True), (1.0000001, 0.0, 1.0, False, False),
    (-1e-12, 0.0, 1.0, False, False), (math.nan, 0.0, 1.0, False, False),
    (math.inf, 0.0, math.inf, False, False),
])
def test_check_range_is_closed_unless_lo_open_and_refuses_non_finite(value, lo, hi, lo_open, ok):
    """[lo, hi], or (lo, hi] with ``lo_open``; NaN and infinity never pass, even under an
    infinite bound."""
    if ok:
        assert check_range("--x", value, lo, hi, lo_open=lo_open) == value
    else:
        with pytest.raises(OptionError):
            check_range("--x", value, lo, hi, lo_open=lo_open)


def test_check_range_says_the_interval_and_the_unit():
    assert _refused(check_range, "--tolerance-m", -1.0, 0.0, 1e6, " m") == (
        "--tolerance-m: expected a finite value in [0, 1e+06] m, got -1")
    assert _refused(check_range, "--rate", 0.0, 0.0, 20.0, " Hz", lo_open=True) == (
        "--rate: expected a finite value in (0, 20] Hz, got 0")


def test_a_dask_executor_quiets_distributed_logs_for_the_command_only():
    """distributed logs a lost scheduler with 30 lines of traceback before odinc's own
    one-line error (found by a review): the command line sets its loggers to CRITICAL when
    ``--executor dask://`` is given; the library (a JobPool on a cluster, odinc.api) no
    longer changes a program's logging (a review found it set them for good)."""
    pytest.importorskip("distributed")
    import logging
    import subprocess
    import sys

    code = ("import logging, distributed\n"
            "from odinc.integrate.executors import JobPool\n"
            "before = logging.getLogger('distributed.client').level\n"
            "with distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=':0')"
            " as cluster, JobPool(2, cluster.scheduler_address) as pool:\n"
            "    assert pool.map(abs, [-1, -2]) == [1, 2]\n"
            "print(before == logging.getLogger('distributed.client').level)\n"
            "from odinc.cli.options import parallel_options\n"
            "parallel_options(1, 'dask://127.0.0.1:8786')\n"
            "print([logging.getLogger(n).level for n in ('distributed', 'distributed.client')])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout.split()
    assert out == ["True", f"[{logging.CRITICAL},", f"{logging.CRITICAL}]"]
