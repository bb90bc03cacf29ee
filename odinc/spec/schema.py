"""The mission file: Pydantic schema and a YAML loader that remembers where things are.

The schema is spec Section 3. Validation happens once, here, strictly: unknown keys are
errors with a "did you mean", numbers must be finite and inside a physically sensible
range, booleans and strings are never taken for numbers. Degrees exist only in keys
ending ``_deg``; the model stage converts them.

The YAML is safe-composed (no object construction is possible) and then turned into
plain data by :func:`_to_data`, which rejects every tag but the core scalar, list and
mapping ones, duplicate keys, merge keys, non-string keys and expansions that blow up
(the "billion laughs"), and records the line and column of every value so that errors
point at it. Plain scalars are read by YAML 1.2's core schema, not PyYAML's YAML 1.1
one: ``1e9`` is a number, while ``yes``/``off`` are text (not booleans), ``010`` is ten
(not octal eight) and ``1:30`` is text (not ninety): a mission means what it says.
Before composing, the event stream is scanned once for nesting depth, size and
recursive aliases, so that no hostile file can exhaust the stack or the clock.
"""

# No ``from __future__ import annotations`` in this module: with it, pydantic compiles and
# evaluates every field's annotation string when the models are created (about 3 ms of
# every run). The few forward references are quoted instead.
import contextlib
import difflib
import itertools
import math
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Strict,
    Tag,
    ValidationError,
    WithJsonSchema,
    WrapValidator,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError, core_schema

from odinc.errors import MissionError, Problem
from odinc.spec.presets import PRESET_UNIT_NAMES, THRUSTER_PRESETS, VEHICLE_PRESETS

# ---------------------------------------------------------------------------------------
# Limits that keep a hostile or mistaken file from exhausting the machine.
MAX_FILE_BYTES = 1_000_000
MAX_NODES = 100_000
MAX_DEPTH = 64
MAX_INT_DIGITS = 30  # a longer integer is no physical quantity (and would be slow to parse)

# Sensible physical ranges (each a bound a real mission of a hull-survey AUV stays inside).
MAX_DURATION_S = 86_400.0  # one day, for a leg and for the whole mission
# A leg under 10 ms is no motion ODIN can fly (its ramps alone last 0.9 s); one under the
# schedule's 1e-9 s breakpoint resolution would even vanish from the schedule unnoticed.
MIN_DURATION_S = 0.01
MAX_SAMPLES = 1_000_000  # thruster samples of a mission (one day at the default 10 Hz)
MAX_DISTANCE_M = 10_000.0
MAX_ANGLE_DEG = 3_600.0  # ten turns
MAX_DEPTH_M = 11_000.0  # the deepest ocean
# Mean rates of a leg. ODIN surveys at about 0.2 m/s and no hovering survey AUV reaches
# 10 m/s or one turn a second; faster legs are typos (a missing decimal point), and
# would only cost minutes of numerical planning before failing as saturated.
MAX_SPEED_M_S = 10.0
MAX_TURN_RATE_DEG_S = 360.0


class StrictFloat:
    """Pydantic metadata: a strict float, optionally bounded (``ge``, ``le``, ``gt``).

    ``Annotated[float, StrictFloat(ge=lo, le=hi)]`` is the core schema that
    ``Annotated[float, Strict(), Field(ge=lo, le=hi)]`` generates (the same checks, error
    types and JSON Schema; a test compares the two), returned directly. Pydantic's general
    path passes each piece of annotated-types metadata through a runtime-protocol
    ``isinstance`` that is slow on Python 3.11; with about 115 numbers in the schema, it made
    up a quarter of building the mission schema, which every odinc run pays once.
    """

    __slots__ = ("ge", "gt", "le")

    def __init__(self, ge: float | None = None, le: float | None = None, gt: float | None = None):
        self.ge, self.le, self.gt = ge, le, gt

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        return core_schema.float_schema(strict=True, ge=self.ge, le=self.le, gt=self.gt)


Real = Annotated[float, StrictFloat()]
"""A finite float; ints are accepted, booleans and strings are not."""


def _bounded(lo: float | None = None, hi: float | None = None, *, gt: float | None = None):
    return Annotated[float, StrictFloat(ge=lo, le=hi, gt=gt)]


Vec3 = tuple[Real, Real, Real]
Duration = _bounded(MIN_DURATION_S, MAX_DURATION_S)

#: ``duration_s: auto``: the shortest duration for which no thruster leaves (1 − margin)
#: of its range (issue #3; resolved by :func:`odinc.compiler.allocation.resolve_auto_durations`).
AUTO = "auto"


def _duration_or_auto(value: Any, handler):
    """A motion leg's ``duration_s``: seconds (validated as :data:`Duration`) or ``auto``.

    The field holds the float, or the string ``"auto"`` until the pipeline replaces it."""
    if isinstance(value, str):
        if value == AUTO:
            return value
        hint = "did you mean 'auto'? " if value.strip().casefold() == AUTO else ""
        raise PydanticCustomError(
            "duration_or_auto", "must be a number of seconds or 'auto', got {got}: {hint}{extra}",
            {"got": _show(value), "hint": hint,
             "extra": (_yaml11_hint(value).strip(" ()") or
                       "'auto' is the shortest duration that keeps every thruster within "
                       "(1 - thrusters.margin) of its range")},
        )
    return handler(value)


DurationOrAuto = Annotated[
    Duration,
    WrapValidator(_duration_or_auto),
    WithJsonSchema({"anyOf": [
        {"type": "number", "minimum": MIN_DURATION_S, "maximum": MAX_DURATION_S},
        {"const": AUTO, "description": "the shortest duration that keeps every thruster within "
                                       "(1 - thrusters.margin) of its thrust range"},
    ]}),
]


def _no_auto(kind: str, why: str):
    """A before-validator refusing ``duration_s: auto`` on a leg whose control does not
    depend on its duration, saying why."""

    def check(value):
        if isinstance(value, str) and value == AUTO:
            raise PydanticCustomError(
                "auto_not_here", "'auto' is not available for a '{kind}': {why}; give a number "
                "of seconds", {"kind": kind, "why": why})
        return value

    return check
Distance = _bounded(-MAX_DISTANCE_M, MAX_DISTANCE_M)
AngleDeg = _bounded(-MAX_ANGLE_DEG, MAX_ANGLE_DEG)
DistanceVec = tuple[Distance, Distance, Distance]
AngleVec = tuple[AngleDeg, AngleDeg, AngleDeg]
Profile = Literal["cubic", "quintic"]
Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")]


