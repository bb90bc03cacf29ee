"""The thrust schedule (spec 5): the upload schedule's wrench at every knot and every
1/``sample_rate_hz``, allocated to the thrusters (Algorithm 1 steps 7–8, done at the desk),
with voltages, saturation, peaks, voltage margins and the actuator-disk energy proxy.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from odinc._numeric import CSV_TIME_RESOLUTION_S, NamedRows, frozen, off_event_samples
from odinc._record import Record, record
from odinc.compiler.schedule.plateaus import Schedule
from odinc.compiler.thrusts.allocation import (
    REACH_TOLERANCE,
    SaturationReport,
    allocate,
    allocate_pinv,
    saturation,
    wrench_residual,
)
from odinc.model.thrusters import ThrusterLayout, as_columns, voltages

#: Density of sea water, kg/m³, for the actuator-disk energy proxy.
SEAWATER_DENSITY_KG_M3 = 1025.0

#: Propeller (actuator-disk) diameter, m. **Provisional**: ODIN's Tecnadyne thrusters'
#: propeller size is not given by the paper; 0.1 m is a placeholder of the right class.
PROVISIONAL_DISK_DIAMETER_M = 0.1


def sample_times(schedule: Schedule, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """The times at which the thrusters are computed: every knot and every k / rate.

    Spec 5: "at every knot and every sample (1/sample_rate_hz)". The samples are
    k / ``rate_hz`` for k = 0, 1, … up to the schedule's duration; a sample within
    :data:`~odinc._numeric.CSV_TIME_RESOLUTION_S` of a knot is that knot (one row, the knot's
    time: no two rows print the same time).

    Parameters
    ----------
    rate_hz : float
        ``discretise.sample_rate_hz``, > 0.

    Returns
    -------
    t_s : (S,)
        Strictly increasing, from 0 to the schedule's duration.
    is_knot : (S,) bool
        True where the time is a knot of the schedule.
    """
    knots = np.asarray(schedule.t_s, dtype=float)
    count = math.floor(schedule.duration_s * rate_hz + 1e-9) + 1
    samples = off_event_samples(np.arange(count) / rate_hz, knots, CSV_TIME_RESOLUTION_S)
    t = np.concatenate([knots, samples])
    is_knot = np.concatenate([np.ones(knots.size, bool), np.zeros(samples.size, bool)])
    order = np.argsort(t, kind="stable")
    return t[order], is_knot[order]


def sample_blocks(schedule: Schedule, rate_hz: float, block_samples: int):
    """:func:`sample_times` in consecutive blocks of at most ``block_samples`` regular
    samples (plus the knots among them), for reductions that never hold all of them.

    Block j covers the samples k / rate for j·B ≤ k < (j + 1)·B and the knots from the
    first of those times up to the next block's first (the last block: every knot left).
    Concatenated, the blocks are :func:`sample_times` exactly: its samples are the same
    quotients k / rate, and a sort of distinct times (a sample that close to a knot is
    dropped) does not depend on where the array is cut. A block may be empty.

    Yields
    ------
    start : int
        Index in :func:`sample_times`'s arrays of the block's first row.
    t_s : (B',)
    is_knot : (B',) bool
    """
    if block_samples < 1:
        raise ValueError(f"block_samples must be >= 1, got {block_samples}")
    knots = np.asarray(schedule.t_s, dtype=float)
    count = math.floor(schedule.duration_s * rate_hz + 1e-9) + 1
    start = low = 0
    for k0 in range(0, count, block_samples):
        k1 = min(k0 + block_samples, count)
        high = knots.size if k1 == count else int(np.searchsorted(knots, k1 / rate_hz, side="left"))
        samples = off_event_samples(np.arange(k0, k1) / rate_hz, knots, CSV_TIME_RESOLUTION_S)
        t = np.concatenate([knots[low:high], samples])
        is_knot = np.concatenate([np.ones(high - low, bool), np.zeros(samples.size, bool)])
        order = np.argsort(t, kind="stable")
        yield start, t[order], is_knot[order]
        start += t.size
        low = high


@record
class ThrustSchedule(Record):
    """Thrusts and voltages of every thruster at the knots and samples of a schedule.

    Attributes
    ----------
    names : tuple of str, length n
        Thruster names, in the order of the rows below.
    method : {"pinv", "bounded"}
        The allocation used.
    t_s : (S,)
        Schedule times, s: the knots and every 1/``sample_rate_hz`` (:func:`sample_times`).
    is_knot : (S,) bool
    wrench : (6, S)
        The schedule's wrench there (linear between knots), N and N·m, body frame.
    thrust_n : (n, S)
        The allocated thrusts, N. Under ``pinv`` these are what ODIN commands and may lie
        outside a curve's range (saturation); under ``bounded`` they never do.
    voltage_v : (n, S)
        The voltage commands through each curve's inverse, V (the dead band gives 0 V;
        a thrust beyond the range gives the end voltage).
    saturation : odinc.compiler.thrusts.allocation.SaturationReport
        Every (thruster, sample) outside its range; ``sample_index`` indexes ``t_s``.
        Under ``bounded``: the samples whose wrench no thrusts within the ranges realise,
        with the minimum-norm (pinv) thrusts they would need.
    usage : ThrusterUsage
        Peak thrust, peak voltage and voltage margin of each thruster.
    energy_j : (n,)
        Actuator-disk energy proxy of each thruster over the schedule, J
        (:func:`actuator_disk_energy_j`).
    """

    names: tuple
    method: str
    t_s: np.ndarray
    is_knot: np.ndarray
    wrench: np.ndarray
    thrust_n: np.ndarray
    voltage_v: np.ndarray
    saturation: SaturationReport
    usage: ThrusterUsage
    energy_j: np.ndarray

    def __post_init__(self) -> None:
        n, s = len(self.names), np.shape(self.t_s)[0]
        for name, shape, dtype in (("t_s", (s,), float), ("is_knot", (s,), bool),
                                   ("wrench", (6, s), float), ("thrust_n", (n, s), float),
                                   ("voltage_v", (n, s), float), ("energy_j", (n,), float)):
            arr = frozen(getattr(self, name), shape, name=f"thrust schedule: {name}", dtype=dtype,
                         reuse_readonly=True)  # thrust_schedule's arrays: frozen, not copied
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def saturated(self) -> np.ndarray:
        """(S,) bool: True at the samples where some thruster saturates."""
        mask = np.zeros(self.t_s.size, dtype=bool)
        mask[self.saturation.sample_index] = True
        return mask

    @property
    def energy_total_j(self) -> float:
        """Σ of :attr:`energy_j`, J."""
        return float(np.sum(self.energy_j))


def thrust_schedule(layout: ThrusterLayout, schedule: Schedule, rate_hz: float,
                    method: str = "pinv") -> ThrustSchedule:
    """Allocate a schedule to the thrusters at its knots and samples (spec 5).

    Pure and vectorised over the samples (``bounded`` solves a small problem per sample
    whose minimum-norm thrusts leave a range).

    Parameters
    ----------
    layout : ThrusterLayout
        With its failed thrusters (they get exactly 0 N).
    schedule : Schedule
    rate_hz : float
        ``discretise.sample_rate_hz``.
    method : {"pinv", "bounded"}

    Returns
    -------
    ThrustSchedule
    """
    t, is_knot = sample_times(schedule, rate_hz)
    wrench = schedule.at(t)
    thrust = allocate(layout, wrench, method)
    if method == "pinv":
        report = saturation(layout, thrust)
    else:
        report = bounded_shortfall(layout, wrench, thrust)
    volt = voltages(layout, thrust)
    for arr in (t, is_knot, wrench, thrust, volt):  # handed to the ThrustSchedule uncopied
        arr.setflags(write=False)
    return ThrustSchedule(
        names=layout.names, method=method, t_s=t, is_knot=is_knot, wrench=wrench,
        thrust_n=thrust, voltage_v=volt, saturation=report,
        usage=thruster_usage(layout, thrust, volt), energy_j=actuator_disk_energy_j(t, thrust),
    )


def bounded_shortfall(layout: ThrusterLayout, wrench: np.ndarray, thrust: np.ndarray):
    """Saturation under ``bounded``: the samples whose wrench the bounded thrusts miss by
    more than :data:`REACH_TOLERANCE`, listed with the minimum-norm thrusts that would
    realise it (at least one of them is outside its range, or bounded would have hit)."""
    miss = np.abs(wrench_residual(layout, thrust, wrench)) > REACH_TOLERANCE
    short = np.flatnonzero(np.any(miss, axis=0))
    requested = saturation(layout, allocate_pinv(layout, wrench[:, short]))
    return replace(requested, sample_index=short[requested.sample_index])


@record
class ThrusterUsage(NamedRows):
    """How hard each thruster works over a schedule, and its voltage headroom.

    Attributes
    ----------
    names : tuple of str, length n
    peak_thrust_n : (n,)
        max over samples of |ζ_i|, N (requested, so it may exceed the range).
    peak_voltage_v : (n,)
        The commanded voltage farthest from the idle voltage v0 = V(0 N), signed, V.
    margin_v : (n,)
        Distance of the commanded voltages from the nearer end of the curve's branches, V:
        min(V_max − max_k V_ik, min_k V_ik − V_min) over the branches the curve has (a
        branch exists when its end voltage differs from v0), V_max and V_min the voltages
        commanded for the end thrusts (the range's end voltages, or where a flat end
        starts). 0 where a thruster was driven to a limit (saturated or exactly at it).
    margin_fraction : (n,)
        The same per branch as a fraction of that branch's range, (voltage_max_v −
        max_k V_ik)/(voltage_max_v − v0) and (min_k V_ik − voltage_min_v)/(v0 −
        voltage_min_v), the smaller of the two: 1 for an idle thruster, 0 at a limit.
    """

    WHAT = "thruster usage"

    names: tuple[str, ...]
    peak_thrust_n: np.ndarray
    peak_voltage_v: np.ndarray
    margin_v: np.ndarray
    margin_fraction: np.ndarray


def thruster_usage(layout: ThrusterLayout, thrust_n, voltage_v=None) -> ThrusterUsage:
    """Peak thrust, peak voltage and voltage margin of every thruster over the samples.

    Parameters
    ----------
    thrust_n : (n, K) or (n,)
        N, K ≥ 1.
    voltage_v : (n, K), optional
        ``voltages(layout, thrust_n)`` when the caller has it (not computed again).

    Returns
    -------
    ThrusterUsage
    """
    thrust, _ = as_columns(thrust_n, layout.count, "thrust_n")
    if thrust.shape[1] == 0:
        raise ValueError("thruster usage: needs at least one sample, got K = 0")
    volt = voltages(layout, thrust) if voltage_v is None else np.asarray(voltage_v).reshape(thrust.shape)
    return usage_from_extremes(layout, usage_extremes(layout, thrust, volt))


def usage_extremes(layout: ThrusterLayout, thrust_n: np.ndarray, voltage_v: np.ndarray) -> np.ndarray:
    """What :class:`ThrusterUsage` needs of some samples, per thruster, (5, n): max |ζ|,
    max V, min V, the voltage farthest from the idle one (the first such sample) and its
    distance. Row by row: no temporary of the samples' whole size.

    Parameters
    ----------
    thrust_n, voltage_v : (n, K), K ≥ 1
    """
    out = np.empty((5, layout.count))
    for i, curve in enumerate(layout.curves):
        idle = curve.idle_voltage_v
        offset = np.abs(voltage_v[i] - idle)
        k = int(np.argmax(offset))
        out[:, i] = (np.max(np.abs(thrust_n[i])), np.max(voltage_v[i]), np.min(voltage_v[i]),
                     voltage_v[i, k], offset[k])
    return out


def merge_extremes(first: np.ndarray | None, later: np.ndarray) -> np.ndarray:
    """:func:`usage_extremes` of two consecutive runs of samples from theirs (exact: maxima,
    minima, and the earlier sample on a tie of the distance from idle)."""
    if first is None:
        return later
    out = np.empty_like(first)
    out[0] = np.maximum(first[0], later[0])
    out[1] = np.maximum(first[1], later[1])
    out[2] = np.minimum(first[2], later[2])
    farther = later[4] > first[4]
    out[3] = np.where(farther, later[3], first[3])
    out[4] = np.where(farther, later[4], first[4])
    return out


def usage_from_extremes(layout: ThrusterLayout, extremes: np.ndarray) -> ThrusterUsage:
    """:class:`ThrusterUsage` from :func:`usage_extremes` (5, n) of all the samples."""
    n = layout.count
    margin_v = np.empty(n)
    fraction = np.empty(n)
    for i, curve in enumerate(layout.curves):
        idle = curve.idle_voltage_v
        margins, fractions = [], []
        # A branch ends where its thrust does: at the end of the range, or where a flat end
        # starts (the voltage commanded there; beyond it nothing more comes). The range's
        # own end voltage left a saturated thruster 1 V of "margin" on a curve flat from
        # 4 V to 5 V (found by an attack).
        high_v, low_v = curve.voltage_from_thrust([curve.thrust_max_n, curve.thrust_min_n])
        if high_v > idle:
            top = max(float(extremes[1, i]), idle)
            margins.append(float(high_v) - top)
            fractions.append((float(high_v) - top) / (float(high_v) - idle))
        if low_v < idle:
            bottom = min(float(extremes[2, i]), idle)
            margins.append(bottom - float(low_v))
            fractions.append((bottom - float(low_v)) / (idle - float(low_v)))
        margin_v[i] = min(margins) if margins else 0.0
        fraction[i] = min(fractions) if fractions else 0.0
    return ThrusterUsage(
        names=layout.names,
        peak_thrust_n=extremes[0].copy(),
        peak_voltage_v=extremes[3].copy(),
        margin_v=margin_v,
        margin_fraction=fraction,
    )


# --------------------------------------------------------------------------------------
# Energy proxy
# --------------------------------------------------------------------------------------


def actuator_disk_power_w(
    thrust_n,
    disk_diameter_m: float = PROVISIONAL_DISK_DIAMETER_M,
    water_density_kg_m3: float = SEAWATER_DENSITY_KG_M3,
) -> np.ndarray:
    """Ideal actuator-disk power of each thrust: P = |ζ|^{3/2} / √(2 ρ A), W.

    Momentum theory of an ideal propeller at zero advance speed (bollard pull): a disk
    of area A = π D²/4 producing thrust ζ in water of density ρ accelerates it to the
    far-wake speed √(2|ζ|/(ρA)) and needs the induced power |ζ|^{3/2}/√(2ρA). It is a
    lower bound on the shaft power (no blade, swirl or motor losses; the vehicle's own
    speed ignored), same for forward and reverse thrust. The paper models no electrical
    energy, so this is a proxy for comparing schedules, not a battery prediction.

    Parameters
    ----------
    thrust_n : array_like, any shape
        N.
    disk_diameter_m : float
        Propeller diameter D, m. Default :data:`PROVISIONAL_DISK_DIAMETER_M` (0.1 m,
        provisional).
    water_density_kg_m3 : float
        ρ, default 1025 kg/m³ (sea water).

    Returns
    -------
    ndarray, the shape of ``thrust_n``
        W.
    """
    if not disk_diameter_m > 0.0:
        raise ValueError(f"disk_diameter_m must be > 0 m, got {disk_diameter_m}")
    if not water_density_kg_m3 > 0.0:
        raise ValueError(f"water_density_kg_m3 must be > 0 kg/m³, got {water_density_kg_m3}")
    area_m2 = np.pi * disk_diameter_m**2 / 4.0
    power = np.abs(np.asarray(thrust_n, dtype=float))  # in place below: one array of the input's size
    power **= 1.5
    power /= np.sqrt(2.0 * water_density_kg_m3 * area_m2)
    return power


def actuator_disk_energy_j(
    t_s,
    thrust_n,
    disk_diameter_m: float = PROVISIONAL_DISK_DIAMETER_M,
    water_density_kg_m3: float = SEAWATER_DENSITY_KG_M3,
) -> np.ndarray:
    """Energy proxy per thruster: E_i = ∫ |ζ_i(t)|^{3/2} / √(2 ρ A) dt, J.

    The integrand is :func:`actuator_disk_power_w` (ideal actuator-disk power at zero
    advance speed, A = π D²/4); the integral is the trapezoid rule over the given
    samples, E_i = Σ_k (t_{k+1} − t_k) (P_ik + P_i,k+1)/2. Since P is not linear in t
    between samples of a linearly interpolated thrust, the estimate is only as good as
    the sampling (exact for piecewise-constant thrust sampled at both ends of every
    plateau).

    Parameters
    ----------
    t_s : (K,)
        Sample times, s, non-decreasing (a repeated time is a zero-length interval).
    thrust_n : (n, K)
        N.
    disk_diameter_m, water_density_kg_m3 : float
        See :func:`actuator_disk_power_w`; the default diameter is provisional.

    Returns
    -------
    (n,)
        J.
    """
    t = np.asarray(t_s, dtype=float)
    thrust = np.asarray(thrust_n, dtype=float)
    if t.ndim != 1 or thrust.ndim != 2 or thrust.shape[1] != t.shape[0]:
        raise ValueError(
            f"energy: expected t_s (K,) and thrust_n (n, K), got {t.shape} and {thrust.shape}"
        )
    if not np.all(np.isfinite(t)):
        raise ValueError("energy: t_s must be finite")
    dt = np.diff(t)
    if np.any(dt < 0.0):
        i = int(np.argmax(dt < 0.0))
        raise ValueError(
            f"energy: t_s must be non-decreasing, but t_s[{i}] = {t[i]} s is followed by "
            f"t_s[{i + 1}] = {t[i + 1]} s"
        )
    return np.array([np.sum(trapezoid_terms_j(dt, actuator_disk_power_w(
        row, disk_diameter_m, water_density_kg_m3))) for row in thrust]).reshape(thrust.shape[0])


def trapezoid_terms_j(dt_s: np.ndarray, power_w: np.ndarray) -> np.ndarray:
    """The trapezoid rule's terms 0.5 (P_k + P_k+1) dt_k, J, of one thruster's power
    (K,) at samples dt_s (K − 1,) apart, in place (one array of K − 1). Summed per
    thruster, in :func:`actuator_disk_energy_j` and block by block in
    :func:`odinc.compiler.thrusts.summary.thrust_summary`."""
    terms = power_w[1:] + power_w[:-1]
    terms *= 0.5
    terms *= dt_s
    return terms
