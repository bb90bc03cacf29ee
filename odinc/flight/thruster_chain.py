"""The ``thrusters`` control: what ODIN's thrusters make of the upload schedule on board.

The vehicle receives the upload schedule (``NAME.upload.csv``: σ linear between rows,
spec 6.1). At every instant its computer allocates the current σ(t) to thrusts with the
layout's method, turns each thrust into a voltage through the inverse of its curve, and
each thruster produces the thrust its curve gives at that voltage; failed thrusters
produce nothing. :func:`thruster_control` builds that wrench, σ_applied(t) = T ζ_produced(t),
as a :class:`~odinc.integrate.controls.PiecewiseLinearControl` whose knots are where it bends,
evaluated exactly there (no voltage is ever interpolated). See docs/simulator.md,
"Thruster-level flight: the on-board model".
"""

from __future__ import annotations

from typing import Any

import numpy as np

from odinc._numeric import SAME_INSTANT_S, merged_times
from odinc._record import Record, record
from odinc.integrate.controls import PiecewiseLinearControl

#: Under ``bounded``, an interval between two evaluated instants is split in two while the
#: on-board wrench at its midpoint is further than this from the chord (N, N·m).
BOUNDED_CHORD_TOLERANCE = 1e-6

#: ... but not below this length (s): an active-set change is then located to within it.
BOUNDED_MIN_INTERVAL_S = 1e-6

#: A wrench the thrusters give to within this of the schedule's (N, N·m) is realised; an
#: interval whose two ends are both realised needs no refinement (see thruster_control).
REALISED_TOLERANCE = 1e-9


def produced_thrust(layout, thrust_n: np.ndarray) -> np.ndarray:
    """The thrust each thruster produces for a commanded thrust, (n, K) → (n, K), N.

    The on-board chain for one thruster: v = curve⁻¹(ζ)
    (:meth:`~odinc.model.thrusters.ThrusterCurve.voltage_from_thrust`), then curve(v)
    (:meth:`~odinc.model.thrusters.ThrusterCurve.thrust_from_voltage`). The curve is
    continuous and non-decreasing, so this is ζ clipped to the curve's thrust range, to
    rounding (about 1e-15 N for odin8), dead band included: ζ = 0 commands 0 V (inside
    the ±0.4 V band) and gives 0 N; a small ζ > 0 commands 0.4 V + ζ·4.6/55 V, just past
    the band's edge, and gives ζ back. Failed thrusters give 0 N whatever they are sent.
    """
    out = np.zeros_like(thrust_n, dtype=float)
    for i, curve in enumerate(layout.curves):
        if not layout.failed[i]:
            out[i] = curve.thrust_from_voltage(curve.voltage_from_thrust(thrust_n[i]))
    return out


def onboard_wrench(layout, wrench: np.ndarray, method: str) -> np.ndarray:
    """σ_applied = T ζ_produced for commanded wrenches (6, K) → (6, K), N and N·m:
    allocation with ``method``, voltages, curves (:func:`produced_thrust`)."""
    # Imported here, by their present names: the allocation solvers may move modules.
    from odinc.compiler.thrusts.allocation import allocate_bounded, allocate_pinv

    if method == "pinv":
        thrust = allocate_pinv(layout, wrench)
    elif method == "bounded":
        thrust = allocate_bounded(layout, wrench)
    else:
        raise ValueError(f"allocation method must be 'pinv' or 'bounded', got {method!r}")
    return layout.thrust_matrix @ produced_thrust(layout, thrust)


@record
class OnboardChain(Record):
    """The thrusters' chain as a function of commanded wrenches: (6, K) → (the produced
    wrench T ζ_produced (6, K), whether a working thruster was clipped (K,)). With no
    layout, the wrench unchanged and never saturated."""

    layout: Any
    method: str = "pinv"

    def __call__(self, wrench: np.ndarray):
        from odinc.compiler.thrusts.allocation import allocate_bounded, allocate_pinv

        w = np.asarray(wrench, dtype=float)
        if self.layout is None:
            return w, np.zeros(w.shape[1], dtype=bool)
        thrust = (allocate_pinv(self.layout, w) if self.method == "pinv"
                  else allocate_bounded(self.layout, w))
        produced = produced_thrust(self.layout, thrust)
        working = ~np.asarray(self.layout.failed, dtype=bool)
        clipped = np.any(np.abs(produced - thrust)[working] > 1e-9, axis=0)
        return self.layout.thrust_matrix @ produced, clipped


def _with_knots(knots: np.ndarray, extra: np.ndarray) -> np.ndarray:
    """The knots and the extra instants strictly inside [knots[0], knots[-1]] that are not
    within SAME_INSTANT_S of a knot (the knots keep their exact times), sorted."""
    extra = merged_times(extra)
    extra = extra[(extra > knots[0]) & (extra < knots[-1])]
    if extra.size:
        i = np.clip(np.searchsorted(knots, extra), 1, knots.size - 1)
        near = np.minimum(extra - knots[i - 1], knots[i] - extra) <= SAME_INSTANT_S
        extra = extra[~near]
    return np.sort(np.concatenate([knots, extra]))


def saturation_crossings(layout, t_s: np.ndarray, thrust_n: np.ndarray) -> np.ndarray:
    """Instants where a working thruster's thrust, linear between ``t_s``, crosses an end
    of its curve's range (strictly: from one side to the other), (C,) s, unsorted."""
    dt = np.diff(t_s)
    out = []
    for i, curve in enumerate(layout.curves):
        if layout.failed[i]:
            continue
        for bound in (curve.thrust_min_n, curve.thrust_max_n):
            a, b = thrust_n[i, :-1] - bound, thrust_n[i, 1:] - bound
            cross = a * b < 0.0
            out.append(t_s[:-1][cross] + a[cross] / (a[cross] - b[cross]) * dt[cross])
    return np.concatenate(out) if out else np.zeros(0)


