"""CSV and JSON text of many numbers at once, byte-identical to Python's per-value formatting.

The thrusters file of a long or many-leg mission holds millions of numbers, each written
with six decimals (``f"{x:.6f}"``, after rounding to 12 significant digits for the
thrusts and voltages, spec 6.1). Formatting them one by one in Python costs about a
microsecond each; :func:`csv_block` builds the whole block's text with integer arithmetic
on arrays instead, and hands the few values it cannot decide exactly back to the Python
formatter, so the text is the same, byte for byte (issue #12). :func:`json_texts` and
:func:`nums9` do the same for plan.json's numbers (``repr(float(f"{x:.9g}"))``, spec 6.1).

Why the integer path is exact: for |x| < 10⁵ the six-decimal text is the integer
r = round(|x| · 10⁶) written with a decimal point six digits from its end. The product
y = |x| · 10⁶ carries a rounding error of at most half a unit in its last place, and the
12-significant-digit rounding first moves x by at most ½ · 10^(e − 11) (e = ⌊log₁₀|x|⌋),
that is ½ · 10^(e − 5) in units of y. Both only matter when y lies that close to a
half-integer, where rounding changes direction; every value within
:func:`_margin` of one goes to the Python formatter, which rounds the exact binary value
as ``format`` does. Non-finite values and |x| ≥ 10⁵ (never a thrust, a voltage or a
time of a mission of at most one day) make the block fall back whole.

The nine-digit rounding (:func:`_nine_digits`) is the same argument with y = |x| · 10^(8 − e),
an exact power of ten for 10⁻⁴ ≤ |x| < 10⁹; outside that range (and at ±0, NaN, ±Inf)
the value goes to Python one by one.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np

#: Column kinds of :func:`csv_block`: ``num12`` is ``f"{num(x, 12):.6f}"`` with no sign
#: on a value that rounds to zero (tables._csv_num),
#: ``fixed6`` is ``f"{x:.6f}"`` and ``flag`` is ``"1"`` for a non-zero value, else ``"0"``.
KINDS = ("num12", "fixed6", "flag")

#: The largest magnitude the integer path writes (its integer part has at most 5 digits).
LIMIT = 1e5

_INT_DIGITS = 6  # room for the integer part (5 digits, and 6 after rounding up to 10⁵)
_CELL = 16  # bytes a value: sign, six integer digits, point, six decimals, separator, spare


def _margin(a: np.ndarray, y: np.ndarray, round12: bool) -> np.ndarray:
    """How close (in units of 10⁻⁶) to a half-integer ``y = a · 10⁶`` may lie before its
    six-decimal rounding is left to Python: four units in y's last place, plus, with
    ``round12`` (the 12-significant-digit rounding first), 10^(e − 5) (twice that
    rounding's reach)."""
    margin = 4.0 * np.spacing(y)
    if round12:
        with np.errstate(divide="ignore"):
            e = np.floor(np.log10(a, where=a > 0.0, out=np.full(a.shape, -400.0)))
        margin += 10.0 ** (e - 5.0)
    return margin


def _cells(v: np.ndarray, kind: str, slow: Callable[[float], str]) -> np.ndarray:
    """The CSV texts of ``v`` (N,), finite and below :data:`LIMIT` in magnitude, all of one
    kind: (N, :data:`_CELL`) uint8, a zero byte no character, the separator's place (the
    last) left zero.

    The text is the integer r = round(|x| · 10⁶) with a point six digits from its end,
    the leading zeros of its integer part dropped and the sign before it (module
    docstring); a value within :func:`_margin` of a tie is ``slow``'s text.
    """
    n = v.size
    cells = np.zeros((n, _CELL), dtype=np.uint8)
    if kind == "flag":  # the integer 1 or 0, a units digit alone
        cells[:, _INT_DIGITS] = np.where(v != 0.0, ord("1"), ord("0"))
        return cells
    a = np.abs(v)
    y = a * 1e6
    r = np.rint(y).astype(np.int64)
    # Undecided: within _margin of a half-integer (no margin exceeds 0.11 below LIMIT).
    distance = np.abs(y - np.floor(y) - 0.5)
    near = np.flatnonzero(distance <= 0.11)
    undecided = near[distance[near] <= _margin(a[near], y[near], kind == "num12")]
    # The sign: num12 writes no sign on a value that rounds to zero (−1e-9 as 0.000000, not
    # −0.000000: two attacks found them in reference.csv); f"{x:.6f}" keeps it (fixed6).
    negative = (v < 0.0) & (r > 0) if kind == "num12" else np.signbit(v)
    # One row per character place (contiguous rows), transposed at the end: the sign's
    # room at 0, six integer digits at 1–6, the point at 7 and six decimals at 8–13.
    chars = np.zeros((_CELL, n), dtype=np.uint8)
    digits = np.zeros(n, dtype=np.int64)  # integer digits before the units digit
    # The six integer and six decimal digits, each half (< 10⁶) in int32, last digit first.
    high = (r // 1_000_000).astype(np.int32)
    for half, first in ((high, 1), ((r - high.astype(np.int64) * 1_000_000).astype(np.int32), 8)):
        for j in range(5, -1, -1):
            rest = half // np.int32(10)
            np.add(half - rest * np.int32(10), 48, out=chars[first + j], casting="unsafe")
            half = rest
    for j in range(5):  # a leading zero of the integer part is no character
        place = 10 ** (11 - j)
        chars[1 + j][r < place] = 0
        digits += r >= place
    chars[7] = ord(".")
    where = np.flatnonzero(negative)
    chars[_INT_DIGITS - 1 - digits[where], where] = ord("-")  # just before the first digit
    cells[:] = chars.T
    for i in undecided.tolist():
        text = slow(float(v[i])).encode("ascii")  # at most 14 characters (-100000.000000)
        cells[i] = 0
        cells[i, :len(text)] = np.frombuffer(text, dtype=np.uint8)
    return cells


#: :func:`csv_block` writes the rows as runs when their columns after the first change at
#: fewer than one row in this many (a schedule's plateaus: only the time changes).
ROW_RUNS = 4


def csv_block(columns: np.ndarray, kinds: Sequence[str],
              slow: Sequence[Callable[[float], str]]) -> str | None:
    """The CSV lines of a block of ``columns``, one row per line, columns by ``kinds``.

    Each distinct value of each column kind (:func:`distinct`, along the columns: a
    schedule's thrusts repeat on its plateaus) is formatted once by :func:`_cells`, and
    the cells are gathered into the rows. Where the columns after the first repeat from
    row to row (fewer than one change in :data:`ROW_RUNS` rows), the text after the first
    column is made once per run of equal rows and repeated.

    Parameters
    ----------
    columns : (C, K)
        Column-major block: ``columns[c]`` is column c of the K rows.
    kinds : length C
        One of :data:`KINDS` per column.
    slow : length C
        The Python formatter of each column (the definition of its text), used for the
        values the integer path leaves undecided.

    Returns
    -------
    str or None
        ``K`` lines, each ending with ``\\n``; None when some value is non-finite or
        |x| ≥ :data:`LIMIT` in a number column (the caller formats that block in Python).
    """
    v = np.ascontiguousarray(columns, dtype=np.float64)
    cols, k_rows = v.shape
    if k_rows == 0:
        return ""
    peak = np.abs(v).max(axis=1)  # NaN where a column has one
    flag = np.array([kind == "flag" for kind in kinds])
    if not (np.all(peak[~flag] < LIMIT) and np.all(np.isfinite(peak[flag]))):
        return None
    if cols > 1:
        rest = v[1:].view(np.uint64)  # bit patterns: −0 and 0 may differ in text
        starts = np.flatnonzero(np.concatenate([[True], np.any(rest[:, 1:] != rest[:, :-1], axis=0)]))
        if ROW_RUNS * starts.size < k_rows:
            heads = _text(_cell_rows(v[:1], kinds[:1], slow[:1])).split("\n")
            tails = _text(_cell_rows(v[1:, starts], kinds[1:], slow[1:])).split("\n")
            repeated = np.array(["," + t + "\n" for t in tails[:-1]], dtype=object)
            # Each run's length: the next run's start (or K) minus its own start.
            ends = np.empty(starts.size, dtype=np.intp)
            ends[:-1] = starts[1:]
            ends[-1] = k_rows
            repeated = repeated.repeat(ends - starts).tolist()
            return "".join(itertools.chain.from_iterable(zip(heads[:-1], repeated)))
    return _text(_cell_rows(v, kinds, slow))


def _text(cells: np.ndarray) -> str:
    """The characters of ``cells`` (any shape and dtype, as bytes), the zero bytes dropped."""
    return cells.tobytes().translate(None, b"\0").decode("ascii")


def _cell_rows(v: np.ndarray, kinds: Sequence[str], slow: Sequence[Callable[[float], str]]) -> np.ndarray:
    """The cells of the columns ``v`` (C, K), finite and in range: (K, C, :data:`_CELL`)
    uint8, each cell's last byte its separator (``,``, ``\\n`` after the last column)."""
    cols, k_rows = v.shape
    # The columns of one kind and formatter share a table of cells; index[c, k] is row k
    # of column c's cell in the tables stacked.
    groups: dict[tuple[str, Callable[[float], str]], list[int]] = {}
    for c, key in enumerate(zip(kinds, slow)):
        groups.setdefault(key, []).append(c)
    tables = []
    index = np.empty((cols, k_rows), dtype=np.int64)
    offset = 0
    for (kind, fmt), members in groups.items():
        d, inverse, counts = distinct(v[members])
        tables.append(_cells(d, kind, fmt))
        index[members] = np.repeat(inverse, counts).reshape(len(members), k_rows) + offset
        offset += d.size
    cells = np.concatenate(tables)[index.T]  # (K, C, _CELL)
    cells[:, :, -1] = ord(",")
    cells[:, -1, -1] = ord("\n")
    return cells


# --- JSON numbers (plan.json) ----------------------------------------------------------

def over(value: float, limit: float, digits: int = 4) -> tuple[str, str]:
    """``value`` and ``limit`` as a message that says the one exceeds the other prints them:
    the limit as given (the shortest text that reads back as it), the value with at least
    ``digits`` significant digits and as many more as it takes to print above the limit
    (``0.2097`` was said to exceed ``0.2097``).

    >>> over(0.20974201, 0.2097)
    ('0.20974', '0.2097')
    >>> over(3.25, 1.0)
    ('3.25', '1')
    >>> over(0.1 + 0.2, 0.3)  # 0.30000000000000004
    ('0.30000000000000004', '0.3')
    """
    given = f"{limit:g}" if float(f"{limit:g}") == limit else repr(float(limit))
    for n in range(digits, 18):
        text = f"{value:.{n}g}"
        if float(text) > limit:
            return text, given
    return repr(float(value)), given


def num(x: float, digits: int = 9) -> float:
    """A float for JSON: rounded to ``digits`` significant digits, −0 as 0."""
    x = float(x)
    if x == 0.0 or not math.isfinite(x):
        return 0.0 if x == 0.0 else x
    return float(f"{x:.{digits}g}")


def json_num(x: float, digits: int = 9) -> str:
    """The JSON text of :func:`num` (``x``), as ``json.dumps`` writes it; NaN/Inf refused."""
    v = num(x, digits)
    if not math.isfinite(v):
        raise ValueError(f"Out of range float values are not JSON compliant: {v!r}")
    return repr(v)


def json_nums(values: list[float]) -> list[str]:
    """:func:`json_num` of each value, the same text, without its per-value calls.

    ``repr(float(f"{x:.9g}"))`` has the digits of ``f"{x:.9g}"`` (a decimal of at most 9
    significant digits is the shortest that round-trips its nearest double) and differs
    only in notation: ``repr`` adds ``.0`` to a whole number and keeps fixed notation up
    to 1e16; so the text is taken as it is except there (and for subnormals, zeros and
    non-finite values, which go through :func:`json_num`).
    """
    out = []
    for x in values:
        s = f"{x:.9g}"
        if "e" in s or s[-1] in "fn" or x == 0.0:  # exponent, inf/nan, ±0
            out.append(s if "e-" in s and 1e-300 < abs(x) else json_num(x))
        elif "." in s:
            out.append(s)
        else:
            out.append(s + ".0")
    return out


def distinct(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct values (bit patterns: −0 and 0 stay apart) of the runs of equal values.

    A schedule's samples repeat in runs (its plateaus): the distinct values are found
    among the first of each run, a fraction of the samples to sort, and increasing values
    (times) need no sort at all.

    Parameters
    ----------
    values : (N,) or any shape (flattened, C order), N ≥ 1

    Returns
    -------
    d : (D,) float64
    inverse : (R,) int
        The distinct value of each run: ``d[np.repeat(inverse, counts)]`` is ``values``,
        flattened, bit for bit.
    counts : (R,) int
        The length of each run.
    """
    x = np.ascontiguousarray(values, dtype=np.float64).ravel()
    bits = x.view(np.uint64)
    first = np.flatnonzero(np.concatenate([[True], bits[1:] != bits[:-1]]))
    d = x[first]
    if np.all(d[1:] > d[:-1]):  # increasing: distinct already
        inverse = np.arange(d.size)
    else:
        unique, inverse = np.unique(bits[first], return_inverse=True)
        d = unique.view(np.float64)
        inverse = inverse.ravel()
    return d, inverse, np.diff(np.append(first, x.size))


#: Exact powers of ten, 10⁰ … 10¹², as floats and as integers (the nine-digit rounding).
_POW10 = 10.0 ** np.arange(13)
_POW10_INT = 10 ** np.arange(13, dtype=np.int64)

#: The magnitudes :func:`_nine_digits` decides: JSON's fixed notation (``repr`` writes
#: 10⁻⁴ ≤ |v| < 10¹⁶ without an exponent) with the point among or right after the digits.
NINE_LOW, NINE_HIGH = 1e-4, 1e9

#: :func:`nums` rounds this many values or more on arrays, fewer one by one (numpy's
#: per-call cost exceeds Python's per-value cost below it).
NUMS_ARRAY_MIN = 64

#: :func:`json_text` formats this many distinct values or more on arrays, fewer one by one.
JSON_ARRAY_MIN = 512


def _nine_digits(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rounding of ``f"{a:.9g}"``, on arrays: (m, e, ok), all (N,).

    Where ``ok``, the nine-significant-digit rounding of ``a`` is m · 10^(e − 8), with
    10⁸ ≤ m < 10⁹ (int64) and −4 ≤ e ≤ 8 (int64), exactly as Python rounds the exact
    binary value (half to even). y = a · 10^(8 − e) is one multiplication by an exact
    power of ten, correctly rounded; a half-integer h of that range is a double, and
    rounding to nearest is monotonic, so y lies on the same side of h as the exact product
    or is h itself. Rounding y to an integer therefore agrees with rounding the exact
    product wherever y is not a half-integer. ``ok`` is False where it is, where ``a`` is
    outside [:data:`NINE_LOW`, :data:`NINE_HIGH`) or not finite, and where it rounds to
    10⁹; m and e are meaningless where ``ok`` is False.

    Parameters
    ----------
    a : (N,)
        Non-negative float64.
    """
    ok = (a >= NINE_LOW) & (a < NINE_HIGH)  # False for NaN
    w = np.where(ok, a, 1.0)
    e = np.clip(np.floor(np.log10(w)), -4, 8).astype(np.int64)
    y = w * _POW10[8 - e]
    # log10 may be one off next to a power of ten: y then lies outside [10⁸, 10⁹).
    off = np.flatnonzero((y < 1e8) | (y >= 1e9))
    if off.size:
        e[off] += np.where(y[off] < 1e8, -1, 1)
        ok[off] &= (e[off] >= -4) & (e[off] <= 8)
        e[off] = np.clip(e[off], -4, 8)
        y[off] = w[off] * _POW10[8 - e[off]]
        ok[off] &= (y[off] >= 1e8) & (y[off] < 1e9)
    r = np.rint(y)
    ok &= np.abs(y - r) != 0.5
    m = r.astype(np.int64)
    up = m == 10 ** 9  # rounded up to the next power of ten
    m[up] = 10 ** 8
    e = e + up
    ok &= e <= 8
    return m, np.minimum(e, 8), ok


def nums(values) -> list[float]:
    """:func:`num` of each value (any shape, flattened in C order), as a list.

    From :data:`NUMS_ARRAY_MIN` values on, on arrays where :func:`_nine_digits` decides:
    the float is m / 10^(8 − e), both exact, so IEEE division gives the double nearest the
    decimal, which is what ``float`` of the text gives; every other value by :func:`num`.
    """
    x = np.ascontiguousarray(values, dtype=np.float64).ravel()
    if x.size < NUMS_ARRAY_MIN:  # a pose, a twist: numpy's per-call cost would dominate
        return [num(v) for v in x.tolist()]
    m, e, ok = _nine_digits(np.abs(x))
    out = np.copysign(m / _POW10[8 - e], x).tolist()
    for i in np.flatnonzero(~ok).tolist():
        out[i] = num(float(x[i]))
    return out


@functools.cache
def _groups() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Four-digit groups as four ASCII bytes each, viewed as one uint32 (memory order):
    ``full[k]`` with its leading zeros (``0042``), ``lead[k]`` without them (zero bytes,
    no character; ``lead[0]`` is a lone units ``0``), ``trail[k]`` without its trailing
    zeros (``trail[0]`` a lone ``0`` first). Built when first needed (10⁴ entries each)."""
    k = np.arange(10_000)
    chars = (np.stack([k // 1000, k // 100 % 10, k // 10 % 10, k % 10], axis=1) + 48).astype(np.uint8)
    lead = chars.copy()
    trail = chars.copy()
    for j in range(3):
        lead[k < 10 ** (3 - j), j] = 0  # a zero before the first digit (the units digit stays)
        trail[k % 10 ** (3 - j) == 0, j + 1] = 0  # a zero after the last (the first stays)
    full, lead, trail = (np.ascontiguousarray(t).view(np.uint32).ravel() for t in (chars, lead, trail))
    return full, lead, trail


def _word(text: bytes) -> np.uint32:
    return np.frombuffer(text, dtype=np.uint32)[0]


def _json_words(d: np.ndarray) -> np.ndarray:
    """The JSON texts of ``d`` (D,), each with ``", "`` after it: (D, 8) uint32 words,
    32 bytes a value, a zero byte no character.

    ``repr`` of a rounded value has its nine digits without the trailing zeros (a decimal
    of at most nine significant digits is the shortest that round-trips its nearest
    double), in fixed notation for 10⁻⁴ ≤ |x| < 10¹⁶, and at least one decimal (``2.0``).
    Where :func:`_nine_digits` decides, the text is put together from four-digit groups
    (:func:`_groups`): the integer part m // 10^(8 − e) in three words, its leading zeros
    dropped and the sign before it, the point, twelve decimals in three, their trailing
    zeros dropped, and the separator. Every other value (±0, |x| outside [10⁻⁴, 10⁹),
    NaN, ±Inf, ties of y) is :func:`json_num`'s text, which also raises for what JSON refuses.
    """
    full, lead, trail = _groups()
    m, e, ok = _nine_digits(np.abs(d))
    whole, rest = np.divmod(m, _POW10_INT[8 - e])  # for e < 0 the whole part is 0
    whole = whole.astype(np.int32)  # < 10⁹
    decimals = rest * _POW10_INT[4 + e]  # twelve places, < 10¹²
    words = np.zeros((d.size, 8), dtype=np.uint32)
    g0, g2 = np.divmod(whole, np.int32(10 ** 4))
    g0, g1 = np.divmod(g0, np.int32(10 ** 4))
    words[:, 0] = np.where(g0 > 0, lead[g0], 0) | np.where(d < 0.0, _word(b"-\0\0\0"), 0)
    words[:, 1] = np.where(g0 > 0, full[g1], np.where(g1 > 0, lead[g1], 0))
    words[:, 2] = np.where(whole >= 10 ** 4, full[g2], lead[g2])
    words[:, 3] = _word(b".\0\0\0")
    f0, f1 = np.divmod(decimals, 10 ** 8)
    f1, f2 = np.divmod(f1.astype(np.int32), np.int32(10 ** 4))
    words[:, 4] = np.where((f1 | f2) != 0, full[f0], trail[f0])
    words[:, 5] = np.where(f2 != 0, full[f1], np.where(f1 != 0, trail[f1], 0))
    words[:, 6] = np.where(f2 != 0, trail[f2], 0)
    words[:, 7] = _word(b", \0\0")
    raw = words.view(np.uint8)  # (D, 32)
    for i in np.flatnonzero(~ok).tolist():
        text = json_num(float(d[i])).encode("ascii")  # at most 19 characters (-1234567890000000.0)
        raw[i, :28] = 0
        raw[i, :len(text)] = np.frombuffer(text, dtype=np.uint8)
    return words


def json_text(values: np.ndarray) -> str:
    """``", ".join(json_num(x) for x in values)``, the same text, from arrays.

    Each distinct value (:func:`distinct`) is formatted once: one by one
    (:func:`json_nums`) when there are fewer than :data:`JSON_ARRAY_MIN`, else on arrays
    (:func:`_json_words`). A few distinct values (plateaus) are then repeated as strings,
    a run of equal values at once when the runs are long, and joined; many (times) are
    gathered as bytes from their words.

    Parameters
    ----------
    values : (N,)
    """
    x = np.ascontiguousarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        return ""
    d, inverse, counts = distinct(x)
    if d.size < JSON_ARRAY_MIN or 4 * d.size < x.size:  # few: their texts repeated, joined
        texts = np.array(json_nums(d.tolist()) if d.size < JSON_ARRAY_MIN else _json_strings(d),
                         dtype=object)
        if ROW_RUNS * counts.size < x.size:  # long runs: each run's text at once
            runs = (texts + ", ")[inverse].tolist()
            return "".join([t * c for t, c in zip(runs, counts.tolist())])[:-2]
        return ", ".join(texts[np.repeat(inverse, counts)].tolist())
    words = _json_words(d)[np.repeat(inverse, counts)]
    words[-1, 7] = 0  # no separator after the last
    return _text(words)


def _json_strings(d: np.ndarray) -> list[str]:
    """:func:`json_num` of each of ``d`` (D,), from :func:`_json_words`."""
    words = _json_words(d)
    words[:, 7] = _word(b",\0\0\0")
    return _text(words).split(",")[:-1]
