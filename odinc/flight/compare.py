"""How well a flight flies its plan (issue 9): the plan's clock mapped through the schedule,
every leg end's error and residual motion, the path deviation with no clock, and what the
release after the last leg end does.

The upload schedule does not run on the plan's clock: in ``insert`` mode the plan pauses
during every ramp (each plateau is held for its interval's full length, the ramps come
on top), in ``centred`` mode the schedule runs ``ramp_s``/2 behind the plan. Comparing the
flight with the plan at the same t mixes that lag into the error; :func:`plan_clock` gives
the plan time that belongs to each schedule time, so that the comparison measures the
flight alone.
"""

from __future__ import annotations

import math

import numpy as np

from odinc._numeric import SAME_INSTANT_S, euler_difference, polyline_distance, readonly
from odinc._record import Record, record
from odinc.compiler.plan.flows import Plan
from odinc.compiler.schedule.plateaus import Schedule, plan_clock
from odinc.model.kinematics import rotation_from_euler, rotation_log

#: Time step (s) of the planned path that the path deviation measures against; the
#: deviation is exact to half the longest chord (reported as ``path_resolution_m``).
PATH_STEP_S = 0.01


@record
class LegEnd(Record):
    """The flown state where a leg of the plan ends.

    Attributes
    ----------
    leg : str
        The leg's label.
    t_s : float
        Flight time of the leg end: where the leg's last plateau ends (schedule flights),
        or the leg's planned end (the continuous control).
    position_error_m : float
        |p − p_end|.
    attitude_error_deg : float
        The angle of R_endᵀ R.
    speed_m_s : float
        |ν|, the linear speed.
    angular_speed_deg_s : float
        |Ω|.
    """

    leg: str
    t_s: float
    position_error_m: float
    attitude_error_deg: float
    speed_m_s: float
    angular_speed_deg_s: float


@record
class Tracking(Record):
    """The flight against the plan along the way.

    Attributes
    ----------
    path_deviation_m : float
        The largest distance from a flown position to the planned path (no clock).
    path_deviation_t_s : float
        Flight time of that position.
    path_resolution_m : float
        Half the longest chord of the sampled planned path: the deviation is exact to it.
    mapped_position_error_m, mapped_attitude_error_deg : float
        The largest |p − p_plan(τ(t))| and max |Δφ|, |Δθ|, |Δψ| (wrapped), with τ the plan's
        clock mapped through the schedule (:func:`plan_clock`).
    mapped_position_t_s, mapped_attitude_t_s : float
        Flight times of those largest errors.
    """

    path_deviation_m: float
    path_deviation_t_s: float
    path_resolution_m: float
    mapped_position_error_m: float
    mapped_position_t_s: float
    mapped_attitude_error_deg: float
    mapped_attitude_t_s: float


@record
class Release(Record):
    """The state at the end of the flight relative to the plan's end (the final ramp to
    zero releases the vehicle: the restoring moment acts on a pitched or rolled end, drag
    brakes what is left of the motion).

    Attributes
    ----------
    t_s : float
        The last leg end (the release starts here).
    duration_s : float
        From the last leg end to the end of the flight.
    position_drift_m : (3,)
        Final position minus the flown position at the last leg end, earth frame, m: what
        the release moves the vehicle (the error against the planned end is the final
        error's; an Eq. 18 schedule misses the end by far more than the release moves it).
    attitude_change_deg : (3,)
        Final roll, pitch, yaw minus the flown ones at the last leg end, wrapped, degrees.
    velocity : (6,)
        Final body twist, m/s and rad/s.
    """

    t_s: float
    duration_s: float
    position_drift_m: np.ndarray
    attitude_change_deg: np.ndarray
    velocity: np.ndarray

    @property
    def speed_m_s(self) -> float:
        return float(np.linalg.norm(self.velocity[:3]))

    @property
    def angular_speed_deg_s(self) -> float:
        return math.degrees(float(np.linalg.norm(self.velocity[3:])))


