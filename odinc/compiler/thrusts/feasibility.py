"""Feasibility of a compiled schedule on the vehicle's thrusters (spec 5): the wrenches the
working thrusters cannot produce at all (lost degrees of freedom) and the thrusts that
leave their ranges (saturation), as errors located at the legs that ask for them.
The checks on the knots and plateaus alone are exact (why: docs/design/compiler.md).

Errors are :class:`~odinc.errors.InfeasibleError` (exit code 1) whose details are Problems
at the legs' field paths.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from odinc.compiler.plan.flows import Plan
from odinc.compiler.schedule.plateaus import Schedule
from odinc.compiler.thrusts.allocation import (
    REACH_TOLERANCE,
    allocate_bounded,
    allocate_pinv,
    saturation,
    unrealisable,
    wrench_residual,
)
from odinc.errors import InfeasibleError, Problem
from odinc.model.thrusters import WRENCH_COMPONENTS, ThrusterLayout, lost_dofs, unreachable_wrenches

if TYPE_CHECKING:
    from odinc.compiler.thrusts.summary import ThrustSummary

_DOF_NAMES = dict(zip(WRENCH_COMPONENTS, ("surge", "sway", "heave", "roll", "pitch", "yaw")))
_DOF_UNITS = dict(zip(WRENCH_COMPONENTS, ("N", "N", "N", "N·m", "N·m", "N·m")))


def reach_constraints(layout: ThrusterLayout) -> list[str]:
    """The linear constraints every wrench of the working thrusters obeys, as text.

    The rows of the reduced row echelon form of Bᵀ (B from
    :func:`odinc.model.thrusters.unreachable_wrenches`), each solved for its first component,
    a coefficient's product marked (``X = 1.77·N``): ``["X = Y"]`` for ``odin8`` with H1 and
    H3 failed, ``["Z = 0", "K = 0", "M = 0"]`` with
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
            # The product marked (1.77·N): "1.77 N" read as newtons (found by an attack).
            size = "" if abs(abs(c) - 1.0) < 1e-9 else f"{abs(c):.3g}·"
            terms.append(("− " if c < 0 else "+ ") + size + WRENCH_COMPONENTS[k])
        right = " ".join(terms).removeprefix("+ ") if terms else "0"
        if right.startswith("− "):
            right = "−" + right[2:]
        out.append(f"{WRENCH_COMPONENTS[col]} = {right}")
    return out


def lost_headline(layout: ThrusterLayout) -> str:
    lost = lost_dofs(layout)
    failed = [n for n, f in zip(layout.names, layout.failed) if f]
    who = (f"with {', '.join(failed)} failed, the working thrusters" if failed
           else "the thrusters")
    dofs = ", ".join(f"{k} ({_DOF_NAMES[k]})" for k in lost)
    return (f"thrusters: {who} have rank {layout.rank} of 6 and cannot produce {dofs} on their "
            f"own: every wrench they make has {', '.join(reach_constraints(layout))}")


