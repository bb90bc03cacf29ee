"""The simulate stage: fly a compiled mission through the one model and compare with the plan.

:func:`fly` integrates the 6-DOF dynamics (:mod:`odinc.integrate.kernel`) under one of the
mission's controls (``continuous`` Eq. 15, ``pwc`` Eq. 18, ``thrusters`` T ζ) on a vehicle
perturbed the ways the paper explains its pool results (Section 4), and compares the
result with the plan (spec 6.2). Pure: no I/O (:mod:`odinc.report.flight_views` formats and
plots). The controls, samples and perturbations are described in docs/design/sim.md.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import numpy as np

from odinc._numeric import (
    CSV_TIME_RESOLUTION_S,
    euler_difference,
    merged_times,
    off_event_samples,
    readonly,
    sorted_unique,
)
from odinc._record import Record, record
from odinc.compiler.pipeline import CompiledMission, nominal_flight
from odinc.errors import InfeasibleError
from odinc.flight.compare import (
    CLEARANCE_STEP_S,
    Comparison,
    FlownSurvey,
    compare,
    flown_survey,
)
from odinc.flight.thruster_chain import OnboardChain, thruster_control
from odinc.integrate.controls import Control, PiecewiseLinearControl, SampledControl, YawPD
from odinc.integrate.defaults import (
    DEFAULT_TOLERANCE,
    MAX_CURRENT_M_S,
    MAX_GAIN,
    MAX_SCALE,
    SAMPLE_RATE_HZ,
)
from odinc.integrate.dop853 import IntegrationStats
from odinc.integrate.feedback import Feedback, LoopController, Reference
from odinc.integrate.kernel import simulate
from odinc.model.dynamics import VehicleModel

CONTROL_KINDS = ("continuous", "pwc", "thrusters")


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


@record
class Perturbation(Record):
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
    start_over_ground : bool
        In a current, start at rest over the ground (held there until released) instead
        of at rest relative to the water, where a vehicle that has been waiting in it is
        (the default; spec 2.1).
    feedback : odinc.integrate.feedback.Feedback or None
        ODIN's on-board loops tracking the reference (the nominal flight); None: open loop.
    """

    # Given as any array_like (the defaults too); arrays after __post_init__.
    drag_scale: np.ndarray = 1.0  # type: ignore[assignment]
    added_mass_scale: np.ndarray = 1.0  # type: ignore[assignment]
    yaw_offset_rad: float = 0.0
    current_earth_m_s: np.ndarray = (0.0, 0.0, 0.0)  # type: ignore[assignment]
    yaw_pd: tuple[float, float] | None = None
    start_over_ground: bool = False
    feedback: Feedback | None = None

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
                and self.yaw_pd is None and self.feedback is None)

    def model(self, nominal: VehicleModel) -> VehicleModel:
        """The flown vehicle: ``nominal`` with drag and added mass scaled."""
        return dataclasses.replace(
            nominal,
            drag=nominal.drag * self.drag_scale,
            added_mass_kg=nominal.added_mass_kg * self.added_mass_scale[:3],
            added_inertia_kg_m2=nominal.added_inertia_kg_m2 * self.added_mass_scale[3:],
        )




@record
class Flight(Record):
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
    method : str
        How the flown schedule was made (``impulse`` or ``shooting``).
    comparison : odinc.flight.compare.Comparison or None
        The flight against the plan on the plan's clock: leg ends, tracking, release.
    flown_survey : odinc.flight.compare.FlownSurvey or None
        With a bulb: the flown path's clearance and camera coverage.
    saturated_fraction : float or None
        With the on-board loops: the fraction of the flight during which the thrusters
        clipped the schedule plus the loops' wrench (None: open loop).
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
    method: str = "impulse"
    comparison: Comparison | None = None
    flown_survey: FlownSurvey | None = None
    saturated_fraction: float | None = None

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


def restart_times(compiled: CompiledMission) -> np.ndarray:
    """Every leg and flow boundary of the plan: where the Eq. 15 control may jump, (J,)."""
    times = {0.0, compiled.plan.duration_s}
    for leg in compiled.plan.legs:
        times |= {leg.t0_s, leg.t1_s}
        times |= {f.t0_s for f in leg.flows} | {f.t1_s for f in leg.flows}
    return np.array(sorted(times))




