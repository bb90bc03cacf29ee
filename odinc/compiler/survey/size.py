"""How large a mission's expansion will be, known before any leg is built (issue #13).

A geometric leg expands into primitive legs whose number and durations follow from its keys,
the bulb and the pose it starts from (:mod:`odinc.compiler.survey.legs`). The functions here
follow the same steps without building a leg: the transects, passes and arcs with their
durations, the transits between them (a length over ``speed_m_s``, at least
:data:`~odinc.compiler.survey.legs.MIN_MOTION_S`), and the turns and settles wherever both
attitudes are known (a pass with ``tilt_deg: auto`` leaves its attitude unknown: finding
the tilt costs a third of a second). The start pose, and the end of one geometric leg for
the next, give the first transits too. Lengths and angles the expansion accumulates may
differ in their last bits, so a motion counts only when it is surely there and the sums
are lowered by 1e-9: every figure is a lower bound, and for the shipped surveys equal to
what the expansion gives but for that 1e-9.

:func:`check_expansion_size` adds these (and the least time the schedule's ramps add) to
the primitive legs' durations and refuses, before
:func:`odinc.compiler.plan.planner.plan_mission` builds anything, a mission whose expansion
would break the size limits of :mod:`odinc.mission.limits` (one day, the thruster samples,
:data:`~odinc.mission.limits.MAX_EXPANDED_LEGS`). A refusal costs milliseconds whatever the
spacing or the number of surveys; a mission that passes is checked again, exactly, as it
is planned.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from odinc._numeric import wrap_angle_float
from odinc._record import Record, record
from odinc.compiler.legs import SURVEY_LEG_KINDS, MissionRecord, SequenceLeg, leg_key
from odinc.compiler.survey.geometric import BulbSurveyLeg, FrontArcLeg, PassLeg, SideTransectsLeg
from odinc.compiler.survey.legs import (
    DEFAULT_AHEAD_M,
    FOOTPRINT_OVERLAP,
    MIN_MOTION_S,
    BulbFrame,
    SurveySetup,
    _attitude_looking,
    _station_arc_length,
)
from odinc.errors import FieldPath, MissionError, Problem, format_path
from odinc.mission.limits import (
    MAX_EXPANDED_LEGS,
    leg_duration_s,
    ramps_lower_bound_s,
    serial_leg_count,
    size_problem,
)
from odinc.model.kinematics import euler_from_rotation, rotation_from_euler


@record
class ExpansionSize(Record):
    """Lower bounds on what a leg expands to: primitive legs, and their duration in s;
    ``end`` is where its expansion ends, ``(position (3,), (pitch, yaw) or None)``, when
    that follows from its keys alone."""

    legs: int
    duration_s: float
    end: tuple | None = None
    #: (gap, m; centre (3,); segment from (3,), to (3,)) where a transit surely
    #: comes closer to the bulb than the clearance margin, else None.
    collision: tuple | None = None


def auto_station_count(f: BulbFrame, standoff_m: float, spacing_m: float | None) -> int:
    """The number of automatic side-transect stations (as
    :func:`odinc.compiler.survey.legs._auto_stations` places them), without placing them.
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


#: A motion or a turn counts in the bounds only when it is this many times over the
#: expansion's own thresholds (1e-6 m, 1e-9 rad): rounding of the poses the expansion
#: tracks can never make it vanish there.
_SURE = 4.0
#: The duration bounds are lowered by this fraction: the expansion computes the same
#: lengths and angles from poses it accumulates, which may differ in the last bits.
_SLACK = 1e-9


