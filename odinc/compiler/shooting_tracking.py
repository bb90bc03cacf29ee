"""The shooting fit's tracking pass: with a leg's end conditions held (to first order),
the leg's remaining freedom in its plateau values moves the flight towards the planned
positions at checkpoints along the leg (the held plateaus' middles and ends, on the plan's
clock mapped through the Eq. 18 schedule). Gauss–Newton on the checkpoint errors in the
null space of the end conditions' Jacobian, the Jacobians by central differences of one
batch per step (docs/design/shooting.md, *Tracking*)."""

from __future__ import annotations

import numpy as np

from odinc.compiler.planning import Plan
from odinc.compiler.shooting_flights import ShootingLeg, end_residual
from odinc.compiler.shooting_layout import PlateauLayout, ramp_knots
from odinc.model.dynamics import VehicleModel
from odinc.model.kinematics import quaternion_to_rotation, rotation_from_euler, rotation_log
from odinc.sim.controls import PerRunPiecewiseLinearControl

#: Tracking steps per leg at most (each flies one batch of 2 x 6 P runs).
TRACKING_STEPS = 2
#: A leg whose checkpoints are all within this of the planned path (m) is left as it is.
TRACKING_ENOUGH_M = 0.01
#: A leg whose planned path is shorter than this (m) turns on the spot and is left as it is.
MIN_PATH_M = 0.05
#: Fractions of a tracking step tried (in one batch); the best that lowers the error is taken.
BACKTRACK = (1.0, 0.5, 0.25, 0.125)
#: Metres of path deviation that one radian of attitude error weighs as much as.
ATTITUDE_WEIGHT_M = 1.0
#: Tikhonov weight of a tracking step, relative to the largest singular value squared.
TRACKING_DAMPING = 1e-6


def _checkpoints(layout: PlateauLayout, leg: ShootingLeg) -> np.ndarray:
    """Schedule times (C,) of the middles of the leg's held plateaus and the ends of all
    but the last (which is the leg end)."""
    p = leg.plateaus
    mids = 0.5 * (layout.start_s[p] + layout.end_s[p])
    return np.sort(np.concatenate([mids, layout.end_s[p][:-1]]))


def _nearest(path: np.ndarray, points: np.ndarray):
    """For each point (3, C): the nearest vertex of the path (3, M) and the projection
    (3, 3, C) onto the plane normal to the path there."""
    d = np.linalg.norm(path[:, :, None] - points[:, None, :], axis=0)  # (M, C)
    k = np.argmin(d, axis=0)
    tangent = path[:, np.minimum(k + 1, path.shape[1] - 1)] - path[:, np.maximum(k - 1, 0)]
    norm = np.linalg.norm(tangent, axis=0)
    tangent = np.where(norm > 0, tangent / np.where(norm > 0, norm, 1.0), 0.0)
    normal = np.eye(3)[:, :, None] - tangent[:, None, :] * tangent[None, :, :]
    return k, normal


def _attitude_errors(planned: np.ndarray, quaternions: np.ndarray) -> np.ndarray:
    """log(R_planᵀ R) (3, C, K) of flown quaternions (4, C, K) against rotations (3, 3, C)."""
    q = quaternions / np.linalg.norm(quaternions, axis=0)
    c, k = q.shape[1], q.shape[2]
    rot = quaternion_to_rotation(q.reshape(4, -1)).reshape(3, 3, c, k)
    rel = np.einsum("jic,jlck->ilck", planned, rot)
    out = np.empty((3, c, k))
    for a in range(c):
        for b in range(k):
            out[:, a, b] = rotation_log(rel[:, :, a, b])
    return out


