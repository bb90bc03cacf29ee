"""The mission file's schema (spec Section 3): the mission and its sections.

:class:`Mission` holds the vehicle (a preset with overrides, spec 3.1), the thrusters
(spec 3.2), the start pose, the legs (:mod:`odinc.mission.legs`, spec 3.3), the
discretisation (Eq. 18's ramps and sample rate) and, for a bulbous-bow survey (issue #5),
the bulb and the camera. Validation happens once, strictly: unknown keys are errors,
numbers are finite and in range (:mod:`odinc.mission.fields`). Degrees exist only in keys
ending ``_deg``; the model stage converts them. The models' docstrings and field
descriptions are the text of ``odinc schema``.
"""

# No ``from __future__ import annotations`` (see odinc.mission.fields); forward references
# are quoted.
import difflib
import itertools
import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import Field, Strict, field_validator, model_validator
from pydantic_core import PydanticCustomError

from odinc.mission.feedback import FeedbackSpec, feedback_problem
from odinc.mission.fields import (
    AttitudeDeg,
    DirectionVec,
    Distance,
    Name,
    OnItsOwn,
    Profile,
    StrictFloat,
    StrictModel,
)
from odinc.mission.legs import Leg
from odinc.mission.limits import (
    MAX_DEPTH_M,
    MAX_DISTANCE_M,
    MIN_FORCE_N,
    MIN_FOV_DEG,
    MIN_LENGTH_M,
    MIN_MAX_PLATEAU_S,
    MIN_RAMP_S,
    MIN_SAMPLE_RATE_HZ,
    leg_duration_s,
    ramps_lower_bound_s,
    serial_leg_count,
    size_problem,
)
from odinc.mission.presets import (
    BULB_PRESETS,
    DEFAULT_THRUSTER_PRESET,
    THRUSTER_PRESETS,
    VEHICLE_PRESETS,
)
from odinc.mission.quoting import show

if TYPE_CHECKING:
    from odinc.model.bulb import Bulb
    from odinc.model.camera import Camera

# Bounded numbers that several fields share.
_AddedMass = Annotated[float, StrictFloat(0, 1e5)]
_Inertia = Annotated[float, StrictFloat(1e-4, 1e5)]
_Drag = Annotated[float, StrictFloat(0, 1e6)]
_Force = Annotated[float, StrictFloat(MIN_FORCE_N, 1e7)]
_BodyOffset = Annotated[float, StrictFloat(-10, 10)]
_BodyPoint = tuple[_BodyOffset, _BodyOffset, _BodyOffset]
_CameraOffset = Annotated[float, StrictFloat(-5.0, 5.0)]
_FieldOfView = Annotated[float, StrictFloat(MIN_FOV_DEG, 179.0)]


def _check_complete(section: "VehicleSpec | BulbSpec", key: str, fields: Sequence[str],
                    presets: Iterable[str]) -> None:
    """Refuse a ``key`` section that names no preset and leaves one of ``fields`` out."""
    if section.preset is None:
        missing = [k for k in fields if getattr(section, k) is None]
        if missing:
            raise PydanticCustomError(
                f"{key}_incomplete",
                "a {key} without 'preset' must give every field; missing: {missing} "
                "(or start from a preset: preset: {presets})",
                {"key": key, "missing": ", ".join(missing), "presets": " | ".join(presets)},
            )


