"""The mission format's JSON Schema (``odinc schema``), pinned: odinc/mission/schema.py's models
as odinc/cli/schema.py prints them.

``tests/system/snapshots/mission.schema.json`` is a labelled regression snapshot: the output of
``odinc schema`` at the commit that added it. A change to the schema must be deliberate:
regenerate it with ``python -m odinc schema > tests/system/snapshots/mission.schema.json`` and
say why in the CHANGELOG.
"""

from __future__ import annotations

import pytest
from conftest import ROOT
from pydantic import TypeAdapter, ValidationError
from typer.testing import CliRunner

from odinc.cli.app import app
from odinc.mission.schema import Discretise, Mission, Start, ThrustersSpec

SNAPSHOT = ROOT / "tests" / "system" / "snapshots" / "mission.schema.json"


def test_schema_command_prints_the_pinned_schema():
    r = CliRunner().invoke(app, ["schema"])
    assert r.exit_code == 0
    assert r.output == SNAPSHOT.read_text(encoding="utf-8")


def test_section_defaults_equal_the_validated_sections():
    """Mission's defaults for thrusters, start and discretise are built without validation;
    they must be what validating the documented defaults gives."""
    m = Mission.model_validate({"odinc": 1, "vehicle": "odin",
                                "legs": [{"kind": "hold", "duration_s": 1.0}]})
    expected = {"thrusters": ThrustersSpec(preset="odin8"), "start": Start(), "discretise": Discretise()}
    for key, validated in expected.items():
        default = getattr(m, key)
        assert default == validated and default.model_fields_set == validated.model_fields_set, key
        assert type(default).model_validate(default.model_dump()) == default, key


def test_every_leg_kind_is_validated_by_its_model():
    """leg_model (what validates a leg; LEG_KINDS, the kinds for messages and hints) agrees
    with the models: each model's ``kind`` literal is exactly the kinds mapped to it, a leg
    of each kind comes back as its model, and the JSON Schema offers each model once."""
    from typing import get_args

    from odinc.mission.legs import LEG_KINDS, Leg, leg_model
    from odinc.mission.schema import Mission

    LEG_MODELS = {kind: leg_model(kind) for kind in LEG_KINDS}
    assert leg_model("no-such-kind") is None and leg_model(["hold"]) is None

    for model in set(LEG_MODELS.values()):
        kinds = {k for k, m in LEG_MODELS.items() if m is model}
        assert set(get_args(model.model_fields["kind"].annotation)) == kinds, model
    adapter = TypeAdapter(Leg)
    for kind, model in LEG_MODELS.items():
        with pytest.raises(ValidationError) as info:
            adapter.validate_python({"kind": kind, "no_such_key": 1})
        assert {e["type"] for e in info.value.errors()} >= {"extra_forbidden"}, kind
        assert all(e["loc"][0] != kind for e in info.value.errors())  # no tag in the locations
    hold = adapter.validate_python({"kind": "hold", "duration_s": 1.0})
    assert type(hold) is LEG_MODELS["hold"] and hold.duration_s == 1.0
    from odinc.mission.geometric import _SurveyLeg
    from odinc.mission.legs import SURVEY_LEG_KINDS

    assert SURVEY_LEG_KINDS == tuple(k for k, m in LEG_MODELS.items() if issubclass(m, _SurveyLeg))
    one_of = Mission.model_json_schema()["properties"]["legs"]["items"]["oneOf"]
    assert [r["$ref"].rsplit("/", 1)[1] for r in one_of] == [
        m.__name__ for m in dict.fromkeys(LEG_MODELS.values())]


def test_a_mission_of_motion_legs_creates_no_geometric_model():
    """The geometric legs' models are created only for a mission that has one (their
    module, odinc.mission.geometric, is imported by leg_model for the first of their kinds)."""
    import subprocess
    import sys

    code = ("import sys; from odinc.mission.load import parse_mission_text as p; "
            "p(b'odinc: 1\\nvehicle: odin\\nlegs:\\n  - {kind: hold, duration_s: 2}\\n', 'm', 'm'); "
            "print('odinc.mission.geometric' in sys.modules)")
    looked_up = code.replace("print(", "from odinc.mission.legs import leg_model; "
                                        "leg_model('front-arc'); print(")
    outs = [subprocess.run([sys.executable, "-c", c], capture_output=True, text=True, cwd=ROOT,
                           check=True).stdout.strip() for c in (code, looked_up)]
    assert outs == ["False", "True"]