class _Strict(BaseModel):
    """Base of every mission model: unknown keys are errors (with a suggestion, see
    :func:`_allowed_keys`), numbers finite."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, defer_build=True)


# --- vehicle -----------------------------------------------------------------------------
class VehicleSpec(_Strict):
    """spec 3.1: a preset, optionally with fields overridden, or every field given."""

    preset: Literal[tuple(VEHICLE_PRESETS)] | None = None  # type: ignore[valid-type]
    # Lower bounds: a 0.1 kg sphere of 5 cm radius has I = 2/5 m r² = 1e-4 kg·m²; anything
    # lighter is not a vehicle and makes M nearly singular for the simulator.
    mass_kg: _bounded(0.1, 1e5) | None = None
    added_mass_kg: tuple[_bounded(0, 1e5), _bounded(0, 1e5), _bounded(0, 1e5)] | None = None
    inertia_kg_m2: tuple[_bounded(1e-4, 1e5), _bounded(1e-4, 1e5), _bounded(1e-4, 1e5)] | None = None
    added_inertia_kg_m2: tuple[_bounded(0, 1e5), _bounded(0, 1e5), _bounded(0, 1e5)] | None = None
    drag: tuple[
        _bounded(0, 1e6), _bounded(0, 1e6), _bounded(0, 1e6),
        _bounded(0, 1e6), _bounded(0, 1e6), _bounded(0, 1e6),
    ] | None = None
    weight_n: _bounded(hi=1e7, gt=0.0) | None = None
    buoyancy_n: _bounded(hi=1e7, gt=0.0) | None = None
    cg_m: tuple[_bounded(-10, 10), _bounded(-10, 10), _bounded(-10, 10)] | None = None
    cb_m: tuple[_bounded(-10, 10), _bounded(-10, 10), _bounded(-10, 10)] | None = None

    @model_validator(mode="after")
    def _complete(self) -> "VehicleSpec":
        if self.preset is None:
            missing = [k for k in VEHICLE_FIELDS if getattr(self, k) is None]
            if missing:
                raise PydanticCustomError(
                    "vehicle_incomplete",
                    "a vehicle without 'preset' must give every field; missing: {missing} "
                    "(or start from a preset: preset: {presets})",
                    {"missing": ", ".join(missing), "presets": " | ".join(VEHICLE_PRESETS)},
                )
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
class CurveSpec(_Strict):
    """A piecewise-linear voltage → thrust model (spec 3.2)."""

    voltage_v: list[_bounded(-1000, 1000)] = Field(min_length=2, max_length=64)
    thrust_n: list[_bounded(-1e5, 1e5)] = Field(min_length=2, max_length=64)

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


class ThrusterUnit(_Strict):
    name: Name
    position_m: tuple[_bounded(-10, 10), _bounded(-10, 10), _bounded(-10, 10)]
    direction: tuple[_bounded(-1e3, 1e3), _bounded(-1e3, 1e3), _bounded(-1e3, 1e3)]
    curve: CurveSpec
    failed: Annotated[bool, Strict()] = False

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, d):
        norm = math.sqrt(sum(x * x for x in d))
        if norm < 1e-6:
            raise PydanticCustomError(
                "zero_direction", "direction must be a non-zero vector (it is normalised on load)", {}
            )
        return tuple(x / norm for x in d)


class ThrustersSpec(_Strict):
    preset: Literal[THRUSTER_PRESETS] | None = None  # type: ignore[valid-type]
    allocation: Literal["pinv", "bounded"] = "pinv"
    # A Python factory, not the builtin `list`: pydantic inspects the factory's signature,
    # and a builtin's is parsed from text (compiling tokenize's regex: 2 ms per process).
    failed: list[Name] = Field(default_factory=lambda: [], max_length=64)  # noqa: PIE807
    # `duration_s: auto` keeps every thruster within (1 - margin) of its thrust range
    # (the paper's Remark 2: the speed along a curve is chosen from the thrusters' limits).
    margin: _bounded(0.0, 0.9) = 0.1
    units: list[ThrusterUnit] | None = Field(default=None, min_length=1, max_length=64)

    @model_validator(mode="before")
    @classmethod
    def _default_preset(cls, data: Any) -> Any:
        # spec 3.2: the preset is optional and odin8 is the default layout, so a mapping that
        # only sets `allocation`, `failed` or `margin` starts from odin8.
        if isinstance(data, dict) and "preset" not in data and "units" not in data:
            return {**data, "preset": THRUSTER_PRESETS[0]}
        return data

    @model_validator(mode="after")
    def _consistent(self) -> "ThrustersSpec":
        if self.preset is None and self.units is None:
            raise PydanticCustomError(
                "thrusters_empty",
                "give a preset ({presets}) or a list of units",
                {"presets": " | ".join(THRUSTER_PRESETS)},
            )
        if self.units is not None:
            names = [u.name for u in self.units]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise PydanticCustomError(
                    "duplicate_name", "thruster names must be unique; repeated: {dup}",
                    {"dup": ", ".join(dup)},
                )
        known = ([u.name for u in self.units] if self.units is not None
                 else list(PRESET_UNIT_NAMES.get(self.preset, ())))
        for i, name in enumerate(self.failed):
            if name not in known:
                close = ([k for k in known if k.casefold() == name.casefold()]
                         or difflib.get_close_matches(name, known, n=1))
                hint = f"did you mean '{close[0]}'? " if close else ""
                raise PydanticCustomError(
                    "unknown_thruster", "no thruster is named {name}: {hint}known: {known}",
                    {"name": _show(name), "hint": hint, "known": ", ".join(known), "at": ("failed", i)},
                )
        return self


# --- legs ----------------------------------------------------------------------------------
class _Leg(_Strict):
    name: Annotated[str, Field(max_length=64)] | None = None

    def _rates(self) -> tuple:
        """``(field, amount, unit, limit)`` of every mean rate this leg kind bounds."""
        return ()

    def _check_rates(self) -> None:
        """Refuse a leg whose mean rates exceed their limits (``auto`` is checked when the
        pipeline chooses it: it starts its search at :meth:`least_duration_s`)."""
        if getattr(self, "duration_s", None) == AUTO:
            return
        for rate in self._rates():
            self._check_rate(*rate)

    def least_duration_s(self) -> float:
        """The shortest duration the schema allows this leg, s: :data:`MIN_DURATION_S`, or
        longer where a mean rate would exceed its physical limit."""
        return max([MIN_DURATION_S] + [amount / limit for _, amount, _, limit in self._rates()])

    def _check_rate(self, field: str, amount: float, unit: str, limit: float) -> None:
        """Refuse a leg whose mean rate ``amount / duration_s`` exceeds ``limit`` unit/s."""
        rate = amount / self.duration_s
        if rate > limit:
            raise PydanticCustomError(
                "too_fast",
                "{amount} {unit} in {duration} s is {rate} {unit}/s on average; at most {limit} "
                "{unit}/s is physically sensible: make duration_s at least {least} s",
                {"amount": f"{amount:.6g}", "unit": unit, "duration": f"{self.duration_s:g}",
                 "rate": f"{rate:.6g}", "limit": f"{limit:g}", "least": f"{amount / limit:.6g}",
                 "at": (field,)},
            )


class TranslateLeg(_Leg):
    kind: Literal["translate"]
    delta_m: DistanceVec
    frame: Literal["body", "earth"] = "body"
    duration_s: DurationOrAuto
    profile: Profile | None = None

    def _rates(self) -> tuple:
        return (("delta_m", math.hypot(*self.delta_m), "m", MAX_SPEED_M_S),)

    @model_validator(mode="after")
    def _rate(self) -> "TranslateLeg":
        self._check_rates()
        return self


AXES = {"roll": (1.0, 0.0, 0.0), "pitch": (0.0, 1.0, 0.0), "yaw": (0.0, 0.0, 1.0)}


class RotateLeg(_Leg):
    kind: Literal["rotate"]
    axis: Literal["roll", "pitch", "yaw"] | tuple[Real, Real, Real]
    angle_deg: AngleDeg
    duration_s: DurationOrAuto
    profile: Profile | None = None

    @field_validator("axis", mode="before")
    @classmethod
    def _axis(cls, a):
        allowed = "roll, pitch, yaw or a non-zero body vector [ax, ay, az]"
        if isinstance(a, str):
            if a in AXES:
                return a
            close = difflib.get_close_matches(a, list(AXES), n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise PydanticCustomError("bad_axis", "unknown axis {a}: {hint}allowed: {allowed}",
                                      {"a": _show(a), "hint": hint, "allowed": allowed})
        ok = (isinstance(a, (list, tuple)) and len(a) == 3
              and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                      for x in a))
        norm = math.sqrt(sum(x * x for x in a)) if ok else 0.0
        if not ok or norm < 1e-9 or norm > 1e6:
            raise PydanticCustomError("bad_axis", "axis must be {allowed}, got {got}",
                                      {"allowed": allowed, "got": _show(a)})
        return tuple(x / norm for x in a)

    def _rates(self) -> tuple:
        return (("angle_deg", abs(self.angle_deg), "deg", MAX_TURN_RATE_DEG_S),)

    @model_validator(mode="after")
    def _rate(self) -> "RotateLeg":
        self._check_rates()
        return self

    @property
    def axis_vector(self) -> tuple[float, float, float]:
        return AXES[self.axis] if isinstance(self.axis, str) else self.axis


class TwistLeg(_Leg):
    kind: Literal["twist"]
    linear_m: DistanceVec = (0.0, 0.0, 0.0)
    angular_deg: AngleVec = (0.0, 0.0, 0.0)
    duration_s: DurationOrAuto
    profile: Profile | None = None

    def _rates(self) -> tuple:
        # A twist's body velocity is constant in direction: |linear| / T is its mean speed.
        return (("linear_m", math.hypot(*self.linear_m), "m", MAX_SPEED_M_S),
                ("angular_deg", math.hypot(*self.angular_deg), "deg", MAX_TURN_RATE_DEG_S))

    @model_validator(mode="after")
    def _rate(self) -> "TwistLeg":
        self._check_rates()
        return self


class HoldLeg(_Leg):
    kind: Literal["hold"]
    duration_s: Duration

    _auto = field_validator("duration_s", mode="before")(_no_auto(
        "hold", "its control, the restoring compensation, is the same however long it lasts, "
        "so no thruster limit fixes its duration"))


class SettleLeg(_Leg):
    kind: Literal["settle"]
    attitude_deg: tuple[_bounded(-180, 180), _bounded(-89, 89), _bounded(-360, 360)]
    duration_s: Duration
    profile: Profile | None = None

    _auto = field_validator("duration_s", mode="before")(_no_auto(
        "settle", "its control is the constant hold wrench of the target attitude whatever its "
        "duration, so no thruster limit fixes it"))


class ParallelLeg(_Leg):
    kind: Literal["parallel"]
    legs: list["Leg"] = Field(min_length=1, max_length=64)

    @model_validator(mode="after")
    def _no_auto_members(self) -> "ParallelLeg":
        for path, _ in auto_legs(self.legs, ("legs",)):
            raise PydanticCustomError(
                "auto_in_parallel",
                "'auto' is not available inside a 'parallel': its members start together and "
                "their durations shape one motion jointly, so each needs a number of seconds "
                "(an 'auto' leg may come before or after the parallel)",
                {"at": path + ("duration_s",)},
            )
        return self


class SequenceLeg(_Leg):
    kind: Literal["sequence"]
    legs: list["Leg"] = Field(min_length=1, max_length=1000)


# --- bulbous-bow surveys (issue #5; spec 3.3 "geometric legs") ------------------------------
# The schema of the geometric legs; odinc.compiler.survey_legs expands them into the legs above. Every
# length is a gap or a distance in metres, every angle in degrees; defaults come from the
# paper's pool experiments (Section 4) and are explained in odinc/survey.py.
def _number_or(word: str, lo: float, hi: float):
    """A before-validator accepting ``word`` or a finite number in [lo, hi] (one clear error)."""

    def check(value):
        if value == word and isinstance(value, str):
            return value
        if (isinstance(value, (int, float)) and not isinstance(value, bool)
                and math.isfinite(value) and lo <= value <= hi):
            return value
        raise PydanticCustomError(
            "number_or_word", "must be '{word}' or a number in [{lo}, {hi}], got {got}",
            {"word": word, "lo": lo, "hi": hi, "got": _show(value)},
        )

    return check


class _SurveyLeg(_Leg):
    """Keys shared by the geometric legs: how fast their primitive legs are flown."""

    speed_m_s: _bounded(hi=2.0, gt=0.0) = 0.25
    turn_s: _bounded(hi=600.0, gt=0.0) = 5.0
    turn_rate_deg_s: _bounded(hi=90.0, gt=0.0) = 10.0
    profile: Profile | None = None


class FrontArcLeg(_SurveyLeg):
    """Fig. 5, Strategy One: down (or up) the front of the nose, surging out and back."""

    kind: Literal["front-arc"]
    standoff_m: _bounded(hi=100.0, gt=0.0) = 0.43
    ahead_m: _bounded(0.0, 100.0) = 0.5
    surge_m: _bounded(0.0, 100.0) = 0.5
    direction: Literal["down", "up"] = "down"
    pitch_deg: _bounded(-60.0, 60.0) | Literal["keep"] = "keep"
    duration_s: Duration | None = None

    _pitch = field_validator("pitch_deg", mode="before")(_number_or("keep", -60.0, 60.0))


class PassLeg(_SurveyLeg):
    """Fig. 7, Strategy Two: parallel to the free surface along the bulb's top or bottom,
    camera tilted at it (``top-pass`` and ``bottom-pass`` share every key)."""

    kind: Literal["top-pass", "bottom-pass"]
    standoff_m: _bounded(hi=100.0, gt=0.0) = 0.43
    azimuth_deg: _bounded(-90.0, 90.0) = 0.0
    tilt_deg: _bounded(0.0, 60.0) | Literal["auto"] = 20.0
    from_m: _bounded(-100.0, 1000.0) | None = None
    to_m: _bounded(-100.0, 1000.0) | None = None
    duration_s: Duration | None = None

    _tilt = field_validator("tilt_deg", mode="before")(_number_or("auto", 0.0, 60.0))

    @model_validator(mode="after")
    def _span(self):
        if self.from_m is not None and self.to_m is not None and abs(self.from_m - self.to_m) < 0.01:
            raise PydanticCustomError(
                "pass_span", "from_m = {a} and to_m = {b} are the same station: a pass must "
                "move at least 0.01 m along the bulb", {"a": self.from_m, "b": self.to_m})
        return self


class SideTransectsLeg(_SurveyLeg):
    """Fig. 6: up-and-down transects beside the bulb at stations along it."""

    kind: Literal["side-transects"]
    standoff_m: _bounded(hi=100.0, gt=0.0) = 1.0
    sides: Literal["both", "starboard", "port"] = "both"
    stations_m: list[_bounded(0.0, 1000.0)] | None = Field(default=None, min_length=1, max_length=200)
    spacing_m: _bounded(hi=100.0, gt=0.0) | None = None
    first: Literal["down", "up"] = "down"
    pitch_deg: _bounded(-60.0, 60.0) = 0.0
    transect_s: Duration | None = None

    @model_validator(mode="after")
    def _stations_or_spacing(self):
        if self.stations_m is not None and self.spacing_m is not None:
            raise PydanticCustomError(
                "stations_or_spacing", "give stations_m or spacing_m, not both: spacing_m "
                "places stations automatically", {})
        return self


class BulbSurveyLeg(_SurveyLeg):
    """Fig. 8: a complete survey built from the legs above."""

    kind: Literal["bulb-survey"]
    standoff_m: _bounded(hi=100.0, gt=0.0) = 0.43
    side_standoff_m: _bounded(hi=100.0, gt=0.0) = 1.0
    tilt_deg: _bounded(0.0, 60.0) | Literal["auto"] = 20.0
    ahead_m: _bounded(0.0, 100.0) = 0.5
    surge_m: _bounded(0.0, 100.0) = 0.5
    spacing_m: _bounded(hi=100.0, gt=0.0) | None = None

    _tilt = field_validator("tilt_deg", mode="before")(_number_or("auto", 0.0, 60.0))


SURVEY_LEG_KINDS = ("front-arc", "top-pass", "bottom-pass", "side-transects", "bulb-survey")


LEG_KINDS = ("translate", "rotate", "twist", "hold", "settle", "parallel", "sequence") + SURVEY_LEG_KINDS


def _leg_kind(data: Any) -> str | None:
    if isinstance(data, dict):
        kind = data.get("kind")
        return kind if isinstance(kind, str) else None
    return getattr(data, "kind", None)


Leg = Annotated[
    Annotated[TranslateLeg, Tag("translate")] | Annotated[RotateLeg, Tag("rotate")] | Annotated[TwistLeg, Tag("twist")] | Annotated[HoldLeg, Tag("hold")] | Annotated[SettleLeg, Tag("settle")] | Annotated[ParallelLeg, Tag("parallel")] | Annotated[SequenceLeg, Tag("sequence")] | Annotated[FrontArcLeg, Tag("front-arc")] | Annotated[PassLeg, Tag("top-pass")] | Annotated[PassLeg, Tag("bottom-pass")] | Annotated[SideTransectsLeg, Tag("side-transects")] | Annotated[BulbSurveyLeg, Tag("bulb-survey")],
    Discriminator(
        _leg_kind,
        custom_error_type="leg_kind",
        custom_error_message="every leg needs 'kind', one of: " + ", ".join(LEG_KINDS),
    ),
]


# --- the bulb and the camera (issue #5) ------------------------------------------------------
def _preset_shorthand(value: Any, presets, key: str, *, at: str | None = None) -> Any:
    """``key: NAME`` means ``key: {preset: NAME}``; an unknown NAME gets a "did you mean".

    ``at`` names the field when the caller validates the enclosing mapping (the error is
    then located at that field); a validator of the field itself leaves it out."""
    if not isinstance(value, str):
        return value
    if value not in presets:
        close = difflib.get_close_matches(value, list(presets), n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        ctx = {"key": key, "value": _show(value), "hint": hint, "known": ", ".join(presets)}
        if at is not None:
            ctx["at"] = at
        raise PydanticCustomError(
            "unknown_preset", "unknown {key} preset {value}: {hint}known: {known} (or a mapping of fields)",
            ctx,
        )
    return {"preset": value}


BULB_FIELDS = ("radius_m", "length_m", "nose_m", "heading_deg")

#: The names of odinc.model.bulb.BULB_PRESETS, spelled out so that reading a mission without a
#: bulb does not import the geometry kernel (tests check that the two agree).
BULB_PRESET_NAMES = ("full_scale", "pool_scale")

# At most this many surface samples for coverage (a compile stays within seconds).
MAX_SURFACE_SAMPLES = 200_000


class BulbSpec(_Strict):
    """The bulbous bow to survey: a preset (Fig. 4 full size, Section 4 pool scale) with
    overrides, or every geometric field given. See :class:`odinc.bulb.Bulb`."""

    preset: Literal[BULB_PRESET_NAMES] | None = None  # type: ignore[valid-type]
    radius_m: _bounded(hi=50.0, gt=0.0) | None = None
    length_m: _bounded(0.0, 500.0) | None = None
    nose_m: tuple[Distance, Distance, _bounded(0.0, MAX_DEPTH_M)] | None = None
    heading_deg: _bounded(-360.0, 360.0) | None = None
    clearance_margin_m: _bounded(0.0, 10.0) = 0.1
    min_depth_m: _bounded(0.0, MAX_DEPTH_M) | None = None
    sample_spacing_m: _bounded(hi=10.0, gt=0.0) | None = None

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data: Any) -> Any:
        return _preset_shorthand(data, BULB_PRESET_NAMES, "bulb")

    @model_validator(mode="after")
    def _complete(self) -> "BulbSpec":
        if self.preset is None:
            missing = [k for k in BULB_FIELDS if getattr(self, k) is None]
            if missing:
                raise PydanticCustomError(
                    "bulb_incomplete",
                    "a bulb without 'preset' must give every field; missing: {missing} "
                    "(or start from a preset: preset: {presets})",
                    {"missing": ", ".join(missing), "presets": " | ".join(BULB_PRESET_NAMES)},
                )
        bulb = self.resolved()
        if bulb.nose_m[2] < bulb.radius_m:
            raise PydanticCustomError(
                "bulb_above_surface",
                "the bulb's top would be {top} m above the free surface (nose_m depth {z} m < "
                "radius_m {r} m): the bulb to survey must be under water",
                {"top": round(bulb.radius_m - bulb.nose_m[2], 9), "z": bulb.nose_m[2], "r": bulb.radius_m},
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
                 "least": f"{math.sqrt(bulb.surface_area_m2 / MAX_SURFACE_SAMPLES):.3g}"},
            )
        return self

    def spacing_or_default(self, bulb) -> float:
        """Surface sample size, m: ``sample_spacing_m`` or a tenth of the radius."""
        return self.sample_spacing_m if self.sample_spacing_m is not None else bulb.radius_m / 10.0

    def resolved(self):
        """The :class:`odinc.model.bulb.Bulb` this section describes (SI, radians)."""
        from odinc.model.bulb import BULB_PRESETS, Bulb

        base = BULB_PRESETS[self.preset]() if self.preset else None
        return Bulb(
            radius_m=self.radius_m if self.radius_m is not None else base.radius_m,
            length_m=self.length_m if self.length_m is not None else base.length_m,
            nose_m=self.nose_m if self.nose_m is not None else base.nose_m,
            heading_rad=(math.radians(self.heading_deg) if self.heading_deg is not None
                         else base.heading_rad),
        )


class CameraSpec(_Strict):
    """The survey camera, fixed to the body (defaults: :class:`odinc.bulb.Camera`)."""

    position_m: tuple[_bounded(-5.0, 5.0), _bounded(-5.0, 5.0), _bounded(-5.0, 5.0)] | None = None
    direction: tuple[_bounded(-1e3, 1e3), _bounded(-1e3, 1e3), _bounded(-1e3, 1e3)] | None = None
    fov_deg: tuple[_bounded(hi=179.0, gt=0.0), _bounded(hi=179.0, gt=0.0)] | None = None
    range_m: tuple[_bounded(0.0, 1000.0), _bounded(hi=1000.0, gt=0.0)] | None = None

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, d):
        if d is not None and math.sqrt(sum(x * x for x in d)) < 1e-6:
            raise PydanticCustomError(
                "zero_direction", "direction must be a non-zero vector (it is normalised on load)", {})
        return d

    @field_validator("range_m")
    @classmethod
    def _ordered(cls, r):
        if r is not None and not r[0] < r[1]:
            raise PydanticCustomError(
                "range_order", "range_m = [{lo}, {hi}]: the minimum must be below the maximum",
                {"lo": r[0], "hi": r[1]})
        return r

    def resolved(self):
        """The :class:`odinc.model.bulb.Camera` this section describes (SI, radians)."""
        from odinc.model.camera import Camera

        default = Camera()
        return Camera(
            position_body_m=self.position_m if self.position_m is not None else default.position_body_m,
            direction_body=self.direction if self.direction is not None else default.direction_body,
            fov_rad=(tuple(math.radians(a) for a in self.fov_deg) if self.fov_deg is not None
                     else default.fov_rad),
            range_m=self.range_m if self.range_m is not None else default.range_m,
        )


# --- the mission ---------------------------------------------------------------------------
class Start(_Strict):
    position_m: tuple[Distance, Distance, _bounded(-MAX_DISTANCE_M, MAX_DEPTH_M)] = (0.0, 0.0, 0.0)
    attitude_deg: tuple[_bounded(-180, 180), _bounded(-89, 89), _bounded(-360, 360)] = (0.0, 0.0, 0.0)


class Discretise(_Strict):
    ramp_s: _bounded(hi=60.0, gt=0.0) = 0.9
    ramp_mode: Literal["insert", "centred"] = "insert"
    sample_rate_hz: _bounded(hi=1000.0, gt=0.0) = 10.0


class Mission(_Strict):
    """A whole mission file (spec Section 3)."""

    odinc: Literal[1]
    name: Name | None = None
    description: Annotated[str, Field(max_length=10_000)] | None = None
    vehicle: VehicleSpec
    # The defaults are constants, built without validation (a test checks that they equal
    # the validated models): validating one would first build that model's own validator,
    # a second copy of the part of Mission's schema that describes it.
    thrusters: ThrustersSpec = Field(default_factory=lambda: ThrustersSpec.model_construct(preset="odin8"))
    start: Start = Field(default_factory=lambda: Start.model_construct())
    restoring: Literal["compensate", "ignore"] = "compensate"
    profile: Profile = "cubic"
    discretise: Discretise = Field(default_factory=lambda: Discretise.model_construct())
    legs: list[Leg] = Field(min_length=1, max_length=1000)
    bulb: BulbSpec | None = None
    camera: CameraSpec | None = None

    @model_validator(mode="before")
    @classmethod
    def _preset_shorthands(cls, data: Any) -> Any:
        # `vehicle: odin` and `thrusters: odin8` mean {preset: odin} / {preset: odin8}.
        if isinstance(data, dict):
            data = dict(data)
            for key, presets in (("vehicle", tuple(VEHICLE_PRESETS)), ("thrusters", THRUSTER_PRESETS)):
                if key in data:
                    data[key] = _preset_shorthand(data[key], presets, key, at=key)
        return data

    @model_validator(mode="after")
    def _size(self) -> "Mission":
        total = sum(_leg_duration(leg) for leg in self.legs)
        problem = size_problem(total, self.discretise.sample_rate_hz)
        if problem is not None:
            path, message = problem
            raise PydanticCustomError("mission_size", "{message}", {"message": message, "at": path})
        return self


def auto_legs(legs, prefix: tuple = ("legs",)) -> Iterator[tuple[tuple, Any]]:
    """``(field path, leg)`` of every leg with ``duration_s: auto`` among ``legs`` and their
    members, in file order; ``prefix`` is the field path of the list."""
    for i, leg in enumerate(legs):
        path = prefix + (i,)
        if getattr(leg, "duration_s", None) == AUTO:
            yield path, leg
        if isinstance(leg, (SequenceLeg, ParallelLeg)):
            yield from auto_legs(leg.legs, path + ("legs",))


def size_problem(total_s: float, rate_hz: float, *, planned: bool = False) -> tuple[tuple, str] | None:
    """(field path, message) when a mission lasting ``total_s`` breaks the size limits (one
    day; :data:`MAX_SAMPLES` thruster samples at ``rate_hz``), else None.

    Checked on the file's legs here and again on the planned legs (``planned``) by
    :func:`odinc.compiler.pipeline.compile_mission`, since geometric and ``auto`` legs only get their
    durations when planned."""
    if total_s > MAX_DURATION_S:
        legs = "the expanded legs" if planned else "the legs"
        return ("legs",), (f"{legs} last {total_s:g} s in all; a mission may last at most "
                           f"{MAX_DURATION_S:g} s (one day): split it into several missions")
    if total_s * rate_hz > MAX_SAMPLES:
        over = "the planned" if planned else "the mission's"
        return ("discretise", "sample_rate_hz"), (
            f"{rate_hz:g} Hz over {over} {total_s:g} s is {total_s * rate_hz:.0f} thruster samples; "
            f"at most {MAX_SAMPLES} are allowed: lower sample_rate_hz to at most "
            f"{MAX_SAMPLES / total_s:g} Hz")
    return None


def _leg_duration(leg) -> float:
    """Planned duration of a leg, s: a sequence's members add, a parallel lasts its longest."""
    if isinstance(leg, SequenceLeg):
        return sum(_leg_duration(m) for m in leg.legs)
    if isinstance(leg, ParallelLeg):
        return max(_leg_duration(m) for m in leg.legs)
    # Geometric legs get their durations when they are expanded; the planner checks the
    # expanded mission against the same limits (pipeline.compile_mission).
    duration = getattr(leg, "duration_s", 0.0)
    return duration if isinstance(duration, (int, float)) else 0.0


# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SourceMap:
    """Where each value of a mission file stands: field path → (line, column), 1-based."""

    file: str
    values: dict
    keys: dict

    def locate(self, path: tuple, *, key: bool = False) -> tuple[str, int | None, int | None]:
        """Position of the value at ``path`` (of its key with ``key``), else of its nearest
        parent that exists in the file (a missing field points at its parent mapping)."""
        table = self.keys if key and tuple(path) in self.keys else self.values
        p = tuple(path)
        while p and p not in table:
            p = p[:-1]
        line, col = table.get(p, (None, None))
        return self.file, line, col


@dataclass(frozen=True)
class LoadedMission:
    """A validated mission with its provenance: where each value stands in the file
    (``source``) and the file's bytes as read (``raw``)."""

    mission: Mission
    name: str
    source: SourceMap
    raw: bytes = field(repr=False)

    @property
    def sha256(self) -> str:
        """SHA-256 of the file's bytes, hex (plan.json's ``mission_sha256``). Computed when
        asked: importing hashlib loads OpenSSL, about 1.5 ms that table and check never need."""
        import hashlib

        return hashlib.sha256(self.raw).hexdigest()


def _problem_at(source: SourceMap, path: tuple, message: str, *, key: bool = False) -> Problem:
    return Problem(path, message).located(*source.locate(path, key=key))


