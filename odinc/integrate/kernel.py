"""Forward simulation of the 6-DOF dynamics (Eqs. 1–3, 10–12): :func:`simulate` for one
run, :func:`simulate_batch` for K runs at once (Monte Carlo, optionally over worker
processes), and their results. The integrator is :mod:`odinc.integrate.dop853`, the right-hand
side :mod:`odinc.integrate.vehicle_rhs`; the design is in docs/design/sim.md.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypedDict

import numpy as np

from odinc._numeric import readonly
from odinc._record import Record, record
from odinc.errors import WorkerError
from odinc.integrate import dop853
from odinc.integrate.controls import (
    Control,
    PerRunPiecewiseLinearControl,
    PiecewiseLinearControl,
    SampledControl,
    YawPD,
)
from odinc.integrate.defaults import DEFAULT_MAX_STEP_S, DEFAULT_MAX_STEPS, DEFAULT_TOLERANCE
from odinc.integrate.dop853 import IntegrationStats
from odinc.integrate.vehicle_rhs import (
    STATE_DIM,
    BatchRightHandSide,
    PerRunRightHandSide,
    SingleRightHandSide,
    quaternion_from_euler,
)
from odinc.model.dynamics import VehicleModel
from odinc.model.kinematics import euler_from_rotation, quaternion_to_rotation

if TYPE_CHECKING:  # (typing's from Python 3.11; mypy checks for 3.10)
    from typing_extensions import Unpack

__all__ = [
    "DEFAULT_MAX_STEP_S",
    "DEFAULT_TOLERANCE",
    "BatchSimResult",
    "Control",
    "IntegrationStats",
    "PiecewiseLinearControl",
    "SampledControl",
    "SimResult",
    "YawPD",
    "simulate",
    "simulate_batch",
    "simulate_batch_controls",
]

_P, _Q, _V = slice(0, 3), slice(3, 7), slice(7, 13)
_REST = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_STILL_WATER = (0.0, 0.0, 0.0)


@record
class _SampledStates(Record):
    """The states of a simulation at its sample times (the fields the results share)."""

    t_s: np.ndarray
    position_m: np.ndarray
    attitude_rad: np.ndarray
    quaternion: np.ndarray
    velocity: np.ndarray
    control: np.ndarray


@record
class SimResult(_SampledStates):
    """One simulated run at the requested sample times.

    Attributes
    ----------
    t_s : (S,)
    position_m : (3, S)
        Earth frame, z down.
    attitude_rad : (3, S)
        Roll, pitch, yaw of the simulated attitude.
    quaternion : (4, S)
        The integrated attitude (unit, scalar first, body → earth).
    velocity : (6, S)
        Body twist (u, v, w, p, q, r).
    control : (6, S)
        σ applied: the open-loop control plus the yaw PD moment, if any.
    stats : IntegrationStats
    """

    stats: IntegrationStats


@record
class BatchSimResult(_SampledStates):
    """K runs integrated together: final states, and the states at sample times.

    Attributes
    ----------
    t_s : (S,)
    position_m, attitude_rad : (3, S, K)
    quaternion : (4, S, K)
    velocity, control : (6, S, K)
        As in :class:`SimResult`, run axis last.
    final_position_m, final_attitude_rad : (3, K)
    final_quaternion : (4, K)
    final_velocity : (6, K)
        The state at ``t_end_s``.
    stats : IntegrationStats
    """

    final_position_m: np.ndarray
    final_attitude_rad: np.ndarray
    final_quaternion: np.ndarray
    final_velocity: np.ndarray
    stats: IntegrationStats


@record
class _Batch(Record):
    """Every input of one batch's integration (what goes to a worker process).

    Attributes
    ----------
    model : VehicleModel
        Parameters with no run axis, or a trailing one of length K.
    control : Control
    t_end_s : float
    start_position_m, start_attitude_rad, current_earth_m_s : (3,) or (3, K)
    sample_times_s : (S,)
    start_velocity : (6,) or (6, K)
    yaw_pd : YawPD or None
    rtol, atol, max_step_s, max_steps
        As in :func:`simulate`.
    loops : odinc.integrate.feedback.LoopController or None
        The on-board loops (in this process only: they hold the integration's state).
    """

    model: VehicleModel
    control: Control
    t_end_s: float
    start_position_m: Any
    start_attitude_rad: Any
    sample_times_s: Any
    start_velocity: Any = _REST
    current_earth_m_s: Any = _STILL_WATER
    yaw_pd: YawPD | None = None
    rtol: float = DEFAULT_TOLERANCE
    atol: float = DEFAULT_TOLERANCE
    max_step_s: float = DEFAULT_MAX_STEP_S
    max_steps: int = DEFAULT_MAX_STEPS
    loops: Any = None


class RunOptions(TypedDict, total=False):
    """The keywords :func:`simulate` and :func:`simulate_batch` share (documented at
    :func:`simulate`); their defaults are those of the batch they make (``_Batch``):
    rest, still water, no yaw loop, :data:`DEFAULT_TOLERANCE`, :data:`DEFAULT_MAX_STEP_S`,
    :data:`DEFAULT_MAX_STEPS`, no on-board loops."""

    start_velocity: Any
    current_earth_m_s: Any
    yaw_pd: YawPD | None
    rtol: float
    atol: float
    max_step_s: float
    max_steps: int
    loops: Any


def _batch_size(model: VehicleModel) -> int | None:
    sizes = set()
    for name, rank in _MODEL_FIELD_RANKS:
        a = getattr(model, name)
        if a.ndim > rank + 1:
            raise ValueError(f"model.{name}: at most one batch axis, got shape {a.shape}")
        if a.ndim == rank + 1:
            sizes.add(a.shape[-1])
    if len(sizes) > 1:
        raise ValueError(f"model: parameters carry different batch sizes {sorted(sizes)}")
    return sizes.pop() if sizes else None


def _batch_runs(model: VehicleModel, columns: Sequence[np.ndarray],
                yaw_pd: YawPD | None) -> int:
    """The common run count K of a batch's inputs (1 when nothing is batched)."""
    sizes = {a.shape[1] for a in columns if a.shape[1] != 1}
    model_runs = _batch_size(model)
    if model_runs is not None:
        sizes.add(model_runs)
    if yaw_pd is not None and np.ndim(yaw_pd.yaw_ref_rad) == 1:
        sizes.add(np.size(yaw_pd.yaw_ref_rad))
    if len(sizes) > 1:
        raise ValueError(f"batch sizes disagree: {sorted(sizes)} runs")
    return sizes.pop() if sizes else 1


def _columns(value, name: str, rows: int) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] != rows:
        raise ValueError(f"{name}: expected shape ({rows},) or ({rows}, K), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: every value must be finite")
    return a



