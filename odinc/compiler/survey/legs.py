"""Surveying a bulbous bow, step one: the geometric legs (Section 4 of the paper).

The paper's hand-designed strategies — the semi-circle in front of the nose (Fig. 5,
Strategy One), the pitched pass along the top (Fig. 7, Strategy Two), their concatenation
(Fig. 8, Strategy Three) and the side transects (Fig. 6) — are legs a mission states in
terms of the bulb; each is expanded here into primitive leg records of
:mod:`odinc.compiler.legs` (``translate``, ``rotate``, ``settle``, ``parallel``,
``sequence``), each checked against the format's bounds as it is made. The bulb frame,
stations, transits and timing: docs/design/compiler.md; the clearance and coverage along
the plan: :mod:`odinc.compiler.survey.clearance`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal, TypedDict

import numpy as np

from odinc._numeric import wrap_angle_float
from odinc.compiler.legs import (
    OutOfBounds,
    ParallelLeg,
    RotateLeg,
    SequenceLeg,
    SettleLeg,
    TranslateLeg,
)
from odinc.compiler.survey.frame import (
    EARTH_UP,
    BulbFrame,
    SurveySetup,
    check_station,
    no_station_problem,
    snap,
)
from odinc.compiler.survey.geometric import BulbSurveyLeg, FrontArcLeg, PassLeg, SideTransectsLeg
from odinc.errors import MissionError, Problem
from odinc.model.kinematics import euler_from_rotation, rotation_from_euler

if TYPE_CHECKING:
    from odinc.compiler.legs import Check

#: Automatic side-transect stations are this fraction of a camera footprint apart.
FOOTPRINT_OVERLAP = 0.8
#: Default distance of the passes' and the front arc's ends ahead of the nose tip, m
#: (Strategy Three: the top pass ends at x = −5 m, 0.5 m ahead of the pool bulb's tip).
DEFAULT_AHEAD_M = 0.5
#: No generated motion is shorter than this (a 1 mm transit still takes a second).
MIN_MOTION_S = 1.0

_AT_STATION_M = 1e-6
_AT_ATTITUDE_RAD = 1e-9


def _vector(v: np.ndarray) -> tuple[float, float, float]:
    """A (3,) array as the three floats of a leg's vector key."""
    return (float(v[0]), float(v[1]), float(v[2]))


def _attitude_looking(direction: np.ndarray) -> tuple[float, float]:
    """(pitch, yaw) with zero roll that point body x along a unit earth ``direction``."""
    return -math.asin(max(-1.0, min(1.0, float(direction[2])))), math.atan2(direction[1], direction[0])