_STR = "tag:yaml.org,2002:str"
_INT = "tag:yaml.org,2002:int"
_FLOAT = "tag:yaml.org,2002:float"
_BOOL = "tag:yaml.org,2002:bool"
_NULL = "tag:yaml.org,2002:null"
_CORE_SCALARS = {_STR, _INT, _FLOAT, _BOOL, _NULL}
_SCALAR_KINDS = {_INT: "a number", _FLOAT: "a number", _BOOL: "a boolean", _NULL: "null"}

# YAML 1.2 core schema (https://yaml.org/spec/1.2.2/#1032-tag-resolution), decimal only.
_BOOL_RE = re.compile(r"true|True|TRUE|false|False|FALSE")
_INT_RE = re.compile(r"[-+]?[0-9]+")
_FLOAT_RE = re.compile(
    r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?|[-+]?\.(inf|Inf|INF)|\.(nan|NaN|NAN)"
)
_YAML11_HINTS = (  # text that YAML 1.1 reads as a number: say what to write
    (re.compile(r"[-+]?0[xob][0-9a-fA-F_]+"), "write numbers in decimal"),
    (re.compile(r"[-+]?[0-9][0-9_]*_[0-9_]*(\.[0-9_]*)?([eE][-+]?[0-9]+)?"),
     "write numbers without '_' separators"),
    (re.compile(r"[-+]?[0-9][0-9_]*(:[0-5]?[0-9])+(\.[0-9_]*)?"),
     "write numbers in decimal, not as sexagesimal (h:m:s)"),
)


