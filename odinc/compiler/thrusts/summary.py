"""The thrust schedule's summaries (spec 5) without its per-sample arrays: saturation,
peaks, voltage margins and energy, reduced block by block over the samples.

``odinc check`` needs only these. A one-day leg has 864 001 samples at 10 Hz, and its
:class:`~odinc.compiler.thrusts.schedule.ThrustSchedule` holds a wrench, thrusts and
voltages at every one (about 160 MB, over 300 MB with the temporaries); here they exist
one block of :data:`BLOCK_SAMPLES` at a time. ``compile_mission(..., samples=False)``
gives a :class:`~odinc.compiler.pipeline.CompiledMission` with this summary and no
per-sample arrays.

What the blocks give, against the summary of the whole :class:`ThrustSchedule`
(:func:`summary_of`; tested in tests/unit/test_summary.py, the sample times in
tests/unit/test_thrusts_schedule.py): the same sample times
(bit for bit, :func:`~odinc.compiler.thrusts.schedule.sample_blocks`); the thrusts of a
column can differ by rounding (the BLAS product of a block of one column takes another
kernel: 4e-15 N seen), so the peaks, margins and saturation agree to that (1e-12 relative
in the tests; identical on the shipped missions); the energy sums the same trapezoid terms
in another order, 1e-12 relative.
"""

from __future__ import annotations

import numpy as np

from odinc._numeric import frozen
from odinc._record import Record, record
from odinc.compiler.schedule.plateaus import Schedule
from odinc.compiler.thrusts.allocation import SaturationReport, allocate, saturation
from odinc.compiler.thrusts.schedule import (
    ThrusterUsage,
    ThrustSchedule,
    actuator_disk_power_w,
    bounded_shortfall,
    merge_extremes,
    sample_blocks,
    trapezoid_terms_j,
    usage_extremes,
    usage_from_extremes,
)
from odinc.model.thrusters import ThrusterLayout, voltages

#: Regular samples per block of :func:`thrust_summary`: a block's wrench, thrusts and
#: voltages (0.5 MB each) stay in the cache. Measured on a one-day leg (CPU s of the
#: summary; the whole ThrustSchedule 0.55-0.69): 1 << 10: 1.35, 1 << 12: 0.65,
#: 1 << 13: 0.52-0.95, 1 << 15: 1.6, one block of all: 0.94.
BLOCK_SAMPLES = 1 << 13


@record
class ThrustSummary(Record):
    """What a :class:`~odinc.compiler.thrusts.schedule.ThrustSchedule` says about the
    thrusters over the whole schedule, without its per-sample arrays.

    Attributes
    ----------
    names : tuple of str, length n
    method : {"pinv", "bounded"}
    sample_count : int
        S, the rows of the schedule's samples (knots included,
        :func:`~odinc.compiler.thrusts.schedule.sample_times`).
    knot_count : int
    saturation : odinc.compiler.thrusts.allocation.SaturationReport
        As :attr:`ThrustSchedule.saturation`; ``sample_index`` indexes the S samples.
    saturation_t_s : (E,)
        The schedule time of each saturation entry's sample, s.
    usage : odinc.compiler.thrusts.schedule.ThrusterUsage
    energy_j : (n,)
        J (:func:`~odinc.compiler.thrusts.schedule.actuator_disk_energy_j`).
    """

    names: tuple
    method: str
    sample_count: int
    knot_count: int
    saturation: SaturationReport
    saturation_t_s: np.ndarray
    usage: ThrusterUsage
    energy_j: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "saturation_t_s", frozen(
            self.saturation_t_s, (len(self.saturation),), name="thrust summary: saturation_t_s"))
        object.__setattr__(self, "energy_j", frozen(
            self.energy_j, (len(self.names),), name="thrust summary: energy_j"))

    @property
    def saturated_sample_count(self) -> int:
        """The number of samples where some thruster saturates."""
        return int(np.unique(self.saturation.sample_index).size)

    @property
    def energy_total_j(self) -> float:
        """Σ of :attr:`energy_j`, J."""
        return float(np.sum(self.energy_j))