def lost_needs(layout: ThrusterLayout, wrench: np.ndarray) -> str:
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
    :data:`REACH_TOLERANCE` (:func:`odinc.compiler.thrusts.allocation.unrealisable`); the ramps and samples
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
    details: list[str | Problem] = []
    legs = [p.leg_index for p in schedule.plateaus]
    for index in sorted({legs[i] for i in np.flatnonzero(bad)}):
        mine = np.flatnonzero(bad & (np.array(legs) == index))
        leg = plan.legs[index]
        details.append(Problem(leg.path, (
            f"{leg.label}: at t = {spans[mine[0], 0]:.2f}–{spans[mine[-1], 1]:.2f} s it needs "
            f"{lost_needs(layout, wrench[:, mine])}")))
    count = len(details)
    raise InfeasibleError(f"{lost_headline(layout)}; {count} leg{'s' if count > 1 else ''} "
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


#: The legs a saturation line names at most; the rest are counted ("and 497 more legs").
MAX_LEGS_NAMED = 3


def saturation_error(summary: ThrustSummary, plan: Plan, schedule: Schedule, *,
                     check: bool = False) -> InfeasibleError | None:
    """The error ``compile`` raises when thrusters saturate, or None when none does; with
    ``check``, ``odinc check``'s (which writes nothing either way: --allow-saturation passes
    it).

    One detail per thruster and run of consecutive saturated samples: the time span, the
    number of samples, the first and the peak requested thrust (peak: farthest outside the
    range) with their times, the range the curve can produce, and the leg(s) commanding
    those times (the Problem is at the field path of the peak's leg). Needs only the
    summary (``CompiledMission.thrust_summary``), not the samples.
    """
    report = summary.saturation
    if not len(report):
        return None
    t_entry = summary.saturation_t_s  # (E,): the time of each entry's sample
    leg_entry = _leg_at(plan, schedule, t_entry)
    runs = []
    for i in np.unique(report.thruster_index):
        sel = np.flatnonzero(report.thruster_index == i)
        samples = report.sample_index[sel]
        cuts = np.flatnonzero(np.diff(samples) > 1) + 1
        for chunk in np.split(np.arange(sel.size), cuts):
            entries = sel[chunk]
            runs.append((float(t_entry[entries[0]]), int(i), entries))
    runs.sort(key=lambda r: (r[0], r[1]))
    details: list[str | Problem] = []
    for _, i, entries in runs:
        t, count = t_entry[entries], entries.size
        requested = report.thrust_n[entries]
        low, high = float(report.thrust_min_n[entries[0]]), float(report.thrust_max_n[entries[0]])
        excess = np.maximum(requested - high, low - requested)
        peak = int(np.argmax(excess))
        where = [plan.legs[j].label for j in dict.fromkeys(leg_entry[entries].tolist())]
        if len(where) > MAX_LEGS_NAMED:  # one line of bounded length, whatever the run spans
            more = len(where) - MAX_LEGS_NAMED
            where = where[:MAX_LEGS_NAMED] + [f"{more} more leg{'s' if more > 1 else ''}"]
        leg = plan.legs[leg_entry[entries[peak]]]
        when = (f"t = {t[0]:.2f} s" if count == 1
                else f"t = {t[0]:.2f}–{t[-1]:.2f} s ({count} samples)")
        details.append(Problem(leg.path, (
            f"{report.thruster_name[entries[0]]} saturates at {when} in "
            f"{', '.join(where)}: requested {requested[0]:.1f} N at "
            f"{t[0]:.2f} s, peak {requested[peak]:.1f} N at {t[peak]:.2f} s; "
            f"available {low:g} to {high:g} N")))
    names = list(dict.fromkeys(report.thruster_name))
    one = len(names) == 1  # "1 thruster (H1) leave their" read wrong (found by an attack)
    what = ((f"leave{'s its' if one else ' their'} thrust range{'' if one else 's'}")
            if summary.method == "pinv" else
            (f"cannot realise the wrench within {'its' if one else 'their'} thrust "
             f"range{'' if one else 's'} (requested: the minimum-norm thrusts it needs)"))
    return InfeasibleError(
        f"saturation: {len(names)} thruster{'s' if len(names) > 1 else ''} ({', '.join(names)}) "
        f"{what} at {summary.saturated_sample_count} of {summary.sample_count} samples under "
        f"'{summary.method}' allocation; " + ("" if check else "nothing written: ")
        + "make the legs below longer (or give them duration_s: auto), or pass "
        "--allow-saturation to " + ("pass the check (compile then writes the outputs with "
                                    "the saturated samples marked)" if check else
                                    "write the outputs with the saturated samples marked"),
        details,
    )


def saturating_legs(layout: ThrusterLayout, allocation: str, schedule: Schedule,
                    legs) -> frozenset:
    """The legs of ``legs`` (indices) whose plateaus in ``schedule`` leave a thruster's
    range under ``allocation``: pinv's thrusts past a curve's range (as the samples are
    judged, :func:`odinc.compiler.thrusts.allocation.saturation`), or a wrench that
    ``bounded`` cannot produce within the ranges (as its shortfall is judged). The plateaus
    are the schedule's knots, and the thrusts (the wrenches producible within the ranges)
    are linear (convex) between them, so a leg whose plateaus are within range is within
    range throughout (its entry ramp's start is its predecessor's last plateau)."""
    leg_of = np.array([p.leg_index for p in schedule.plateaus])
    wrench = np.stack([p.wrench for p in schedule.plateaus], axis=1)
    over = []
    for i in legs:
        w = wrench[:, leg_of == i]
        if allocation == "pinv":
            bad = saturation(layout, allocate_pinv(layout, w)).thruster_index.size > 0
        else:
            bad = bool(np.any(np.abs(wrench_residual(layout, allocate_bounded(layout, w), w))
                              > REACH_TOLERANCE))
        if bad:
            over.append(int(i))
    return frozenset(over)