# --- vehicle -----------------------------------------------------------------------------
class VehicleSpec(StrictModel):
    """spec 3.1: a preset, optionally with fields overridden, or every field given."""

    preset: Literal[tuple(VEHICLE_PRESETS)] | None = None  # type: ignore[valid-type]
    # Lower bounds: a 0.1 kg sphere of 5 cm radius has I = 2/5 m r² = 1e-4 kg·m²; anything
    # lighter is not a vehicle and makes M nearly singular for the simulator.
    mass_kg: Annotated[float, StrictFloat(0.1, 1e5)] | None = None
    added_mass_kg: tuple[_AddedMass, _AddedMass, _AddedMass] | None = None
    inertia_kg_m2: tuple[_Inertia, _Inertia, _Inertia] | None = None
    added_inertia_kg_m2: tuple[_AddedMass, _AddedMass, _AddedMass] | None = None
    drag: tuple[_Drag, _Drag, _Drag, _Drag, _Drag, _Drag] | None = None
    weight_n: _Force | None = None
    buoyancy_n: _Force | None = None
    cg_m: _BodyPoint | None = None
    cb_m: _BodyPoint | None = None

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data: Any) -> Any:
        # `vehicle: odin` means {preset: odin}: the field's own validator, so that an
        # unknown name is one problem among the file's others, located at the field.
        return _preset_shorthand(data, tuple(VEHICLE_PRESETS), "vehicle")

    @model_validator(mode="after")
    def _complete(self) -> "VehicleSpec":
        _check_complete(self, "vehicle", VEHICLE_FIELDS, VEHICLE_PRESETS)
        return self

    def resolved(self) -> dict[str, Any]:
        """The preset's values with this mapping's overrides, SI units."""
        base = dict(VEHICLE_PRESETS[self.preset]) if self.preset else {}
        for key in VEHICLE_FIELDS:
            value = getattr(self, key)
            if value is not None:
                base[key] = value
        return base


VEHICLE_FIELDS = (
    "mass_kg", "added_mass_kg", "inertia_kg_m2", "added_inertia_kg_m2", "drag",
    "weight_n", "buoyancy_n", "cg_m", "cb_m",
)


# --- thrusters ---------------------------------------------------------------------------
class CurveSpec(StrictModel):
    """A piecewise-linear voltage → thrust model (spec 3.2)."""

    voltage_v: list[Annotated[float, StrictFloat(-1000, 1000)]] = Field(min_length=2, max_length=64)
    thrust_n: list[Annotated[float, StrictFloat(-1e5, 1e5)]] = Field(min_length=2, max_length=64)

    @model_validator(mode="after")
    def _shape(self) -> "CurveSpec":
        v, f = self.voltage_v, self.thrust_n
        if len(v) != len(f):
            raise PydanticCustomError(
                "curve_lengths",
                "voltage_v has {nv} points but thrust_n has {nf}: give one thrust per voltage",
                {"nv": len(v), "nf": len(f)},
            )
        if any(b <= a for a, b in itertools.pairwise(v)):
            raise PydanticCustomError("curve_order", "voltage_v must be strictly increasing", {})
        if any(b < a for a, b in itertools.pairwise(f)):
            raise PydanticCustomError(
                "curve_order", "thrust_n must be non-decreasing (a flat part is a dead band)", {}
            )
        if not (f[0] <= 0.0 <= f[-1]):
            raise PydanticCustomError(
                "curve_zero",
                "thrust_n must include zero thrust (range {lo} .. {hi} N does not): "
                "a thruster must be able to stop",
                {"lo": f[0], "hi": f[-1]},
            )
        return self


class ThrusterUnit(StrictModel):
    name: Name
    position_m: _BodyPoint
    direction: DirectionVec
    curve: CurveSpec
    failed: Annotated[bool, Strict()] = False

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, d: tuple[float, float, float]) -> tuple[float, ...]:
        norm = math.sqrt(sum(x * x for x in d))
        if norm < 1e-6:
            raise PydanticCustomError(
                "zero_direction", "direction must be a non-zero vector (it is normalised on load)", {}
            )
        return tuple(x / norm for x in d)