@dataclass
class _Tally:
    """Primitive legs and their duration, added up in the expansion's order, and the pose
    the expansion tracks (``_Builder``): ``at`` where the vehicle is, ``attitude`` its
    (pitch, yaw) with zero roll; None while unknown (the start pose is not used)."""

    leg: Any
    legs: int = 0
    duration_s: float = 0.0
    at: np.ndarray | None = None
    attitude: tuple[float, float] | None = None
    #: (from (3,), to (3,)) of the transits: earth-frame translations, whose time laws are
    #: monotone, so that each path is its segment. (The passes and transects, the designed
    #: motions, are left to the plan's check, whose message gives the time.)
    segments: list = field(default_factory=list)

    def add(self, duration_s: float) -> None:
        self.legs += 1
        self.duration_s += duration_s

    def move_to(self, point: np.ndarray) -> None:
        """A transit to ``point`` (``_Builder.move``), if the vehicle is known to be elsewhere."""
        if self.at is not None:
            length = float(np.linalg.norm(point - self.at))
            if length > _SURE * 1e-6:
                self.add(max(length / self.leg.speed_m_s, MIN_MOTION_S))
                self.segments.append((self.at, np.asarray(point, dtype=float)))
        self.at = np.asarray(point, dtype=float)

    def goto(self, point: np.ndarray, pitch: float | None, yaw: float | None) -> None:
        """``_Builder.goto``: turn (level) to ``yaw``, move, settle at ``pitch``; the turns
        and settles only where the attitudes are known and surely differ (None: unknown)."""
        if self.attitude is not None and yaw is not None:
            pitch0, yaw0 = self.attitude
            delta = abs(wrap_angle_float(yaw - yaw0))
            if delta > _SURE * 1e-9:
                if abs(pitch0) > _SURE * 1e-9:
                    self.add(_turn_s(self.leg, pitch0))  # levelled first
                self.add(_turn_s(self.leg, delta))
                self.attitude = (0.0, yaw)
            elif delta > 1e-9 / _SURE:
                self.attitude = None  # turned or not: not sure
        self.move_to(point)
        if self.attitude is not None and pitch is not None and abs(pitch - self.attitude[0]) > _SURE * 1e-9:
            self.add(_turn_s(self.leg, pitch - self.attitude[0]))
        self.attitude = None if pitch is None or yaw is None else (pitch, yaw)


def _turn_s(leg: Any, angle_rad: float) -> float:
    """``_Builder._turn_time``: a turn or a settle through ``angle_rad``."""
    return max(leg.turn_s, abs(angle_rad) / math.radians(leg.turn_rate_deg_s), MIN_MOTION_S)


def _auto_stations_m(f: BulbFrame, standoff_m: float, spacing_m: float | None) -> np.ndarray:
    """The automatic stations of :func:`odinc.compiler.survey.legs._auto_stations`, (n,)."""
    width = spacing_m if spacing_m is not None else (
        FOOTPRINT_OVERLAP * 2.0 * standoff_m * math.tan(float(f.setup.camera.fov_rad[0]) / 2.0))
    last = _station_arc_length(f, f.s_max)
    first = min(0.5 * width, last)
    ell = np.linspace(first, last, auto_station_count(f, standoff_m, spacing_m))
    nose = ell < 0.5 * math.pi * f.r
    return np.where(nose, f.r * (1.0 - np.cos(np.where(nose, ell, 0.0) / f.r)),
                    f.r + ell - 0.5 * math.pi * f.r)


def _side_group(t: _Tally, f: BulbFrame, leg: Any, stations: np.ndarray, sign: float,
                standoff_m: float, pitch: float, down: bool, transect_s: float | None) -> bool:
    """Add the transects of one side (``survey_legs._side_group``, stations in its order)
    and the transits and turns between them; returns whether the next one goes down."""
    high, low = min(f.r, f.h_limit), -f.r
    if high - low < 0.01 or stations.size == 0:
        return down  # the expansion refuses it
    reach = f.r + f.R + standoff_m
    nose = stations < f.r
    alpha = np.arccos(np.clip((f.r - np.where(nose, stations, 0.0)) / f.r, -1.0, 1.0))
    normal = np.where(nose[:, None], np.cos(alpha)[:, None] * f.axis
                      + (np.sin(alpha) * sign)[:, None] * f.side, sign * f.side)
    base = np.where(nose[:, None], f.bulb.nose_m + reach * normal,
                    f.bulb.nose_m + (f.r - stations)[:, None] * f.axis + reach * normal)
    yaw = np.arctan2(-normal[:, 1], -normal[:, 0])
    up = np.array([0.0, 0.0, -1.0])
    first_h = high if down else low
    t.goto(base[0] + first_h * up, pitch, float(yaw[0]))
    n = stations.size
    t.legs += n  # the transects: high - low >= 0.01 m, always a motion
    t.duration_s += n * (transect_s if transect_s is not None
                         else max((high - low) / leg.speed_m_s, MIN_MOTION_S))
    if n > 1:  # between transects: at the same height, a turn (levelled) and a transit
        turn = np.abs(np.angle(np.exp(1j * np.diff(yaw))))
        turned = turn > _SURE * 1e-9
        settles = 2 * int(np.count_nonzero(turned)) if abs(pitch) > _SURE * 1e-9 else 0
        t.legs += int(np.count_nonzero(turned)) + settles
        t.duration_s += float(np.sum(np.maximum.reduce([
            np.full(turn.size, leg.turn_s), turn / math.radians(leg.turn_rate_deg_s),
            np.full(turn.size, MIN_MOTION_S)])[turned])) + settles * _turn_s(leg, pitch)
        length = np.linalg.norm(np.diff(base, axis=0), axis=1)
        moved = length > _SURE * 1e-6
        t.legs += int(np.count_nonzero(moved))
        t.duration_s += float(np.sum(np.maximum(length / leg.speed_m_s, MIN_MOTION_S)[moved]))
    down = down if n % 2 == 0 else not down
    t.at = base[-1] + (high if down else low) * up  # where the last one ended: the next turns back
    t.attitude = (pitch, float(yaw[-1]))  # within 1e-9 rad: the group's turns are sure or none
    return down


