"""odinc/mission/json_schema.py: the JSON Schema of the mission format as ``odinc schema``
prints it (tests/system/test_schema.py checks it against the loader and every shipped
mission): its dialect, the legs' unions as a switch on ``kind``, a parallel's members, and
a thruster failed once. (``preset: null`` and ``units: null`` stay: the loader takes them
beside the fields or the preset; a review found the schema refusing such valid files.)"""

from __future__ import annotations

from odinc.mission.json_schema import mission_json_schema

MOTION = ["translate", "rotate", "twist", "hold", "parallel", "sequence"]


def _cases(union: dict) -> dict[str, str]:
    """kind → the model a switch sends it to."""
    out = {}
    for case in union["allOf"]:
        for kind in case["if"]["properties"]["kind"]["enum"]:
            out[kind] = case["then"]["$ref"].split("/")[-1]
    return out


def test_the_legs_are_a_switch_on_kind_with_every_kind_once():
    """Each kind goes to its own model and nowhere else (no ``oneOf`` left to try every
    branch); the kinds a union admits are listed, so an unknown kind fails at once."""
    schema = mission_json_schema()
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    top = schema["properties"]["legs"]["items"]
    assert "oneOf" not in top and top["required"] == ["kind"]
    cases = _cases(top)
    assert sorted(cases) == sorted(top["properties"]["kind"]["enum"])
    assert cases["top-pass"] == cases["bottom-pass"] == "PassLeg"
    assert cases["settle"] == "SettleLeg" and cases["sequence"] == "SequenceLeg"
    defs = schema["$defs"]
    assert sorted(_cases(defs["SequenceLeg"]["properties"]["legs"]["items"])) == sorted(cases)
    parallel = _cases(defs["ParallelLeg"]["properties"]["legs"]["items"])
    assert sorted(parallel) == sorted(MOTION)  # no settle, no geometric leg


def test_a_thruster_failed_twice_is_refused():
    defs = mission_json_schema()["$defs"]
    failed = next(n for n in defs["ThrustersSpec"]["anyOf"] if n.get("type") == "object")
    assert failed["properties"]["failed"]["uniqueItems"] is True