def _run(batch: _Batch, progress: Callable[[float], None] | None = None) -> BatchSimResult:
    """Check the inputs of a batch and integrate it (in this process; also the job of a
    worker process)."""
    t_end_s = float(batch.t_end_s)
    if not np.isfinite(t_end_s) or t_end_s <= 0.0:
        raise ValueError(f"t_end_s: expected a finite duration > 0 s, got {t_end_s}")
    rtol, atol, max_step_s = float(batch.rtol), float(batch.atol), float(batch.max_step_s)
    for name, value in (("rtol", rtol), ("atol", atol), ("max_step_s", max_step_s)):
        if not np.isfinite(value) or value <= 0.0:
            raise ValueError(f"{name}: expected a finite value > 0, got {value}")
    samples = np.atleast_1d(np.asarray(batch.sample_times_s, dtype=float))
    if samples.ndim != 1 or not np.all(np.isfinite(samples)):
        raise ValueError(f"sample_times_s: expected finite times (S,), got shape {samples.shape}")
    if np.any(np.diff(samples) < 0.0):
        raise ValueError("sample_times_s: times must be non-decreasing")
    if samples.size and (samples[0] < 0.0 or samples[-1] > t_end_s):
        raise ValueError(
            f"sample_times_s: times must lie in [0, {t_end_s}] s, got [{samples[0]}, {samples[-1]}]"
        )

    p0 = _columns(batch.start_position_m, "start_position_m", 3)
    att0 = _columns(batch.start_attitude_rad, "start_attitude_rad", 3)
    v0 = _columns(batch.start_velocity, "start_velocity", 6)
    current = _columns(batch.current_earth_m_s, "current_earth_m_s", 3)
    model, control, yaw_pd = batch.model, batch.control, batch.yaw_pd
    runs = _batch_runs(model, (p0, att0, v0, current), yaw_pd)

    y0 = np.empty((STATE_DIM, runs))
    y0[_P] = p0
    y0[_Q] = quaternion_from_euler(att0)
    y0[_V] = v0
    flow = (
        None if not np.any(current) else np.ascontiguousarray(np.broadcast_to(current, (3, runs)))
    )
    loops = batch.loops
    restarts = control.restart_times_s
    if loops is not None:
        if loops.runs != runs:
            raise ValueError(f"loops: made for {loops.runs} runs, the batch has {runs}")
        restarts = np.union1d(restarts, loops.times)
    if runs == 1:
        rhs: BatchRightHandSide = SingleRightHandSide(model, flow, yaw_pd)
    elif loops is not None:  # σ carries the run axis: each run's loops differ
        rhs = PerRunRightHandSide(model, flow, yaw_pd, runs)
    else:
        rhs = BatchRightHandSide(model, flow, yaw_pd, runs)
    # A trial step that overflows gives a non-finite error estimate, which the integrator
    # rejects (and it ends in its own error if the steps cannot go on): numpy's warnings of
    # the same, printed with odinc's source lines, would only be noise on stderr.
    with np.errstate(over="ignore", invalid="ignore"):
        done = dop853.integrate(
            rhs, control.on_segment, restarts, y0, t_end_s, samples, rtol=rtol,
            atol=atol, max_step_s=max_step_s, max_steps=int(batch.max_steps), progress=progress,
            loops=loops,
        )
    states, final = done.states, done.final

    # Outputs: unit quaternions, Euler angles, the control actually applied.
    q = states[_Q] / np.sqrt(np.sum(states[_Q] ** 2, axis=0))
    rotation = quaternion_to_rotation(q.reshape(4, -1))
    attitude = euler_from_rotation(rotation).reshape(3, samples.size, runs)
    sigma = control.wrench(samples) if samples.size else np.zeros((6, 0))
    applied = np.repeat(sigma[:, :, None], runs, axis=2)
    if yaw_pd is not None and samples.size:
        yaw = attitude[2]
        applied[5] += yaw_pd.moment(yaw, states[12], np.cos(attitude[1]))
    if loops is not None and loops.history is not None and samples.size:
        applied += loops.applied(samples)
    return BatchSimResult(
        t_s=readonly(samples),
        position_m=readonly(states[_P]),
        attitude_rad=readonly(attitude),
        quaternion=readonly(q),
        velocity=readonly(states[_V]),
        control=readonly(applied),
        final_position_m=readonly(final[_P]),
        final_attitude_rad=readonly(euler_from_rotation(quaternion_to_rotation(final[_Q]))),
        final_quaternion=readonly(final[_Q]),
        final_velocity=readonly(final[_V]),
        stats=done.stats,
    )


