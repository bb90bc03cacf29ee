"""Tables of defaults that users can read: a name, its value and the reason for it.

Each layer keeps its defaults where its code reads them (a constant in the module that uses
it, a mission key's default in the schema) and documents each with the comment above it
(``#:``) or beside it; a layer's table collects them, the value from the module and the
reason from that comment, so the reason is written once, beside the value. ``odinc.api``'s
``defaults()`` shows the tables of every layer, in the manner of python-control's
``config.defaults`` (a flat mapping of dotted names).

Examples
--------
>>> from odinc.integrate import defaults
>>> entry = constants(defaults, "integrate.defaults", ["DEFAULT_MAX_STEP_S"])
>>> entry["integrate.defaults.DEFAULT_MAX_STEP_S"].value
1.0
>>> entry["integrate.defaults.DEFAULT_MAX_STEP_S"].reason.split(".")[0]
'Default largest step, s'
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from typing import Any

from odinc._record import ValueRecord, record


@record
class Default(ValueRecord):
    """One default.

    Attributes
    ----------
    name : str
        Dotted: the layer, the module (or the mission file's key) and the name.
    value : object
    reason : str
        Why it is this value: the comment beside it in the source, joined into one text.
    """

    name: str
    value: Any
    reason: str

    def __str__(self) -> str:
        import textwrap

        text = f"{self.name} = {self.value!r}"
        if self.reason:
            text += "\n" + textwrap.fill(self.reason, 96, initial_indent="    ",
                                         subsequent_indent="    ")
        return text


class Defaults(Mapping[str, Default]):
    """Defaults by name, in the order of their tables; ``str()`` is the readable table."""

    def __init__(self, entries: Iterable[Default]):
        self._entries = {d.name: d for d in entries}

    def __getitem__(self, name: str) -> Default:
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def __str__(self) -> str:
        return "\n".join(str(d) for d in self._entries.values())

    def __repr__(self) -> str:
        return f"Defaults({len(self)} entries: {', '.join(list(self._entries)[:3])}, ...)"


def _comment(line: str) -> str | None:
    """The text of a comment line (``#:`` or ``#``), or None for any other line."""
    s = line.strip()
    if not s.startswith("#"):
        return None
    return s[2:].strip() if s.startswith("#:") else s[1:].strip()


#: Comments for tools, not readers.
_TOOL_COMMENTS = ("type:", "noqa", "pragma")


def _trailing(line: str) -> str:
    """The comment at the end of a line of code, or '' (or one for a tool)."""
    import io
    import tokenize

    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(line).readline))
    except (tokenize.TokenError, SyntaxError):
        return ""
    text = next((t.string[1:].strip() for t in tokens if t.type == tokenize.COMMENT), "")
    return "" if text.startswith(_TOOL_COMMENTS) else text


def comment_reasons(source: str, body: list | None = None) -> dict[str, str]:
    """The reason of each name assigned in ``body`` (a module's statements, those of
    ``source`` by default, or a class's): the comment at the end of its first line, else
    the comment lines just above it, else (for a group of assignments under one comment)
    the reason of the assignment on the line just before. In a class body (``body`` given)
    only ``#:`` comments document a field, and each field its own."""
    classy = body is not None
    import ast

    lines = source.splitlines()
    if body is None:
        body = ast.parse(source).body
    reasons: dict[str, str] = {}
    group: tuple[int, str] | None = None  # (last line, reason) of a group's statement before
    for node in body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            name = node.targets[0].id
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            name = node.target.id
        else:
            group = None
            continue
        end = node.end_lineno or node.lineno
        reason = _trailing(lines[node.lineno - 1])
        if reason:  # its own: the next line's statement is not in its group
            reasons[name], group = reason, None
            continue
        above: list[str] = []
        i = node.lineno - 2
        while i >= 0 and (text := _comment(lines[i])) is not None:
            above.insert(0, text)
            i -= 1
        if above:  # a ``#:`` comment documents the name; a plain one above it, a section
            marked = [text for line, text in zip(lines[i + 1:node.lineno - 1], above)
                      if line.strip().startswith("#:")]
            reason = " ".join(marked if marked or classy else above)
        elif group is not None and group[0] == node.lineno - 1 and not classy:
            reason = group[1]
        reasons[name] = reason
        group = (end, reason) if reason else None
    return reasons


def _source(module: Any) -> str:
    import inspect

    try:
        return inspect.getsource(module)
    except (OSError, TypeError):  # no source (a frozen or compiled-only install): no reasons
        return ""


def constants(module: Any, prefix: str, names: Iterable[str] | None = None) -> dict[str, Default]:
    """The module's constants (``names``, or every upper-case name it assigns), each with the
    reason its comment gives, named ``prefix.NAME``; a dict of them is one entry per key,
    ``prefix.NAME[key]``."""
    source = _source(module)
    reasons = comment_reasons(source) if source else {}
    if names is None:
        names = [n for n in reasons if n.isupper() and not n.startswith("_")]
    out: dict[str, Default] = {}
    for name in names:
        value, reason = getattr(module, name), reasons.get(name, "")
        if isinstance(value, dict):
            for key, item in value.items():
                out[f"{prefix}.{name}[{key}]"] = Default(f"{prefix}.{name}[{key}]", item, reason)
        else:
            out[f"{prefix}.{name}"] = Default(f"{prefix}.{name}", value, reason)
    return out
