"""The JSON Schema of the mission format (``odinc schema``): :class:`~odinc.mission.schema.Mission`'s
as pydantic writes it, with what the loader accepts and refuses that pydantic cannot see
(the preset shorthands), and the legs' unions as a switch on ``kind``."""

# No ``from __future__ import annotations`` (see odinc.mission.fields).
from typing import Any

from odinc.mission.schema import (
    BULB_FIELDS,
    BULB_PRESETS,
    THRUSTER_PRESETS,
    VEHICLE_FIELDS,
    VEHICLE_PRESETS,
    Mission,
)

#: Leg kinds a ``parallel`` may not hold (the planner refuses them: a settle's control is a
#: hold wrench, a geometric leg plans its own transits).
_NOT_IN_PARALLEL = ("SettleLeg", "FrontArcLeg", "PassLeg", "SideTransectsLeg", "BulbSurveyLeg")


def _switch_on_kind(schema: dict[str, Any], defs: dict[str, Any]) -> None:
    """The legs' unions as a switch on ``kind`` (``if``/``then`` per model) instead of
    pydantic's ``oneOf``: a validator tried every branch of every nested ``sequence`` and
    ``parallel``, exponential in their depth (depth 14 took 12.9 s in jsonschema, 64 never
    ended; found by an attack), where the loader answers at once. A ``parallel``'s members
    leave out the kinds the planner refuses in one."""

    def switch(union: dict[str, Any], leave_out: tuple[str, ...] = ()) -> dict[str, Any]:
        cases: list[dict[str, Any]] = []
        kinds: list[str] = []
        for branch in union["oneOf"]:
            name = branch["$ref"].split("/")[-1]
            if name in leave_out:
                continue
            kind = defs[name]["properties"]["kind"]
            these = kind["enum"] if "enum" in kind else [kind["const"]]
            kinds += these
            cases.append({"if": {"properties": {"kind": {"enum": these}}, "required": ["kind"]},
                          "then": branch})
        return {"type": "object", "required": ["kind"],
                "properties": {"kind": {"enum": kinds}}, "allOf": cases}

    schema["properties"]["legs"]["items"] = switch(schema["properties"]["legs"]["items"])
    for name, leave_out in (("SequenceLeg", ()), ("ParallelLeg", _NOT_IN_PARALLEL)):
        legs = defs[name]["properties"]["legs"]
        legs["items"] = switch(legs["items"], leave_out)


def mission_json_schema() -> dict[str, Any]:
    """The JSON Schema of the mission format (``odinc schema``): :class:`Mission`'s, with what
    its ``mode="before"`` validators accept and pydantic cannot see. ``vehicle: odin``,
    ``thrusters: odin8`` and ``bulb: pool_scale`` (a preset's name for ``{preset: NAME}``) are
    allowed beside the mapping, and a vehicle or bulb mapping without ``preset`` must give
    every field (:func:`_check_complete`); the loader's other checks (a loop listed twice, the
    sizes, the geometry) stay the loader's."""
    schema = {"$schema": "https://json-schema.org/draft/2020-12/schema",
              **Mission.model_json_schema()}
    defs = schema["$defs"]
    _switch_on_kind(schema, defs)
    for name, presets, fields in (("VehicleSpec", VEHICLE_PRESETS, VEHICLE_FIELDS),
                                  ("ThrustersSpec", THRUSTER_PRESETS, None),
                                  ("BulbSpec", BULB_PRESETS, BULB_FIELDS)):
        mapping = dict(defs[name])
        if fields is not None:
            mapping["anyOf"] = [{"required": ["preset"]}, {"required": list(fields)}]
        defs[name] = {"anyOf": [{"type": "string", "enum": list(presets),
                                 "description": "a preset's name: {preset: NAME}"},
                                mapping],
                      "title": mapping.get("title", name)}
    return schema