@record
class Comparison(Record):
    """A flight against its plan: the leg ends, the tracking and the release.

    ``plan_time_s`` (S,) is τ(t) of every sample, ``planned_on_plan_clock`` (6, S) the
    planned pose there (m, rad)."""

    leg_ends: tuple[LegEnd, ...]
    tracking: Tracking
    release: Release
    plan_time_s: np.ndarray
    planned_on_plan_clock: np.ndarray


def leg_end_times(schedule: Schedule | None, plan: Plan) -> np.ndarray:
    """Flight time (s) of every leg's end, (L,): where its last plateau ends on the
    schedule's clock, or its planned end without a schedule."""
    if schedule is None or not schedule.plateaus:
        return np.array([leg.t1_s for leg in plan.legs])
    ends = schedule.plateau_times_s[:, 1]
    owner = np.array([p.leg_index for p in schedule.plateaus])
    return np.array([ends[owner == leg.index].max() for leg in plan.legs])


def _sample_index(t_s: np.ndarray, instant_s: float) -> int:
    i = int(np.argmin(np.abs(t_s - instant_s)))
    if abs(t_s[i] - instant_s) > SAME_INSTANT_S * max(1.0, abs(instant_s)):
        raise ValueError(f"no sample at t = {instant_s} s (nearest {t_s[i]} s)")
    return i


def _angle_deg(r_plan: np.ndarray, attitude_rad: np.ndarray) -> float:
    rel = r_plan.T @ rotation_from_euler(np.asarray(attitude_rad, dtype=float))
    return math.degrees(float(np.linalg.norm(rotation_log(rel))))


def leg_ends(plan: Plan, end_times_s: np.ndarray, t_s: np.ndarray, simulated: np.ndarray,
             velocity: np.ndarray) -> tuple[LegEnd, ...]:
    """Every leg end's error and residual motion, from a flight sampled at ``t_s`` (S,)
    (which must contain every end time): ``simulated`` (6, S) poses, ``velocity`` (6, S)."""
    out = []
    for leg, t_end in zip(plan.legs, end_times_s):
        i = _sample_index(t_s, float(t_end))
        rot, pos = leg.end_pose()
        out.append(LegEnd(
            leg=leg.label,
            t_s=float(t_s[i]),
            position_error_m=float(np.linalg.norm(simulated[:3, i] - pos)),
            attitude_error_deg=_angle_deg(rot, simulated[3:, i]),
            speed_m_s=float(np.linalg.norm(velocity[:3, i])),
            angular_speed_deg_s=math.degrees(float(np.linalg.norm(velocity[3:, i]))),
        ))
    return tuple(out)


def path_deviation(planned_m: np.ndarray, flown_m: np.ndarray) -> tuple[np.ndarray, float]:
    """The distance of every flown position to the planned path (a polyline), (S,), and
    the resolution (half the longest chord, m) to which it is exact: the nearest point of
    the chords that touch the 8 nearest vertices (:func:`odinc._numeric.polyline_distance`).

    Parameters
    ----------
    planned_m : (3, N)
        The planned path, densely sampled (N ≥ 1).
    flown_m : (3, S)

    Examples
    --------
    >>> path = np.array([[0.0, 1.0, 2.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    >>> d, _ = path_deviation(path, np.array([[0.5, 3.0], [0.2, 0.0], [0.0, 0.0]]))
    >>> d.round(9).tolist()
    [0.2, 1.0]
    """
    return polyline_distance(planned_m, flown_m, neighbours=8)