class ThrustersSpec(StrictModel):
    preset: Literal[tuple(THRUSTER_PRESETS)] | None = None  # type: ignore[valid-type]
    #: How a wrench becomes thrusts: ``pinv``, the minimum-norm pseudo-inverse (the paper's);
    #: ``bounded``, the least-squares solution within each thruster's range.
    allocation: Literal["pinv", "bounded"] = "pinv"
    # A Python factory, not the builtin `list`: pydantic inspects the factory's signature,
    # and a builtin's is parsed from text (compiling tokenize's regex, in every process).
    #: The thrusters that have failed, by name: none unless the mission says so.
    failed: list[Name] = Field(default_factory=lambda: [], max_length=64,  # noqa: PIE807
                               json_schema_extra={"uniqueItems": True})
    #: `duration_s: auto` keeps every thruster within (1 - margin) of its thrust range
    #: (the paper's Remark 2: the speed along a curve is chosen from the thrusters' limits).
    margin: Annotated[float, StrictFloat(0.0, 0.9)] = 0.1
    units: list[ThrusterUnit] | None = Field(default=None, min_length=1, max_length=64)

    @model_validator(mode="before")
    @classmethod
    def _default_preset(cls, data: Any) -> Any:
        # spec 3.2: the preset is optional and odin8 is the default layout, so a mapping that
        # only sets `allocation`, `failed` or `margin` starts from odin8.
        # `thrusters: odin8` means {preset: odin8}: the field's own validator, so that an
        # unknown name is one problem among the file's others, located at the field.
        data = _preset_shorthand(data, tuple(THRUSTER_PRESETS), "thrusters")
        if isinstance(data, dict) and "preset" not in data and "units" not in data:
            return {**data, "preset": DEFAULT_THRUSTER_PRESET}
        return data

    @model_validator(mode="after")
    def _consistent(self) -> "ThrustersSpec":
        if self.units is not None:
            known = [u.name for u in self.units]
            dup = sorted({n for n in known if known.count(n) > 1})
            if dup:
                # Located at the first repeat: the unit whose name is taken already.
                again = next(i for i, n in enumerate(known) if n in known[:i])
                raise PydanticCustomError(
                    "duplicate_name", "thruster names must be unique; repeated: {dup}",
                    {"dup": ", ".join(dup), "at": ("units", again, "name")},
                )
        elif self.preset is not None:
            known = list(THRUSTER_PRESETS[self.preset].unit_names)
        else:
            raise PydanticCustomError(
                "thrusters_empty",
                "give a preset ({presets}) or a list of units",
                {"presets": " | ".join(THRUSTER_PRESETS)},
            )
        for i, name in enumerate(self.failed):
            if name not in known:
                close = ([k for k in known if k.casefold() == name.casefold()]
                         or difflib.get_close_matches(name, known, n=1))
                hint = f"did you mean '{close[0]}'? " if close else ""
                raise PydanticCustomError(
                    "unknown_thruster", "no thruster is named {name}: {hint}known: {known}",
                    {"name": show(name), "hint": hint, "known": ", ".join(known), "at": ("failed", i)},
                )
            if name in self.failed[:i]:
                raise PydanticCustomError(
                    "duplicate_failed", "{name} is listed twice in failed (first at "
                    "failed[{first}]): give each failed thruster once",
                    {"name": show(name), "first": self.failed.index(name), "at": ("failed", i)},
                )
        return self