def _distance(path: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance of each point (3, C) to the path's nearest vertex, (C,)."""
    return np.min(np.linalg.norm(path[:, :, None] - points[:, None, :], axis=0), axis=0)


def _tracking_cost(path: np.ndarray, path_rot: np.ndarray, states: np.ndarray) -> float:
    """The norm of the tracking residual of flown states (13, C) at the checkpoints."""
    k, normal = _nearest(path, states[0:3])
    pos = np.einsum("ijc,jc->ic", normal, states[0:3] - path[:, k])
    att = _attitude_errors(path_rot[:, :, k], states[3:7, :, None])[:, :, 0]
    return float(np.linalg.norm(np.concatenate([pos, ATTITUDE_WEIGHT_M * att])))


def _batch(model: VehicleModel, layout: PlateauLayout, leg: ShootingLeg, values: np.ndarray,
           columns: list[np.ndarray], samples_s: np.ndarray, rtol: float):
    """The leg flown once per set of its plateau values in ``columns`` (each (6, P_i)), in
    one batch: states (13, S, K) at ``samples_s`` (relative to the leg's entry knot)."""
    from odinc.sim.kernel import simulate_batch_controls

    entry = values[:, leg.entry] if leg.entry >= 0 else np.zeros(6)
    p = leg.plateaus
    knots = [ramp_knots(layout.start_s[p], layout.end_s[p], v, entry, leg.t0_s) for v in columns]
    states, _, _ = simulate_batch_controls(
        model, PerRunPiecewiseLinearControl.from_knots(knots), float(samples_s[-1]),
        leg.start_position_m, leg.start_attitude_rad, samples_s, rtol=rtol, atol=rtol)
    return states


def track_leg(model: VehicleModel, plan: Plan, layout: PlateauLayout, leg: ShootingLeg,
              values: np.ndarray, plan_time, perturbation: float, rtol: float) -> np.ndarray:
    """The leg's plateau values (6, P_i) moved towards the plan along the leg, the end
    conditions held to first order (the caller restores them exactly afterwards).

    ``plan_time(t_s)`` maps schedule times to the plan's clock
    (:func:`odinc.sim.compare.plan_clock` of the Eq. 18 schedule).
    """
    p = leg.plateaus
    x = values[:, p].copy()
    checkpoints = _checkpoints(layout, leg)
    if checkpoints.size == 0 or x.shape[1] < 2:
        return x
    legs = [lg for lg in plan.legs if lg.index == leg.index]
    t0, t1 = legs[0].t0_s, legs[0].t1_s
    path_eta, _, _ = plan.sample(np.linspace(t0, t1, max(2, int((t1 - t0) / 0.01) + 1)))
    path = path_eta[:3]  # (3, M): the leg's planned path; the targets are its nearest points
    if np.sum(np.linalg.norm(np.diff(path, axis=1), axis=0)) < MIN_PATH_M:
        return x  # a turn on the spot: no path to follow (the leg end holds the attitude)
    path_rot = rotation_from_euler(path_eta[3:])  # (3, 3, M)
    samples = np.concatenate([checkpoints - leg.t0_s, [leg.t1_s - leg.t0_s]])
    first = _batch(model, layout, leg, values, [x], samples, rtol)
    if np.max(_distance(path, first[0:3, :-1, 0])) <= TRACKING_ENOUGH_M:
        return x  # already along the path: the flights for a step are not worth it
    n = x.size
    for _ in range(TRACKING_STEPS):
        columns = [x]
        for c in range(n):
            for sign in (1.0, -1.0):
                z = x.T.ravel().copy()
                z[c] += sign * perturbation
                columns.append(z.reshape(-1, 6).T)
        states = _batch(model, layout, leg, values, columns, samples, rtol)
        flown = states[0:3, :-1, 0]  # (3, C)
        k_near, normal = _nearest(path, flown)
        # Distance to the path, not to a point on the clock: the error's part normal to the
        # path at its nearest point (3, C), and its Jacobian through the same projection;
        # and the attitude error against the plan's attitude there (rad, weighted).
        pos = np.einsum("ijc,jck->ick", normal, states[0:3, :-1, :] - path[:, k_near][:, :, None])
        att = _attitude_errors(path_rot[:, :, k_near], states[3:7, :-1, :])
        track = np.concatenate([pos, ATTITUDE_WEIGHT_M * att], axis=0)  # (6, C, K)
        ends = end_residual(leg, states[:, -1, :])  # (12, K)
        r_t, r_e = track[:, :, 0].ravel(), ends[:, 0]
        if np.max(np.linalg.norm(track[:, :, 0], axis=0)) <= TRACKING_ENOUGH_M:
            break
        j_t = (track[:, :, 1::2] - track[:, :, 2::2]).reshape(-1, n) / (2.0 * perturbation)
        j_e = (ends[:, 1::2] - ends[:, 2::2]) / (2.0 * perturbation)
        # Null-space step: the least change that removes the end residual to first order,
        # then, along the directions that keep it, the damped least-squares tracking step.
        _, s, vt = np.linalg.svd(j_e)
        rank = int(np.sum(s > 1e-10 * s[0])) if s.size else 0
        dx_e = -np.linalg.pinv(j_e, rcond=1e-10) @ r_e
        null = vt[rank:].T  # (n, n - rank)
        if null.shape[1] == 0:
            break
        a = j_t @ null
        b = -(r_t + j_t @ dx_e)
        sa = np.linalg.svd(a, compute_uv=False)
        lam = TRACKING_DAMPING * (sa[0] ** 2 if sa.size else 1.0)
        z = np.linalg.solve(a.T @ a + lam * np.eye(a.shape[1]), a.T @ b)
        dx = (dx_e + null @ z).reshape(-1, 6).T
        before = _tracking_cost(path, path_rot, states[:, :-1, 0])
        # Backtracking: the step is linear; the flight is not. The trials fly as one batch.
        steps = [x + alpha * dx for alpha in BACKTRACK]
        trial = _batch(model, layout, leg, values, steps, samples, rtol)
        after = np.array([_tracking_cost(path, path_rot, trial[:, :-1, k]) for k in range(len(steps))])
        best = int(np.argmin(after))
        if not after[best] < before:
            break
        x = steps[best]
    return x