# --- building the primitive legs -----------------------------------------------------------
class _Builder:
    """Collects the primitive legs of one geometric leg and tracks the planned pose.

    Local to one expansion (never shared): each method appends legs and updates the pose
    to exactly what planning will compute for them (earth-frame translations add their
    delta; ``settle`` ends at its target attitude; ``rotate`` about yaw is an earth yaw
    because the vehicle is level when it turns).
    """

    def __init__(self, prefix: str, leg, profile: str, rotation: np.ndarray, position: np.ndarray,
                 check: Check):
        self.prefix = prefix
        self.check = check
        self.speed = leg.speed_m_s
        self.turn_s = leg.turn_s
        self.rate = math.radians(leg.turn_rate_deg_s)
        self.profile = leg.profile or profile
        self.legs: list = []
        self.names: dict[tuple[str, str], int] = {}  # uses of each name, for name()
        self.position = np.array(position, dtype=float)
        self.attitude = euler_from_rotation(np.asarray(rotation, dtype=float))

    def add(self, leg) -> None:
        """Append a primitive leg, refusing one out of the format's bounds (its members in
        order)."""
        problems = self.check(leg)
        if problems:
            raise OutOfBounds(problems)
        self.legs.append(leg)

    def name(self, what: str) -> str:
        """NAME/what, numbered from its second use in the expansion (what-2, ...): the
        reports and refusals tell the legs apart (the full survey had 26 alike transits)."""
        count = self.names[self.prefix, what] = self.names.get((self.prefix, what), 0) + 1
        what = what if count == 1 else f"{what}-{count}"
        return f"{self.prefix[:63 - len(what)]}/{what}"

    def _turn_time(self, angle_rad: float) -> float:
        return max(self.turn_s, abs(angle_rad) / self.rate, MIN_MOTION_S)

    def facing(self, yaw: float) -> bool:
        """True when the vehicle is unrolled and at ``yaw``."""
        return (abs(wrap_angle_float(self.attitude[2] - yaw)) <= _AT_ATTITUDE_RAD
                and abs(self.attitude[0]) <= _AT_ATTITUDE_RAD)

    def settle(self, pitch: float, what: str = "settle") -> None:
        roll0, pitch0, yaw = self.attitude
        if abs(roll0) <= _AT_ATTITUDE_RAD and abs(pitch - pitch0) <= _AT_ATTITUDE_RAD:
            return
        duration = self._turn_time(max(abs(roll0), abs(pitch - pitch0)))
        self.add(SettleLeg(
            kind="settle", name=self.name(what), duration_s=float(duration), profile=self.profile,
            attitude_deg=(0.0, math.degrees(pitch), math.degrees(wrap_angle_float(yaw)))))
        self.attitude = np.array([0.0, pitch, yaw])

    def turn_to(self, yaw: float) -> None:
        """Rotate about yaw to ``yaw``, settling level first if needed."""
        delta = wrap_angle_float(yaw - self.attitude[2])
        if abs(delta) <= _AT_ATTITUDE_RAD:
            return
        self.settle(0.0, "level")
        self.add(RotateLeg(
            kind="rotate", name=self.name("turn"), axis="yaw", angle_deg=math.degrees(delta),
            duration_s=float(self._turn_time(delta)), profile=self.profile))
        self.attitude = np.array([0.0, 0.0, wrap_angle_float(self.attitude[2] + delta)])

    def move(self, target: np.ndarray, what: str, duration_s: float | None = None) -> None:
        delta = snap(np.asarray(target, dtype=float) - self.position)
        length = float(np.linalg.norm(delta))
        if length <= _AT_STATION_M:
            return
        duration = duration_s if duration_s is not None else max(length / self.speed, MIN_MOTION_S)
        self.add(TranslateLeg(
            kind="translate", name=self.name(what), frame="earth", duration_s=float(duration),
            profile=self.profile, delta_m=_vector(delta)))
        self.position = self.position + delta

    def goto(self, target: np.ndarray, pitch: float, yaw: float, what: str = "transit") -> None:
        """Transit to a station and attitude: turn (level) if the heading differs, move, settle."""
        self.turn_to(yaw)
        self.move(target, what)
        self.settle(pitch)

    def arc(self, heave: np.ndarray, out: np.ndarray, duration_s: float, what: str) -> None:
        """Strategy One's motion: a heave while moving ``out`` and back, in the earth frame.

        A ``parallel`` of the heave (duration T) and a ``sequence`` out and back (T/2
        each), as the paper's Table 3 mission; without ``out`` the heave alone.
        """
        heave_leg = TranslateLeg(
            kind="translate", name=self.name(f"{what}-heave"), frame="earth",
            duration_s=float(duration_s), profile=self.profile, delta_m=_vector(heave))
        if float(np.linalg.norm(out)) <= _AT_STATION_M:
            self.add(heave_leg)
        else:
            half = float(duration_s / 2.0)
            self.add(ParallelLeg(kind="parallel", name=self.name(what), legs=(
                heave_leg,
                SequenceLeg(kind="sequence", name=self.name(f"{what}-surge"), legs=(
                    TranslateLeg(kind="translate", name=self.name(f"{what}-out"), frame="earth",
                                 duration_s=half, profile=self.profile, delta_m=_vector(out)),
                    TranslateLeg(kind="translate", name=self.name(f"{what}-back"), frame="earth",
                                 duration_s=half, profile=self.profile,
                                 delta_m=tuple(float(-x) for x in out)),
                )),
            )))
        self.position = self.position + np.asarray(heave, dtype=float)


