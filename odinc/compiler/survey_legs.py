"""Surveying a bulbous bow: geometric legs, clearance and camera coverage (Section 4).

The paper surveys "a cylindrical solid capped by a hemisphere" (Section 4, Fig. 4) with a
forward-looking camera at ODIN's equator, using three hand-designed strategies: the
semi-circle in front of the nose (Fig. 5, Strategy One), the pitched pass parallel to the
free surface along the top (Fig. 7, Strategy Two) and their concatenation (Fig. 8,
Strategy Three); Fig. 6 adds "repeated transects" along the sides. This module turns those
designs into **geometric legs** that a mission states in terms of the bulb, and expands
each into the primitive legs of :mod:`odinc.spec.schema` (``translate`` in the earth frame,
``rotate`` about yaw, ``settle``, ``parallel``, ``sequence``), so that planning, controls
and the schedule see only primitive legs. It then checks the planned path's clearance and
measures what the camera sees (:mod:`odinc.model.bulb` is the geometry kernel).

Bulb frame and stations
-----------------------
c is the nose centre, â the axis (from the hull to the nose), û = earth up (0, 0, −1),
v̂ = â × û the ship's starboard; r the radius, L the cylinder's length (see
:class:`odinc.model.bulb.Bulb`). A **station** s is a distance aft of the nose tip along the axis:
s = 0 at the tip, s = r where the nose joins the cylinder, s = r + L at the hull;
negative stations are ahead of the tip. A point is c + (r − s) â + h û + y v̂ (height h
above the axis, y to starboard). ODIN is a sphere of radius R = 0.32 m (Table 1); a
**standoff** is a gap between ODIN's hull and the bulb's surface — with the camera at the
equator (Section 2.1), the camera's distance to the surface straight ahead.

Where a geometric leg starts
----------------------------
Each geometric leg has a start station fixed by its keys and the bulb. If the vehicle is
not there when the leg begins (position within 1 µm, attitude within 1e-9 rad), the leg
first **transits** there with primitive legs: (1) if the heading must change, it settles
level (if pitched or rolled) and rotates about yaw; (2) it translates in a straight line in
the earth frame; (3) it settles to the leg's pitch. Straight transits may pass close to the
bulb: the clearance check below reports it with the leg, time and distance. So the paper's
Strategy Three is a ``top-pass`` followed by a ``front-arc`` that starts where the pass
ended (no transit), while a ``bulb-survey`` moves between its parts by itself.

Geometric legs face the bulb with the vehicle's bow (body x), as the paper's forward
camera requires; a camera mounted otherwise changes only what is seen. They keep the
vehicle's centre at least ``bulb.min_depth_m`` below the free surface (default
R + ``clearance_margin_m``) and its hull ``clearance_margin_m`` ahead of the plane where
the bulb joins the hull (the hull itself is not otherwise modelled).

Timing: translations last length / ``speed_m_s`` (the mean speed; the cubic law peaks at
1.5 times it), attitude changes max(``turn_s``, angle / ``turn_rate_deg_s``), every motion
at least 1 s; a ``duration_s`` given on a leg fixes its main motion instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from odinc.model.bulb import Bulb, SurfaceSamples, sample_surface
from odinc.model.camera import Camera, Coverage, coverage
from odinc.errors import MissionError, Problem, format_path
from odinc.model.kinematics import euler_from_rotation, rotation_from_euler
from odinc.spec.schema import (
    BulbSurveyLeg,
    FrontArcLeg,
    Mission,
    ParallelLeg,
    PassLeg,
    RotateLeg,
    SequenceLeg,
    SettleLeg,
    SideTransectsLeg,
    TranslateLeg,
)
from odinc.spec.presets import ODIN_RADIUS_M

#: Poses for coverage are sampled at most this far apart in time, and at every leg's ends.
POSE_STEP_S = 0.1
#: Clearance is evaluated at points at most this far apart along the path (and at least
#: every POSE_STEP_S): the distance is 1-Lipschitz, so the reported minimum is within half
#: of it (5 mm) of the exact one.
CLEARANCE_STEP_M = 0.01
#: Automatic side-transect stations are this fraction of a camera footprint apart.
FOOTPRINT_OVERLAP = 0.8
#: Default distance of the passes' and the front arc's ends ahead of the nose tip, m
#: (Strategy Three: the top pass ends at x = −5 m, 0.5 m ahead of the pool bulb's tip).
DEFAULT_AHEAD_M = 0.5
#: No generated motion is shorter than this (a 1 mm transit still takes a second).
MIN_MOTION_S = 1.0

_AT_STATION_M = 1e-6
_AT_ATTITUDE_RAD = 1e-9
_UP = np.array([0.0, 0.0, -1.0])


def _snap(v: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """``v`` with components smaller than ``tol`` set to zero (rounding of cos/sin)."""
    v = np.array(v, dtype=float)
    v[np.abs(v) < tol] = 0.0
    return v


def _wrap(angle_rad: float) -> float:
    """An angle in (−π, π]."""
    a = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if a == -math.pi else a


@dataclass(frozen=True, eq=False)
class SurveySetup:
    """The resolved ``bulb:`` and ``camera:`` sections of a mission (SI units).

    Attributes
    ----------
    bulb : Bulb
    camera : Camera
    clearance_margin_m : float
        Smallest allowed gap between ODIN's hull and the bulb, m.
    min_depth_m : float
        Shallowest depth of the vehicle's centre that geometric legs plan, m.
    sample_spacing_m : float
        Surface sample size for coverage, m.
    vehicle_radius_m : float
        ODIN's hull radius (Table 1: diameter 0.64 m).
    """

    bulb: Bulb
    camera: Camera
    clearance_margin_m: float
    min_depth_m: float
    sample_spacing_m: float
    vehicle_radius_m: float = ODIN_RADIUS_M


def survey_setup(mission: Mission) -> SurveySetup | None:
    """The mission's bulb and camera, or None without a ``bulb:`` section.

    Raises
    ------
    MissionError
        A ``camera:`` without a ``bulb:`` (there would be nothing to see).
    """
    if mission.bulb is None:
        if mission.camera is not None:
            raise MissionError(Problem(("camera",), "a camera is given but no 'bulb:': coverage is "
                                       "measured on a bulb; add a bulb or remove the camera"))
        return None
    spec = mission.bulb
    bulb = spec.resolved()
    margin = spec.clearance_margin_m
    return SurveySetup(
        bulb=bulb,
        camera=mission.camera.resolved() if mission.camera is not None else Camera(),
        clearance_margin_m=margin,
        min_depth_m=spec.min_depth_m if spec.min_depth_m is not None else ODIN_RADIUS_M + margin,
        sample_spacing_m=spec.spacing_or_default(bulb),
    )


# --- geometry of the bulb frame ------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Frame:
    """Stations, heights and limits of one bulb (see the module docstring)."""

    setup: SurveySetup

    @property
    def bulb(self) -> Bulb:
        return self.setup.bulb

    @property
    def r(self) -> float:
        return self.bulb.radius_m

    @property
    def R(self) -> float:  # ODIN's radius: the textbook symbol
        return self.setup.vehicle_radius_m

    @property
    def axis(self) -> np.ndarray:
        """â with rounding noise (cos π/2 ≈ 6e-17) snapped to zero, (3,)."""
        return _snap(self.bulb.axis)

    @property
    def side(self) -> np.ndarray:
        """v̂ = â × û, the ship's starboard, (3,)."""
        return _snap(np.cross(self.bulb.axis, _UP))

    @property
    def face_yaw(self) -> float:
        """The yaw at which body x points along −â, at the bulb from ahead of it."""
        return _wrap(self.bulb.heading_rad + math.pi)

    @property
    def s_max(self) -> float:
        """Last station a vehicle may occupy: its hull the margin ahead of the hull plane."""
        return self.r + self.bulb.length_m - self.R - self.setup.clearance_margin_m

    @property
    def h_limit(self) -> float:
        """Highest height above the axis allowed by ``min_depth_m``, m."""
        return float(self.bulb.nose_m[2]) - self.setup.min_depth_m

    def at(self, station_m: float, height_m: float, starboard_m: float = 0.0) -> np.ndarray:
        """Earth point c + (r − s) â + h û + y v̂, (3,)."""
        return (self.bulb.nose_m + (self.r - station_m) * self.axis + height_m * _UP
                + starboard_m * self.side)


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

    def __init__(self, prefix: str, leg, profile: str, rotation: np.ndarray, position: np.ndarray):
        self.prefix = prefix
        self.speed = leg.speed_m_s
        self.turn_s = leg.turn_s
        self.rate = math.radians(leg.turn_rate_deg_s)
        self.profile = leg.profile or profile
        self.legs: list = []
        self.position = np.array(position, dtype=float)
        self.attitude = euler_from_rotation(np.asarray(rotation, dtype=float))

    def name(self, what: str) -> str:
        keep = 63 - len(what)
        return f"{self.prefix[:keep]}/{what}"

    def _turn_time(self, angle_rad: float) -> float:
        return max(self.turn_s, abs(angle_rad) / self.rate, MIN_MOTION_S)

    def facing(self, yaw: float) -> bool:
        """True when the vehicle is unrolled and at ``yaw``."""
        return (abs(_wrap(self.attitude[2] - yaw)) <= _AT_ATTITUDE_RAD
                and abs(self.attitude[0]) <= _AT_ATTITUDE_RAD)

    def settle(self, pitch: float, what: str = "settle") -> None:
        roll0, pitch0, yaw = self.attitude
        if abs(roll0) <= _AT_ATTITUDE_RAD and abs(pitch - pitch0) <= _AT_ATTITUDE_RAD:
            return
        duration = self._turn_time(max(abs(roll0), abs(pitch - pitch0)))
        self.legs.append(SettleLeg(
            kind="settle", name=self.name(what), duration_s=duration, profile=self.profile,
            attitude_deg=(0.0, math.degrees(pitch), math.degrees(_wrap(yaw)))))
        self.attitude = np.array([0.0, pitch, yaw])

    def turn_to(self, yaw: float) -> None:
        """Rotate about yaw to ``yaw``, settling level first if needed."""
        delta = _wrap(yaw - self.attitude[2])
        if abs(delta) <= _AT_ATTITUDE_RAD:
            return
        self.settle(0.0, "level")
        self.legs.append(RotateLeg(
            kind="rotate", name=self.name("turn"), axis="yaw", angle_deg=math.degrees(delta),
            duration_s=self._turn_time(delta), profile=self.profile))
        self.attitude = np.array([0.0, 0.0, _wrap(self.attitude[2] + delta)])

    def move(self, target: np.ndarray, what: str, duration_s: float | None = None) -> None:
        delta = _snap(np.asarray(target, dtype=float) - self.position)
        length = float(np.linalg.norm(delta))
        if length <= _AT_STATION_M:
            return
        duration = duration_s if duration_s is not None else max(length / self.speed, MIN_MOTION_S)
        self.legs.append(TranslateLeg(
            kind="translate", name=self.name(what), frame="earth", duration_s=duration,
            profile=self.profile, delta_m=tuple(float(x) for x in delta)))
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
            kind="translate", name=self.name(f"{what}-heave"), frame="earth", duration_s=duration_s,
            profile=self.profile, delta_m=tuple(float(x) for x in heave))
        if float(np.linalg.norm(out)) <= _AT_STATION_M:
            self.legs.append(heave_leg)
        else:
            half = duration_s / 2.0
            self.legs.append(ParallelLeg(kind="parallel", name=self.name(what), legs=[
                heave_leg,
                SequenceLeg(kind="sequence", name=self.name(f"{what}-surge"), legs=[
                    TranslateLeg(kind="translate", name=self.name(f"{what}-out"), frame="earth",
                                 duration_s=half, profile=self.profile,
                                 delta_m=tuple(float(x) for x in out)),
                    TranslateLeg(kind="translate", name=self.name(f"{what}-back"), frame="earth",
                                 duration_s=half, profile=self.profile,
                                 delta_m=tuple(float(-x) for x in out)),
                ]),
            ]))
        self.position = self.position + np.asarray(heave, dtype=float)