def compare(plan: Plan, schedule: Schedule | None, t_s: np.ndarray, simulated: np.ndarray,
            velocity: np.ndarray) -> Comparison:
    """A flight sampled at ``t_s`` (S,) against the plan (``simulated`` (6, S) poses in m and
    rad, ``velocity`` (6, S) body twists); ``schedule`` is the Eq. 18 schedule whose clock the
    flight runs on, or None for a flight of the continuous control."""
    t = np.asarray(t_s, dtype=float)
    tau = plan_clock(schedule, plan.duration_s, t)
    ends = leg_end_times(schedule, plan)
    legs = leg_ends(plan, ends, t, simulated, velocity)

    eta, _, _ = plan.sample(tau)
    pos_err = np.linalg.norm(simulated[:3] - eta[:3], axis=0)
    att_err = np.degrees(np.max(np.abs(euler_difference(simulated[3:], eta[3:])), axis=0))
    n_path = max(2, math.ceil(plan.duration_s / PATH_STEP_S) + 1)
    path, _, _ = plan.sample(np.linspace(0.0, plan.duration_s, n_path))
    dev, resolution = path_deviation(path[:3], simulated[:3])
    i_dev, i_pos, i_att = int(np.argmax(dev)), int(np.argmax(pos_err)), int(np.argmax(att_err))
    tracking = Tracking(
        path_deviation_m=float(dev[i_dev]), path_deviation_t_s=float(t[i_dev]),
        path_resolution_m=resolution,
        mapped_position_error_m=float(pos_err[i_pos]), mapped_position_t_s=float(t[i_pos]),
        mapped_attitude_error_deg=float(att_err[i_att]), mapped_attitude_t_s=float(t[i_att]),
    )

    i_end = _sample_index(t, float(ends[-1]))  # the samples hold every leg end
    release = Release(
        t_s=float(ends[-1]),
        duration_s=float(t[-1] - ends[-1]),
        position_drift_m=readonly(simulated[:3, -1] - simulated[:3, i_end]),
        attitude_change_deg=readonly(np.degrees(euler_difference(simulated[3:, -1], simulated[3:, i_end]))),
        velocity=readonly(velocity[:, -1]),
    )
    return Comparison(tuple(legs), tracking, release, readonly(tau), readonly(eta))


#: Largest step (s) between the flown positions at which the flown clearance is measured.
CLEARANCE_STEP_S = 0.01


@record
class FlownSurvey(Record):
    """The flown path around the mission's bulb, measured with the plan's functions
    (:func:`odinc.model.bulb.clearance`, :func:`odinc.model.camera.coverage`).

    Attributes
    ----------
    clearance_min_m : float
        Smallest gap between ODIN's hull and the ship (the bulb, or the hull plane where
        that is nearer) along the flight (sampled at most :data:`CLEARANCE_STEP_S` apart),
        m; negative: an overlap.
    clearance_t_s : float
        Flight time of that gap.
    clearance_position_m : (3,)
        Where the vehicle's centre was then.
    clearance_margin_m : float
        The mission's ``bulb.clearance_margin_m``.
    coverage : float
        Fraction of the bulb's sampled surface the camera saw from the flown poses (the
        comparison samples).
    clearance_to_hull : bool
        Whether the smallest gap is to the hull plane, not the bulb.
    """

    clearance_min_m: float
    clearance_t_s: float
    clearance_position_m: np.ndarray
    clearance_margin_m: float
    coverage: float
    clearance_to_hull: bool = False

    @property
    def contact(self) -> bool:
        """The flown gap falls below the margin."""
        return self.clearance_min_m < self.clearance_margin_m - 1e-12


def flown_survey(report, dense_t_s: np.ndarray, dense_position_m: np.ndarray,
                 t_s: np.ndarray, simulated: np.ndarray) -> FlownSurvey:
    """Clearance (from the dense positions (3, D) at ``dense_t_s``) and coverage (from the
    poses ``simulated`` (6, S) at ``t_s``) of a flight around the bulb of ``report`` (an
    :class:`odinc.compiler.survey.clearance.SurveyReport`)."""
    from odinc.model.bulb import clearance
    from odinc.model.camera import coverage

    setup = report.setup
    gap = clearance(setup.bulb, dense_position_m, setup.vehicle_radius_m)
    k = gap.argmin
    seen = coverage(setup.bulb, setup.camera, report.samples,
                    rotation_from_euler(simulated[3:]), simulated[:3])
    return FlownSurvey(
        clearance_min_m=gap.min_m, clearance_t_s=float(dense_t_s[k]),
        clearance_position_m=readonly(dense_position_m[:, k]),
        clearance_margin_m=float(setup.clearance_margin_m), coverage=float(seen.fraction),
        clearance_to_hull=gap.to_hull,
    )
