"""How large a mission's expansion will be, known before any leg is built (issue #13).

A geometric leg expands into primitive legs whose number and durations follow from its keys
and the bulb alone: a ``side-transects`` leg flies one vertical transect per station and
side, each at least ``transect_s`` or its height over ``speed_m_s``; a pass flies its span
along the bulb at ``speed_m_s`` at the most. :func:`check_expansion_size` adds these lower
bounds (and the least time the schedule's ramps add) to the primitive legs' durations and
refuses, before :func:`odinc.compiler.planning.plan_mission` builds anything, a mission
whose expansion would break the size limits of :mod:`odinc.spec.schema` (one day, the
thruster samples, :data:`~odinc.spec.schema.MAX_EXPANDED_LEGS`). A refusal therefore
costs milliseconds whatever the spacing or the number of surveys; a mission that passes is
checked again, exactly, as it is planned.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from odinc.compiler.survey_legs import (
    DEFAULT_AHEAD_M,
    FOOTPRINT_OVERLAP,
    MIN_MOTION_S,
    BulbFrame,
    SurveySetup,
    _station_arc_length,
    survey_setup,
)
from odinc.errors import FieldPath, MissionError, Problem
from odinc.spec.legs import (
    SURVEY_LEG_KINDS,
    BulbSurveyLeg,
    PassLeg,
    SequenceLeg,
    SideTransectsLeg,
    leg_duration_s,
    serial_leg_count,
)
from odinc.spec.schema import MAX_EXPANDED_LEGS, Mission, ramps_lower_bound_s, size_problem


@dataclass(frozen=True)
class ExpansionSize:
    """Lower bounds on what a leg expands to: primitive legs, and their duration in s."""

    legs: int
    duration_s: float


def auto_station_count(f: BulbFrame, standoff_m: float, spacing_m: float | None) -> int:
    """The number of automatic side-transect stations (as
    :func:`odinc.compiler.survey_legs._auto_stations` places them), without placing them.
    0 when the bulb is too short for any (the expansion says why)."""
    if f.s_max < 0.0:
        return 0
    width = spacing_m if spacing_m is not None else (
        FOOTPRINT_OVERLAP * 2.0 * standoff_m * math.tan(float(f.setup.camera.fov_rad[0]) / 2.0))
    last = _station_arc_length(f, f.s_max)
    first = min(0.5 * width, last)
    return math.ceil((last - first) / width - 1e-9) + 1 if last > first else 1


def _transect_s(f: BulbFrame, speed_m_s: float, transect_s: float | None) -> float:
    """The least duration of one side transect, s (0 when there is no room: refused later)."""
    span = min(f.r, f.h_limit) + f.r
    if span < 0.01:
        return 0.0
    return transect_s if transect_s is not None else max(span / speed_m_s, MIN_MOTION_S)


def expansion_size(leg: Any, f: BulbFrame) -> ExpansionSize:
    """Lower bounds on the primitive legs a geometric leg expands into and their duration.

    The transits between transects and the turns are left out (they depend on the pose the
    leg starts from): every figure is at most what the expansion gives.
    """
    if isinstance(leg, SideTransectsLeg):
        stations = (len(leg.stations_m) if leg.stations_m is not None
                    else auto_station_count(f, leg.standoff_m, leg.spacing_m))
        groups = 2 if leg.sides == "both" else 1
        transits = max(stations - 1, 0) * groups  # between the stations of a side
        return ExpansionSize(max(stations * groups + transits, 1),
                             stations * groups * _transect_s(f, leg.speed_m_s, leg.transect_s)
                             + transits * MIN_MOTION_S)
    if isinstance(leg, BulbSurveyLeg):
        stations = auto_station_count(f, leg.side_standoff_m, leg.spacing_m)
        transits = 2 * max(stations - 1, 0)
        span = max(f.s_max + leg.ahead_m, 0.0)  # the top and bottom passes, ahead to the hull
        return ExpansionSize(2 * stations + transits + 3,
                             2 * stations * _transect_s(f, leg.speed_m_s, None)
                             + transits * MIN_MOTION_S + 2.0 * span / leg.speed_m_s)
    if isinstance(leg, PassLeg):
        if leg.duration_s is not None:
            return ExpansionSize(1, leg.duration_s)
        top = leg.kind == "top-pass"
        near, far = -DEFAULT_AHEAD_M, f.s_max
        from_m = leg.from_m if leg.from_m is not None else (far if top else near)
        to_m = leg.to_m if leg.to_m is not None else (near if top else far)
        return ExpansionSize(1, abs(to_m - from_m) / leg.speed_m_s)
    return ExpansionSize(1, 0.0)  # a front arc: a few legs of seconds


def _walk(legs: Sequence[Any], prefix: FieldPath) -> Iterator[tuple[FieldPath, Any]]:
    """``(path, leg)`` of the legs and, inside sequences, their members, in file order."""
    for i, leg in enumerate(legs):
        path = prefix + (i,)
        yield path, leg
        if isinstance(leg, SequenceLeg):
            yield from _walk(leg.legs, path + ("legs",))


def check_expansion_size(mission: Mission) -> None:
    """Refuse, before any leg is built, a mission whose expansion breaks the size limits.

    Raises
    ------
    MissionError
        At the geometric leg that takes the expansion over
        :data:`~odinc.spec.schema.MAX_EXPANDED_LEGS` legs, or at ``legs`` (or
        ``discretise.sample_rate_hz``) when the lower bounds of the duration, with the
        schedule's ramps, break one day or the thruster samples.
    """
    kinds = {leg.kind for _, leg in _walk(mission.legs, ("legs",))}
    if not kinds & set(SURVEY_LEG_KINDS):
        return  # the schema has checked the primitive legs already
    setup: SurveySetup | None = survey_setup(mission)
    if setup is None:
        return  # a geometric leg without a bulb: the planner says so at the leg
    f = BulbFrame(setup)
    total_s = sum(leg_duration_s(leg) for leg in mission.legs)  # primitive legs; geometric: 0
    count = sum(serial_leg_count(leg) for leg in mission.legs)
    too_many: Problem | None = None
    for path, leg in _walk(mission.legs, ("legs",)):
        if leg.kind not in SURVEY_LEG_KINDS:
            continue
        size = expansion_size(leg, f)
        total_s += size.duration_s
        count += size.legs - 1
        if count > MAX_EXPANDED_LEGS and too_many is None:
            too_many = Problem(path, (
                f"the legs would expand to more than {MAX_EXPANDED_LEGS} legs (this "
                f"{leg.kind} to at least {size.legs}): a mission is far smaller; use a larger "
                "spacing_m, fewer stations or several missions"))
    problem = size_problem(total_s, mission.discretise.sample_rate_hz, planned=True,
                           ramps_s=ramps_lower_bound_s(count, mission.discretise))
    if problem is not None:
        where, message = problem
        raise MissionError(Problem(where, message.replace("the expanded legs last",
                                                          "the expanded legs would last at least")))
    if too_many is not None:
        raise MissionError(too_many)
