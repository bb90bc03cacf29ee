"""Surveying a bulbous bow, step two: along the planned path, the clearance between ODIN's
hull and the bulb (checked against ``bulb.clearance_margin_m``) and what the camera sees of
the bulb's surface (Section 4 of the paper; the geometry is :mod:`odinc.model.bulb` and
:mod:`odinc.model.camera`).
"""

from __future__ import annotations

import math

import numpy as np

from odinc._numeric import readonly
from odinc._record import Record, record
from odinc.compiler.survey.legs import EARTH_UP, BulbFrame, SurveySetup
from odinc.errors import MissionError, Problem, format_path
from odinc.model.bulb import Bulb, SurfaceSamples, sample_surface
from odinc.model.camera import Coverage, coverage

#: Poses for coverage are sampled at most this far apart in time, and at every leg's ends.
POSE_STEP_S = 0.1
#: Clearance is evaluated at points at most this far apart along the path (and at least
#: every POSE_STEP_S): the distance is 1-Lipschitz, so the reported minimum is within half
#: of it (5 mm) of the exact one.
CLEARANCE_STEP_M = 0.01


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
    """(gap to the bulb (N,), gap to the hull plane (N,), t (N,), position (3, N)) along one
    leg at most CLEARANCE_STEP_M apart (the gap to the ship is the smaller:
    :func:`odinc.model.bulb.clearance`)."""
    t = _leg_times(leg, POSE_STEP_S)
    pos = leg.state(t)[1]
    step = float(np.max(np.linalg.norm(np.diff(pos, axis=1), axis=0))) if t.size > 1 else 0.0
    if step > CLEARANCE_STEP_M:
        t = _leg_times(leg, POSE_STEP_S / math.ceil(step / CLEARANCE_STEP_M))
        pos = leg.state(t)[1]
    return bulb.signed_distance_m(pos) - radius_m, bulb.hull_distance_m(pos) - radius_m, t, pos


@record
class SurveyReport(Record):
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
        Smallest gap between ODIN's hull and the ship (the bulb, or the hull plane where
        that is nearer) along the path, m.
    clearance_t_s : float
        When it happens (plan time, s).
    clearance_leg : int
        Index of the planned leg where it happens.
    clearance_position_m : (3,)
        Where the vehicle's centre is then.
    clearance_to_hull : bool
        Whether the smallest gap is to the hull plane, not the bulb.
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
    clearance_to_hull: bool = False


@record
class ClearanceMinimum(Record):
    """The smallest gap between ODIN's hull and the ship (the bulb or the hull plane) along a plan.

    Attributes
    ----------
    gap_m : float
    t_s : float
        Plan time, s.
    leg : int
        Index of the planned leg.
    position_m : (3,)
        The vehicle's centre then, earth frame.
    to_hull : bool
        Whether the gap is to the hull plane, not the bulb.
    """

    gap_m: float
    t_s: float
    leg: int
    position_m: np.ndarray
    to_hull: bool = False


def _leg_name(leg) -> str:
    """A planned leg's label without the field path the message already starts with."""
    return leg.label.removesuffix(f" ({format_path(leg.path)})")


def aft_of_hull_m(bulb: Bulb, points_m: np.ndarray) -> np.ndarray:
    """How far each point is aft of the hull plane (the plane ⟂ the bulb's axis where the
    cylinder joins the hull, L behind the nose centre), m; ≤ 0 ahead of it, in the water.

    Parameters
    ----------
    points_m : (3, N)

    Returns
    -------
    (N,)
    """
    return -bulb.hull_distance_m(points_m)


def _hull_plane_text(bulb: Bulb) -> str:
    point = bulb.nose_m - bulb.length_m * bulb.axis
    def text(v: np.ndarray) -> str:
        return ", ".join(f"{round(float(x), 3) + 0.0:.3f}" for x in v)  # no "-0.000"

    return f"through ({text(point)}) m, facing ({text(bulb.axis)})"


