"""The one table of the simulator's defaults and bounds.

Plain numbers, no imports but :mod:`math`: the command line reads its option defaults,
help texts and range checks from here at start-up, and the simulator its defaults and
validation (:mod:`odinc.integrate.kernel`, :mod:`odinc.flight.fly`, :mod:`odinc.flight.montecarlo`).
"""

from __future__ import annotations

import math

from odinc._record import ValueRecord, record

#: Default local error tolerance of one run (rtol = atol): the integrator's own position
#: error on the paper's Table 5 mission (49.3 s, ODIN) is then about 1e-7 m, against a
#: target of 1e-6 m (benchmarks/bench_simulate_kernel.py measures it).
DEFAULT_TOLERANCE = 3e-8
#: Default largest step, s. It keeps the step inside the explicit method's stability
#: region for ODIN's slowest-damped motion, the roll/pitch pendulum of the righting arm
#: (period 2π √(J/(B·BG)) ≈ 5 s): at rest nothing limits the step otherwise, and rounding
#: noise would grow to the tolerance through an unstable step.
DEFAULT_MAX_STEP_S = 1.0
#: Default guard against runaway integrations: accepted steps beyond 4 × those the span
#: forces (one per segment of the schedule, one per DEFAULT_MAX_STEP_S; dop853.integrate).
DEFAULT_MAX_STEPS = 100_000

#: Rate of a flight's comparison samples, Hz (knots and leg ends are added).
SAMPLE_RATE_HZ = 10.0
#: Rate of a Monte Carlo's samples (its envelope and maximum errors), Hz, plus knots and
#: leg ends: each integration step with a sample inside costs three more evaluations of
#: the dynamics for the dense output, so the batch samples more sparsely than one flight.
MONTE_CARLO_SAMPLE_RATE_HZ = 2.0
#: The Monte Carlo's integrator tolerance (rtol = atol). A batch shares its steps, so it
#: is less accurate than one run at the same tolerance (odinc.integrate.kernel); at this
#: tolerance the final positions of perturbed runs agree with a far tighter batch four
#: orders below the spreads reported, in less than half the steps of the single-run
#: tolerance (benchmarks/bench_simulate.py measures it).
MONTE_CARLO_TOLERANCE = 1e-6

# Ranges a perturbation must lie in: physically sensible, and far enough from the
# degenerate cases (no mass, no drag at all is allowed) to keep the integration meaningful.
MAX_SCALE = 100.0
MAX_CURRENT_M_S = 5.0
MAX_GAIN = 1e5
#: Most Monte-Carlo runs: the runs are flown in chunks and reduced on the fly, so memory
#: grows only by the ~20 numbers each run keeps (its draws and errors).
MAX_MONTE_CARLO_RUNS = 1_000_000
#: Runs integrated together as one batch (one chunk, one job for a worker). Fixed: a batch
#: shares its steps, so the chunks must not depend on the workers for the results to.
MONTE_CARLO_CHUNK_RUNS = 256
#: Runs (the first ones) whose samples the envelope plot's percentile bands are drawn from,
#: and the most pose values kept for them (6 × samples × runs; 32 MB of floats).
MONTE_CARLO_ENVELOPE_RUNS = 1000
MONTE_CARLO_ENVELOPE_VALUES = 1 << 22


@record
class SpreadBound(ValueRecord):
    """Default and largest value of one Monte-Carlo spread, in the unit the user gives it.

    Attributes
    ----------
    default, maximum : float
        In the command line's unit: degrees for an angle (``degrees``), else SI.
    degrees : bool
        The spread is an angle, held in radians by
        :class:`odinc.flight.montecarlo.MonteCarloSpread`.
    """

    default: float
    maximum: float
    degrees: bool = False

    @property
    def default_si(self) -> float:
        return math.radians(self.default) if self.degrees else self.default

    @property
    def maximum_si(self) -> float:
        return math.radians(self.maximum) if self.degrees else self.maximum


