"""The frame of a bulb survey (:mod:`odinc.compiler.survey.legs`): the resolved ``bulb:``
and ``camera:`` sections, the bulb's stations and heights, and the limits on them: how far
aft a leg may go (the hull plane, the margin and the fitted path's room, or
``bulb.hull_standoff_m``) and how high (``bulb.min_depth_m``). docs/design/compiler.md."""

from __future__ import annotations

import math

import numpy as np

from odinc._numeric import wrap_angle_float
from odinc._record import Record, record
from odinc.errors import MissionError, Problem
from odinc.model.bulb import ODIN_RADIUS_M, Bulb
from odinc.model.camera import Camera

#: Earth up, û = (0, 0, −1) (earth z is down).
EARTH_UP = np.array([0.0, 0.0, -1.0])


def snap(v: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """``v`` with components smaller than ``tol`` set to zero (rounding of cos/sin)."""
    v = np.array(v, dtype=float)
    v[np.abs(v) < tol] = 0.0
    return v


@record
class SurveySetup(Record):
    """The resolved ``bulb:`` and ``camera:`` sections of a mission (SI units).

    Attributes
    ----------
    bulb : Bulb
    camera : Camera
    clearance_margin_m : float
        Smallest allowed gap between ODIN's hull and the ship (the bulb and its hull plane), m.
    min_depth_m : float
        Shallowest depth of the vehicle's centre that geometric legs plan, m.
    sample_spacing_m : float
        Surface sample size for coverage, m.
    vehicle_radius_m : float
        ODIN's hull radius (Table 1: diameter 0.64 m).
    hull_allowance_m : float
        Room left beyond the margin from the hull plane: with the shooting fit, its
        ``discretise.max_path_deviation_m`` (at the margin alone the full survey flew 1.7 mm
        in), or what ``bulb.hull_standoff_m`` leaves beyond the margin.
    hull_standoff_given : bool
        Whether ``bulb.hull_standoff_m`` set it (the messages name the key).
    """

    bulb: Bulb
    camera: Camera
    clearance_margin_m: float
    min_depth_m: float
    sample_spacing_m: float
    vehicle_radius_m: float = ODIN_RADIUS_M
    hull_allowance_m: float = 0.0
    hull_standoff_given: bool = False


# --- geometry of the bulb frame ------------------------------------------------------------
@record
class BulbFrame(Record):
    """Stations, heights and limits of one bulb (see docs/design/compiler.md)."""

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
        return snap(self.bulb.axis)

    @property
    def side(self) -> np.ndarray:
        """v̂ = â × û, the ship's starboard, (3,)."""
        return snap(np.cross(self.bulb.axis, EARTH_UP))

    @property
    def face_yaw(self) -> float:
        """The yaw at which body x points along −â, at the bulb from ahead of it."""
        return wrap_angle_float(self.bulb.heading_rad + math.pi)

    @property
    def s_max(self) -> float:
        """Last station a vehicle may occupy: its hull margin + allowance ahead of the hull."""
        return (self.r + self.bulb.length_m - self.R - self.setup.clearance_margin_m
                - self.setup.hull_allowance_m)

    @property
    def h_limit(self) -> float:
        """Highest height above the axis allowed by ``min_depth_m``, m."""
        return float(self.bulb.nose_m[2]) - self.setup.min_depth_m

    def at(self, station_m: float, height_m: float, starboard_m: float = 0.0) -> np.ndarray:
        """Earth point c + (r − s) â + h û + y v̂, (3,)."""
        return (self.bulb.nose_m + (self.r - station_m) * self.axis + height_m * EARTH_UP
                + starboard_m * self.side)


def check_station(f: BulbFrame, where: tuple, station_m: float) -> None:
    """Raise at field path ``where`` when a station is aft of the last allowed one."""
    if station_m > f.s_max + 1e-12:
        st = f.setup
        gap = (f"bulb.hull_standoff_m = {f.r:g} + {f.bulb.length_m:g} − {f.R:g} − "
               f"{st.clearance_margin_m + st.hull_allowance_m:g}" if st.hull_standoff_given else
               f"margin − max_path_deviation_m = {f.r:g} + {f.bulb.length_m:g} − {f.R:g} − "
               f"{st.clearance_margin_m:g} − {st.hull_allowance_m:g}")
        raise MissionError(Problem(where, (
            f"station {station_m:g} m aft of the tip is too far aft: at most r + L − R − {gap} "
            f"= {f.s_max:.4g} m")))


def no_station_problem(f: BulbFrame, kind: str) -> Problem | None:
    """Why the room left beyond the margin from the hull plane (the fitted path's, or what
    ``bulb.hull_standoff_m`` asks) leaves a survey leg of ``kind`` no station, or None."""
    st = f.setup
    if not f.s_max < 0.0 <= f.s_max + st.hull_allowance_m:
        return None
    if st.hull_standoff_given:
        standoff = st.clearance_margin_m + st.hull_allowance_m
        return Problem(("bulb", "hull_standoff_m"), (
            f"{standoff:g} m from the hull plane leaves no station for {kind}: the last station "
            f"would be {-f.s_max:.3g} m ahead of the tip; allowed: at most "
            f"{standoff + f.s_max:.4g} m with this bulb"))
    return Problem(("discretise", "max_path_deviation_m"), (
        f"{st.hull_allowance_m:g} m leaves no station for {kind}: its legs keep "
        f"ODIN's hull the margin and this ahead of the hull plane, and the last station would "
        f"be {-f.s_max:.3g} m ahead of the tip; allowed: at most "
        f"{f.s_max + st.hull_allowance_m:.4g} m with this bulb"))
