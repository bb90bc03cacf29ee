"""The legs of a mission (spec 3.3): motion legs, their groups, and the geometric legs.

Motion legs (``translate``, ``rotate``, ``twist``, ``hold``, ``settle``) are planned as
they are; ``parallel`` and ``sequence`` group them; the geometric legs of a bulbous-bow
survey (issue #5; their models in :mod:`odinc.mission.geometric`) are expanded into motion
legs by :mod:`odinc.compiler.survey.legs`. :data:`Leg` is any of them, told apart by
``kind``.
"""

# No ``from __future__ import annotations`` (see odinc.mission.fields); forward references
# are quoted.
import difflib
import math
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError, core_schema

from odinc.mission.fields import (
    AngleDeg,
    AngleVec,
    AttitudeDeg,
    DistanceVec,
    Duration,
    DurationOrAuto,
    Profile,
    StrictFloat,
    no_auto,
)
from odinc.mission.leg_base import _Leg
from odinc.mission.limits import AXES, auto_legs, unit_axis
from odinc.mission.quoting import show


class TranslateLeg(_Leg):
    kind: Literal["translate"]
    delta_m: DistanceVec
    frame: Literal["body", "earth"] = "body"
    duration_s: DurationOrAuto
    profile: Profile | None = None


_AxisComponent = Annotated[float, StrictFloat(-1e6, 1e6)]


class RotateLeg(_Leg):
    kind: Literal["rotate"]
    # The vector's components bounded as its length is (the validator below; the schema says it).
    axis: Literal["roll", "pitch", "yaw"] | tuple[_AxisComponent, _AxisComponent, _AxisComponent]
    angle_deg: AngleDeg
    duration_s: DurationOrAuto
    profile: Profile | None = None

    @field_validator("axis", mode="before")
    @classmethod
    def _axis(cls, a: Any) -> Any:
        allowed = ("roll, pitch, yaw or a non-zero body vector [ax, ay, az] (of length 1e-9 to "
                   "1e6: it is scaled to unit length)")
        if isinstance(a, str):
            if a in AXES:
                return a
            close = difflib.get_close_matches(a, list(AXES), n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise PydanticCustomError("bad_axis", "unknown axis {a}: {hint}allowed: {allowed}",
                                      {"a": show(a), "hint": hint, "allowed": allowed})
        ok = (isinstance(a, (list, tuple)) and len(a) == 3
              and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                      for x in a))
        norm = math.sqrt(sum(x * x for x in a)) if ok else 0.0
        if not ok or norm < 1e-9 or norm > 1e6:
            raise PydanticCustomError("bad_axis", "axis must be {allowed}, got {got}",
                                      {"allowed": allowed, "got": show(a)})
        return unit_axis(a)

    @property
    def axis_vector(self) -> tuple[float, float, float]:
        return AXES[self.axis] if isinstance(self.axis, str) else self.axis


class TwistLeg(_Leg):
    kind: Literal["twist"]
    linear_m: DistanceVec = (0.0, 0.0, 0.0)
    angular_deg: AngleVec = (0.0, 0.0, 0.0)
    duration_s: DurationOrAuto
    profile: Profile | None = None


class HoldLeg(_Leg):
    kind: Literal["hold"]
    duration_s: Duration

    _auto = field_validator("duration_s", mode="before")(no_auto(
        "hold", "its control, the restoring compensation, is the same however long it lasts, "
        "so no thruster limit fixes its duration"))


