"""A mission's legs planned in order from its start pose (Section 3, Eq. 14): each motion
leg's flows (:mod:`odinc.compiler.plan.flows`), the closed-form ones chained in one pass
(:mod:`odinc.compiler.plan.batch`), the geometric ones expanded from the pose reached
(:mod:`odinc.compiler.plan.expansion`).

Split from planning.py so that the dependencies point one way: planning (the records and
time laws) <- plan_batch (many legs at once) <- this module (the planner).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from odinc._numeric import wrap_angle
from odinc.compiler.legs import SURVEY_LEG_KINDS, MissionRecord
from odinc.compiler.plan.batch import chain_legs
from odinc.compiler.plan.flows import Flow, Plan, PlannedLeg, closed_form, integrate_kinematics
from odinc.errors import MissionError, Problem, format_path
from odinc.mission.limits import (
    MAX_DURATION_S,
    MAX_EXPANDED_LEGS,
    ramps_lower_bound_s,
    size_problem,
)
from odinc.model.kinematics import (
    euler_from_rotation,
    rotation_from_euler,
    rotation_log,
)


def leg_label(leg, path: tuple) -> str:
    where = "legs" + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path[1:])
    return f"{leg.name} ({where})" if leg.name else f"{leg.kind} ({where})"


#: A leg's displacement (m) or turn (rad) below this is no motion: its flow's direction
#: would be a division by (nearly) zero (a delta of 1e-200 m has norm 0: its square
#: underflows). A nanometre or a nanoradian is far below anything a vehicle can do.
MIN_MOTION = 1e-9


def _member_flows(leg, path: tuple, t0: float, default_profile: str, r0: np.ndarray):
    """Flows of one leg starting at t0 (for parallel/sequence members); returns (flows, T)."""
    profile = getattr(leg, "profile", None) or default_profile
    if leg.kind == "translate":
        delta = np.array(leg.delta_m, dtype=float)
        if not np.linalg.norm(delta) >= MIN_MOTION:
            raise MissionError(Problem(path + ("delta_m",), f"is zero (shorter than "
                                       f"{MIN_MOTION:g} m): a translate must move; use a "
                                       "'hold' leg to stay in place"))
        if leg.frame == "body":
            vec = np.concatenate([delta, np.zeros(3)])
            return [Flow(t0, leg.duration_s, profile, vec, "body", path)], leg.duration_s
        vec = np.concatenate([delta, np.zeros(3)])
        return [Flow(t0, leg.duration_s, profile, vec, "earth", path)], leg.duration_s
    if leg.kind == "rotate":
        if not abs(math.radians(leg.angle_deg)) >= MIN_MOTION:
            raise MissionError(Problem(path + ("angle_deg",), f"is zero (less than "
                                       f"{MIN_MOTION:g} rad): a rotate must turn; use a 'hold' "
                                       "leg to stay in place"))
        vec = np.concatenate([np.zeros(3), np.array(leg.axis_vector) * math.radians(leg.angle_deg)])
        return [Flow(t0, leg.duration_s, profile, vec, "body", path)], leg.duration_s
    if leg.kind == "twist":
        vec = np.concatenate([np.array(leg.linear_m, float), np.radians(np.array(leg.angular_deg, float))])
        if not np.linalg.norm(vec) >= MIN_MOTION:
            raise MissionError(Problem(path, "linear_m and angular_deg are both zero (below "
                                       f"{MIN_MOTION:g} m and rad): a twist must move; use a "
                                       "'hold' leg to stay in place"))
        return [Flow(t0, leg.duration_s, profile, vec, "body", path)], leg.duration_s
    if leg.kind == "hold":
        return [], leg.duration_s
    if leg.kind in SURVEY_LEG_KINDS:
        raise MissionError(Problem(path + ("kind",), f"a '{leg.kind}' cannot be a member of a "
                                   "'parallel': it expands into legs of its own that start from "
                                   "where the vehicle is; put it before or after the parallel"))
    if leg.kind == "settle":
        raise MissionError(Problem(path, "a 'settle' cannot be a member of a 'parallel': its "
                                   "control is a constant hold wrench, not a motion to add to "
                                   "others; put it before or after the parallel"))
    if leg.kind == "sequence":
        flows, t = [], 0.0
        for i, member in enumerate(leg.legs):
            fl, dt = _member_flows(member, path + ("legs", i), t0 + t, default_profile, r0)
            flows += fl
            t += dt
        return flows, t
    if leg.kind == "parallel":
        # Each member is its own drive: renumber the members' tracks so they stay apart
        # (a member that is itself a parallel keeps its members apart too).
        flows, t = [], 0.0
        tracks: dict[tuple[int, int], int] = {}
        for i, member in enumerate(leg.legs):
            fl, dt = _member_flows(member, path + ("legs", i), t0, default_profile, r0)
            flows += [replace(f, track=tracks.setdefault((i, f.track), len(tracks))) for f in fl]
            t = max(t, dt)
        return flows, t
    raise TypeError(f"unknown leg {leg!r}")


def _exact_deg(angle_rad: float) -> str:
    """``angle_rad`` in degrees to 1e-7° (trailing zeros dropped, no "-0"): fine enough that
    the printed value, copied into the mission, is within the 1e-6° a settle's yaw may
    differ from the current one (six significant digits, -117.603°, were not)."""
    return f"{round(math.degrees(angle_rad), 7) + 0.0:.12g}"


def plan_leg(leg, path: tuple, index: int, t0_s: float, rotation: np.ndarray,
             position_m: np.ndarray, default_profile: str) -> PlannedLeg:
    """Plan one primitive leg (not a ``sequence`` nor a geometric leg) from a pose.

    Parameters
    ----------
    leg : a primitive leg record (translate, rotate, twist, hold, settle, parallel;
        :mod:`odinc.compiler.legs`)
    path : tuple
        Its field path in the mission file.
    index : int
        Its position among the plan's legs.
    t0_s : float
        Mission time at which it starts.
    rotation : (3, 3)
    position_m : (3,)
        The pose it starts from (earth frame).
    default_profile : str
        The mission's time law, for legs that name none.

    Raises
    ------
    MissionError
        For a ``settle`` that would change the yaw, or a motion of zero length.
    """
    settle_rot = None
    if leg.kind == "settle":
        target = np.radians(np.array(leg.attitude_deg, float))
        current = euler_from_rotation(rotation)
        yaw_gap = wrap_angle(target[2] - current[2])
        if abs(yaw_gap) > math.radians(1e-6):
            raise MissionError(Problem(path + ("attitude_deg",),
                                       f"yaw {leg.attitude_deg[2]:g}° differs from the current "
                                       f"yaw {_exact_deg(current[2])}°: a settle only "
                                       "changes roll and pitch; add a 'rotate' about yaw first"))
        settle_rot = rotation_from_euler(target)
        rel = rotation_log(rotation.T @ settle_rot)
        profile = leg.profile or default_profile
        flows = ([Flow(t0_s, leg.duration_s, profile, np.concatenate([np.zeros(3), rel]), "body",
                       path)] if np.linalg.norm(rel) > 0.0 else [])
        duration = leg.duration_s
    else:
        flows, duration = _member_flows(leg, path, t0_s, default_profile, rotation)
    numeric = (None if closed_form(flows)
               else integrate_kinematics(flows, rotation, position_m, t0_s, t0_s + duration))
    return PlannedLeg(
        index=index, path=path, kind=leg.kind, label=leg_label(leg, path), t0_s=t0_s,
        duration_s=duration, start_rotation=rotation, start_position_m=position_m,
        flows=tuple(flows), settle_rotation=settle_rot, _numeric=numeric,
    )


def plan_mission(mission: MissionRecord, rewrite: Callable | None = None) -> Plan:
    """Plan every leg of a mission (Eq. 14: concatenated flows), from its records
    (:func:`odinc.compiler.build.mission_record`).

    ``rewrite(k, leg, path)``, when given, sees every motion leg as it is planned (the
    k-th, counting a sequence's members and a survey leg's children, not the groups):
    it returns None to plan the leg as it is, or the legs to plan in its place, with the
    leg's path (``lost_dof: replan``, :mod:`odinc.compiler.failures.replan`).

    Raises
    ------
    MissionError
        For legs that are valid in isolation but not in sequence (a ``settle`` that would
        change the yaw, a motion of zero length), naming the leg's field path.
    """
    rot = rotation_from_euler(np.radians(np.array(mission.start_attitude_deg, float)))
    pos = np.array(mission.start_position_m, dtype=float)
    t = 0.0
    legs: list[PlannedLeg] = []
    d, rate_hz = mission.discretise, mission.discretise.sample_rate_hz

    pending: list[tuple] = []  # closed-form legs whose start pose is not known yet
    counter = itertools.count()  # the motion legs as written, for `rewrite`

    def flush() -> None:
        nonlocal rot, pos
        rot, pos = chain_legs(pending, rot, pos, legs)
        pending.clear()

    def add(leg, path, rewritten=False):
        nonlocal rot, pos, t
        if leg.kind == "sequence":
            for i, member in enumerate(leg.legs):
                add(member, path + ("legs", i), rewritten)
            return
        if leg.kind in SURVEY_LEG_KINDS:
            # A geometric leg (odinc.compiler.survey.legs): expanded from the pose reached so far; every
            # child keeps the geometric leg's path, so messages point at its line.
            flush()
            from odinc.compiler.plan.expansion import expand_geometric

            for child in expand_geometric(mission, leg, path, rot, pos):
                add(child, path)
            return
        if rewrite is not None and not rewritten:
            instead = rewrite(next(counter), leg, path)
            if instead is not None:
                for other in instead:
                    add(other, path, True)
                return
        if leg.kind == "settle":  # its flow starts from the attitude reached
            flows = None
        else:
            flows, duration = _member_flows(leg, path, t, mission.profile, rot)
        if flows is not None and closed_form(flows):
            # Its motion relative to its start does not depend on the start: planned once
            # the poses before it are known (flush), with the legs around it in one pass.
            pending.append((leg.kind, path, len(legs) + len(pending), t, flows, duration,
                            leg_label(leg, path)))
        else:
            flush()
            planned = plan_leg(leg, path, len(legs), t, rot, pos, mission.profile)
            legs.append(planned)
            rot, pos = planned.end_pose()
            duration = planned.duration_s
        t += duration
        if t > MAX_DURATION_S:  # stop expanding at once: what follows only adds
            raise MissionError(Problem(("legs",), (
                f"the expanded legs last {t:g} s by {format_path(path)} already; a mission may "
                f"last at most {MAX_DURATION_S:g} s (one day): split it into several missions")))
        over = size_problem(t, rate_hz, planned=True, ramps_s=ramps_lower_bound_s(len(legs) + len(pending), d),
                            least_by=format_path(path))
        if over is not None:  # the same with the least ramps so far, and the samples
            raise MissionError(Problem(*over))
        if len(legs) + len(pending) > MAX_EXPANDED_LEGS:
            raise MissionError(Problem(path, (
                f"the legs expand to more than {MAX_EXPANDED_LEGS} legs by this one: a mission "
                "is far smaller; split it into several")))

    for i, leg in enumerate(mission.legs):
        add(leg, ("legs", i))
    flush()
    return Plan(tuple(legs), t)
