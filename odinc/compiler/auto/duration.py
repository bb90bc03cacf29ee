"""``duration_s: auto``: the shortest duration of a leg for which no thruster leaves
(1 − margin) of its range (the paper's Remark 2), found by bisection on the leg's plateau
wrenches (Eq. 15–18) and the mission's allocation.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np

from odinc._record import ValueRecord, record
from odinc.compiler.auto.bound import translate_lower_bound_s
from odinc.compiler.legs import MissionRecord, leg_key
from odinc.compiler.plan.planner import plan_leg, plan_mission
from odinc.compiler.schedule.plateaus import leg_plateaus
from odinc.compiler.thrusts.allocation import (
    REACH_TOLERANCE,
    allocate_bounded,
    allocate_pinv,
    unrealisable,
    wrench_residual,
)
from odinc.compiler.thrusts.feasibility import lost_headline, lost_needs
from odinc.errors import InfeasibleError, MissionError, Problem, format_path
from odinc.mission.limits import (
    MAX_DURATION_S,
    auto_legs,
    leg_duration_s,
    ramps_lower_bound_s,
    serial_leg_count,
    size_problem,
)
from odinc.model.dynamics import VehicleModel
from odinc.model.thrusters import ThrusterCurve, ThrusterLayout

#: ``duration_s: auto`` is searched to this relative precision, then rounded up to
#: :data:`AUTO_DIGITS` significant digits (so 0.1 % above the shortest duration at most,
#: and 0.99 of it always breaks the margin).
AUTO_REL_TOL = 1e-4
AUTO_DIGITS = 4


@record
class ChosenDuration(ValueRecord):
    """The duration chosen for a leg with ``duration_s: auto``.

    Attributes
    ----------
    path : tuple
        Field path of the leg (``("legs", 0)``).
    label : str
    duration_s : float
    margin : float
        ``thrusters.margin``: no thruster may exceed (1 − margin) of its range.
    limited_by : {"thrusters", "speed", "shooting", "fit", "deviation"}
        ``thrusters``: shorter would exceed the margin (0.99 of the duration does);
        ``speed``: the leg is already at the fastest the schema allows (its minimum
        duration, 10 m/s or 360°/s on average), with thrust to spare; ``shooting``: a
        piece inserted by ``lost_dof: replan``, lengthened to what the shooting fit needs
        in the working thrusters' span (:func:`odinc.compiler.failures.replan.fit_floor_s`);
        ``fit``: the shooting fit's plateaus at the duration the search chose left the margin,
        and the leg was lengthened until they keep it (:func:`lengthened_for_the_fit`);
        ``deviation``: the fitted schedule strayed over the deviation limits, and the leg was
        lengthened (:func:`lengthened_for_the_deviation`).
    thruster : str
        The thruster nearest its limit at that duration.
    load : float
        Its thrust as a fraction of its limit in that direction (≤ 1 − margin), for the
        thrusts the criterion uses: pinv's, or under ``bounded`` the least-norm thrusts
        within the shrunken ranges (the compiled bounded thrusts, least-norm within the
        full ranges, may use more of the margin); with ``fit``, of the fitted plateaus.
    within_margin : bool
        With ``fit``: whether the last fit's plateaus keep the margin (False when the
        lengthenings ran out, or a thruster is asked for thrust it has not in that direction;
        under ``bounded`` the load is then pinv's, which says how far off they are).
    replanned : bool
        A piece ``lost_dof: replan`` made of the leg at ``path`` (a turn it inserted, or the
        leg flown turned): its duration is no key of the file.
    """

    path: tuple
    label: str
    duration_s: float
    margin: float
    limited_by: str
    thruster: str
    load: float
    within_margin: bool = True
    replanned: bool = False


def with_durations(mission: MissionRecord, durations: dict) -> MissionRecord:
    """``mission`` with ``duration_s`` of the legs at the given field paths replaced
    (top-level legs and members of ``sequence`` legs; ``auto`` is refused inside
    ``parallel`` legs by the schema)."""

    def rebuild(legs, prefix):
        out = []
        for i, leg in enumerate(legs):
            path = prefix + (i,)
            if path in durations:
                leg = replace(leg, duration_s=float(durations[path]))
            elif leg.kind == "sequence":
                leg = replace(leg, legs=rebuild(leg.legs, path + ("legs",)))
            out.append(leg)
        return tuple(out)

    return replace(mission, legs=rebuild(mission.legs, ("legs",)))


def _load(layout: ThrusterLayout, thrust: np.ndarray) -> tuple[float, int]:
    """Largest thrust / limit in its direction over (n, P) thrusts, and its thruster."""
    high = layout.thrust_max_n[:, None]
    low = layout.thrust_min_n[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(thrust > 0, np.where(high > 0, thrust / high, np.inf), 0.0)
        down = np.where(thrust < 0, np.where(low < 0, thrust / low, np.inf), 0.0)
    load = np.maximum(up, down).max(axis=1, initial=0.0)
    i = int(np.argmax(load))
    return float(load[i]), i


def _shrunk(layout: ThrusterLayout, margin: float) -> ThrusterLayout:
    """The layout with every curve's thrust scaled by (1 − margin): the ranges ``auto``
    keeps within."""
    if margin == 0.0:
        return layout
    curves = {id(c): ThrusterCurve(c.voltage_v, c.thrust_n * (1.0 - margin)) for c in layout.curves}
    return replace(layout, curves=tuple(curves[id(c)] for c in layout.curves))


def _round_up(t: float, digits: int = AUTO_DIGITS) -> float:
    """``t`` rounded up to ``digits`` significant digits (9.41234 → 9.413): the least such
    number not below t, whichever way t / q rounds (0.001 / 1e-6 is a little over 1000,
    the float just above 0.1235 gives 1235.0), so a number of ``digits`` digits stays."""
    q = 10.0 ** (math.floor(math.log10(t)) - digits + 1)
    units = math.ceil(t / q)
    for u in (units - 1, units):
        rounded = float(f"{u * q:.{digits + 1}g}")
        if rounded >= t:
            return rounded
    return float(f"{(units + 1) * q:.{digits + 1}g}")


def _bisect(fits, lo: float, hi: float) -> tuple[float, float]:
    """Shrink [lo, hi] (``fits(lo)`` false, ``fits(hi)`` true, fits monotone) on log T
    until hi ≤ lo·(1 + :data:`AUTO_REL_TOL`); returns the bracket."""
    while hi > lo * (1.0 + AUTO_REL_TOL):
        mid = math.sqrt(lo * hi)
        if fits(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi


def resolve_auto_durations(mission: MissionRecord, model: VehicleModel,
                           layout: ThrusterLayout) -> tuple[MissionRecord, tuple[ChosenDuration, ...]]:
    """Replace every ``duration_s: auto`` by the shortest duration the thrusters allow.

    For a translate, rotate or twist leg of duration T, the pose along it depends only on
    u = t/T (it follows the flow through s(u)); its body velocity scales as 1/T and its
    acceleration as 1/T², so every term of Eq. 15 but the restoring one scales as 1/T²:
    σ(u) = σ_hold(u) + W(u)/T². The drive roots, and so the breakpoints in u, do not
    depend on T, and each plateau is a + b/T². Its allocated thrusts are then monotone in
    1/T² towards the hold's, and "every thruster within (1 − margin) of its range" holds
    for every duration above the shortest one. So the shortest duration is found by
    bisection (on log T, to :data:`AUTO_REL_TOL`) between the leg's
    least duration (:func:`odinc.mission.limits.least_duration_s`) and one day, and rounded up to
    :data:`AUTO_DIGITS` significant digits. The bisection runs on a + b/T² fitted to the
    plateaus at both ends of that range; the bracket it finds is then confirmed on the
    planned leg (its rounded end fits, its lower end does not), and where it is not (the
    plateaus do not follow the model) the bisection is repeated on the planned leg. The
    ramps into and out of the leg interpolate between its plateaus and its neighbours',
    so its plateaus decide.

    The criterion is the mission's allocation: under ``pinv`` the minimum-norm thrusts
    within (1 − margin)·[thrust_min_n, thrust_max_n]; under ``bounded`` thrusts within
    those shrunken ranges realising every plateau. The start pose of every leg does not
    depend on any duration (each leg ends at its flow's end pose), so all ``auto`` legs are
    resolved from one plan.

    Returns
    -------
    mission : MissionRecord
        The mission with numbers in place of ``auto`` (the same object without any).
    chosen : tuple of ChosenDuration
        In file order.

    Raises
    ------
    odinc.errors.InfeasibleError
        When the leg needs a degree of freedom the working thrusters lack, or when even a
        day's duration needs more than (1 − margin) of a thruster's range (the hold wrench
        alone does).
    """
    autos = list(auto_legs(mission.legs))
    if not autos:
        return mission, ()
    least = {path: leg.least_duration_s() for path, leg in autos}
    guess = with_durations(mission, least)
    starts = {leg.path: leg for leg in plan_mission(guess).legs}
    box = _shrunk(layout, mission.margin)
    # The size limits on the way (issue #13): the legs with every auto leg at a lower bound
    # of its duration (odinc.compiler.auto.bound: closed form for translates, the least
    # duration for the others), summed first, then each chosen duration in place of its
    # bound as it is found; so a mission the auto durations take over a limit is refused
    # at the leg that does, before solving any leg when the bounds suffice.
    total_s = sum(leg_duration_s(leg) for leg in guess.legs)
    ramps_s = ramps_lower_bound_s(sum(serial_leg_count(leg) for leg in guess.legs), mission.discretise)
    rate_hz = mission.discretise.sample_rate_hz
    # The same leg from the same attitude gets the same duration (its plateaus depend on
    # its motion and the start attitude only: restoring on attitude, Eq. 15 on the body
    # velocities): a list of repeated legs is resolved once per distinct one.
    keys = {path: (type(leg), leg_key(leg), starts[path].start_rotation.tobytes())
            for path, leg in autos}
    bounds: dict = {}
    excess_s = []  # bound − least of each auto leg, in file order
    bounded_s = total_s
    for path, leg in autos:
        if keys[path] not in bounds:
            bounds[keys[path]] = translate_lower_bound_s(
                leg, starts[path].start_rotation, mission.profile, model, layout,
                box, mission.allocation, mission.margin)
        excess_s.append(bounds[keys[path]] - least[path])
        bounded_s += excess_s[-1]
        problem = size_problem(bounded_s, rate_hz, planned=True, ramps_s=ramps_s,
                               least_by=format_path(path + ("duration_s",)))
        if problem is not None:  # the later auto legs counted at their least
            raise MissionError(Problem(*problem))
    # what the auto legs after each one add at their bounds (0 after the last: the final
    # check sums the chosen durations only)
    later_s = list(itertools.accumulate(reversed(excess_s), initial=0.0))[::-1][1:]
    known: dict = {}
    chosen = []
    for k, (path, leg) in enumerate(autos):
        start = starts[path]
        if keys[path] not in known:
            known[keys[path]] = _shortest_duration(mission, model, layout, box, leg, start)
        found = replace(known[keys[path]], path=path, label=start.label)
        chosen.append(found)
        total_s += found.duration_s - least[path]
        problem = size_problem(total_s + later_s[k], rate_hz, planned=True,
                               ramps_s=ramps_s, least_by=format_path(path + ("duration_s",)))
        if problem is not None:  # the later auto legs counted at their bounds
            raise MissionError(Problem(*problem))
    return with_durations(mission, {c.path: c.duration_s for c in chosen}), tuple(chosen)


def _criterion_thrusts(layout: ThrusterLayout, box: ThrusterLayout, method: str,
                       wrench: np.ndarray) -> np.ndarray:
    """The thrusts ``auto`` judges the plateau wrenches (6, P) by: pinv's, or under
    ``bounded`` the least-norm ones within ``box`` (the ranges shrunk by the margin)."""
    return allocate_pinv(layout, wrench) if method == "pinv" else allocate_bounded(box, wrench)


def _keeps_margin(layout: ThrusterLayout, box: ThrusterLayout, method: str, margin: float,
                  wrench: np.ndarray, thrust: np.ndarray) -> bool:
    """Whether the criterion's ``thrust`` for ``wrench`` keep every thruster within
    (1 − margin) of its range: pinv's by their load, bounded ones by realising the wrench."""
    if method == "pinv":
        return _load(layout, thrust)[0] <= 1.0 - margin + 1e-12
    return not np.any(np.abs(wrench_residual(box, thrust, wrench)) > REACH_TOLERANCE)


def _shortest_duration(mission: MissionRecord, model: VehicleModel, layout: ThrusterLayout,
                       box: ThrusterLayout, leg, start) -> ChosenDuration:
    """The ChosenDuration of one ``auto`` leg; ``start`` is its PlannedLeg in a plan of
    the mission with any durations (only its path, index and start pose are used), ``box``
    the layout shrunk by the margin (see :func:`resolve_auto_durations`)."""
    margin, method = mission.margin, mission.allocation
    path = start.path

    planned_at: dict[float, np.ndarray] = {}  # the confirmed duration is planned once

    def plateaus(duration_s: float) -> np.ndarray:
        if duration_s not in planned_at:
            trial = replace(leg, duration_s=float(duration_s))
            planned = plan_leg(trial, path, start.index, 0.0, start.start_rotation,
                               start.start_position_m, mission.profile)
            planned_at[duration_s] = np.stack([p.wrench for p in leg_plateaus(model, planned)], axis=1)
        return planned_at[duration_s]

    def thrusts(wrench: np.ndarray) -> np.ndarray:
        return _criterion_thrusts(layout, box, method, wrench)

    def fits_wrench(wrench: np.ndarray) -> bool:
        return _keeps_margin(layout, box, method, margin, wrench, thrusts(wrench))

    def fits(duration_s: float) -> bool:
        return fits_wrench(plateaus(duration_s))

    lo, hi = leg.least_duration_s(), MAX_DURATION_S
    ends = {lo: plateaus(lo), hi: plateaus(hi)}
    for duration, wrench in ends.items():
        if np.any(unrealisable(layout, wrench, REACH_TOLERANCE)):
            raise InfeasibleError(f"{lost_headline(layout)}; duration_s: auto cannot help:",
                                  [Problem(path, f"{start.label}: it needs {lost_needs(layout, wrench)} "
                                           f"(at {duration:g} s, and at any duration)")])
    if fits_wrench(ends[lo]):
        duration, limited_by = lo, "speed"
    elif not fits_wrench(ends[hi]):
        asked = thrusts(ends[hi])
        load, i = _load(layout, asked)
        if math.isinf(load):
            # A thrust the thruster has not in that direction (a curve without reverse
            # thrust under pinv): no duration, margin or trim helps; "inf %" of its range
            # and "the hold wrench" misled (found by an attack: bounded compiles it).
            sign = "reverse" if float(np.min(asked[i])) < 0.0 else "forward"
            why = (f"{layout.names[i]} has no {sign} thrust (its curve gives "
                   f"{layout.thrust_min_n[i]:g} to {layout.thrust_max_n[i]:g} N), and "
                   f"'{method}' allocation asks it for some at every duration; "
                   + ("allocation: bounded keeps each thruster within its range"
                      if method == "pinv" else "give the leg a duration"))
        else:
            why = (f"{layout.names[i]} needs {load:.1%} of its range: the hold wrench at "
                   "this pose alone is too much; lower thrusters.margin or change the "
                   "vehicle's trim")
        raise InfeasibleError(
            f"duration_s: auto: no duration up to {MAX_DURATION_S:g} s keeps the thrusters "
            f"within {1 - margin:.0%} of their ranges (thrusters.margin = {margin:g})",
            [Problem(path + ("duration_s",), f"{start.label}: even at {hi:g} s, {why}")])
    else:
        duration, limited_by = None, "thrusters"
        if ends[lo].shape == ends[hi].shape:
            # Plateaus are a + b/T² (see resolve_auto_durations): bisect on that model,
            # an allocation per step instead of a planned leg, then confirm the bracket on
            # the planned leg itself.
            b = (ends[lo] - ends[hi]) / (lo**-2 - hi**-2)
            a = ends[hi] - b / hi**2
            below, above = _bisect(lambda x: fits_wrench(a + b / x**2), lo, hi)
            if fits(_round_up(above)) and not fits(below):
                duration = _round_up(above)
        if duration is None:  # the model does not hold (a breakpoint came or went)
            below, above = _bisect(fits, lo, hi)
            duration = _round_up(above) if fits(_round_up(above)) else above
    load, i = _load(layout, thrusts(plateaus(duration)))
    return ChosenDuration(path, start.label, duration, margin, limited_by, layout.names[i], load)


#: Fits again at most of a shooting mission whose fitted schedule takes an ``auto`` leg past
#: its margin (:func:`lengthened_for_the_fit`): each lengthens those legs by the factor
#: their fitted plateaus ask for.
MAX_AUTO_REFITS = 4


def lengthened_for_the_fit(chosen: tuple, plan, plateau_wrench: np.ndarray,
                           plateau_leg: np.ndarray, layout: ThrusterLayout, margin: float,
                           method: str) -> tuple[tuple, dict]:
    """The ``auto`` legs (``chosen``) judged on the shooting fit's plateaus instead of Eq. 18's.

    The fit reshapes a leg's plateaus to reach its end and follow its path: split into
    pieces of at most ``max_plateau_s``, they follow the Eq. 15 control's rise and fall, so
    the largest of them can exceed the Eq. 18 means that the search used. A 5 m surge at
    its ``auto`` 9.382 s, for example, reaches 111 % of H1's reverse range, not 90 %. The
    criterion is the search's (:func:`_shortest_duration`), on the fitted plateaus
    ``plateau_wrench`` (6, P) of the plan's leg whose path is the ``auto`` leg's
    (``plateau_leg`` (P,)). A leg not planned as itself (the pieces ``lost_dof: replan``
    puts in its place, which share its path and which its duration does not reach) is left
    as it is.

    Returns the records, those of the legs judged again (``limited_by: "fit"``) with the
    thruster and load of their fitted plateaus and whether those keep the margin, and the
    durations the legs that break the criterion get next, by path. A leg's next duration is
    T √(load / (1 − margin)) rounded up, the load its pinv thrusts' (under ``bounded`` too,
    whose thrusts within the margin cannot tell how far off a wrench is), as if its whole
    thrust scaled as 1/T² (the hold part does not, so a leg may take more than one
    lengthening; a neighbour's entry ramp can make it take more than it needs), at least
    1 % longer. A load that no duration lowers (a thruster asked for thrust it has not in
    that direction) lengthens nothing."""
    box = _shrunk(layout, margin)
    records, longer = [], {}
    for c in chosen:
        legs = [k for k, leg in enumerate(plan.legs) if leg.path == c.path]
        if len(legs) != 1 or plan.legs[legs[0]].duration_s != c.duration_s:
            records.append(c)
            continue
        wrench = plateau_wrench[:, plateau_leg == legs[0]]
        pinv = allocate_pinv(layout, wrench)
        pinv_load, pinv_i = _load(layout, pinv)
        thrust = pinv if method == "pinv" else _criterion_thrusts(layout, box, method, wrench)
        fits = _keeps_margin(layout, box, method, margin, wrench, thrust)
        # Bounded thrusts within the margin say nothing of how far off a wrench they miss is.
        load, i = _load(layout, thrust) if fits else (pinv_load, pinv_i)
        if c.limited_by == "deviation" and fits:
            # Its load is that of the duration it has now (a review found the shorter
            # duration's 105.8 % kept for the yaw lengthened to 1.086 s, at 4.5 N).
            c = replace(c, thruster=layout.names[i], load=load)
        elif c.limited_by in ("fit", "deviation") or not fits:
            c = replace(c, limited_by="fit", thruster=layout.names[i], load=load,
                        within_margin=bool(fits))
        grow = math.sqrt(pinv_load / (1.0 - margin)) if margin < 1.0 else math.inf
        if not fits and math.isfinite(grow):
            longer[c.path] = _round_up(c.duration_s * max(grow, 1.01))
        records.append(c)
    return tuple(records), longer


#: An ``auto`` leg whose fitted schedule strays from its path or turns from its attitudes
#: further than ``discretise.max_path_deviation_m`` / ``max_attitude_deviation_deg`` is
#: this much longer when it is fitted again (at most :data:`MAX_AUTO_REFITS` times): a 90°
#: yaw at its thrust-bound 0.8422 s was fitted as a 133° swing and refused, where 0.9 s
#: compiles (found by an attack).
DEVIATION_LENGTHENING = 1.25


def lengthened_for_the_deviation(chosen: tuple, plan, path_deviation_m: np.ndarray,
                                 attitude_deviation_deg: np.ndarray, limit_m: float,
                                 limit_deg: float, longer: dict) -> tuple[tuple, dict]:
    """The ``auto`` legs (``chosen``) whose fitted schedule strays over the deviation limits
    (each plan leg's ``path_deviation_m`` and ``attitude_deviation_deg``, the fit's), with
    ``limited_by: "deviation"``, and ``longer`` with their next durations
    (:data:`DEVIATION_LENGTHENING` times theirs, rounded up, or
    :func:`lengthened_for_the_fit`'s if that is longer: its steps for the thrusters alone
    can be 1 %, and the refits ran out before the yaw above strayed no more). Legs not
    planned as themselves are left. The refits are bounded (:data:`MAX_AUTO_REFITS`), not
    the gain of each: the yaw above strayed 128°, then 133°, then kept its attitudes at
    1.086 s; a 3 m surge under a 2 mm limit went from 6.0 s to 14.7 s for 2.55 → 2.48 mm
    and is refused (a limit no duration reaches: the refusal says so, its record says
    what was tried)."""
    records, longer = [], dict(longer)
    for c in chosen:
        legs = [k for k, leg in enumerate(plan.legs) if leg.path == c.path]
        if len(legs) != 1 or plan.legs[legs[0]].duration_s != c.duration_s:
            records.append(c)
            continue
        k = legs[0]
        if path_deviation_m[k] > limit_m or attitude_deviation_deg[k] > limit_deg:
            longer[c.path] = max(longer.get(c.path, 0.0),
                                 _round_up(c.duration_s * DEVIATION_LENGTHENING))
            c = replace(c, limited_by="deviation")
        records.append(c)
    return tuple(records), longer


def chosen_durations_json(chosen) -> list[dict]:
    """The ``auto`` durations for plan.json, ``odinc plan`` and the compile summary."""
    return [{"field": format_path(c.path + (() if c.replanned else ("duration_s",))),
             "label": c.label,
             "duration_s": c.duration_s, "margin": c.margin, "limited_by": c.limited_by,
             "thruster": c.thruster, "load": round(c.load, 6),
             **({"within_margin": c.within_margin} if c.limited_by == "fit" else {}),
             **({"replanned": True} if c.replanned else {})}
            for c in chosen]


def chosen_duration_line(entry: dict) -> str:
    """One line of :func:`chosen_durations_json`'s output:
    ``legs[0].duration_s: auto = 9.382 s (surge (legs[0])): H2 at 90.0 % of its range, ...``"""
    load = f"{entry['thruster']} at {entry['load']:.1%} of its range"
    why = (f"{load} (thrusters.margin {entry['margin']:g})" if entry["limited_by"] == "thrusters"
           else f"long enough for the shooting fit in the working thrusters' span; {load}"
           if entry["limited_by"] == "shooting"  # lost_dof: replan (odinc.compiler.failures.replan)
           else _fit_text(entry, load) if entry["limited_by"] == "fit"
           else ("lengthened for the shooting fit's path and attitude limits "
                 f"(discretise.max_path_deviation_m, max_attitude_deviation_deg); {load}")
           if entry["limited_by"] == "deviation"
           else f"the fastest the schema allows for this leg; {load}")
    what = f"{entry['label']}, re-planned" if entry.get("replanned") else entry["label"]
    return f"{entry['field']}: auto = {entry['duration_s']:g} s ({what}): {why}"


def _fit_text(entry: dict, load: str) -> str:
    """Why a ``limited_by: "fit"`` leg lasts what it does (:func:`lengthened_for_the_fit`)."""
    if entry.get("within_margin", True):
        return (f"lengthened until the shooting fit's plateaus keep thrusters.margin "
                f"{entry['margin']:g}; {load}")
    return (f"lengthened for the shooting fit, whose plateaus still leave thrusters.margin "
            f"{entry['margin']:g}: {load}")
