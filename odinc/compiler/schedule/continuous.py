"""Continuous controls along the plan: Eq. 15 by inverse dynamics.

For a leg whose motion is a reparameterised flow of V, Eq. 15 reads
σ = (τ′)² ∇_V V + τ″ V pulled back through the metric G, plus the drag and restoring
terms of Eq. 13; in coordinates (spec Section 2) that is
:func:`odinc.model.dynamics.inverse_dynamics` evaluated on the planned pose, velocity and
acceleration. A ``settle`` leg is not an Eq. 15 control: it applies the constant hold
wrench of its target attitude (the paper's pitch phase of Strategy Two).
"""

from __future__ import annotations

import math

import numpy as np

from odinc._numeric import sorted_unique
from odinc.compiler.plan.flows import Plan, PlannedLeg
from odinc.model.dynamics import VehicleModel, hold_wrench, inverse_dynamics


def leg_control(model: VehicleModel, leg: PlannedLeg, t_s: np.ndarray) -> np.ndarray:
    """Continuous control σ(t) of one leg at mission times inside it.

    Parameters
    ----------
    t_s : (N,)

    Returns
    -------
    (6, N)
        Body-frame wrench (X, Y, Z, K, M, N), N and N·m.
    """
    return leg_control_and_hold(model, leg, t_s)[0]


def leg_control_and_hold(model: VehicleModel, leg: PlannedLeg, t_s: np.ndarray):
    """σ(t), σ_hold(t) (the restoring compensation at the planned pose) and R(t).

    Returns
    -------
    sigma, sigma_hold : (6, N)
    rotation : (3, 3, N)
    """
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    rot, _, vel, acc = leg.state(t)
    hold = hold_wrench(model, rot)
    if leg.settle_rotation is not None:
        sigma = np.repeat(hold_wrench(model, leg.settle_rotation[:, :, None]), t.size, axis=1)
    else:
        sigma = inverse_dynamics(model, rot, vel, acc)
    return sigma, hold, rot


def legs_control_and_hold(model: VehicleModel, legs, times) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`leg_control_and_hold` of many legs, each at its own times, with one
    evaluation of the dynamics (Eq. 15 and the hold wrench) for all of them.

    The planned motions come from :func:`odinc.compiler.plan.batch.legs_motion` (the
    closed-form legs in one pass); they and the dynamics are elementwise in the samples,
    so each leg's values are those of :func:`leg_control_and_hold`, bit for bit, while
    the cost per call is paid once for the batch instead of once per leg.

    Parameters
    ----------
    model : VehicleModel
    legs : sequence of PlannedLeg, length L
    times : sequence of L arrays (N_l,)

    Returns
    -------
    list of L (sigma (6, N_l), sigma_hold (6, N_l), rotation (3, 3, N_l))
    """
    if not legs:
        return []
    sigma, hold, rot, sizes = legs_sigma_hold(model, legs, times)
    out = []
    start = 0
    for n in sizes.tolist():
        cols = slice(start, start + n)
        start += n
        out.append((sigma[:, cols], hold[:, cols], np.ascontiguousarray(rot[:, :, cols])))
    return out


def legs_sigma_hold(model: VehicleModel, legs, times, cache: dict | None = None):
    """σ, σ_hold and R of many legs side by side (:func:`legs_control_and_hold` before it
    splits them per leg): one evaluation of the dynamics on the planned attitudes and
    body velocities and accelerations of every leg (:func:`odinc.compiler.plan.batch.legs_motion`,
    bit for bit PlannedLeg.state's).

    Returns
    -------
    sigma, sigma_hold : (6, N)
    rotation : (3, 3, N)
    sizes : (L,) int
        Leg l's columns start at ``sizes[:l].sum()``.

    ``cache``: see :func:`odinc.compiler.plan.batch.legs_motion`.
    """
    from odinc.compiler.plan.batch import legs_motion

    rot, vel, acc, sizes = legs_motion(legs, [np.atleast_1d(np.asarray(t, dtype=float)) for t in times], cache)
    hold = hold_wrench(model, rot)
    sigma = inverse_dynamics(model, rot, vel, acc)
    start = 0
    for leg, n in zip(legs, sizes.tolist()):
        if leg.settle_rotation is not None:  # not Eq. 15: the target attitude's hold wrench
            sigma[:, start:start + n] = np.repeat(hold_wrench(model, leg.settle_rotation[:, :, None]), n, axis=1)
        start += n
    return sigma, hold, rot, sizes


def mission_control(model: VehicleModel, plan: Plan, t_s: np.ndarray) -> np.ndarray:
    """The concatenated continuous control u(t) of the whole plan (Eq. 15), (6, N).

    At a leg boundary the control of the leg that starts there is used; after the last
    leg the control is that of the last leg's final instant.
    """
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    out = np.empty((6, t.size))
    starts = np.array([leg.t0_s for leg in plan.legs])
    idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(plan.legs) - 1)
    for k in sorted_unique(idx):
        sel = idx == k
        out[:, sel] = leg_control(model, plan.legs[k], t[sel])
    return out


#: Below this restoring moment (N·m) at a settle's start, under its control, nothing turns
#: the vehicle: its start is an equilibrium of its own control.
SETTLE_MOMENT_N_M = 1e-9
#: A settle that turns by at most this (rad: the leg ends' required 0.05°) ends within it
#: unturned: not refused (a random test's pitch of 1e-154° made no moment worth the name).
SETTLE_NEGLIGIBLE_RAD = math.radians(0.05)


def unturned_settles(model: VehicleModel, plan: Plan) -> list[tuple[PlannedLeg, float]]:
    """The ``settle`` legs that change the attitude but whose control cannot start the turn,
    each with the angle it would leave undone (rad).

    A settle's control is the constant hold wrench of its target attitude: at the start, at
    rest, the moment on the vehicle is m_r(R_start) − m_r(R_target), the restoring moments
    (:func:`odinc.model.dynamics.restoring_wrench`) there. Where it is zero (``restoring:
    ignore``, or the centre of buoyancy at the centre of gravity) the start is an
    equilibrium: the vehicle at rest stays there (its attitude never changes while it has no
    rotation and no moment), and the settle's end is never reached by the continuous
    control nor by its Eq. 18 schedule (found by an attack: an all-zero upload file for a
    20° pitch, and no word)."""
    from odinc.model.dynamics import restoring_wrench
    from odinc.model.kinematics import rotation_log

    out = []
    for leg in plan.legs:
        if leg.settle_rotation is None or not leg.flows:
            continue
        both = np.stack([leg.start_rotation, leg.settle_rotation], axis=2)
        moment = restoring_wrench(model, both)[3:]
        angle = float(np.linalg.norm(rotation_log(leg.start_rotation.T @ leg.settle_rotation)))
        if (angle > SETTLE_NEGLIGIBLE_RAD
                and float(np.max(np.abs(moment[:, 0] - moment[:, 1]))) <= SETTLE_MOMENT_N_M):
            out.append((leg, angle))
    return out