# --- the bulb and the camera (issue #5) ------------------------------------------------------
def _preset_shorthand(value: Any, presets: Sequence[str], key: str, *, at: str | None = None) -> Any:
    """``key: NAME`` means ``key: {preset: NAME}``; an unknown NAME gets a "did you mean".

    ``at`` names the field when the caller validates the enclosing mapping (the error is
    then located at that field); a validator of the field itself leaves it out."""
    if not isinstance(value, str):
        return value
    if value not in presets:
        close = difflib.get_close_matches(value, list(presets), n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        ctx: dict[str, Any] = {"key": key, "value": show(value), "hint": hint, "known": ", ".join(presets)}
        if at is not None:
            ctx["at"] = at
        raise PydanticCustomError(
            "unknown_preset", "unknown {key} preset {value}: {hint}known: {known} (or a mapping of fields)",
            ctx,
        )
    return {"preset": value}


BULB_FIELDS = ("radius_m", "length_m", "nose_m", "heading_deg")


def _rounded_up(value: float, digits: int = 3) -> str:
    """``value`` (> 0) rounded *up* to ``digits`` significant digits, as text: a least value
    to suggest that the check accepts (0.009291 rounded to nearest was 0.00929, refused;
    found by an attack)."""
    scale = 10.0 ** (math.floor(math.log10(value)) - digits + 1)
    up = math.ceil(value / scale - 1e-9) * scale
    return f"{up:.{digits}g}" if float(f"{up:.{digits}g}") >= value else f"{value:.{digits + 1}g}"

# At most this many surface samples for coverage (a compile stays within seconds).
MAX_SURFACE_SAMPLES = 200_000


class BulbSpec(StrictModel):
    """The bulbous bow to survey: a preset (Fig. 4 full size, Section 4 pool scale) with
    overrides, or every geometric field given. See :class:`odinc.model.bulb.Bulb`."""

    preset: Literal[tuple(BULB_PRESETS)] | None = None  # type: ignore[valid-type]
    # Lower bounds: a bulb under 5 cm radius or samples under 1 mm are typos, and 1e-300
    # would divide by zero in the sample count.
    radius_m: Annotated[float, StrictFloat(0.05, 50.0)] | None = None
    length_m: Annotated[float, StrictFloat(0.0, 500.0)] | None = None
    nose_m: tuple[Distance, Distance, Annotated[float, StrictFloat(0.0, MAX_DEPTH_M)]] | None = None
    heading_deg: Annotated[float, StrictFloat(-360.0, 360.0)] | None = None
    #: The smallest allowed gap between ODIN's hull and the ship (the bulb and the hull plane it
    #: joins), m.
    clearance_margin_m: Annotated[float, StrictFloat(0.0, 10.0)] = 0.1
    #: The gap the survey legs plan between ODIN's hull and the hull plane at their aft-most
    #: station, m; default the margin plus ``discretise.max_path_deviation_m`` (shooting),
    #: the least allowed (:func:`odinc.compiler.build.survey_setup`). More keeps a survey
    #: flown in a current clear of the ship (docs/uncertainty.md, section 6).
    hull_standoff_m: Annotated[float, StrictFloat(0.0, 10.0)] | None = None
    min_depth_m: Annotated[float, StrictFloat(0.0, MAX_DEPTH_M)] | None = None
    sample_spacing_m: Annotated[float, StrictFloat(0.001, 10.0)] | None = None

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data: Any) -> Any:
        return _preset_shorthand(data, tuple(BULB_PRESETS), "bulb")

    @model_validator(mode="after")
    def _complete(self) -> "BulbSpec":
        _check_complete(self, "bulb", BULB_FIELDS, BULB_PRESETS)
        bulb = self.resolved()
        if bulb.nose_m[2] < bulb.radius_m:
            # At the field the file gives that makes it so: nose_m's depth, else radius_m.
            given = "nose_m" if self.nose_m is not None else "radius_m" if self.radius_m is not None else None
            raise PydanticCustomError(
                "bulb_above_surface",
                "the bulb's top would be {top} m above the free surface (nose_m depth {z} m < "
                "radius_m {r} m): the bulb to survey must be under water",
                {"top": round(bulb.radius_m - bulb.nose_m[2], 9), "z": bulb.nose_m[2], "r": bulb.radius_m,
                 **({"at": (given, 2) if given == "nose_m" else (given,)} if given else {})},
            )
        spacing = self.spacing_or_default(bulb)
        count = bulb.surface_area_m2 / spacing**2
        if count > MAX_SURFACE_SAMPLES:
            raise PydanticCustomError(
                "too_many_samples",
                "sample_spacing_m = {s} m gives about {n} surface samples on this bulb's "
                "{a} m²: at most {limit}; use sample_spacing_m >= {least} m",
                {"s": spacing, "n": f"{count:.3g}", "a": f"{bulb.surface_area_m2:.4g}",
                 "limit": MAX_SURFACE_SAMPLES,
                 "least": _rounded_up(math.sqrt(bulb.surface_area_m2 / MAX_SURFACE_SAMPLES))},
            )
        return self

    def spacing_or_default(self, bulb: "Bulb") -> float:
        """Surface sample size, m: ``sample_spacing_m`` or a tenth of the radius."""
        return self.sample_spacing_m if self.sample_spacing_m is not None else bulb.radius_m / 10.0

    def resolved(self) -> "Bulb":
        """The :class:`odinc.model.bulb.Bulb` this section describes (SI, radians)."""
        import numpy as np

        from odinc.model.bulb import Bulb

        if self.preset is None:
            if self.radius_m is None or self.length_m is None or self.nose_m is None or self.heading_deg is None:
                raise ValueError("a bulb without 'preset' gives every field (the schema checks it)")
            return Bulb(radius_m=self.radius_m, length_m=self.length_m,
                        nose_m=np.asarray(self.nose_m, dtype=float),
                        heading_rad=math.radians(self.heading_deg))
        base = BULB_PRESETS[self.preset].bulb()
        return Bulb(
            radius_m=self.radius_m if self.radius_m is not None else base.radius_m,
            length_m=self.length_m if self.length_m is not None else base.length_m,
            nose_m=np.asarray(self.nose_m, dtype=float) if self.nose_m is not None else base.nose_m,
            heading_rad=(math.radians(self.heading_deg) if self.heading_deg is not None
                         else base.heading_rad),
        )


