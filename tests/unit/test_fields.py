"""odinc/mission/fields.py: the field types the mission's models share (StrictFloat, the
durations and ``auto``, names), StrictModel's configuration and OnItsOwn's sections."""

from __future__ import annotations

from typing import Annotated

import pytest
from pydantic import (
    ConfigDict,
    Field,
    Strict,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    field_validator,
)

from odinc.mission.fields import (
    DurationOrAuto,
    Label,
    Name,
    OnItsOwn,
    StrictFloat,
    StrictModel,
    no_auto,
)
from odinc.mission.limits import MAX_DURATION_S, MIN_DURATION_S


@pytest.mark.parametrize("bounds", [{}, {"ge": 0, "le": 1e5}, {"gt": 0.0, "le": 2.0},
                                    {"ge": -10, "le": 10}, {"ge": 0.01}, {"gt": 0.0}])
def test_strict_float_is_the_schema_strict_and_field_generate(bounds):
    """StrictFloat returns directly what pydantic builds for ``Strict(), Field(**bounds)``:
    the same core schema, JSON Schema and errors (under the mission models' config)."""
    config = ConfigDict(allow_inf_nan=False)
    fast = TypeAdapter(Annotated[float, StrictFloat(**bounds)], config=config)
    slow = TypeAdapter(Annotated[float, Strict(), Field(**bounds)], config=config)

    def without_metadata(schema):
        return {k: v for k, v in schema.items() if k != "metadata"}

    assert without_metadata(fast.core_schema) == without_metadata(slow.core_schema)
    assert fast.json_schema() == slow.json_schema()
    for value in (1, 0.5, -20.0, 2e5, True, "1", None, float("nan"), float("inf")):
        errors = []
        for adapter in (fast, slow):
            try:
                errors.append(adapter.validate_python(value))
            except ValidationError as exc:
                errors.append(exc.errors(include_url=False))
        assert errors[0] == errors[1], value


def _errors(adapter: TypeAdapter, value) -> list[dict]:
    with pytest.raises(ValidationError) as info:
        adapter.validate_python(value)
    return info.value.errors(include_url=False)


DURATION = TypeAdapter(DurationOrAuto)


def test_a_duration_is_seconds_in_range_or_auto():
    assert DURATION.validate_python("auto") == "auto"
    assert DURATION.validate_python(5) == 5.0 and type(DURATION.validate_python(5)) is float
    assert DURATION.validate_python(MIN_DURATION_S) == MIN_DURATION_S
    assert DURATION.validate_python(MAX_DURATION_S) == MAX_DURATION_S
    assert [e["type"] for e in _errors(DURATION, MIN_DURATION_S / 2)] == ["greater_than_equal"]
    assert [e["type"] for e in _errors(DURATION, MAX_DURATION_S * 2)] == ["less_than_equal"]
    assert [e["type"] for e in _errors(DURATION, True)] == ["float_type"]  # strict: no bool


@pytest.mark.parametrize("text, message", [
    (" Auto", ("must be a number of seconds or 'auto', got ' Auto': did you mean 'auto'? 'auto' is the "
              "shortest duration that keeps every thruster within (1 - thrusters.margin) of its range")),
    ("soon", ("must be a number of seconds or 'auto', got 'soon': 'auto' is the shortest duration that "
             "keeps every thruster within (1 - thrusters.margin) of its range")),
    ("1_000", "must be a number of seconds or 'auto', got '1_000': write numbers without '_' separators"),
    # The hint's own closing parenthesis was stripped with the ones around it: "(h:m:s".
    ("1:30", ("must be a number of seconds or 'auto', got '1:30': write numbers in decimal, not as "
              "sexagesimal (h:m:s)")),
    ("0x1F", "must be a number of seconds or 'auto', got '0x1F': write numbers in decimal"),
])
def test_a_duration_given_as_other_text_says_what_to_write(text, message):
    (err,) = _errors(DURATION, text)
    assert err["type"] == "duration_or_auto" and err["msg"] == message


def test_the_json_schema_of_a_duration_offers_seconds_or_auto():
    schema = DURATION.json_schema()
    assert schema["anyOf"][0] == {"type": "number", "minimum": MIN_DURATION_S, "maximum": MAX_DURATION_S}
    assert schema["anyOf"][1]["const"] == "auto"


def test_no_auto_refuses_auto_only():
    check = no_auto("hold", "a hold's control does not depend on its duration")
    assert check(3.0) == 3.0 and check("AUTO") == "AUTO" and check(None) is None
    with pytest.raises(Exception) as info:
        check("auto")
    assert info.value.type == "auto_not_here"
    assert str(info.value) == ("'auto' is not available for a 'hold': a hold's control does not "
                               "depend on its duration; give a number of seconds")