def _core_loader_class():
    """A safe loader whose implicit scalar types are YAML 1.2 core (see module docstring)."""
    base = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when built: 10x faster

    class Loader(base):  # type: ignore[misc, valid-type]
        """The safe loader, with the implicit resolvers replaced below."""

    dropped = {_BOOL, _INT, _FLOAT, "tag:yaml.org,2002:timestamp", "tag:yaml.org,2002:value"}
    Loader.yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in dropped]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    for tag, rx, first in ((_BOOL, _BOOL_RE, "tTfF"), (_INT, _INT_RE, "-+0123456789"),
                           (_FLOAT, _FLOAT_RE, "-+0123456789.")):
        Loader.add_implicit_resolver(tag, re.compile(rf"^(?:{rx.pattern})$"), list(first))
    return Loader


_LOADER = _core_loader_class()


def _scan_events(text: str, file: str) -> None:
    """Reject, before composing, what would exhaust the composer: nesting deeper than
    :data:`MAX_DEPTH` (the composer recurses), more than :data:`MAX_NODES` nodes, and
    an alias used inside its own anchor (a recursive structure). Stops at the first,
    naming its field path."""
    count = 0
    # One frame per open collection: [anchor, is_mapping, next index or key, awaiting key]
    frames: list = []

    def fail(event, message: str):
        path = tuple(_frame_part(f) for f in frames)
        if frames and frames[-1][1] and frames[-1][3]:  # the event is a key: name its mapping
            path = path[:-1]
        m = event.start_mark
        raise MissionError(Problem(path, message, file, m.line + 1, m.column + 1))

    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, yaml.CollectionEndEvent):
            frames.pop()
            if frames:
                _advance(frames[-1], None)
            continue
        if not isinstance(event, yaml.NodeEvent):
            continue
        count += 1
        if count > MAX_NODES:
            fail(event, f"more than {MAX_NODES} YAML values: a mission is far smaller")
        if isinstance(event, yaml.AliasEvent) and any(f[0] == event.anchor for f in frames):
            fail(event, f"recursive alias '*{_clip(event.anchor)}': it is used inside the "
                 "value it names, which would be infinite")
        if isinstance(event, yaml.CollectionStartEvent):
            if len(frames) >= MAX_DEPTH:
                fail(event, f"nesting deeper than {MAX_DEPTH} levels: a mission is far flatter")
            frames.append([event.anchor, isinstance(event, yaml.MappingStartEvent), 0, True])
        elif frames:
            _advance(frames[-1], event.value if isinstance(event, yaml.ScalarEvent) else None)