class MissionControl(NamedTuple):
    """The open-loop control of a flight and how long it is flown."""

    control: Control
    duration_s: float


def mission_controls(compiled: CompiledMission, control_kind: str) -> MissionControl:
    """The open-loop control of a kind and the flight's duration (s).

    The control is always computed on the nominal model (``compiled.model``).
    """
    if control_kind == "continuous":
        from odinc.compiler.schedule.continuous import mission_control

        function = functools.partial(mission_control, compiled.model, compiled.plan)
        return MissionControl(SampledControl(function, restart_times(compiled)),
                              compiled.plan.duration_s)
    if control_kind == "pwc":
        sched = compiled.schedule
        return MissionControl(PiecewiseLinearControl(sched.t_s, sched.wrench), sched.duration_s)
    if control_kind == "thrusters":
        return MissionControl(thruster_control(compiled), compiled.schedule.duration_s)
    raise ValueError(f"control_kind: expected one of {', '.join(CONTROL_KINDS)}, got {control_kind!r}")


def sample_times(compiled: CompiledMission, duration_s: float, rate_hz: float = SAMPLE_RATE_HZ) -> np.ndarray:
    """Comparison samples: ``rate_hz`` on [0, duration], every knot and leg end inside it,
    and the end itself, (S,)."""
    grid = np.arange(math.floor(duration_s * rate_hz) + 1) / rate_hz
    events = np.concatenate([compiled.schedule.t_s, [leg.t0_s for leg in compiled.plan.legs],
                             [leg.t1_s for leg in compiled.plan.legs], [duration_s]])
    events = sorted_unique(events[(events >= 0.0) & (events <= duration_s)])
    # A grid time within CSV_TIME_RESOLUTION_S of an event gives way to the event's exact
    # value (a knot is a restart of the integration, where the state is exact), so that no
    # two rows of the files print the same time.
    return merged_times(off_event_samples(grid[grid <= duration_s], events, CSV_TIME_RESOLUTION_S),
                        events)


def planned_pose(compiled: CompiledMission, t_s: np.ndarray) -> np.ndarray:
    """η (6, S) of the plan at times t (m, rad); after the plan, its final pose."""
    eta, _, _ = compiled.plan.sample(np.minimum(t_s, compiled.plan.duration_s))
    return eta


class StartPose(NamedTuple):
    """Where the flown vehicle starts: position (3,) m, attitude (3,) rad."""

    position_m: np.ndarray
    attitude_rad: np.ndarray


def start_pose(compiled: CompiledMission, perturbation: Perturbation) -> StartPose:
    """The pose the flown vehicle starts from: the plan's start, its yaw turned by the
    perturbation's offset (:meth:`odinc.compiler.plan.flows.Plan.start_pose`)."""
    return StartPose(*compiled.plan.start_pose(perturbation.yaw_offset_rad))


def start_velocity(attitude_rad: np.ndarray, current_earth_m_s: np.ndarray,
                   over_ground: bool = False) -> np.ndarray:
    """The body twist the flown vehicle starts with, (6,) or (6, K) for attitudes (3,) or
    (3, K) and currents (3,) or (3, K): at rest relative to the water, ν = Rᵀc, Ω = 0
    (spec 2.1), or at rest over the ground with ``over_ground``."""
    from odinc.model.kinematics import rotation_from_euler

    att = np.asarray(attitude_rad, dtype=float)
    c = np.asarray(current_earth_m_s, dtype=float)
    runs = max(att.shape[1] if att.ndim == 2 else 1, c.shape[1] if c.ndim == 2 else 1)
    out = np.zeros((6, runs))
    if not over_ground and np.any(c):
        a = np.broadcast_to(att.reshape(3, -1), (3, runs))
        cc = np.broadcast_to(c.reshape(3, -1), (3, runs))
        rot = rotation_from_euler(a)  # (3, 3, K)
        out[:3] = np.einsum("jik,jk->ik", rot.reshape(3, 3, runs), cc)
    return out[:, 0] if att.ndim == 1 and c.ndim == 1 else out