# --- the geometric legs --------------------------------------------------------------------
def _front_arc(b: _Builder, f: BulbFrame, path: tuple, *, standoff_m: float, ahead_m: float,
               surge_m: float, direction: str, pitch_deg, duration_s: float | None) -> None:
    """Fig. 5, Strategy One, generalised: a heave down (or up) the front of the nose while
    surging out by ``surge_m`` and back.

    The arc's ends are ``ahead_m`` ahead of the tip (station −ahead_m) on the bulb's
    vertical plane, ``standoff_m`` (hull to bulb) above the top and below the bottom:
    heights ±(r + R + standoff_m) about the axis, the upper one no higher than
    ``min_depth_m`` allows. The pool bulb with the defaults gives the paper's motion: a
    2.5 m heave (±1.25 m about the nose at 2.75 m depth) with −0.5 m and back in surge.
    ``pitch_deg: keep`` keeps the pitch the vehicle has when it already faces the bulb
    (Strategy Three keeps −20°), and is level otherwise.
    """
    rho = f.r + f.R + standoff_m
    high, low = min(rho, f.h_limit), -rho
    if high - low < 0.01:
        raise MissionError(Problem(path, f"no room for a front arc: its top end would be at height "
                                   f"{high:.3f} m above the axis, not above its bottom end {low:.3f} m "
                                   f"(bulb.min_depth_m = {f.setup.min_depth_m:g} m)"))
    start_h, end_h = (high, low) if direction == "down" else (low, high)
    if pitch_deg == "keep":
        pitch = float(b.attitude[1]) if b.facing(f.face_yaw) else 0.0
    else:
        pitch = math.radians(pitch_deg)
    b.goto(f.at(-ahead_m, start_h), pitch, f.face_yaw)
    heave = (end_h - start_h) * EARTH_UP
    duration = duration_s if duration_s is not None else max(abs(end_h - start_h) / b.speed, MIN_MOTION_S)
    b.arc(heave, surge_m * f.axis, duration, "arc")


def _auto_tilt(f: BulbFrame, path: tuple, radial: np.ndarray, rho: float) -> float:
    """The tilt at which the camera's optical axis meets the bulb at the middle of the
    camera's useful range (mean of ``range_m``), for a pass at ``rho`` along ``radial``.

    Evaluated over the middle of the cylinder (station r + L/2), by bisection on the tilt in
    [0.5°, 60°]; the hit distance decreases as the camera tilts towards the bulb.
    """
    camera, bulb = f.setup.camera, f.bulb
    target = float(np.mean(camera.range_m))
    centre = f.at(f.r + bulb.length_m / 2.0, 0.0) + rho * radial
    inward = -radial

    def distance(tilt: float) -> float:
        look = -math.cos(tilt) * f.axis + math.sin(tilt) * inward
        pitch, yaw = _attitude_looking(look)
        rot = rotation_from_euler(np.array([0.0, pitch, yaw]))
        return bulb.ray_distance_m(centre + rot @ camera.position_body_m, rot @ camera.direction_body,
                          100.0 * (bulb.radius_m + bulb.length_m + target))

    lo, hi = math.radians(0.5), math.radians(60.0)
    d_lo, d_hi = distance(lo), distance(hi)
    if not (d_lo > target > d_hi):
        raise MissionError(Problem(path + ("tilt_deg",), (
            f"auto: no tilt in [0.5°, 60°] points the optical axis at the bulb {target:g} m away "
            f"(the middle of camera.range_m); at 0.5° it meets the bulb at {d_lo:.3g} m, at 60° at "
            f"{d_hi:.3g} m: change standoff_m or give tilt_deg")))
    for _ in range(40):  # 60° / 2⁴⁰: far below any angle that matters
        mid = 0.5 * (lo + hi)
        if distance(mid) > target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class _PassStyle(TypedDict):
    """The keywords a bulb survey gives each of its passes (:func:`_pass`)."""
    standoff_m: float
    tilt_deg: float | Literal["auto"]
    duration_s: float | None


class _SideStyle(TypedDict):
    """The keywords a side-transects leg gives each side (:func:`_side_group`)."""
    standoff_m: float
    pitch: float
    transect_s: float | None


