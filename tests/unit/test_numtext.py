"""odinc.report.numtext, the fast number texts of the CSV and JSON outputs (issue #12),
against their oracles: the per-value formatters that define spec 6.1's text, json_num of
each value, and Python's own nine-digit rounding as an exact Fraction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import AWKWARD

from odinc.report import numtext, tables
from odinc.report.numtext import num


def _nine_digit_hard_cases(rng, n):
    """Values where the nine-digit rounding is hard to decide from floats: exact decimal
    ties m + ½ at the tenth significant digit (and their neighbours one ulp away), powers
    of ten and their neighbours (log10 one off), values that round up to the next power,
    the bounds 10⁻⁴ and 10⁹, tiny, huge and whole numbers, signed zeros."""
    ties = (rng.integers(10**8, 10**9, n) + 0.5) * 10.0 ** rng.integers(-12, 1, n)
    powers = 10.0 ** np.arange(-6, 11)
    return np.concatenate([
        ties, np.nextafter(ties, 0), np.nextafter(ties, np.inf), powers, np.nextafter(powers, 0),
        np.nextafter(powers, np.inf), 10.0 ** rng.uniform(-6, 10, n), np.round(rng.normal(0, 100, n), 3),
        np.arange(n) * 0.1, [0.0, -0.0, 1e-4, 0.00009999999999, 999999999.7, 999999999.4, 1e9,
                             99999999.95, 9.9999999995, 0.99999999951, 2.0 ** -13, 5e-324,
                             1234567890000000.0, 1e300, 1e16, 123456789.0]])


def test_nums_of_arrays_are_num_of_each_value_bit_for_bit():
    """Oracle: ``num`` value by value; m / 10^(8 − e) is the double nearest the decimal,
    as ``float`` of the text is (the same hard cases, both signs; −0 becomes +0)."""
    rng = np.random.default_rng(6)
    hard = _nine_digit_hard_cases(rng, 3000)
    values = np.concatenate([hard, -hard, [math.inf, -math.inf, math.nan]])
    got = numtext.nums(values)
    want = [num(v) for v in values.tolist()]
    assert np.array_equal(np.array(got).view(np.uint64)[:-1], np.array(want).view(np.uint64)[:-1])
    assert math.isnan(got[-1])
    assert numtext.nums(values[:5]) == want[:5]  # below NUMS_ARRAY_MIN: one by one


@pytest.mark.parametrize("row_runs", [0, 4, 10**9])  # always, as shipped, never as runs of rows
@pytest.mark.parametrize("layout", ["mixed", "plateaus"])
def test_the_array_csv_text_is_the_per_value_text_byte_for_byte(monkeypatch, layout, row_runs):
    """Oracle: the per-value formatters (the definition of spec 6.1's text). The values
    crowd the integer path's hard cases: exact ties at the sixth decimal (m + ½)·10⁻⁶ and
    their neighbours one ulp away, ties of the 12-digit rounding, signed zeros, tiny
    values, whole numbers, values just below 10⁵, and flags; with ``plateaus`` each value
    is repeated down its column and two columns share a kind (one table of cells)."""
    from odinc.report.numtext import LIMIT, csv_block

    monkeypatch.setattr(numtext, "ROW_RUNS", row_runs)
    rng = np.random.default_rng(7)
    n = 3000
    ties = (rng.integers(-10**10, 10**10, n) + 0.5) / 1e6
    twelve = (rng.integers(10**11, 10**12, n) + 0.5) * 10.0 ** rng.integers(-16, -7, n)
    values = np.concatenate([
        ties, np.nextafter(ties, np.inf), np.nextafter(ties, -np.inf), twelve, -twelve,
        rng.normal(0, 40, n), 10.0 ** rng.uniform(-320, 4.99, n) * rng.choice([-1, 1], n),
        np.round(rng.normal(0, 100, n), 2), AWKWARD[np.abs(AWKWARD) < LIMIT],
        [0.0, -0.0, 99999.9999996, -99999.9999994, 5e-324]])
    values = values[np.abs(values) < LIMIT]
    cols = [tables._csv_num, tables._csv_time, tables._csv_flag, tables._csv_num]
    kinds = ["num12", "fixed6", "flag", "num12"]
    block = rng.permutation(np.resize(values, 4 * (values.size // 4))).reshape(-1, 4)
    if layout == "plateaus":
        block = np.repeat(block[: block.shape[0] // 8], rng.integers(1, 15, block.shape[0] // 8), axis=0)
        block[:, 3] = block[::-1, 0]
    block[:, 2] = rng.integers(0, 2, block.shape[0]) * rng.choice([1.0, -2.5], block.shape[0])
    expected = "".join(",".join(f(v) for f, v in zip(cols, row)) + "\n" for row in block.tolist())
    assert csv_block(block.T, kinds, cols) == expected
    assert csv_block(np.array([[1.0], [LIMIT]]), ["num12", "num12"], cols[:2]) is None  # Python's
    assert csv_block(np.array([[math.nan]]), ["fixed6"], cols[1:2]) is None
    assert csv_block(np.array([[1.0, -1.0], [math.inf, 0.0]]), ["fixed6", "flag"], cols[1:3]) is None


def test_the_fast_number_texts_are_json_num_and_the_csv_format_exactly():
    rng = np.random.default_rng(12)
    values = np.concatenate([AWKWARD, -AWKWARD, 10.0 ** rng.uniform(-320, 20, 4000) * rng.choice([-1, 1], 4000),
                             [round(v, int(d)) for v, d in zip(rng.normal(0, 50, 2000), rng.integers(0, 10, 2000))],
                             [5e-324, 2.2250738585072014e-308, 999999999.7, 1e16, 0.0001, 0.00009999999999]])
    plain = values.tolist()
    assert numtext.json_nums(plain) == [numtext.json_num(v) for v in plain]
    six = [f"{num(v, 12):.6f}" for v in plain]  # and no sign on a value that rounds to 0
    assert tables._csv_nums(plain) == ["0.000000" if t == "-0.000000" else t for t in six]
    assert "0.000000" in tables._csv_nums([-1e-9, -4e-7]) and "-0.000001" in tables._csv_nums([-6e-7])
    with pytest.raises(ValueError, match="not JSON compliant"):
        numtext.json_nums([math.nan])


def test_the_nine_digit_rounding_is_the_exact_decimal_rounding():
    """Oracle: Python's ``f"{x:.9g}"`` as an exact Fraction. Every value in [10⁻⁴, 10⁹) is
    decided except where y = x · 10^(8 − e) (e the exponent of the exact value) is a
    half-integer, the exact ties and the products that round onto one, or where it
    rounds up to 10⁹: powers of ten and their neighbours (log10 one off) included."""
    from fractions import Fraction

    rng = np.random.default_rng(8)
    values = np.abs(_nine_digit_hard_cases(rng, 2000))
    m, e, ok = numtext._nine_digits(values)
    for x, mi, ei, decided in zip(values.tolist(), m.tolist(), e.tolist(), ok.tolist()):
        if not 1e-4 <= x < 1e9:
            assert not decided, x
            continue
        exponent = len(str(int(Fraction(x) * 10**20))) - 21  # ⌊log10 x⌋, exactly
        y = x * 10.0 ** (8 - exponent)
        assert decided == (y % 1.0 != 0.5 and f"{x:.9g}" != "1e+09"), x
        if decided:
            assert 10**8 <= mi < 10**9 and Fraction(mi) * Fraction(10) ** (ei - 8) == Fraction(f"{x:.9g}"), x


@pytest.mark.parametrize("row_runs", [0, 4, 10**9])  # always, as shipped, never as runs
@pytest.mark.parametrize("layout", ["mixed", "sorted", "plateaus"])
def test_json_text_of_arrays_is_json_num_of_each_value(monkeypatch, layout, row_runs):
    """Oracle: ``json_num`` value by value. The array path builds the text from the
    nine-digit rounding m · 10^(e − 8); the cases crowd its hard places (ties, powers of
    ten, the bounds of fixed notation), in both signs; sorted values take the no-sort
    path, plateaus (few distinct values, repeated) the joined strings, and every
    layout crosses JSON_ARRAY_MIN."""
    monkeypatch.setattr(numtext, "ROW_RUNS", row_runs)
    rng = np.random.default_rng(5)
    hard = _nine_digit_hard_cases(rng, 3000)
    values = np.concatenate([hard, -hard])
    if layout == "sorted":
        values = np.unique(values)
    elif layout == "plateaus":
        values = np.repeat(rng.choice(values, 2000), rng.integers(1, 30, 2000))
    else:
        values = rng.permutation(values)
    expected = [numtext.json_num(v) for v in values.tolist()]
    assert numtext.json_text(values) == ", ".join(expected)
    for size in (1, 7, numtext.JSON_ARRAY_MIN - 1, numtext.JSON_ARRAY_MIN):
        assert numtext.json_text(values[:size]) == ", ".join(expected[:size])
    assert numtext.json_text(np.array([])) == ""
    with pytest.raises(ValueError, match="not JSON compliant"):
        numtext.json_text(np.concatenate([values, [math.nan]]))
