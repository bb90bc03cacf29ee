"""The base of every leg model (:class:`_Leg`): the optional ``name``, the check of the mean
rates a kind bounds (:func:`odinc.mission.limits.leg_rates`) and the shortest duration they
allow.

A module of its own so that the motion legs (:mod:`odinc.mission.legs`) and the geometric
legs (:mod:`odinc.mission.geometric`) both build on it and legs.py, which looks the
geometric models up, is imported by neither in turn: the imports point one way.
"""

# No ``from __future__ import annotations`` (see odinc.mission.fields); forward references
# are quoted.
from typing import TYPE_CHECKING

from pydantic import model_validator
from pydantic_core import PydanticCustomError

from odinc.mission.fields import Label, StrictModel
from odinc.mission.limits import AUTO, MeanRate, least_duration_s, leg_rates


class _Leg(StrictModel):
    name: Label | None = None
    if TYPE_CHECKING:  # every kind's model has its own Literal ``kind`` field
        kind: str

    @model_validator(mode="after")
    def _rate(self) -> "_Leg":
        """Refuse a leg whose mean rates exceed their limits (``auto`` is checked when the
        pipeline chooses it: it starts its search at :meth:`least_duration_s`)."""
        duration_s = getattr(self, "duration_s", None)
        if duration_s is None or duration_s == AUTO:  # a leg without rates, or one not chosen yet
            return self
        for rate in leg_rates(self):
            _check_rate(rate, duration_s)
        return self

    def least_duration_s(self) -> float:
        """The shortest duration the schema allows this leg, s
        (:func:`odinc.mission.limits.least_duration_s`)."""
        return least_duration_s(self)


def _check_rate(rate: MeanRate, duration_s: float) -> None:
    """Refuse a mean rate ``amount / duration_s`` over its ``limit`` unit/s."""
    field, amount, unit, limit = rate
    mean = amount / duration_s
    if mean > limit:
        raise PydanticCustomError(
            "too_fast",
            "{amount} {unit} in {duration} s is {rate} {unit}/s on average; at most {limit} "
            "{unit}/s is physically sensible: make duration_s at least {least} s",
            {"amount": f"{amount:.6g}", "unit": unit, "duration": f"{duration_s:g}",
             "rate": f"{mean:.6g}", "limit": f"{limit:g}", "least": f"{amount / limit:.6g}",
             "at": (field,)},
        )
