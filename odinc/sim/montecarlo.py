"""Monte Carlo of a mission's flight: N randomly perturbed vehicles integrated as one batch
(:func:`odinc.sim.kernel.simulate_batch`), their spreads and draws, and the percentiles the
report gives.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypedDict

import numpy as np

from odinc._numeric import readonly, wrap_angle
from odinc.compiler.pipeline import CompiledMission
from odinc.errors import TooLargeError
from odinc.model.dynamics import VehicleModel
from odinc.sim.controls import YawPD
from odinc.sim.defaults import (
    MAX_MONTE_CARLO_RUNS,
    MONTE_CARLO_SAMPLE_RATE_HZ,
    MONTE_CARLO_TOLERANCE,
    SPREADS,
)
from odinc.sim.dop853 import IntegrationStats
from odinc.sim.flight import (
    Flight,
    Perturbation,
    fly,
    integration_failed,
    mission_controls,
    planned_pose,
    sample_times,
    start_pose,
)
from odinc.sim.kernel import simulate_batch


@dataclass(frozen=True, eq=False)
class MonteCarloSpread:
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


@dataclass(frozen=True, eq=False)
class MonteCarloFlight:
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
    simulated : (6, S, K)
        Every run's pose at the samples.
    final_position_error_m, final_attitude_error_rad : (K,)
        At the end of the flight; the attitude error is the max-abs over φ, θ, ψ.
    max_position_error_m, max_attitude_error_rad : (K,)
        Largest over the samples.
    stats : IntegrationStats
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

    def to_json(self) -> dict:
        """The Monte Carlo as :func:`odinc.report.flight.monte_carlo_json` writes it."""
        from odinc.report.flight import monte_carlo_json

        return monte_carlo_json(self, MONTE_CARLO_TOLERANCE)

    def to_csv(self) -> str:
        """One row per run, as :func:`odinc.report.flight.monte_carlo_csv` writes it."""
        from odinc.report.flight import monte_carlo_csv

        return monte_carlo_csv(self)

    def plot_png(self, name: str, controls: tuple[int, ...] | None = None) -> bytes:
        """The 5–95 % envelope of the runs, a PNG
        (:func:`odinc.report.flight.envelope_plot_png`)."""
        from odinc.report.plots import envelope_plot_png

        return envelope_plot_png(self, name, controls)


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


def draw_perturbations(perturbation: Perturbation, spread: MonteCarloSpread, runs: int,
                       seed: int) -> Draws:
    """The random inputs of a Monte Carlo (see :class:`MonteCarloSpread`), reproducible for a
    seed: ``drag_factor`` (6, K), ``added_mass_factor`` (6, K), ``yaw_offset_rad`` (K,),
    ``current_earth_m_s`` (3, K)."""
    rng = np.random.default_rng(seed)
    drag = perturbation.drag_scale[:, None] * np.exp(rng.normal(0.0, spread.drag_log_sd, (6, runs)))
    added = np.maximum(0.0, perturbation.added_mass_scale[:, None]
                       + rng.normal(0.0, spread.added_mass_sd, (6, runs)))
    yaw = rng.normal(perturbation.yaw_offset_rad, spread.yaw_sd_rad, runs)
    current = np.repeat(perturbation.current_earth_m_s[:, None], runs, axis=1)
    current[:2] += rng.normal(0.0, spread.current_sd_m_s, (2, runs))
    return {"drag_factor": drag, "added_mass_factor": added,
            "yaw_offset_rad": wrap_angle(yaw), "current_earth_m_s": current}


#: The most memory a Monte-Carlo batch may be estimated to need, bytes (2 GiB).
MAX_MONTE_CARLO_BYTES = 2 * 1024**3
#: Bytes a batch holds per run and comparison sample: the integrator's states and outputs
#: and the error arrays, measured at about 760 on Strategy Three (ru_maxrss over 1000 runs
#: of 116 samples; tests/unit/test_hostile.py) and rounded up.
MONTE_CARLO_BYTES_PER_RUN_SAMPLE = 800


def check_monte_carlo_memory(runs: int, samples: int, rate_hz: float) -> None:
    """Refuse, before anything is allocated, a batch of ``runs`` runs of ``samples``
    comparison samples each whose estimated memory exceeds :data:`MAX_MONTE_CARLO_BYTES`.

    Raises
    ------
    TooLargeError
        Naming the estimate, the limit and the most runs that fit.
    """
    need = runs * samples * MONTE_CARLO_BYTES_PER_RUN_SAMPLE
    if need > MAX_MONTE_CARLO_BYTES:
        fit = max(1, MAX_MONTE_CARLO_BYTES // (samples * MONTE_CARLO_BYTES_PER_RUN_SAMPLE))
        raise TooLargeError(
            f"odinc: --monte-carlo: {runs} runs of {samples} samples ({rate_hz:g} Hz over the "
            f"mission) would need about {need / 1024**3:.3g} GiB, more than the "
            f"{MAX_MONTE_CARLO_BYTES / 1024**3:g} GiB allowed: use at most {fit} runs, or a "
            "shorter mission")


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
    progress: Callable[[float], None] | None = None,
) -> MonteCarloFlight:
    """N flights with randomly perturbed vehicles (:func:`draw_perturbations`), integrated
    together (:func:`odinc.sim.kernel.simulate_batch`), plus the nominal flight.

    Parameters
    ----------
    runs : int
        N, 1 to 10 000.
    seed : int
        Seed of numpy's default Generator; the same seed gives the same draws.
    spread : MonteCarloSpread, optional
        The documented defaults when None.
    rate_hz : float
        Rate of the batch's samples (:data:`MONTE_CARLO_SAMPLE_RATE_HZ`); the nominal
        flight samples at :data:`SAMPLE_RATE_HZ`.
    rtol, atol : float
        The batch's tolerances (:data:`MONTE_CARLO_TOLERANCE`); the nominal flight uses
        the single-run default.
    workers : int
        Processes for the batch (see :func:`odinc.sim.kernel.simulate_batch`); the result
        depends on it at the integrator's accuracy (each process takes its own steps).
    progress : callable, optional
        Called with the fraction done, in [0, 1], as the batch advances.

    Returns
    -------
    MonteCarloFlight
    """
    p = Perturbation() if perturbation is None else perturbation
    s = MonteCarloSpread() if spread is None else spread
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or not 1 <= runs <= MAX_MONTE_CARLO_RUNS:
        raise ValueError(f"runs: expected a whole number in [1, {MAX_MONTE_CARLO_RUNS}], got {runs!r}")
    draws = draw_perturbations(p, s, int(runs), int(seed))
    control, duration = mission_controls(compiled, control_kind)
    base = compiled.model
    models = batched_model(
        base,
        int(runs),
        drag=base.drag[:, None] * draws["drag_factor"],
        added_mass_kg=base.added_mass_kg[:, None] * draws["added_mass_factor"][:3],
        added_inertia_kg_m2=base.added_inertia_kg_m2[:, None] * draws["added_mass_factor"][3:],
    )
    position, attitude = start_pose(compiled, Perturbation())
    attitudes = np.repeat(attitude[:, None], runs, axis=1)
    attitudes[2] = wrap_angle(attitudes[2] + draws["yaw_offset_rad"])
    yaw_pd = None if p.yaw_pd is None else YawPD(*p.yaw_pd, yaw_ref_rad=attitudes[2])
    t = sample_times(compiled, duration, rate_hz)
    check_monte_carlo_memory(int(runs), t.size, rate_hz)
    nominal = fly(compiled, control_kind, p)
    try:
        batch = simulate_batch(models, control, duration, position, attitudes, t,
                               current_earth_m_s=draws["current_earth_m_s"], yaw_pd=yaw_pd,
                               rtol=rtol, atol=atol, workers=workers, progress=progress)
    except RuntimeError as exc:
        raise integration_failed(exc, control_kind) from None
    planned = planned_pose(compiled, t)
    simulated = np.concatenate([batch.position_m, batch.attitude_rad])  # (6, S, K)
    pos_err = np.linalg.norm(simulated[:3] - planned[:3, :, None], axis=0)
    att_err = np.max(np.abs(wrap_angle(simulated[3:] - planned[3:, :, None])), axis=0)
    final_planned = planned[:, -1:]
    final = np.concatenate([batch.final_position_m, batch.final_attitude_rad])
    return MonteCarloFlight(
        nominal=nominal,
        runs=int(runs),
        seed=int(seed),
        spread=s,
        drag_factor=readonly(draws["drag_factor"]),
        added_mass_factor=readonly(draws["added_mass_factor"]),
        yaw_offset_rad=readonly(draws["yaw_offset_rad"]),
        current_earth_m_s=readonly(draws["current_earth_m_s"]),
        t_s=readonly(t),
        planned=readonly(planned),
        simulated=readonly(simulated),
        final_position_error_m=readonly(np.linalg.norm(final[:3] - final_planned[:3], axis=0)),
        final_attitude_error_rad=readonly(np.max(np.abs(wrap_angle(final[3:] - final_planned[3:])), axis=0)),
        max_position_error_m=readonly(np.max(pos_err, axis=0)),
        max_attitude_error_rad=readonly(np.max(att_err, axis=0)),
        stats=batch.stats,
    )
