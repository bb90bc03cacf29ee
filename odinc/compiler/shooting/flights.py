"""The flights of the shooting solver: one leg's shooting problem, its end residual, a leg
flown alone, the legs' Jacobians from their flights' variational equations, and the
release after the last leg end."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from odinc._numeric import euler_difference, readonly
from odinc._record import Record, record
from odinc.compiler.plan.flows import Plan
from odinc.compiler.shooting.layout import PlateauLayout, knot_owners, ramp_knots, restricted
from odinc.errors import InfeasibleError, Problem
from odinc.integrate.controls import PiecewiseLinearControl
from odinc.integrate.defaults import DEFAULT_MAX_STEP_S
from odinc.integrate.kernel import simulate
from odinc.model.kinematics import euler_from_rotation, quaternion_to_rotation, rotation_logs

#: The largest step of the flights for Jacobians and for tracking, s. The flights' 1 s (odinc.integrate.defaults.DEFAULT_MAX_STEP_S) keeps
#: ODIN's roll/pitch pendulum (ω ≈ 1.3 rad/s) far inside DOP853's stability region, which
#: reaches |hω| ≈ 5.9 on the imaginary axis; 3 s (|hω| ≈ 3.8) is still inside it, and at
#: rest, where nothing else limits the step, a Jacobian needs no more.
JACOBIAN_MAX_STEP_S = 3.0
#: Jacobian columns and rows (two per component, as the central-difference batches flew
#: runs until issue #23's variational equations) of the consecutive legs that make one job
#: of the pool at most: a few legs a job, so that the first solves start while the later
#: jobs fly and the workers share them (the size the batches had, for which a batch's cost
#: per step was nearly flat in its runs up to a few hundred).
BATCH_RUNS = 600


@record
class ReleaseState(Record):
    """What the final ramp to zero does after the last leg end (the vehicle is released:
    the restoring moment acts on a pitched or rolled end, drag on what the ramp starts).

    Attributes
    ----------
    duration_s : float
        The ramp, schedule end minus the last leg end.
    position_drift_m : (3,)
        Position at the schedule's end minus the planned end position, earth frame: the
        fit reaches the last leg end (to its aim, 10⁻⁷ m), so this is what the release
        moves the vehicle, as ``odinc simulate`` measures it from the flown leg end.
    attitude_change_rad : (3,)
        Roll, pitch, yaw at the schedule's end minus the planned end's, wrapped.
    velocity : (6,)
        Body twist at the schedule's end, m/s and rad/s.
    """

    duration_s: float
    position_drift_m: np.ndarray
    attitude_change_rad: np.ndarray
    velocity: np.ndarray



@record
class ShootingLeg(Record):
    """One leg's shooting problem (all arrays read-only)."""

    index: int
    plateaus: np.ndarray  # (P_i,) indices into the layout
    entry: int  # the plateau whose value is the entry, or −1 (zero)
    t0_s: float  # schedule time of the entry knot
    t1_s: float  # schedule time of the leg end
    start_position_m: np.ndarray
    start_attitude_rad: np.ndarray
    end_position_m: np.ndarray
    end_rotation: np.ndarray
    path: tuple
    label: str
    #: The fastest rate and oscillation of the linearised motion along the leg's plan, 1/s
    #: (:func:`odinc.compiler.shooting.sensitivity.planned_rates_1_s`): how fine the nodes
    #: of its variational equations are.
    planned_rates_1_s: tuple
    #: Whether the leg's last plateau is held at the hold wrench of its end pose instead of
    #: fitted (:func:`held_end_values`): the leg ends at rest under the thrust that keeps it
    #: there, so the next leg's entry ramp starts from rest and kicks it nowhere.
    held_end: bool = False


def shooting_legs(model, plan: Plan, layout: PlateauLayout, rates_1_s=None) -> list:
    """Every plan leg's shooting problem on ``layout``, in the order of the legs (``model``:
    the vehicle the fit flies, for each leg's :attr:`ShootingLeg.planned_rates_1_s`, or
    ``rates_1_s`` (L, 2) when they were computed already)."""
    from odinc.compiler.shooting.sensitivity import planned_rates_1_s

    if rates_1_s is None:
        rates_1_s = planned_rates_1_s(model, plan.legs)
    out = []
    for leg, rates in zip(plan.legs, rates_1_s):
        idx = np.flatnonzero(layout.leg == leg.index)
        if idx.size == 0:
            raise ValueError(f"refine_schedule: {leg.label} has no plateau in the schedule")
        rot, pos = leg.end_pose()
        out.append(ShootingLeg(
            index=leg.index, plateaus=readonly(idx, int), entry=int(idx[0]) - 1,
            t0_s=float(layout.start_s[idx[0]] - layout.ramp_s), t1_s=float(layout.end_s[idx[-1]]),
            start_position_m=readonly(leg.start_position_m),
            start_attitude_rad=readonly(euler_from_rotation(leg.start_rotation)),
            end_position_m=readonly(pos), end_rotation=readonly(rot), path=leg.path,
            label=leg.label, planned_rates_1_s=(float(rates[0]), float(rates[1])),
        ))
    return out