class CameraSpec(StrictModel):
    """The survey camera, fixed to the body (defaults: :class:`odinc.model.camera.Camera`)."""

    position_m: tuple[_CameraOffset, _CameraOffset, _CameraOffset] | None = None
    direction: DirectionVec | None = None
    fov_deg: tuple[_FieldOfView, _FieldOfView] | None = None
    range_m: tuple[Annotated[float, StrictFloat(0.0, 1000.0)],
                   Annotated[float, StrictFloat(MIN_LENGTH_M, 1000.0)]] | None = None

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, d: tuple[float, float, float] | None) -> tuple[float, float, float] | None:
        if d is not None and math.sqrt(sum(x * x for x in d)) < 1e-6:
            raise PydanticCustomError(
                "zero_direction", "direction must be a non-zero vector (it is normalised on load)", {})
        return d

    @field_validator("range_m")
    @classmethod
    def _ordered(cls, r: tuple[float, float] | None) -> tuple[float, float] | None:
        if r is not None and not r[0] < r[1]:
            raise PydanticCustomError(
                "range_order", "range_m = [{lo}, {hi}]: the minimum must be below the maximum",
                {"lo": r[0], "hi": r[1]})
        return r

    def resolved(self) -> "Camera":
        """The :class:`odinc.model.camera.Camera` this section describes (SI, radians)."""
        import numpy as np

        from odinc.model.camera import Camera

        def given(value: Sequence[float] | None, default: np.ndarray) -> np.ndarray:
            return np.asarray(value, dtype=float) if value is not None else default

        default = Camera()
        fov_rad = tuple(math.radians(a) for a in self.fov_deg) if self.fov_deg is not None else None
        return Camera(
            position_body_m=given(self.position_m, default.position_body_m),
            direction_body=given(self.direction, default.direction_body),
            fov_rad=given(fov_rad, default.fov_rad),
            range_m=given(self.range_m, default.range_m),
        )


# --- the mission ---------------------------------------------------------------------------
class Start(StrictModel):
    #: Where the mission starts: the vehicle's centre in the earth frame (z down), m.
    position_m: tuple[Distance, Distance,
                      Annotated[float, StrictFloat(-MAX_DISTANCE_M, MAX_DEPTH_M)]] = (0.0, 0.0, 0.0)
    #: Its attitude there: roll, pitch, yaw, degrees.
    attitude_deg: AttitudeDeg = (0.0, 0.0, 0.0)


