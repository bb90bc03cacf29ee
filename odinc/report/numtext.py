"""CSV text of many numbers at once, byte-identical to Python's per-value formatting.

The thrusters file of a long or many-leg mission holds millions of numbers, each written
with six decimals (``f"{x:.6f}"``, after rounding to 12 significant digits for the
thrusts and voltages, spec 6.1). Formatting them one by one in Python costs about a
microsecond each; :func:`csv_block` builds the whole block's text with integer arithmetic
on arrays instead, and hands the few values it cannot decide exactly back to the Python
formatter, so the text is the same, byte for byte (issue #12).

Why the integer path is exact: for |x| < 10⁵ the six-decimal text is the integer
r = round(|x| · 10⁶) written with a decimal point six digits from its end. The product
y = |x| · 10⁶ carries a rounding error of at most half a unit in its last place, and the
12-significant-digit rounding first moves x by at most ½ · 10^(e − 11) (e = ⌊log₁₀|x|⌋),
that is ½ · 10^(e − 5) in units of y. Both only matter when y lies that close to a
half-integer, where rounding changes direction; every value within
:func:`_margin` of one goes to the Python formatter, which rounds the exact binary value
as ``format`` does. Non-finite values and |x| ≥ 10⁵ (never a thrust, a voltage or a
time of a mission of at most one day) make the block fall back whole.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

#: Column kinds of :func:`csv_block`: ``num12`` is ``f"{num(x, 12):.6f}"`` (±0 → 0),
#: ``fixed6`` is ``f"{x:.6f}"`` and ``flag`` is ``"1"`` for a non-zero value, else ``"0"``.
KINDS = ("num12", "fixed6", "flag")

#: The largest magnitude the integer path writes (its integer part has at most 5 digits).
LIMIT = 1e5

_INT_DIGITS = 6  # room for the integer part (5 digits, and 6 after rounding up to 10⁵)
_WIDTH = 1 + _INT_DIGITS + 1 + 6 + 1  # sign, integer, point, six decimals, separator


def _margin(a: np.ndarray, y: np.ndarray, round12: np.ndarray) -> np.ndarray:
    """How close (in units of 10⁻⁶) to a half-integer ``y = a · 10⁶`` may lie before its
    six-decimal rounding is left to Python: four units in y's last place, plus, where
    ``round12`` (the 12-significant-digit rounding first), 10^(e − 5) (twice that
    rounding's reach)."""
    with np.errstate(divide="ignore"):
        e = np.floor(np.log10(a, where=a > 0.0, out=np.full(a.shape, -400.0)))
    return 4.0 * np.spacing(y) + np.where(round12, 10.0 ** (e - 5.0), 0.0)


def csv_block(values: np.ndarray, kinds: Sequence[str],
              slow: Sequence[Callable[[float], str]]) -> str | None:
    """The CSV lines of ``values``, one row per line, columns by ``kinds``.

    Parameters
    ----------
    values : (K, C)
        Row-major block.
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
    v = np.ascontiguousarray(values, dtype=np.float64)
    k_rows, cols = v.shape
    if k_rows == 0:
        return ""
    flag = np.array([kind == "flag" for kind in kinds])
    round12 = np.array([kind == "num12" for kind in kinds])
    a = np.abs(v)
    if not np.all(np.isfinite(v)) or np.any(a[:, ~flag] >= LIMIT):
        return None
    y = a * 1e6
    r = np.rint(y).astype(np.int64)
    r[:, flag] = (v[:, flag] != 0.0) * 1_000_000  # a flag is the integer 1 or 0
    # Undecided: within _margin of a half-integer (no margin exceeds 0.11 below LIMIT).
    distance = np.abs(y - np.floor(y) - 0.5)
    near = np.flatnonzero((distance <= 0.11) & ~flag)
    undecided = near[distance.flat[near] <= _margin(a.flat[near], y.flat[near], round12[near % cols])]
    # The sign: num() writes −0 as 0 (num12); f"{x:.6f}" keeps it (fixed6); a flag has none.
    negative = np.where(round12, v < 0.0, np.signbit(v)) & ~flag
    r = r.ravel()
    n = r.size
    # One row per character place (contiguous rows), transposed at the end: the sign
    # place 0, six integer digits at 1–6, the point at 7, six decimals at 8–13 and the
    # separator at 14; a zero byte is no character.
    chars = np.zeros((_WIDTH, n), dtype=np.uint8)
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
    where = np.flatnonzero(negative.ravel())
    chars[_INT_DIGITS - 1 - digits[where], where] = ord("-")  # just before the first digit
    chars[-1] = ord(",")
    chars[-1, cols - 1::cols] = ord("\n")
    if flag.any():  # a flag is its units digit alone
        chars[7:_WIDTH - 1, np.flatnonzero(np.tile(flag, k_rows))] = 0
    for i in undecided.tolist():
        text = slow[i % cols](float(v.flat[i])).encode("ascii")
        chars[:-1, i] = 0
        chars[_WIDTH - 1 - len(text):_WIDTH - 1, i] = np.frombuffer(text, dtype=np.uint8)
    flat = np.ascontiguousarray(chars.T).reshape(-1)
    return flat[flat != 0].tobytes().decode("ascii")

