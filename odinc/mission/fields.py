"""The field types every part of the mission schema shares, and the physical limits.

Numbers are strict floats (ints accepted, booleans and strings not), finite and inside a
physically sensible range; ``duration_s`` is seconds or ``auto``; names are one token.
:class:`StrictModel` is the base of every mission model: unknown keys are errors.
"""

# No ``from __future__ import annotations`` in the modules that define mission models: with
# it, pydantic compiles and evaluates every field's annotation string when the models are
# created, a cost every run pays. The few forward references are quoted instead.
from collections.abc import Callable
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidatorFunctionWrapHandler,
    WithJsonSchema,
    WrapValidator,
)
from pydantic_core import PydanticCustomError, core_schema

from odinc.mission.quoting import show, yaml11_hint

# Sensible physical ranges (each a bound a real mission of a hull-survey AUV stays inside).
MAX_DURATION_S = 86_400.0  # one day, for a leg and for the whole mission
# A leg under 10 ms is no motion ODIN can fly (its ramps alone last 0.9 s); one under the
# schedule's 1e-9 s breakpoint resolution would even vanish from the schedule unnoticed.
MIN_DURATION_S = 0.01
MAX_SAMPLES = 1_000_000  # thruster samples of a mission (one day at the default 10 Hz)
MAX_DISTANCE_M = 10_000.0  # a leg's translation or a position: 10 km
MAX_ANGLE_DEG = 3_600.0  # ten turns
MAX_DEPTH_M = 11_000.0  # the deepest ocean
# Mean rates of a leg. ODIN surveys at about 0.2 m/s and no hovering survey AUV reaches
# 10 m/s or one turn a second; faster legs are typos (a missing decimal point), and
# would only cost minutes of numerical planning before failing as saturated.
MAX_SPEED_M_S = 10.0
MAX_TURN_RATE_DEG_S = 360.0

# Physical floors (issue #25): every positive length, rate, angle, time and force has one, so
# that no subnormal or absurdly small number (5e-324, 1e-307, a ramp of 1e-15 s) reaches the
# arithmetic, where it overflowed a count, divided by zero or merged two knots. Each is far
# below anything ODIN (0.64 m across, 0.2 m/s, 10 Hz) can resolve or fly, and far above
# the numerical resolution of the stages (1e-9 s breakpoints, 1e-9 m motions).
#: A gap, standoff, spacing or range, m: 1 mm (ODIN's navigation resolves centimetres).
MIN_LENGTH_M = 0.001
#: A speed along a survey, m/s: 1 mm/s (a 10 m transect would last almost 3 h).
MIN_SPEED_M_S = 0.001
#: A turn rate, deg/s: 0.1 deg/s (a half turn in 30 minutes).
MIN_TURN_RATE_DEG_S = 0.1
#: A ramp of the schedule, s: 10 ms (one sample at the highest sample rate, 1000 Hz, is 1 ms;
#: ODIN's thrusters need about a second: the default is 0.9 s).
MIN_RAMP_S = 0.01
#: The schedule's sample rate, Hz: 0.1 Hz (a sample every 10 s; ODIN runs at 10 Hz).
MIN_SAMPLE_RATE_HZ = 0.1
#: A longest held plateau of the shooting fit, s: 0.1 s (the fit's knots come no closer).
MIN_MAX_PLATEAU_S = 0.1
#: A camera's full angle of view, deg: 1 deg (a telephoto lens; ODIN's camera sees 60 x 45).
MIN_FOV_DEG = 1.0
#: A weight or buoyancy, N: 0.01 N (the lightest vehicle allowed, 0.1 kg, weighs 0.98 N).
MIN_FORCE_N = 0.01


class StrictFloat:
    """Pydantic metadata: a strict float, optionally bounded (``ge``, ``le``, ``gt``).

    ``Annotated[float, StrictFloat(ge=lo, le=hi)]`` is the core schema that
    ``Annotated[float, Strict(), Field(ge=lo, le=hi)]`` generates (the same checks, error
    types and JSON Schema; a test compares the two), returned directly. Pydantic's general
    path passes each piece of annotated-types metadata through a runtime-protocol
    ``isinstance`` that is slow on Python 3.11; with about 115 numbers in the schema, it made
    up a large part of building the mission schema, which every odinc run pays once.
    """

    __slots__ = ("ge", "gt", "le")

    def __init__(self, ge: float | None = None, le: float | None = None, gt: float | None = None):
        self.ge, self.le, self.gt = ge, le, gt

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        return core_schema.float_schema(strict=True, ge=self.ge, le=self.le, gt=self.gt)


Real = Annotated[float, StrictFloat()]
"""A finite float; ints are accepted, booleans and strings are not."""

