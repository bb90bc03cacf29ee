"""The shooting fit's tracking pass: with a leg's end conditions held (to first order),
the leg's remaining freedom in its plateau values moves the flight towards the planned
path at checkpoints along the leg (the held plateaus' middles and ends). Gauss–Newton on
the checkpoint errors in the null space of the end conditions' Jacobian, the Jacobians from
the variational equations along each candidate's flight (one flight a leg and round:
:mod:`odinc.compiler.shooting.sensitivity`), the step's damping chosen on the linear model
of the checkpoint errors; the trust region's shorter steps of many legs share batches
(docs/design/shooting.md, *Tracking*)."""

from __future__ import annotations

import numpy as np

from odinc._numeric import sorted_unique
from odinc._record import Record, record
from odinc.compiler.plan.flows import Plan
from odinc.compiler.shooting.flights import (
    JACOBIAN_MAX_STEP_S,
    ShootingLeg,
    end_residual,
    fitted_columns,
    fitted_step,
)
from odinc.compiler.shooting.layout import PlateauLayout, knot_owners, ramp_knots
from odinc.integrate.controls import PerRunPiecewiseLinearControl, PiecewiseLinearControl
from odinc.integrate.executors import IN_PROCESS, JobPool
from odinc.model.dynamics import VehicleModel
from odinc.model.kinematics import quaternion_to_rotation, rotation_from_euler, rotation_logs

#: Tracking steps per leg at most (each flies one run with its variational equations for
#: its Jacobians, and len(TRUST_DAMPING) for its trust region). The full survey's largest
#: deviation stopped falling after 4 (48.4 mm, with the former forward differences); the tilted quintic twist of tests/paper/test_tracking.py needs
#: 5 to come within half its former 4.6 cm; 6 leave a step for harder legs.
TRACKING_STEPS = 6
#: A leg whose checkpoints are all within this of the planned path (m) is left as it is.
TRACKING_ENOUGH_M = 0.01
#: The trust region's Levenberg–Marquardt dampings (relative to the largest singular value
#: squared of the reduced Jacobian): each step is shorter than the last and turns towards
#: the cost's steepest descent. The step flown is the one of these and
#: :data:`TRACKING_DAMPING` that the linear model says lowers the cost most; if the flight
#: raises it, the more damped ones are flown in one batch and the best that lowers the cost
#: is taken.
TRUST_DAMPING = (1e-3, 1e-2, 1e-1, 1.0)
#: A leg whose accepted step lowered its tracking cost by less than this fraction stops
#: there, and so does a leg whose next step the linear model says would lower it by less
#: (:func:`_screened`): a heuristic, not a bound on what more steps could gain (the full
#: survey's side transects gained 0.4 mm of their 55 mm, under 1 %, over their last four
#: steps, the legs beside them nothing after the first), since each further step flies its
#: Jacobians again.
TRACKING_STALL = 0.02
#: Vertices of a leg's sampled planned path at most (every 0.01 s up to this many).
PATH_VERTICES = 4000
#: A leg whose planned path is shorter than this (m) turns on the spot and is left as it is.
MIN_PATH_M = 0.05
#: Candidate (vertex, checkpoint) pairs whose attitude :func:`_match` measures at once at most.
MATCH_PAIRS = 1 << 16
#: Metres of path deviation that one radian of attitude error weighs as much as.
ATTITUDE_WEIGHT_M = 0.3
#: Singular values of the reduced tracking Jacobian at most this fraction of the tracking
#: Jacobian's (Frobenius) norm are null directions the checkpoints cannot see (:func:`_step`).
NULL_RCOND = 1e-9
#: Tikhonov weight of a tracking step, relative to the largest singular value squared.
TRACKING_DAMPING = 1e-6
#: Runs per shared batch at most, and Jacobian columns per job of the linearised flights
#: (see odinc.compiler.shooting.flights.BATCH_RUNS).
BATCH_RUNS = 600
#: The power p of the tracking cost's norm over the checkpoints. The limit
#: (discretise.max_path_deviation_m) is on the largest error, not on their sum of squares:
#: p = 4 weighs the largest more (each Gauss–Newton step is least squares on the errors
#: weighted by |e_c|^((p-2)/2) at the linearisation point, iteratively reweighted). On the
#: full survey (these checkpoints, 8 steps) its largest leg deviation was 50.2 mm with
#: p = 2, 50.9 mm with p = 3 and 48.2 mm with p = 4; p = 8 needed more steps to gain
#: anything (50.4 mm in 12 steps).
TRACKING_NORM = 4.0


