"""Mission → records, the file boundary of the compiler: the SI vehicle model (spec 3.1, the
paper's Table 1 with overrides), the thruster layout (spec 3.2) and plausibility notes on
them, the resolved bulb and camera of a survey, and the mission's legs and keys as
:mod:`odinc.compiler.legs` records (:func:`mission_record`), built from a validated
mission. The compiler's stages get these records, not the mission's pydantic models: this is
the only compiler module that reads them (docs/design/layout.md, "The file boundary").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import TYPE_CHECKING, Any

import numpy as np

from odinc.compiler.legs import MOTION_LEG_RECORDS, Discretisation, MissionRecord
from odinc.errors import FieldPath, MissionError, Problem
from odinc.mission.presets import THRUSTER_PRESETS
from odinc.mission.schema import Mission
from odinc.model.dynamics import VehicleModel
from odinc.model.thrusters import ThrusterCurve, ThrusterLayout

if TYPE_CHECKING:
    from odinc.compiler.legs import LegRecord
    from odinc.compiler.survey.legs import SurveySetup

STANDARD_GRAVITY_M_S2 = 9.80665


def vehicle_model(mission: Mission) -> VehicleModel:
    """The SI vehicle model of a mission (preset with overrides; spec 3.1)."""
    v = mission.vehicle.resolved()
    return VehicleModel(
        mass_kg=v["mass_kg"],
        added_mass_kg=v["added_mass_kg"],
        inertia_kg_m2=v["inertia_kg_m2"],
        added_inertia_kg_m2=v["added_inertia_kg_m2"],
        drag=v["drag"],
        weight_n=v["weight_n"],
        buoyancy_n=v["buoyancy_n"],
        cg_m=v["cg_m"],
        cb_m=v["cb_m"],
        restoring=mission.restoring == "compensate",
    )


#: Thruster layouts by preset name (spec 3.2); names and builders in odinc.mission.presets.
THRUSTER_LAYOUTS = {name: preset.layout for name, preset in THRUSTER_PRESETS.items()}


def thruster_layout(mission: Mission) -> ThrusterLayout:
    """The mission's thrusters (spec 3.2): the preset's list, or ``units`` in its place,
    with the thrusters named in ``failed:`` and those with ``failed: true`` failed.

    The allocation method and the ``auto`` margin stay in ``mission.thrusters``.

    Raises
    ------
    odinc.errors.MissionError
        At ``thrusters`` (or ``thrusters.units``) if the kernel refuses the layout; the
        schema checks what it can first, so this is a last line of defence.
    """
    spec = mission.thrusters
    where = ("thrusters",) if spec.units is None else ("thrusters", "units")
    try:
        if spec.units is None:
            if spec.preset is None:  # refused by ThrustersSpec: a preset or units
                raise ValueError("thrusters: give a preset or a list of units")
            layout = THRUSTER_LAYOUTS[spec.preset]()
        else:
            units = spec.units
            layout = ThrusterLayout(
                names=tuple(u.name for u in units),
                position_m=np.array([u.position_m for u in units], dtype=float).T,
                direction=np.array([u.direction for u in units], dtype=float).T,
                curves=tuple(ThrusterCurve(np.array(u.curve.voltage_v, dtype=float),
                                           np.array(u.curve.thrust_n, dtype=float)) for u in units),
                failed=np.array([u.failed for u in units], dtype=bool),
            )
        return layout.with_failed(spec.failed) if spec.failed else layout
    except ValueError as exc:
        raise MissionError(Problem(where, str(exc))) from None


def model_warnings(mission: Mission, model: VehicleModel) -> list[str]:
    """Plausibility notes on a valid model that a user may want to hear about."""
    notes = []
    expected = float(model.mass_kg) * STANDARD_GRAVITY_M_S2
    if abs(float(model.weight_n) - expected) > 0.05 * expected:
        notes.append(
            f"vehicle.weight_n = {float(model.weight_n):g} N differs by more than 5 % from "
            f"mass_kg · g = {expected:.1f} N; override both together"
        )
    net = float(model.buoyancy_n - model.weight_n)
    if abs(net) > 0.05 * float(model.weight_n):
        notes.append(f"net buoyancy {net:+.1f} N is over 5 % of the weight: check weight_n/buoyancy_n")
    return notes + idle_key_warnings(mission)


#: The keys of ``discretise:`` that only the shooting fit reads.
SHOOTING_KEYS = ("max_plateau_s", "track_path", "max_path_deviation_m", "max_attitude_deviation_deg")


def idle_key_warnings(mission: Mission) -> list[str]:
    """Keys the mission gives that nothing reads in it (found by an attack: accepted without
    a word): the shooting fit's under ``method: impulse`` (``--method shooting`` would read
    them: a note, not an error), and ``thrusters.margin`` without a ``duration_s: auto`` leg,
    the only thing it bounds (nor ``lost_dof: replan`` with a failed thruster, whose
    inserted pieces are ``auto``)."""
    from odinc.mission.limits import auto_legs

    notes = []
    d = mission.discretise
    given = [k for k in SHOOTING_KEYS if k in d.model_fields_set]
    if d.method == "impulse" and given:
        keys = ", ".join(f"discretise.{k}" for k in given)
        notes.append(f"{keys}: read by the shooting fit only; with method impulse "
                     f"{'they do' if len(given) > 1 else 'it does'} nothing")
    replans = mission.lost_dof == "replan" and bool(mission.thrusters.failed)  # auto pieces
    if ("margin" in mission.thrusters.model_fields_set and not replans
            and not list(auto_legs(mission.legs))):
        notes.append("thrusters.margin bounds the durations of duration_s: auto legs only, and "
                     "this mission has none: it does nothing")
    return notes


#: How far above the free surface (m) the centre may rise before a note says so: a mission
#: starts there by default (z = 0), where an open-loop flight's pitch and heave stray by
#: millimetres; a sign slip in a climb is metres.
SURFACE_TOLERANCE_M = 0.01

#: The most samples of the plan :func:`surface_warnings` looks at (every 0.1 s, and every
#: leg's ends and middle, up to a mission of this many tenths of a second).
SURFACE_SAMPLES = 20_000


def out_of_the_water(t_s: np.ndarray, z_m: np.ndarray) -> tuple[float, float] | None:
    """The time and depth (s, m) of the highest of the centre's depths ``z_m`` (at times
    ``t_s``) when it is more than :data:`SURFACE_TOLERANCE_M` above the free surface (the
    earth frame's origin is on it, z down: spec 1), else None. The plan's warning
    (:func:`surface_warnings`) and the flight's note (odinc.flight.fly) both ask it."""
    i = int(np.argmin(z_m))
    if z_m[i] >= -SURFACE_TOLERANCE_M:
        return None
    return float(t_s[i]), float(z_m[i])


def surface_warnings(plan) -> list[str]:
    """A note when the planned centre of gravity rises above the free surface
    (:func:`out_of_the_water`): the model (buoyancy, added mass, drag) holds only under
    water, and a climb out of it is most often a sign slip in a ``delta_m`` meant to go
    down. The plan is sampled every 0.1 s (coarser beyond :data:`SURFACE_SAMPLES`) and at
    every leg's ends and middle."""
    ends = np.array([[leg.t0_s, 0.5 * (leg.t0_s + leg.t1_s), leg.t1_s] for leg in plan.legs])
    step = max(0.1, plan.duration_s / SURFACE_SAMPLES)
    t = np.union1d(np.arange(0.0, plan.duration_s, step), ends.ravel())
    found = out_of_the_water(t, plan.sample(t)[0][2])
    if found is None:
        return []
    t_s, z_m = found
    note = (f"the plan rises {-z_m:.3g} m above the free surface (z = {z_m:.3g} m at t = "
            f"{t_s:.4g} s; z is down from the surface): the model holds only under water")
    return [note]


#: A ``camera:`` without a ``bulb:``: there would be nothing to see.
_CAMERA_WITHOUT_BULB = Problem(("camera",), "a camera is given but no 'bulb:': coverage is "
                               "measured on a bulb; add a bulb or remove the camera")


def survey_setup(mission: Mission) -> SurveySetup | None:
    """The mission's bulb and camera, or None without a ``bulb:`` section.

    Raises
    ------
    MissionError
        A ``camera:`` without a ``bulb:`` (there would be nothing to see).
    """
    from odinc.compiler.survey.legs import SurveySetup  # surveys only: not at start-up
    from odinc.model.bulb import ODIN_RADIUS_M
    from odinc.model.camera import Camera

    if mission.bulb is None:
        if mission.camera is not None:
            raise MissionError(_CAMERA_WITHOUT_BULB)
        return None
    spec = mission.bulb
    bulb = spec.resolved()
    margin = spec.clearance_margin_m
    # Room for the fitted path (the shooting fit's limit; an impulse schedule has none).
    allowance = (mission.discretise.max_path_deviation_m
                 if mission.discretise.method == "shooting" else 0.0)
    standoff = spec.hull_standoff_m
    if standoff is not None:
        if standoff < margin + allowance - 1e-12:
            raise MissionError(_hull_standoff_problem(standoff, margin, allowance))
        allowance = standoff - margin
    return SurveySetup(
        bulb=bulb,
        camera=mission.camera.resolved() if mission.camera is not None else Camera(),
        clearance_margin_m=margin,
        min_depth_m=spec.min_depth_m if spec.min_depth_m is not None else ODIN_RADIUS_M + margin,
        sample_spacing_m=spec.spacing_or_default(bulb),
        hull_allowance_m=allowance,
        hull_standoff_given=standoff is not None,
    )


def _hull_standoff_problem(standoff_m: float, margin_m: float, allowance_m: float) -> Problem:
    """``bulb.hull_standoff_m`` nearer the hull than the margin and the fit's room allow."""
    least = margin_m + allowance_m
    why = (f"clearance_margin_m + discretise.max_path_deviation_m = {margin_m:g} + "
           f"{allowance_m:g} = {least:g} m (the fitted path may stray that far from the plan)"
           if allowance_m > 0.0 else f"clearance_margin_m = {margin_m:g} m")
    return Problem(("bulb", "hull_standoff_m"), (
        f"{standoff_m:g} m is nearer the ship's hull than {why}; allowed: {least:g} .. 10 m"))


#: The fields of each leg record, by class, as they are first needed.
_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


def _field_names(cls: type) -> tuple[str, ...]:
    names = _FIELD_NAMES.get(cls)
    if names is None:
        names = _FIELD_NAMES[cls] = tuple(f.name for f in fields(cls))
    return names


def leg_record(leg: Any) -> LegRecord:
    """The compiler's record of a validated leg model (:mod:`odinc.compiler.legs`), its
    members' too: the model's values (a list as a tuple)."""
    cls = MOTION_LEG_RECORDS.get(leg.kind)
    if cls is None:  # a geometric leg: its records' module only for missions with one
        from odinc.compiler.survey.geometric import GEOMETRIC_RECORDS

        cls = GEOMETRIC_RECORDS[leg.kind]
    values = {}
    for name in _field_names(cls):
        value = getattr(leg, name)
        if name == "legs":
            value = tuple(leg_record(m) for m in value)
        elif isinstance(value, list):
            value = tuple(value)
        values[name] = value
    return cls(**values)


def mission_record(mission: Mission) -> MissionRecord:
    """The legs and the keys of a validated mission the compiler's stages read, as records.

    Raises nothing: a ``camera:`` without a ``bulb:`` is kept as ``survey_problem``, raised
    where the survey is first needed (after the legs before it are planned, as before)."""
    d = mission.discretise
    start = mission.start
    return MissionRecord(
        start_position_m=start.position_m, start_attitude_deg=start.attitude_deg,
        legs=tuple(leg_record(leg) for leg in mission.legs), profile=mission.profile,
        discretise=Discretisation(d.method, d.ramp_s, d.ramp_mode, d.sample_rate_hz,
                                  d.max_plateau_s, d.track_path, d.max_path_deviation_m,
                                  d.max_attitude_deviation_deg),
        allocation=mission.thrusters.allocation, margin=mission.thrusters.margin,
        lost_dof=mission.lost_dof,
        survey=survey_setup(mission) if mission.bulb is not None else None,
        survey_problem=_CAMERA_WITHOUT_BULB if mission.bulb is None and mission.camera is not None else None,
        derived_leg_problems=derived_leg_problems)


def derived_leg_problems(leg: Any) -> list[tuple[FieldPath, str]]:
    """The mission format's bounds on a motion leg the compiler derived from a geometric leg
    (a transit too fast or too long, a delta beyond 10 km): ``(location in the leg,
    message)`` of each, empty when there is none. A ``parallel``'s or a ``sequence``'s
    members are checked in order, and the first one out of bounds answers, as when the
    expansion built the leg models themselves."""
    if leg.kind in ("parallel", "sequence"):
        for member in leg.legs:
            problems = derived_leg_problems(member)
            if problems:
                return problems
        return []
    from pydantic import ValidationError

    from odinc.mission.legs import leg_model
    from odinc.mission.messages import error_message

    model = leg_model(leg.kind)
    if model is None:
        raise TypeError(f"not a leg kind: {leg.kind!r}")
    try:
        model(**{name: getattr(leg, name) for name in _field_names(type(leg))})
    except ValidationError as exc:
        return [(tuple(err["loc"]), error_message(err)) for err in exc.errors(include_url=False)]
    return []


def with_durations(mission: Mission, durations: Mapping[FieldPath, float]) -> Mission:
    """A copy of ``mission`` with ``duration_s`` of the legs at the given field paths
    replaced (top-level legs and members of ``sequence`` legs; ``auto`` is refused inside
    ``parallel`` legs by the schema): the mission the compiled result reports, with the
    durations the compiler chose in place of ``auto``."""

    def rebuild(legs, prefix):
        out = []
        for i, leg in enumerate(legs):
            path = prefix + (i,)
            if path in durations:
                leg = leg.model_copy(update={"duration_s": float(durations[path])})
            elif leg.kind == "sequence":
                leg = leg.model_copy(update={"legs": rebuild(leg.legs, path + ("legs",))})
            out.append(leg)
        return out

    return mission.model_copy(update={"legs": rebuild(mission.legs, ("legs",))})
