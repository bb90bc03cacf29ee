"""The allocation stage: the upload schedule → every thruster's thrust and voltage (spec 5).

Algorithm 1 of the paper, steps 7–8, done at the desk: ODIN turns each 6-dim control into
eight thrusts and each thrust into a voltage on board; odinc does the same ahead of time
with the numerical kernel of :mod:`odinc.model.thrusters`, so that a mission that saturates a
thruster, or that a damaged vehicle cannot fly, is caught before it is uploaded.

* :func:`sample_times` — the knots and every 1/``sample_rate_hz`` (spec 5);
* :func:`thrust_schedule` — allocation, voltages, saturation, peaks, margins and the
  energy proxy at those times, as a :class:`ThrustSchedule`;
* :func:`check_reachable` — refuses a mission some of whose wrenches the working
  thrusters cannot produce at all (failed thrusters, rank lost), naming the lost degrees
  of freedom and the legs that need them;
* :func:`saturation_error` — the error ``compile`` raises for a saturating schedule;
* :func:`resolve_auto_durations` — ``duration_s: auto``: the shortest duration of a leg for
  which no thruster leaves (1 − margin) of its range (the paper's Remark 2).

Two facts make the checks exact on the knots alone. Between knots the wrench is linear
in time; ``pinv`` thrust is linear in the wrench and the thrust ranges are intervals, so a
sample between two knots within range is within range; the wrenches ``bounded`` can
realise form a convex set, so the same holds for it. And the unreachable part of a
wrench is linear in it, so the plateaus bound it for every sample.

Errors are :class:`~odinc.errors.InfeasibleError` (exit code 1): the mission is valid,
this vehicle cannot fly it as asked. Their detail lines are Problems at the legs' field
paths, so the command line prints them located in the mission file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from odinc._numeric import readonly
from odinc.model.dynamics import VehicleModel
from odinc.errors import InfeasibleError, Problem, format_path
from odinc.spec.fields import MAX_DURATION_S
from odinc.spec.legs import SequenceLeg, auto_legs
from odinc.spec.schema import Mission
from odinc.compiler.planning import Plan, plan_leg, plan_mission
from odinc.compiler.schedule import Schedule, leg_plateaus
from odinc.model.thrusters import (
    WRENCH_COMPONENTS,
    SaturationReport,
    ThrusterCurve,
    ThrusterLayout,
    ThrusterUsage,
    actuator_disk_energy_j,
    allocate,
    allocate_bounded,
    allocate_pinv,
    lost_dofs,
    saturation,
    thruster_usage,
    unreachable_wrenches,
    unrealisable,
    voltages,
    wrench_residual,
)

#: A wrench component (N, or N·m for moments) smaller than this is nothing a thruster
#: resolves: the tolerance of "the thrusters can produce this wrench".
REACH_TOLERANCE = 1e-6

#: A sample this close to a knot (s) is that knot (sums of durations round differently
#: from k / rate).
SAME_TIME_S = 1e-9

#: ``duration_s: auto`` is searched to this relative precision, then rounded up to
#: :data:`AUTO_DIGITS` significant digits (so 0.1 % above the shortest duration at most,
#: and 0.99 of it always breaks the margin).
AUTO_REL_TOL = 1e-4
AUTO_DIGITS = 4

_DOF_NAMES = dict(zip(WRENCH_COMPONENTS, ("surge", "sway", "heave", "roll", "pitch", "yaw")))
_DOF_UNITS = dict(zip(WRENCH_COMPONENTS, ("N", "N", "N", "N·m", "N·m", "N·m")))


# --------------------------------------------------------------------------------------
# Samples and the thrust schedule
# --------------------------------------------------------------------------------------


def sample_times(schedule: Schedule, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """The times at which the thrusters are computed: every knot and every k / rate.

    Spec 5: "at every knot and every sample (1/sample_rate_hz)". The samples are
    k / ``rate_hz`` for k = 0, 1, … up to the schedule's duration; a sample within
    :data:`SAME_TIME_S` of a knot is that knot (one row, the knot's time).

    Parameters
    ----------
    rate_hz : float
        ``discretise.sample_rate_hz``, > 0.

    Returns
    -------
    t_s : (S,)
        Strictly increasing, from 0 to the schedule's duration.
    is_knot : (S,) bool
        True where the time is a knot of the schedule.
    """
    knots = np.asarray(schedule.t_s, dtype=float)
    count = math.floor(schedule.duration_s * rate_hz + 1e-9) + 1
    samples = np.arange(count) / rate_hz
    i = np.clip(np.searchsorted(knots, samples), 1, knots.size - 1)
    gap = np.minimum(np.abs(samples - knots[i - 1]), np.abs(knots[i] - samples))
    samples = samples[gap > SAME_TIME_S]
    t = np.concatenate([knots, samples])
    is_knot = np.concatenate([np.ones(knots.size, bool), np.zeros(samples.size, bool)])
    order = np.argsort(t, kind="stable")
    return t[order], is_knot[order]


@dataclass(frozen=True, eq=False)
class ThrustSchedule:
    """Thrusts and voltages of every thruster at the knots and samples of a schedule.

    Attributes
    ----------
    names : tuple of str, length n
        Thruster names, in the order of the rows below.
    method : {"pinv", "bounded"}
        The allocation used.
    t_s : (S,)
        Schedule times, s: the knots and every 1/``sample_rate_hz`` (:func:`sample_times`).
    is_knot : (S,) bool
    wrench : (6, S)
        The schedule's wrench there (linear between knots), N and N·m, body frame.
    thrust_n : (n, S)
        The allocated thrusts, N. Under ``pinv`` these are what ODIN commands and may lie
        outside a curve's range (saturation); under ``bounded`` they never do.
    voltage_v : (n, S)
        The voltage commands through each curve's inverse, V (the dead band gives 0 V;
        a thrust beyond the range gives the end voltage).
    saturation : odinc.model.thrusters.SaturationReport
        Every (thruster, sample) outside its range; ``sample_index`` indexes ``t_s``.
        Under ``bounded``: the samples whose wrench no thrusts within the ranges realise,
        with the minimum-norm (pinv) thrusts they would need.
    usage : odinc.model.thrusters.ThrusterUsage
        Peak thrust, peak voltage and voltage margin of each thruster.
    energy_j : (n,)
        Actuator-disk energy proxy of each thruster over the schedule, J
        (:func:`odinc.model.thrusters.actuator_disk_energy_j`).
    """

    names: tuple
    method: str
    t_s: np.ndarray
    is_knot: np.ndarray
    wrench: np.ndarray
    thrust_n: np.ndarray
    voltage_v: np.ndarray
    saturation: SaturationReport
    usage: ThrusterUsage
    energy_j: np.ndarray

    def __post_init__(self) -> None:
        n, s = len(self.names), np.shape(self.t_s)[0]
        for name, shape, dtype in (("t_s", (s,), float), ("is_knot", (s,), bool),
                                   ("wrench", (6, s), float), ("thrust_n", (n, s), float),
                                   ("voltage_v", (n, s), float), ("energy_j", (n,), float)):
            arr = readonly(getattr(self, name), dtype)
            if arr.shape != shape:
                raise ValueError(f"thrust schedule: {name} must have shape {shape}, got {arr.shape}")
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def saturated(self) -> np.ndarray:
        """(S,) bool: True at the samples where some thruster saturates."""
        mask = np.zeros(self.t_s.size, dtype=bool)
        mask[self.saturation.sample_index] = True
        return mask

    @property
    def energy_total_j(self) -> float:
        """Σ of :attr:`energy_j`, J."""
        return float(np.sum(self.energy_j))


def thrust_schedule(layout: ThrusterLayout, schedule: Schedule, rate_hz: float,
                    method: str = "pinv") -> ThrustSchedule:
    """Allocate a schedule to the thrusters at its knots and samples (spec 5).

    Pure and vectorised over the samples (``bounded`` solves a small problem per sample
    whose minimum-norm thrusts leave a range).

    Parameters
    ----------
    layout : ThrusterLayout
        With its failed thrusters (they get exactly 0 N).
    schedule : Schedule
    rate_hz : float
        ``discretise.sample_rate_hz``.
    method : {"pinv", "bounded"}

    Returns
    -------
    ThrustSchedule
    """
    t, is_knot = sample_times(schedule, rate_hz)
    wrench = schedule.at(t)
    thrust = allocate(layout, wrench, method)
    if method == "pinv":
        report = saturation(layout, thrust)
    else:
        report = _bounded_shortfall(layout, wrench, thrust)
    return ThrustSchedule(
        names=layout.names, method=method, t_s=t, is_knot=is_knot, wrench=wrench,
        thrust_n=thrust, voltage_v=voltages(layout, thrust), saturation=report,
        usage=thruster_usage(layout, thrust), energy_j=actuator_disk_energy_j(t, thrust),
    )


def _bounded_shortfall(layout: ThrusterLayout, wrench: np.ndarray, thrust: np.ndarray):
    """Saturation under ``bounded``: the samples whose wrench the bounded thrusts miss by
    more than :data:`REACH_TOLERANCE`, listed with the minimum-norm thrusts that would
    realise it (at least one of them is outside its range, or bounded would have hit)."""
    miss = np.abs(wrench_residual(layout, thrust, wrench)) > REACH_TOLERANCE
    short = np.flatnonzero(np.any(miss, axis=0))
    requested = saturation(layout, allocate_pinv(layout, wrench[:, short]))
    return replace(requested, sample_index=short[requested.sample_index])


# --------------------------------------------------------------------------------------
# Lost degrees of freedom
# --------------------------------------------------------------------------------------


def reach_constraints(layout: ThrusterLayout) -> list[str]:
    """The linear constraints every wrench of the working thrusters obeys, as text.

    The rows of the reduced row echelon form of Bᵀ (B from
    :func:`odinc.model.thrusters.unreachable_wrenches`), each solved for its first component:
    ``["X = Y"]`` for ``odin8`` with H1 and H3 failed, ``["Z = 0", "K = 0", "M = 0"]`` with
    the four vertical thrusters failed. Empty at full rank.
    """
    rows = unreachable_wrenches(layout).T.copy()  # (c, 6)
    pivot_row = 0
    pivots = []
    for col in range(6):
        if pivot_row == rows.shape[0]:
            break
        best = pivot_row + int(np.argmax(np.abs(rows[pivot_row:, col])))
        if abs(rows[best, col]) < 1e-9:
            continue
        rows[[pivot_row, best]] = rows[[best, pivot_row]]
        rows[pivot_row] /= rows[pivot_row, col]
        for r in range(rows.shape[0]):
            if r != pivot_row:
                rows[r] -= rows[r, col] * rows[pivot_row]
        pivots.append(col)
        pivot_row += 1
    out = []
    for r, col in enumerate(pivots):
        terms = []
        for k in range(6):
            c = -rows[r, k]
            if k == col or abs(c) < 1e-9:
                continue
            size = "" if abs(abs(c) - 1.0) < 1e-9 else f"{abs(c):.3g} "
            terms.append(("− " if c < 0 else "+ ") + size + WRENCH_COMPONENTS[k])
        right = " ".join(terms).removeprefix("+ ") if terms else "0"
        if right.startswith("− "):
            right = "−" + right[2:]
        out.append(f"{WRENCH_COMPONENTS[col]} = {right}")
    return out


def _lost_headline(layout: ThrusterLayout) -> str:
    lost = lost_dofs(layout)
    failed = [n for n, f in zip(layout.names, layout.failed) if f]
    who = (f"with {', '.join(failed)} failed, the working thrusters" if failed
           else "the thrusters")
    dofs = ", ".join(f"{k} ({_DOF_NAMES[k]})" for k in lost)
    return (f"thrusters: {who} have rank {layout.rank} of 6 and cannot produce {dofs} on their "
            f"own: every wrench they make has {', '.join(reach_constraints(layout))}")


def _needs(layout: ThrusterLayout, wrench: np.ndarray) -> str:
    """``X up to 9.98 N, Y up to 0.3 N``: the lost components of (6, P) wrenches."""
    parts = []
    for k, name in enumerate(WRENCH_COMPONENTS):
        if name in lost_dofs(layout):
            peak = float(np.max(np.abs(wrench[k])))
            if peak > REACH_TOLERANCE:
                parts.append(f"{name} up to {peak:.3g} {_DOF_UNITS[name]}")
    return ", ".join(parts)


def check_reachable(layout: ThrusterLayout, plan: Plan, schedule: Schedule) -> None:
    """Refuse a schedule some of whose wrenches the working thrusters cannot produce.

    A plateau is unreachable when its component outside range(T_w) exceeds
    :data:`REACH_TOLERANCE` (:func:`odinc.model.thrusters.unrealisable`); the ramps and samples
    are convex combinations of plateaus and zero, so the plateaus decide. Thrust ranges are
    not considered here (that is saturation).

    Raises
    ------
    odinc.errors.InfeasibleError
        Naming the lost degrees of freedom, the constraint every producible wrench obeys,
        and one detail per leg that needs more: its field path, label, the schedule times of
        its unreachable plateaus and the lost components it needs.
    """
    if layout.rank == 6 or not schedule.plateaus:
        return
    wrench = np.stack([p.wrench for p in schedule.plateaus], axis=1)
    bad = unrealisable(layout, wrench, REACH_TOLERANCE)
    if not np.any(bad):
        return
    spans = schedule.plateau_times_s
    details = []
    legs = [p.leg_index for p in schedule.plateaus]
    for index in sorted({legs[i] for i in np.flatnonzero(bad)}):
        mine = np.flatnonzero(bad & (np.array(legs) == index))
        leg = plan.legs[index]
        details.append(Problem(leg.path, (
            f"{leg.label}: at t = {spans[mine[0], 0]:.2f}–{spans[mine[-1], 1]:.2f} s it needs "
            f"{_needs(layout, wrench[:, mine])}")))
    count = len(details)
    raise InfeasibleError(f"{_lost_headline(layout)}; {count} leg{'s' if count > 1 else ''} "
                          f"need{'' if count > 1 else 's'} more:", details)


# --------------------------------------------------------------------------------------
# Saturation
# --------------------------------------------------------------------------------------


def _leg_at(plan: Plan, schedule: Schedule, t_s: np.ndarray) -> np.ndarray:
    """Index into ``plan.legs`` of the leg commanding each schedule time: the plateau held
    there or being ramped into (the final ramp belongs to the last plateau), (N,) int."""
    starts = schedule.plateau_times_s[:, 0] - schedule.ramp_s
    i = np.clip(np.searchsorted(starts, t_s, side="right") - 1, 0, len(schedule.plateaus) - 1)
    return np.array([schedule.plateaus[k].leg_index for k in i], dtype=int)


def saturation_error(thrusts: ThrustSchedule, plan: Plan, schedule: Schedule) -> InfeasibleError | None:
    """The error ``compile`` raises when thrusters saturate, or None when none does.

    One detail per thruster and run of consecutive saturated samples: the time span, the
    number of samples, the first and the peak requested thrust (peak: farthest outside the
    range) with their times, the range the curve can produce, and the leg(s) commanding
    those times (the Problem is at the field path of the peak's leg).
    """
    report = thrusts.saturation
    if not len(report):
        return None
    t = thrusts.t_s
    legs = _leg_at(plan, schedule, t)
    runs = []
    for i in np.unique(report.thruster_index):
        sel = np.flatnonzero(report.thruster_index == i)
        samples = report.sample_index[sel]
        cuts = np.flatnonzero(np.diff(samples) > 1) + 1
        for chunk in np.split(np.arange(sel.size), cuts):
            entries = sel[chunk]
            runs.append((float(t[report.sample_index[entries[0]]]), int(i), entries))
    runs.sort(key=lambda r: (r[0], r[1]))
    details = []
    for _, i, entries in runs:
        k = report.sample_index[entries]
        requested = report.thrust_n[entries]
        low, high = float(report.thrust_min_n[entries[0]]), float(report.thrust_max_n[entries[0]])
        excess = np.maximum(requested - high, low - requested)
        peak = int(np.argmax(excess))
        where = [plan.legs[j] for j in dict.fromkeys(legs[k].tolist())]
        leg = plan.legs[legs[k[peak]]]
        when = (f"t = {t[k[0]]:.2f} s" if k.size == 1
                else f"t = {t[k[0]]:.2f}–{t[k[-1]]:.2f} s ({k.size} samples)")
        details.append(Problem(leg.path, (
            f"{report.thruster_name[entries[0]]} saturates at {when} in "
            f"{', '.join(x.label for x in where)}: requested {requested[0]:.1f} N at "
            f"{t[k[0]]:.2f} s, peak {requested[peak]:.1f} N at {t[k[peak]]:.2f} s; "
            f"available {low:g} to {high:g} N")))
    names = list(dict.fromkeys(report.thruster_name))
    samples = np.unique(report.sample_index).size
    what = ("leave their thrust ranges" if thrusts.method == "pinv"
            else "cannot realise the wrench within their thrust ranges (requested: the "
                 "minimum-norm thrusts it needs)")
    return InfeasibleError(
        f"saturation: {len(names)} thruster{'s' if len(names) > 1 else ''} ({', '.join(names)}) "
        f"{what} at {samples} of {t.size} samples under '{thrusts.method}' allocation; nothing "
        "written: make the legs below longer (or give them duration_s: auto), or pass "
        "--allow-saturation to write the outputs with the saturated samples marked",
        details,
    )


# --------------------------------------------------------------------------------------
# duration_s: auto
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ChosenDuration:
    """The duration chosen for a leg with ``duration_s: auto``.

    Attributes
    ----------
    path : tuple
        Field path of the leg (``("legs", 0)``).
    label : str
    duration_s : float
    margin : float
        ``thrusters.margin``: no thruster may exceed (1 − margin) of its range.
    limited_by : {"thrusters", "speed"}
        ``thrusters``: shorter would exceed the margin (0.99 of the duration does);
        ``speed``: the leg is already at the fastest the schema allows (its minimum
        duration, 10 m/s or 360°/s on average), with thrust to spare.
    thruster : str
        The thruster nearest its limit at that duration.
    load : float
        Its thrust as a fraction of its limit in that direction (≤ 1 − margin), for the
        thrusts the criterion uses: pinv's, or under ``bounded`` the least-norm thrusts
        within the shrunken ranges (the compiled bounded thrusts, least-norm within the
        full ranges, may use more of the margin).
    """

    path: tuple
    label: str
    duration_s: float
    margin: float
    limited_by: str
    thruster: str
    load: float


def with_durations(mission: Mission, durations: dict) -> Mission:
    """A copy of ``mission`` with ``duration_s`` of the legs at the given field paths
    replaced (top-level legs and members of ``sequence`` legs; ``auto`` is refused inside
    ``parallel`` legs by the schema)."""

    def rebuild(legs, prefix):
        out = []
        for i, leg in enumerate(legs):
            path = prefix + (i,)
            if path in durations:
                leg = leg.model_copy(update={"duration_s": float(durations[path])})
            elif isinstance(leg, SequenceLeg):
                leg = leg.model_copy(update={"legs": rebuild(leg.legs, path + ("legs",))})
            out.append(leg)
        return out

    return mission.model_copy(update={"legs": rebuild(mission.legs, ("legs",))})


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
    """``t`` rounded up to ``digits`` significant digits (9.41234 → 9.413)."""
    q = 10.0 ** (math.floor(math.log10(t)) - digits + 1)
    return float(f"{math.ceil(t / q) * q:.{digits + 1}g}")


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


def resolve_auto_durations(mission: Mission, model: VehicleModel,
                           layout: ThrusterLayout) -> tuple[Mission, tuple[ChosenDuration, ...]]:
    """Replace every ``duration_s: auto`` by the shortest duration the thrusters allow.

    For a translate, rotate or twist leg of duration T, the pose along it depends only on
    u = t/T (it follows the flow through s(u)); its body velocity scales as 1/T and its
    acceleration as 1/T², so every term of Eq. 15 but the restoring one scales as 1/T²:
    σ(u) = σ_hold(u) + W(u)/T². The drive roots, and so the breakpoints in u, do not
    depend on T, and each plateau is a + b/T². Its allocated thrusts are then monotone in
    1/T² towards the hold's, and "every thruster within (1 − margin) of its range" holds
    for every duration above the shortest one. So the shortest duration is found by
    bisection (on log T, to :data:`AUTO_REL_TOL`) between the leg's
    :meth:`~odinc.spec.schema._Leg.least_duration_s` and one day, and rounded up to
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
    mission : Mission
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
    guess = with_durations(mission, {path: leg.least_duration_s() for path, leg in autos})
    starts = {leg.path: leg for leg in plan_mission(guess).legs}
    box = _shrunk(layout, mission.thrusters.margin)
    chosen = tuple(_shortest_duration(mission, model, layout, box, leg, starts[path])
                   for path, leg in autos)
    return with_durations(mission, {c.path: c.duration_s for c in chosen}), chosen


def _shortest_duration(mission: Mission, model: VehicleModel, layout: ThrusterLayout,
                       box: ThrusterLayout, leg, start) -> ChosenDuration:
    """The ChosenDuration of one ``auto`` leg; ``start`` is its PlannedLeg in a plan of
    the mission with any durations (only its path, index and start pose are used), ``box``
    the layout shrunk by the margin (see :func:`resolve_auto_durations`)."""
    margin, method = mission.thrusters.margin, mission.thrusters.allocation
    path = start.path

    def plateaus(duration_s: float) -> np.ndarray:
        trial = leg.model_copy(update={"duration_s": float(duration_s)})
        planned = plan_leg(trial, path, start.index, 0.0, start.start_rotation,
                           start.start_position_m, mission.profile)
        return np.stack([p.wrench for p in leg_plateaus(model, planned)], axis=1)

    def thrusts(wrench: np.ndarray) -> np.ndarray:
        return allocate_pinv(layout, wrench) if method == "pinv" else allocate_bounded(box, wrench)

    def fits_wrench(wrench: np.ndarray) -> bool:
        thrust = thrusts(wrench)
        if method == "pinv":
            return _load(layout, thrust)[0] <= 1.0 - margin + 1e-12
        return not np.any(np.abs(wrench_residual(box, thrust, wrench)) > REACH_TOLERANCE)

    def fits(duration_s: float) -> bool:
        return fits_wrench(plateaus(duration_s))

    lo, hi = leg.least_duration_s(), MAX_DURATION_S
    ends = {lo: plateaus(lo), hi: plateaus(hi)}
    for duration, wrench in ends.items():
        if np.any(unrealisable(layout, wrench, REACH_TOLERANCE)):
            raise InfeasibleError(f"{_lost_headline(layout)}; duration_s: auto cannot help:",
                                  [Problem(path, f"{start.label}: it needs {_needs(layout, wrench)} "
                                           f"(at {duration:g} s, and at any duration)")])
    if fits_wrench(ends[lo]):
        duration, limited_by = lo, "speed"
    elif not fits_wrench(ends[hi]):
        load, i = _load(layout, thrusts(ends[hi]))
        raise InfeasibleError(
            f"duration_s: auto: no duration up to {MAX_DURATION_S:g} s keeps the thrusters "
            f"within {1 - margin:.0%} of their ranges (thrusters.margin = {margin:g})",
            [Problem(path + ("duration_s",), (
                f"{start.label}: even at {hi:g} s, {layout.names[i]} needs {load:.1%} of its "
                "range: the hold wrench at this pose alone is too much; lower "
                "thrusters.margin or change the vehicle's trim"))])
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


def chosen_durations_json(chosen) -> list[dict]:
    """The ``auto`` durations for plan.json, ``odinc plan`` and the compile summary."""
    return [{"field": format_path(c.path + ("duration_s",)), "label": c.label,
             "duration_s": c.duration_s, "margin": c.margin, "limited_by": c.limited_by,
             "thruster": c.thruster, "load": round(c.load, 6)} for c in chosen]


def chosen_duration_line(entry: dict) -> str:
    """One line of :func:`chosen_durations_json`'s output:
    ``legs[0].duration_s: auto = 9.382 s (surge (legs[0])): H2 at 90.0 % of its range, ...``"""
    load = f"{entry['thruster']} at {entry['load']:.1%} of its range"
    why = (f"{load} (thrusters.margin {entry['margin']:g})" if entry["limited_by"] == "thrusters"
           else f"the fastest the schema allows for this leg; {load}")
    return f"{entry['field']}: auto = {entry['duration_s']:g} s ({entry['label']}): {why}"