def _pass(t: _Tally, f: BulbFrame, rho: float, top: bool, azimuth_deg: float,
          tilt_deg: float | str, from_m: float, to_m: float, duration_s: float | None) -> None:
    """``survey_legs._pass``: a transit to its start, then the pass (the attitude is
    known unless ``tilt_deg: auto``)."""
    phi = math.radians(azimuth_deg)
    vertical = np.array([0.0, 0.0, -1.0 if top else 1.0])
    radial = math.cos(phi) * vertical + math.sin(phi) * f.side
    h, y = float(-radial[2]) * rho, float(radial @ f.side) * rho
    pitch: float | None = None
    yaw: float | None = None
    if tilt_deg != "auto":
        tilt = math.radians(float(tilt_deg))
        pitch, yaw = _attitude_looking(-math.cos(tilt) * f.axis - math.sin(tilt) * radial)
    t.goto(f.at(from_m, h, y), pitch, yaw)
    t.add(duration_s if duration_s is not None
          else max(abs(to_m - from_m) / t.leg.speed_m_s, MIN_MOTION_S))
    t.at = f.at(to_m, h, y)


def _bulb_survey(f: BulbFrame, leg: BulbSurveyLeg, t: _Tally) -> _Tally:
    """``survey_legs._bulb_survey``: its passes, front arc and transects as it builds them,
    and the transits between them (the turns between its parts are left out)."""
    rho = f.r + f.R + leg.standoff_m
    room = float(f.bulb.nose_m[2]) - f.setup.min_depth_m
    if room <= 0.0 or f.s_max < 0.0:
        return t  # the expansion refuses it
    phi = 0.0 if room >= rho else math.degrees(math.acos(room / rho))
    shoulders = [0.0] if room >= rho else [phi, -phi]
    ends = (-leg.ahead_m, f.s_max)
    _pass(t, f, rho, True, shoulders[0], leg.tilt_deg, *ends, None)
    stations = _auto_stations_m(f, leg.side_standoff_m, leg.spacing_m)[::-1]
    _side_group(t, f, leg, stations, 1.0, leg.side_standoff_m, 0.0, True, None)
    high, low = min(rho, f.h_limit), -rho  # the front arc, down, level
    if high - low >= 0.01:
        t.goto(f.at(-leg.ahead_m, high), 0.0, f.face_yaw)
        t.add(max((high - low) / leg.speed_m_s, MIN_MOTION_S))
        t.at = f.at(-leg.ahead_m, low)
    _pass(t, f, rho, False, 0.0, leg.tilt_deg, *ends, None)
    _side_group(t, f, leg, stations, -1.0, leg.side_standoff_m, 0.0, False, None)
    if len(shoulders) > 1:
        _pass(t, f, rho, True, shoulders[1], leg.tilt_deg, *ends, None)
    return t


def _side_transects(f: BulbFrame, leg: SideTransectsLeg, t: _Tally) -> _Tally:
    """``survey_legs._side_transects``: its transects, and the transits and turns between them."""
    if leg.stations_m is not None:
        stations = np.sort(np.array(leg.stations_m, dtype=float))
    elif f.s_max >= 0.0:
        stations = _auto_stations_m(f, leg.standoff_m, leg.spacing_m)
    else:
        return t
    pitch, down = math.radians(leg.pitch_deg), leg.first == "down"
    standoff, transect = leg.standoff_m, leg.transect_s
    if leg.sides == "both":
        down = _side_group(t, f, leg, stations[::-1], 1.0, standoff, pitch, down, transect)
        height = min(f.r, f.h_limit) if down else -f.r
        t.goto(f.bulb.nose_m + (f.r + f.R + standoff) * f.axis
               + height * np.array([0.0, 0.0, -1.0]), pitch, f.face_yaw)
        _side_group(t, f, leg, stations, -1.0, standoff, pitch, down, transect)
    else:
        _side_group(t, f, leg, stations[::-1], 1.0 if leg.sides == "starboard" else -1.0,
                    standoff, pitch, down, transect)
    return t


