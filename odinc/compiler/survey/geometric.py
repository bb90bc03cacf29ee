"""The records of the geometric legs of a bulb survey (issue #5; spec 3.3 "geometric
legs"), made by :func:`odinc.compiler.build.leg_record` and expanded into motion legs by
:mod:`odinc.compiler.survey.legs`. A module of their own, as their models are, so that a
mission without them does not create their classes at start-up
(:func:`odinc.compiler.build.leg_record` imports it for the first of their kinds).
"""

# No ``from __future__ import annotations`` (see odinc.compiler.legs).
from typing import Any

from odinc._record import record
from odinc.compiler.legs import LegRecord


# The geometric legs of a bulb survey (issue #5; expanded by odinc.compiler.survey.legs).
# Their shared keys (how fast the primitive legs are flown) come first; lengths in m,
# angles in degrees, as in the file.
@record
class _SurveyLeg(LegRecord):
    """The keys every geometric leg has: how fast its primitive legs are flown."""

    kind: str
    name: str | None
    speed_m_s: float
    turn_s: float
    turn_rate_deg_s: float
    profile: str | None


@record
class FrontArcLeg(_SurveyLeg):
    """A ``front-arc`` (Fig. 5, Strategy One): down or up the front of the nose."""

    standoff_m: float
    ahead_m: float
    surge_m: float
    direction: str  # down | up
    pitch_deg: Any  # degrees, or "keep"
    duration_s: float | None


@record
class PassLeg(_SurveyLeg):
    """A ``top-pass`` or ``bottom-pass`` (Fig. 7, Strategy Two): along the bulb's top or
    bottom from station ``from_m`` to ``to_m`` (m), the camera tilted at it."""

    standoff_m: float
    azimuth_deg: float
    tilt_deg: Any  # degrees, or "auto"
    from_m: float | None
    to_m: float | None
    duration_s: float | None


@record
class SideTransectsLeg(_SurveyLeg):
    """A ``side-transects`` (Fig. 6): transects beside the bulb at stations (m) along it."""

    standoff_m: float
    sides: str  # both | starboard | port
    stations_m: tuple[float, ...] | None
    spacing_m: float | None
    first: str  # down | up
    pitch_deg: float
    transect_s: float | None


@record
class BulbSurveyLeg(_SurveyLeg):
    """A ``bulb-survey`` (Fig. 8): a complete survey made of the legs above."""

    standoff_m: float
    side_standoff_m: float
    tilt_deg: Any  # degrees, or "auto"
    ahead_m: float
    surge_m: float
    spacing_m: float | None


#: The record of each geometric leg kind (the kinds of
#: :data:`odinc.compiler.legs.SURVEY_LEG_KINDS`).
GEOMETRIC_RECORDS: "dict[str, type[LegRecord]]" = {
    "front-arc": FrontArcLeg, "top-pass": PassLeg, "bottom-pass": PassLeg,
    "side-transects": SideTransectsLeg, "bulb-survey": BulbSurveyLeg}