def start_problems(setup: SurveySetup, plan) -> list[Problem]:
    """A start that is physically impossible around the bulb: ODIN's hull inside the bulb
    or the ship's hull (its centre aft of the hull plane, or near enough ahead of it that
    the hull overlaps). At ``start.position_m``."""
    if not plan.legs:
        return []
    bulb, radius = setup.bulb, setup.vehicle_radius_m
    start = np.asarray(plan.legs[0].start_position_m, dtype=float)[:, None]
    shown = ", ".join(f"{x:g}" for x in start[:, 0])
    aft = float(aft_of_hull_m(bulb, start)[0])
    where = ("start", "position_m")
    if aft > 0.0:
        return [Problem(where, (
            f"({shown}) m is {aft:.3f} m aft of the hull plane, inside the ship; allowed: a start "
            f"ahead of the plane where the bulb joins the hull ({_hull_plane_text(bulb)})"))]
    if -aft < radius:  # the centre ahead of the plane, the hull into the ship's
        return [Problem(where, (
            f"({shown}) m is {-aft:.3f} m ahead of the hull plane, so that ODIN's hull "
            f"(radius {radius:g} m) overlaps the ship's hull by {radius + aft:.3f} m; allowed: "
            f"a start where ODIN's hull is clear of the ship ({_hull_plane_text(bulb)})"))]
    gap = float(bulb.signed_distance_m(start)[0]) - radius
    if gap < 0.0:
        inside = float(bulb.signed_distance_m(start)[0])
        what = (f"{-inside:.3f} m inside the bulb" if inside < 0.0
                else f"so close that ODIN's hull (radius {radius:g} m) overlaps the bulb by {-gap:.3f} m")
        return [Problem(where, f"({shown}) m is {what}; allowed: a start where ODIN's hull is "
                        "clear of the bulb")]
    return []


def check_clearance(setup: SurveySetup, plan) -> ClearanceMinimum:
    """Gap between ODIN's hull and the ship along the plan; raises on a violation.

    Every planned leg is sampled at most CLEARANCE_STEP_M apart along its path (and at
    least every POSE_STEP_S); the gap is the smaller of the exact signed distances from the
    vehicle's centre to the bulb and to the hull plane, minus R (as
    :func:`odinc.model.bulb.clearance`). It must be at least ``clearance_margin_m``
    everywhere: the bulb's margin holds for the hull it joins too, as the survey legs have
    it (they keep ODIN's hull the margin ahead of the hull plane).

    The start must be in the water (:func:`start_problems`), and every planned pose ahead
    of the hull plane (:func:`aft_of_hull_m`).

    Raises
    ------
    MissionError
        A start inside the bulb or the ship, at ``start.position_m``; one problem per
        planned leg that comes too close or goes aft of the hull plane, at the leg's field
        path, naming the leg, the time, the gap and where the vehicle is.
    """
    bulb, radius, margin = setup.bulb, setup.vehicle_radius_m, setup.clearance_margin_m
    problems = start_problems(setup, plan)
    best = None
    for index, leg in enumerate(plan.legs):
        to_bulb, to_hull, t, pos = _leg_clearance(bulb, leg, radius)
        aft = -(to_hull + radius)
        j = int(np.argmax(aft))
        if aft[j] > 0.0:
            centre = ", ".join(f"{x:.3f}" for x in pos[:, j])
            problems.append(Problem(leg.path, (
                f"{_leg_name(leg)}: at plan time t = {t[j]:.2f} s ODIN's centre ({centre}) m is "
                f"{aft[j]:.3f} m aft of the hull plane, inside the ship; allowed: poses ahead "
                f"of the plane where the bulb joins the hull ({_hull_plane_text(bulb)})")))
            continue
        gap = np.minimum(to_bulb, to_hull)
        k = int(np.argmin(gap))
        if best is None or gap[k] < best.gap_m:
            best = ClearanceMinimum(float(gap[k]), float(t[k]), index, readonly(pos[:, k]),
                                    bool(to_hull[k] < to_bulb[k]))
        if gap[k] < margin - 1e-12:
            centre = ", ".join(f"{x:.3f}" for x in pos[:, k])
            if to_hull[k] < to_bulb[k]:  # the hull plane, ahead of which the centre is
                what = (f"ODIN's hull overlaps the ship's hull by {-gap[k]:.3f} m" if gap[k] < 0.0
                        else f"ODIN's hull comes within {gap[k]:.3f} m of the ship's hull")
                inside = f"{gap[k] + radius:.3f} m ahead of the hull plane"
            else:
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
    if best is None:
        raise ValueError("check_clearance: the plan has no legs")
    return best


