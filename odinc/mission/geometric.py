"""The geometric legs of a bulbous-bow survey (issue #5; spec 3.3 "geometric legs"):
``front-arc``, ``top-pass``, ``bottom-pass``, ``side-transects``, ``bulb-survey``.

:mod:`odinc.compiler.survey.legs` expands them into the motion legs of
:mod:`odinc.mission.legs`. They are a module of their own so that a mission without them does
not pay for creating their models (pydantic's class creation, ~14 M instructions of every
start-up, issue #12): :func:`odinc.mission.legs.leg_model` imports this module for the first
leg of one of their kinds.
"""

# No ``from __future__ import annotations`` (see odinc.mission.fields).
import math
from collections.abc import Callable
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from odinc.mission.fields import Duration, Profile, StrictFloat
from odinc.mission.leg_base import _Leg
from odinc.mission.limits import MIN_DURATION_S, MIN_LENGTH_M, MIN_SPEED_M_S, MIN_TURN_RATE_DEG_S
from odinc.mission.quoting import show

# The geometric legs; odinc.compiler.survey.legs expands them into the legs above. Every
# length is a gap or a distance in metres, every angle in degrees; the defaults come from
# the paper's pool experiments (Section 4) and are explained in odinc.compiler.survey.legs.
_Gap = Annotated[float, StrictFloat(MIN_LENGTH_M, 100.0)]  # a standoff or spacing, m (>= 1 mm)
_Reach = Annotated[float, StrictFloat(0.0, 100.0)]  # ahead of the nose, or surged, m
_Tilt = Annotated[float, StrictFloat(0.0, 60.0)]  # the camera's tilt at the bulb, degrees


def _number_or(word: str, lo: float, hi: float) -> Callable[[Any], Any]:
    """A before-validator accepting ``word`` or a finite number in [lo, hi] (one clear error)."""

    def check(value: Any) -> Any:
        if value == word and isinstance(value, str):
            return value
        if (isinstance(value, (int, float)) and not isinstance(value, bool)
                and math.isfinite(value) and lo <= value <= hi):
            return value
        raise PydanticCustomError(
            "number_or_word", "must be '{word}' or a number in [{lo}, {hi}], got {got}",
            {"word": word, "lo": lo, "hi": hi, "got": show(value)},
        )

    return check


class _SurveyLeg(_Leg):
    """Keys shared by the geometric legs: how fast their primitive legs are flown."""

    speed_m_s: Annotated[float, StrictFloat(MIN_SPEED_M_S, 2.0)] = 0.25
    turn_s: Annotated[float, StrictFloat(MIN_DURATION_S, 600.0)] = 5.0
    turn_rate_deg_s: Annotated[float, StrictFloat(MIN_TURN_RATE_DEG_S, 90.0)] = 10.0
    profile: Profile | None = None


class FrontArcLeg(_SurveyLeg):
    """Fig. 5, Strategy One: down (or up) the front of the nose, surging out and back."""

    kind: Literal["front-arc"]
    standoff_m: _Gap = 0.43
    ahead_m: _Reach = 0.5
    surge_m: _Reach = 0.5
    direction: Literal["down", "up"] = "down"
    pitch_deg: Annotated[float, StrictFloat(-60.0, 60.0)] | Literal["keep"] = "keep"
    duration_s: Duration | None = None

    _pitch = field_validator("pitch_deg", mode="before")(_number_or("keep", -60.0, 60.0))


class PassLeg(_SurveyLeg):
    """Fig. 7, Strategy Two: parallel to the free surface along the bulb's top or bottom,
    camera tilted at it (``top-pass`` and ``bottom-pass`` share every key)."""

    kind: Literal["top-pass", "bottom-pass"]
    standoff_m: _Gap = 0.43
    azimuth_deg: Annotated[float, StrictFloat(-90.0, 90.0)] = 0.0
    tilt_deg: _Tilt | Literal["auto"] = 20.0
    from_m: Annotated[float, StrictFloat(-100.0, 1000.0)] | None = None
    to_m: Annotated[float, StrictFloat(-100.0, 1000.0)] | None = None
    duration_s: Duration | None = None

    _tilt = field_validator("tilt_deg", mode="before")(_number_or("auto", 0.0, 60.0))

    @model_validator(mode="after")
    def _span(self) -> "PassLeg":
        if self.from_m is not None and self.to_m is not None and abs(self.from_m - self.to_m) < 0.01:
            raise PydanticCustomError(
                "pass_span", "from_m = {a} and to_m = {b} are the same station: a pass must "
                "move at least 0.01 m along the bulb", {"a": self.from_m, "b": self.to_m})
        return self


class SideTransectsLeg(_SurveyLeg):
    """Fig. 6: up-and-down transects beside the bulb at stations along it."""

    kind: Literal["side-transects"]
    standoff_m: _Gap = 1.0
    sides: Literal["both", "starboard", "port"] = "both"
    stations_m: list[Annotated[float, StrictFloat(0.0, 1000.0)]] | None = Field(default=None, min_length=1, max_length=200)
    spacing_m: _Gap | None = None
    first: Literal["down", "up"] = "down"
    pitch_deg: Annotated[float, StrictFloat(-60.0, 60.0)] = 0.0
    transect_s: Duration | None = None

    @model_validator(mode="after")
    def _stations_or_spacing(self) -> "SideTransectsLeg":
        if self.stations_m is not None and self.spacing_m is not None:
            raise PydanticCustomError(
                "stations_or_spacing", "give stations_m or spacing_m, not both: spacing_m "
                "places stations automatically", {})
        return self


class BulbSurveyLeg(_SurveyLeg):
    """Fig. 8: a complete survey built from the legs above."""

    kind: Literal["bulb-survey"]
    standoff_m: _Gap = 0.43
    side_standoff_m: _Gap = 1.0
    tilt_deg: _Tilt | Literal["auto"] = 20.0
    ahead_m: _Reach = 0.5
    surge_m: _Reach = 0.5
    spacing_m: _Gap | None = None

    _tilt = field_validator("tilt_deg", mode="before")(_number_or("auto", 0.0, 60.0))