def relaid_leg(leg: ShootingLeg, layout: PlateauLayout) -> ShootingLeg:
    """``leg`` on ``layout``, a layout whose plateaus differ from the leg's own only in
    their number before it or in it (splits): what :func:`shooting_legs` gives, without the
    plan's end pose computed again (most of its cost)."""
    idx = np.flatnonzero(layout.leg == leg.index)
    return replace(leg, plateaus=readonly(idx, int), entry=int(idx[0]) - 1,
                   t0_s=float(layout.start_s[idx[0]] - layout.ramp_s),
                   t1_s=float(layout.end_s[idx[-1]]))


def fitted_columns(leg: ShootingLeg, jacobian: np.ndarray,
                   projector: np.ndarray | None = None) -> np.ndarray:
    """A Jacobian (m, 6 P_i) in the leg's plateau values acting on the fitted ones only:
    restricted to the range of ``projector`` (the working thrusters' span:
    :func:`~odinc.compiler.shooting.layout.restricted`), and the columns of a held last
    plateau (:attr:`ShootingLeg.held_end`) zero (a copy either way). A step computed from
    it, with :func:`fitted_step`, solves the same linear model."""
    out = restricted(jacobian, projector)
    if leg.held_end:
        out[:, 6 * (leg.plateaus.size - 1):] = 0.0
    return out


def fitted_step(leg: ShootingLeg, step: np.ndarray,
                projector: np.ndarray | None = None) -> np.ndarray:
    """A step (6, P_i) of the leg's plateau values computed from :func:`fitted_columns`,
    projected on the range of ``projector`` (J Π δ = J_Π δ: the projected step solves the
    same model) and with a held last plateau left where it is (the Jacobians are blind to
    it: the step's predicted effect is the same)."""
    if projector is not None:
        step = projector @ step
    if not leg.held_end:
        return step
    out = np.array(step, dtype=float)
    out[:, -1] = 0.0
    return out


def held_end_values(model, layout: PlateauLayout, legs: list, span_projector=None,
                    last: int = -1):
    """The start values (6, P) of ``layout`` with each leg's last plateau held at the hold
    wrench of its planned end pose (:func:`odinc.model.dynamics.hold_wrench`), and the legs
    so marked (:attr:`ShootingLeg.held_end`).

    With 0.9 s ramps a leg that ends braking (its last plateau's Eq. 18 mean, the cubic
    law's strongest deceleration) pushes the next leg, which starts at rest, for the whole
    entry ramp: a transit braking at 27.7 N kicked the side transect after it about 5 cm
    across its path (some 27.7 N × ramp² / (3 × 194 kg) of it over the ramp alone), a
    deviation that no plateau of the transect could undo. Held at rest, a leg's end is an
    equilibrium of its own last plateau, and every entry ramp starts from it. The plateau
    before keeps the two plateaus' impulse (each plateau's trapezoid has the area of its
    held time plus one ramp), so the Eq. 18 start stays as close to the leg end as before.

    A leg is held only where it is not the mission's last (index ``last``: the release
    follows it, not a leg), where it has at least three plateaus (two fitted ones and more for
    its 12 end conditions) and, with failed thrusters (``span_projector``, the projector on
    the working thrusters' span), where the hold wrench is in that span (else it is fitted
    as before)."""
    from odinc.model.dynamics import hold_wrench

    value = np.array(layout.value, dtype=float)
    held_time = layout.end_s - layout.start_s
    r = layout.ramp_s
    out = []
    for leg in legs:
        p = leg.plateaus
        if p.size < 3 or leg.index == last:
            out.append(leg)
            continue
        hold = hold_wrench(model, np.asarray(leg.end_rotation, float)[:, :, None])[:, 0]
        if span_projector is not None and np.linalg.norm(span_projector @ hold - hold) > (
                1e-9 * max(1.0, float(np.linalg.norm(hold)))):
            out.append(leg)
            continue
        k = int(p[-1])
        value[:, k - 1] += (value[:, k] - hold) * (held_time[k] + r) / (held_time[k - 1] + r)
        value[:, k] = hold
        out.append(replace(leg, held_end=True))
    return value, out


def end_residual(leg: ShootingLeg, y: np.ndarray) -> np.ndarray:
    """r (12, N) of final states y (13, N): position, attitude, twist errors."""
    y = y.reshape(13, -1)
    q = y[3:7] / np.linalg.norm(y[3:7], axis=0)
    rot = quaternion_to_rotation(q)
    out = np.empty((12, y.shape[1]))
    out[0:3] = y[0:3] - leg.end_position_m[:, None]
    out[3:6] = rotation_logs(np.einsum("ji,jkn->ikn", leg.end_rotation, rot))
    out[6:12] = y[7:13]
    return out


def leg_knots(layout: PlateauLayout, leg: ShootingLeg, values: np.ndarray):
    entry = values[:, leg.entry] if leg.entry >= 0 else np.zeros(6)
    p = leg.plateaus
    return ramp_knots(layout.start_s[p], layout.end_s[p], values[:, p], entry, leg.t0_s)