def expansion_size(leg: Any, f: BulbFrame, start: tuple | None = None) -> ExpansionSize:
    """Lower bounds on the primitive legs a geometric leg expands into and their duration.

    The transects, passes and arcs are counted as the expansion builds them, and so are the
    transits and turns between a side's transects and the transits between a survey's
    parts, all of which follow from the keys and the bulb. Left out: the turns between a
    survey's parts from or to a pass with ``tilt_deg: auto``, and the first transit and
    turn, unless ``start`` is given: ``(position (3,), (pitch, yaw) or None)`` where the
    vehicle is when the leg begins (``end`` of the geometric leg before). Every figure is
    at most what the expansion gives.
    """
    if isinstance(leg, (SideTransectsLeg, BulbSurveyLeg)):
        given = leg.stations_m if isinstance(leg, SideTransectsLeg) else None
        stations = (len(given) if given is not None else auto_station_count(
            f, leg.standoff_m if isinstance(leg, SideTransectsLeg) else leg.side_standoff_m,
            leg.spacing_m))
        if stations > MAX_EXPANDED_LEGS:  # far too many to place: count their transects only
            groups = 1 if isinstance(leg, SideTransectsLeg) and leg.sides != "both" else 2
            return ExpansionSize(stations * groups, stations * groups * _transect_s(
                f, leg.speed_m_s, leg.transect_s if isinstance(leg, SideTransectsLeg) else None))
    t = _Tally(leg, at=None if start is None else np.asarray(start[0], dtype=float),
               attitude=None if start is None else start[1])
    if isinstance(leg, SideTransectsLeg):
        _side_transects(f, leg, t)
    elif isinstance(leg, BulbSurveyLeg):
        _bulb_survey(f, leg, t)
    elif isinstance(leg, PassLeg):
        top = leg.kind == "top-pass"
        near, far = -DEFAULT_AHEAD_M, f.s_max
        from_m = leg.from_m if leg.from_m is not None else (far if top else near)
        to_m = leg.to_m if leg.to_m is not None else (near if top else far)
        _pass(t, f, f.r + f.R + leg.standoff_m, top, leg.azimuth_deg, leg.tilt_deg, from_m, to_m,
              leg.duration_s)
    elif isinstance(leg, FrontArcLeg):
        _front_arc(t, f, leg)
    return ExpansionSize(max(t.legs, 1), t.duration_s * (1.0 - _SLACK),
                         None if t.at is None else (t.at, t.attitude), _collision(f, t.segments))


#: From this many planned legs (at least) on, a transit that surely breaks the clearance
#: margin is refused before planning (planning and checking 2000 legs takes seconds); a
#: smaller mission is planned first, and the plan's check names the leg and the time.
EARLY_CLEARANCE_LEGS = 1000
#: A transit is sampled this densely for the check before planning, m (at most
#: _SEGMENT_POINTS points: a longer one more coarsely).
_SEGMENT_STEP_M = 0.001
_SEGMENT_POINTS = 20_000


def _collision(f: BulbFrame, segments: list) -> tuple | None:
    """The transit that comes closest to the ship (the bulb or the hull plane it joins, as
    :func:`odinc.model.bulb.clearance`), if it surely breaks the margin.

    The clearance check on the plan samples each leg at most 1 cm apart, and the distance
    is 1-Lipschitz, so its minimum is within 5 mm of the segment's own; sampled here at
    ``step`` apart, the minimum found is within step / 2 of it. A gap below the margin by
    more than both is one the plan's check refuses too (odinc.compiler.survey.clearance).
    """
    margin, radius = f.setup.clearance_margin_m, f.R
    worst = None
    for a, b in segments:
        length = float(np.linalg.norm(b - a))
        n = min(math.ceil(length / _SEGMENT_STEP_M), _SEGMENT_POINTS) + 1
        points = a[:, None] + (b - a)[:, None] * np.linspace(0.0, 1.0, n)
        to_bulb = f.bulb.signed_distance_m(points) - radius
        to_hull = f.bulb.hull_distance_m(points) - radius
        gap = np.minimum(to_bulb, to_hull)
        k = int(np.argmin(gap))
        sure = margin - 0.005 - 0.5 * length / (n - 1) - 1e-6
        if gap[k] < sure and (worst is None or gap[k] < worst[0]):
            worst = (float(gap[k]), points[:, k], a, b, bool(to_hull[k] < to_bulb[k]))
    return worst