class Discretise(StrictModel):
    #: The linear junction between plateaus (Eq. 18), s: ODIN's thrusters need about a
    #: second to change their thrust.
    ramp_s: Annotated[float, StrictFloat(MIN_RAMP_S, 60.0)] = 0.9
    #: ``insert`` (the paper's Table 2): each plateau adds ``ramp_s`` to the schedule;
    #: ``centred``: the ramps are centred on the breakpoints.
    ramp_mode: Literal["insert", "centred"] = "insert"
    #: The rate of the thruster and voltage samples (thrusters.csv), Hz: ODIN's 10 Hz.
    sample_rate_hz: Annotated[float, StrictFloat(MIN_SAMPLE_RATE_HZ, 1000.0)] = 10.0
    #: ``impulse``: the Eq. 18 schedule (spec 4.1-4.6, the paper's Tables 2 and 4);
    #: ``shooting``: its plateau values fitted so that the schedule, flown through the
    #: model, reaches every leg end at rest (spec 4.7, odinc.compiler.shooting.fit).
    method: Literal["impulse", "shooting"] = "shooting"
    #: Shooting only: held plateaus longer than this (s) are split into equal parts joined
    #: by ramps, each starting from the mean of σ over its own interval, before the fit: the
    #: fitted schedule then follows the continuous control along long legs, not only at
    #: their ends. ``null``: only the splits the fit itself needs. Default 2 s (measured in
    #: docs/mission-format.md: the path deviation of Strategy Two 0.166 -> 0.005 m).
    max_plateau_s: Annotated[float, StrictFloat(MIN_MAX_PLATEAU_S, 86_400.0)] | None = 2.0
    #: Shooting only: after each leg's end is reached, fit its plateaus to the planned path
    #: between the leg's ends too (position and attitude at checkpoints, the end held), then
    #: reach the end again. false: fit the leg ends only (faster; the path may deviate).
    track_path: Annotated[bool, Strict()] = True
    #: Shooting only: the farthest (m) that any leg's flight may stray from its planned path
    #: (odinc.compiler.shooting.deviation.leg_deviations); a leg the fit cannot bring within
    #: it cannot be flown as asked: check and compile exit 1 naming it (--allow-deviation
    #: writes the outputs anyway). From 1 mm (the leg ends' own tolerance) to 10 m.
    max_path_deviation_m: Annotated[float, StrictFloat(ge=0.001, le=10.0)] = 0.05
    #: Shooting only: the largest angle (deg) between any leg's flown attitude and the
    #: nearest of its planned attitudes (odinc.compiler.shooting.deviation.
    #: leg_attitude_deviations); over it, as over max_path_deviation_m, exit 1 unless
    #: --allow-deviation. The leg ends hold the end pose only modulo a full turn: a hold
    #: started at 80° pitch was fitted as a somersault, 178° off. 30° leaves the shipped
    #: missions' 10.4° (Strategy Two's settle, which only approaches its attitude) a margin.
    max_attitude_deviation_deg: Annotated[float, StrictFloat(ge=0.1, le=180.0)] = 30.0