# --- the geometric legs --------------------------------------------------------------------
def _front_arc(b: _Builder, f: _Frame, path: tuple, *, standoff_m: float, ahead_m: float,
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
    heave = (end_h - start_h) * _UP
    duration = duration_s if duration_s is not None else max(abs(end_h - start_h) / b.speed, MIN_MOTION_S)
    b.arc(heave, surge_m * f.axis, duration, "arc")


def _check_station(f: _Frame, where: tuple, station_m: float) -> None:
    """Raise at field path ``where`` when a station is aft of the last allowed one."""
    if station_m > f.s_max + 1e-12:
        raise MissionError(Problem(where, (
            f"station {station_m:g} m aft of the tip is too far aft: at most r + L − R − margin = "
            f"{f.r:g} + {f.bulb.length_m:g} − {f.R:g} − {f.setup.clearance_margin_m:g} = "
            f"{f.s_max:.4g} m, so that ODIN's hull stays the clearance margin ahead of the hull")))


def _ray_hit_m(bulb: Bulb, origin: np.ndarray, direction: np.ndarray, far_m: float) -> float:
    """Distance along a ray to the bulb by sphere tracing (exact for the signed distance);
    inf when it misses within ``far_m``."""
    t = 0.0
    for _ in range(2000):
        d = float(bulb.signed_distance_m(origin + t * direction))
        if d < 1e-9:
            return t
        t += d
        if t > far_m:
            return math.inf
    return t


def _auto_tilt(f: _Frame, path: tuple, radial: np.ndarray, rho: float) -> float:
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
        return _ray_hit_m(bulb, centre + rot @ camera.position_body_m, rot @ camera.direction_body,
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


def _pass(b: _Builder, f: _Frame, path: tuple, *, top: bool, standoff_m: float, azimuth_deg: float,
          tilt_deg, from_m: float, to_m: float, duration_s: float | None,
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
    vertical = _UP if top else -_UP
    radial = math.cos(phi) * vertical + math.sin(phi) * f.side
    depth = float(f.bulb.nose_m[2] + rho * radial[2])
    if depth < f.setup.min_depth_m - 1e-12:
        shallowest = float(f.bulb.nose_m[2]) - f.setup.min_depth_m
        hint = (f"use |azimuth_deg| >= {math.degrees(math.acos(shallowest / rho)):.1f} (the pass moves "
                "over a shoulder) or a smaller standoff_m" if 0.0 < shallowest < rho
                else "move the bulb deeper")
        raise MissionError(Problem(path + ("azimuth_deg",), (
            f"the pass would run at depth {depth:.3f} m, shallower than bulb.min_depth_m = "
            f"{f.setup.min_depth_m:g} m (the bulb's top is {float(f.bulb.nose_m[2]) - f.r:g} m deep; "
            f"the pass is r + R + standoff_m = {rho:.3g} m from the axis): {hint}")))
    _check_station(f, path + (from_key,), from_m)
    _check_station(f, path + (to_key,), to_m)
    tilt = _auto_tilt(f, path, radial, rho) if tilt_deg == "auto" else math.radians(tilt_deg)
    look = -math.cos(tilt) * f.axis - math.sin(tilt) * radial
    pitch, yaw = _attitude_looking(look)
    offset_h, offset_y = float(-radial[2]), float(radial @ f.side)
    b.goto(f.at(from_m, rho * offset_h, rho * offset_y), pitch, yaw)
    end = f.at(to_m, rho * offset_h, rho * offset_y)
    length = abs(to_m - from_m)
    b.move(end, "pass", duration_s if duration_s is not None else max(length / b.speed, MIN_MOTION_S))


def _station_arc_length(f: _Frame, station_m: float) -> float:
    """Arc length from the tip along the bulb's waterline outline to a station, m."""
    if station_m < f.r:
        return f.r * math.acos((f.r - station_m) / f.r)
    return 0.5 * math.pi * f.r + station_m - f.r


def _auto_stations(f: _Frame, path: tuple, standoff_m: float, spacing_m: float | None) -> list[float]:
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


def _transect_base(f: _Frame, station_m: float, sign: float, standoff_m: float):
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


def _side_group(b: _Builder, f: _Frame, path: tuple, *, sign: float, stations: list[float],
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
        b.goto(base + start_h * _UP, pitch, yaw)
        duration = transect_s if transect_s is not None else max((high - low) / b.speed, MIN_MOTION_S)
        b.move(base + end_h * _UP, f"{label}-{k + 1}", duration)
        down = not down
    return down


def _side_transects(b: _Builder, f: _Frame, path: tuple, leg: SideTransectsLeg) -> None:
    """Fig. 6: transects at stations along the sides; both sides go starboard from the hull
    to the tip, around the front of the nose, then port from the tip to the hull."""
    if leg.stations_m is not None:
        for i, station in enumerate(leg.stations_m):
            _check_station(f, path + ("stations_m", i), station)
        stations = sorted(leg.stations_m)
    else:
        stations = _auto_stations(f, path, leg.standoff_m, leg.spacing_m)
    pitch = math.radians(leg.pitch_deg)
    kw = {"standoff_m": leg.standoff_m, "pitch": pitch, "transect_s": leg.transect_s}
    down = leg.first == "down"
    if leg.sides == "both":
        down = _side_group(b, f, path, sign=1.0, stations=stations[::-1], down_first=down,
                           label="starboard", **kw)
        reach = f.r + f.R + leg.standoff_m
        height = min(f.r, f.h_limit) if down else -f.r  # where the last transect ended
        b.goto(f.bulb.nose_m + reach * f.axis + height * _UP, pitch, f.face_yaw, "around-nose")
        _side_group(b, f, path, sign=-1.0, stations=stations, down_first=down, label="port", **kw)
    else:
        sign = 1.0 if leg.sides == "starboard" else -1.0
        _side_group(b, f, path, sign=sign, stations=stations[::-1], down_first=down,
                    label=leg.sides, **kw)


def _bulb_survey(b: _Builder, f: _Frame, path: tuple, leg: BulbSurveyLeg) -> None:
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
    pass_kw = {"standoff_m": leg.standoff_m, "tilt_deg": leg.tilt_deg, "duration_s": None}
    inner = b.prefix
    b.prefix = f"{inner}/top"
    _pass(b, f, path, top=True, azimuth_deg=shoulders[0], from_m=-leg.ahead_m, to_m=f.s_max, **pass_kw)
    stations = _auto_stations(f, path, leg.side_standoff_m, leg.spacing_m)
    side_kw = {"standoff_m": leg.side_standoff_m, "pitch": 0.0, "transect_s": None}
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
                      rotation: np.ndarray, position_m: np.ndarray) -> tuple:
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

    Returns
    -------
    tuple of primitive leg models (``translate``, ``rotate``, ``settle``, ``parallel``), each
    named ``NAME/what`` with NAME the leg's ``name`` or kind.

    Raises
    ------
    MissionError
        A design the bulb does not allow (a pass above the free surface, a station aft of
        the hull, no tilt for ``tilt_deg: auto``), with the offending key's path.
    """
    f = _Frame(setup)
    b = _Builder(leg.name or leg.kind, leg, profile, rotation, position_m)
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


# --- clearance and coverage along the plan --------------------------------------------------
def _leg_times(leg, step_s: float) -> np.ndarray:
    n = max(1, math.ceil(leg.duration_s / step_s - 1e-9))
    return leg.t0_s + leg.duration_s * np.arange(n + 1) / n


def sample_poses(plan, step_s: float = POSE_STEP_S):
    """Planned poses at most ``step_s`` apart and at every leg's ends.

    Returns
    -------
    t_s : (K,)
    rotation : (3, 3, K)
    position_m : (3, K)
    leg_index : (K,) int
        The planned leg each pose belongs to (a leg's end belongs to that leg).
    """
    ts, rots, poss, idx = [], [], [], []
    for k, leg in enumerate(plan.legs):
        t = _leg_times(leg, step_s)
        if k:
            t = t[1:]  # the previous leg's end is this leg's start
        rot, pos, _, _ = leg.state(t)
        ts.append(t)
        rots.append(rot)
        poss.append(pos)
        idx.append(np.full(t.size, k))
    return (np.concatenate(ts), np.concatenate(rots, axis=2), np.concatenate(poss, axis=1),
            np.concatenate(idx))


def _leg_clearance(bulb: Bulb, leg, radius_m: float):
    """(gap (N,), t (N,), position (3, N)) along one leg at most CLEARANCE_STEP_M apart."""
    t = _leg_times(leg, POSE_STEP_S)
    pos = leg.state(t)[1]
    step = float(np.max(np.linalg.norm(np.diff(pos, axis=1), axis=0))) if t.size > 1 else 0.0
    if step > CLEARANCE_STEP_M:
        t = _leg_times(leg, POSE_STEP_S / math.ceil(step / CLEARANCE_STEP_M))
        pos = leg.state(t)[1]
    return bulb.signed_distance_m(pos) - radius_m, t, pos


@dataclass(frozen=True, eq=False)
class SurveyReport:
    """Clearance and coverage of a planned mission around its bulb.

    Attributes
    ----------
    setup : SurveySetup
    samples : SurfaceSamples
        The bulb's surface (hemisphere and cylinder side) in cells of ``setup.sample_spacing_m``.
    coverage : Coverage
        What the camera saw from the sampled poses.
    t_s : (K,)
        Times of the sampled poses (≤ POSE_STEP_S apart, every leg's ends).
    rotation : (3, 3, K)
    position_m : (3, K)
    clearance_min_m : float
        Smallest gap between ODIN's hull and the bulb along the path, m.
    clearance_t_s : float
        When it happens (plan time, s).
    clearance_leg : int
        Index of the planned leg where it happens.
    clearance_position_m : (3,)
        Where the vehicle's centre is then.
    """

    setup: SurveySetup
    samples: SurfaceSamples
    coverage: Coverage
    t_s: np.ndarray
    rotation: np.ndarray
    position_m: np.ndarray
    clearance_min_m: float
    clearance_t_s: float
    clearance_leg: int
    clearance_position_m: np.ndarray


@dataclass(frozen=True, eq=False)
class ClearanceMinimum:
    """The smallest gap between ODIN's hull and the bulb along a plan.

    Attributes
    ----------
    gap_m : float
    t_s : float
        Plan time, s.
    leg : int
        Index of the planned leg.
    position_m : (3,)
        The vehicle's centre then, earth frame.
    """

    gap_m: float
    t_s: float
    leg: int
    position_m: np.ndarray


def _leg_name(leg) -> str:
    """A planned leg's label without the field path the message already starts with."""
    return leg.label.removesuffix(f" ({format_path(leg.path)})")


def check_clearance(setup: SurveySetup, plan) -> ClearanceMinimum:
    """Gap between ODIN's hull and the bulb along the plan; raises on a violation.

    Every planned leg is sampled at most CLEARANCE_STEP_M apart along its path (and at
    least every POSE_STEP_S); the gap is the exact signed distance from the vehicle's
    centre to the bulb minus R (as :func:`odinc.model.bulb.clearance`). It must be at least
    ``clearance_margin_m`` everywhere.

    Raises
    ------
    MissionError
        One problem per planned leg that comes too close, at the leg's field path, naming
        the leg, the time, the gap and where the vehicle is.
    """
    bulb, radius, margin = setup.bulb, setup.vehicle_radius_m, setup.clearance_margin_m
    problems = []
    best = None
    for index, leg in enumerate(plan.legs):
        gap, t, pos = _leg_clearance(bulb, leg, radius)
        k = int(np.argmin(gap))
        if best is None or gap[k] < best.gap_m:
            where = pos[:, k].copy()
            where.setflags(write=False)
            best = ClearanceMinimum(float(gap[k]), float(t[k]), index, where)
        if gap[k] < margin - 1e-12:
            centre = ", ".join(f"{x:.3f}" for x in pos[:, k])
            what = (f"ODIN's hull overlaps the bulb by {-gap[k]:.3f} m" if gap[k] < 0.0
                    else f"ODIN's hull comes within {gap[k]:.3f} m of the bulb")
            depth = gap[k] + radius
            inside = (f"{depth:.3f} m from the surface" if depth >= 0.0
                      else f"{-depth:.3f} m inside the bulb")
            problems.append(Problem(leg.path, (
                f"{_leg_name(leg)}: at plan time t = {t[k]:.2f} s {what} (its centre at ({centre}) m, "
                f"{inside}); allowed: a gap of at least bulb.clearance_margin_m = {margin:g} m")))
    if problems:
        raise MissionError(problems)
    return best


def survey_report(mission: Mission, plan) -> SurveyReport | None:
    """Check clearance and measure coverage along a planned mission; None without a bulb.

    Coverage: the bulb's surface is sampled by :func:`odinc.model.bulb.sample_surface`
    (hemisphere and cylinder side, the part ahead of the hull; cells at most
    ``bulb.sample_spacing_m`` across, default r/10), and a sample counts as seen when the
    camera sees it — inside the field of view and the useful range, and facing it — from
    at least one planned pose, poses taken every POSE_STEP_S and at each leg's ends
    (:func:`odinc.model.bulb.coverage`). The fraction is the seen samples' area over the surface's.

    Raises
    ------
    MissionError
        A clearance violation (:func:`check_clearance`), or a camera without a bulb.
    """
    setup = survey_setup(mission)
    if setup is None:
        return None
    nearest = check_clearance(setup, plan)
    t_s, rotation, position, _ = sample_poses(plan)
    samples = sample_surface(setup.bulb, setup.sample_spacing_m)
    seen = coverage(setup.bulb, setup.camera, samples, rotation, position)
    for arr in (t_s, rotation, position):
        arr.setflags(write=False)
    return SurveyReport(
        setup=setup, samples=samples, coverage=seen, t_s=t_s, rotation=rotation,
        position_m=position, clearance_min_m=nearest.gap_m, clearance_t_s=nearest.t_s,
        clearance_leg=nearest.leg, clearance_position_m=nearest.position_m,
    )


# --- reporting ------------------------------------------------------------------------------
def survey_json(report: SurveyReport, plan) -> dict:
    """``{"coverage": {...}, "clearance_min_m": g, "clearance": {...}}`` for plan.json and
    the summaries."""
    from odinc.report.files import num

    cam = report.setup.camera
    leg = plan.legs[report.clearance_leg]
    return {
        "coverage": {
            "fraction": num(report.coverage.fraction),
            "sampled_points": int(report.samples.count),
            "spacing_m": num(report.setup.sample_spacing_m),
            "seen_area_m2": num(report.coverage.seen_area_m2),
            "surface_area_m2": num(report.setup.bulb.surface_area_m2),
            "poses": int(report.t_s.size),
            "pose_step_s": POSE_STEP_S,
            "camera": {
                "position_m": [num(x) for x in cam.position_body_m],
                "direction": [num(x) for x in cam.direction_body],
                "fov_deg": [num(math.degrees(x)) for x in cam.fov_rad],
                "range_m": [num(x) for x in cam.range_m],
            },
        },
        "clearance_min_m": num(report.clearance_min_m),
        "clearance": {
            "min_m": num(report.clearance_min_m),
            "t_s": num(report.clearance_t_s),
            "leg": report.clearance_leg,
            "field": format_path(leg.path),
            "label": leg.label,
            "position_m": [num(x) for x in report.clearance_position_m],
            "margin_m": num(report.setup.clearance_margin_m),
            "vehicle_radius_m": num(report.setup.vehicle_radius_m),
        },
    }


def survey_summary_text(report: SurveyReport, plan) -> str:
    """One line: coverage and clearance."""
    return coverage_line(survey_json(report, plan))


def coverage_line(data: dict) -> str:
    """The one-line summary of :func:`survey_json`'s output."""
    cov, gap = data["coverage"], data["clearance"]
    return (f"coverage {100.0 * cov['fraction']:.1f} % of {cov['surface_area_m2']:.4g} m² "
            f"({cov['sampled_points']} samples at {cov['spacing_m']:g} m, {cov['poses']} poses); "
            f"clearance min {gap['min_m']:.3f} m at t = {gap['t_s']:.2f} s in {gap['label']} "
            f"(margin {gap['margin_m']:g} m)")


def origin_kind(mission: Mission, path: tuple) -> str:
    """The kind of the mission leg at ``path`` (a geometric leg's kind for its children)."""
    node = mission
    for part in path:
        node = getattr(node, part) if isinstance(part, str) else node[part]
    return node.kind


def coverage_plot_png(report: SurveyReport, title: str) -> bytes:
    """A PNG: the bulb's samples coloured seen/unseen with the planned path (3-D view), and
    the surface unrolled (station along the waterline outline × azimuth about the axis).

    matplotlib is imported here only (Agg canvas, no pyplot state).
    """
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    setup, samples, seen = report.setup, report.samples, report.coverage.seen
    f = _Frame(setup)
    rel = samples.points_m - setup.bulb.nose_m[:, None]
    axial = f.axis @ rel
    azimuth = np.degrees(np.arctan2(f.side @ rel, _UP @ rel))
    # Station along the outline: on the nose the polar angle from the tip times r.
    polar = np.arccos(np.clip(axial / f.r, -1.0, 1.0))
    outline = np.where(samples.on_nose, f.r * polar, 0.5 * math.pi * f.r - axial)

    fig = Figure(figsize=(13, 5.6), dpi=110)
    FigureCanvasAgg(fig)
    fig.suptitle(f"{title}: coverage {100 * report.coverage.fraction:.1f} % of "
                 f"{setup.bulb.surface_area_m2:.3g} m², clearance min {report.clearance_min_m:.2f} m")
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    pts, path = samples.points_m, report.position_m
    # One collection, so that matplotlib sorts the samples by depth (two would overlap).
    colours = np.where(seen[:, None], [[0.17, 0.63, 0.17, 1.0]], [[0.84, 0.15, 0.16, 1.0]])
    ax.scatter(pts[0], pts[1], pts[2], s=3, c=colours, depthshade=False)
    ax.plot(path[0], path[1], path[2], color="tab:blue", lw=1.0)
    ax.scatter(*path[:, :1], color="black", s=25)
    everything = np.concatenate([pts, path], axis=1)
    lo, hi = everything.min(axis=1), everything.max(axis=1)
    half = 0.5 * float(np.max(hi - lo))
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] + half, mid[2] - half)  # z down: deeper is lower on the page
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("depth z (m)")
    ax.view_init(elev=25, azim=-125)
    from matplotlib.lines import Line2D

    ax.legend(handles=[
        Line2D([], [], ls="", marker="o", color="tab:green", label="seen"),
        Line2D([], [], ls="", marker="o", color="tab:red", label="not seen"),
        Line2D([], [], color="tab:blue", label="planned path"),
        Line2D([], [], ls="", marker="o", color="black", label="start"),
    ], loc="upper left", fontsize=8)

    ax2 = fig.add_subplot(1, 2, 2)
    # The seen fraction (by area) of the samples in cells about two sample spacings wide
    # (one spacing aliases with the staggered rings); cells without a sample (near the tip,
    # where the rings are short) stay blank.
    spacing = 2.0 * setup.sample_spacing_m
    x_edges = np.linspace(0.0, float(outline.max()) + 1e-9,
                          max(2, math.ceil(outline.max() / spacing)) + 1)
    y_edges = np.linspace(-180.0, 180.0, max(4, math.ceil(2.0 * math.pi * f.r / spacing)) + 1)
    area, _, _ = np.histogram2d(outline, azimuth, [x_edges, y_edges], weights=samples.area_m2)
    seen_area, _, _ = np.histogram2d(outline[seen], azimuth[seen], [x_edges, y_edges],
                                     weights=samples.area_m2[seen])
    fraction = np.ma.masked_where(area <= 0.0, seen_area / np.where(area > 0.0, area, 1.0))
    mesh = ax2.pcolormesh(x_edges, y_edges, fraction.T, cmap="RdYlGn", vmin=0.0, vmax=1.0)
    fig.colorbar(mesh, ax=ax2, label="fraction of the cell seen", fraction=0.05, pad=0.02)
    ax2.axvline(0.5 * math.pi * f.r, color="black", lw=0.8, ls="--")
    ax2.text(0.5 * math.pi * f.r, 0.98, " nose | cylinder ", fontsize=8, ha="center", va="top",
             transform=ax2.get_xaxis_transform(),
             bbox={"facecolor": "white", "edgecolor": "none", "pad": 1.0})
    ax2.set_xlabel("distance from the nose tip along the surface (m); the hull is at the right")
    ax2.set_ylabel("azimuth about the bulb's axis (°)")
    ax2.set_yticks([-180, -90, 0, 90, 180], ["-180 bottom", "-90 port", "0 top", "90 starboard",
                                             "180 bottom"])
    ax2.set_title("the surface unrolled", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