def _collision_problem(path: FieldPath, kind: str, f: BulbFrame, collision: tuple) -> Problem:
    gap, centre, a, b, hull = collision

    def text(v: np.ndarray) -> str:
        return ", ".join(f"{round(float(x), 3) + 0.0:.3f}" for x in v)

    surface = "the ship's hull" if hull else "the bulb"
    what = (f"ODIN's hull would overlap {surface} by {-gap:.3f} m" if gap < 0.0
            else f"ODIN's hull would come within {gap:.3f} m of {surface}")
    return Problem(path, (
        f"{kind}: on its straight transit from ({text(a)}) to ({text(b)}) m, {what} (its "
        f"centre at ({text(centre)}) m); allowed: a gap of at least bulb.clearance_margin_m = "
        f"{f.setup.clearance_margin_m:g} m (found before planning)"))


def _front_arc(t: _Tally, f: BulbFrame, leg: FrontArcLeg) -> None:
    """``survey_legs._front_arc``: a transit to its top (or bottom) end, then the heave."""
    rho = f.r + f.R + leg.standoff_m
    high, low = min(rho, f.h_limit), -rho
    if high - low < 0.01:
        return  # the expansion refuses it
    start_h, end_h = (high, low) if leg.direction == "down" else (low, high)
    pitch: float | None
    if leg.pitch_deg != "keep":
        pitch = math.radians(float(leg.pitch_deg))
    elif t.attitude is None:
        pitch = None
    else:  # the pitch it has if it already faces the bulb, else level
        off = abs(wrap_angle_float(t.attitude[1] - f.face_yaw))
        pitch = t.attitude[0] if off <= 1e-9 / _SURE else 0.0 if off > _SURE * 1e-9 else None
    t.goto(f.at(-leg.ahead_m, start_h), pitch, f.face_yaw)
    t.add(leg.duration_s if leg.duration_s is not None
          else max(abs(end_h - start_h) / leg.speed_m_s, MIN_MOTION_S))
    t.at = f.at(-leg.ahead_m, end_h)


def _walk(legs: Sequence[Any], prefix: FieldPath) -> Iterator[tuple[FieldPath, Any]]:
    """``(path, leg)`` of the legs and, inside sequences, their members, in file order."""
    for i, leg in enumerate(legs):
        path = prefix + (i,)
        yield path, leg
        if isinstance(leg, SequenceLeg):
            yield from _walk(leg.legs, path + ("legs",))


def _start(mission: MissionRecord) -> tuple:
    """``(position (3,), (pitch, yaw) or None)`` of the start, as the expansion reads it
    (the attitude only when it is unrolled)."""
    roll, pitch, yaw = euler_from_rotation(rotation_from_euler(np.radians(np.array(
        mission.start_attitude_deg, dtype=float))))
    return (np.array(mission.start_position_m, dtype=float),
            (float(pitch), float(yaw)) if abs(roll) <= 1e-12 else None)


def _after_primitive(leg: Any, at: tuple | None) -> tuple | None:
    """Where the vehicle is after a primitive leg that began at ``at``, as planning puts it,
    when that is simple to know: a ``hold`` stays, a ``settle`` takes its attitude, an
    earth-frame ``translate`` moves by its delta; else None (unknown)."""
    if at is None:
        return None
    if leg.kind == "hold":
        return at
    if leg.kind == "settle":
        roll, pitch, yaw = (math.radians(float(x)) for x in leg.attitude_deg)
        return (at[0], (pitch, wrap_angle_float(yaw)) if roll == 0.0 and abs(pitch) < 0.5 * math.pi else None)
    if leg.kind == "translate" and leg.frame == "earth":
        return (at[0] + np.array(leg.delta_m, dtype=float), at[1])
    return None