def fly_leg(model, layout, leg, values, rtol, atol, max_step_s=DEFAULT_MAX_STEP_S):
    """The residual (12,) of one leg flown alone with the single-run integrator."""
    t, w = leg_knots(layout, leg, values)
    duration = leg.t1_s - leg.t0_s
    run = simulate(model, PiecewiseLinearControl(t, w), duration, leg.start_position_m,
                   leg.start_attitude_rad, np.array([duration]), rtol=rtol, atol=atol,
                   max_step_s=max_step_s)
    y = np.concatenate([run.position_m[:, -1], run.quaternion[:, -1], run.velocity[:, -1]])
    return end_residual(leg, y)[:, 0]


def fly_leg_linearised(model, layout, leg, values, rtol, atol, max_step_s=DEFAULT_MAX_STEP_S):
    """:func:`fly_leg` and the Jacobian (12, 6 + 6 P_i) of the residual in the leg's entry
    and plateau values there, from the same flight's variational equations
    (:func:`odinc.compiler.shooting.sensitivity.flown_sensitivities`)."""
    from odinc.compiler.shooting.sensitivity import flown_sensitivities, residual_jacobian

    t, w = leg_knots(layout, leg, values)
    duration = leg.t1_s - leg.t0_s
    states, derivatives = flown_sensitivities(
        model, t, w, knot_owners(layout, leg), 1 + leg.plateaus.size, leg.start_position_m,
        leg.start_attitude_rad, np.array([duration]), rtol, max_step_s, atol,
        leg.planned_rates_1_s)
    end = states[:, -1]
    return (end_residual(leg, end)[:, 0],
            residual_jacobian(lambda y: end_residual(leg, y), end, derivatives[:, -1]))


def leg_jacobian(model, layout, leg, values, rtol):
    """The Jacobian (12, 6 + 6 P_i) of the leg's end residual in its entry and plateau values
    (plateau-major; the first leg's entry columns are zero, its entry is the schedule's zero
    start), from one flight of the leg at ``rtol`` and the variational equations along it
    (:func:`fly_leg_linearised`, steps of at most :data:`JACOBIAN_MAX_STEP_S`): a leg's
    re-linearisation."""
    return fly_leg_linearised(model, layout, leg, values, rtol, rtol, JACOBIAN_MAX_STEP_S)[1]


def jacobian_groups(legs: list) -> list[list[int]]:
    """The jobs of the fit's start: positions in ``legs`` of
    consecutive legs whose central-difference batches would have flown at most
    :data:`BATCH_RUNS` runs, 2 × 6 per plateau value and per entry (the size the start's
    batches had; a leg with more is a job of its own): a few legs a job, so that the
    fit's start can solve the first legs while the later jobs fly, and the workers share
    them."""
    groups: list[list[int]] = []
    group_runs = 0
    for i, leg in enumerate(legs):
        n = 2 * 6 * (leg.plateaus.size + (leg.entry >= 0))
        if groups and groups[-1] and group_runs + n > BATCH_RUNS:
            groups.append([])
            group_runs = 0
        if not groups:
            groups.append([])
        groups[-1].append(i)
        group_runs += n
    return groups


def release_state(model, layout, values, plan_end_position, plan_end_rotation, rtol, atol):
    r = layout.ramp_s
    start = euler_from_rotation(plan_end_rotation)
    t = np.array([0.0, r])
    w = np.stack([values[:, -1], np.zeros(6)], axis=1)
    run = simulate(model, PiecewiseLinearControl(t, w), r, plan_end_position, start,
                   np.array([r]), rtol=rtol, atol=atol)
    return ReleaseState(
        duration_s=float(r),
        position_drift_m=readonly(run.position_m[:, -1] - plan_end_position),
        attitude_change_rad=readonly(euler_difference(run.attitude_rad[:, -1], start)),
        velocity=readonly(run.velocity[:, -1]),
    )


def fit_failure(legs, reasons: dict, residuals: dict) -> InfeasibleError:
    """InfeasibleError naming every leg of ``reasons`` (index → why) with its residual,
    one Problem per leg (located at the leg's path)."""
    details: list[str | Problem] = []
    for i, reason in reasons.items():
        lg = legs[i]
        text = f"{lg.label}: {reason}"
        if i in residuals:
            r = residuals[i]
            text += (f"; leg end off by {np.linalg.norm(r[0:3]):.3g} m, "
                     f"{math.degrees(np.linalg.norm(r[3:6])):.3g} deg, "
                     f"{np.linalg.norm(r[6:9]):.3g} m/s, "
                     f"{math.degrees(np.linalg.norm(r[9:12])):.3g} deg/s")
        details.append(Problem(lg.path, text))
    names = ", ".join(legs[i].label for i in reasons)
    return InfeasibleError(f"shooting: the schedule cannot be made to reach the end of "
                           f"{names} at rest (within 1 mm, 0.05 deg, 1 mm/s, 0.05 deg/s by "
                           f"default); lengthen a short leg or split a long one (open loop, "
                           f"a long leg drifts), or fly the Eq. 18 schedule with "
                           f"discretise.method: impulse (--method impulse)", details)
