"""odinc.cli.refusals: the stderr lines refusing a compiled mission (saturation, a
shooting fit's path deviation) and the warnings of one written although it saturates or
strays (--allow-saturation, --allow-deviation)."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from odinc.cli.loading import load_and_compile
from odinc.cli.refusals import (
    allowed_warnings,
    deviation_lines,
    deviation_warnings,
    infeasible_lines,
    refused_lines,
    saturation_lines,
    saturation_warnings,
)
from odinc.errors import InfeasibleError, Problem

HEAD = "odinc: 1\nname: {name}\nvehicle: odin\ndiscretise: {{method: impulse}}\nlegs:\n"
#: 5 m of surge in 3 s: H1-H4 leave their range (53 of the 60 samples, all four).
FAST = "  - {kind: translate, delta_m: [5, 0, 0], duration_s: 3}\n"
SLOW = "  - {kind: translate, delta_m: [1, 0, 0], duration_s: 20}\n"


def _compiled(tmp_path, name: str, legs: str):
    path = tmp_path / f"{name}.yaml"
    path.write_text(HEAD.format(name=name) + legs)
    return load_and_compile(path, coverage=False)


def _straying(compiled, deviations_m, limit_m=0.002):
    """``compiled`` as if a shooting fit had left its legs ``deviations_m`` (m) from the
    planned path, with ``discretise.max_path_deviation_m = limit_m``."""
    n = len(deviations_m)
    fit = SimpleNamespace(path_deviation_m=np.array(deviations_m, dtype=float),
                          attitude_deviation_deg=np.zeros(n),  # within its limit
                          position_error_m=np.zeros(n), attitude_error_deg=np.zeros(n))
    return dataclasses.replace(compiled, shooting=fit, mission=compiled.mission.with_discretise(
        max_path_deviation_m=limit_m))


def test_infeasible_lines_are_the_message_then_one_line_per_detail():
    exc = InfeasibleError("m.yaml:5:7: legs: saturation\nsecond line",
                          ["a detail", Problem(("legs", 0), "a leg's", "m.yaml", 5, 8)])
    assert infeasible_lines(exc) == ["m.yaml:5:7: legs: saturation", "second line", "a detail",
                                     "m.yaml:5:8: legs[0]: a leg's"]
    assert infeasible_lines(InfeasibleError("alone")) == ["alone"]


def test_a_saturating_mission_is_refused_located_in_its_file(tmp_path):
    """The summary at the legs (line 6, column 3), then one detail per thruster and run of
    saturated samples at the leg (column 5), all in the mission's file; a mission within its
    thrusters' ranges has no line, and neither allowed nor refused, no warning."""
    loaded, fast = _compiled(tmp_path, "fast", FAST)
    lines = saturation_lines(loaded, fast)
    path = tmp_path / "fast.yaml"
    assert lines[0].startswith(f"{path}:6:3: legs: saturation: 4 thrusters (H1, H2, H3, H4) "
                               "leave their thrust ranges at 53 of 60 samples")
    assert len(lines) > 4 and all(line.startswith(f"{path}:6:5: legs[0]: H") for line in lines[1:])
    assert {line.split(": ")[2].split()[0] for line in lines[1:]} == {"H1", "H2", "H3", "H4"}
    loaded, slow = _compiled(tmp_path, "slow", SLOW)
    assert saturation_lines(loaded, slow) == [] and saturation_warnings(slow) == []
    assert refused_lines([(loaded, slow)], False, False) == [] and allowed_warnings(slow) == []


def test_saturation_allowed_is_a_warning_counting_the_samples_and_naming_the_thrusters(tmp_path):
    _, fast = _compiled(tmp_path, "fast", FAST)
    assert saturation_warnings(fast) == [(
        "saturation allowed: 53 of 60 samples saturate (H1, H2, H3, H4); marked in plan.json "
        "(\"saturation\", thrusters.samples.saturated)")]


def test_without_a_fit_there_is_no_deviation_to_refuse(tmp_path):
    loaded, slow = _compiled(tmp_path, "slow", SLOW)
    assert slow.shooting is None
    assert deviation_lines(loaded, slow) == [] and deviation_warnings(slow) == []


def test_a_fit_that_strays_is_refused_leg_by_leg_and_warned_of_when_allowed(tmp_path):
    """Two legs, the second 7 mm off its path under a 2 mm limit, the first 1 mm: one leg
    refused (the summary at ``legs``, the leg's line at its own); allowed, one warning with
    the count, the worst deviation and the limit. Exactly at the limit is within it."""
    loaded, slow = _compiled(tmp_path, "two", SLOW + SLOW)
    path = tmp_path / "two.yaml"
    lines = deviation_lines(loaded, _straying(slow, [0.001, 0.007]))
    assert lines[0].startswith(f"{path}:6:3: legs: shooting: 1 of 2 legs stray further than "
                               "discretise.max_path_deviation_m = 0.002 m from the planned path "
                               "(worst translate (legs[1]), 0.007 m)")
    assert lines[1:] == [(f"{path}:7:5: legs[1]: translate (legs[1]): the fitted schedule "
                          "strays 0.007 m from the planned path; discretise.max_path_deviation_m "
                          "is 0.002 m")]
    assert deviation_warnings(_straying(slow, [0.001, 0.007])) == [(
        "deviation allowed: 1 of 2 legs stray up to 0.007 m from the planned path "
        "(discretise.max_path_deviation_m 0.002 m); each leg's in plan.json "
        "(shooting.leg_ends[].path_deviation_m)")]
    at_limit = _straying(slow, [0.002, 0.002])
    assert deviation_lines(loaded, at_limit) == [] and deviation_warnings(at_limit) == []


@pytest.mark.parametrize("allow_saturation, allow_deviation, kinds", [
    (False, False, ["saturation", "saturation", "shooting"]),
    (True, False, ["shooting"]),
    (False, True, ["saturation", "saturation"]),
    (True, True, []),
])
def test_refused_lines_are_every_missions_saturation_then_every_missions_deviation(
        tmp_path, allow_saturation, allow_deviation, kinds):
    """Three missions: two saturate, the third strays. The lines of the refusals not
    allowed, saturation's first for every mission, then deviation's; what each flag lets
    through adds its warning instead (allowed_warnings: saturation's, then deviation's)."""
    a, fast_a = _compiled(tmp_path, "a", FAST)
    b, fast_b = _compiled(tmp_path, "b", FAST)
    c, slow = _compiled(tmp_path, "c", SLOW)
    results = [(a, fast_a), (c, _straying(slow, [0.05])), (b, fast_b)]
    lines = refused_lines(results, allow_saturation, allow_deviation)
    heads = [line.split(": ")[2] for line in lines if ": legs: " in line]
    assert heads == kinds
    files = [line.split(":")[0] for line in lines if ": legs: " in line]
    expected = ([str(tmp_path / "a.yaml"), str(tmp_path / "b.yaml")] if not allow_saturation
                else []) + ([str(tmp_path / "c.yaml")] if not allow_deviation else [])
    assert files == expected
    both = dataclasses.replace(_straying(fast_a, [0.05]), thrust_summary=fast_a.thrust_summary)
    assert [w.split(":")[0] for w in allowed_warnings(both)] == ["saturation allowed",
                                                                 "deviation allowed"]