def _refine_bounded(layout, schedule, t: np.ndarray, applied: np.ndarray):
    """Add instants where the bounded on-board wrench bends between ``t`` (see
    :func:`thruster_control`); returns the times and wrenches, sorted."""
    sigma = schedule.at(t)
    off = np.max(np.abs(applied - sigma), axis=0) > REALISED_TOLERANCE
    # Intervals with a shortfall at either end; both ends realised means exact (convexity).
    todo = np.flatnonzero(off[:-1] | off[1:])
    lo, hi = t[todo], t[todo + 1]
    w_lo, w_hi = applied[:, todo], applied[:, todo + 1]
    new_t, new_w = [t], [applied]
    while lo.size:
        mid = 0.5 * (lo + hi)
        w_mid = onboard_wrench(layout, schedule.at(mid), "bounded")
        new_t.append(mid)
        new_w.append(w_mid)
        bent = np.max(np.abs(w_mid - 0.5 * (w_lo + w_hi)), axis=0) > BOUNDED_CHORD_TOLERANCE
        split = bent & (hi - lo > 2.0 * BOUNDED_MIN_INTERVAL_S)
        lo, hi = np.concatenate([lo[split], mid[split]]), np.concatenate([mid[split], hi[split]])
        w_lo = np.concatenate([w_lo[:, split], w_mid[:, split]], axis=1)
        w_hi = np.concatenate([w_mid[:, split], w_hi[:, split]], axis=1)
    times, wrench = np.concatenate(new_t), np.concatenate(new_w, axis=1)
    order = np.argsort(times, kind="stable")
    return times[order], wrench[:, order]


def _drop_straight(t: np.ndarray, wrench: np.ndarray, keep: np.ndarray):
    """Drop the instants (other than those in ``keep``) where no component bends."""
    slope = np.diff(wrench, axis=1) / np.diff(t)
    bend = np.abs(np.diff(slope, axis=1)) > 1e-9 * (1.0 + np.abs(slope[:, 1:]) + np.abs(slope[:, :-1]))
    mask = np.concatenate([[True], np.any(bend, axis=0), [True]]) | keep
    return t[mask], wrench[:, mask]


def thruster_control(compiled) -> PiecewiseLinearControl:
    """σ_applied(t) = T ζ_produced(t): the wrench ODIN's thrusters produce on board.

    **The on-board model.** The vehicle flies the upload schedule σ(t) (linear between
    its knots). At every instant it allocates σ(t) to thrusts with the layout's method
    (``compiled.thrusts.method``), converts each thrust to a voltage through the inverse
    of its curve, and each working thruster produces its curve's thrust at that voltage;
    failed thrusters produce nothing. Voltage → thrust after thrust → voltage is the
    thrust clipped to the curve's range (:func:`produced_thrust`: the dead band maps to
    0 V and costs nothing, a thrust beyond the range gives the range's end), so::

        σ_applied(t) = T · clip(ζ(t), thrust_min_n, thrust_max_n)    (failed columns 0)

    No voltage is interpolated: σ_applied is evaluated through the whole chain at every
    knot of the returned control, and is linear between them as follows.

    * ``pinv`` (ζ = T_w⁺σ, as ODIN computes on board): ζ(t) is linear between the
      schedule's knots, so σ_applied is linear except where a thruster's ζ crosses an end
      of its range. The knots are the schedule's knots plus those crossings, found
      exactly (linear roots). Exact: when nothing saturates σ_applied = T T_w⁺σ = σ at
      every instant (to ~1e-14 N), the pwc control with the same knots.
    * ``bounded`` (the least-squares ζ within the ranges): its wrench is the projection
      of σ(t) onto the convex set of wrenches the ranges allow, piecewise linear with
      kinks where the active set changes. It is evaluated at the schedule's knots and the
      thrust schedule's rows (``compiled.thrusts.t_s``). Where σ is realised at both ends
      of an interval it is realised all along it (convexity), and the interpolation is
      exact; elsewhere the interval is halved while the wrench at its midpoint is more
      than :data:`BOUNDED_CHORD_TOLERANCE` off the chord, down to
      :data:`BOUNDED_MIN_INTERVAL_S`. The residual approximation: a kink is located to
      within that length, and two kinks whose chord errors cancel at a midpoint are not
      seen. Evaluated instants where σ_applied does not bend are dropped (schedule knots
      are kept).

    Returns
    -------
    PiecewiseLinearControl
        (6, K) wrench, N and N·m, on the schedule's time line.

    Raises
    ------
    ValueError
        When the compiled mission has no thrust schedule.
    """
    layout, th, schedule = compiled.layout, compiled.thrusts, compiled.schedule
    if layout is None or th is None:
        raise ValueError("thrusters control: the compiled mission has no thrust schedule")
    knots = np.asarray(schedule.t_s, dtype=float)
    if th.method == "pinv":
        from odinc.compiler.thrusts.allocation import allocate_pinv

        crossings = saturation_crossings(layout, knots, allocate_pinv(layout, schedule.wrench))
        t = _with_knots(knots, crossings)
        return PiecewiseLinearControl(t, onboard_wrench(layout, schedule.at(t), "pinv"))
    t = _with_knots(knots, th.t_s)
    t, wrench = _refine_bounded(layout, schedule, t, onboard_wrench(layout, schedule.at(t), th.method))
    return PiecewiseLinearControl(*_drop_straight(t, wrench, np.isin(t, knots)))
