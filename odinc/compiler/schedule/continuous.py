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


#: Restoring stiffness (N·m/rad) at or below which a settle's attitude is no stable
#: equilibrium of its control.
SETTLE_STIFFNESS_N_M_RAD = 1e-9
#: The small rotation (rad) of the central differences that give that stiffness.
_STIFFNESS_STEP_RAD = 1e-4


def unturned_settles(model: VehicleModel, plan: Plan) -> list[tuple[PlannedLeg, float, str]]:
    """The ``settle`` legs that change the attitude (by more than
    :data:`SETTLE_NEGLIGIBLE_RAD`) but whose control cannot bring the vehicle there, each
    with the angle it would leave undone (rad) and why: ``"start"`` or ``"unstable"``.

    A settle's control is the constant hold wrench of its target attitude, under which the
    vehicle at rest feels the moment m_r(R) − m_r(R_target) (the restoring moments,
    :func:`odinc.model.dynamics.restoring_wrench`): the target is an equilibrium, and the
    vehicle swings about it (lightly damped: the paper's pitch phase only approaches it) if
    it is a stable one. ``"start"``: the moment is zero at the start too, so the vehicle at
    rest stays there (``restoring: ignore``, W r_G = B r_B, or from level to upside down;
    found by an attack: an all-zero upload file for a 20° pitch, and no word).
    ``"unstable"``: the restoring stiffness at the target, K = −∂m/∂δ about the body's x and
    y axes (central differences, δ = 1e-4 rad), is not positive definite, so the control
    turns the vehicle away from its attitude (a roll to 150°, whose sine the stable 30°
    shares: a review found it flown to 25.8° and accepted). Not caught: a stable attitude
    whose swing from the start carries the vehicle past 90° of tilt (level to a roll of
    75° ended at 114°, to 89° at 157°: an attack), which only a flight tells; ``simulate``
    shows it, as it shows every Eq. 18 schedule's miss."""
    from odinc.model.dynamics import restoring_wrench
    from odinc.model.kinematics import rotation_exp, rotation_log

    h = _STIFFNESS_STEP_RAD
    out = []
    for leg in plan.legs:
        if leg.settle_rotation is None or not leg.flows:
            continue
        angle = float(np.linalg.norm(rotation_log(leg.start_rotation.T @ leg.settle_rotation)))
        if angle <= SETTLE_NEGLIGIBLE_RAD:
            continue
        target = leg.settle_rotation
        turned = [target @ rotation_exp(sign * h * np.eye(3)[axis])
                  for axis in (0, 1) for sign in (1.0, -1.0)]
        rotations = np.stack([leg.start_rotation, target, *turned], axis=2)
        moment = restoring_wrench(model, rotations)[3:]
        if float(np.max(np.abs(moment[:, 0] - moment[:, 1]))) <= SETTLE_MOMENT_N_M:
            out.append((leg, angle, "start"))
            continue
        stiffness = -np.stack([(moment[:2, 2] - moment[:2, 3]), (moment[:2, 4] - moment[:2, 5])],
                              axis=1) / (2.0 * h)
        if float(np.min(np.linalg.eigvalsh(0.5 * (stiffness + stiffness.T)))) <= SETTLE_STIFFNESS_N_M_RAD:
            out.append((leg, angle, "unstable"))
    return out