def _frame_part(frame: list):
    """The path component of the value being read in an open collection (see _scan_events)."""
    _, is_mapping, where, awaiting_key = frame
    if not is_mapping:
        return where
    return "?" if awaiting_key or where is None else where  # "?": a key that is no string


def _advance(frame: list, scalar: str | None) -> None:
    """A node of ``frame``'s collection is complete: move to the next index or key."""
    if not frame[1]:
        frame[2] += 1
    elif frame[3]:  # that node was a key: its value comes next
        frame[2], frame[3] = scalar, False
    else:
        frame[2], frame[3] = 0, True


def _to_data(root: yaml.Node, file: str) -> tuple[Any, SourceMap]:
    """Turn a composed YAML node tree into plain data, recording positions."""
    values: dict = {}
    keys: dict = {}
    count = 0

    def fail(node: yaml.Node, path: tuple, message: str):
        m = node.start_mark
        raise MissionError(Problem(path, message, file, m.line + 1, m.column + 1))

    def scalar(node: yaml.ScalarNode, path: tuple):
        text, tag = node.value, node.tag
        if tag == _STR:
            return text
        if tag == _NULL:
            return None
        if tag == _BOOL and _BOOL_RE.fullmatch(text):
            return text.lower() == "true"
        if tag == _INT and _INT_RE.fullmatch(text):
            if len(text.lstrip("+-")) > MAX_INT_DIGITS:
                fail(node, path, f"an integer of {len(text.lstrip('+-'))} digits is out of any "
                     "physical range")
            return int(text)
        if tag == _FLOAT and _FLOAT_RE.fullmatch(text):
            low = text.lower()
            return math.nan if low == ".nan" else float(low.replace(".inf", "inf"))
        allowed = {_BOOL: "true or false", _INT: "a decimal integer"}.get(tag, "a decimal number")
        fail(node, path, f"{_clip(text)!r} is not a valid {_tag(tag)} value: write {allowed}")

    def walk(node: yaml.Node, path: tuple, depth: int):
        nonlocal count
        count += 1
        if count > MAX_NODES:
            fail(node, path, f"the document expands to more than {MAX_NODES} values "
                 "(aliases repeated too often?); a mission is far smaller")
        if depth > MAX_DEPTH:
            fail(node, path, f"nesting deeper than {MAX_DEPTH} levels (aliases inside aliases?)")
        values.setdefault(path, (node.start_mark.line + 1, node.start_mark.column + 1))
        if isinstance(node, yaml.MappingNode):
            if node.tag != "tag:yaml.org,2002:map":
                fail(node, path, f"YAML tag {_tag(node.tag)} is not allowed: only plain mappings, "
                     "lists, strings, numbers, booleans and null")
            out: dict = {}
            for k, v in node.value:
                if k.tag == "tag:yaml.org,2002:merge":
                    fail(k, path, "merge keys ('<<') are not supported; write the keys out")
                if not isinstance(k, yaml.ScalarNode) or k.tag != _STR:
                    what = ("a list" if isinstance(k, yaml.SequenceNode)
                            else "a mapping" if isinstance(k, yaml.MappingNode)
                            else f"{_SCALAR_KINDS.get(k.tag, _tag(k.tag))} ({_clip(k.value)!r})")
                    fail(k, path, f"mapping keys must be plain strings (field names), not {what}")
                name = k.value
                if name in out:
                    first = keys[path + (name,)]
                    fail(k, path + (name,), f"duplicate key {_clip(name)!r} (first given at line "
                         f"{first[0]}): give each key once")
                keys[path + (name,)] = (k.start_mark.line + 1, k.start_mark.column + 1)
                out[name] = walk(v, path + (name,), depth + 1)
            return out
        if isinstance(node, yaml.SequenceNode):
            if node.tag != "tag:yaml.org,2002:seq":
                fail(node, path, f"YAML tag {_tag(node.tag)} is not allowed: only plain lists, "
                     "mappings, strings, numbers, booleans and null")
            return [walk(item, path + (i,), depth + 1) for i, item in enumerate(node.value)]
        if node.tag not in _CORE_SCALARS:
            fail(node, path, f"YAML tag {_tag(node.tag)} is not allowed: only plain strings, "
                 "numbers, booleans and null (quote the value if it is text)")
        return scalar(node, path)

    data = walk(root, (), 0)
    return data, SourceMap(file, values, keys)