class Mission(StrictModel):
    """A whole mission file (spec Section 3)."""

    odinc: Literal[1]
    name: Name | None = None
    description: Annotated[str, Field(max_length=10_000)] | None = None
    vehicle: VehicleSpec
    # The defaults are constants, built without validation (a test checks that they equal
    # the validated models): validating one would first build that model's own validator,
    # a second copy of the part of Mission's schema that describes it.
    thrusters: Annotated[ThrustersSpec, OnItsOwn(ThrustersSpec)] = Field(
        default_factory=lambda: ThrustersSpec.model_construct(preset=DEFAULT_THRUSTER_PRESET))
    start: Start = Field(default_factory=lambda: Start.model_construct())
    #: ``compensate``: the model has gravity and buoyancy and the controls compensate
    #: them; ``ignore``: no gravity or buoyancy at all.
    restoring: Literal["compensate", "ignore"] = "compensate"
    #: What to do with a leg the working thrusters cannot fly (failed thrusters, issue
    #: #27): ``refuse`` it (exit 1, naming the lost degrees of freedom), or ``replan`` it
    #: with the motions that remain (odinc.compiler.failures.replan; docs/failures.md).
    lost_dof: Literal["refuse", "replan"] = "refuse"
    #: The default time law of every leg (Eq. 14): ``cubic`` or ``quintic``.
    profile: Profile = "cubic"
    discretise: Discretise = Field(default_factory=lambda: Discretise.model_construct())
    legs: list[Leg] = Field(min_length=1)  # no cap on the count: one day and MAX_SAMPLES bound it (_size)
    bulb: Annotated[BulbSpec | None, OnItsOwn(BulbSpec, optional=True)] = None
    camera: Annotated[CameraSpec | None, OnItsOwn(CameraSpec, optional=True)] = None
    #: ODIN's on-board loops for ``simulate`` (spec 6.3; odinc.mission.feedback).
    feedback: Annotated[FeedbackSpec | None, OnItsOwn(FeedbackSpec, optional=True)] = None

    @classmethod
    def __get_pydantic_json_schema__(cls, schema: Any, handler: Any) -> Any:
        """pydantic's, with the sections validated :class:`~odinc.mission.fields.OnItsOwn`
        untitled, as model fields are (pydantic titles a field validated by a function)."""
        json_schema = super().__get_pydantic_json_schema__(schema, handler)
        properties = handler.resolve_ref_schema(json_schema).get("properties", {})
        for key, field in cls.model_fields.items():
            if any(isinstance(m, OnItsOwn) for m in field.metadata):
                properties.get(key, {}).pop("title", None)
        return json_schema

    def with_lost_dof(self, lost_dof: str) -> "Mission":
        """This mission with ``lost_dof`` replaced (``--lost-dof``): refuse or replan."""
        if lost_dof not in ("refuse", "replan"):
            raise ValueError(f"lost_dof must be refuse or replan, got {lost_dof!r}")
        return self.model_copy(update={"lost_dof": lost_dof})

    def with_discretise(self, **changes: Any) -> "Mission":
        """This mission with fields of ``discretise`` replaced, e.g. ``method="impulse"`` as
        ``--method`` does. Not validated again: the values must be ones the schema admits."""
        return self.model_copy(update={"discretise": self.discretise.model_copy(update=changes)})

    @model_validator(mode="after")
    def _start_in_water(self) -> "Mission":
        # Restoring forces (Eq. 13) assume ODIN is submerged: buoyancy above the surface is
        # wrong, so a start there cannot be flown as modelled. `ignore` (the paper's
        # Example 1) models no water column and accepts any start.
        z = self.start.position_m[2]
        if self.restoring == "compensate" and z < 0.0:
            raise PydanticCustomError(
                "start_above_surface",
                "z = {z} m is {h} m above the free surface (z is depth, positive down); with "
                "restoring: compensate the start must be in the water, z >= 0 (or set "
                "restoring: ignore, which models no surface)",
                {"z": z, "h": -z, "at": ("start", "position_m")})
        return self

    @model_validator(mode="after")
    def _stable_loops(self) -> "Mission":
        if self.feedback is not None:
            problem = feedback_problem(self.feedback, self.vehicle.resolved())
            if problem is not None:
                path, message = problem
                raise PydanticCustomError("unstable_loop", "{message}",
                                          {"message": message, "at": ("feedback", *path)})
        return self

    @model_validator(mode="after")
    def _size(self) -> "Mission":
        total = sum(leg_duration_s(leg) for leg in self.legs)
        serial = sum(serial_leg_count(leg) for leg in self.legs)
        problem = size_problem(total, self.discretise.sample_rate_hz,
                               ramps_s=ramps_lower_bound_s(serial, self.discretise))
        if problem is not None:
            path, message = problem
            raise PydanticCustomError("mission_size", "{message}", {"message": message, "at": path})
        return self