def _pass(b: _Builder, f: BulbFrame, path: tuple, *, top: bool, standoff_m: float, azimuth_deg: float,
          tilt_deg: float | Literal["auto"], from_m: float, to_m: float, duration_s: float | None,
          from_key: str = "from_m", to_key: str = "to_m") -> None:
    """Fig. 7, Strategy Two, generalised: parallel to the free surface along the bulb.

    The pass runs parallel to the axis, ``standoff_m`` (hull to bulb) from the cylinder, at
    ``azimuth_deg`` around the axis from straight above (top) or below (bottom), positive
    towards starboard; from station ``from_m`` to ``to_m``. The camera looks at the bulb
    from ahead of it (along −â), tilted towards the axis by ``tilt_deg``: at azimuth 0 the
    paper's pitch, −20° over the top and +20° under the bottom (Section 4.2). A pass at
    another azimuth (over a shoulder, when the top is too close to the surface for ODIN to
    pass above it) turns and pitches so that the camera leans towards the axis the same way.
    """
    rho = f.r + f.R + standoff_m
    phi = math.radians(azimuth_deg)
    vertical = EARTH_UP if top else -EARTH_UP
    radial = math.cos(phi) * vertical + math.sin(phi) * f.side
    depth = float(f.bulb.nose_m[2] + rho * radial[2])
    if depth < f.setup.min_depth_m - 1e-12:
        shallowest = float(f.bulb.nose_m[2]) - f.setup.min_depth_m
        hint = (f"use |azimuth_deg| >= {math.degrees(math.acos(shallowest / rho)):.1f} (the pass moves "
                "over a shoulder) or a smaller standoff_m" if 0.0 < shallowest < rho
                else "move the bulb deeper")
        from odinc.model.bulb import ODIN_RADIUS_M

        margin = f.setup.clearance_margin_m
        why = (f" = ODIN's radius {ODIN_RADIUS_M:g} m + bulb.clearance_margin_m {margin:g} m"
               if abs(f.setup.min_depth_m - (ODIN_RADIUS_M + margin)) < 1e-12 else "")
        if why and hint == "move the bulb deeper":
            hint = "move the bulb deeper or make bulb.clearance_margin_m smaller"
        raise MissionError(Problem(path + ("azimuth_deg",), (
            f"the pass would run at depth {depth:.3f} m, shallower than bulb.min_depth_m = "
            f"{f.setup.min_depth_m:g} m{why} (the bulb's top is {float(f.bulb.nose_m[2]) - f.r:g} m "
            f"deep; the pass is r + R + standoff_m = {rho:.3g} m from the axis): {hint}")))
    check_station(f, path + (from_key,), from_m)
    check_station(f, path + (to_key,), to_m)
    tilt = _auto_tilt(f, path, radial, rho) if tilt_deg == "auto" else math.radians(tilt_deg)
    look = -math.cos(tilt) * f.axis - math.sin(tilt) * radial
    pitch, yaw = _attitude_looking(look)
    offset_h, offset_y = float(-radial[2]), float(radial @ f.side)
    b.goto(f.at(from_m, rho * offset_h, rho * offset_y), pitch, yaw)
    end = f.at(to_m, rho * offset_h, rho * offset_y)
    length = abs(to_m - from_m)
    b.move(end, "pass", duration_s if duration_s is not None else max(length / b.speed, MIN_MOTION_S))


def _station_arc_length(f: BulbFrame, station_m: float) -> float:
    """Arc length from the tip along the bulb's waterline outline to a station, m."""
    if station_m < f.r:
        return f.r * math.acos((f.r - station_m) / f.r)
    return 0.5 * math.pi * f.r + station_m - f.r


def _auto_stations(f: BulbFrame, path: tuple, standoff_m: float, spacing_m: float | None) -> list[float]:
    """Stations from half a spacing aft of the tip to the last allowed station, evenly
    spaced along the waterline outline (around the nose, then along the cylinder) at most
    ``spacing_m`` apart; default spacing 0.8 of the camera's footprint 2 D tan(fov_h/2)
    at standoff D."""
    if f.s_max < 0.0:
        raise MissionError(Problem(path, f"the bulb is too short for side transects: the last allowed "
                                   f"station is {f.s_max:.3g} m aft of the tip"))
    width = spacing_m if spacing_m is not None else (
        FOOTPRINT_OVERLAP * 2.0 * standoff_m * math.tan(float(f.setup.camera.fov_rad[0]) / 2.0))
    last = _station_arc_length(f, f.s_max)
    first = min(0.5 * width, last)
    count = math.ceil((last - first) / width - 1e-9) + 1 if last > first else 1
    out = []
    for ell in np.linspace(first, last, count):
        out.append(f.r * (1.0 - math.cos(ell / f.r)) if ell < 0.5 * math.pi * f.r
                   else f.r + ell - 0.5 * math.pi * f.r)
    return out


def _transect_base(f: BulbFrame, station_m: float, sign: float, standoff_m: float):
    """Foot of a side transect at the axis' height and its inward horizontal normal.

    On the cylinder the vehicle is beside it, r + R + D from the axis; on the nose
    (station < r) on the horizontal normal through the waterline point at that station,
    r + R + D from the nose centre, facing the centre.
    """
    reach = f.r + f.R + standoff_m
    if station_m < f.r:
        alpha = math.acos((f.r - station_m) / f.r)
        normal = math.cos(alpha) * f.axis + math.sin(alpha) * sign * f.side
        return f.bulb.nose_m + reach * normal, normal
    normal = sign * f.side
    return f.at(station_m, 0.0) + reach * normal, normal