def test_sections_validated_on_their_own():
    """thrusters, bulb and camera (OnItsOwn): a mission without them builds none of their
    schemas; given, they are validated and located as model fields are, and the JSON
    Schema describes them as model fields (a $ref, no title)."""
    import subprocess
    import sys

    code = ("from odinc.mission.load import parse_mission_text as p; "
            "from odinc.mission.schema import ThrustersSpec, BulbSpec, CameraSpec; "
            "p(b'odinc: 1\\nvehicle: odin\\nlegs:\\n  - {kind: hold, duration_s: 2}\\n', 'm', 'm'); "
            "print([m.__pydantic_complete__ for m in (ThrustersSpec, BulbSpec, CameraSpec)])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         check=True).stdout
    assert out.strip() == "[False, False, False]"

    from odinc.errors import MissionError
    from odinc.mission.load import parse_mission_text
    from odinc.mission.schema import Mission, ThrustersSpec

    base = b"odinc: 1\nvehicle: odin\nlegs:\n  - {kind: hold, duration_s: 2}\n"
    for extra, where in ((b"thrusters: {preset: odin8, margni: 0.1}\n", "5:28: thrusters.margni"),
                         (b"thrusters: 5\n", "5:12: thrusters"),
                         (b"camera: {fov_deg: [60]}\n", "5:19: camera.fov_deg")):
        with pytest.raises(MissionError) as info:
            parse_mission_text(base + extra, "m.yaml", "m")
        assert str(info.value).startswith(f"m.yaml:{where}"), str(info.value)
    loaded = parse_mission_text(base + b"thrusters: {preset: odin8}\n", "m.yaml", "m")
    assert type(loaded.mission.thrusters) is ThrustersSpec
    props = Mission.model_json_schema()["properties"]
    assert props["thrusters"] == {"$ref": "#/$defs/ThrustersSpec"}
    assert props["bulb"] == {"anyOf": [{"$ref": "#/$defs/BulbSpec"}, {"type": "null"}], "default": None}


def test_leg_kind_errors_and_json_schema_through_the_api():
    """Through the Python API too: a leg object whose ``kind`` is unhashable is a leg_kind
    error (not a TypeError), and the JSON Schema is the same by TypeAdapter, by
    model_json_schema, and while another generator is inside the legs (the legs' definitions
    are written per generator: a shared depth counter failed this)."""
    from types import SimpleNamespace

    from odinc.mission.legs import Leg
    from odinc.mission.schema import Mission

    for kind in (["hold"], {"a": 1}, 3, None):
        with pytest.raises(ValidationError) as info:
            TypeAdapter(Leg).validate_python(SimpleNamespace(kind=kind))
        assert [e["type"] for e in info.value.errors()] == ["leg_kind"]
    expected = Mission.model_json_schema()
    assert TypeAdapter(Mission).json_schema() == expected

    from pydantic.json_schema import GenerateJsonSchema

    inner: list = []

    class Interrupting(GenerateJsonSchema):
        """Writes another Mission schema (another generator) while inside the legs' models,
        as a second thread could."""

        def generate_inner(self, schema):
            if not inner and schema.get("type") == "model" and schema["cls"].__name__ == "HoldLeg":
                inner.append(TypeAdapter(Mission).json_schema())
            return super().generate_inner(schema)

    assert Mission.model_json_schema(schema_generator=Interrupting) == expected
    assert inner == [expected]


def _errors(schema: dict, node: dict, value, path: str = "$") -> list[str]:
    """A JSON Schema (2020-12) check of what odinc's schema uses: $ref, anyOf, allOf,
    if/then, type, enum, const, required, properties, additionalProperties, items,
    prefixItems, minItems, maxItems, uniqueItems, pattern and the numeric bounds. No
    validator is a dependency."""
    import re

    if "$ref" in node:
        return _errors(schema, schema["$defs"][node["$ref"].split("/")[-1]], value, path)
    out: list[str] = []
    if "anyOf" in node and all(_errors(schema, n, value, path) for n in node["anyOf"]):
        out.append(f"{path}: none of anyOf")
    for n in node.get("allOf", []):
        out += _errors(schema, n, value, path)
    if "if" in node and not _errors(schema, node["if"], value, path) and "then" in node:
        out += _errors(schema, node["then"], value, path)
    if isinstance(value, str) and "pattern" in node and not re.search(node["pattern"], value):
        out.append(f"{path}: does not match its pattern")
    kinds = {"object": dict, "array": list, "string": str, "boolean": bool, "null": type(None)}
    types = node.get("type")
    if types is not None:
        types = types if isinstance(types, list) else [types]
        ok = any(isinstance(value, kinds[t]) if t in kinds else
                 (isinstance(value, (int, float)) and not isinstance(value, bool)
                  and (t == "number" or float(value).is_integer())) for t in types)
        if not ok:
            return out + [f"{path}: not {types}"]
    if "enum" in node and value not in node["enum"]:
        out.append(f"{path}: not in enum")
    if "const" in node and value != node["const"]:
        out.append(f"{path}: not the const")
    if isinstance(value, dict):
        out += [f"{path}: {k} required" for k in node.get("required", []) if k not in value]
        props = node.get("properties", {})
        for k, v in value.items():
            if k in props:
                out += _errors(schema, props[k], v, f"{path}.{k}")
            elif node.get("additionalProperties") is False:
                out.append(f"{path}: {k} not allowed")
    if isinstance(value, list):
        if "minItems" in node and len(value) < node["minItems"]:
            out.append(f"{path}: too short")
        if "maxItems" in node and len(value) > node["maxItems"]:
            out.append(f"{path}: too long")
        if node.get("uniqueItems") and len({repr(v) for v in value}) < len(value):
            out.append(f"{path}: items repeat")
        for i, v in enumerate(value):
            prefix = node.get("prefixItems", [])
            item = prefix[i] if i < len(prefix) else node.get("items")
            if isinstance(item, dict):
                out += _errors(schema, item, v, f"{path}[{i}]")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        for key, bad in (("minimum", value < node.get("minimum", -float("inf"))),
                         ("maximum", value > node.get("maximum", float("inf"))),
                         ("exclusiveMinimum", value <= node.get("exclusiveMinimum", -float("inf"))),
                         ("exclusiveMaximum", value >= node.get("exclusiveMaximum", float("inf")))):
            if bad:
                out.append(f"{path}: {key}")
    return out


def test_the_schema_admits_every_shipped_mission_and_what_the_loader_admits():
    """The preset shorthands (``vehicle: odin``, ``thrusters: odin8``, ``bulb: pool_scale``)
    are rewritten by validators the JSON Schema did not show: it refused 7 of the 8 shipped
    missions, which check accepts (found by an audit). A vehicle without preset must give
    every field, and a loop is listed once, in the schema as in the loader."""
    import json

    import yaml

    schema = json.loads(SNAPSHOT.read_text(encoding="utf-8"))
    for path in sorted((ROOT / "missions").rglob("*.yaml")):
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        assert _errors(schema, schema, data) == [], path
    legs = [{"kind": "hold", "duration_s": 1.0}]
    assert _errors(schema, schema, {"odinc": 1, "vehicle": "odin", "bulb": "pool_scale",
                                    "thrusters": "odin8", "legs": legs}) == []
    for bad in ({"vehicle": {}}, {"vehicle": "odni"}, {"bulb": {"radius_m": 0.3}},
                {"vehicle": "odin", "feedback": {"loops": ["depth", "depth"]}}):
        data = {"odinc": 1, "vehicle": "odin", "legs": legs, **bad}
        assert _errors(schema, schema, data), bad
        with pytest.raises(ValidationError):
            Mission.model_validate(data)


def test_the_schema_switches_on_kind_and_refuses_what_the_loader_refuses(tmp_path):
    """The legs' unions are a switch on ``kind``: a validator goes into one branch a level,
    so 60 nested sequences are checked in linear time (pydantic's ``oneOf`` made jsonschema
    try every branch at every level: depth 14 took 12.9 s; found by an attack). What the
    loader refuses and a JSON Schema can say, the schema refuses too: a settle or a
    geometric leg directly in a parallel, a thruster failed twice, an unknown kind, a leg
    name with a newline; and it names its dialect."""
    import json
    import time

    import yaml

    schema = json.loads(SNAPSHOT.read_text(encoding="utf-8"))
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    leg: dict = {"kind": "hold", "duration_s": 1.0}
    for _ in range(60):
        leg = {"kind": "sequence", "legs": [leg]}
    start = time.process_time()
    assert _errors(schema, schema, {"odinc": 1, "vehicle": "odin", "legs": [leg]}) == []
    assert time.process_time() - start < 5.0  # exponential would not end
    hold = {"kind": "hold", "duration_s": 1.0}
    settle = {"kind": "settle", "attitude_deg": [0, 10, 0], "duration_s": 5.0}
    bad = [{"legs": [{"kind": "parallel", "legs": [hold, settle]}]},
           {"legs": [{"kind": "parallel", "legs": [hold, {"kind": "top-pass"}]}], "bulb": "pool_scale"},
           {"thrusters": {"failed": ["H1", "H1"]}},
           {"legs": [{"kind": "hover", "duration_s": 1.0}]},
           {"legs": [{"kind": "hold", "duration_s": 1.0, "name": "a\nb"}]},
           {"legs": [{"kind": "hold", "duration_s": -1.0}]}]
    from typer.testing import CliRunner

    from odinc.cli.app import app

    path = tmp_path / "m.yaml"
    for case in bad:
        data = {"odinc": 1, "vehicle": "odin", "legs": [hold], **case}
        assert _errors(schema, schema, data), case
        path.write_text(yaml.safe_dump(data))
        assert CliRunner().invoke(app, ["check", str(path), "--method", "impulse"]).exit_code == 2, case
    ok = {"odinc": 1, "vehicle": "odin", "legs": [{"kind": "parallel", "legs": [
        {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 10.0},
        {"kind": "rotate", "axis": [0, 0, 1], "angle_deg": 30, "duration_s": 10.0}]}]}
    assert _errors(schema, schema, ok) == []
    Mission.model_validate(ok)
