"""The mission as the compiler reads it: one record per leg kind and :class:`MissionRecord`,
the start, the legs and the keys the stages read, made from a validated mission by
:func:`odinc.compiler.build.mission_record` (the file boundary: no other compiler module
reads the mission's pydantic models, docs/design/layout.md).

A leg record has its model's keys, with the values the model holds (lists as tuples), and
``kind`` (the geometric legs' records are :mod:`odinc.compiler.survey.geometric`); the planner, the expansion, the ``auto`` search and ``lost_dof: replan`` read
these and make new ones with :func:`dataclasses.replace` (a chosen duration, a replacement
leg). Paths are not in the records: every stage walks the legs from the mission's
``legs`` and knows the field path of the leg it is at (a geometric leg's children and a
replaced leg's pieces take the path of the leg they come from), which the messages carry
and the CLI turns into FILE:LINE:COL.

Leg records compare by value, as the models do (:class:`~odinc._record.ValueRecord`):
``replan`` finds the pieces it chose among the legs it made by equality.
"""

# No ``from __future__ import annotations``: with string annotations, dataclass parses
# every field's to tell ClassVar and InitVar apart, a cost of every start-up; the few
# forward references are quoted instead.
from collections.abc import Callable, Sequence
from dataclasses import fields
from typing import TYPE_CHECKING, Any

from odinc._record import Record, ValueRecord, record
from odinc.mission.limits import AXES, least_duration_s

if TYPE_CHECKING:
    from odinc.compiler.survey.legs import SurveySetup
    from odinc.errors import FieldPath, Problem

    #: ``check(leg)``: the mission format's bounds on a motion leg the compiler derived,
    #: ``(location in the leg, message)`` of each it breaks, none when it is within them
    #: (:func:`odinc.compiler.build.derived_leg_problems`). Only for type checkers: the
    #: alias's forward reference would be compiled at every start-up.
    Check = Callable[[Any], Sequence[tuple[FieldPath, str]]]


class LegRecord(ValueRecord):
    """Base of the leg records: ``kind`` and the optional ``name`` come first in each."""

    __slots__ = ()
    if TYPE_CHECKING:
        kind: str
        name: str | None

    def least_duration_s(self) -> float:
        """The shortest duration the mission format allows this leg, s
        (:func:`odinc.mission.limits.least_duration_s`)."""
        return least_duration_s(self)


# The motion legs (spec 3.3); every record has a docstring (dataclass otherwise writes one
# from the signature, at some cost at start-up). A translate's, rotate's or twist's ``duration_s`` is seconds,
# or the string ``auto`` until odinc.compiler.auto.duration chooses it (every reader of a
# number checks for AUTO first). Vectors are tuples of 3 floats.
@record
class TranslateLeg(LegRecord):
    """A ``translate``: ``delta_m`` (m, 3 floats) in the ``body`` or ``earth`` frame."""

    kind: str
    name: str | None
    delta_m: tuple[float, ...]
    frame: str  # body | earth
    duration_s: Any  # s, or AUTO
    profile: str | None


@record
class RotateLeg(LegRecord):
    """A ``rotate``: ``angle_deg`` (degrees) about ``axis``, a named body axis or a unit vector."""

    kind: str
    name: str | None
    axis: Any  # roll | pitch | yaw, or a unit body vector (3 floats)
    angle_deg: float
    duration_s: Any  # s, or AUTO
    profile: str | None

    @property
    def axis_vector(self) -> tuple[float, ...]:
        """The rotation axis in the body frame, a unit vector (3 floats)."""
        return AXES[self.axis] if isinstance(self.axis, str) else self.axis


@record
class TwistLeg(LegRecord):
    """A ``twist``: a constant body velocity, ``linear_m`` (m) and ``angular_deg`` (degrees) in all."""

    kind: str
    name: str | None
    linear_m: tuple[float, ...]
    angular_deg: tuple[float, ...]
    duration_s: Any  # s, or AUTO
    profile: str | None


@record
class HoldLeg(LegRecord):
    """A ``hold``: the pose kept for ``duration_s`` (s)."""

    kind: str
    name: str | None
    duration_s: float


@record
class SettleLeg(LegRecord):
    """A ``settle``: roll and pitch to ``attitude_deg`` (degrees), the yaw unchanged."""

    kind: str
    name: str | None
    attitude_deg: tuple[float, ...]
    duration_s: float
    profile: str | None


@record
class ParallelLeg(LegRecord):
    """A ``parallel``: its member ``legs`` start together."""

    kind: str
    name: str | None
    legs: tuple


@record
class SequenceLeg(LegRecord):
    """A ``sequence``: its member ``legs`` one after another."""

    kind: str
    name: str | None
    legs: tuple


#: The record of each motion leg kind.
MOTION_LEG_RECORDS: "dict[str, type[LegRecord]]" = {
    "translate": TranslateLeg, "rotate": RotateLeg, "twist": TwistLeg, "hold": HoldLeg,
    "settle": SettleLeg, "parallel": ParallelLeg, "sequence": SequenceLeg}
