"""The mission layer's table of defaults: the keys of the mission file's sections (the top
level, ``vehicle``, ``thrusters``, ``start``, ``discretise``, ``bulb``, ``feedback``) that
have a fixed default, with it, and the physical limits every value is checked against
(odinc.mission.limits), each with the reason its comment in the source gives
(``odinc.api.defaults()`` shows them). Not in it: the legs' own keys (each kind's defaults
are in docs/mission-format.md and ``odinc schema``), the vehicle's values, which its preset
gives (``odinc.mission.presets``), and what is derived from other keys (the loops' gains
from the vehicle and the rate, docs/uncertainty.md; a leg's ``auto`` duration).

Examples
--------
>>> table = mission_defaults()
>>> table["mission.discretise.max_plateau_s"].value
2.0
>>> table["mission.limits.MAX_DURATION_S"].reason
'one day, for a leg and for the whole mission'
"""

# No ``from __future__ import annotations``: see odinc.mission.fields.
import typing

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from odinc._defaults import Default, comment_reasons, constants

#: The limits, by module (the other upper-case names there are not limits).
LIMITS = {
    "limits": ("MAX_DURATION_S", "MIN_DURATION_S", "MAX_SAMPLES", "MAX_DISTANCE_M",
               "MAX_ANGLE_DEG", "MAX_DEPTH_M", "MAX_SPEED_M_S", "MAX_TURN_RATE_DEG_S",
               "MIN_LENGTH_M", "MIN_SPEED_M_S", "MIN_TURN_RATE_DEG_S", "MIN_RAMP_S",
               "MIN_SAMPLE_RATE_HZ", "MIN_MAX_PLATEAU_S", "MIN_FOV_DEG", "MIN_FORCE_N",
               "MAX_EXPANDED_LEGS"),
    "schema": ("MAX_SURFACE_SAMPLES",),
}


def _field_reasons(model: type) -> dict[str, str]:
    """The comments of a model's fields (the class body's ``#:`` lines)."""
    import ast
    import inspect
    import textwrap

    try:
        source = textwrap.dedent(inspect.getsource(model))
    except (OSError, TypeError):
        return {}
    node = ast.parse(source).body[0]
    return comment_reasons(source, node.body if isinstance(node, ast.ClassDef) else [])


def _section(annotation: typing.Any) -> type | None:
    """The model class of a section's annotation (``X``, ``X | None``, ``Annotated[X, ...]``)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if typing.get_origin(annotation) is list:  # a list of items: no default of one key
        return None
    for arg in typing.get_args(annotation):
        found = _section(arg)
        if found is not None:
            return found
    return None


def _keys(model: type, prefix: str, depth: int) -> list[Default]:
    reasons = _field_reasons(model)
    out = []
    for key, field in model.model_fields.items():  # type: ignore[attr-defined]
        section = _section(field.annotation)
        name = f"{prefix}.{key}"
        if section is not None and depth > 0 and not field.is_required():
            out.extend(_keys(section, name, depth - 1))  # a section: its keys' defaults
            continue
        if field.is_required():
            continue
        default = field.default
        if field.default_factory is not None:  # a fresh list a mission (``failed: []``)
            default = field.default_factory()
            if not isinstance(default, list):
                continue
        if default is PydanticUndefined or default is None or isinstance(default, dict):
            continue  # None: derived from other keys (its reason is in the format's text)
        out.append(Default(name, default, reasons.get(key, "")))
    return out


def _given_in_code() -> list[Default]:
    """The section keys whose defaults the code gives rather than the field (a preset, a
    table by loop), named by their key path, each with its constant's reason: the thruster
    preset and the on-board loops' measurement rates and sensor noise, in the file's units."""
    import math

    from odinc.mission import feedback, presets

    reasons = {d.name.split(".")[-1].split("[")[0]: d.reason
               for module, names in ((presets, ("DEFAULT_THRUSTER_PRESET",)),
                                     (feedback, ("DEFAULT_RATE_HZ", "DEFAULT_NOISE")))
               for d in constants(module, "", names).values()}
    out = [Default("mission.thrusters.preset", presets.DEFAULT_THRUSTER_PRESET,
                   reasons["DEFAULT_THRUSTER_PRESET"])]
    for loop, rate in feedback.DEFAULT_RATE_HZ.items():
        out.append(Default(f"mission.feedback.{loop}.rate_hz", rate, reasons["DEFAULT_RATE_HZ"]))
    for loop, (noise, rate_noise) in feedback.DEFAULT_NOISE.items():
        if loop in ("depth", "position"):
            keys = (("noise_m", noise), ("rate_noise_m_s", rate_noise))
        else:
            keys = (("noise_deg", math.degrees(noise)), ("rate_noise_deg_s", math.degrees(rate_noise)))
        out += [Default(f"mission.feedback.{loop}.{key}", round(value, 12),
                        reasons["DEFAULT_NOISE"]) for key, value in keys]
    return out


def mission_defaults() -> dict[str, Default]:
    """The mission file's defaults (``mission.<key path>``) and its limits
    (``mission.<module>.<NAME>``)."""
    from odinc.mission import limits, schema

    table = {d.name: d for d in _keys(schema.Mission, "mission", 2) + _given_in_code()}
    for module in (limits, schema):
        name = module.__name__.rsplit(".", 1)[1]
        table.update(constants(module, f"mission.{name}", LIMITS[name]))
    return table