def _checkpoints(layout: PlateauLayout, leg: ShootingLeg) -> np.ndarray:
    """Schedule times (C,) of the middles and ends of the leg's pieces from its entry ramp
    on (entry ramp, plateau, ramp, ..., plateau), but for the last plateau's end (the leg
    end, which the end conditions hold). The entry ramp and the first plateau, where the
    predecessor's last plateau still pushes, are where a leg strays furthest (a transect
    after a braking transit: docs/design/shooting.md, *Tracking*)."""
    p = leg.plateaus
    a, b = layout.start_s[p], layout.end_s[p]
    bounds = np.sort(np.concatenate([[a[0] - layout.ramp_s], a, b]))  # (2 P + 1,)
    return np.sort(np.concatenate([0.5 * (bounds[:-1] + bounds[1:]), bounds[1:-1]]))


def _match(lp: _LegPath, states: np.ndarray) -> np.ndarray:
    """The matched path vertex (C,) of flown states (13, C): the one nearest in position and
    attitude together, |p − P_k|² + (w θ_k)², θ_k the angle of R_kᵀ R (w =
    :data:`ATTITUDE_WEIGHT_M`). Matching on the pose, not on the position alone, keeps the
    target where the attitude changes along a slow or short stretch of path (a turn while
    the translation beside it starts), where the position's nearest point slides freely."""
    q = states[3:7] / np.linalg.norm(states[3:7], axis=0)
    rot = quaternion_to_rotation(q)  # (3, 3, C)
    d2 = np.sum((lp.path[:, :, None] - states[0:3, None, :]) ** 2, axis=0)  # (M, C)

    def cost(m: np.ndarray, c: np.ndarray) -> np.ndarray:
        cos = 0.5 * (np.einsum("ijn,ijn->n", lp.path_rot[:, :, m], rot[:, :, c]) - 1.0)
        return d2[m, c] + (ATTITUDE_WEIGHT_M * np.arccos(np.clip(cos, -1.0, 1.0))) ** 2

    # The attitude term is never negative, so only the vertices no further in position
    # than the position-nearest vertex's whole cost can match: the attitude is measured
    # at those alone (most of a long leg's vertices are far; a turn on the spot keeps all).
    columns = np.arange(d2.shape[1])
    near = d2 <= cost(np.argmin(d2, axis=0), columns)
    full = np.full(d2.shape, np.inf)
    # In blocks of consecutive checkpoints of at most MATCH_PAIRS candidate pairs (or one
    # checkpoint): a hold's path is one point, so all of its vertices are candidates of every
    # checkpoint (4000 x 259 pairs of rotations, some 300 MB at once, for a 20 min hold).
    blocks, pairs = [0], 0
    for column, count in enumerate(np.sum(near, axis=0).tolist()):
        if pairs and pairs + count > MATCH_PAIRS:
            blocks.append(column)
            pairs = 0
        pairs += count
    for a, b in zip(blocks, blocks[1:] + [near.shape[1]]):
        m, c = np.nonzero(near[:, a:b])
        full[m, c + a] = cost(m, c + a)
    return np.argmin(full, axis=0)


