"""The field types every part of the mission schema shares, and the physical limits.

Numbers are strict floats (ints accepted, booleans and strings not), finite and inside a
physically sensible range; ``duration_s`` is seconds or ``auto``; names are one token.
:class:`StrictModel` is the base of every mission model: unknown keys are errors.
"""

# No ``from __future__ import annotations`` in the modules that define mission models: with
# it, pydantic compiles and evaluates every field's annotation string when the models are
# created, a cost every run pays. The few forward references are quoted instead.
import re
from collections.abc import Callable
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidatorFunctionWrapHandler,
    WithJsonSchema,
    WrapValidator,
)
from pydantic_core import PydanticCustomError, core_schema

from odinc.mission.limits import AUTO, MAX_ANGLE_DEG, MAX_DISTANCE_M, MAX_DURATION_S, MIN_DURATION_S
from odinc.mission.quoting import show, yaml11_hint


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

#: Characters a label printed in odinc's messages may not hold: the controls (a newline let
#: a leg name fake a located error line of its own, ESC and BEL reached the terminal; found
#: by an attack), the line and paragraph separators, and the bidirectional marks and
#: overrides (U+202E reverses what follows it on the screen).
_UNPRINTABLE = re.compile("[\u0000-\u001f\u007f-\u009f\u061c\u200e\u200f\u2028-\u202e"
                          "\u2066-\u2069]")


def _printable(text: str) -> str:
    found = _UNPRINTABLE.search(text)
    if found is not None:
        raise PydanticCustomError(
            "unprintable_label",
            "{code} at character {place}: a name may not hold control, line-separator or "
            "text-direction characters (it is printed in messages); allowed: up to 64 "
            "printable characters", {"code": f"U+{ord(found.group()):04X}",
                                     "place": found.start() + 1})
    return text


#: A leg's ``name``: free text (spaces and any script), up to 64 printable characters.
Label = Annotated[str, Field(max_length=64, json_schema_extra={
    "pattern": "^[^\u0000-\u001f\u007f-\u009f\u061c\u200e\u200f\u2028-\u202e"
               "\u2066-\u2069]*$"}), AfterValidator(_printable)]



def _duration_or_auto(value: Any, handler: ValidatorFunctionWrapHandler) -> Any:
    """A motion leg's ``duration_s``: seconds (validated as :data:`Duration`) or ``auto``.

    The field holds the float, or the string ``"auto"`` until the pipeline replaces it."""
    if isinstance(value, str):
        if value == AUTO:
            return value
        hint = "did you mean 'auto'? " if value.strip().casefold() == AUTO else ""
        written = yaml11_hint(value)  # " (write ...)": its words are the message's end here
        raise PydanticCustomError(
            "duration_or_auto", "must be a number of seconds or 'auto', got {got}: {hint}{extra}",
            {"got": show(value), "hint": hint,
             "extra": (written[2:-1] if written else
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