def _surface_note(t_s: np.ndarray, z_m: np.ndarray) -> tuple:
    """A note when the flown centre of gravity rises above the free surface
    (:func:`odinc.compiler.build.out_of_the_water`; the plan's own climb is a warning of the
    compile): the model flew it as if under water."""
    from odinc.compiler.build import out_of_the_water

    found = out_of_the_water(t_s, z_m)
    if found is None:
        return ()
    t, z = found
    note = (f"the flight rises {-z:.3g} m above the free surface (z = {z:.3g} m at t = "
            f"{t:.4g} s): the model flew it as if under water")
    return (note,)


def _notes(compiled: CompiledMission, perturbation: Perturbation, control_kind: str = "pwc") -> tuple:
    notes = []
    th, layout = compiled.thrusts, compiled.layout
    if control_kind == "thrusters" and th is not None and layout is not None:
        if layout.failed is not None and np.any(layout.failed):
            failed = ", ".join(n for n, f in zip(layout.names, layout.failed) if f)
            notes.append(f"failed thrusters produce nothing: {failed}")
        if len(th.saturation):
            names = ", ".join(dict.fromkeys(th.saturation.thruster_name))
            notes.append(f"thrusters saturate at {int(th.saturated.sum())} of {th.t_s.size} "
                         f"voltage rows ({names}); the flight has the thrust the curves give")
    elif th is not None and len(th.saturation):
        names = ", ".join(dict.fromkeys(th.saturation.thruster_name))
        # A shooting mission compiled without its fit (a continuous flight) has the Eq. 18
        # schedule's allocation: said so, since the fitted one may saturate otherwise.
        which = ("the Eq. 18 schedule (not fitted)" if compiled.shooting is None
                 and compiled.mission.discretise.method == "shooting" else "the schedule")
        notes.append(f"{which} saturates thrusters ({names}), which this {control_kind} "
                     "flight ignores; --control thrusters flies what they can give")
    if perturbation.yaw_pd is not None:
        t = np.linspace(0.0, compiled.plan.duration_s, 201)
        yaw = np.unwrap(planned_pose(compiled, t)[5])
        turn = float(np.degrees(yaw.max() - yaw.min()))
        if turn > 0.1:
            notes.append(f"the yaw PD loop holds the initial yaw, but the plan turns by "
                         f"{turn:.1f} deg: the loop fights the planned turn")
    settles = any(leg.settle_rotation is not None for leg in compiled.plan.legs)
    if settles and (control_kind == "continuous" or compiled.shooting is None):
        notes.append("a settle leg applies a constant hold wrench: open loop, the vehicle "
                     "only approaches its attitude")
    return tuple(notes)


def integration_failed(exc: Exception, control_kind: str) -> InfeasibleError:
    """The error of a flight whose integration failed (a RuntimeError of the kernel)."""
    return InfeasibleError(f"simulate: the {control_kind} flight could not be integrated: {exc}")


def onboard_chain(compiled: CompiledMission) -> OnboardChain:
    """The thrusters' chain the loops' wrench goes through (the schedule's allocation)."""
    method = compiled.thrusts.method if compiled.thrusts is not None else "pinv"
    return OnboardChain(compiled.layout, method)


def nominal_reference(compiled: CompiledMission, control_kind: str, t_s: np.ndarray) -> Reference:
    """The reference the loops track at times (U,): the nominal vehicle, open loop, in
    still water, flying the control (for ``pwc``: the uploaded schedule, NAME.reference.csv),
    at the single-run tolerance."""
    control, duration = mission_controls(compiled, control_kind)
    position, attitude = start_pose(compiled, Perturbation())
    t = np.asarray(t_s, dtype=float)
    try:
        run = simulate(compiled.model, control, duration, position, attitude, t)
    except RuntimeError as exc:
        raise integration_failed(exc, control_kind) from None
    from odinc.model.kinematics import quaternion_to_rotation

    rot = quaternion_to_rotation(run.quaternion)
    return Reference(
        t_s=readonly(t), position_m=readonly(run.position_m), rotation=readonly(rot),
        omega_rad_s=readonly(run.velocity[3:]),
        earth_velocity_m_s=readonly(np.einsum("ijk,jk->ik", rot, run.velocity[:3])),
    )


