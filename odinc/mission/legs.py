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
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError, core_schema

from odinc.errors import FieldPath
from odinc.mission.fields import (
    AUTO,
    MAX_SPEED_M_S,
    MAX_TURN_RATE_DEG_S,
    AngleDeg,
    AngleVec,
    AttitudeDeg,
    DistanceVec,
    Duration,
    DurationOrAuto,
    Profile,
    Real,
    no_auto,
)
from odinc.mission.leg_base import _Leg, _MeanRate
from odinc.mission.quoting import show


def _translate_model() -> "type[_Leg]":
    class TranslateLeg(_Leg):
        __qualname__ = "TranslateLeg"  # as if defined at module level (pickling, schemas)
        kind: Literal["translate"]
        delta_m: DistanceVec
        frame: Literal["body", "earth"] = "body"
        duration_s: DurationOrAuto
        profile: Profile | None = None

        def _rates(self) -> tuple[_MeanRate, ...]:
            return (_MeanRate("delta_m", math.hypot(*self.delta_m), "m", MAX_SPEED_M_S),)

    return TranslateLeg


AXES: dict[str, tuple[float, float, float]] = {"roll": (1.0, 0.0, 0.0), "pitch": (0.0, 1.0, 0.0), "yaw": (0.0, 0.0, 1.0)}


def _rotate_model() -> "type[_Leg]":
    class RotateLeg(_Leg):
        __qualname__ = "RotateLeg"  # as if defined at module level (pickling, schemas)
        kind: Literal["rotate"]
        axis: Literal["roll", "pitch", "yaw"] | tuple[Real, Real, Real]
        angle_deg: AngleDeg
        duration_s: DurationOrAuto
        profile: Profile | None = None

        @field_validator("axis", mode="before")
        @classmethod
        def _axis(cls, a: Any) -> Any:
            allowed = "roll, pitch, yaw or a non-zero body vector [ax, ay, az]"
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
            return tuple(x / norm for x in a)

        def _rates(self) -> tuple[_MeanRate, ...]:
            return (_MeanRate("angle_deg", abs(self.angle_deg), "deg", MAX_TURN_RATE_DEG_S),)

        @property
        def axis_vector(self) -> tuple[float, float, float]:
            return AXES[self.axis] if isinstance(self.axis, str) else self.axis

    return RotateLeg


def _twist_model() -> "type[_Leg]":
    class TwistLeg(_Leg):
        __qualname__ = "TwistLeg"  # as if defined at module level (pickling, schemas)
        kind: Literal["twist"]
        linear_m: DistanceVec = (0.0, 0.0, 0.0)
        angular_deg: AngleVec = (0.0, 0.0, 0.0)
        duration_s: DurationOrAuto
        profile: Profile | None = None

        def _rates(self) -> tuple[_MeanRate, ...]:
            # A twist's body velocity is constant in direction: |linear| / T is its mean speed.
            return (_MeanRate("linear_m", math.hypot(*self.linear_m), "m", MAX_SPEED_M_S),
                    _MeanRate("angular_deg", math.hypot(*self.angular_deg), "deg", MAX_TURN_RATE_DEG_S))

    return TwistLeg


def _hold_model() -> "type[_Leg]":
    class HoldLeg(_Leg):
        __qualname__ = "HoldLeg"  # as if defined at module level (pickling, schemas)
        kind: Literal["hold"]
        duration_s: Duration

        _auto = field_validator("duration_s", mode="before")(no_auto(
            "hold", "its control, the restoring compensation, is the same however long it lasts, "
            "so no thruster limit fixes its duration"))

    return HoldLeg


def _settle_model() -> "type[_Leg]":
    class SettleLeg(_Leg):
        __qualname__ = "SettleLeg"  # as if defined at module level (pickling, schemas)
        kind: Literal["settle"]
        attitude_deg: AttitudeDeg
        duration_s: Duration
        profile: Profile | None = None

        _auto = field_validator("duration_s", mode="before")(no_auto(
            "settle", "its control is the constant hold wrench of the target attitude whatever its "
            "duration, so no thruster limit fixes it"))

    return SettleLeg


def _parallel_model() -> "type[_Leg]":
    class ParallelLeg(_Leg):
        __qualname__ = "ParallelLeg"  # as if defined at module level (pickling, schemas)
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

    return ParallelLeg


def _sequence_model() -> "type[_Leg]":
    class SequenceLeg(_Leg):
        __qualname__ = "SequenceLeg"  # as if defined at module level (pickling, schemas)
        kind: Literal["sequence"]
        legs: list["Leg"] = Field(min_length=1)  # no cap: the duration and sample limits bound a mission

    return SequenceLeg

#: The motion legs' kinds, the names of their models and the functions that create them.
_MOTION: "dict[str, tuple[str, Callable[[], type[_Leg]]]]" = {
    "translate": ("TranslateLeg", _translate_model), "rotate": ("RotateLeg", _rotate_model),
    "twist": ("TwistLeg", _twist_model), "hold": ("HoldLeg", _hold_model),
    "settle": ("SettleLeg", _settle_model), "parallel": ("ParallelLeg", _parallel_model),
    "sequence": ("SequenceLeg", _sequence_model)}
_KIND_OF_MODEL = {name: kind for kind, (name, _) in _MOTION.items()}