def simulate(
    model: VehicleModel,
    control: Control,
    t_end_s: float,
    start_position_m,
    start_attitude_rad,
    sample_times_s,
    **options: Unpack[RunOptions],
) -> SimResult:
    """Integrate the 6-DOF dynamics of one vehicle from rest (or ``start_velocity``).

    Parameters
    ----------
    model : VehicleModel
        Unbatched parameters (use :func:`simulate_batch` for Monte Carlo).
    control : Control
        :class:`PiecewiseLinearControl`, :class:`SampledControl`, or any object with
        ``restart_times_s``, ``wrench`` and ``on_segment``.
    t_end_s : float
        The integration runs over [0, t_end_s].
    start_position_m : (3,)
        Earth frame, z down.
    start_attitude_rad : (3,)
        Roll, pitch, yaw.
    sample_times_s : (S,)
        Non-decreasing times in [0, t_end_s] at which the state is returned.

    Other Parameters
    ----------------
    The keywords of :class:`RunOptions`, shared with :func:`simulate_batch`:

    start_velocity : (6,)
        Body twist at t = 0; rest by default.
    current_earth_m_s : (3,)
        Constant water velocity in the earth frame; drag acts on the relative velocity.
    yaw_pd : YawPD, optional
        ODIN's yaw hold loop, added to the control.
    loops : odinc.integrate.feedback.LoopController, optional
        The sampled on-board loops (for one run), added to the control.
    rtol, atol : float
        Local error tolerances of the adaptive step (per state component: metres,
        quaternion units, m/s, rad/s). The defaults keep the integrator's own position
        error below 1e-6 m on the paper's ~50 s missions (:data:`DEFAULT_TOLERANCE`).
    max_step_s : float
        Largest step (:data:`DEFAULT_MAX_STEP_S`).
    max_steps : int
        Guard against runaway integrations: steps beyond 4 × those the span forces
        (:data:`DEFAULT_MAX_STEPS`).

    Returns
    -------
    SimResult
    """
    if _batch_size(model) is not None:
        raise ValueError("simulate: the model carries a batch axis; use simulate_batch")
    batch = _Batch(model, control, t_end_s, start_position_m, start_attitude_rad,
                   sample_times_s, **options)
    for name, value, rows in (
        ("start_position_m", batch.start_position_m, 3),
        ("start_attitude_rad", batch.start_attitude_rad, 3),
        ("start_velocity", batch.start_velocity, 6),
        ("current_earth_m_s", batch.current_earth_m_s, 3),
    ):
        if np.shape(value) != (rows,):
            raise ValueError(f"{name}: expected shape ({rows},), got {np.shape(value)}")
    if batch.yaw_pd is not None and np.ndim(batch.yaw_pd.yaw_ref_rad) != 0:
        raise ValueError("simulate: yaw_pd.yaw_ref_rad must be a scalar for one run")
    run = _run(batch)
    return SimResult(
        t_s=readonly(run.t_s),
        position_m=readonly(run.position_m[:, :, 0]),
        attitude_rad=readonly(run.attitude_rad[:, :, 0]),
        quaternion=readonly(run.quaternion[:, :, 0]),
        velocity=readonly(run.velocity[:, :, 0]),
        control=readonly(run.control[:, :, 0]),
        stats=run.stats,
    )