def survey_report(setup: SurveySetup | None, plan,
                  nearest: ClearanceMinimum | None = None) -> SurveyReport | None:
    """Check clearance (unless ``nearest``, :func:`check_clearance`'s result, says it was)
    and measure coverage along a planned mission; None without a bulb (``setup``: the
    mission's bulb and camera, :func:`odinc.compiler.build.survey_setup`).

    Coverage: the bulb's surface is sampled by :func:`odinc.model.bulb.sample_surface`
    (hemisphere and cylinder side, the part ahead of the hull; cells at most
    ``bulb.sample_spacing_m`` across, default r/10), and a sample counts as seen when the
    camera sees it — inside the field of view and the useful range, and facing it — from
    at least one planned pose, poses taken every POSE_STEP_S and at each leg's ends
    (:func:`odinc.model.camera.coverage`). The fraction is the seen samples' area over the surface's.

    Raises
    ------
    MissionError
        A clearance violation (:func:`check_clearance`).
    """
    if setup is None:
        return None
    if nearest is None:
        nearest = check_clearance(setup, plan)
    t_s, rotation, position, _ = sample_poses(plan)
    samples = sample_surface(setup.bulb, setup.sample_spacing_m)
    seen = coverage(setup.bulb, setup.camera, samples, rotation, position)
    t_s, rotation, position = readonly(t_s), readonly(rotation), readonly(position)
    return SurveyReport(
        setup=setup, samples=samples, coverage=seen, t_s=t_s, rotation=rotation,
        position_m=position, clearance_min_m=nearest.gap_m, clearance_t_s=nearest.t_s,
        clearance_leg=nearest.leg, clearance_position_m=nearest.position_m,
        clearance_to_hull=nearest.to_hull,
    )


@record
class UnrolledSurface(Record):
    """The bulb's surface samples on the plane of the coverage plot.

    Attributes
    ----------
    outline_m : (M,)
        Distance from the nose tip along the waterline outline, m: on the nose the polar
        angle from the tip times r, on the cylinder r·π/2 plus the distance aft.
    azimuth_deg : (M,)
        Azimuth about the bulb's axis from the top towards starboard, degrees.
    nose_join_m : float
        ``outline_m`` where the nose joins the cylinder, r·π/2.
    radius_m : float
    """

    outline_m: np.ndarray
    azimuth_deg: np.ndarray
    nose_join_m: float
    radius_m: float


def unrolled_surface(setup: SurveySetup, samples: SurfaceSamples) -> UnrolledSurface:
    """Each surface sample's station along the outline and azimuth about the axis."""
    f = BulbFrame(setup)
    rel = samples.points_m - setup.bulb.nose_m[:, None]
    axial = f.axis @ rel
    azimuth = np.degrees(np.arctan2(f.side @ rel, EARTH_UP @ rel))
    # Station along the outline: on the nose the polar angle from the tip times r.
    polar = np.arccos(np.clip(axial / f.r, -1.0, 1.0))
    outline = np.where(samples.on_nose, f.r * polar, 0.5 * math.pi * f.r - axial)
    return UnrolledSurface(outline, azimuth, 0.5 * math.pi * f.r, f.r)
