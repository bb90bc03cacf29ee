"""Monte Carlo of a mission's flight: N randomly perturbed vehicles integrated in chunks of
runs (:func:`odinc.integrate.kernel.simulate_batch`), each reduced as it arrives; their spreads and
draws, and the percentiles the report gives.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, TypedDict

import numpy as np

from odinc._numeric import euler_difference, readonly, wrap_angle
from odinc._record import Record, record
from odinc.compiler.pipeline import CompiledMission
from odinc.errors import TooLargeError
from odinc.flight.compare import PATH_STEP_S, leg_end_times, path_deviation
from odinc.flight.fly import (
    Flight,
    Perturbation,
    fly,
    integration_failed,
    mission_controls,
    nominal_reference,
    onboard_chain,
    planned_pose,
    sample_times,
    schedule_wrench,
    start_pose,
    start_velocity,
)
from odinc.integrate.controls import YawPD
from odinc.integrate.defaults import (
    MAX_MONTE_CARLO_RUNS,
    MONTE_CARLO_SAMPLE_RATE_HZ,
    MONTE_CARLO_TOLERANCE,
    SPREADS,
)
from odinc.integrate.defaults import MONTE_CARLO_CHUNK_RUNS as CHUNK_RUNS
from odinc.integrate.defaults import MONTE_CARLO_ENVELOPE_RUNS as ENVELOPE_RUNS
from odinc.integrate.defaults import MONTE_CARLO_ENVELOPE_VALUES as ENVELOPE_VALUES
from odinc.integrate.dop853 import IntegrationStats
from odinc.integrate.executors import checked_workers
from odinc.integrate.feedback import Feedback, LoopController, NoiseSource, Reference
from odinc.integrate.kernel import simulate_batch
from odinc.model.dynamics import VehicleModel
from odinc.model.kinematics import quaternion_to_rotation


@record
class MonteCarloSpread(Record):
    """The spreads of the Monte-Carlo draws, each centred on the :class:`Perturbation`.

    Per run, independently:

    * each of the six drag coefficients × its ``drag_scale`` · exp(N(0, ``drag_log_sd``²)):
      lognormal, median ``drag_scale``, always positive;
    * each of the three added masses and three added inertias
      × max(0, N(its ``added_mass_scale``, ``added_mass_sd``²));
    * initial yaw offset ~ N(``yaw_offset_rad``, ``yaw_sd_rad``²);
    * current: x and y components each ~ N(given, ``current_sd_m_s``²); z as given.

    Attributes
    ----------
    drag_log_sd : float
        Standard deviation of the drag factor's natural log (0.2: about ±20 %).
    added_mass_sd : float
        Standard deviation of the added-mass factor (0.1).
    yaw_sd_rad : float
        Standard deviation of the initial yaw offset (3° in radians).
    current_sd_m_s : float
        Standard deviation of each horizontal current component (0.05 m/s).
    """

    drag_log_sd: float = SPREADS["drag_log_sd"].default_si
    added_mass_sd: float = SPREADS["added_mass_sd"].default_si
    yaw_sd_rad: float = SPREADS["yaw_sd_rad"].default_si
    current_sd_m_s: float = SPREADS["current_sd_m_s"].default_si

    def __post_init__(self) -> None:
        for name, bound in SPREADS.items():
            hi = bound.maximum_si
            value = float(getattr(self, name))
            if not (math.isfinite(value) and 0.0 <= value <= hi):
                raise ValueError(f"{name}: expected a finite spread in [0, {hi:g}], got {value:g}")
            object.__setattr__(self, name, value)


@record
class MonteCarloFlight(Record):
    """N flights of randomly perturbed vehicles, integrated together.

    Attributes
    ----------
    nominal : Flight
        The flight of the centre of the distributions (the perturbation as given).
    runs : int
    seed : int
    spread : MonteCarloSpread
    drag_factor : (6, K)
        Factor on each drag coefficient of each run.
    added_mass_factor : (6, K)
        Factor on M_f^u, M_f^v, M_f^w, J_f^p, J_f^q, J_f^r of each run.
    yaw_offset_rad : (K,)
    current_earth_m_s : (3, K)
    t_s : (S,)
        Sample times of the batch (:data:`MONTE_CARLO_SAMPLE_RATE_HZ`, knots, leg ends).
    planned : (6, S)
        The plan at those times.
    simulated : (6, S, R)
        The pose at the samples of the first R = :func:`envelope_runs` runs (all of them
        up to :data:`ENVELOPE_RUNS`): the sample the envelope's percentile bands are drawn
        from (the runs are independent draws, so the first R are a random sample of them;
        the bands' rank error is about √(p (1 − p) / R), 0.7 percentage points at the 5th
        and 95th for R = 1000, none when R = N).
    final_position_error_m, final_attitude_error_rad : (K,)
        Where the last leg ends (on the flight's clock, ``final_t_s``), against the plan's
        end pose; the attitude error is the angle of R_endᵀ R.
    final_depth_error_m, final_horizontal_error_m : (K,)
        |Δz| and the horizontal distance there.
    path_deviation_m : (K,)
        The largest distance of each run's samples from the planned path (no clock).
    clearance_min_m, clearance_leg : (K,) or None
        With a bulb: each run's smallest gap to it over the samples, and the index of the
        leg during which it happens; ``clearance_margin_m`` the mission's margin,
        ``leg_labels`` the legs' labels.
    saturated_fraction : (K,) or None
        With the loops: the fraction of each run's flight with a thruster clipped.
    uncertainty : str
        The ``--uncertainty`` preset the spreads came from (``custom`` otherwise).
    max_position_error_m, max_attitude_error_rad : (K,)
        Largest over the samples.
    stats : IntegrationStats
        Summed over the chunks.
    """

    nominal: Flight
    runs: int
    seed: int
    spread: MonteCarloSpread
    drag_factor: np.ndarray
    added_mass_factor: np.ndarray
    yaw_offset_rad: np.ndarray
    current_earth_m_s: np.ndarray
    t_s: np.ndarray
    planned: np.ndarray
    simulated: np.ndarray
    final_position_error_m: np.ndarray
    final_attitude_error_rad: np.ndarray
    max_position_error_m: np.ndarray
    max_attitude_error_rad: np.ndarray
    stats: IntegrationStats
    final_depth_error_m: np.ndarray = None  # type: ignore[assignment]
    final_horizontal_error_m: np.ndarray = None  # type: ignore[assignment]
    path_deviation_m: np.ndarray = None  # type: ignore[assignment]
    clearance_min_m: np.ndarray | None = None
    clearance_leg: np.ndarray | None = None
    clearance_margin_m: float | None = None
    leg_labels: tuple = ()
    saturated_fraction: np.ndarray | None = None
    final_t_s: float = math.nan
    uncertainty: str = "custom"

    @property
    def contacts(self) -> np.ndarray | None:
        """(K,) bool: the runs whose flown clearance falls below the margin (None without a
        bulb); the one rule of :attr:`contact_runs` and ``--mc-csv``'s ``contact``."""
        if self.clearance_min_m is None or self.clearance_margin_m is None:
            return None
        return self.clearance_min_m < self.clearance_margin_m - 1e-12

    @property
    def contact_runs(self) -> int | None:
        """Runs whose flown clearance falls below the margin (None without a bulb)."""
        contacts = self.contacts
        return None if contacts is None else int(np.sum(contacts))

    @property
    def contact_probability_upper95(self) -> float | None:
        """The one-sided 95 % Clopper–Pearson upper bound on the contact probability."""
        n = self.contact_runs
        return None if n is None else clopper_pearson_upper(n, self.runs)


PERCENTILES = (5.0, 50.0, 95.0)


def percentiles(values: np.ndarray) -> np.ndarray:
    """The 5th, 50th and 95th percentiles (linear interpolation), (3,)."""
    return np.percentile(np.asarray(values, dtype=float), PERCENTILES)


class Draws(TypedDict):
    """The random inputs of a Monte Carlo (:func:`draw_perturbations`)."""

    drag_factor: np.ndarray  # (6, K)
    added_mass_factor: np.ndarray  # (6, K)
    yaw_offset_rad: np.ndarray  # (K,)
    current_earth_m_s: np.ndarray  # (3, K)


def batched_model(model: VehicleModel, runs: int, **fields) -> VehicleModel:
    """``model`` with a trailing run axis of length K on every parameter: ``fields`` give
    the batched values ((6, K) etc.), the others are repeated K times (every parameter
    must carry the axis for the sums of :mod:`odinc.model.dynamics` to broadcast)."""
    values: dict[str, Any] = {}
    for f in dataclasses.fields(VehicleModel):
        if f.name == "restoring" or not f.init:
            continue
        a = fields.get(f.name)
        if a is None:
            a = np.repeat(np.asarray(getattr(model, f.name))[..., None], runs, axis=-1)
        values[f.name] = a
    return dataclasses.replace(model, **values)


#: Normal deviates each run draws, in this order: 6 drag, 6 added mass, 1 yaw, 2 current.
DRAWS_PER_RUN = 15


def run_rng(seed: int, run: int) -> np.random.Generator:
    """The generator of run ``run``: numpy's default one on ``SeedSequence(seed,
    spawn_key=(run,))`` (the run-th child of the seed), so a run's draw depends only on the
    seed and its index, not on the number of runs, the chunks or where it ran."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(run),)))


def draw_perturbations(perturbation: Perturbation, spread: MonteCarloSpread, runs: int,
                       seed: int, first: int = 0) -> Draws:
    """The random inputs of runs ``first`` … ``first + runs − 1`` (see
    :class:`MonteCarloSpread`; each run's from :func:`run_rng`): ``drag_factor`` (6, K),
    ``added_mass_factor`` (6, K), ``yaw_offset_rad`` (K,), ``current_earth_m_s`` (3, K)."""
    z = np.empty((DRAWS_PER_RUN, runs))
    for k in range(runs):
        z[:, k] = run_rng(seed, first + k).standard_normal(DRAWS_PER_RUN)
    drag = perturbation.drag_scale[:, None] * np.exp(spread.drag_log_sd * z[0:6])
    added = np.maximum(0.0, perturbation.added_mass_scale[:, None] + spread.added_mass_sd * z[6:12])
    yaw = perturbation.yaw_offset_rad + spread.yaw_sd_rad * z[12]
    current = np.repeat(perturbation.current_earth_m_s[:, None], runs, axis=1)
    current[:2] += spread.current_sd_m_s * z[13:15]
    return {"drag_factor": drag, "added_mass_factor": added,
            "yaw_offset_rad": wrap_angle(yaw), "current_earth_m_s": current}


#: The most memory a Monte-Carlo batch may be estimated to need, bytes (2 GiB).
MAX_MONTE_CARLO_BYTES = 2 * 1024**3
#: Bytes a batch holds per run and comparison sample: the integrator's states and outputs
#: and the error arrays, measured at about 760 on Strategy Three (ru_maxrss over 1000 runs
#: of 116 samples) and rounded up; tests/unit/test_montecarlo.py tests the refusal.
MONTE_CARLO_BYTES_PER_RUN_SAMPLE = 800


def check_monte_carlo_memory(runs: int, samples: int, rate_hz: float) -> None:
    """Refuse, before anything is allocated, a batch of ``runs`` runs of ``samples``
    comparison samples each whose estimated memory exceeds :data:`MAX_MONTE_CARLO_BYTES`
    (the runs fly in batches of at most :data:`CHUNK_RUNS`: pass the largest batch).

    Raises
    ------
    TooLargeError
        Naming the estimate, the limit and the most runs that fit.
    """
    need = runs * samples * MONTE_CARLO_BYTES_PER_RUN_SAMPLE
    if need > MAX_MONTE_CARLO_BYTES:
        fit = max(1, MAX_MONTE_CARLO_BYTES // (samples * MONTE_CARLO_BYTES_PER_RUN_SAMPLE))
        raise TooLargeError(
            f"odinc: --monte-carlo: a batch of {runs} runs of {samples} samples ({rate_hz:g} Hz "
            f"over the mission) would need about {need / 1024**3:.3g} GiB, more than the "
            f"{MAX_MONTE_CARLO_BYTES / 1024**3:g} GiB allowed: use at most {fit} runs, or a "
            "shorter mission")


@record
class _Chunk(Record):
    """One chunk of runs and everything needed to fly it (what goes to a worker)."""

    model: VehicleModel
    control: Any
    duration_s: float
    position_m: np.ndarray
    attitude_rad: np.ndarray
    t_s: np.ndarray
    planned: np.ndarray
    perturbation: Perturbation
    spread: MonteCarloSpread
    seed: int
    first: int
    runs: int
    keep: int  # runs of this chunk whose samples are kept for the envelope
    rtol: float
    atol: float
    end_index: int = -1  # the sample of the last leg end (where the final error is taken)
    end_pose: Any = None  # (position (3,), rotation (3, 3)) of the plan's last leg end
    path: Any = None  # the planned path (3, P), densely sampled
    survey: Any = None  # the bulb's SurveyReport, or None
    leg_ends_s: Any = None  # (L,) flight times of the leg ends
    feedback: Feedback | None = None
    reference: Reference | None = None
    onboard: Any = None
    schedule: Any = None
    sensor_noise: bool = True


@record
class _ChunkResult(Record):
    draws: Draws
    per_run: dict  # name → (K,) values (see RUN_RECORDS)
    kept: np.ndarray  # (6, S, keep)
    stats: IntegrationStats


#: What each run keeps (a few numbers: memory stays flat in N): errors at the last leg
#: end, largest errors, path deviation, with a bulb the clearance and its leg, with loops
#: the fraction of time saturated.
RUN_RECORDS = ("final_position_error_m", "final_attitude_error_rad", "final_depth_error_m",
               "final_horizontal_error_m", "max_position_error_m", "max_attitude_error_rad",
               "path_deviation_m", "clearance_min_m", "clearance_leg", "saturated_fraction")


#: Points at which :func:`flown_clearance` evaluates each interval's cubic between two
#: samples (0.5 s at 2 Hz: every 16 ms, where a gap's minimum is flat to some µm).
CLEARANCE_POINTS = 32


def flown_clearance(bulb, t_s: np.ndarray, position_m: np.ndarray, velocity_m_s: np.ndarray,
                    vehicle_radius_m: float, margin_m: float) -> tuple[float, float]:
    """A run's smallest clearance (m) and when (s), between its samples too: the gap at the
    samples (t_s (S,), centres (3, S), earth-frame velocities ṗ = R ν (3, S)), and, on every
    interval where the gap could dip below the margin between its two samples (the gap is
    1-Lipschitz in the centre, so by at most max |ṗ| h / 2 below the smaller of the two),
    the gap of the interval's cubic Hermite interpolant of the centre (its error
    h⁴ |p⁗| / 384, micrometres at 2 Hz) at :data:`CLEARANCE_POINTS` points. The 2 Hz
    samples alone missed runs' closest approaches by up to 14 mm, and one run flown 0.0994 m
    from the bulb was sampled at 0.1001 m: a contact not counted (found by an audit)."""
    from odinc.model.bulb import clearance

    gap = clearance(bulb, position_m, vehicle_radius_m)
    best, when = gap.min_m, float(t_s[gap.argmin])
    h = np.diff(t_s)
    speed = np.linalg.norm(velocity_m_s, axis=0)
    low = np.minimum(gap.clearance_m[:-1], gap.clearance_m[1:])
    dip = 0.5 * h * np.maximum(speed[:-1], speed[1:])
    near = np.flatnonzero((h > 0) & (low - dip < max(margin_m, best)))
    if near.size == 0:
        return best, when
    u = np.linspace(0.0, 1.0, CLEARANCE_POINTS + 2)[1:-1]  # (U,), inside each interval
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    p0, p1 = position_m[:, near, None], position_m[:, near + 1, None]  # (3, I, 1)
    v0, v1 = velocity_m_s[:, near, None], velocity_m_s[:, near + 1, None]
    hh = h[near][None, :, None]
    points = p0 * h00 + hh * v0 * h10 + p1 * h01 + hh * v1 * h11  # (3, I, U)
    between = clearance(bulb, points.reshape(3, -1), vehicle_radius_m)
    if between.min_m < best:
        i, j = divmod(between.argmin, u.size)
        best, when = between.min_m, float(t_s[near[i]] + u[j] * h[near[i]])
    return best, when


def _fly_chunk(job: _Chunk) -> _ChunkResult:
    """Draw and fly one chunk's runs as one batch, reduced to per-run records
    (:data:`RUN_RECORDS`) and the samples of its first ``keep`` runs."""
    runs, p = job.runs, job.perturbation
    draws = draw_perturbations(p, job.spread, runs, job.seed, job.first)
    base = job.model
    models = batched_model(
        base, runs,
        drag=base.drag[:, None] * draws["drag_factor"],
        added_mass_kg=base.added_mass_kg[:, None] * draws["added_mass_factor"][:3],
        added_inertia_kg_m2=base.added_inertia_kg_m2[:, None] * draws["added_mass_factor"][3:],
    )
    attitudes = np.repeat(job.attitude_rad[:, None], runs, axis=1)
    attitudes[2] = wrap_angle(attitudes[2] + draws["yaw_offset_rad"])
    yaw_pd = None if p.yaw_pd is None else YawPD(*p.yaw_pd, yaw_ref_rad=attitudes[2])
    loops = None
    if job.feedback is not None and job.reference is not None:
        noise = NoiseSource(job.seed, job.first, runs) if job.sensor_noise else None
        loops = LoopController(job.feedback, job.reference, draws["yaw_offset_rad"], job.onboard,
                               job.schedule, noise, job.duration_s)
    batch = simulate_batch(models, job.control, job.duration_s, job.position_m, attitudes, job.t_s,
                           start_velocity=start_velocity(attitudes, draws["current_earth_m_s"],
                                                         p.start_over_ground),
                           current_earth_m_s=draws["current_earth_m_s"], yaw_pd=yaw_pd,
                           rtol=job.rtol, atol=job.atol, loops=loops)
    planned = job.planned
    simulated = np.concatenate([batch.position_m, batch.attitude_rad])  # (6, S, K)
    pos_err = np.linalg.norm(simulated[:3] - planned[:3, :, None], axis=0)
    att_err = np.max(np.abs(euler_difference(simulated[3:], planned[3:, :, None])), axis=0)
    out = {name: np.full(runs, np.nan) for name in RUN_RECORDS}
    # The final error where the last leg ends (as one flight's leg ends; the release after
    # it is the nominal flight's to show).
    end = job.end_index
    end_position, end_rotation = job.end_pose
    delta = batch.position_m[:, end] - np.asarray(end_position)[:, None]
    out["final_position_error_m"] = np.linalg.norm(delta, axis=0)
    out["final_depth_error_m"] = np.abs(delta[2])
    out["final_horizontal_error_m"] = np.hypot(delta[0], delta[1])
    rot = quaternion_to_rotation(batch.quaternion[:, end])  # (3, 3, K)
    cos = (np.einsum("ji,jik->k", end_rotation, rot) - 1.0) / 2.0
    out["final_attitude_error_rad"] = np.arccos(np.clip(cos, -1.0, 1.0))
    out["max_position_error_m"] = np.max(pos_err, axis=0)
    out["max_attitude_error_rad"] = np.max(att_err, axis=0)
    if job.path is not None:
        for k in range(runs):  # one run at a time: the search's arrays grow with the points
            dev, _ = path_deviation(job.path, batch.position_m[:, :, k])
            out["path_deviation_m"][k] = dev.max()
    if job.survey is not None:
        setup = job.survey.setup
        rotation = quaternion_to_rotation(batch.quaternion.reshape(4, -1)).reshape(
            3, 3, *batch.quaternion.shape[1:])
        velocity = np.einsum("ijsk,jsk->isk", rotation, batch.velocity[:3])  # ṗ = R ν
        for k in range(runs):
            gap, t_min = flown_clearance(setup.bulb, job.t_s, batch.position_m[:, :, k],
                                         velocity[:, :, k], setup.vehicle_radius_m,
                                         setup.clearance_margin_m)
            out["clearance_min_m"][k] = gap
            out["clearance_leg"][k] = min(int(np.searchsorted(job.leg_ends_s, t_min - 1e-9)),
                                          len(job.leg_ends_s) - 1)
    if loops is not None:
        out["saturated_fraction"] = loops.saturated_s / job.duration_s
    return _ChunkResult(
        draws=draws,
        per_run=out,
        kept=np.array(simulated[:, :, :job.keep]),
        stats=batch.stats,
    )


def envelope_runs(runs: int, samples: int) -> int:
    """How many runs (the first ones) the envelope is drawn from: all up to
    :data:`ENVELOPE_RUNS`, and no more than :data:`ENVELOPE_VALUES` pose values."""
    return max(1, min(runs, ENVELOPE_RUNS, ENVELOPE_VALUES // max(1, 6 * samples)))


def fly_monte_carlo(
    compiled: CompiledMission,
    control_kind: str = "pwc",
    perturbation: Perturbation | None = None,
    *,
    runs: int,
    seed: int,
    spread: MonteCarloSpread | None = None,
    rate_hz: float = MONTE_CARLO_SAMPLE_RATE_HZ,
    rtol: float = MONTE_CARLO_TOLERANCE,
    atol: float = MONTE_CARLO_TOLERANCE,
    workers: int = 1,
    executor: str | None = None,
    progress: Callable[[float], None] | None = None,
    sensor_noise: bool = True,
    uncertainty: str = "custom",
) -> MonteCarloFlight:
    """N flights with randomly perturbed vehicles (:func:`draw_perturbations`), flown in
    chunks of :data:`CHUNK_RUNS` runs, plus the nominal flight.

    Chunk j holds runs j·C … (j + 1)·C − 1 and is integrated as one batch
    (:func:`odinc.integrate.kernel.simulate_batch`, its own steps) and reduced at once to each
    run's final and largest errors (exact) and, for its runs among the first
    :func:`envelope_runs`, their samples. So memory does not grow with N beyond a few
    numbers per run, and the result is the same, bit for bit, for any ``workers`` or
    ``executor``: each run's draw depends only on (``seed``, its index) and each chunk's
    runs only on N.

    Parameters
    ----------
    runs : int
        N, 1 to :data:`MAX_MONTE_CARLO_RUNS`.
    seed : int
        The seed of every run's generator (:func:`run_rng`).
    spread : MonteCarloSpread, optional
        The documented defaults when None.
    rate_hz : float
        Rate of the batch's samples (:data:`MONTE_CARLO_SAMPLE_RATE_HZ`); the nominal
        flight samples at :data:`SAMPLE_RATE_HZ`.
    rtol, atol : float
        The batch's tolerances (:data:`MONTE_CARLO_TOLERANCE`); the nominal flight uses
        the single-run default.
    workers : int
        Local processes the chunks are spread over (1: in this process).
    executor : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler (:func:`odinc.integrate.executors.parse_executor`
        of ``dask://HOST:PORT``): the chunks go to its workers instead.
    progress : callable, optional
        Called with the fraction done, in [0, 1], after each chunk.
    sensor_noise : bool
        Whether the loops' sensors (``perturbation.feedback``) carry their noise.
    uncertainty : str
        The name of the preset the spread came from, for the report.

    Returns
    -------
    MonteCarloFlight
    """
    from odinc.integrate.executors import run_jobs

    p = Perturbation() if perturbation is None else perturbation
    s = MonteCarloSpread() if spread is None else spread
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or not 1 <= runs <= MAX_MONTE_CARLO_RUNS:
        raise ValueError(f"runs: expected a whole number in [1, {MAX_MONTE_CARLO_RUNS}], got {runs!r}")
    workers = checked_workers(workers)
    runs = int(runs)
    control, duration = mission_controls(compiled, control_kind)
    position, attitude = start_pose(compiled, Perturbation())
    t = sample_times(compiled, duration, rate_hz)
    # Each chunk is one batch: its memory, not the whole run's, must fit.
    check_monte_carlo_memory(min(runs, CHUNK_RUNS), t.size, rate_hz)
    nominal = fly(compiled, control_kind, p)
    planned = planned_pose(compiled, t)
    keep = envelope_runs(runs, t.size)
    plan = compiled.plan
    ends = leg_end_times(None if control_kind == "continuous" else compiled.eq18_schedule, plan)
    end_index = int(np.argmin(np.abs(t - ends[-1])))
    end_rotation, end_position = plan.legs[-1].end_pose()
    n_path = max(2, math.ceil(plan.duration_s / PATH_STEP_S) + 1)
    path = plan.sample(np.linspace(0.0, plan.duration_s, n_path))[0][:3]
    reference = None
    if p.feedback is not None:
        reference = nominal_reference(compiled, control_kind, p.feedback.update_times(duration))
    jobs = [_Chunk(model=compiled.model, control=control, duration_s=duration,
                   position_m=position, attitude_rad=attitude, t_s=t, planned=planned,
                   perturbation=p, spread=s, seed=int(seed), first=first,
                   runs=min(CHUNK_RUNS, runs - first), keep=max(0, min(CHUNK_RUNS, runs - first, keep - first)),
                   rtol=rtol, atol=atol, end_index=end_index,
                   end_pose=(np.asarray(end_position), np.asarray(end_rotation)), path=path,
                   survey=compiled.survey, leg_ends_s=ends, feedback=p.feedback,
                   reference=reference, onboard=onboard_chain(compiled),
                   schedule=schedule_wrench(control), sensor_noise=sensor_noise)
            for first in range(0, runs, CHUNK_RUNS)]
    per_run = {name: np.empty(runs) for name in RUN_RECORDS}
    draws: dict[str, np.ndarray] = {"drag_factor": np.empty((6, runs)),
                                    "added_mass_factor": np.empty((6, runs)),
                                    "yaw_offset_rad": np.empty(runs),
                                    "current_earth_m_s": np.empty((3, runs))}
    kept = np.empty((6, t.size, keep))
    steps = rejected = evaluations = 0
    try:
        for job, part in zip(jobs, run_jobs(_fly_chunk, jobs, workers=int(workers), dask_address=executor)):
            cols = slice(job.first, job.first + job.runs)
            for name, values in per_run.items():
                values[cols] = part.per_run[name]
            for name, values in draws.items():
                values[..., cols] = part.draws[name]
            kept[:, :, job.first:job.first + job.keep] = part.kept
            steps += part.stats.steps
            rejected += part.stats.rejected_steps
            evaluations += part.stats.rhs_evaluations
            if progress is not None:
                progress((job.first + job.runs) / runs)
    except RuntimeError as exc:
        raise integration_failed(exc, control_kind) from None
    return MonteCarloFlight(
        nominal=nominal,
        runs=runs,
        seed=int(seed),
        spread=s,
        drag_factor=readonly(draws["drag_factor"]),
        added_mass_factor=readonly(draws["added_mass_factor"]),
        yaw_offset_rad=readonly(draws["yaw_offset_rad"]),
        current_earth_m_s=readonly(draws["current_earth_m_s"]),
        t_s=readonly(t),
        planned=readonly(planned),
        simulated=readonly(kept),
        final_position_error_m=readonly(per_run["final_position_error_m"]),
        final_attitude_error_rad=readonly(per_run["final_attitude_error_rad"]),
        max_position_error_m=readonly(per_run["max_position_error_m"]),
        max_attitude_error_rad=readonly(per_run["max_attitude_error_rad"]),
        stats=IntegrationStats(steps=steps, rejected_steps=rejected, rhs_evaluations=evaluations),
        final_depth_error_m=readonly(per_run["final_depth_error_m"]),
        final_horizontal_error_m=readonly(per_run["final_horizontal_error_m"]),
        path_deviation_m=readonly(per_run["path_deviation_m"]),
        clearance_min_m=None if compiled.survey is None else readonly(per_run["clearance_min_m"]),
        clearance_leg=None if compiled.survey is None else readonly(per_run["clearance_leg"]),
        clearance_margin_m=(None if compiled.survey is None
                            else float(compiled.survey.setup.clearance_margin_m)),
        leg_labels=tuple(leg.label for leg in plan.legs),
        saturated_fraction=None if p.feedback is None else readonly(per_run["saturated_fraction"]),
        final_t_s=float(t[end_index]),
        uncertainty=uncertainty,
    )


def clopper_pearson_upper(contacts: int, runs: int, confidence: float = 0.95) -> float:
    """The one-sided Clopper–Pearson upper bound on a probability seen ``contacts`` times in
    ``runs`` trials: the p at which P(X ≤ contacts) = 1 − confidence, the ``confidence``
    quantile of Beta(contacts + 1, runs − contacts); 1 when every trial was a contact.
    For 0 contacts it is 1 − (1 − confidence)^(1/runs) in closed form."""
    from scipy.stats import beta

    if contacts >= runs:
        return 1.0
    return float(beta.ppf(confidence, contacts + 1, runs - contacts))
