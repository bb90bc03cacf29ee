"""odinc/mission/messages.py: pydantic's errors as located problems, their paths mapped onto
the mission's data, their messages saying what is allowed.

The errors here are built with ``ValidationError.from_exception_data`` (or are pydantic's
own, from small models), so that each branch is reached by exactly the error it handles;
the messages of whole bad files are tests/system/test_bad_input.py's.
"""

from __future__ import annotations

from typing import Literal

import pytest
from pydantic import TypeAdapter, ValidationError
from pydantic_core import PydanticCustomError

from odinc.mission.legs import LEG_KINDS
from odinc.mission.messages import _data_path, allowed_keys, error_message, pydantic_problems
from odinc.mission.yaml12 import compose, to_data

TEXT = """odinc: 1
vehicle: odin
legs:
  - {kind: translate, delta_m: [1], duration_s: 5}
  - kind: hold
    duraton_s: 2
  - translat
  - {kind: translat, duration_s: 1}
"""


def _document():
    (root,) = compose(TEXT, "m.yaml")
    return to_data(root, "m.yaml")


def _problems(*errors):
    doc = _document()
    exc = ValidationError.from_exception_data("Mission", list(errors))
    return [str(p) for p in pydantic_problems(exc, doc.data, doc.source)]


def _leg_kind(loc, input_):
    return {"type": PydanticCustomError("leg_kind", "every leg needs 'kind'"), "loc": loc, "input": input_}


def test_a_tuple_of_the_wrong_length_is_one_problem_at_the_list():
    """Pydantic reports each missing item of a fixed-length tuple (``delta_m: [1]``: items
    1 and 2): one problem at the list, its length and the tuple's (the last missing index
    plus one)."""
    assert _problems({"type": "missing", "loc": ("legs", 0, "delta_m", 1), "input": [1]},
                     {"type": "missing", "loc": ("legs", 0, "delta_m", 2), "input": [1]}) == [
        "m.yaml:4:32: legs[0].delta_m: has 1 items; expected 3"]


def test_an_unknown_key_is_located_at_the_key_with_a_suggestion():
    assert _problems({"type": "extra_forbidden", "loc": ("legs", 1, "duraton_s"), "input": 2}) == [
        ("m.yaml:6:5: legs[1].duraton_s: unknown key 'duraton_s': did you mean 'duration_s'? "
        "allowed here: name, kind, duration_s")]
    assert _problems({"type": "extra_forbidden", "loc": ("zzz",), "input": 2})[0].endswith(
        "unknown key 'zzz': allowed here: odinc, name, description, vehicle, thrusters, start, "
        "restoring, lost_dof, profile, discretise, legs, bulb, camera, feedback")


def test_a_leg_that_is_no_mapping_or_of_no_known_kind():
    assert _problems(_leg_kind(("legs", 2), "translat")) == [
        f"m.yaml:7:5: legs[2]: a leg is a mapping with 'kind' (one of: {', '.join(LEG_KINDS)}), got 'translat'"]
    assert _problems(_leg_kind(("legs", 3), {"kind": "translat", "duration_s": 1})) == [
        (f"m.yaml:8:12: legs[3].kind: unknown leg kind 'translat': did you mean 'translate'? "
        f"allowed: {', '.join(LEG_KINDS)}")]


def test_a_model_validator_naming_its_field_is_located_at_the_field():
    """``ctx["at"]`` (the rate check of a leg, :mod:`odinc.mission.leg_base`) moves the
    problem from the leg to the key it is about."""
    error = {"type": PydanticCustomError("too_fast", "too fast", {"at": ("delta_m",)}),
             "loc": ("legs", 0), "input": {}}
    assert _problems(error) == ["m.yaml:4:32: legs[0].delta_m: too fast"]


def test_the_same_problem_twice_is_reported_once_and_each_other_in_order():
    """Union members can fail alike: a problem of the same path and message is one line;
    problems keep pydantic's order."""
    low = {"type": "greater_than_equal", "loc": ("legs", 0, "duration_s"), "input": 0, "ctx": {"ge": 0.01}}
    assert _problems(low, {"type": "missing", "loc": ("legs", 1, "duration_s"), "input": {}}, low) == [
        "m.yaml:4:49: legs[0].duration_s: 0 is out of range: must be >= 0.01",
        "m.yaml:5:5: legs[1].duration_s: required field is missing"]


def test_error_paths_leave_out_union_tags_and_model_names():
    data = {"legs": [{"kind": "translate", "delta_m": [1, "x", 0]}], "thrusters": {"margin": 2}}
    assert _data_path(("legs", 0, "translate", "delta_m", 1), data) == ("legs", 0, "delta_m", 1)
    assert _data_path(("legs", 0, "function-after", "delta_m"), data) == ("legs", 0, "delta_m")
    assert _data_path(("thrusters", "ThrustersSpec", "margin"), data) == ("thrusters", "margin")
    # A part the data does not hold is kept, and so is everything after it.
    assert _data_path(("start", "Start", "position_m"), data) == ("start", "Start", "position_m")
    assert _data_path(("legs", 5, "hold"), data) == ("legs", 5, "hold")


