"""The mission format's limits, with no pydantic: the physical ranges and floors every value
is checked against, the size limits of a whole mission (one day, the thruster samples, the
legs it expands to) and the mean rates a leg kind bounds.

The mission's field types (:mod:`odinc.mission.fields`) and models validate against these;
the compiler checks what a mission expands to (geometric legs, ``auto`` durations,
``lost_dof: replan``) against the same ones. A module of plain numbers and functions, so
that the compiler reads the format's limits without importing a model (docs/design/layout.md,
"The file boundary").
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

from odinc.errors import FieldPath

if TYPE_CHECKING:
    from typing import Protocol

    class _Ramps(Protocol):
        @property
        def ramp_mode(self) -> str: ...
        @property
        def ramp_s(self) -> float: ...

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

#: ``duration_s: auto``: the shortest duration for which no thruster leaves (1 − margin)
#: of its range (issue #3; resolved by :func:`odinc.compiler.auto.duration.resolve_auto_durations`).
AUTO = "auto"
#: The body axes a ``rotate`` may name (``axis: yaw``), unit vectors in the body frame.
AXES: dict[str, tuple[float, float, float]] = {"roll": (1.0, 0.0, 0.0), "pitch": (0.0, 1.0, 0.0), "yaw": (0.0, 0.0, 1.0)}


def unit_axis(axis: Sequence[float]) -> tuple[float, ...]:
    """A rotate's body ``axis`` given as a vector, scaled to unit length as the mission
    stores it (a non-zero, finite vector: the schema checks it)."""
    norm = math.sqrt(sum(x * x for x in axis))
    return tuple(x / norm for x in axis)


#: A mean rate a leg kind bounds, ``(field, amount, unit, limit)``: ``amount`` (``unit``)
#: over the leg's duration, at most ``limit`` unit/s; ``field`` is the key that gives the
#: amount. (A plain tuple: creating a NamedTuple class costs every start-up ~1 M
#: instructions.)
MeanRate = tuple[str, float, str, float]


def leg_rates(leg: Any) -> tuple[MeanRate, ...]:
    """Every mean rate a leg bounds, by its ``kind``, read from its keys (a leg model of the
    file or the compiler's record of it): a translate's length, a rotate's angle, a twist's
    linear and angular amounts (its body velocity is constant in direction: the amount
    over the duration is its mean rate); none for the other kinds."""
    kind = leg.kind
    if kind == "translate":
        return (("delta_m", math.hypot(*leg.delta_m), "m", MAX_SPEED_M_S),)
    if kind == "rotate":
        return (("angle_deg", abs(leg.angle_deg), "deg", MAX_TURN_RATE_DEG_S),)
    if kind == "twist":
        return (("linear_m", math.hypot(*leg.linear_m), "m", MAX_SPEED_M_S),
                ("angular_deg", math.hypot(*leg.angular_deg), "deg", MAX_TURN_RATE_DEG_S))
    return ()


def least_duration_s(leg: Any) -> float:
    """The shortest duration the format allows a leg, s: :data:`MIN_DURATION_S`, or longer
    where one of its mean rates (:func:`leg_rates`) would exceed its physical limit."""
    return max([MIN_DURATION_S] + [amount / limit for _, amount, _, limit in leg_rates(leg)])


#: At most this many legs after expansion (geometric legs, sequences): planned, controlled
#: and discretised one by one, each costs time; a mission of more is a mistake (a spacing
#: of 1 mm) or several missions. The schema's list lengths bound the file; this bounds what
#: it expands to, checked before the legs are built (odinc.compiler.survey.size) and while
#: they are planned (odinc.compiler.plan.planner.plan_mission).
MAX_EXPANDED_LEGS = 20_000


def ramps_lower_bound_s(plateaus: int, discretise: _Ramps) -> float:
    """The least time the ramps add to a schedule of at least ``plateaus`` plateaus, s
    (spec 4.5-4.6): ``insert`` one ramp before each plateau and one to zero after the
    last; ``centred`` one ramp in all. Shooting's splits only add ramps, so this is a
    lower bound for either method. ``discretise`` is the mission's ``discretise:`` section
    or the compiler's record of it (anything with ``ramp_mode`` and ``ramp_s``, s)."""
    if discretise.ramp_mode == "centred":
        return discretise.ramp_s
    return (plateaus + 1) * discretise.ramp_s


def size_problem(total_s: float, rate_hz: float, *, planned: bool = False,
                 ramps_s: float = 0.0, least_by: str | None = None) -> tuple[FieldPath, str] | None:
    """(field path, message) when a mission whose legs last ``total_s`` and whose ramps add
    at least ``ramps_s`` breaks the size limits (one day; :data:`MAX_SAMPLES` thruster
    samples at ``rate_hz``, counted over the schedule with its ramps), else None.

    Checked on the file's legs here and again on the planned legs (``planned``) by
    :func:`odinc.compiler.pipeline.compile_mission`, since geometric and ``auto`` legs only get their
    durations when planned, and on the schedule itself before its thrusts are computed.
    ``least_by`` (a field path) when ``total_s`` is a running sum that stopped there, or a
    lower bound: the message says "at least ... by" it."""
    legs = "the expanded legs" if planned else "the legs"
    schedule_s = total_s + ramps_s
    with_ramps = f", {schedule_s:g} s with the schedule's ramps" if total_s <= MAX_DURATION_S else ""
    span = f"{total_s:g} s in all" if least_by is None else f"at least {total_s:g} s by {least_by}"
    if schedule_s > MAX_DURATION_S:
        return ("legs",), (f"{legs} last {span}{with_ramps}; a mission may last at most "
                           f"{MAX_DURATION_S:g} s (one day): split it into several missions")
    if schedule_s * rate_hz > MAX_SAMPLES:
        over = ("the planned " if planned else "the mission's ") + f"{total_s:g} s" if least_by is None else span
        what = over if ramps_s <= 0.0 else f"{over} and at least {ramps_s:g} s of ramps"
        return ("discretise", "sample_rate_hz"), (
            f"{rate_hz:g} Hz over {what} is {schedule_s * rate_hz:.0f} thruster samples; "
            f"at most {MAX_SAMPLES} are allowed: lower sample_rate_hz to at most "
            f"{MAX_SAMPLES / schedule_s:g} Hz")
    return None


#: The kinds whose legs have member legs (``legs``).
_GROUPS = ("sequence", "parallel")


def auto_legs(legs: Sequence[Any], prefix: FieldPath = ("legs",)) -> Iterator[tuple[FieldPath, Any]]:
    """``(field path, leg)`` of every leg with ``duration_s: auto`` among ``legs`` and their
    members, in file order; ``prefix`` is the field path of the list. These walks read a
    leg's ``kind``, ``legs`` and ``duration_s`` only: the file's leg models and the
    compiler's records of them alike."""
    for i, leg in enumerate(legs):
        path = prefix + (i,)
        if getattr(leg, "duration_s", None) == AUTO:
            yield path, leg
        if leg.kind in _GROUPS:
            yield from auto_legs(leg.legs, path + ("legs",))


def leg_duration_s(leg: Any) -> float:
    """Planned duration of a leg, s: a sequence's members add, a parallel lasts its longest."""
    if leg.kind == "sequence":
        return sum(leg_duration_s(m) for m in leg.legs)
    if leg.kind == "parallel":
        return max(leg_duration_s(m) for m in leg.legs)
    # Geometric legs get their durations when they are expanded; the planner checks the
    # expanded mission against the same limits (odinc.compiler.pipeline.compile_mission).
    duration: Any = getattr(leg, "duration_s", 0.0)
    return duration if isinstance(duration, (int, float)) else 0.0


def serial_leg_count(leg: Any) -> int:
    """The fewest plateaus a leg gives the schedule, one after another: a sequence's members
    add, a parallel gives as many as its largest member, every other leg at least one."""
    if leg.kind == "sequence":
        return sum(serial_leg_count(m) for m in leg.legs)
    if leg.kind == "parallel":
        return max(serial_leg_count(m) for m in leg.legs)
    return 1
