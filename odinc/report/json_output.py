"""JSON output (spec Section 6): numbers formatted in blocks, the sample arrays and rows
streamed into the file, JSON text indented as ``json.dumps`` would. The CSV and text tables
are in :mod:`odinc.report.tables`, the writing in :mod:`odinc.report.atomic`.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from typing import TextIO

import numpy as np

from odinc._record import Record, record
from odinc.report.numtext import distinct, json_text, num

#: Values formatted and written per block by the streaming writers (bounds their memory).
BLOCK_VALUES = 1 << 16


def formatted_all(values: np.ndarray, fmt_all: Callable[[list[float]], list[str]]) -> np.ndarray:
    """Like :func:`formatted`, with a function that formats a list of distinct values."""
    a = np.asarray(values, dtype=np.float64)
    if a.size == 0:
        return np.empty(a.shape, dtype=object)
    d, inverse, counts = distinct(a)
    texts = np.array(fmt_all(d.tolist()) + [""], dtype=object)[:-1]
    return texts[np.repeat(inverse, counts)].reshape(a.shape)


def formatted(values: np.ndarray, fmt: Callable[[float], str]) -> np.ndarray:
    """``fmt`` of every value, the shape of ``values``, dtype object.

    ``fmt`` is called once per distinct value (``np.unique`` of the bit patterns, so −0
    and 0 stay apart and the text is exactly ``fmt``'s): a schedule's thrusts are constant
    on its plateaus, so a long leg has few distinct values.
    """
    return formatted_all(values, lambda distinct: [fmt(v) for v in distinct])


@record
class JsonNumbers(Record):
    """A 1-D array that plan.json writes as one compact line of JSON numbers
    (``[1.5, 2.0, ...]``), in blocks, without a Python list of it ever being built.

    Attributes
    ----------
    values : (K,)
        Floats (each written as :func:`odinc.report.numtext.json_num`) or booleans (``true``/``false``).
    """

    values: np.ndarray

    def to_list(self) -> list:
        """The plain list ``json.dumps`` would be given (for :func:`to_json`)."""
        if self.values.dtype == bool:
            return self.values.tolist()
        return [num(x) for x in self.values.tolist()]

    def chunks(self) -> Iterator[str]:
        """The JSON text, ``[`` ... ``]``, in pieces of at most :data:`BLOCK_VALUES` values."""
        a = np.asarray(self.values)
        yield "["
        for start in range(0, a.size, BLOCK_VALUES):
            block = a[start:start + BLOCK_VALUES]
            if a.dtype == bool:
                text = ", ".join(np.where(block, "true", "false").tolist())
            else:
                text = json_text(block)
            yield (", " if start else "") + text
        yield "]"


@record
class JsonRows(Record):
    """A list of JSON objects that plan.json writes in blocks of :data:`BLOCK_ROWS`, each
    block's dicts built only while it is written: ``rows(start, stop)`` returns the plain
    dicts of rows ``start`` to ``stop`` (a saturated mission has one row per saturated
    thruster and sample, millions of them; as one list of dicts they took gigabytes).

    Attributes
    ----------
    count : int
        The number of rows.
    rows : callable
        ``rows(start, stop) -> list of dict``.
    """

    count: int
    rows: Callable[[int, int], list]

    def to_list(self) -> list:
        """The plain list ``json.dumps`` would be given (for :func:`to_json`)."""
        return self.rows(0, self.count)

    def chunks(self, depth: int) -> Iterator[str]:
        """The JSON text, laid out as :func:`write_json` lays out a list of objects whose
        key stands at indentation ``depth``, block by block."""
        import json

        if self.count == 0:
            yield "[]"
            return
        pad = "\n" + "  " * depth
        yield "["
        for start in range(0, self.count, BLOCK_ROWS):
            block = self.rows(start, min(start + BLOCK_ROWS, self.count))
            text = _indented(json.dumps(block, separators=(",", ":"), allow_nan=False))
            yield ("," if start else "") + text[1:-2].replace("\n", pad)  # without [ and \n]
        yield pad + "]"


#: Rows of a :class:`JsonRows` built and written per block.
BLOCK_ROWS = 4096


def _plain(obj):
    if isinstance(obj, (JsonNumbers, JsonRows)):
        return obj.to_list()
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")


def to_json(data) -> str:
    """JSON text of plain data, NaN/Inf refused (they are never valid output)."""
    import json  # here: the text tables (`odinc table`, `check`) need no JSON

    return json.dumps(data, indent=2, allow_nan=False, default=_plain) + "\n"


#: The tokens of compact JSON (``separators=(",", ":")``): a string (a key with the colon
#: after it), an array of scalars (no string, array or object inside; ``[]`` too), ``{}``,
#: one structural character, or a scalar.
_TOKEN = (r'"(?:[^"\\]|\\.)*":?|\[[^\[\]{}"]*\]|\{\}|[\[\]{},]|[^\[\]{},:"]+')  # compiled by re when first used


def _indented(compact: str) -> str:
    """``compact`` JSON laid out as ``json.dumps(indent=2)`` lays it out, except that
    arrays of scalars stay on one line with ``", "`` between items.

    ``json.dumps`` with an indent runs its pure-Python encoder (3.11), slow on a plan of
    a thousand legs; the C encoder writes the compact text and this loop only walks its
    structural tokens.
    """
    out: list[str] = []
    append = out.append
    pads = ["\n"]  # pads[d]: a line break and the indent of depth d
    depth = 0
    for token in re.findall(_TOKEN, compact):
        c = token[0]
        if c == '"':  # a string; a key carries its colon
            append(token[:-1] + ": " if token[-1] == ":" else token)
        elif token == ",":
            append("," + pads[depth])
        elif c == "{" or c == "[":
            if token == "{}" or token[-1] == "]":  # {} or an array of scalars on one line
                append(token.replace(",", ", ") if c == "[" else token)
                continue
            depth += 1
            if depth == len(pads):
                pads.append(pads[-1] + "  ")
            append(token + pads[depth])
        elif c == "}" or c == "]":
            depth -= 1
            append(pads[depth] + token)
        else:
            append(token)
    return "".join(out)


def write_json(fh: TextIO, data) -> None:
    """Stream ``data`` as JSON into ``fh``: the text of :func:`to_json` except that every
    array of numbers, booleans and nulls (a list of them, or a :class:`JsonNumbers`) is
    written on one line, ``[1.5, 2.0, true]`` (the documented whitespace of plan.json).

    The structure is written by ``json.dumps`` (compact, its C encoder) with a placeholder
    string for each :class:`JsonNumbers` and laid out by :func:`_indented`; the arrays
    are written in blocks where their placeholders stand.
    """
    import json
    import secrets

    token = f"odinc-array-{secrets.token_hex(8)}-"
    arrays: list[JsonNumbers | JsonRows] = []

    def placeholder(obj):
        if isinstance(obj, (JsonNumbers, JsonRows)):
            arrays.append(obj)
            return f"{token}{len(arrays) - 1}"
        raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")

    text = _indented(json.dumps(data, separators=(",", ":"), allow_nan=False, default=placeholder))
    pieces = re.split(f'"{token}([0-9]+)"', text)
    depth = 0
    for i, piece in enumerate(pieces):
        if i % 2:
            array = arrays[int(piece)]
            fh.writelines(array.chunks() if isinstance(array, JsonNumbers) else array.chunks(depth))
        else:
            fh.write(piece)
            line = piece[piece.rfind("\n") + 1:]
            depth = (len(line) - len(line.lstrip(" "))) // 2 if "\n" in piece else depth
    fh.write("\n")


def json_writer(data) -> Callable[[TextIO], None]:
    """The writer of ``data`` by :func:`write_json`, for :func:`write_atomically`."""
    return lambda fh: write_json(fh, data)