def simulate_batch(
    models: VehicleModel,
    control: Control,
    t_end_s: float,
    start_position_m,
    start_attitude_rad,
    sample_times_s=None,
    *,
    workers: int = 1,
    progress: Callable[[float], None] | None = None,
    **options: Unpack[RunOptions],
) -> BatchSimResult:
    """Integrate K runs together (Monte Carlo), vectorised across the runs.

    Every argument may carry a trailing run axis of one common length K, or none (then
    it applies to every run): ``models`` parameters ``(6, K)`` etc. (see
    :mod:`odinc.model.dynamics`), ``start_position_m (3, K)``, ``start_attitude_rad (3, K)``,
    ``start_velocity (6, K)``, ``current_earth_m_s (3, K)``, ``yaw_pd.yaw_ref_rad (K,)``.
    The control is common to all runs. So is the step size: the error norm is the
    maximum over the runs. Drag sign changes are landed on only for the worst run of a
    rejected step (docs/design/sim.md), so a run in a batch agrees with the same
    run alone to the integrator's accuracy, not bit for bit.

    Parameters
    ----------
    sample_times_s : (S,), optional
        Times at which to return every run's state; by default none (final states only).
    workers : int
        Number of processes. With more than one, the runs are split into that many
        contiguous chunks, each integrated as its own batch (its own steps) in a worker
        process; the control must then be picklable (a module-level function for a
        :class:`SampledControl`).
    progress : callable, optional
        Called with the fraction of [0, t_end_s] done after every accepted step (with
        workers: after each worker's batch, with the fraction of batches done).
    loops : odinc.integrate.feedback.LoopController, optional
        The sampled on-board loops of the K runs (``workers`` = 1 only).

    Other parameters are those of :func:`simulate`.

    Returns
    -------
    BatchSimResult
        ``stats`` are summed over the workers' batches.
    """
    samples = np.zeros(0) if sample_times_s is None else sample_times_s
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers: expected a whole number of processes ≥ 1, got {workers!r}")
    batch = _Batch(models, control, t_end_s, start_position_m, start_attitude_rad, samples,
                   **options)
    if workers > 1 and batch.loops is not None:
        raise ValueError("simulate_batch: loops hold one integration's state; use workers=1")
    if workers > 1:
        return _batch_in_workers(int(workers), batch, progress)
    return _run(batch, progress)