def summary_of(thrusts: ThrustSchedule) -> ThrustSummary:
    """The summary of a thrust schedule already computed (its own figures, unchanged)."""
    return ThrustSummary(
        names=thrusts.names, method=thrusts.method, sample_count=int(thrusts.t_s.size),
        knot_count=int(np.count_nonzero(thrusts.is_knot)), saturation=thrusts.saturation,
        saturation_t_s=thrusts.t_s[thrusts.saturation.sample_index], usage=thrusts.usage,
        energy_j=thrusts.energy_j)


def thrust_summary(layout: ThrusterLayout, schedule: Schedule, rate_hz: float,
                   method: str = "pinv", *, block_samples: int = BLOCK_SAMPLES) -> ThrustSummary:
    """:func:`summary_of` ``thrust_schedule(layout, schedule, rate_hz, method)``, computed
    over blocks of at most ``block_samples`` regular samples (and the knots among them):
    memory independent of the schedule's length.

    Per block: the sample times, the wrench, the allocation, the voltages; then the
    saturation entries (their sample numbers offset to the whole schedule's), the extremes
    of the usage (merged exactly), and the trapezoid terms of the energy, the interval
    across a block boundary from the last sample carried over. How close it is to the
    whole schedule's figures: the module's docstring.

    Parameters
    ----------
    layout, schedule, rate_hz, method
        As :func:`~odinc.compiler.thrusts.schedule.thrust_schedule`.
    block_samples : int
        ≥ 1.
    """
    n = layout.count
    reports: list[SaturationReport] = []
    times: list[np.ndarray] = []
    extremes = None
    energy = np.zeros(n)
    last_t: float | None = None
    last_power = np.zeros(n)
    count = knots = 0
    for start, t, is_knot in sample_blocks(schedule, rate_hz, block_samples):
        if not t.size:
            continue
        count, knots = start + t.size, knots + int(np.count_nonzero(is_knot))
        wrench = schedule.at(t)
        thrust = allocate(layout, wrench, method, first_sample=start)
        report = saturation(layout, thrust) if method == "pinv" else bounded_shortfall(
            layout, wrench, thrust)
        del wrench
        if len(report):
            times.append(t[report.sample_index])
            reports.append(_offset(report, start))
        extremes = merge_extremes(extremes, usage_extremes(layout, thrust, voltages(layout, thrust)))
        dt = np.diff(t if last_t is None else np.concatenate([[last_t], t]))
        for i in range(n):
            power = actuator_disk_power_w(thrust[i])
            if last_t is not None:
                power = np.concatenate([[last_power[i]], power])
            energy[i] += np.sum(trapezoid_terms_j(dt, power))
            last_power[i] = power[-1]
        last_t = float(t[-1])
    if extremes is None:
        raise ValueError("thrust summary: the schedule has no samples")
    return ThrustSummary(
        names=layout.names, method=method, sample_count=count, knot_count=knots,
        saturation=_concatenated(layout, reports), saturation_t_s=np.concatenate([[], *times]),
        usage=usage_from_extremes(layout, extremes), energy_j=energy)


def _offset(report: SaturationReport, start: int) -> SaturationReport:
    return SaturationReport(report.thruster_index, report.thruster_name,
                            report.sample_index + start, report.thrust_n,
                            report.thrust_min_n, report.thrust_max_n)


def _concatenated(layout: ThrusterLayout, reports: list[SaturationReport]) -> SaturationReport:
    """The blocks' reports, in order (each chronological, so the whole is)."""
    if not reports:
        return saturation(layout, np.zeros((layout.count, 0)))
    if len(reports) == 1:
        return reports[0]
    return SaturationReport(
        thruster_index=np.concatenate([r.thruster_index for r in reports]),
        thruster_name=tuple(name for r in reports for name in r.thruster_name),
        sample_index=np.concatenate([r.sample_index for r in reports]),
        thrust_n=np.concatenate([r.thrust_n for r in reports]),
        thrust_min_n=np.concatenate([r.thrust_min_n for r in reports]),
        thrust_max_n=np.concatenate([r.thrust_max_n for r in reports]))
