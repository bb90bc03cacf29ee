"""A geometric leg's primitive legs from the pose reached so far (planning's step for
``front-arc``, ``pass``, ``side-transects`` and ``bulb-survey``; the geometry is
:mod:`odinc.compiler.survey.legs`)."""

from __future__ import annotations

from odinc.errors import MissionError, Problem
from odinc.mission.schema import Mission


def expand_geometric(mission: Mission, survey: list, leg, path: tuple, rot, pos) -> tuple:
    """Primitive legs of a geometric leg starting at (rot, pos); ``survey`` caches the setup."""
    from odinc.compiler.build import survey_setup
    from odinc.compiler.survey.legs import expand_survey_leg

    if not survey:
        setup = survey_setup(mission)
        if setup is None:
            raise MissionError(Problem(path + ("kind",), (
                f"a '{leg.kind}' leg is defined from the bulb, and the mission has no 'bulb:' "
                "section: add one (a preset: full_scale | pool_scale, or a mapping with radius_m, "
                "length_m, nose_m, heading_deg)")))
        survey.append(setup)
    from pydantic import ValidationError

    try:
        return expand_survey_leg(leg, path, survey[0], mission.profile, rot, pos)
    except ValidationError as exc:
        # A primitive leg derived from this one breaks a limit (too fast, too long): say so
        # at the geometric leg, whose keys (duration_s, speed_m_s, turn_rate_deg_s, ...) set it.
        from odinc.mission.messages import error_message as _message

        raise MissionError([
            Problem(path, f"this {leg.kind} expands to a {err['loc'][0] if err['loc'] else 'leg'} "
                    f"that is out of bounds ({'.'.join(map(str, err['loc'][1:])) or 'value'}: "
                    f"{_message(err)}); change the timing keys of this leg")
            for err in exc.errors(include_url=False)
        ]) from None