#: The geometric legs' kinds: expanded into motion legs from the pose reached, not planned
#: (their records: :data:`odinc.compiler.survey.geometric.GEOMETRIC_RECORDS`).
SURVEY_LEG_KINDS = ("front-arc", "top-pass", "bottom-pass", "side-transects", "bulb-survey")


def leg_at(mission: "MissionRecord", path: "FieldPath") -> Any:
    """The leg at a field path of a mission's legs (``("legs", 2, "legs", 0)``)."""
    node: Any = mission
    for key in path:
        node = getattr(node, key) if isinstance(key, str) else node[key]
    return node


def _dumped(leg: LegRecord, skip_name: bool = False) -> tuple:
    """``(key, value)`` of a leg's fields in order, its members' dumped in turn."""
    return tuple((f.name, tuple(_dumped(m) for m in getattr(leg, f.name)) if f.name == "legs"
                  else getattr(leg, f.name))
                 for f in fields(leg) if not (skip_name and f.name == "name"))  # type: ignore[arg-type]


def leg_key(leg: LegRecord) -> str:
    """A text equal for two legs with the same keys but perhaps their ``name`` (a member's
    name counts): a leg repeated in a mission is bounded, or its ``auto`` duration solved,
    once. Values count by their ``repr`` (0.0 and -0.0 differ)."""
    return repr(_dumped(leg, skip_name=True))


def leg_json(leg: LegRecord) -> dict:
    """A leg as the mission file would give it (``name`` and ``kind`` first, keys without
    a value left out, members as lists): plan.json's replacement legs."""
    out: dict = {} if leg.name is None else {"name": leg.name}
    for f in fields(leg):  # type: ignore[arg-type]
        value = getattr(leg, f.name)
        if f.name != "name" and value is not None:
            out[f.name] = ([leg_json(m) for m in value] if f.name == "legs"
                           else list(value) if isinstance(value, tuple) else value)
    return out


class OutOfBounds(Exception):
    """A leg the compiler derived breaks the mission format's bounds: ``problems``,
    ``(location in that leg, message)`` of each (:data:`Check`)."""

    def __init__(self, problems: "Sequence[tuple[FieldPath, str]]"):
        super().__init__("; ".join(message for _, message in problems))
        self.problems = tuple(problems)


@record
class Discretisation(Record):
    """The mission's ``discretise:`` keys the stages read (spec 4; SI).

    Attributes
    ----------
    method : str
        ``impulse`` (Eq. 18) or ``shooting`` (spec 4.7).
    ramp_s : float
        Each ramp of the schedule, s.
    ramp_mode : str
        ``insert`` or ``centred``.
    sample_rate_hz : float
        ODIN's thruster samples per second, Hz.
    max_plateau_s : float or None
        The shooting fit's longest held plateau, s (None: not split).
    track_path : bool
        The shooting fit's tracking pass.
    max_path_deviation_m : float
        The farthest a leg's fitted flight may stray from its planned path, m; the fit's
        repair pass tracks the legs over it once more.
    max_attitude_deviation_deg : float
        The largest angle a leg's fitted flight may turn from its planned attitudes, deg.
    """

    method: str
    ramp_s: float
    ramp_mode: str
    sample_rate_hz: float
    max_plateau_s: float | None
    track_path: bool
    max_path_deviation_m: float
    max_attitude_deviation_deg: float = 30.0


@record
class MissionRecord(Record):
    """A validated mission as the compiler reads it (:func:`odinc.compiler.build.mission_record`).

    Attributes
    ----------
    start_position_m : tuple of 3 float
        The start's position, earth frame, m.
    start_attitude_deg : tuple of 3 float
        The start's roll, pitch, yaw, degrees (as the file gives them).
    legs : tuple of leg records
        The mission's legs, in file order (``legs[i]`` is the file's ``legs[i]``).
    profile : str
        The mission's time law (``cubic`` or ``quintic``) for legs that name none.
    discretise : Discretisation
    allocation : str
        ``pinv`` or ``bounded`` (``thrusters.allocation``).
    margin : float
        ``thrusters.margin``: ``auto`` keeps every thruster within (1 − margin) of its range.
    lost_dof : str
        ``refuse`` or ``replan``.
    survey : odinc.compiler.survey.legs.SurveySetup or None
        The bulb and the camera (None without a ``bulb:``).
    survey_problem : odinc.errors.Problem or None
        Why the mission has no survey setup although it asks for one (a ``camera:`` without
        a ``bulb:``), raised where the setup is first needed.
    derived_leg_problems : Check
        The mission format's bounds on a motion leg the compiler derives (a geometric
        leg's primitive legs).
    """

    start_position_m: tuple
    start_attitude_deg: tuple
    legs: tuple
    profile: str
    discretise: Discretisation
    allocation: str
    margin: float
    lost_dof: str
    survey: "SurveySetup | None"
    survey_problem: "Problem | None"
    derived_leg_problems: "Check"