@pytest.mark.parametrize("parent_path, parent, first", [
    ((), {}, ["odinc", "name", "description", "vehicle"]),
    (("legs", 0), {"kind": "rotate"}, ["name", "kind", "axis", "angle_deg", "duration_s", "profile"]),
    (("legs", 0, "legs", 1), {"kind": "hold"}, ["name", "kind", "duration_s"]),
    (("legs", 0), {"kind": "front-arc"}, ["name", "speed_m_s", "turn_s"]),
    (("vehicle",), {}, ["preset", "mass_kg", "added_mass_kg"]),
    (("thrusters", "units", 2), {}, ["name", "position_m", "direction", "curve", "failed"]),
    (("thrusters", "units", 2, "curve"), {}, ["voltage_v", "thrust_n"]),
    (("discretise",), {}, ["ramp_s", "ramp_mode", "sample_rate_hz", "method"]),
    # Any depth: the loops of feedback: listed the mission's keys, with no "did you mean"
    # (found by an attack).
    (("feedback",), {}, ["loops", "depth", "roll", "pitch", "yaw", "position"]),
    (("feedback", "depth"), {}, ["kp_n_per_m", "kd_n_s_per_m", "rate_hz", "noise_m"]),
    (("feedback", "yaw"), {}, ["kp_n_m_per_rad", "kd_n_m_s_per_rad", "rate_hz", "noise_deg"]),
    (("nowhere", "at", 3), {}, ["odinc", "name", "description", "vehicle"]),
    # A 'kind' outside the legs names no leg: start's keys, not a hold's (found by a review).
    (("start",), {"kind": "hold"}, ["position_m", "attitude_deg"]),
])
def test_the_keys_allowed_where_a_key_is_unknown(parent_path, parent, first):
    """By the leg's kind for a leg (a member of a group too), else by the model the path
    leads to through the fields' annotations (a section, the thruster unit for an item of
    ``units``, a loop of ``feedback``); the mission's where it leads nowhere."""
    keys = allowed_keys(parent_path, parent)
    assert keys[:len(first)] == first and len(set(keys)) == len(keys)


def _adapter_error(annotation, value):
    """Pydantic's one error validating ``value``: strict for numbers and booleans, as the
    mission's models are (StrictFloat, StrictBool), lax for the rest."""
    with pytest.raises(ValidationError) as info:
        TypeAdapter(annotation).validate_python(value, strict=annotation in (float, bool))
    (err,) = info.value.errors(include_url=False)
    return err


@pytest.mark.parametrize("annotation, value, message", [
    (float, "0x10", "must be a number, got '0x10' (write numbers in decimal)"),
    (float, "ten", "must be a number, got 'ten'"),
    (float, True, "must be a number, got true"),
    (Literal["cubic", "quintic"], "cubik", "'cubik' is not allowed: did you mean 'cubic'? expected 'cubic' or 'quintic'"),
    # No hint but for text: str(['cubic']) is close to 'cubic', a list is no misspelling.
    (Literal["cubic", "quintic"], ["cubic"], "a list of 1 is not allowed: expected 'cubic' or 'quintic'"),
    (Literal["cubic", "quintic"], "xyz", "'xyz' is not allowed: expected 'cubic' or 'quintic'"),
    (tuple[float, float, float], [1.0, 2.0, 3.0, 4.0], "has 4 items; expected 3"),
    (list[int], 5, "must be a list, got 5"),
    (dict[str, int], [1], "must be a mapping of keys, got a list of 1"),
    (str, 42, "must be a string, got 42"),
    (bool, "yes", "must be true or false, got 'yes'"),
])
def test_pydantics_messages_say_what_is_allowed(annotation, value, message):
    assert error_message(_adapter_error(annotation, value)) == message


@pytest.mark.parametrize("err, message", [
    ({"type": "missing", "input": {}}, "required field is missing"),
    ({"type": "finite_number", "input": float("nan")}, "must be a finite number, got nan"),
    ({"type": "greater_than", "input": 0, "ctx": {"gt": 0.0}}, "0 is out of range: must be > 0.0"),
    ({"type": "greater_than_equal", "input": -1, "ctx": {"ge": 0.01}}, "-1 is out of range: must be >= 0.01"),
    ({"type": "less_than", "input": 9, "ctx": {"lt": 9}}, "9 is out of range: must be < 9"),
    ({"type": "less_than_equal", "input": 1e300, "ctx": {"le": 86400.0}},
     "1e+300 is out of range: must be <= 86400.0"),
    ({"type": "too_short", "input": [], "ctx": {"field_type": "List", "min_length": 1, "actual_length": 0}},
     "has 0 items; expected at least 1"),
    ({"type": "too_long", "input": [1] * 201, "ctx": {"field_type": "List", "max_length": 200, "actual_length": 201}},
     "has 201 items; expected at most 200"),
    ({"type": "string_pattern_mismatch", "input": "../x", "ctx": {"pattern": "..."}},
     ("'../x' is not a valid name: letters, digits, '.', '_', '-', starting with a letter or "
      "digit (at most 64, no spaces)")),
    ({"type": "string_too_long", "input": "x" * 65, "ctx": {"max_length": 64}}, "is too long: at most 64 characters"),
    ({"type": "model_attributes_type", "input": None}, "must be a mapping of keys, got null"),
    ({"type": "value_error", "input": 1, "msg": "Value error, its own words"}, "Value error, its own words"),
])
def test_each_error_type_has_its_message(err, message):
    assert error_message({"loc": (), "msg": "", **err}) == message
