"""The shooting fit's tracking pass: with a leg's end conditions held (to first order),
the leg's remaining freedom in its plateau values moves the flight towards the planned
path at checkpoints along the leg (the held plateaus' middles and ends). Gauss–Newton on
the checkpoint errors in the null space of the end conditions' Jacobian, the Jacobians by
forward differences; the flights of many legs share batches (docs/design/shooting.md,
*Tracking*)."""

from __future__ import annotations

import numpy as np

from odinc._numeric import sorted_unique
from odinc._record import Record, record
from odinc.compiler.planning import Plan
from odinc.compiler.shooting import restricted
from odinc.compiler.shooting_flights import JACOBIAN_MAX_STEP_S, ShootingLeg, end_residual
from odinc.compiler.shooting_layout import PlateauLayout, ramp_knots
from odinc.model.dynamics import VehicleModel
from odinc.model.kinematics import quaternion_to_rotation, rotation_from_euler, rotation_logs
from odinc.sim.controls import PerRunPiecewiseLinearControl, PiecewiseLinearControl

#: Tracking steps per leg at most (each flies 6 P + 1 runs for its Jacobians and
#: len(BACKTRACK) for its line search).
TRACKING_STEPS = 2
#: A leg whose checkpoints are all within this of the planned path (m) is left as it is.
TRACKING_ENOUGH_M = 0.01
#: A leg whose planned path is shorter than this (m) turns on the spot and is left as it is.
MIN_PATH_M = 0.05
#: Fractions of a tracking step tried (in one batch) when the whole step does not lower the
#: tracking cost; the best that lowers it is taken.
BACKTRACK = (0.5, 0.25, 0.125)
#: Metres of path deviation that one radian of attitude error weighs as much as.
ATTITUDE_WEIGHT_M = 1.0
#: Tikhonov weight of a tracking step, relative to the largest singular value squared.
TRACKING_DAMPING = 1e-6
#: Runs per shared batch at most (see odinc.compiler.shooting_flights.BATCH_RUNS).
BATCH_RUNS = 600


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
    return rotation_logs(rel.reshape(3, 3, c * k)).reshape(3, c, k)