def _residuals(lp: _LegPath, k: np.ndarray, states: np.ndarray) -> np.ndarray:
    """Pose errors (6, C, K) of flown states (13, C, K) against the path vertices k (C,):
    position minus the vertex's (m), and w log(R_kᵀ R) (rad weighted to m)."""
    pos = states[0:3] - lp.path[:, k][:, :, None]
    att = _attitude_errors(lp.path_rot[:, :, k], states[3:7])
    return np.concatenate([pos, ATTITUDE_WEIGHT_M * att], axis=0)


def _projectors(lp: _LegPath, k: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(6, 6, C): the projections onto the normal space of the weighted pose curve
    (P(τ), w θ(τ)) at the vertices k: the first-order effect of the target sliding along the
    path (variable projection: the error's part that moving the matched time cannot
    remove; its Jacobian in the plateau values is the projected Jacobian of the error to a
    fixed target). Where the error r (6, C) points off the path's start backwards or past
    its end, the target cannot slide that way: the whole error counts there (the vehicle
    overshooting the previous leg's motion behind the start is a deviation too)."""
    g = lp.tangent[:, k]  # (6, C)
    norm2 = np.sum(g * g, axis=0)
    unit = np.where(norm2 > 0, g / np.sqrt(np.where(norm2 > 0, norm2, 1.0)), 0.0)
    along = np.sum(unit * r, axis=0)
    last = lp.path.shape[1] - 1
    stuck = ((k == 0) & (along < 0)) | ((k == last) & (along > 0))
    unit = np.where(stuck, 0.0, unit)
    return np.eye(6)[:, :, None] - unit[:, None, :] * unit[None, :, :]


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


def _tracking_cost(lp: _LegPath, states: np.ndarray, k: np.ndarray | None = None) -> float:
    """The tracking pass's cost of flown states (13, C): the :data:`TRACKING_NORM` norm over
    the checkpoints of their projected pose errors at the matched vertices k (C,;
    :func:`_match`'s, computed here if not given), (Σ_c |e_c|^p)^(1/p)."""
    k = _match(lp, states) if k is None else k
    r = _residuals(lp, k, states[:, :, None])[:, :, 0]
    e = np.linalg.norm(np.einsum("ijc,jc->ic", _projectors(lp, k, r), r), axis=0)
    return float(np.sum(e ** TRACKING_NORM) ** (1.0 / TRACKING_NORM))


@record
class _LegPath(Record):
    """One leg's tracking problem: its checkpoints (samples relative to the entry knot, the
    leg end last) and its planned path (3, M) with the plan's rotations there (3, 3, M)
    and the weighted pose curve's tangent (6, M): dP/dτ and w ω (ω the plan's body rate)."""

    leg: ShootingLeg
    samples_s: np.ndarray
    path: np.ndarray
    path_rot: np.ndarray
    tangent: np.ndarray


def _fly(model: VehicleModel, layout: PlateauLayout, values: np.ndarray, jobs,
         rtol: float, pool: JobPool = IN_PROCESS) -> list:
    """Fly every ``(leg_path, columns)`` job (each column a set of the leg's plateau values
    (6, P_i), its entry from ``values``), consecutive jobs sharing batches of at most
    :data:`BATCH_RUNS` runs: one (13, S_i, K_i) array of states at the leg's samples each.
    The batches are the same whatever ``pool`` flies them (so are the bits)."""
    groups: list[list] = []
    size = 0
    for job in jobs:
        if groups and size + len(job[1]) > BATCH_RUNS:
            groups.append([])
            size = 0
        if not groups:
            groups.append([])
        groups[-1].append(job)
        size += len(job[1])
    # Only what a flight needs goes out (a leg's planned path is for the caller's errors).
    flown = pool.map(_fly_group_job, [(model, layout, values, [(_Flown(lp.leg, lp.samples_s), c)
                                                               for lp, c in g], rtol)
                                      for g in groups])
    return [states for group in flown for states in group]


def _fly_linearised(model: VehicleModel, layout: PlateauLayout, values: np.ndarray, jobs,
                    rtol: float, pool: JobPool = IN_PROCESS) -> list:
    """Fly every ``(leg_path, x)`` job once (x the leg's plateau values (6, P_i), its entry
    from ``values``) and give, beside its states at the leg's samples, their first-order
    change for a change δ_c of each component c of x, from the variational equations along
    the flight (:mod:`odinc.compiler.shooting.sensitivity`; δ_c its
    :func:`~odinc.compiler.shooting.sensitivity.linear_steps`): one triple each, the states
    (13, S_i, 1 + 6 P_i), laid out as forward-difference flights of x would be (x, then
    x + δ_c e_c for each component, plateau-major), δ (6 P_i,), and the Jacobian of the
    leg's end residual in its entry and plateau values (12, 6 + 6 P_i; central differences
    along the same flight's first-order changes, as the solves' Jacobians). The jobs are grouped as
    those flights were (at most :data:`BATCH_RUNS` columns a job), whatever ``pool`` runs
    them."""
    groups: list[list] = []
    size = 0
    for lp, x in jobs:
        if groups and size + x.size + 1 > BATCH_RUNS:
            groups.append([])
            size = 0
        if not groups:
            groups.append([])
        groups[-1].append((_Flown(lp.leg, lp.samples_s), x))
        size += x.size + 1
    flown = pool.map(_linearised_group_job, [(model, layout, values, g, rtol) for g in groups])
    return [states for group in flown for states in group]


def _linearised_group_job(job) -> list:
    """:func:`_linearised_group` of one job tuple (a module-level function: pickled)."""
    return _linearised_group(*job)


def _knots(layout: PlateauLayout, values: np.ndarray, leg: ShootingLeg, x: np.ndarray):
    """The leg's knots (times from its entry knot, values (6, K)) with its plateaus at x
    (6, P_i) and its entry from ``values`` (zero for the first leg)."""
    entry = values[:, leg.entry] if leg.entry >= 0 else np.zeros(6)
    p = leg.plateaus
    return ramp_knots(layout.start_s[p], layout.end_s[p], x, entry, leg.t0_s)


def _linearised_group(model, layout, values, jobs, rtol) -> list:
    from odinc.compiler.shooting.sensitivity import (
        flown_sensitivities,
        linear_steps,
        residual_jacobian,
    )

    out = []
    for lp, x in jobs:
        leg = lp.leg
        p = leg.plateaus
        t, w = _knots(layout, values, leg, x)
        states, derivatives = flown_sensitivities(
            model, t, w, knot_owners(layout, leg), 1 + p.size, leg.start_position_m,
            leg.start_attitude_rad, lp.samples_s, rtol, JACOBIAN_MAX_STEP_S,
            planned_rates_1_s=leg.planned_rates_1_s)
        # The entry's columns (the first six) only for the end Jacobian the re-solve after
        # the pass starts from: the pass moves the entries too.
        end = residual_jacobian(lambda y, leg=leg: end_residual(leg, y), states[:, -1],
                                derivatives[:, -1])
        derivatives = derivatives[:, :, 6:]
        delta = linear_steps(derivatives)
        out.append((np.concatenate([states[:, :, None], states[:, :, None] + delta * derivatives],
                                   axis=2), delta, end))
    return out


@record
class _Flown(Record):
    """What :func:`_fly_group` reads of a :class:`_LegPath`: the leg and its samples."""

    leg: ShootingLeg
    samples_s: np.ndarray


def _fly_group_job(job) -> list:
    """:func:`_fly_group` of one job tuple (a module-level function: pickled)."""
    return _fly_group(*job)


def _fly_group(model, layout, values, jobs, rtol) -> list:
    from odinc.integrate.kernel import simulate, simulate_batch_controls

    if all(len(columns) == 1 for _, columns in jobs):
        # One run a leg: the single-run integrator (plain floats) flies each leg for about
        # half of what a batch of them costs, whose steps end at every leg's knots.
        out = []
        for lp, (v,) in jobs:
            leg = lp.leg
            t, w = _knots(layout, values, leg, v)
            run = simulate(model, PiecewiseLinearControl(t, w), float(lp.samples_s[-1]),
                           leg.start_position_m, leg.start_attitude_rad, lp.samples_s,
                           rtol=rtol, atol=rtol, max_step_s=JACOBIAN_MAX_STEP_S)
            out.append(np.concatenate([run.position_m, run.quaternion, run.velocity])[:, :, None])
        return out

    knots, starts_p, starts_a = [], [], []
    for lp, columns in jobs:
        leg = lp.leg
        for v in columns:
            knots.append(_knots(layout, values, leg, v))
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
    end_jacobian : (12, 6 + 6 P_i)
        The Jacobian of the leg's end residual in its entry and plateau values
        (plateau-major) at the last linearisation (its flight's variational equations), for
        the end re-solve to start from: its entry's columns predict the effect of the
        entry the pass moved (the predecessor's last plateau; up to 2.6 N on the full
        survey), with a tenth of the error of the first solve's (a median 0.034 mm
        against 0.34 mm).
    end_residual : (12,)
        The leg end's residual at ``values``, from the pass's flight (its tolerance): a
        prediction for the end re-solve.
    batch_runs : int
        Runs flown for the leg in the pass's batches.
    """

    values: np.ndarray
    end_jacobian: np.ndarray
    end_residual: np.ndarray
    batch_runs: int


def _leg_path(plan: Plan, layout: PlateauLayout, leg: ShootingLeg,
              min_path_m: float = MIN_PATH_M) -> _LegPath | None:
    """The leg's tracking problem, or None for a leg with nothing to track (fewer than two
    plateaus, or, with the default ``min_path_m``, a turn on the spot or a hold: no path to
    follow, the leg end holds the pose; their deviation from the point is measured all the
    same, leg_deviations, and the repair pass tracks them when it is over the limit)."""
    checkpoints = _checkpoints(layout, leg)
    if checkpoints.size == 0 or leg.plateaus.size < 2:
        return None
    planned = next(lg for lg in plan.legs if lg.index == leg.index)
    t0, t1 = planned.t0_s, planned.t1_s
    path, path_rot, tangent = leg_path(plan, t0, t1)
    if np.sum(np.linalg.norm(np.diff(path, axis=1), axis=0)) < min_path_m:
        return None
    samples = np.concatenate([checkpoints - leg.t0_s, [leg.t1_s - leg.t0_s]])
    return _LegPath(leg, samples, path, path_rot, tangent)


def leg_path(plan: Plan, t0_s: float, t1_s: float):
    """The planned path of plan times [t0_s, t1_s]: positions (3, M), rotations (3, 3, M) and
    the weighted pose curve's tangent (6, M), every 0.01 s (at most :data:`PATH_VERTICES`)."""
    n = min(PATH_VERTICES, max(2, int((t1_s - t0_s) / 0.01) + 1))
    tau = np.linspace(t0_s, t1_s, n)
    eta, _, _ = plan.sample(tau)
    path, rot = eta[:3], rotation_from_euler(eta[3:])
    d_tau = tau[1] - tau[0]
    omega = rotation_logs(np.einsum("jim,jkm->ikm", rot[:, :, :-1], rot[:, :, 1:])) / d_tau
    omega = np.concatenate([omega, omega[:, -1:]], axis=1)
    velocity = np.gradient(path, tau, axis=1)
    return path, rot, np.concatenate([velocity, ATTITUDE_WEIGHT_M * omega], axis=0)


class _Steps:
    """One linearisation's tracking steps (:func:`_step`): ``step(damping)`` (6, P) for a
    damping relative to the largest singular value squared, and ``predicted(damping)``, the
    tracking cost the linear model gives the step: the projected errors at the same matched
    vertices, e_c + J_c δx, in the :data:`TRACKING_NORM` norm (not reweighted)."""

    __slots__ = ("_errors", "_jacobian", "step")

    def __init__(self, step, errors: np.ndarray, jacobian: np.ndarray) -> None:
        self.step, self._errors, self._jacobian = step, errors, jacobian

    def predicted(self, damping: float) -> float:
        e = self._errors + self._jacobian @ self.step(damping).T.ravel()
        return float(np.sum(np.linalg.norm(e.reshape(6, -1), axis=0) ** TRACKING_NORM)
                     ** (1.0 / TRACKING_NORM))


def _step(lp: _LegPath, states: np.ndarray, perturbation: np.ndarray, k: np.ndarray,
          projector=None, enough_m: float = TRACKING_ENOUGH_M) -> _Steps | None:
    """From the states of x and of its perturbations by ``perturbation`` (n,) in each
    component (13, S, 1 + n; :func:`_fly_linearised`'s first-order ones): the tracking
    steps as a function of the trust region's damping (:class:`_Steps`), or None when x is
    close enough already (or the end conditions leave no freedom). ``projector`` (6, 6):
    the step stays in its range (the working thrusters' span, issue #27); ``k`` (C,): the
    matched vertices of x's states (:func:`_match`)."""
    n = states.shape[2] - 1
    # The pose error at the matched vertices, projected on the pose curve's normal space
    # there (the target slides along the path to first order), and its Jacobian through the
    # same projection: the moving target is in the Jacobian.
    errors = _residuals(lp, k, states[:, :-1, :])
    proj = _projectors(lp, k, errors[:, :, 0])
    track = np.einsum("ijc,jck->ick", proj, errors)  # (6, C, K)
    ends = end_residual(lp.leg, states[:, -1, :])  # (12, K)
    r_e = ends[:, 0]
    j_e = fitted_columns(lp.leg, (ends[:, 1:] - ends[:, :1]) / perturbation, projector)
    if np.max(np.linalg.norm(track[:, :, 0], axis=0)) <= enough_m:
        return None
    # The linear model of the projected errors themselves (6 C,) and (6 C, n), row-major
    # in (component, checkpoint) as the reweighted ones below: what predicts a step's cost.
    model_errors = track[:, :, 0].ravel()
    model_jacobian = fitted_columns(
        lp.leg, (track[:, :, 1:] - track[:, :, :1]).reshape(-1, n) / perturbation, projector)
    # Iteratively reweighted: each checkpoint's rows by (|e_c| / max |e|)^((p-2)/2), so that
    # the least-squares step is the Gauss–Newton step of Σ |e_c|^p (TRACKING_NORM).
    e = np.linalg.norm(track[:, :, 0], axis=0)
    track = track * ((e / np.max(e)) ** ((TRACKING_NORM - 2.0) / 2.0))[None, :, None]
    r_t = track[:, :, 0].ravel()
    j_t = fitted_columns(
        lp.leg, (track[:, :, 1:] - track[:, :, :1]).reshape(-1, n) / perturbation, projector)
    # Null-space step: the least change that removes the end residual to first order,
    # then, along the directions that keep it, the damped least-squares tracking step.
    _, s, vt = np.linalg.svd(j_e)
    rank = int(np.sum(s > 1e-10 * s[0])) if s.size else 0
    dx_e = -np.linalg.pinv(j_e, rcond=1e-10) @ r_e
    null = vt[rank:].T  # (n, n - rank)
    if null.shape[1] == 0:
        return None
    a = j_t @ null
    b = -(r_t + j_t @ dx_e)
    u, sa, wt = np.linalg.svd(a, full_matrices=False)
    # Null directions the checkpoints cannot see (with failed thrusters, those the projector
    # takes out of every plateau: J_t (I ⊗ Π) is blind to them) have singular values of
    # rounding's size: no step along them (a step of them is noise, found by a review), and
    # no step at all when they are all there is.
    keep = sa > NULL_RCOND * np.linalg.norm(j_t)
    if not keep.any():
        return None
    u, sa, wt = u[:, keep], sa[keep], wt[keep]
    top = sa[0] ** 2
    ub = u.T @ b

    def step(damping: float) -> np.ndarray:
        z = wt.T @ (sa * ub / (sa * sa + damping * top))
        dx = (dx_e + null @ z).reshape(-1, 6).T
        return fitted_step(lp.leg, dx, projector)

    return _Steps(step, model_errors, model_jacobian)


def _screened(steps: _Steps, cost: float) -> float | None:
    """The damping whose step the linear model says lowers the tracking cost most (of
    :data:`TRACKING_DAMPING` and :data:`TRUST_DAMPING`), or None when even that one would
    gain under :data:`TRACKING_STALL` of ``cost``: such a step is not flown. Near a leg's
    best the model is close (the full survey's transects: 55.23 mm predicted 96.32 and flew
    94.90 undamped, their transits 15.74 and 15.73), and flying the step would cost a flight
    with its variational equations and the trust region's batch to find what it said."""
    dampings = (TRACKING_DAMPING, *TRUST_DAMPING)
    predicted = [steps.predicted(d) for d in dampings]
    best = int(np.argmin(predicted))
    return None if predicted[best] > (1.0 - TRACKING_STALL) * cost else dampings[best]


def track_legs(model: VehicleModel, plan: Plan, layout: PlateauLayout, legs: list,
               values: np.ndarray, rtol: float,
               projector: np.ndarray | None = None, pool: JobPool = IN_PROCESS,
               min_path_m: float = MIN_PATH_M, enough_m: float = TRACKING_ENOUGH_M) -> dict:
    """The plateau values (6, P_i) of each of ``legs`` moved towards the planned path along
    the leg, its end conditions held to first order (the caller restores them exactly
    afterwards), every leg's entry from ``values``. The legs' flights share batches,
    flown in ``pool``. Legs whose planned path is shorter than ``min_path_m`` (m) are left
    alone (turns on the spot, holds, settles: :data:`MIN_PATH_M`; 0 tracks them too), and so
    are legs within ``enough_m`` (m) of the path at every checkpoint (:data:`TRACKING_ENOUGH_M`).

    Returns
    -------
    dict
        Leg index → :class:`TrackedLeg`, for the legs a step moved.
    """
    active = {}
    legs_by_index = {leg.index: leg for leg in legs}
    for leg in legs:
        lp = _leg_path(plan, layout, leg, min_path_m)
        if lp is not None:
            active[leg.index] = (lp, values[:, leg.plateaus].copy())
    runs = dict.fromkeys(active, 0)
    sizes = [x.size + 1 for _, x in active.values()]
    if sum(sizes) > BATCH_RUNS or max(sizes, default=0) > BATCH_RUNS // 4:
        # Many legs, or a long one (sizes in forward-difference runs, as when they were
        # batches): a round of plain flights, half the cost of flights with their
        # variational equations, first finds the legs along the path already, which then
        # need none (the same legs the first round would drop).
        firsts = _fly(model, layout, values, [(lp, [x]) for lp, x in active.values()], rtol, pool)
        for i, states in zip(list(active), firsts):
            runs[i] += 1
            if np.max(_distance(active[i][0].path, states[0:3, :-1, 0])) <= enough_m:
                del active[i]
    # Rounds: each flies every active leg's candidate (its values plus the pending step, the
    # damping the linear model prefers) with its variational equations for its Jacobians. A
    # candidate that lowers the tracking cost is taken, and its Jacobians give the next
    # step; one that does not is backtracked (a batch of the more damped steps) and the leg
    # stops there. A leg whose best step the model says gains under TRACKING_STALL stops
    # without flying it.
    pending: dict = {}  # leg → (step (6, P), the cost it must beat, the step's damping function)
    at: dict = {}  # leg → (values (6, P), end Jacobian there, end residual there)
    for round_ in range(TRACKING_STEPS + 1):
        # The last round only tests the last steps: no Jacobians (the re-solve after the
        # pass starts from those at the values before the step).
        last = round_ == TRACKING_STEPS
        candidates = {i: x + pending[i][0] if i in pending else x
                      for i, (_, x) in active.items()}
        jobs = [(lp, candidates[i]) for i, (lp, _) in active.items()]
        if last:
            flown = [(states, None, None) for states in
                     _fly(model, layout, values, [(lp, [x]) for lp, x in jobs], rtol, pool)]
        else:
            flown = _fly_linearised(model, layout, values, jobs, rtol, pool)
        retry = {}
        for i, (states, delta, end_jacobian) in zip(list(active), flown):
            lp, x = active[i]
            runs[i] += 1
            matched = _match(lp, states[:, :-1, 0])  # for the cost and the step alike
            cost = _tracking_cost(lp, states[:, :-1, 0], matched)
            stalled = False
            if i in pending:
                dx, before, steps, damping = pending.pop(i)
                if not cost < before:
                    retry[i] = (steps, before, damping)
                    continue
                x = x + dx
                active[i] = (lp, x)
                stalled = cost > (1.0 - TRACKING_STALL) * before
            elif np.max(_distance(lp.path, states[0:3, :-1, 0])) <= enough_m:
                # Along the path already (within enough_m at every checkpoint): left
                # as it is, since its end was reached and a step would cost a re-solve.
                del active[i]
                continue
            r_e = end_residual(lp.leg, states[:, -1, :1])[:, 0]
            if last:
                at[i] = (x, at[i][1], r_e)
                del active[i]
                continue
            assert delta is not None  # flown with its variational equations (not the last round)
            steps = _step(lp, states, delta, matched, projector, enough_m)
            at[i] = (x, end_jacobian, r_e)
            damping = None if steps is None or stalled else _screened(steps, cost)
            if damping is None:  # stalled: its step gained (or would gain) under TRACKING_STALL
                del active[i]
            else:
                pending[i] = (steps.step(damping), cost, steps, damping)
        # The trust region: the step is linear, the flight is not. A step that raised the
        # cost is shrunk (more damping), not dropped; the best shrunk step that lowers the
        # cost is taken and the leg goes on from there with a fresh Jacobian.
        shrunk = {i: [active[i][1] + steps.step(d) for d in TRUST_DAMPING if d > damping]
                  for i, (steps, _, damping) in retry.items()}
        for i in [i for i, columns in shrunk.items() if not columns]:
            del active[i], shrunk[i], retry[i]  # the most damped step failed: nothing shorter
        trials = _fly(model, layout, values, [(active[i][0], shrunk[i]) for i in retry], rtol, pool)
        for (i, (_, before, _)), states in zip(retry.items(), trials):
            lp, x = active[i]
            runs[i] += states.shape[2]
            after = [_tracking_cost(lp, states[:, :-1, k]) for k in range(states.shape[2])]
            best = int(np.argmin(after))
            gained = after[best] <= (1.0 - TRACKING_STALL) * before
            if after[best] < before and not last and gained:
                # Taken: the next round linearises there (its Jacobians give the next step);
                # a shrunk step that gained less than TRACKING_STALL ends the leg there.
                active[i] = (lp, shrunk[i][best])
                at[i] = (shrunk[i][best], at[i][1],
                         end_residual(lp.leg, states[:, -1, best])[:, 0])
                continue
            del active[i]
            if after[best] < before:  # the end Jacobian stays the one at x: close enough
                at[i] = (shrunk[i][best], at[i][1],
                         end_residual(lp.leg, states[:, -1, best])[:, 0])
    return {i: TrackedLeg(x, j_e, r_e, runs[i]) for i, (x, j_e, r_e) in at.items()
            if not np.array_equal(x, values[:, legs_by_index[i].plateaus])}