_MODEL_FIELD_RANKS = (
    ("mass_kg", 0),
    ("added_mass_kg", 1),
    ("inertia_kg_m2", 1),
    ("added_inertia_kg_m2", 1),
    ("drag", 1),
    ("weight_n", 0),
    ("buoyancy_n", 0),
    ("cg_m", 1),
    ("cb_m", 1),
)



def _batch_in_workers(workers: int, batch: _Batch,
                      progress: Callable[[float], None] | None = None) -> BatchSimResult:
    """Split the runs into contiguous chunks, one batch per worker process."""
    import pickle
    from concurrent.futures import ProcessPoolExecutor

    models, yaw_pd = batch.model, batch.yaw_pd
    columns = {
        "start_position_m": _columns(batch.start_position_m, "start_position_m", 3),
        "start_attitude_rad": _columns(batch.start_attitude_rad, "start_attitude_rad", 3),
        "start_velocity": _columns(batch.start_velocity, "start_velocity", 6),
        "current_earth_m_s": _columns(batch.current_earth_m_s, "current_earth_m_s", 3),
    }
    runs = _batch_runs(models, list(columns.values()), yaw_pd)
    try:
        pickle.dumps(batch.control)
    except Exception as exc:  # pickle raises several types; all mean the same here
        raise WorkerError(
            f"workers: the control must be picklable to go to worker processes: {exc}"
        ) from exc

    jobs = []
    for index in np.array_split(np.arange(runs), min(workers, runs)):
        lo, hi = int(index[0]), int(index[-1]) + 1
        model = dataclasses.replace(
            models,
            **{
                name: getattr(models, name)[..., lo:hi]
                for name, rank in _MODEL_FIELD_RANKS
                if getattr(models, name).ndim == rank + 1
            },
        )
        chunk = {k: (a[:, lo:hi] if a.shape[1] == runs else a) for k, a in columns.items()}
        pd = yaw_pd
        if yaw_pd is not None and np.ndim(yaw_pd.yaw_ref_rad) == 1:
            pd = dataclasses.replace(yaw_pd, yaw_ref_rad=np.asarray(yaw_pd.yaw_ref_rad)[lo:hi])
        jobs.append(dataclasses.replace(
            batch, model=model, yaw_pd=pd, start_position_m=chunk["start_position_m"],
            start_attitude_rad=chunk["start_attitude_rad"],
            start_velocity=chunk["start_velocity"], current_earth_m_s=chunk["current_earth_m_s"],
        ))
    with ProcessPoolExecutor(max_workers=len(jobs)) as pool:
        futures = [pool.submit(_run, job) for job in jobs]
        if progress is not None:
            from concurrent.futures import as_completed

            for done, _ in enumerate(as_completed(futures), start=1):
                progress(done / len(futures))
        parts = [fut.result() for fut in futures]

    def joined(name: str) -> np.ndarray:
        return readonly(np.concatenate([getattr(r, name) for r in parts], axis=-1))

    names = [f.name for f in dataclasses.fields(BatchSimResult) if f.name not in ("t_s", "stats")]
    return BatchSimResult(
        t_s=parts[0].t_s,
        stats=IntegrationStats(
            steps=sum(r.stats.steps for r in parts),
            rejected_steps=sum(r.stats.rejected_steps for r in parts),
            rhs_evaluations=sum(r.stats.rhs_evaluations for r in parts),
        ),
        **{name: joined(name) for name in names},
    )


