"""A geometric leg's primitive legs from the pose reached so far (planning's step for
``front-arc``, ``pass``, ``side-transects`` and ``bulb-survey``; the geometry is
:mod:`odinc.compiler.survey.legs`)."""

from __future__ import annotations

from odinc.compiler.legs import MissionRecord, OutOfBounds
from odinc.errors import MissionError, Problem


def expand_geometric(mission: MissionRecord, leg, path: tuple, rot, pos) -> tuple:
    """Primitive legs of a geometric leg starting at (rot, pos).

    Raises
    ------
    MissionError
        Without a survey setup (no ``bulb:``, or a ``camera:`` without one), at the leg;
        a primitive leg it expands to out of the mission format's bounds, at the leg,
        saying which; and the geometry's own refusals
        (:func:`odinc.compiler.survey.legs.expand_survey_leg`).
    """
    from odinc.compiler.survey.legs import expand_survey_leg

    if mission.survey_problem is not None:
        raise MissionError(mission.survey_problem)
    if mission.survey is None:
        raise MissionError(Problem(path + ("kind",), (
            f"a '{leg.kind}' leg is defined from the bulb, and the mission has no 'bulb:' "
            "section: add one (a preset: full_scale | pool_scale, or a mapping with radius_m, "
            "length_m, nose_m, heading_deg)")))
    try:
        return expand_survey_leg(leg, path, mission.survey, mission.profile, rot, pos,
                                 mission.derived_leg_problems)
    except OutOfBounds as exc:
        # A primitive leg derived from this one breaks a limit (too fast, too long): say so
        # at the geometric leg, whose keys (duration_s, speed_m_s, turn_rate_deg_s, ...) set it.
        raise MissionError([
            Problem(path, f"this {leg.kind} expands to a {loc[0] if loc else 'leg'} "
                    f"that is out of bounds ({'.'.join(map(str, loc[1:])) or 'value'}: "
                    f"{message}); change the timing keys of this leg")
            for loc, message in exc.problems
        ]) from None
