"""A fitted leg's path deviation (issue #23; ``discretise.max_path_deviation_m``): the
largest distance from its planned path of the leg flown alone with the fitted schedule,
the measure of ``odinc simulate``'s path deviation (odinc.flight.compare) leg by leg; and
the refusal of a fit whose legs stray further than the limit. The flights are those of the
tracking pass (:mod:`odinc.compiler.shooting.tracking`: one integrator, batched alike)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from odinc._numeric import polyline_distance
from odinc.compiler.plan.flows import Plan
from odinc.compiler.shooting.layout import PlateauLayout
from odinc.compiler.shooting.tracking import _fly, _LegPath
from odinc.errors import InfeasibleError, Problem
from odinc.integrate.executors import IN_PROCESS, JobPool
from odinc.model.dynamics import VehicleModel

if TYPE_CHECKING:
    from odinc.compiler.shooting.fit import ShootingResult

#: Sample spacing (s) of the flights that measure each leg's path deviation.
DEVIATION_STEP_S = 0.05
#: Vertices of a leg's planned path for its deviation at most (every 0.01 s up to this many,
#: as odinc.flight.compare samples the plan).
DEVIATION_VERTICES = 200_000
#: Nearest vertices whose chords are searched for each flown sample's distance to the path
#: (:func:`odinc._numeric.polyline_distance`; simulate's comparison searches 8).
DEVIATION_NEIGHBOURS = 6


def leg_deviations(model: VehicleModel, plan: Plan, layout: PlateauLayout, legs: list,
                   values: np.ndarray, rtol: float, pool: JobPool = IN_PROCESS,
                   attitude: bool = False):
    """Each leg's path deviation (L,), m: the largest distance from its planned path of the
    leg flown alone from its planned start with ``values`` (from its entry knot to its end,
    every :data:`DEVIATION_STEP_S`), the flights of consecutive legs in shared batches.
    With ``attitude``, ``(path deviations, attitude deviations)``: the second (L,), deg,
    from the same flights (:func:`attitude_deviation`).

    The measure of ``odinc simulate``'s path deviation (odinc.flight.compare), leg by leg and
    against the leg's own path: a leg's flight starts where its predecessor's planned end
    is (the fit's leg ends are within 1 mm of it)."""
    jobs, paths = [], []
    for leg in legs:
        planned = plan.legs[leg.index]
        tau = np.linspace(planned.t0_s, planned.t1_s,
                          min(DEVIATION_VERTICES, max(2, int(planned.duration_s / 0.01) + 1)))
        path = plan.sample(tau)[0][:3]
        duration = leg.t1_s - leg.t0_s
        samples = np.append(np.arange(0.0, duration, DEVIATION_STEP_S), duration)
        lp = _LegPath(leg, samples, path, np.zeros((3, 3, 1)), np.zeros((6, 1)))
        jobs.append((lp, [values[:, leg.plateaus]]))
        paths.append(path)
    flown = _fly(model, layout, values, jobs, rtol, pool)
    position = np.array([
        float(polyline_distance(path, states[0:3, :, 0], DEVIATION_NEIGHBOURS)[0].max())
        for path, states in zip(paths, flown)])
    if not attitude:
        return position
    return position, np.array([attitude_deviation(plan, leg, states[3:7, :, 0])
                               for leg, states in zip(legs, flown)])


#: Planned attitudes of a leg its flown attitudes are compared with, at most (evenly in
#: time, a run of one attitude once: a hold's are one).
ATTITUDE_VERTICES = 2000
#: Flown samples whose nearest planned attitude is sought at once, at most.
ATTITUDE_BLOCK = 2000


def attitude_deviation(plan: Plan, leg, quaternions: np.ndarray) -> float:
    """A leg's attitude deviation, degrees: the largest angle, over its flown attitudes
    (quaternions (4, S), :func:`leg_deviations`' flight of the leg alone), between the flown
    attitude and the nearest of the leg's planned attitudes (no clock, as the path
    deviation: the angle of R_kᵀ R, minimised over the planned R_k). The leg-end conditions
    hold the end pose only modulo a full turn, and the path deviation measures the
    position: a hold that starts pitched 80° was fitted as a somersault, 178° from its
    planned attitude, and accepted (found by an attack)."""
    from odinc.model.kinematics import quaternion_to_rotation, rotation_from_euler

    lg = plan.legs[leg.index]
    tau = np.linspace(lg.t0_s, lg.t1_s, min(ATTITUDE_VERTICES, max(2, int(lg.duration_s / 0.01) + 1)))
    planned = rotation_from_euler(plan.sample(tau)[0][3:]).reshape(9, -1)
    # Runs of one attitude dropped first (a translation's 2000 are one), then the distinct
    # ones sorted as np.unique sorts them: the same rows in the same order as np.unique of
    # them all (the BLAS rounds a row's trace by its place: a reviewer found the last digit
    # moved in 1 of 480 trials in time order), at the cost of sorting the distinct ones.
    kept = np.ones(planned.shape[1], dtype=bool)
    kept[1:] = np.any(planned[:, 1:] != planned[:, :-1], axis=0)
    planned = np.unique(planned[:, kept].T, axis=0).T
    q = quaternions / np.linalg.norm(quaternions, axis=0)
    flown = quaternion_to_rotation(q).reshape(9, -1)  # (9, S)
    worst = 0.0
    for a in range(0, flown.shape[1], ATTITUDE_BLOCK):
        trace = planned.T @ flown[:, a:a + ATTITUDE_BLOCK]  # (M, B): tr(R_kᵀ R_s)
        cos = np.clip((trace.max(axis=0) - 1.0) / 2.0, -1.0, 1.0)
        worst = max(worst, float(np.degrees(np.arccos(cos)).max()))
    return worst


def deviation_error(result: ShootingResult, plan: Plan, limit_m: float,
                    limit_deg: float = 180.0, *,
                    allowing: str = "write the schedule anyway") -> InfeasibleError | None:
    """The legs whose path deviation (``result.path_deviation_m``) is over ``limit_m``
    (``discretise.max_path_deviation_m``) or whose attitude deviation is over ``limit_deg``
    (``discretise.max_attitude_deviation_deg``), one Problem each at the leg's path, or
    None: a fitted schedule that reaches every leg end but strays from the planned path or
    turns away from the planned attitudes between them further than allowed cannot be
    flown as asked (exit 1; ``--allow-deviation`` writes it anyway: ``allowing`` says what
    it does, ``check``'s passes)."""
    turned = np.flatnonzero(result.attitude_deviation_deg > limit_deg)
    over = np.flatnonzero(result.path_deviation_m > limit_m)
    if over.size == 0 and turned.size == 0:
        return None
    turns: list[str | Problem] = [Problem(plan.legs[i].path, (
        f"{plan.legs[i].label}: the fitted schedule turns the vehicle "
        f"{result.attitude_deviation_deg[i]:.3g} deg from every planned attitude of the leg; "
        f"discretise.max_attitude_deviation_deg is {limit_deg:g} deg")) for i in turned]
    if over.size == 0:
        worst = int(turned[np.argmax(result.attitude_deviation_deg[turned])])
        return InfeasibleError(
            f"shooting: {turned.size} of {len(plan.legs)} legs turn further than "
            f"discretise.max_attitude_deviation_deg = {limit_deg:g} deg from their planned "
            f"attitudes (worst {plan.legs[worst].label}, "
            f"{result.attitude_deviation_deg[worst]:.3g} deg: open loop, the vehicle swings "
            f"or tumbles away between the leg ends); lengthen the legs, raise the limit, or "
            f"pass --allow-deviation to {allowing}", turns)
    details: list[str | Problem] = [Problem(plan.legs[i].path, (
        f"{plan.legs[i].label}: the fitted schedule strays {result.path_deviation_m[i]:.3g} m "
        f"from the planned path; discretise.max_path_deviation_m is {limit_m:g} m"))
        for i in over] + turns
    worst = int(over[np.argmax(result.path_deviation_m[over])])
    return InfeasibleError(
        f"shooting: {over.size} of {len(plan.legs)} legs stray further than "
        f"discretise.max_path_deviation_m = {limit_m:g} m from the planned path (worst "
        f"{plan.legs[worst].label}, {result.path_deviation_m[worst]:.3g} m); lengthen the "
        f"legs, raise the limit, or pass --allow-deviation to {allowing}", details)