def simulate_batch_controls(
    model: VehicleModel,
    control: PerRunPiecewiseLinearControl,
    t_end_s: float,
    start_position_m,
    start_attitude_rad,
    sample_times_s=None,
    *,
    start_velocity=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    rtol: float = DEFAULT_TOLERANCE,
    atol: float = DEFAULT_TOLERANCE,
    max_step_s: float = DEFAULT_MAX_STEP_S,
    max_steps: int = DEFAULT_MAX_STEPS,
):
    """Integrate K runs of one unbatched vehicle in still water, each under its own
    schedule, in one batch (common steps, as :func:`simulate_batch`).

    Parameters
    ----------
    model : VehicleModel
        Unbatched parameters.
    control : PerRunPiecewiseLinearControl
        K schedules.
    t_end_s : float
        Every run is integrated over [0, t_end_s].
    start_position_m, start_attitude_rad : (3,) or (3, K)
    sample_times_s : (S,), optional
        Times at which to return every run's state (a knot of some run costs nothing:
        steps end there).
    start_velocity : (6,) or (6, K)
    rtol, atol, max_step_s, max_steps
        As in :func:`simulate`.

    Returns
    -------
    states : (13, S, K)
        (position m, unit quaternion, body twist) at the sample times.
    final : (13, K)
        The same at ``t_end_s``.
    stats : IntegrationStats
    """
    if _batch_size(model) is not None:
        raise ValueError("simulate_batch_controls: the model must be unbatched")
    t_end_s = float(t_end_s)
    if not np.isfinite(t_end_s) or t_end_s <= 0.0:
        raise ValueError(f"t_end_s: expected a finite duration > 0 s, got {t_end_s}")
    samples = np.zeros(0) if sample_times_s is None else np.atleast_1d(
        np.asarray(sample_times_s, dtype=float))
    if np.any(np.diff(samples) < 0.0) or (samples.size and (samples[0] < 0.0
                                                             or samples[-1] > t_end_s)):
        raise ValueError(f"sample_times_s: non-decreasing times in [0, {t_end_s}] s expected")
    runs = control.runs
    p0 = _columns(start_position_m, "start_position_m", 3)
    att0 = _columns(start_attitude_rad, "start_attitude_rad", 3)
    v0 = _columns(start_velocity, "start_velocity", 6)
    if {a.shape[1] for a in (p0, att0, v0)} - {1, runs}:
        raise ValueError(f"start states: expected 1 or {runs} columns")
    y0 = np.empty((STATE_DIM, runs))
    y0[_P] = p0
    y0[_Q] = quaternion_from_euler(att0)
    y0[_V] = v0
    rhs = PerRunRightHandSide(model, None, None, runs)
    done = dop853.integrate(rhs, control.on_segment, control.restart_times_s, y0, t_end_s,
                            samples, rtol=float(rtol), atol=float(atol),
                            max_step_s=float(max_step_s), max_steps=int(max_steps))
    states = done.states.copy()
    states[_Q] /= np.sqrt(np.sum(states[_Q] ** 2, axis=0))
    return states, done.final, done.stats