def _side_group(b: _Builder, f: BulbFrame, path: tuple, *, sign: float, stations: list[float],
                standoff_m: float, pitch: float, down_first: bool, transect_s: float | None,
                label: str) -> bool:
    """Vertical transects at ``stations`` (in the order given) on one side, alternately down
    and up between heights +min(r, limit) and −r about the axis, each facing the bulb.

    Returns whether the next transect would go down.
    """
    high, low = min(f.r, f.h_limit), -f.r
    if high - low < 0.01:
        raise MissionError(Problem(path, f"no room for side transects: the bulb's side spans heights "
                                   f"{low:g} .. {high:.3g} m about the axis below bulb.min_depth_m"))
    down = down_first
    for k, station in enumerate(stations):
        base, normal = _transect_base(f, station, sign, standoff_m)
        yaw = math.atan2(-normal[1], -normal[0])
        start_h, end_h = (high, low) if down else (low, high)
        b.goto(base + start_h * EARTH_UP, pitch, yaw)
        duration = transect_s if transect_s is not None else max((high - low) / b.speed, MIN_MOTION_S)
        b.move(base + end_h * EARTH_UP, f"{label}-{k + 1}", duration)
        down = not down
    return down


def _side_transects(b: _Builder, f: BulbFrame, path: tuple, leg: SideTransectsLeg) -> None:
    """Fig. 6: transects at stations along the sides; both sides go starboard from the hull
    to the tip, around the front of the nose, then port from the tip to the hull."""
    if leg.stations_m is not None:
        for i, station in enumerate(leg.stations_m):
            check_station(f, path + ("stations_m", i), station)
        stations = sorted(leg.stations_m)
    else:
        stations = _auto_stations(f, path, leg.standoff_m, leg.spacing_m)
    pitch = math.radians(leg.pitch_deg)
    kw = _SideStyle(standoff_m=leg.standoff_m, pitch=pitch, transect_s=leg.transect_s)
    down = leg.first == "down"
    if leg.sides == "both":
        down = _side_group(b, f, path, sign=1.0, stations=stations[::-1], down_first=down,
                           label="starboard", **kw)
        reach = f.r + f.R + leg.standoff_m
        height = min(f.r, f.h_limit) if down else -f.r  # where the last transect ended
        b.goto(f.bulb.nose_m + reach * f.axis + height * EARTH_UP, pitch, f.face_yaw, "around-nose")
        _side_group(b, f, path, sign=-1.0, stations=stations, down_first=down, label="port", **kw)
    else:
        sign = 1.0 if leg.sides == "starboard" else -1.0
        _side_group(b, f, path, sign=sign, stations=stations[::-1], down_first=down,
                    label=leg.sides, **kw)


def _bulb_survey(b: _Builder, f: BulbFrame, path: tuple, leg: BulbSurveyLeg) -> None:
    """Fig. 8, completed: every part of the bulb's surface from these legs, in one loop.

    1. Top: a ``top-pass`` from ``ahead_m`` ahead of the tip to the hull; when the top is
       too close to the surface for ODIN to pass above it at ``standoff_m`` (the full-size
       bulb of Fig. 4 is 0.5 m deep), a pass over the starboard shoulder instead, at the
       smallest azimuth the free-surface limit allows (and one over the port shoulder at
       the end).
    2. Starboard ``side-transects`` from the hull to the tip (around the nose's side).
    3. The ``front-arc`` down the nose, level.
    4. A ``bottom-pass`` from ahead of the tip to the hull.
    5. Port ``side-transects`` from the hull to the tip.
    6. (Shoulder case) the port shoulder pass.
    """
    rho = f.r + f.R + leg.standoff_m
    room = float(f.bulb.nose_m[2]) - f.setup.min_depth_m
    if room >= rho:
        shoulders = [0.0]
    elif room > 0.0:
        phi = math.degrees(math.acos(room / rho))
        shoulders = [phi, -phi]
    else:
        raise MissionError(Problem(path, f"the bulb's nose centre is above bulb.min_depth_m = "
                                   f"{f.setup.min_depth_m:g} m: no pass over the top is possible"))
    pass_kw = _PassStyle(standoff_m=leg.standoff_m, tilt_deg=leg.tilt_deg, duration_s=None)
    inner = b.prefix
    b.prefix = f"{inner}/top"
    _pass(b, f, path, top=True, azimuth_deg=shoulders[0], from_m=-leg.ahead_m, to_m=f.s_max, **pass_kw)
    stations = _auto_stations(f, path, leg.side_standoff_m, leg.spacing_m)
    side_kw = _SideStyle(standoff_m=leg.side_standoff_m, pitch=0.0, transect_s=None)
    b.prefix = f"{inner}/sides"
    _side_group(b, f, path, sign=1.0, stations=stations[::-1], down_first=True, label="starboard",
                **side_kw)
    b.prefix = f"{inner}/front"
    _front_arc(b, f, path, standoff_m=leg.standoff_m, ahead_m=leg.ahead_m, surge_m=leg.surge_m,
               direction="down", pitch_deg=0.0, duration_s=None)
    b.prefix = f"{inner}/bottom"
    _pass(b, f, path, top=False, azimuth_deg=0.0, from_m=-leg.ahead_m, to_m=f.s_max, **pass_kw)
    b.prefix = f"{inner}/sides"
    _side_group(b, f, path, sign=-1.0, stations=stations[::-1], down_first=False, label="port",
                **side_kw)
    if len(shoulders) > 1:
        b.prefix = f"{inner}/top"
        _pass(b, f, path, top=True, azimuth_deg=shoulders[1], from_m=-leg.ahead_m, to_m=f.s_max,
              **pass_kw)
    b.prefix = inner