class SettleLeg(_Leg):
    kind: Literal["settle"]
    attitude_deg: AttitudeDeg
    duration_s: Duration
    profile: Profile | None = None

    _auto = field_validator("duration_s", mode="before")(no_auto(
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
    legs: list["Leg"] = Field(min_length=1)  # no cap: the duration and sample limits bound a mission


#: The motion legs' models by kind.
MOTION_LEG_MODELS: "dict[str, type[_Leg]]" = {
    "translate": TranslateLeg, "rotate": RotateLeg, "twist": TwistLeg, "hold": HoldLeg,
    "settle": SettleLeg, "parallel": ParallelLeg, "sequence": SequenceLeg}
#: The geometric legs' kinds (expanded into motion legs before planning) and their models'
#: names in :mod:`odinc.mission.geometric`, which only a mission with one of them imports:
#: creating their classes is ~15 M instructions, 1.5 % of the start-up of a Typer and
#: pydantic program, that a mission of motion legs would pay for nothing.
_GEOMETRIC = {"front-arc": "FrontArcLeg", "top-pass": "PassLeg", "bottom-pass": "PassLeg",
              "side-transects": "SideTransectsLeg", "bulb-survey": "BulbSurveyLeg"}
SURVEY_LEG_KINDS = tuple(_GEOMETRIC)
#: Every leg kind, in the order messages list them.
LEG_KINDS = tuple(MOTION_LEG_MODELS) + SURVEY_LEG_KINDS


def leg_model(kind: Any) -> "type[_Leg] | None":
    """The model of a leg ``kind`` (None for no kind of :data:`LEG_KINDS`): the one way the
    kinds are told apart."""
    if not isinstance(kind, str):
        return None
    model = MOTION_LEG_MODELS.get(kind)
    if model is None and kind in _GEOMETRIC:
        from odinc.mission import geometric

        model = getattr(geometric, _GEOMETRIC[kind])
    return model


def _leg_kind(data: Any) -> str | None:
    """A leg's ``kind`` (a mapping's key or an object's attribute) when it is a string."""
    kind = data.get("kind") if isinstance(data, dict) else getattr(data, "kind", None)
    return kind if isinstance(kind, str) else None


_LEG_KIND_ERROR = "every leg needs 'kind', one of: " + ", ".join(LEG_KINDS)


def _validate_leg(data: Any, info: Any) -> "_Leg":
    """One leg, by the model of its ``kind`` (``leg_kind`` if it has none of
    :data:`LEG_KINDS`, as the discriminated union's custom error was). The validation
    context is passed on; ``strict`` is not (pydantic does not tell a validator)."""
    model = leg_model(_leg_kind(data))
    if model is None:
        raise PydanticCustomError("leg_kind", _LEG_KIND_ERROR)
    return model.model_validate(data, context=info.context)  # its errors, below the leg's


class _ByKind:
    """Pydantic metadata of :data:`Leg`: each leg is validated by the model of its kind,
    whose core schema pydantic builds the first time a leg of that kind is validated. A
    discriminated union builds the schemas of all twelve kinds when the mission's schema
    is built (25–31 M instructions of an ``odinc table`` run, issue #12, while a paper
    mission uses one to three kinds). The errors are the union's (the same types,
    messages and inputs; the tag is no longer in their locations, which
    :mod:`odinc.mission.messages` dropped anyway), and so is the JSON Schema."""

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        return core_schema.with_info_plain_validator_function(_validate_leg)

    def __get_pydantic_json_schema__(self, schema: Any, handler: Any) -> Any:
        # The union's: one of the models (each once: PassLeg has two kinds), by reference.
        # The outermost legs write the models' definitions; a parallel's or a sequence's
        # legs, inside them, refer to the definitions (the models' core refs) instead, as
        # the union's recursion did.
        # The depth is kept on the generator (one per schema being written, so per thread).
        models = [m for m in dict.fromkeys(map(leg_model, LEG_KINDS)) if m is not None]
        generator = handler.generate_json_schema  # its generate_inner writes definitions
        if getattr(generator, "_odinc_leg_depth", 0):
            return {"oneOf": [handler(core_schema.definition_reference_schema(_core_ref(m)))
                              for m in models]}
        generator._odinc_leg_depth = 1
        try:
            return {"oneOf": [generator.generate_inner(m.__pydantic_core_schema__) for m in models]}
        finally:
            generator._odinc_leg_depth = 0


def _core_ref(model: "type[_Leg]") -> str:
    """The core ref of a model's schema (on the schema or the model schema it wraps)."""
    node: Any = model.__pydantic_core_schema__
    while "ref" not in node:
        node = node["schema"]
    return node["ref"]


#: A leg of any kind (the model of each kind, :func:`leg_model`, told apart by ``kind``).
Leg = Annotated[_Leg, _ByKind()]