def _distance(path: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance of each point (3, C) to the path's nearest vertex, (C,)."""
    return np.min(np.linalg.norm(path[:, :, None] - points[:, None, :], axis=0), axis=0)


def _tracking_cost(path: np.ndarray, path_rot: np.ndarray, states: np.ndarray) -> float:
    """The norm of the tracking residual of flown states (13, C) at the checkpoints."""
    k, normal = _nearest(path, states[0:3])
    pos = np.einsum("ijc,jc->ic", normal, states[0:3] - path[:, k])
    att = _attitude_errors(path_rot[:, :, k], states[3:7, :, None])[:, :, 0]
    return float(np.linalg.norm(np.concatenate([pos, ATTITUDE_WEIGHT_M * att])))


@record
class _LegPath(Record):
    """One leg's tracking problem: its checkpoints (samples relative to the entry knot, the
    leg end last) and its planned path (3, M) with the plan's rotations there (3, 3, M)."""

    leg: ShootingLeg
    samples_s: np.ndarray
    path: np.ndarray
    path_rot: np.ndarray


def _fly(model: VehicleModel, layout: PlateauLayout, values: np.ndarray, jobs,
         rtol: float) -> list:
    """Fly every ``(leg_path, columns)`` job (each column a set of the leg's plateau values
    (6, P_i), its entry from ``values``), consecutive jobs sharing batches of at most
    :data:`BATCH_RUNS` runs: one (13, S_i, K_i) array of states at the leg's samples each."""
    out: list = []
    group: list = []
    for job in jobs:
        if group and sum(len(c) for _, c in group) + len(job[1]) > BATCH_RUNS:
            out += _fly_group(model, layout, values, group, rtol)
            group = []
        group.append(job)
    if group:
        out += _fly_group(model, layout, values, group, rtol)
    return out


def _fly_group(model, layout, values, jobs, rtol) -> list:
    from odinc.sim.kernel import simulate, simulate_batch_controls

    if len(jobs) == 1 and len(jobs[0][1]) == 1:
        # One run: the single-run integrator (plain floats) costs a fraction of a batch.
        (lp, (v,)), = jobs
        leg = lp.leg
        entry = values[:, leg.entry] if leg.entry >= 0 else np.zeros(6)
        p = leg.plateaus
        t, w = ramp_knots(layout.start_s[p], layout.end_s[p], v, entry, leg.t0_s)
        run = simulate(model, PiecewiseLinearControl(t, w), float(lp.samples_s[-1]),
                       leg.start_position_m, leg.start_attitude_rad, lp.samples_s, rtol=rtol,
                       atol=rtol, max_step_s=JACOBIAN_MAX_STEP_S)
        return [np.concatenate([run.position_m, run.quaternion, run.velocity])[:, :, None]]

    knots, starts_p, starts_a = [], [], []
    for lp, columns in jobs:
        leg = lp.leg
        entry = values[:, leg.entry] if leg.entry >= 0 else np.zeros(6)
        p = leg.plateaus
        for v in columns:
            knots.append(ramp_knots(layout.start_s[p], layout.end_s[p], v, entry, leg.t0_s))
            starts_p.append(leg.start_position_m)
            starts_a.append(leg.start_attitude_rad)
    samples = sorted_unique(np.concatenate([lp.samples_s for lp, _ in jobs]))
    states, _, _ = simulate_batch_controls(
        model, PerRunPiecewiseLinearControl.from_knots(knots), float(samples[-1]),
        np.array(starts_p).T, np.array(starts_a).T, samples, rtol=rtol, atol=rtol,
        max_step_s=JACOBIAN_MAX_STEP_S)
    out, k = [], 0
    for lp, columns in jobs:
        rows = np.searchsorted(samples, lp.samples_s)
        out.append(states[:, rows, k:k + len(columns)])
        k += len(columns)
    return out
@record
class TrackedLeg(Record):
    """A leg's plateau values moved by the tracking pass.

    Attributes
    ----------
    values : (6, P_i)
        The moved plateau values.
    end_jacobian : (12, 6 P_i)
        The forward-difference Jacobian of the leg's end residual in its plateau values
        (plateau-major) at the last linearisation, for the end re-solve to start from.
    end_residual : (12,)
        The leg end's residual at ``values``, from the pass's batch (its tolerance): a
        prediction for the end re-solve.
    batch_runs : int
        Runs flown for the leg in the pass's batches.
    """

    values: np.ndarray
    end_jacobian: np.ndarray
    end_residual: np.ndarray
    batch_runs: int


def _leg_path(plan: Plan, layout: PlateauLayout, leg: ShootingLeg) -> _LegPath | None:
    """The leg's tracking problem, or None for a leg with nothing to track (fewer than two
    plateaus, or a turn on the spot: no path to follow, the leg end holds the attitude)."""
    checkpoints = _checkpoints(layout, leg)
    if checkpoints.size == 0 or leg.plateaus.size < 2:
        return None
    planned = next(lg for lg in plan.legs if lg.index == leg.index)
    t0, t1 = planned.t0_s, planned.t1_s
    path_eta, _, _ = plan.sample(np.linspace(t0, t1, max(2, int((t1 - t0) / 0.01) + 1)))
    path = path_eta[:3]  # (3, M): the leg's planned path; the targets are its nearest points
    if np.sum(np.linalg.norm(np.diff(path, axis=1), axis=0)) < MIN_PATH_M:
        return None
    samples = np.concatenate([checkpoints - leg.t0_s, [leg.t1_s - leg.t0_s]])
    return _LegPath(leg, samples, path, rotation_from_euler(path_eta[3:]))


def _jacobian_columns(x: np.ndarray, perturbation: float) -> list:
    """x (6, P) and its forward-difference perturbations, one per component."""
    columns = [x]
    for c in range(x.size):
        z = x.T.ravel().copy()
        z[c] += perturbation
        columns.append(z.reshape(-1, 6).T)
    return columns


def _step(lp: _LegPath, states: np.ndarray, perturbation: float, projector=None):
    """From the flights of x and its perturbations (13, S, 1 + n): the end Jacobian
    (12, n) at x, and the tracking step (6, P) or None when x is close enough already
    (or the end conditions leave no freedom). ``projector`` (6, 6): the step stays in
    its range (the working thrusters' span, issue #27)."""
    n = states.shape[2] - 1
    path, path_rot = lp.path, lp.path_rot
    k_near, normal = _nearest(path, states[0:3, :-1, 0])
    # Distance to the path, not to a point on the clock: the error's part normal to the
    # path at its nearest point (3, C), and its Jacobian through the same projection;
    # and the attitude error against the plan's attitude there (rad, weighted).
    pos = np.einsum("ijc,jck->ick", normal, states[0:3, :-1, :] - path[:, k_near][:, :, None])
    att = _attitude_errors(path_rot[:, :, k_near], states[3:7, :-1, :])
    track = np.concatenate([pos, ATTITUDE_WEIGHT_M * att], axis=0)  # (6, C, K)
    ends = end_residual(lp.leg, states[:, -1, :])  # (12, K)
    r_t, r_e = track[:, :, 0].ravel(), ends[:, 0]
    j_e = restricted((ends[:, 1:] - ends[:, :1]) / perturbation, projector)
    if np.max(np.linalg.norm(track[:, :, 0], axis=0)) <= TRACKING_ENOUGH_M:
        return j_e, None
    j_t = restricted((track[:, :, 1:] - track[:, :, :1]).reshape(-1, n) / perturbation, projector)
    # Null-space step: the least change that removes the end residual to first order,
    # then, along the directions that keep it, the damped least-squares tracking step.
    _, s, vt = np.linalg.svd(j_e)
    rank = int(np.sum(s > 1e-10 * s[0])) if s.size else 0
    dx_e = -np.linalg.pinv(j_e, rcond=1e-10) @ r_e
    null = vt[rank:].T  # (n, n - rank)
    if null.shape[1] == 0:
        return j_e, None
    a = j_t @ null
    b = -(r_t + j_t @ dx_e)
    sa = np.linalg.svd(a, compute_uv=False)
    lam = TRACKING_DAMPING * (sa[0] ** 2 if sa.size else 1.0)
    z = np.linalg.solve(a.T @ a + lam * np.eye(a.shape[1]), a.T @ b)
    dx = (dx_e + null @ z).reshape(-1, 6).T
    return j_e, (dx if projector is None else projector @ dx)


def track_legs(model: VehicleModel, plan: Plan, layout: PlateauLayout, legs: list,
               values: np.ndarray, perturbation: float, rtol: float,
               projector: np.ndarray | None = None) -> dict:
    """The plateau values (6, P_i) of each of ``legs`` moved towards the planned path along
    the leg, its end conditions held to first order (the caller restores them exactly
    afterwards), every leg's entry from ``values``. The legs' flights share batches.

    Returns
    -------
    dict
        Leg index → :class:`TrackedLeg`, for the legs a step moved.
    """
    active = {}
    legs_by_index = {leg.index: leg for leg in legs}
    for leg in legs:
        lp = _leg_path(plan, layout, leg)
        if lp is not None:
            active[leg.index] = (lp, values[:, leg.plateaus].copy())
    runs = dict.fromkeys(active, 0)
    if sum(x.size + 1 for _, x in active.values()) > BATCH_RUNS:
        # The first Jacobians would take several batches: a round of single flights first
        # finds the legs along the path already, which then need none.
        firsts = _fly(model, layout, values, [(lp, [x]) for lp, x in active.values()], rtol)
        for i, states in zip(list(active), firsts):
            runs[i] += 1
            if np.max(_distance(active[i][0].path, states[0:3, :-1, 0])) <= TRACKING_ENOUGH_M:
                del active[i]
    # Rounds of batches: each flies every active leg's candidate (its values plus the
    # pending step) with the perturbations for its Jacobians. A candidate that lowers the
    # tracking cost is taken, and its Jacobians give the next step; one that does not is
    # backtracked (a batch of the shorter steps) and the leg stops there.
    pending: dict = {}  # leg → (step (6, P), the cost it must beat)
    at: dict = {}  # leg → (values (6, P), end Jacobian there, end residual there)
    for round_ in range(TRACKING_STEPS + 1):
        # The last round only tests the last steps: no Jacobians (the re-solve after the
        # pass starts from those at the values before the step).
        last = round_ == TRACKING_STEPS
        candidates = {i: x + pending[i][0] if i in pending else x
                      for i, (_, x) in active.items()}
        flown = _fly(model, layout, values,
                     [(lp, [candidates[i]] if last else
                       _jacobian_columns(candidates[i], perturbation))
                      for i, (lp, _) in active.items()], rtol)
        retry = {}
        for i, states in zip(list(active), flown):
            lp, x = active[i]
            runs[i] += states.shape[2]
            cost = _tracking_cost(lp.path, lp.path_rot, states[:, :-1, 0])
            if i in pending:
                dx, before = pending.pop(i)
                if not cost < before:
                    retry[i] = (dx, before)
                    continue
                x = x + dx
                active[i] = (lp, x)
            elif np.max(_distance(lp.path, states[0:3, :-1, 0])) <= TRACKING_ENOUGH_M:
                # Along the path already (within TRACKING_ENOUGH_M at every checkpoint): left
                # as it is, since its end was reached and a step would cost a re-solve.
                del active[i]
                continue
            r_e = end_residual(lp.leg, states[:, -1, :1])[:, 0]
            if last:
                at[i] = (x, at[i][1], r_e)
                del active[i]
                continue
            j_e, dx = _step(lp, states, perturbation, projector)
            at[i] = (x, j_e, r_e)
            if dx is None:
                del active[i]
            else:
                pending[i] = (dx, cost)
        # Backtracking: the step is linear; the flight is not.
        trials = _fly(model, layout, values,
                      [(active[i][0], [active[i][1] + a * dx for a in BACKTRACK])
                       for i, (dx, _) in retry.items()], rtol)
        for (i, (dx, before)), states in zip(retry.items(), trials):
            lp, x = active.pop(i)
            runs[i] += states.shape[2]
            after = [_tracking_cost(lp.path, lp.path_rot, states[:, :-1, k])
                     for k in range(states.shape[2])]
            best = int(np.argmin(after))
            if after[best] < before:  # the end Jacobian stays the one at x: close enough
                at[i] = (x + BACKTRACK[best] * dx, at[i][1],
                         end_residual(lp.leg, states[:, -1, best])[:, 0])
    return {i: TrackedLeg(x, j_e, r_e, runs[i]) for i, (x, j_e, r_e) in at.items()
            if not np.array_equal(x, values[:, legs_by_index[i].plateaus])}