def _position(raw: bytes, index: int) -> tuple[int, int]:
    """1-based line and column (in characters) of byte ``index`` of ``raw``."""
    start = raw.rfind(b"\n", 0, index) + 1
    return raw.count(b"\n", 0, index) + 1, len(raw[start:index].decode("utf-8", "replace")) + 1


def _read(path: Path) -> tuple[str, bytes]:
    display = str(path)
    try:
        if path.is_dir():
            raise MissionError(Problem((), "is a directory, not a mission file", display))
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except MissionError:
        raise
    except FileNotFoundError:
        raise MissionError(Problem((), "no such file", display)) from None
    except OSError as exc:
        raise MissionError(Problem((), f"cannot read: {exc.strerror or exc}", display)) from None
    return display, raw


@contextlib.contextmanager
def _without_pydantic_plugins() -> Iterator[None]:
    """Build the mission models' validators (on their first use) without pydantic plugins.

    Looking for plugins scans the entry points of every installed distribution at the first
    schema build of the process: about 5 ms with the 117 distributions of this project's
    environment, more in a larger one. The mission models are odinc's own boundary check, not an interface that
    instrumentation plugins are meant to observe; Typer builds its parameter adapters
    without plugins for the same reason. Only the process-wide ``PYDANTIC_DISABLE_PLUGINS``
    switches them off, so, as Typer does, it is set for the duration of the call only and
    the user's own setting, if any, is put back.
    """
    saved = os.environ.get("PYDANTIC_DISABLE_PLUGINS")
    os.environ["PYDANTIC_DISABLE_PLUGINS"] = "__all__"
    try:
        yield
    finally:
        if saved is None:
            del os.environ["PYDANTIC_DISABLE_PLUGINS"]
        else:
            os.environ["PYDANTIC_DISABLE_PLUGINS"] = saved


def parse_mission_text(raw: bytes, display: str, stem: str) -> LoadedMission:
    """Validate the bytes of a mission file; see :func:`load_mission`."""
    if len(raw) > MAX_FILE_BYTES:
        raise MissionError(Problem((), f"larger than {MAX_FILE_BYTES} bytes: not a mission file", display))
    if b"\x00" in raw:
        raise MissionError(Problem((), "contains NUL bytes: a binary file, not a YAML mission",
                                   display, *_position(raw, raw.index(b"\x00"))))
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MissionError(Problem((), f"not UTF-8 text (byte {exc.start}): a mission is a YAML "
                                   "text file; save it as UTF-8", display,
                                   *_position(raw, exc.start))) from None
    try:
        _scan_events(text, display)
        nodes = list(yaml.compose_all(text, Loader=_LOADER))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        what = exc.problem or "malformed YAML"
        if exc.context:
            what = f"{exc.context}, {what}"
        line, col = (mark.line + 1, mark.column + 1) if mark else (None, None)
        raise MissionError(Problem((), f"malformed YAML: {what}", display, line, col)) from None
    except yaml.YAMLError as exc:
        raise MissionError(Problem((), f"malformed YAML: {exc}", display)) from None
    if len(nodes) != 1 or nodes[0] is None:
        msg = ("the file is empty" if not nodes or nodes[0] is None
               else f"holds {len(nodes)} YAML documents; a mission is one")
        mark = nodes[1].start_mark if len(nodes) > 1 else None
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        raise MissionError(Problem((), msg + ": a mission is a mapping with 'odinc: 1', "
                                   "'vehicle' and 'legs'", display, line, col))
    data, source = _to_data(nodes[0], display)
    if not isinstance(data, dict):
        raise MissionError(_problem_at(source, (), "a mission is a mapping with 'odinc: 1', "
                                       f"'vehicle' and 'legs', not {_kind_of(data)}"))
    version = data.get("odinc")
    if type(version) is not int or version != 1:
        where = ("odinc",) if "odinc" in data else ()
        got = "missing" if "odinc" not in data else _show(version)
        raise MissionError(_problem_at(source, where, f"format version: 'odinc: 1' is required "
                                       f"(got {got}); this odinc reads format version 1"))
    try:
        with _without_pydantic_plugins():
            mission = Mission.model_validate(data)
    except ValidationError as exc:
        raise MissionError(_pydantic_problems(exc, data, source)) from None
    name = mission.name or stem
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}", name):
        raise MissionError(_problem_at(source, (), f"the file name {_show(stem)} cannot name the "
                                       "outputs; set 'name:' (letters, digits, '.', '_', '-')"))
    return LoadedMission(mission, name, source, raw)


def load_mission(path: str | Path) -> LoadedMission:
    """Read, safe-parse and validate a mission file.

    Raises
    ------
    MissionError
        With one located :class:`~odinc.errors.Problem` per thing wrong.
    """
    p = Path(path)
    display, raw = _read(p)
    return parse_mission_text(raw, display, p.stem)


def _data_path(loc: tuple, data: Any) -> tuple:
    """Map a Pydantic error location onto the data: drop union tags and model names."""
    out: list = []
    node = data
    for part in loc:
        if isinstance(node, dict) and part in node or isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(part)
            node = node[part]
        elif isinstance(node, dict) and isinstance(part, str) and part in LEG_KINDS + ("function-after",):
            continue  # the discriminator's tag: not part of the file
        elif isinstance(node, dict) and isinstance(part, str) and not part[:1].islower():
            continue  # a model or union-member name
        else:
            out.append(part)
            node = None
    return tuple(out)


