"""odinc/mission/yaml12.py: YAML 1.2 core scalars, the structures refused, and where every
value stands (SourceMap, text_position, position).

The bad mission files as a whole (each refusal with its field path, line, column and
message) are tests/system/test_bad_input.py's; this file checks the module's own rules on
small documents through :func:`compose` and :func:`to_data`.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.errors import MissionError
from odinc.mission import yaml12
from odinc.mission.load import parse_mission_text
from odinc.mission.yaml12 import MAX_INT_DIGITS, compose, position, text_position, to_data

HEAD = "odinc: 1\nname: probe\nvehicle: odin\n"
HOLD = "legs: [{kind: hold, duration_s: 1}]\n"


def _leg(body: str) -> str:
    """A mission with one leg written in flow style: ``_leg("kind: hold, duration_s: 1")``."""
    return HEAD + "legs:\n  - {" + body + "}\n"


def _document(text: str):
    (root,) = compose(text, "f.yaml")
    return to_data(root, "f.yaml")


def _value(written: str):
    """What the plain data of ``a: WRITTEN`` holds under ``a``."""
    return _document(f"a: {written}\n").data["a"]


def _refusal(text: str) -> str:
    with pytest.raises(MissionError) as info:
        _document(text)
    (problem,) = info.value.problems
    return str(problem)


# --- YAML 1.2 core scalars --------------------------------------------------------------------
@pytest.mark.parametrize(
    "written, value",
    [("2e1", 20.0), ("1.5E+1", 15.0), ("+7", 7.0), ("010", 10.0), (".5", 0.5), ("!!float '3'", 3.0)],
)
def test_yaml12_numbers_are_read_as_written(written, value):
    """``1e9`` is a number (YAML 1.1 would make it text); ``010`` is ten, not octal eight."""
    loaded = parse_mission_text(_leg(f"kind: hold, duration_s: {written}").encode(), "m.yaml", "m")
    assert loaded.mission.legs[0].duration_s == value


def test_yaml11_non_numbers_are_text():
    """``2024-05-01`` is a description, not a timestamp object; ``no`` is a name, not false."""
    text = HEAD.replace("probe", "no") + "description: 2024-05-01\n" + HOLD
    loaded = parse_mission_text(text.encode(), "m.yaml", "m")
    assert (loaded.name, loaded.mission.description) == ("no", "2024-05-01")


def test_one_anchor_used_twice_is_fine():
    text = HEAD + "legs: [&h {kind: hold, duration_s: 1}, *h]\n"
    assert len(parse_mission_text(text.encode(), "m.yaml", "m").mission.legs) == 2


@pytest.mark.parametrize("written, value", [
    # YAML 1.2 core (spec 1.2.2, 10.3.2): decimal integers and floats, three spellings of
    # true/false and null, the empty value null.
    ("1e9", 1e9), ("010", 10), ("-0", 0), ("1.", 1.0), ("+.5", 0.5), (".5e1", 5.0), ("-2E-3", -0.002),
    ("true", True), ("False", False), ("TRUE", True), ("~", None), ("null", None), ("Null", None),
    ("NULL", None), ("", None), (".inf", math.inf), ("-.Inf", -math.inf), ("+.INF", math.inf),
    # What YAML 1.1 (PyYAML's own resolvers) reads as numbers, booleans or dates: text here.
    ("0x10", "0x10"), ("0o17", "0o17"), ("1_000", "1_000"), ("1:30", "1:30"), ("yes", "yes"),
    ("Off", "Off"), ("y", "y"), ("tRue", "tRue"), ("2024-05-01", "2024-05-01"), (".5.", ".5."),
    # Quoted or tagged as text: text.
    ('"1e9"', "1e9"), ("'true'", "true"), ("!!str 1", "1"), ("!!str", ""),
])
def test_plain_scalars_resolve_by_the_core_schema(written, value):
    got = _value(written)
    assert got == value and type(got) is type(value), (written, got)


def test_nan_is_a_float():
    assert math.isnan(_value(".NaN")) and math.isnan(_value(".nan"))


@settings(max_examples=60, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_every_float_written_as_python_writes_it_reads_back_exactly(x):
    """``repr`` of a double is a YAML 1.2 float (or integer, for ``1e16``-like values it is
    not): it reads back bit for bit, the sign of zero included."""
    got = _value(repr(x))
    assert got == x and math.copysign(1.0, got) == math.copysign(1.0, x)


@settings(max_examples=40, deadline=None)
@given(st.integers(-(10**MAX_INT_DIGITS) + 1, 10**MAX_INT_DIGITS - 1))
def test_integers_up_to_the_digit_limit_read_back_exactly(n):
    got = _value(str(n))
    assert got == n and type(got) is int


def test_an_integer_of_more_digits_than_the_limit_is_refused():
    """30 digits are read (MAX_INT_DIGITS); 31 are refused, the sign not counted."""
    assert _value("9" * MAX_INT_DIGITS) == int("9" * MAX_INT_DIGITS)
    assert _value("-" + "9" * MAX_INT_DIGITS) == -int("9" * MAX_INT_DIGITS)
    assert _refusal("a: -" + "9" * (MAX_INT_DIGITS + 1)) == (
        "f.yaml:1:4: a: an integer of 31 digits is out of any physical range")


def test_a_float_that_underflows_to_zero_is_refused_and_a_written_zero_is_not():
    """``1e-400`` would read as 0.0, silently: refused. A zero written with any exponent
    (``0e5``, ``0.0e-400``) is 0 as meant; a subnormal that is not 0 (5e-324) is read."""
    assert _refusal("a: 1e-400").startswith("f.yaml:1:4: a: 1e-400 is too small to be represented")
    assert _refusal("a: -0.0001e-320").startswith("f.yaml:1:4: a: -0.0001e-320 is too small")
    assert _value("0e5") == 0.0 and _value("0.0e-400") == 0.0 and _value("-0.0") == 0.0
    assert _value("5e-324") == 5e-324


@pytest.mark.parametrize("written, message", [
    ("!!bool yes", "'yes' is not a valid '!!bool' value: write true or false"),
    ("!!int 1.5", "'1.5' is not a valid '!!int' value: write a decimal integer"),
    ("!!int 0x1F", "'0x1F' is not a valid '!!int' value: write a decimal integer"),
    ("!!float x", "'x' is not a valid '!!float' value: write a decimal number"),
    # Was read as null: the text written after the tag was dropped without a word.
    ("!!null probe", "'probe' is not a valid '!!null' value: write null (or leave the value out)"),
    ("!!null 0", "'0' is not a valid '!!null' value: write null (or leave the value out)"),
])
def test_a_tagged_scalar_must_be_written_as_its_tag_says(written, message):
    assert _refusal(f"a: {written}\n") == f"f.yaml:1:4: a: {message}"


def test_tagged_scalars_written_correctly_are_read():
    assert _value("!!bool True") is True and _value("!!int -12") == -12
    assert _value("!!float 1") == 1.0 and type(_value("!!float 1")) is float
    assert _value("!!null ~") is None and _value("!!null NULL") is None and _value("!!null") is None
    assert _value("!!seq [1]") == [1] and _value("!!map {b: 2}") == {"b": 2}


# --- structures that are not plain data --------------------------------------------------------
@pytest.mark.parametrize("text, message", [
    ("a: !!omap []\n", "1:4: a: YAML tag '!!omap' is not allowed: only plain lists, mappings"),
    ("a: !thing {}\n", "1:4: a: YAML tag '!thing' is not allowed: only plain mappings, lists"),
    ("a: !!timestamp 2024-05-01\n", "1:4: a: YAML tag '!!timestamp' is not allowed: only plain strings"),
    ("? [1]\n: 2\n", "1:3: mapping keys must be plain strings (field names), not a list"),
    ("? {b: 1}\n: 2\n", "1:3: mapping keys must be plain strings (field names), not a mapping"),
    ("1: x\n", "1:1: mapping keys must be plain strings (field names), not a number ('1')"),
    ("true: x\n", "1:1: mapping keys must be plain strings (field names), not a boolean ('true')"),
    ("a:\n  b: 1\n  c: 2\n  b: 3\n", "4:3: a.b: duplicate key 'b' (first given at line 2): give each key once"),
    ("<<: {a: 1}\n", "1:1: merge keys ('<<') are not supported; write the keys out"),
])
def test_what_is_not_plain_data_is_refused_where_it_is(text, message):
    assert _refusal(text).startswith(f"f.yaml:{message}")


def test_the_node_and_depth_limits_count_what_the_file_expands_to(monkeypatch):
    """Checked twice: on the event stream before composing (the file as written) and on
    the data (aliases expanded). With the limits lowered: a list of 4 items is 5 values,
    at the limit; 5 items are over it. In ``[&a [1, 2], *a]`` (5 events) the data counts
    the aliased list again: its first item is the 6th value, located at the anchor."""
    monkeypatch.setattr(yaml12, "MAX_NODES", 5)
    assert _document("[1, 2, 3, 4]").data == [1, 2, 3, 4]
    assert _refusal("[1, 2, 3, 4, 5]") == (
        "f.yaml:1:14: [4]: more than 5 YAML values: a mission is far smaller")
    assert _document("- &a [1]\n- *a\n").data == [[1], [1]]
    assert _refusal("- &a [1, 2]\n- *a\n").startswith(
        "f.yaml:1:7: [1][0]: the document expands to more than 5 values")
    monkeypatch.setattr(yaml12, "MAX_NODES", 100)
    monkeypatch.setattr(yaml12, "MAX_DEPTH", 3)
    assert _document("[[[1]]]").data == [[[1]]]
    assert _refusal("[[[[1]]]]") == (
        "f.yaml:1:4: [0][0][0]: nesting deeper than 3 levels: a mission is far flatter")


def test_an_alias_value_is_located_where_the_alias_is_written():
    """`duration_s: *a`, *a a leg's mapping: its problem was located at the anchor (the
    composed alias is the anchor's node); it is where the alias is written, and a whole leg
    given as an alias is located at its own line too. What lies inside the aliased value
    stays where it is written: at the anchor (found by an audit)."""
    source = _document("legs:\n  - &a {kind: hold, duration_s: 1}\n  - *a\n"
                       "  - {kind: hold, duration_s: *a}\n").source
    assert source.values[("legs", 2, "duration_s")] == (4, 30)
    assert source.values[("legs", 1)] == (3, 5)
    assert source.values[("legs", 1, "duration_s")] == (2, 33)  # inside: at the anchor's
    assert source.values[("legs", 0)] == (2, 5)


def test_only_the_first_aliases_keep_their_own_position(monkeypatch):
    """MAX_ALIAS_MARKS: past it, a value given by an alias is located at its anchor (each
    kept position costs a path of the nesting's depth: a hostile file's 99 000 aliases)."""
    monkeypatch.setattr(yaml12, "MAX_ALIAS_MARKS", 1)
    source = _document("a: &x 1\nb: *x\nc: *x\n").source
    assert source.values[("b",)] == (2, 4) and source.values[("c",)] == (1, 4)  # at &x


def test_malformed_yaml_is_one_line_at_its_mark():
    problem = _refusal("a: [1, 2\nb: 3\n")
    assert problem.startswith("f.yaml:2:2: malformed YAML: while parsing a flow sequence")
    assert "\n" not in problem


# --- where each value stands --------------------------------------------------------------------
def test_the_source_map_holds_every_value_and_key_and_finds_the_nearest_parent():
    """Values and keys by field path, 1-based; a path that is not in the file (a missing
    field) is located at its nearest parent that is; ``key`` locates the key."""
    source = _document("odinc: 1\nlegs:\n  - {kind: hold, duration_s: 2}\n  - kind: rotate\n").source
    assert source.values[("legs", 0, "duration_s")] == (3, 30)
    assert source.keys[("legs", 0, "duration_s")] == (3, 18)
    assert source.locate(("legs", 1, "angle_deg")) == ("f.yaml", 4, 5)
    assert source.locate(("legs", 0, "kind"), key=True) == ("f.yaml", 3, 6)
    assert source.locate(("legs", 0), key=True) == ("f.yaml", 3, 5)  # no key: its value
    assert source.locate(("vehicle",)) == ("f.yaml", 1, 1)
    assert str(source.problem(("legs", 1, "angle_deg"), "required field is missing")) == (
        "f.yaml:4:5: legs[1].angle_deg: required field is missing")


def test_yaml11_line_breaks_stay_in_the_values_and_do_not_move_the_lines():
    """NEL, U+2028 and U+2029 are no line breaks in YAML 1.2: the values keep them and the
    next line is line 2; the private-use character that stands in for each while parsing
    is one the text does not hold (here U+E000 and U+E001 are in the text already)."""
    text = "a: x\u2028y\x85z \ue000\ue001\u2029w\nb: 1\n"
    doc = _document(text)
    assert doc.data == {"a": "x\u2028y\x85z \ue000\ue001\u2029w", "b": 1}
    assert doc.source.values[("b",)] == (2, 4)
    keyed = _document("k\u2028ey: 1\n")
    assert keyed.data == {"k\u2028ey": 1}


def _editor_position(text: str, index: int) -> tuple[int, int]:
    """The oracle: walk the characters before ``index`` as an editor does (CR LF one break,
    a lone CR or LF one break, nothing else a break)."""
    line, col, previous = 1, 1, ""
    for c in text[:index]:
        if c == "\n" and previous == "\r":
            pass  # the LF of a CR LF: the break was counted at the CR
        elif c in "\r\n":
            line, col = line + 1, 1
        else:
            col += 1
        previous = c
    return line, col


@settings(max_examples=50, deadline=None)
@given(st.text(alphabet="ab\r\n\u2028\x85é", max_size=30), st.data())
def test_text_position_counts_lines_as_editors_do(text, data):
    index = data.draw(st.integers(0, len(text)))
    assert text_position(text, index) == _editor_position(text, index)


def test_text_position_clamps_the_index_and_position_counts_characters_not_bytes():
    assert text_position("ab\ncd", 99) == (2, 3) and text_position("ab", -5) == (1, 1)
    raw = "é\r\nüx".encode()  # é and ü are two bytes each
    assert position(raw, raw.index(b"x")) == (2, 2)
    assert position(b"ab\xffcd", 3) == (1, 4)  # an invalid byte is one character


#: Documents whose aliases expand: lists and mappings of aliases of aliases, values of
#: every kind, for the expansion limit below.
_EXPANDING = [
    "a: &a [1, 2, {x: 3, y: [4, 5]}]\nb: &b [*a, *a, q]\nc: [*b, {k: *b}, *a, 7]\nd: *b\n",
    "- &x {p: 1, q: [2, 3]}\n- &y [*x, *x, *x]\n- [*y, *y]\n- z\n- {w: *y}\n",
    "".join(f"e{k}: &e{k} [*e{k - 1}, *e{k - 1}]\n" if k else "e0: &e0 [1, 2]\n"
            for k in range(6)) + "tail: [*e5, 3]\n",
]


@pytest.mark.parametrize("text", _EXPANDING)
def test_the_expansion_limit_is_found_without_expanding_where_the_walk_finds_it(
        monkeypatch, text):
    """A file whose aliases double thirty times was refused only once the walk had expanded
    100 000 of its values (0.5 s for 2.6 KB, found while timing the fuzz tests): the value
    past the limit is now found from each node's expanded size, computed once per node.
    For every limit from 1 to past the document's size, it is the value (and field path)
    the walk reaches past the limit, the message and position the same; with no limit
    crossed, the document is read as before."""
    (root,) = compose(text, "f.yaml")
    size = None
    monkeypatch.setattr(yaml12, "MAX_NODES", 10**9)
    whole = to_data(root, "f.yaml").data
    for limit in range(1, 400):
        monkeypatch.setattr(yaml12, "MAX_NODES", limit)
        fast = _refusal_or_data(root)
        with monkeypatch.context() as walking:
            walking.setattr(yaml12, "_past_the_node_limit", lambda node: None)
            assert _refusal_or_data(root) == fast, limit
        if fast == whole:
            size = limit
            break
        assert "expands to more than" in fast
        assert yaml12._past_the_node_limit(root) is not None  # found by the sizes
    assert size is not None and size > 20  # every limit below the size was crossed


def _refusal_or_data(root):
    try:
        return to_data(root, "f.yaml").data
    except MissionError as exc:
        return str(exc)


def test_the_expansion_search_needs_no_recursion_and_leaves_depth_to_the_walk():
    """Found by a review of the search above: 1500 anchors in mapping keys, each a list
    holding an alias of the one before, then a value aliasing the last, made the sizes'
    recursion follow the whole chain (RecursionError, an internal error where the file was
    refused before); a chain of anchors in values, each nesting the one before (expanded
    600 levels deep), was refused as over the value limit, not as nested too deep. Now the
    sizes are computed without recursion, and a file the walk refuses for its depth first
    is left to the walk, which says so."""
    keys = "".join(f"? &k{i} [{'*k' + str(i - 1) if i else '1'}]\n: {i}\n"
                   for i in range(1500)) + "v: *k1499\n"
    assert "mapping keys must be plain strings" in _refusal(keys)
    chain = "".join(f"a{i}: &a{i} [{'*a' + str(i - 1) if i else '1'}]\n" for i in range(600))
    assert "nesting deeper than 64 levels" in _refusal(chain)