#: The spreads of :class:`odinc.flight.montecarlo.MonteCarloSpread`, by field name.
SPREADS = {
    "drag_log_sd": SpreadBound(0.2, 2.0),
    "added_mass_sd": SpreadBound(0.1, 1.0),
    "yaw_sd_rad": SpreadBound(3.0, 90.0, degrees=True),
    "current_sd_m_s": SpreadBound(0.05, 1.0),
}


@record
class UncertaintyPreset(ValueRecord):
    """One ``--uncertainty`` preset: every Monte-Carlo distribution at once (SI; the
    ``--mc-*`` options override one value at a time). The reasons are in
    :data:`UNCERTAINTY_REASONS` and docs/uncertainty.md.

    Attributes
    ----------
    drag_log_sd, added_mass_sd, yaw_sd_rad, current_sd_m_s : float
        The spreads of :class:`odinc.flight.montecarlo.MonteCarloSpread`.
    sensor_noise : bool
        Whether the loops' sensors carry their noise (``feedback.*.noise``).
    """

    drag_log_sd: float
    added_mass_sd: float
    yaw_sd_rad: float
    current_sd_m_s: float
    sensor_noise: bool = True


#: The presets of ``--uncertainty`` (default :data:`DEFAULT_UNCERTAINTY`, the paper's
#: conditions). One readable table; the reasons follow in :data:`UNCERTAINTY_REASONS`.
UNCERTAINTY_PRESETS = {
    #             drag log sd, added-mass sd, initial yaw sd,                current sd
    "pool": UncertaintyPreset(0.2, 0.1, math.atan(0.10 / 5.0) / 2.0, 0.005),
    "harbour": UncertaintyPreset(0.2, 0.1, math.radians(2.0), 0.10),
    "none": UncertaintyPreset(0.0, 0.0, 0.0, 0.0, sensor_noise=False),
}
DEFAULT_UNCERTAINTY = "pool"
UNCERTAINTY_REASONS = {
    "drag_log_sd": "the paper names drag as its main error (Sec. 4.1-4.3: D1 = 231 kg/m is "
                   "estimated for one surge at 0.17 m/s and used on every axis and speed); "
                   "+-20 % (1 sd of the log) in both presets",
    "added_mass_sd": "Table 1's 70 kg on every axis is the sphere's potential-flow value; the "
                     "mounts and thrusters break the symmetry: +-10 % per axis",
    "yaw_sd_rad": "pool: the mission frame is the vehicle's start (Sec. 4.2, yaw relative to "
                  "the start), aligned with the overhead camera's frame, which fixes positions "
                  "to +-10 cm over the 5 m legs: atan(0.10/5) = 1.15 deg taken as 2 sd (0.57 "
                  "deg); harbour: the start heading set against a hull from a boat, 2 deg",
    "current_sd_m_s": "pool: the diving well's residual circulation, 5 mm/s per horizontal "
                      "axis; harbour: a sheltered harbour's tidal current, 0.1 m/s per axis "
                      "(about 0.3 kn in all), with --current-m-s as its mean when known",
    "sensor_noise": "the loops' sensors as declared in feedback: (pressure 1 cm, IMU 0.1 deg, "
                    "gyro 0.05 deg/s; a fix as given); none: no noise",
}


def integrate_defaults() -> dict:
    """This table as ``integrate.defaults.NAME`` → :class:`odinc._defaults.Default`: each
    default and bound with the reason its comment above gives (``odinc.api.defaults()``).

    >>> integrate_defaults()["integrate.defaults.DEFAULT_TOLERANCE"].value
    3e-08
    """
    import sys

    from odinc._defaults import constants

    table = constants(sys.modules[__name__], "integrate.defaults")
    # the presets' reasons are a table of text, not defaults
    return {k: v for k, v in table.items() if "UNCERTAINTY_REASONS" not in k}