_CREATING = threading.Lock()  # one model per kind, even when threads (Dask's) unpickle legs


def _motion_model(kind: str) -> "type[_Leg]":
    """The model of a motion leg's ``kind``, created the first time it is needed (pydantic's
    class creation costs ~1.7 M instructions a model, issue #12: a paper mission uses one
    to four of the seven kinds) and kept as a module attribute under its name."""
    name, create = _MOTION[kind]
    model = globals().get(name)
    if model is None:
        with _CREATING:
            model = globals().get(name)
            if model is None:
                model = globals()[name] = create()
    return model


def __getattr__(name: str) -> Any:
    """``TranslateLeg`` … ``SequenceLeg``: the motion legs' models, created on first use."""
    kind = _KIND_OF_MODEL.get(name)
    if kind is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return _motion_model(kind)


class _LegModels(Mapping[str, "type[_Leg]"]):
    """Leg kind -> model, in the order messages list the kinds. Each model is created the
    first time its kind is looked up: the motion legs' here (:func:`_motion_model`), the
    geometric legs' by importing :mod:`odinc.mission.geometric` (a mission of motion legs never
    creates them)."""

    def __init__(self, motion: "dict[str, tuple[str, Callable[[], type[_Leg]]]]", geometric: dict[str, str]):
        self._motion, self._geometric = motion, geometric

    def __getitem__(self, kind: str) -> "type[_Leg]":
        if kind in self._motion:
            return _motion_model(kind)
        name = self._geometric[kind]
        from odinc.mission import geometric

        return getattr(geometric, name)

    def __iter__(self) -> Iterator[str]:
        yield from self._motion
        yield from self._geometric

    def __len__(self) -> int:
        return len(self._motion) + len(self._geometric)


#: The model of each leg kind, in the order messages list them.
#: The geometric legs' kinds and their models' names in :mod:`odinc.mission.geometric`.
_GEOMETRIC = {"front-arc": "FrontArcLeg", "top-pass": "PassLeg", "bottom-pass": "PassLeg",
              "side-transects": "SideTransectsLeg", "bulb-survey": "BulbSurveyLeg"}
LEG_MODELS: Mapping[str, "type[_Leg]"] = _LegModels(_MOTION, _GEOMETRIC)
LEG_KINDS = tuple(LEG_MODELS)
#: The geometric legs' kinds (their models in :mod:`odinc.mission.geometric`): expanded into
#: motion legs before planning.
SURVEY_LEG_KINDS = tuple(_GEOMETRIC)


def _leg_kind(data: Any) -> str | None:
    """A leg's ``kind`` (a mapping's key or an object's attribute) when it is a string."""
    kind = data.get("kind") if isinstance(data, dict) else getattr(data, "kind", None)
    return kind if isinstance(kind, str) else None


_LEG_KIND_ERROR = "every leg needs 'kind', one of: " + ", ".join(LEG_KINDS)


def _validate_leg(data: Any, info: Any) -> "_Leg":
    """One leg, by the model of its ``kind`` (``leg_kind`` if it has none of
    :data:`LEG_KINDS`, as the discriminated union's custom error was). The validation
    context is passed on; ``strict`` is not (pydantic does not tell a validator)."""
    kind = _leg_kind(data)
    model = LEG_MODELS.get(kind) if kind is not None else None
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
        models = dict.fromkeys(LEG_MODELS.values())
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


#: A leg of any kind (the models of :data:`LEG_MODELS`, told apart by ``kind``).
Leg = Annotated[_Leg, _ByKind()]

#: The kinds whose legs have member legs (``legs``).
_GROUPS = ("sequence", "parallel")


def members(leg: Any) -> Sequence[_Leg]:
    """The member legs of a ``sequence`` or a ``parallel`` leg (its ``legs``)."""
    return leg.legs


def auto_legs(legs: Sequence[_Leg], prefix: FieldPath = ("legs",)) -> Iterator[tuple[FieldPath, _Leg]]:
    """``(field path, leg)`` of every leg with ``duration_s: auto`` among ``legs`` and their
    members, in file order; ``prefix`` is the field path of the list."""
    for i, leg in enumerate(legs):
        path = prefix + (i,)
        if getattr(leg, "duration_s", None) == AUTO:
            yield path, leg
        if leg.kind in _GROUPS:
            yield from auto_legs(members(leg), path + ("legs",))


def leg_duration_s(leg: _Leg) -> float:
    """Planned duration of a leg, s: a sequence's members add, a parallel lasts its longest."""
    if leg.kind == "sequence":
        return sum(leg_duration_s(m) for m in members(leg))
    if leg.kind == "parallel":
        return max(leg_duration_s(m) for m in members(leg))
    # Geometric legs get their durations when they are expanded; the planner checks the
    # expanded mission against the same limits (pipeline.compile_mission).
    duration: Any = getattr(leg, "duration_s", 0.0)
    return duration if isinstance(duration, (int, float)) else 0.0


def serial_leg_count(leg: _Leg) -> int:
    """The fewest plateaus a leg gives the schedule, one after another: a sequence's members
    add, a parallel gives as many as its largest member, every other leg at least one."""
    if leg.kind == "sequence":
        return sum(serial_leg_count(m) for m in members(leg))
    if leg.kind == "parallel":
        return max(serial_leg_count(m) for m in members(leg))
    return 1