Duration = Annotated[float, StrictFloat(ge=MIN_DURATION_S, le=MAX_DURATION_S)]
Distance = Annotated[float, StrictFloat(ge=-MAX_DISTANCE_M, le=MAX_DISTANCE_M)]
AngleDeg = Annotated[float, StrictFloat(ge=-MAX_ANGLE_DEG, le=MAX_ANGLE_DEG)]
DistanceVec = tuple[Distance, Distance, Distance]
AngleVec = tuple[AngleDeg, AngleDeg, AngleDeg]
#: An attitude (roll, pitch, yaw), degrees: pitch short of the Euler angles' singularity.
AttitudeDeg = tuple[Annotated[float, StrictFloat(ge=-180, le=180)],
                    Annotated[float, StrictFloat(ge=-89, le=89)],
                    Annotated[float, StrictFloat(ge=-360, le=360)]]
#: A direction as given, any non-zero length (normalised on load).
DirectionVec = tuple[Annotated[float, StrictFloat(ge=-1e3, le=1e3)],
                     Annotated[float, StrictFloat(ge=-1e3, le=1e3)],
                     Annotated[float, StrictFloat(ge=-1e3, le=1e3)]]
Profile = Literal["cubic", "quintic"]
Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")]

#: ``duration_s: auto``: the shortest duration for which no thruster leaves (1 − margin)
#: of its range (issue #3; resolved by :func:`odinc.compiler.auto.duration.resolve_auto_durations`).
AUTO = "auto"


def _duration_or_auto(value: Any, handler: ValidatorFunctionWrapHandler) -> Any:
    """A motion leg's ``duration_s``: seconds (validated as :data:`Duration`) or ``auto``.

    The field holds the float, or the string ``"auto"`` until the pipeline replaces it."""
    if isinstance(value, str):
        if value == AUTO:
            return value
        hint = "did you mean 'auto'? " if value.strip().casefold() == AUTO else ""
        raise PydanticCustomError(
            "duration_or_auto", "must be a number of seconds or 'auto', got {got}: {hint}{extra}",
            {"got": show(value), "hint": hint,
             "extra": (yaml11_hint(value).strip(" ()") or
                       "'auto' is the shortest duration that keeps every thruster within "
                       "(1 - thrusters.margin) of its range")},
        )
    return handler(value)


# For type checkers the field is a float: it holds "auto" only between loading and the
# pipeline's resolve_auto_durations, and every reader of a number checks for AUTO first.
DurationOrAuto = Annotated[
    Duration,
    WrapValidator(_duration_or_auto),
    WithJsonSchema({"anyOf": [
        {"type": "number", "minimum": MIN_DURATION_S, "maximum": MAX_DURATION_S},
        {"const": AUTO, "description": "the shortest duration that keeps every thruster within "
                                       "(1 - thrusters.margin) of its thrust range"},
    ]}),
]


def no_auto(kind: str, why: str) -> Callable[[Any], Any]:
    """A before-validator refusing ``duration_s: auto`` on a leg whose control does not
    depend on its duration, saying why."""

    def check(value: Any) -> Any:
        if isinstance(value, str) and value == AUTO:
            raise PydanticCustomError(
                "auto_not_here", "'auto' is not available for a '{kind}': {why}; give a number "
                "of seconds", {"kind": kind, "why": why})
        return value

    return check


class StrictModel(BaseModel):
    """Base of every mission model: unknown keys are errors (with a suggestion, see
    :func:`odinc.mission.messages.allowed_keys`), numbers finite."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, defer_build=True)


class OnItsOwn:
    """Pydantic metadata of a section of the mission: ``Annotated[Model, OnItsOwn(Model)]``
    (``optional=True`` for ``Model | None``) is validated by the model's own schema, which
    pydantic builds the first time a file gives the section.

    Most missions leave ``thrusters``, ``bulb`` and ``camera`` out; as plain model fields,
    their schemas were built on every run as part of the mission's (8 M instructions of an
    ``odinc table`` run, issue #12). The checks, the errors (types, messages, inputs and
    locations: the section's errors come back below its key) and the JSON Schema are the
    model field's (pydantic titles a field validated by a function, not one typed by a
    model: :meth:`odinc.mission.schema.Mission.__get_pydantic_json_schema__` drops the title).
    The validation context is passed on; ``strict`` is not.
    """

    __slots__ = ("model", "optional")

    def __init__(self, model: type[BaseModel], optional: bool = False):
        self.model, self.optional = model, optional

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        model, optional = self.model, self.optional

        def validate(value: Any, info: Any) -> Any:
            if value is None and optional:
                return None
            return model.model_validate(value, context=info.context)

        return core_schema.with_info_plain_validator_function(validate)

    def __get_pydantic_json_schema__(self, schema: Any, handler: Any) -> Any:
        inner: Any = self.model.__pydantic_core_schema__
        # The generator's own generate_inner writes the model's definition, as for a field.
        return handler.generate_json_schema.generate_inner(
            core_schema.nullable_schema(inner) if self.optional else inner)