def _pydantic_problems(exc: ValidationError, data: Any, source: SourceMap) -> list[Problem]:
    problems: list[Problem] = []
    seen: set = set()
    errors = exc.errors(include_url=False)
    lengths: dict = {}  # fixed-length list → its length, from the items Pydantic found missing
    for err in errors:
        loc = _data_path(tuple(err["loc"]), data)
        if err["type"] == "missing" and loc and isinstance(loc[-1], int):
            lengths[loc[:-1]] = max(lengths.get(loc[:-1], 0), loc[-1] + 1)
    for err in errors:
        path = _data_path(tuple(err["loc"]), data)
        ctx = err.get("ctx") or {}
        msg = _message(err)
        key = False
        if err["type"] == "extra_forbidden":
            parent = path[:-1]
            allowed = _allowed_keys(parent, _get(data, parent))
            close = difflib.get_close_matches(str(path[-1]), allowed, n=1, cutoff=0.6)
            hint = f"did you mean '{close[0]}'? " if close else ""
            msg = f"unknown key {_show(path[-1])}: {hint}allowed here: {', '.join(allowed)}"
            key = True
        elif (err["type"] == "missing" and path and isinstance(path[-1], int)
              and isinstance(_get(data, path[:-1]), list)):
            got = len(_get(data, path[:-1]))
            path = path[:-1]
            msg = f"has {got} items; expected {lengths[path]}"
        elif "at" in ctx:  # a model validator naming the field it is about
            at = ctx["at"]
            path = path + (tuple(at) if isinstance(at, tuple) else (at,))
        elif err["type"] == "leg_kind" and not isinstance(_get(data, path), dict):
            msg = (f"a leg is a mapping with 'kind' (one of: {', '.join(LEG_KINDS)}), "
                   f"got {_show(_get(data, path))}")
        elif err["type"] == "leg_kind" and "kind" in _get(data, path):
            kind = _get(data, path)["kind"]
            close = difflib.get_close_matches(str(kind), LEG_KINDS, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            path = path + ("kind",)
            msg = f"unknown leg kind {_show(kind)}: {hint}allowed: {', '.join(LEG_KINDS)}"
        ident = (path, msg)
        if ident in seen:
            continue
        seen.add(ident)
        problems.append(_problem_at(source, path, msg, key=key))
    return problems


_MODEL_BY_KEY = {
    "vehicle": VehicleSpec, "thrusters": ThrustersSpec, "start": Start,
    "discretise": Discretise, "curve": CurveSpec,
}
_LEG_MODELS = {
    "translate": TranslateLeg, "rotate": RotateLeg, "twist": TwistLeg, "hold": HoldLeg,
    "settle": SettleLeg, "parallel": ParallelLeg, "sequence": SequenceLeg,
}
_MODEL_BY_KEY.update({"bulb": BulbSpec, "camera": CameraSpec})
_LEG_MODELS.update({
    "front-arc": FrontArcLeg, "top-pass": PassLeg, "bottom-pass": PassLeg,
    "side-transects": SideTransectsLeg, "bulb-survey": BulbSurveyLeg,
})


def _allowed_keys(parent_path: tuple, parent: Any) -> list[str]:
    """The keys the mapping at ``parent_path`` may have, for "did you mean" hints."""
    model: type[BaseModel] = Mission
    if parent_path:
        last = parent_path[-1]
        if isinstance(parent, dict) and parent.get("kind") in _LEG_MODELS:
            model = _LEG_MODELS[parent["kind"]]
        elif isinstance(last, int) and len(parent_path) >= 2 and parent_path[-2] == "units":
            model = ThrusterUnit
        else:
            model = _MODEL_BY_KEY.get(last, model)
    return [f.alias or name for name, f in model.model_fields.items()]


def _get(data: Any, path: tuple) -> Any:
    for part in path:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _message(err: dict) -> str:
    """Pydantic's message, rephrased to say what is allowed."""
    t, ctx, got = err["type"], err.get("ctx") or {}, err.get("input")
    shown = _show(got)
    if t == "missing":
        return "required field is missing"
    if t in ("float_type", "float_parsing"):
        return f"must be a number, got {shown}" + _yaml11_hint(got)
    if t == "finite_number":
        return f"must be a finite number, got {shown}"
    if t in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        lo_hi = {"greater_than": "> {gt}", "greater_than_equal": ">= {ge}",
                 "less_than": "< {lt}", "less_than_equal": "<= {le}"}[t].format(**ctx)
        return f"{shown} is out of range: must be {lo_hi}"
    if t == "literal_error":
        expected = str(ctx.get("expected"))
        close = difflib.get_close_matches(str(got), re.findall(r"'([^']*)'", expected), n=1)
        hint = f"did you mean '{close[0]}'? " if close and isinstance(got, str) else ""
        return f"{shown} is not allowed: {hint}expected {expected}"
    if t in ("tuple_type", "list_type"):
        return f"must be a list, got {shown}"
    if t == "too_long" and ctx.get("field_type") == "Tuple":
        return f"has {ctx.get('actual_length')} items; expected {ctx.get('max_length')}"
    if t in ("too_short", "too_long"):
        return (f"has {ctx.get('actual_length')} items; "
                f"expected {'at least ' + str(ctx.get('min_length')) if t == 'too_short' else 'at most ' + str(ctx.get('max_length'))}")
    if t == "model_type" or t == "model_attributes_type" or t == "dict_type":
        return f"must be a mapping of keys, got {shown}"
    if t == "string_type":
        return f"must be a string, got {shown}"
    if t == "string_pattern_mismatch":
        return f"{shown} is not a valid name: letters, digits, '.', '_', '-' (at most 64, no spaces)"
    if t == "bool_type":
        return f"must be true or false, got {shown}"
    if t == "string_too_long":
        return f"is too long: at most {ctx.get('max_length')} characters"
    return err["msg"]


def _show(value: Any) -> str:
    """A value for a message: short, and quoted so that no control character reaches a
    terminal."""
    if isinstance(value, (dict, list)):
        return "a mapping" if isinstance(value, dict) else f"a list of {len(value)}"
    if value is None or isinstance(value, bool):  # as YAML spells them
        return {None: "null", True: "true", False: "false"}[value]
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _tag(tag: str) -> str:
    """A YAML tag as written: ``!!python/object/apply:os.system``, ``!foo``."""
    short = "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") else tag
    return repr(_clip(short, 60))


def _clip(text: str, limit: int = 40) -> str:
    """``text`` cut to ``limit`` characters (quote it with ``!r`` when showing it)."""
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _kind_of(value: Any) -> str:
    """What a YAML value is, for a message: ``a list``, ``the text 'abc'``, ..."""
    if isinstance(value, list):
        return "a list"
    if isinstance(value, str):
        return f"the text {_show(value)}"
    if value is None or isinstance(value, bool):
        return f"the value {_show(value)}"
    return f"the number {_show(value)}"


def _yaml11_hint(value: Any) -> str:
    """`` (write ...)`` when ``value`` is text that YAML 1.1 would read as a number."""
    if isinstance(value, str):
        for rx, hint in _YAML11_HINTS:
            if rx.fullmatch(value):
                return f" ({hint})"
    return ""
