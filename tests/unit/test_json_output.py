"""odinc/report/json_output.py: JSON text as ``json.dumps(indent=2)`` lays it out but with
arrays of scalars on one line, numbers formatted once per distinct value, the sample
arrays and rows streamed in blocks."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import AWKWARD
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.api import compile_mission, load_mission
from odinc.report import json_output as files
from odinc.report.atomic import write_atomically
from odinc.report.json_output import (
    JsonNumbers,
    JsonRows,
    formatted,
    formatted_all,
    json_writer,
    to_json,
    write_json,
)
from odinc.report.numtext import num
from odinc.report.plan_views import plan_json

ROOT = Path(__file__).resolve().parents[2]
EX1 = ROOT / "missions" / "paper" / "example1-surge.yaml"


def test_formatted_calls_the_format_once_per_distinct_bit_pattern():
    calls = []

    def fmt(v):
        calls.append(v)
        return f"{v:.6f}"

    out = formatted(np.array([[-0.0, 0.0, 1.5], [1.5, -0.0, 2.0]]), fmt)
    assert out.tolist() == [["-0.000000", "0.000000", "1.500000"], ["1.500000", "-0.000000", "2.000000"]]
    assert len(calls) == 4


@pytest.mark.parametrize("block", [1, 5, 1 << 18])
def test_json_numbers_stream_as_json_dumps_of_the_rounded_values(monkeypatch, block):
    monkeypatch.setattr(files, "BLOCK_VALUES", block)
    values = np.concatenate([AWKWARD, -AWKWARD])
    text = "".join(JsonNumbers(values).chunks())
    assert text == json.dumps([num(v) for v in values])
    flags = np.array([True, False, False, True, True])
    assert "".join(JsonNumbers(flags).chunks()) == json.dumps(flags.tolist())
    with pytest.raises(ValueError, match="not JSON compliant"):
        "".join(JsonNumbers(np.array([1.0, math.inf])).chunks())


def test_plan_json_is_the_old_data_and_differs_only_in_the_documented_whitespace(tmp_path):
    """json.loads of the streamed file is exactly the old plan.json's data (to_json, indent
    2); the text is that of write_json: every array of numbers or booleans on one line."""
    loaded = load_mission(EX1)
    compiled = compile_mission(loaded.mission)
    data = plan_json(compiled, "example1-surge", loaded.sha256)
    buf = io.StringIO()
    write_json(buf, data)
    old_text = to_json(data)  # the old writer, arrays expanded to lists
    assert json.loads(buf.getvalue()) == json.loads(old_text)
    # The same rule written from plain lists gives the same bytes: only whitespace differs.
    again = io.StringIO()
    write_json(again, json.loads(old_text))
    assert again.getvalue() == buf.getvalue()
    assert "".join(buf.getvalue().split()) == "".join(old_text.split())
    samples = data["thrusters"]["samples"]
    assert f'"t_s": {json.dumps([num(t) for t in compiled.thrusts.t_s])}' in buf.getvalue()
    assert isinstance(samples["t_s"], JsonNumbers)
    # The atomic writer streams a callable into the file it renames into place.
    path = tmp_path / "p.json"
    write_atomically({path: lambda fh: write_json(fh, data)})
    assert path.read_text() == buf.getvalue()


def _laid_out(value, depth: int = 0) -> str:
    """The oracle, written out from write_json's docstring: ``json.dumps(indent=2)``'s
    layout, except that a list holding no string, list or mapping is one line with ", "
    between its items."""
    pad, end = "\n" + "  " * (depth + 1), "\n" + "  " * depth
    if isinstance(value, dict):
        if not value:
            return "{}"
        return "{" + ",".join(pad + json.dumps(k) + ": " + _laid_out(v, depth + 1) for k, v in value.items()) + end + "}"
    if isinstance(value, list):
        if not any(isinstance(v, (dict, list, str)) for v in value):
            return "[" + ", ".join(json.dumps(v) for v in value) + "]"
        return "[" + ",".join(pad + _laid_out(v, depth + 1) for v in value) + end + "]"
    return json.dumps(value)


def _written(data) -> str:
    buf = io.StringIO()
    write_json(buf, data)
    return buf.getvalue()


SCALARS = (st.none() | st.booleans() | st.integers(-10**20, 10**20)
           | st.floats(allow_nan=False, allow_infinity=False) | st.text(alphabet='ab"\\:,[]{} \n\u00e9', max_size=6))
JSON = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(st.text(alphabet='k"\\:,[]{} ', max_size=4), inner, max_size=4),
                    max_leaves=20)


@settings(max_examples=60, deadline=None)
@given(JSON)
def test_write_json_lays_plain_data_out_as_documented(data):
    """Strings full of the characters the layout works on (quotes, backslashes, brackets,
    commas, colons, spaces) change nothing: the text is the oracle's, and it parses back
    to the data."""
    text = _written(data)
    assert text == _laid_out(data) + "\n"
    assert json.loads(text) == data
    assert to_json(data) == json.dumps(data, indent=2) + "\n"


def test_streamed_arrays_and_rows_stand_where_their_lists_would(monkeypatch):
    """A JsonNumbers is its numbers (rounded by num) on one line; a JsonRows is its rows
    laid out at its own depth, in blocks of BLOCK_ROWS (here 2, so that three rows make
    two blocks) without any block's seam showing; to_json writes both as plain lists."""
    monkeypatch.setattr(files, "BLOCK_ROWS", 2)

    def rows(start, stop):
        return [{"k": i, "v": [i, 0.5], "name": f"r{i}"} for i in range(start, stop)]

    values = np.array([1.25, -0.0, 1 / 3, 2.0])
    data = {"a": {"numbers": JsonNumbers(values), "rows": JsonRows(3, rows), "none": JsonRows(0, rows)},
            "flags": [JsonNumbers(np.array([True, False]))]}
    plain = {"a": {"numbers": [num(v) for v in values], "rows": rows(0, 3), "none": []},
             "flags": [[True, False]]}
    assert _written(data) == _laid_out(plain) + "\n"
    assert json.loads(to_json(data)) == plain


def test_nan_and_infinity_are_never_written():
    for data in ({"x": math.nan}, [math.inf], {"x": JsonNumbers(np.array([math.nan]))}):
        with pytest.raises(ValueError):
            _written(data)
    with pytest.raises(ValueError):
        to_json({"x": -math.inf})
    with pytest.raises(TypeError, match="Object of type ndarray is not JSON serializable"):
        to_json({"x": np.zeros(2)})


def test_formatted_all_keeps_the_shape_and_gets_each_distinct_value_once():
    calls = []

    def fmt_all(values):
        calls.append(list(values))
        return [f"<{v:g}>" for v in values]

    out = formatted_all(np.array([[3.0, 1.0], [3.0, 3.0], [1.0, 2.0]]), fmt_all)
    assert out.shape == (3, 2) and out.tolist() == [["<3>", "<1>"], ["<3>", "<3>"], ["<1>", "<2>"]]
    assert len(calls) == 1 and sorted(calls[0]) == [1.0, 2.0, 3.0]
    assert formatted_all(np.empty((0, 4)), fmt_all).shape == (0, 4) and len(calls) == 1


def test_json_numbers_as_lists_and_the_writer_of_a_file():
    assert JsonNumbers(np.array([0.1 + 0.2, -0.0])).to_list() == [num(0.1 + 0.2), 0.0]
    assert JsonNumbers(np.array([True, False])).to_list() == [True, False]
    buf = io.StringIO()
    json_writer({"a": [1, 2]})(buf)
    assert buf.getvalue() == '{\n  "a": [1, 2]\n}\n'
