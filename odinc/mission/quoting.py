"""How values from a mission file are quoted in messages.

Short, spelled as YAML spells them, and quoted so that no control character from a
hostile file reaches a terminal; text that YAML 1.1 would have read as a number gets a
hint saying what to write.
"""

from __future__ import annotations

import re
from typing import Any

# Text that YAML 1.1 reads as a number: say what to write. Patterns, not compiled ones:
# ``re`` compiles (and caches) them at the first hint, which a valid mission never asks.
_YAML11_HINTS = (
    (r"[-+]?0[xob][0-9a-fA-F_]+", "write numbers in decimal"),
    (r"[-+]?[0-9][0-9_]*_[0-9_]*(\.[0-9_]*)?([eE][-+]?[0-9]+)?",
     "write numbers without '_' separators"),
    (r"[-+]?[0-9][0-9_]*(:[0-5]?[0-9])+(\.[0-9_]*)?",
     "write numbers in decimal, not as sexagesimal (h:m:s)"),
)


def show(value: Any) -> str:
    """A value for a message: short, and quoted so that no control character reaches a
    terminal."""
    if isinstance(value, (dict, list)):
        return "a mapping" if isinstance(value, dict) else f"a list of {len(value)}"
    if type(value).__module__ == "numpy" and hasattr(value, "item"):  # np.float64(3.0) as 3.0
        value = value.item()
    if value is None or isinstance(value, bool):  # as YAML spells them
        return {None: "null", True: "true", False: "false"}[value]
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def clip(text: str, limit: int = 40) -> str:
    """``text`` cut to ``limit`` characters (quote it with ``!r`` when showing it)."""
    return text if len(text) <= limit else text[:limit - 3] + "..."


def kind_of(value: Any) -> str:
    """What a YAML value is, for a message: ``a list``, ``the text 'abc'``, ..."""
    if isinstance(value, list):
        return "a list"
    if isinstance(value, str):
        return f"the text {show(value)}"
    if value is None or isinstance(value, bool):
        return f"the value {show(value)}"
    return f"the number {show(value)}"


def yaml11_hint(value: Any) -> str:
    """`` (write ...)`` when ``value`` is text that YAML 1.1 would read as a number."""
    if isinstance(value, str):
        for rx, hint in _YAML11_HINTS:
            if re.fullmatch(rx, value):
                return f" ({hint})"
    return ""
