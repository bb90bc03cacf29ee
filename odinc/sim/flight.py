"""The simulate stage: fly a compiled mission through the one model and compare with the plan.

:func:`fly` integrates the 6-DOF dynamics (:mod:`odinc.sim.kernel`, DOP853 on
:func:`odinc.model.dynamics.forward_dynamics`, attitude as a quaternion, restarted at every
discontinuity of the control) under one of the mission's controls, on a vehicle that may
be perturbed the ways the paper explains its pool results (Section 4: drag errors, an
initial yaw offset, the open loop), and compares the result with the plan.
:func:`fly_monte_carlo` does the same for N randomly perturbed vehicles at once.
Everything here is pure: no I/O (:mod:`odinc.report.flight` formats and plots).

Controls (``control_kind``)
---------------------------
``continuous``
    The Eq. 15 control σ(t) of the plan (:func:`odinc.compiler.controls.mission_control`), over the
    plan's duration, restarted at every leg and flow boundary (where σ jumps). The
    integration stops at the plan's end: every leg ends at rest, so a hold afterwards
    would add nothing but time. A ``settle`` leg's control is its constant hold wrench,
    not an Eq. 15 control; the vehicle only approaches the settle's attitude.
``pwc``
    ODIN's upload schedule (the default): the knots of Eq. 18, linear in between, zero
    after the last knot; restarted at every knot, so each ramp is integrated exactly.
    The schedule lasts longer than the plan (the ramps), so it is flown to its end.
``thrusters``
    What the thrusters make of the voltage commands of ``NAME.thrusters.csv`` (spec 5):
    each thruster's voltage linear between the rows, through its curve
    (:meth:`odinc.model.thrusters.ThrusterCurve.thrust_from_voltage`, which holds the end
    thrust beyond the curve: saturation), failed thrusters zero, σ = T ζ. Between two
    rows a voltage crossing a breakpoint of its curve (the dead band's edges) bends the
    thrust, so those instants are restart times too; σ is then exactly linear between
    restarts (:func:`thruster_control`).

Comparison with the plan
------------------------
Samples at 10 Hz, plus every knot, every leg end and the end of the flight. The planned
pose at time t is :meth:`odinc.compiler.planning.Plan.sample` at the same t — the same clock, as
the paper's Figs. 9–11 draw them — and, after the plan's end, its final pose held.
Position error: the Euclidean distance. Attitude error: the largest absolute difference
of roll, pitch and yaw, each wrapped to ±180° (spec 6.2).

Perturbations
-------------
The plan and the controls are always those of the nominal mission; only the vehicle that
flies them changes: drag and added mass scaled (a perturbed copy of ``compiled.model``),
the start yaw rotated about the vertical, a constant earth-frame current (drag acts on
the velocity relative to the water), and ODIN's on-board yaw PD loop holding the yaw the
vehicle starts with ("ODIN does not have an on-board compass, so yaw angles ... are
measured relative to the yaw angle at the initialization ... This initial angle is what
the feedback controller is working to maintain", Sec. 4.2).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from odinc._numeric import sorted_unique
from odinc.model.dynamics import VehicleModel
from odinc.errors import InfeasibleError
from odinc.model.kinematics import euler_from_rotation
from odinc.compiler.pipeline import CompiledMission
from odinc.sim.kernel import (
    DEFAULT_TOLERANCE,
    IntegrationStats,
    PiecewiseLinearControl,
    SampledControl,
    YawPD,
    simulate,
    simulate_batch,
)

CONTROL_KINDS = ("continuous", "pwc", "thrusters")
#: Rate of the comparison samples, Hz (knots and leg ends are added).
SAMPLE_RATE_HZ = 10.0
#: Rate of a Monte Carlo's samples (its envelope and maximum errors), Hz, plus knots and
#: leg ends: each integration step with a sample inside costs three more evaluations of
#: the dynamics for the dense output, so the batch samples more sparsely than one flight.
MONTE_CARLO_SAMPLE_RATE_HZ = 2.0
#: The Monte Carlo's integrator tolerance (rtol = atol). A batch shares its steps, so it
#: is less accurate than one run at the same tolerance (odinc.sim.kernel); at 1e-6 the
#: final positions of 1000 perturbed Strategy Three runs agree with a 1e-11 batch to
#: 3e-6 m (median) and 1.1e-4 m (worst), four orders below the spreads reported, in
#: less than half the steps of the single-run tolerance (benchmarks/bench_simulate.py).
MONTE_CARLO_TOLERANCE = 1e-6
#: Sample times closer than this (s) are one sample.
_SAMPLE_MERGE_S = 1e-9

# Ranges a perturbation must lie in: physically sensible, and far enough from the
# degenerate cases (no mass, no drag at all is allowed) to keep the integration meaningful.
MAX_SCALE = 100.0
MAX_CURRENT_M_S = 5.0
MAX_GAIN = 1e5
MAX_MONTE_CARLO_RUNS = 10_000  # the batch keeps every run's samples: (13, S, K) floats


def _factors(value, name: str) -> np.ndarray:
    """A scale given as one number (all six components) or six, checked, (6,)."""
    a = np.array(value, dtype=float)
    if a.ndim == 0:
        a = np.full(6, float(a))
    if a.shape != (6,):
        raise ValueError(f"{name}: expected one factor or six, got {a.size}")
    if not np.all(np.isfinite(a)) or np.any(a < 0.0) or np.any(a > MAX_SCALE):
        raise ValueError(f"{name}: every factor must be finite and in [0, {MAX_SCALE:g}], got {a.tolist()}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Perturbation:
    """How the flown vehicle differs from the nominal one (the paper's error sources).

    Attributes
    ----------
    drag_scale : (6,)
        Factors on the quadratic drag coefficients D1–D6, each in [0, 100]; a single
        number applies to all six.
    added_mass_scale : (6,)
        Factors on the added masses M_f^u, M_f^v, M_f^w and the added inertias J_f^p,
        J_f^q, J_f^r, each in [0, 100]; a single number applies to all six. Unequal
        factors make the added mass anisotropic, and with it the Munk moment ν × Mν that
        turns a vehicle moving obliquely (a yaw disturbance).
    yaw_offset_rad : float
        Initial yaw error: the vehicle starts rotated by this about the earth vertical,
        |offset| ≤ π.
    current_earth_m_s : (3,)
        Constant water velocity in the earth frame (z down), each component ≤ 5 m/s.
    yaw_pd : (2,) or None
        ODIN's yaw PD loop (k_p in N·m/rad, k_d in N·m·s/rad), holding the initial yaw;
        None for the open loop.
    """

    drag_scale: np.ndarray = 1.0
    added_mass_scale: np.ndarray = 1.0
    yaw_offset_rad: float = 0.0
    current_earth_m_s: np.ndarray = (0.0, 0.0, 0.0)
    yaw_pd: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "drag_scale", _factors(self.drag_scale, "drag_scale"))
        object.__setattr__(self, "added_mass_scale", _factors(self.added_mass_scale, "added_mass_scale"))
        yaw = float(self.yaw_offset_rad)
        if not (math.isfinite(yaw) and abs(yaw) <= math.pi):
            raise ValueError(f"yaw_offset_rad: expected a finite angle within ±π, got {yaw:g}")
        object.__setattr__(self, "yaw_offset_rad", yaw)
        current = np.array(self.current_earth_m_s, dtype=float)
        if current.shape != (3,) or not np.all(np.isfinite(current)):
            raise ValueError(f"current_earth_m_s: expected three finite numbers, got {current}")
        if np.any(np.abs(current) > MAX_CURRENT_M_S):
            raise ValueError(f"current_earth_m_s: each component at most {MAX_CURRENT_M_S:g} m/s "
                             f"in magnitude, got {current.tolist()}")
        current.setflags(write=False)
        object.__setattr__(self, "current_earth_m_s", current)
        if self.yaw_pd is not None:
            gains = tuple(float(g) for g in self.yaw_pd)
            if len(gains) != 2 or not all(math.isfinite(g) and 0.0 <= g <= MAX_GAIN for g in gains):
                raise ValueError(f"yaw_pd: expected two gains KP, KD in [0, {MAX_GAIN:g}], got {self.yaw_pd}")
            object.__setattr__(self, "yaw_pd", gains)

    @property
    def is_nominal(self) -> bool:
        """True when the vehicle flown is the nominal one, open loop, in still water."""
        return (bool(np.all(self.drag_scale == 1.0)) and bool(np.all(self.added_mass_scale == 1.0))
                and self.yaw_offset_rad == 0.0 and not np.any(self.current_earth_m_s)
                and self.yaw_pd is None)

    def model(self, nominal: VehicleModel) -> VehicleModel:
        """The flown vehicle: ``nominal`` with drag and added mass scaled."""
        return dataclasses.replace(
            nominal,
            drag=nominal.drag * self.drag_scale,
            added_mass_kg=nominal.added_mass_kg * self.added_mass_scale[:3],
            added_inertia_kg_m2=nominal.added_inertia_kg_m2 * self.added_mass_scale[3:],
        )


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

    drag_log_sd: float = 0.2
    added_mass_sd: float = 0.1
    yaw_sd_rad: float = math.radians(3.0)
    current_sd_m_s: float = 0.05

    def __post_init__(self) -> None:
        for name, hi in (("drag_log_sd", 2.0), ("added_mass_sd", 1.0),
                         ("yaw_sd_rad", math.pi / 2), ("current_sd_m_s", 1.0)):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and 0.0 <= value <= hi):
                raise ValueError(f"{name}: expected a finite spread in [0, {hi:g}], got {value:g}")
            object.__setattr__(self, name, value)


@dataclass(frozen=True, eq=False)
class Flight:
    """One simulated flight compared with the plan.

    Attributes
    ----------
    control_kind : str
        ``continuous``, ``pwc`` or ``thrusters``.
    perturbation : Perturbation
    duration_s : float
        The flight lasts [0, duration_s]: the plan's duration (``continuous``) or the
        schedule's (``pwc``, ``thrusters``).
    plan_duration_s : float
    t_s : (S,)
        Sample times.
    planned : (6, S)
        Planned pose η = (x, y, z, φ, θ, ψ), m and rad; the final pose after the plan.
    simulated : (6, S)
        Simulated pose, same units.
    velocity : (6, S)
        Simulated body twist (u, v, w, p, q, r), m/s and rad/s.
    control : (6, S)
        σ applied (with the yaw PD moment, if any), N and N·m.
    position_error_m : (S,)
        |p_sim − p_plan|.
    attitude_error_rad : (3, S)
        φ, θ, ψ of the simulation minus those of the plan, wrapped to [−π, π).
    stats : IntegrationStats
    notes : tuple of str
        Things a user should know about this flight (e.g. a yaw loop fighting a planned
        turn).
    """

    control_kind: str
    perturbation: Perturbation
    duration_s: float
    plan_duration_s: float
    t_s: np.ndarray
    planned: np.ndarray
    simulated: np.ndarray
    velocity: np.ndarray
    control: np.ndarray
    position_error_m: np.ndarray
    attitude_error_rad: np.ndarray
    stats: IntegrationStats
    notes: tuple = ()

    @property
    def attitude_error_max_abs_rad(self) -> np.ndarray:
        """max(|Δφ|, |Δθ|, |Δψ|) per sample, (S,)."""
        return np.max(np.abs(self.attitude_error_rad), axis=0)

    @property
    def final_position_error_m(self) -> float:
        return float(self.position_error_m[-1])

    @property
    def final_attitude_error_rad(self) -> float:
        return float(self.attitude_error_max_abs_rad[-1])

    @property
    def max_position_error(self) -> tuple[float, float]:
        """(error m, time s) of the largest position error."""
        i = int(np.argmax(self.position_error_m))
        return float(self.position_error_m[i]), float(self.t_s[i])

    @property
    def max_attitude_error(self) -> tuple[float, float]:
        """(error rad, time s) of the largest attitude error."""
        e = self.attitude_error_max_abs_rad
        i = int(np.argmax(e))
        return float(e[i]), float(self.t_s[i])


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


PERCENTILES = (5.0, 50.0, 95.0)


def percentiles(values: np.ndarray) -> np.ndarray:
    """The 5th, 50th and 95th percentiles (linear interpolation), (3,)."""
    return np.percentile(np.asarray(values, dtype=float), PERCENTILES)


# ---------------------------------------------------------------------------------------


def _frozen(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [−π, π)."""
    return np.remainder(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


def restart_times(compiled: CompiledMission) -> np.ndarray:
    """Every leg and flow boundary of the plan: where the Eq. 15 control may jump, (J,)."""
    times = {0.0, compiled.plan.duration_s}
    for leg in compiled.plan.legs:
        times |= {leg.t0_s, leg.t1_s}
        times |= {f.t0_s for f in leg.flows} | {f.t1_s for f in leg.flows}
    return np.array(sorted(times))


def thruster_control(compiled: CompiledMission) -> PiecewiseLinearControl:
    """σ = T ζ(t) produced by the thrusters from the voltage rows of the thrust schedule.

    Each working thruster's voltage is linear between the rows (every knot and sample,
    ``compiled.thrusts.t_s``) and passes through its curve; failed thrusters produce
    nothing. The thrust, and so σ, is linear in time between consecutive instants of
    {rows} ∪ {times a voltage crosses a breakpoint of its curve}; σ is evaluated exactly
    there. Instants where σ does not bend (inside a plateau, every sample is one) are
    dropped, so they cost no restart of the integration.

    Returns
    -------
    PiecewiseLinearControl
        Knots at the bends of σ, (6, K) wrench, N and N·m.
    """
    layout, th = compiled.layout, compiled.thrusts
    if layout is None or th is None:
        raise ValueError("thrusters control: the compiled mission has no thrust schedule")
    t, volts = th.t_s, th.voltage_v
    dt = np.diff(t)
    times = [t]
    for i, curve in enumerate(layout.curves):
        if layout.failed[i]:
            continue
        va, vb = volts[i, :-1], volts[i, 1:]
        for corner in curve.voltage_v:
            crossing = (va - corner) * (vb - corner) < 0.0
            frac = (corner - va[crossing]) / (vb[crossing] - va[crossing])
            times.append(t[:-1][crossing] + frac * dt[crossing])
    tk = sorted_unique(np.concatenate(times))
    tk = tk[np.concatenate([[True], np.diff(tk) > _SAMPLE_MERGE_S])]
    thrust = np.zeros((layout.count, tk.size))
    for i, curve in enumerate(layout.curves):
        if not layout.failed[i]:
            thrust[i] = curve.thrust_from_voltage(np.interp(tk, t, volts[i]))
    wrench = layout.thrust_matrix @ thrust
    # Keep the ends and every knot where the slope of some component changes.
    slope = np.diff(wrench, axis=1) / np.diff(tk)
    bend = np.abs(np.diff(slope, axis=1)) > 1e-9 * (1.0 + np.abs(slope[:, 1:]) + np.abs(slope[:, :-1]))
    keep = np.concatenate([[True], np.any(bend, axis=0), [True]])
    return PiecewiseLinearControl(tk[keep], wrench[:, keep])


def mission_controls(compiled: CompiledMission, control_kind: str):
    """The open-loop control of a kind and the flight's duration (s).

    The control is always computed on the nominal model (``compiled.model``).
    """
    if control_kind == "continuous":
        from odinc.compiler.controls import mission_control

        function = functools.partial(mission_control, compiled.model, compiled.plan)
        return SampledControl(function, restart_times(compiled)), compiled.plan.duration_s
    if control_kind == "pwc":
        sched = compiled.schedule
        return PiecewiseLinearControl(sched.t_s, sched.wrench), sched.duration_s
    if control_kind == "thrusters":
        return thruster_control(compiled), compiled.schedule.duration_s
    raise ValueError(f"control_kind: expected one of {', '.join(CONTROL_KINDS)}, got {control_kind!r}")


def sample_times(compiled: CompiledMission, duration_s: float, rate_hz: float = SAMPLE_RATE_HZ) -> np.ndarray:
    """Comparison samples: ``rate_hz`` on [0, duration], every knot and leg end inside it,
    and the end itself, (S,)."""
    grid = np.arange(math.floor(duration_s * rate_hz) + 1) / rate_hz
    events = np.concatenate([compiled.schedule.t_s, [leg.t0_s for leg in compiled.plan.legs],
                             [leg.t1_s for leg in compiled.plan.legs], [duration_s]])
    events = sorted_unique(events[(events >= 0.0) & (events <= duration_s)])
    # A grid time within _SAMPLE_MERGE_S of an event gives way to the event's exact value
    # (a knot is a restart of the integration, where the state is exact).
    i = np.clip(np.searchsorted(events, grid), 1, events.size - 1)
    near = np.minimum(np.abs(grid - events[i - 1]), np.abs(grid - events[i])) <= _SAMPLE_MERGE_S
    t = sorted_unique(np.concatenate([grid[~near & (grid <= duration_s)], events]))
    keep = np.concatenate([[True], np.diff(t) > _SAMPLE_MERGE_S])
    return t[keep]


def planned_pose(compiled: CompiledMission, t_s: np.ndarray) -> np.ndarray:
    """η (6, S) of the plan at times t (m, rad); after the plan, its final pose."""
    eta, _, _ = compiled.plan.sample(np.minimum(t_s, compiled.plan.duration_s))
    return eta


def start_pose(compiled: CompiledMission, perturbation: Perturbation):
    """(position (3,), attitude (3,) rad) the flown vehicle starts from."""
    first = compiled.plan.legs[0]
    attitude = euler_from_rotation(first.start_rotation)
    # A rotation by δ about the earth vertical: Rz(δ) Rz(ψ) Ry(θ) Rx(φ) = Rz(ψ + δ) ...
    attitude[2] = wrap_angle(attitude[2] + perturbation.yaw_offset_rad)
    return np.array(first.start_position_m, dtype=float), attitude


def _notes(compiled: CompiledMission, perturbation: Perturbation, control_kind: str = "pwc") -> tuple:
    notes = []
    th, layout = compiled.thrusts, compiled.layout
    if control_kind == "thrusters" and th is not None and layout is not None:
        if np.any(layout.failed):
            failed = ", ".join(n for n, f in zip(layout.names, layout.failed) if f)
            notes.append(f"failed thrusters produce nothing: {failed}")
        if len(th.saturation):
            names = ", ".join(dict.fromkeys(th.saturation.thruster_name))
            notes.append(f"thrusters saturate at {int(th.saturated.sum())} of {th.t_s.size} "
                         f"voltage rows ({names}); the flight has the thrust the curves give")
    elif th is not None and len(th.saturation):
        names = ", ".join(dict.fromkeys(th.saturation.thruster_name))
        notes.append(f"the schedule saturates thrusters ({names}), which this {control_kind} "
                     "flight ignores; --control thrusters flies what they can give")
    if perturbation.yaw_pd is not None:
        t = np.linspace(0.0, compiled.plan.duration_s, 201)
        yaw = np.unwrap(planned_pose(compiled, t)[5])
        turn = float(np.degrees(yaw.max() - yaw.min()))
        if turn > 0.1:
            notes.append(f"the yaw PD loop holds the initial yaw, but the plan turns by "
                         f"{turn:.1f} deg: the loop fights the planned turn")
    if compiled.plan.legs and any(leg.settle_rotation is not None for leg in compiled.plan.legs):
        notes.append("a settle leg applies a constant hold wrench: open loop, the vehicle "
                     "only approaches its attitude")
    return tuple(notes)


def _integration_failed(exc: Exception, control_kind: str) -> InfeasibleError:
    return InfeasibleError(f"simulate: the {control_kind} flight could not be integrated: {exc}")


def fly(
    compiled: CompiledMission,
    control_kind: str = "pwc",
    perturbation: Perturbation | None = None,
    *,
    rate_hz: float = SAMPLE_RATE_HZ,
    rtol: float = DEFAULT_TOLERANCE,
    atol: float = DEFAULT_TOLERANCE,
) -> Flight:
    """Fly a compiled mission under one of its controls and compare with the plan.

    Parameters
    ----------
    compiled : CompiledMission
    control_kind : {"continuous", "pwc", "thrusters"}
        See the module docstring.
    perturbation : Perturbation, optional
        The nominal vehicle, open loop, in still water by default.
    rate_hz : float
        Rate of the comparison samples.
    rtol, atol : float
        The integrator's local tolerances (:data:`odinc.sim.kernel.DEFAULT_TOLERANCE`).

    Returns
    -------
    Flight

    Raises
    ------
    odinc.errors.InfeasibleError
        When the integration fails (a perturbed vehicle whose dynamics blow up).
    """
    p = Perturbation() if perturbation is None else perturbation
    control, duration = mission_controls(compiled, control_kind)
    t = sample_times(compiled, duration, rate_hz)
    position, attitude = start_pose(compiled, p)
    yaw_pd = None if p.yaw_pd is None else YawPD(*p.yaw_pd, yaw_ref_rad=float(attitude[2]))
    try:
        run = simulate(p.model(compiled.model), control, duration, position, attitude, t,
                       current_earth_m_s=p.current_earth_m_s, yaw_pd=yaw_pd, rtol=rtol, atol=atol)
    except RuntimeError as exc:
        raise _integration_failed(exc, control_kind) from None
    planned = planned_pose(compiled, t)
    simulated = np.concatenate([run.position_m, run.attitude_rad])
    return Flight(
        control_kind=control_kind,
        perturbation=p,
        duration_s=float(duration),
        plan_duration_s=float(compiled.plan.duration_s),
        t_s=_frozen(t),
        planned=_frozen(planned),
        simulated=_frozen(simulated),
        velocity=_frozen(run.velocity),
        control=_frozen(run.control),
        position_error_m=_frozen(np.linalg.norm(simulated[:3] - planned[:3], axis=0)),
        attitude_error_rad=_frozen(wrap_angle(simulated[3:] - planned[3:])),
        stats=run.stats,
        notes=_notes(compiled, p, control_kind),
    )


def batched_model(model: VehicleModel, runs: int, **fields) -> VehicleModel:
    """``model`` with a trailing run axis of length K on every parameter: ``fields`` give
    the batched values ((6, K) etc.), the others are repeated K times (every parameter
    must carry the axis for the sums of :mod:`odinc.model.dynamics` to broadcast)."""
    values = {}
    for f in dataclasses.fields(VehicleModel):
        if f.name == "restoring" or not f.init:
            continue
        a = fields.get(f.name)
        if a is None:
            a = np.repeat(np.asarray(getattr(model, f.name))[..., None], runs, axis=-1)
        values[f.name] = a
    return dataclasses.replace(model, **values)


def draw_perturbations(perturbation: Perturbation, spread: MonteCarloSpread, runs: int, seed: int) -> dict:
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
    nominal = fly(compiled, control_kind, p)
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
    try:
        batch = simulate_batch(models, control, duration, position, attitudes, t,
                               current_earth_m_s=draws["current_earth_m_s"], yaw_pd=yaw_pd,
                               rtol=rtol, atol=atol, workers=workers, progress=progress)
    except RuntimeError as exc:
        raise _integration_failed(exc, control_kind) from None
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
        drag_factor=_frozen(draws["drag_factor"]),
        added_mass_factor=_frozen(draws["added_mass_factor"]),
        yaw_offset_rad=_frozen(draws["yaw_offset_rad"]),
        current_earth_m_s=_frozen(draws["current_earth_m_s"]),
        t_s=_frozen(t),
        planned=_frozen(planned),
        simulated=_frozen(simulated),
        final_position_error_m=_frozen(np.linalg.norm(final[:3] - final_planned[:3], axis=0)),
        final_attitude_error_rad=_frozen(np.max(np.abs(wrap_angle(final[3:] - final_planned[3:])), axis=0)),
        max_position_error_m=_frozen(np.max(pos_err, axis=0)),
        max_attitude_error_rad=_frozen(np.max(att_err, axis=0)),
        stats=batch.stats,
    )