def reference_flight(compiled: CompiledMission, rate_hz: float):
    """``NAME.reference.csv`` (spec 6.1): the nominal flight of the uploaded schedule (pwc),
    on its clock, at ``rate_hz`` (k / rate over [0, duration] and the end): times (S,),
    poses (6, S) in m and rad, body twists (6, S) in m/s and rad/s. Flown at the single-run
    tolerance from the planned start (:func:`odinc.compiler.pipeline.nominal_flight`); the
    one ``compile_mission(reference=True)`` flew already when it is at this rate."""
    nominal = compiled.reference
    if nominal is None or nominal.rate_hz != rate_hz:
        try:
            nominal = nominal_flight(compiled.model, compiled.schedule, compiled.plan, rate_hz)
        except RuntimeError as exc:
            raise integration_failed(exc, "pwc") from None
    return nominal.t_s, nominal.pose, nominal.twist


@record
class ScheduleWrench(Record):
    """σ of an open-loop control at one time, (6,): what the loops' wrench adds to
    (a record, so that a Monte-Carlo chunk pickles for worker processes)."""

    control: Control

    def __call__(self, t: float) -> np.ndarray:
        return self.control.wrench(np.array([t]))[:, 0]


def schedule_wrench(control: Control) -> ScheduleWrench:
    """:class:`ScheduleWrench` of ``control``."""
    return ScheduleWrench(control)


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
        See docs/design/sim.md.
    perturbation : Perturbation, optional
        The nominal vehicle, open loop, in still water by default.
    rate_hz : float
        Rate of the comparison samples.
    rtol, atol : float
        The integrator's local tolerances (:data:`odinc.integrate.kernel.DEFAULT_TOLERANCE`).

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
    survey = compiled.survey
    # With a bulb, the flown clearance wants positions closer together than the samples.
    if survey is None:
        samples = t
    else:  # the comparison samples exactly, and a grid off them
        grid = np.arange(math.floor(duration / CLEARANCE_STEP_S) + 1) * CLEARANCE_STEP_S
        samples = sorted_unique(np.concatenate([t, off_event_samples(grid[grid <= duration], t)]))
    position, attitude = start_pose(compiled, p)
    yaw_pd = None if p.yaw_pd is None else YawPD(*p.yaw_pd, yaw_ref_rad=float(attitude[2]))
    loops = None
    if p.feedback is not None:
        # One flight is the centre of the distributions: the sensors without noise.
        updates = p.feedback.update_times(duration)
        loops = LoopController(p.feedback, nominal_reference(compiled, control_kind, updates),
                               np.array([p.yaw_offset_rad]), onboard_chain(compiled),
                               schedule_wrench(control), None, duration, record=True)
    try:
        run = simulate(p.model(compiled.model), control, duration, position, attitude, samples,
                       start_velocity=start_velocity(attitude, p.current_earth_m_s,
                                                     p.start_over_ground),
                       current_earth_m_s=p.current_earth_m_s, yaw_pd=yaw_pd, rtol=rtol, atol=atol,
                       loops=loops)
    except RuntimeError as exc:
        raise integration_failed(exc, control_kind) from None
    keep = np.searchsorted(samples, t)  # every comparison sample is one of the samples
    planned = planned_pose(compiled, t)
    simulated = np.concatenate([run.position_m[:, keep], run.attitude_rad[:, keep]])
    velocity = run.velocity[:, keep]
    clock = None if control_kind == "continuous" else compiled.eq18_schedule
    comparison = compare(compiled.plan, clock, t, simulated, velocity)
    flown = (None if survey is None else
             flown_survey(survey, samples, run.position_m, t, simulated))
    return Flight(
        control_kind=control_kind,
        perturbation=p,
        duration_s=float(duration),
        plan_duration_s=float(compiled.plan.duration_s),
        t_s=readonly(t),
        planned=readonly(planned),
        simulated=readonly(simulated),
        velocity=readonly(velocity),
        control=readonly(run.control[:, keep]),
        position_error_m=readonly(np.linalg.norm(simulated[:3] - planned[:3], axis=0)),
        attitude_error_rad=readonly(euler_difference(simulated[3:], planned[3:])),
        stats=run.stats,
        notes=_notes(compiled, p, control_kind) + _surface_note(t, simulated[2]),
        method=compiled.method,
        comparison=comparison,
        flown_survey=flown,
        saturated_fraction=None if loops is None else float(loops.saturated_s[0] / duration),
    )