@pytest.mark.parametrize("name, valid", [
    ("probe", True), ("a.b-c_1", True), ("9", True), ("n" * 64, True),
    ("n" * 65, False), (".hidden", False), ("-x", False), ("my mission", False), ("a/b", False),
    ("probe\n", False), ("", False),
])
def test_a_name_is_one_token_of_at_most_64_characters(name, valid):
    adapter = TypeAdapter(Name)
    if valid:
        assert adapter.validate_python(name) == name
    else:
        assert [e["type"] for e in _errors(adapter, name)] == ["string_pattern_mismatch"]


class _Section(StrictModel):
    gain: Annotated[float, StrictFloat(ge=0.0)] = 1.0


def test_a_strict_model_forbids_unknown_keys_and_non_finite_numbers_and_is_frozen():
    assert [e["type"] for e in _errors(TypeAdapter(_Section), {"gian": 2})] == ["extra_forbidden"]
    assert [e["type"] for e in _errors(TypeAdapter(_Section), {"gain": float("inf")})] == ["finite_number"]
    section = _Section(gain=2)
    with pytest.raises(ValidationError):
        section.gain = 3.0  # type: ignore[misc]


class _Holder(StrictModel):
    required: Annotated[_Section, OnItsOwn(_Section)]
    optional: Annotated[_Section | None, OnItsOwn(_Section, optional=True)] = None


def test_a_section_on_its_own_is_validated_and_located_as_a_model_field():
    """The section's errors come back below its key, with their own types and inputs; an
    optional section takes null."""
    held = _Holder.model_validate({"required": {"gain": 3}, "optional": None})
    assert held.required == _Section(gain=3) and held.optional is None
    assert _Holder.model_validate({"required": {}, "optional": {}}).optional == _Section()
    errors = _errors(TypeAdapter(_Holder), {"required": {"gain": -1}, "optional": {"gian": 1}})
    assert [(e["type"], e["loc"], e["input"]) for e in errors] == [
        ("greater_than_equal", ("required", "gain"), -1), ("extra_forbidden", ("optional", "gian"), 1)]
    assert [e["type"] for e in _errors(TypeAdapter(_Holder), {"required": None})] == ["model_type"]


def test_the_json_schema_of_a_section_on_its_own_is_its_models():
    """A reference to the model's definition (the field's title, which pydantic gives a
    field validated by a function, is the Mission's to drop: odinc.mission.schema)."""
    schema = _Holder.model_json_schema()
    props = schema["properties"]
    assert {k: v for k, v in props["required"].items() if k != "title"} == {"$ref": "#/$defs/_Section"}
    assert props["optional"]["anyOf"] == [{"$ref": "#/$defs/_Section"}, {"type": "null"}]
    assert schema["$defs"]["_Section"]["properties"]["gain"] == {
        "default": 1.0, "minimum": 0.0, "title": "Gain", "type": "number"}


class _Scaled(StrictModel):
    gain: float = 1.0

    @field_validator("gain")
    @classmethod
    def _scale(cls, value: float, info: ValidationInfo) -> float:
        return value * (info.context or {}).get("scale", 1.0)


class _ScaledHolder(StrictModel):
    section: Annotated[_Scaled, OnItsOwn(_Scaled)]


def test_a_section_on_its_own_gets_the_validation_context():
    assert _ScaledHolder.model_validate({"section": {"gain": 2.0}}, context={"scale": 10.0}).section.gain == 20.0
    assert _ScaledHolder.model_validate({"section": {"gain": 2.0}}).section.gain == 2.0


@pytest.mark.parametrize("text, code, place", [
    ("evil\nfake.yaml:9:9: injected", "U+000A", 5),  # a located error line of its own
    ("evil\x1b[31mRED", "U+001B", 5), ("ding\x07", "U+0007", 5), ("\x00x", "U+0000", 1),
    ("a\rb", "U+000D", 2), ("a\tb", "U+0009", 2), ("\u202egnp.exe", "U+202E", 1),
    ("x\u2066y", "U+2066", 2), ("line\u2028two", "U+2028", 5), ("del\x7f", "U+007F", 4),
    ("c1\x85", "U+0085", 3),
])
def test_a_label_refuses_what_would_break_or_fake_a_message_line(text, code, place):
    """A leg's name is printed in messages, one line per problem: a newline in it printed a
    second, fake located line; ESC and BEL reached the terminal; U+202E reverses the text
    after it (found by an attack). Refused with the character and its place."""
    with pytest.raises(ValidationError) as info:
        TypeAdapter(Label).validate_python(text)
    message = info.value.errors()[0]["msg"]
    assert message.startswith(f"{code} at character {place}: a name may not hold control")


def test_a_label_is_free_text_of_any_script_up_to_64_characters():
    for text in ("top pass", "Überfahrt ✓", "переход-2", "横断 1", "x" * 64):
        assert TypeAdapter(Label).validate_python(text) == text
    with pytest.raises(ValidationError):
        TypeAdapter(Label).validate_python("x" * 65)