def expand_survey_leg(leg, path: tuple, setup: SurveySetup, profile: str,
                      rotation: np.ndarray, position_m: np.ndarray, check: Check) -> tuple:
    """Expand a geometric leg into primitive legs, given the pose where it begins.

    Parameters
    ----------
    leg : FrontArcLeg | PassLeg | SideTransectsLeg | BulbSurveyLeg
    path : tuple
        The leg's field path; the caller plans every child under it, so messages and
        plan output point at the geometric leg's line in the file.
    setup : SurveySetup
    profile : str
        The mission's default time law.
    rotation : (3, 3)
        Planned attitude where the leg begins.
    position_m : (3,)
        Planned position there, earth frame.
    check : callable
        The mission format's bounds on each primitive leg made (:data:`Check`).

    Returns
    -------
    tuple of primitive leg records (``translate``, ``rotate``, ``settle``, ``parallel``), each
    named ``NAME/what`` with NAME the leg's ``name`` or kind.

    Raises
    ------
    MissionError
        A design the bulb does not allow (a pass above the free surface, a station aft of
        the hull, no tilt for ``tilt_deg: auto``), with the offending key's path.
    OutOfBounds
        A primitive leg out of the format's bounds (the first made).
    """
    f = BulbFrame(setup)
    problem = no_station_problem(f, leg.kind)
    if problem is not None:
        raise MissionError(problem)
    b = _Builder(leg.name or leg.kind, leg, profile, rotation, position_m, check)
    if isinstance(leg, FrontArcLeg):
        _front_arc(b, f, path, standoff_m=leg.standoff_m, ahead_m=leg.ahead_m, surge_m=leg.surge_m,
                   direction=leg.direction, pitch_deg=leg.pitch_deg, duration_s=leg.duration_s)
    elif isinstance(leg, PassLeg):
        top = leg.kind == "top-pass"
        near, far = -DEFAULT_AHEAD_M, f.s_max
        from_m = leg.from_m if leg.from_m is not None else (far if top else near)
        to_m = leg.to_m if leg.to_m is not None else (near if top else far)
        if abs(from_m - to_m) < 0.01:
            raise MissionError(Problem(path, f"from_m = {from_m:g} m and to_m = {to_m:g} m are the same "
                                       "station: a pass must move at least 0.01 m along the bulb"))
        _pass(b, f, path, top=top, standoff_m=leg.standoff_m, azimuth_deg=leg.azimuth_deg,
              tilt_deg=leg.tilt_deg, from_m=from_m, to_m=to_m, duration_s=leg.duration_s)
    elif isinstance(leg, SideTransectsLeg):
        _side_transects(b, f, path, leg)
    elif isinstance(leg, BulbSurveyLeg):
        _bulb_survey(b, f, path, leg)
    else:
        raise TypeError(f"not a geometric leg: {leg!r}")
    if not b.legs:
        raise MissionError(Problem(path, "expands to no motion: the vehicle is already where the leg "
                                   "would end; remove it or use a 'hold'"))
    return tuple(b.legs)
