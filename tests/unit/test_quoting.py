"""odinc/mission/quoting.py: how values from a mission file are quoted in messages (short,
spelled as YAML spells them, no control character reaching a terminal) and the hints for
text that YAML 1.1 would have read as a number."""

from __future__ import annotations

import numpy as np
import pytest

from odinc.mission.quoting import clip, kind_of, show, yaml11_hint


@pytest.mark.parametrize("value, text", [
    (None, "null"), (True, "true"), (False, "false"),  # YAML's spelling, not Python's
    ({"a": 1}, "a mapping"), ([1, 2, 3], "a list of 3"), ([], "a list of 0"),
    (2, "2"), (-0.5, "-0.5"), ("abc", "'abc'"),
    (np.float64(3.0), "3.0"), (np.int64(7), "7"), (np.bool_(True), "true"),  # numpy scalars as Python's
])
def test_show_spells_values_as_yaml_does(value, text):
    assert show(value) == text


def test_show_quotes_control_characters_and_cuts_at_40():
    """repr() escapes an escape sequence (no ESC byte reaches the terminal); a repr of 40
    characters stays whole, one of 41 is cut to 37 and ``...`` (40 in all)."""
    shown = show("\x1b[2J\x07bell")
    assert "\x1b" not in shown and "\x07" not in shown and shown == r"'\x1b[2J\x07bell'"
    exactly = "x" * 38  # with its quotes: 40 characters
    assert show(exactly) == repr(exactly)
    longer = "x" * 39
    assert show(longer) == repr(longer)[:37] + "..." and len(show(longer)) == 40


def test_clip_keeps_the_limit_and_marks_the_cut():
    assert clip("a" * 40) == "a" * 40
    assert clip("a" * 41) == "a" * 37 + "..."
    assert clip("abcdefgh", 5) == "ab..." and clip("abcde", 5) == "abcde"


@pytest.mark.parametrize("value, text", [
    ([1], "a list"), ("odinc", "the text 'odinc'"), (None, "the value null"),
    (False, "the value false"), (3, "the number 3"), (2.5, "the number 2.5"),
])
def test_kind_of(value, text):
    assert kind_of(value) == text


@pytest.mark.parametrize("value, hint", [
    ("0x10", " (write numbers in decimal)"), ("-0x1F", " (write numbers in decimal)"),
    ("0o17", " (write numbers in decimal)"), ("0b101", " (write numbers in decimal)"),
    ("1_000", " (write numbers without '_' separators)"),
    ("1_000.5e3", " (write numbers without '_' separators)"),
    ("1:30", " (write numbers in decimal, not as sexagesimal (h:m:s))"),
    ("-1:02:03.5", " (write numbers in decimal, not as sexagesimal (h:m:s))"),
    # Not numbers in YAML 1.1 either, or numbers already: no hint.
    ("1:60", ""), ("10", ""), ("1e3", ""), ("auto", ""), ("0x", ""), (16, ""), (None, ""),
])
def test_yaml11_hint_names_what_to_write(value, hint):
    assert yaml11_hint(value) == hint