def _running_bounds(mission: MissionRecord) -> Iterator[tuple[FieldPath, Any, ExpansionSize, float, int]]:
    """``(path, leg, its bounds, legs' duration so far, s, legs so far)`` at each
    geometric leg in plan order: the primitive legs all counted from the start, each
    geometric leg as it comes. A geometric leg that follows another (or the start) begins
    where that one ends, so its first transit counts too."""
    setup: SurveySetup | None = mission.survey
    if setup is None:
        return  # a geometric leg without a bulb: the planner says so at the leg
    f = BulbFrame(setup)
    total_s = sum(leg_duration_s(leg) for leg in mission.legs)  # geometric: their duration_s or 0
    count = sum(serial_leg_count(leg) for leg in mission.legs)
    at: tuple | None = _start(mission)  # where the last geometric leg ended, when known
    known: dict = {}  # a list of repeated legs is bounded once per distinct leg and start
    for path, leg in _walk(mission.legs, ("legs",)):
        if leg.kind == "sequence":
            continue  # its members follow
        if leg.kind not in SURVEY_LEG_KINDS:
            at = _after_primitive(leg, at)
            continue
        key = (leg_key(leg), None if at is None else (at[0].tobytes(), at[1]))
        if key not in known:
            known[key] = expansion_size(leg, f, at)
        size = known[key]
        at = size.end
        total_s += size.duration_s - leg_duration_s(leg)  # a pass's or arc's duration_s: counted above
        count += size.legs - 1
        yield path, leg, size, total_s, count


def expansion_bound(mission: MissionRecord) -> ExpansionSize:
    """Lower bounds on the whole mission's planned legs and their duration, s (its
    primitive legs as they are, its geometric ones by :func:`expansion_size`)."""
    running = [(total_s, count) for *_, total_s, count in _running_bounds(mission)]
    if not running:  # no geometric leg (or no bulb): the primitive legs as they are
        return ExpansionSize(sum(serial_leg_count(leg) for leg in mission.legs),
                             sum(leg_duration_s(leg) for leg in mission.legs))
    total_s, count = running[-1]
    return ExpansionSize(count, total_s)


def check_expansion_size(mission: MissionRecord) -> None:
    """Refuse, before any leg is built, a mission whose expansion breaks the size limits,
    or whose transits or passes surely come closer to the bulb than its clearance margin.

    The sum stops at the first geometric leg that takes it over a limit (the message says
    "at least ... by" that leg). The clearance is checked on the plan, for every motion
    (odinc.compiler.survey.clearance); here only on the transits known before planning, where
    the plan's check is sure to refuse too, and in missions of at least
    :data:`EARLY_CLEARANCE_LEGS` legs.

    Raises
    ------
    MissionError
        At the geometric leg that takes the expansion over
        :data:`~odinc.mission.limits.MAX_EXPANDED_LEGS` legs, or at ``legs`` (or
        ``discretise.sample_rate_hz``) when the lower bounds of the duration, with the
        schedule's ramps, break one day or the thruster samples; else at each geometric
        leg with such a motion.
    """
    kinds = {leg.kind for _, leg in _walk(mission.legs, ("legs",))}
    if not kinds & set(SURVEY_LEG_KINDS):
        return  # the schema has checked the primitive legs already
    setup = mission.survey
    if setup is None:
        return  # a geometric leg without a bulb: the planner says so at the leg
    f, d = BulbFrame(setup), mission.discretise
    too_many: Problem | None = None
    collisions: list[Problem] = []
    count = 0
    for path, leg, size, total_s, count in _running_bounds(mission):
        if count > MAX_EXPANDED_LEGS and too_many is None:
            too_many = Problem(path, (
                f"the legs would expand to more than {MAX_EXPANDED_LEGS} legs (this "
                f"{leg.kind} to at least {size.legs}): a mission is far smaller; use a larger "
                "spacing_m, fewer stations or several missions"))
        problem = size_problem(total_s, d.sample_rate_hz, planned=True, least_by=format_path(path),
                               ramps_s=ramps_lower_bound_s(count, d))
        if problem is not None:
            raise MissionError(Problem(*problem))  # what follows only adds
        if size.collision is not None:
            collisions.append(_collision_problem(path, leg.kind, f, size.collision))
    if too_many is not None:
        raise MissionError(too_many)
    if collisions and count >= EARLY_CLEARANCE_LEGS:
        raise MissionError(collisions)
