"""YAML 1.2 core-schema reading that remembers where every value stands.

The YAML is safe-composed (no object construction is possible) and then turned into
plain data by :func:`to_data`, which rejects every tag but the core scalar, list and
mapping ones, duplicate keys, merge keys, non-string keys and expansions that blow up
(the "billion laughs"), and records the line and column of every value and key
(:class:`SourceMap`) so that errors point at them. Plain scalars are read by YAML 1.2's
core schema, not PyYAML's YAML 1.1 one: ``1e9`` is a number, while ``yes``/``off`` are
text (not booleans), ``010`` is ten (not octal eight) and ``1:30`` is text (not ninety):
a mission means what it says. Before composing, the event stream is scanned once for
nesting depth, size and recursive aliases (:func:`compose`), so that no hostile file can
exhaust the stack or the clock.
"""

from __future__ import annotations

import math
import re
from typing import Any, NoReturn

import yaml

from odinc._record import ValueRecord, record
from odinc.errors import FieldPath, MissionError, Problem
from odinc.mission.quoting import clip

# Limits that keep a hostile or mistaken file from exhausting the machine.
MAX_NODES = 100_000
MAX_DEPTH = 64
MAX_INT_DIGITS = 30  # a longer integer is no physical quantity (and would be slow to parse)

#: A 1-based (line, column) in the file.
Mark = tuple[int, int]


@record
class SourceMap(ValueRecord):
    """Where each value of a mission file stands: field path → (line, column), 1-based.

    Attributes
    ----------
    file : str
        The file as shown in messages.
    values, keys : dict
        Field path → position of the value, and of its key (for mapping entries).
    """

    file: str
    values: dict[FieldPath, Mark]
    keys: dict[FieldPath, Mark]

    def locate(self, path: FieldPath, *, key: bool = False) -> tuple[str, int | None, int | None]:
        """Position of the value at ``path`` (of its key with ``key``), else of its nearest
        parent that exists in the file (a missing field points at its parent mapping)."""
        table = self.keys if key and tuple(path) in self.keys else self.values
        p = tuple(path)
        while p and p not in table:
            p = p[:-1]
        line, col = table.get(p, (None, None))
        return self.file, line, col

    def problem(self, path: FieldPath, message: str, *, key: bool = False) -> Problem:
        """A :class:`~odinc.errors.Problem` at ``path``, located in the file."""
        return Problem(path, message).located(*self.locate(path, key=key))


@record
class Document(ValueRecord):
    """A YAML document as plain data (dicts, lists, str, int, float, bool, None) and where
    each of its values stands."""

    data: Any
    source: SourceMap


_STR = "tag:yaml.org,2002:str"
_INT = "tag:yaml.org,2002:int"
_FLOAT = "tag:yaml.org,2002:float"
_BOOL = "tag:yaml.org,2002:bool"
_NULL = "tag:yaml.org,2002:null"
_CORE_SCALARS = {_STR, _INT, _FLOAT, _BOOL, _NULL}
_SCALAR_KINDS = {_INT: "a number", _FLOAT: "a number", _BOOL: "a boolean", _NULL: "null"}

# YAML 1.2 core schema (https://yaml.org/spec/1.2.2/#1032-tag-resolution), decimal only.
# Anchored with \Z, so that ``rx.match(text)`` is ``fullmatch`` of the pattern: the same
# compiled regexes resolve plain scalars (PyYAML calls ``match``; a plain scalar never
# ends in a line break, so \Z and PyYAML's usual $ agree) and check tagged ones in
# to_data (one compilation each, not two: compiling is a visible part of a start-up).
_BOOL_RE = re.compile(r"(?:true|True|TRUE|false|False|FALSE)\Z")
_INT_RE = re.compile(r"(?:[-+]?[0-9]+)\Z")
_FLOAT_RE = re.compile(
    r"(?:[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?|[-+]?\.(inf|Inf|INF)|\.(nan|NaN|NAN))\Z"
)
#: The core schema's spellings of null (the empty value too); a scalar tagged ``!!null`` must
#: be one of them, as a tagged boolean, integer or float must be written as one.
_NULL_TEXTS = frozenset({"", "~", "null", "Null", "NULL"})


def _core_loader_class() -> type:
    """A safe loader whose implicit scalar types are YAML 1.2 core (see module docstring)."""
    base = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when built: much faster

    class Loader(base):  # type: ignore[misc, valid-type]
        """The safe loader, with the implicit resolvers replaced below."""

    dropped = {_BOOL, _INT, _FLOAT, "tag:yaml.org,2002:timestamp", "tag:yaml.org,2002:value"}
    Loader.yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in dropped]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    for tag, rx, first in ((_BOOL, _BOOL_RE, "tTfF"), (_INT, _INT_RE, "-+0123456789"),
                           (_FLOAT, _FLOAT_RE, "-+0123456789.")):
        Loader.add_implicit_resolver(tag, rx, list(first))
    return Loader


_LOADER = _core_loader_class()


def compose(text: str, file: str) -> list[yaml.Node]:
    """The documents of ``text`` as YAML node trees (after :func:`_scan_events`).

    Raises
    ------
    MissionError
        On malformed YAML or a hostile structure, at its line and column in ``file``.
    """
    text, restore = _without_yaml11_breaks(text)
    try:
        aliases = _scan_events(text, file)
        nodes = list(yaml.compose_all(text, Loader=_LOADER))
        if restore:
            _restore_characters(nodes, restore)
        for node, marks in zip(nodes, aliases):
            if node is not None:  # where each alias is written: to_data locates values there
                node.odinc_alias_marks = marks
        return nodes
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        what = exc.problem or "malformed YAML"
        if exc.context:
            what = f"{exc.context}, {what}"
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        raise MissionError(Problem((), f"malformed YAML: {_one_line(what)}", file, line, col)) from None
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow: no mark, a position
        char = exc.character if isinstance(exc.character, str) else chr(exc.character)
        at = exc.position  # a character index (PyYAML), or a byte offset in UTF-8 (libyaml)
        if not (0 <= at < len(text) and text[at] == char):
            at = len(text.encode("utf-8")[:at].decode("utf-8", "ignore"))
        line, col = text_position(text, at)
        raise MissionError(Problem((), f"character {char!a} (U+{ord(char):04X}) is not allowed "
                                   "in YAML: control characters other than tab and line breaks "
                                   "cannot be written, not even quoted (write it as an escape in a "
                                   "double-quoted string, or remove it)", file, line, col)) from None
    except yaml.YAMLError as exc:
        raise MissionError(Problem((), f"malformed YAML: {_one_line(str(exc))}", file, 1, 1)) from None


#: Characters YAML 1.1 (PyYAML, libyaml) reads as line breaks and YAML 1.2 does not (1.2
#: breaks are CR LF, CR and LF only): NEL, LINE SEPARATOR, PARAGRAPH SEPARATOR. Counted as
#: breaks, they put every later line number past the one an editor shows (issue #25).
_YAML11_BREAKS = "\x85\u2028\u2029"


def _without_yaml11_breaks(text: str) -> tuple[str, dict[str, str]]:
    """``text`` with each YAML 1.1-only break replaced by a private-use character that
    ``text`` does not contain (one character for one: every index, line and column stays),
    and the map back. The parser then sees YAML 1.2's line structure; the characters are
    put back into the values by :func:`_restore_characters`."""
    present = [c for c in _YAML11_BREAKS if c in text]
    if not present:
        return text, {}
    restore: dict[str, str] = {}
    candidate = 0xE000
    for char in present:
        while chr(candidate) in text:
            candidate += 1
        restore[chr(candidate)] = char
        text = text.replace(char, chr(candidate))
        candidate += 1
    return text, restore


def _restore_characters(nodes: list, restore: dict[str, str]) -> None:
    """Put the characters :func:`_without_yaml11_breaks` replaced back into every scalar
    (keys too) of the composed ``nodes``; each node once (aliases share nodes)."""
    table = str.maketrans(restore)
    seen: set[int] = set()
    stack = [n for n in nodes if n is not None]
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.ScalarNode):
            node.value = node.value.translate(table)
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
        elif isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                stack.extend((k, v))


def _one_line(message: str) -> str:
    """A PyYAML message on one line (its context can span several)."""
    return " ".join(message.split())


def text_position(text: str, index: int) -> Mark:
    """1-based line and column (in characters) of character ``index`` of ``text``, with
    YAML 1.2's line breaks (CR LF, CR, LF: as editors count lines)."""
    index = max(0, min(index, len(text)))
    head = text[:index]
    lines = head.count("\n") + head.count("\r") - head.count("\r\n")
    start = max(head.rfind("\n"), head.rfind("\r")) + 1
    return lines + 1, index - start + 1


#: Aliases whose own position is kept, at most (a path of the nesting's depth each); a value
#: given by a later alias is located at its anchor: only a hostile file has this many (a
#: mission of 99 000 aliases 60 levels deep was scanned in 3.2 s instead of 2.1 s).
MAX_ALIAS_MARKS = 10_000


def _scan_events(text: str, file: str) -> list[dict[FieldPath, Mark]]:
    """Reject, before composing, what would exhaust the composer: nesting deeper than
    :data:`MAX_DEPTH` (the composer recurses), more than :data:`MAX_NODES` nodes, and
    an alias used inside its own anchor (a recursive structure). Stops at the first,
    naming its field path. Returns, per document, the position of each alias written as a
    value, by its field path: the composed alias is its anchor's node, whose position is the
    anchor's, and a problem with the value is to be shown where the alias is."""
    count = 0
    aliases: list[dict[FieldPath, Mark]] = []
    # One frame per open collection: [anchor, is_mapping, next index or key, awaiting key]
    frames: list[list[Any]] = []

    def fail(event: yaml.Event, message: str) -> NoReturn:
        path = tuple(_frame_part(f) for f in frames)
        if frames and frames[-1][1] and frames[-1][3]:  # the event is a key: name its mapping
            path = path[:-1]
        m = event.start_mark
        raise MissionError(Problem(path, message, file, m.line + 1, m.column + 1))

    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, yaml.DocumentStartEvent):
            aliases.append({})
            continue
        if isinstance(event, yaml.CollectionEndEvent):
            frames.pop()
            if frames:
                _advance(frames[-1], None)
            continue
        if not isinstance(event, yaml.NodeEvent):
            continue
        count += 1
        if count > MAX_NODES:
            fail(event, f"more than {MAX_NODES} YAML values: a mission is far smaller")
        if isinstance(event, yaml.AliasEvent) and any(f[0] == event.anchor for f in frames):
            fail(event, f"recursive alias '*{clip(event.anchor)}': it is used inside the "
                 "value it names, which would be infinite")
        if (isinstance(event, yaml.AliasEvent) and aliases and frames
                and len(aliases[-1]) < MAX_ALIAS_MARKS
                and not (frames[-1][1] and frames[-1][3])):  # a value (a key is refused later)
            m = event.start_mark
            aliases[-1].setdefault(tuple(_frame_part(f) for f in frames),
                                   (m.line + 1, m.column + 1))
        if isinstance(event, yaml.CollectionStartEvent):
            if len(frames) >= MAX_DEPTH:
                fail(event, f"nesting deeper than {MAX_DEPTH} levels: a mission is far flatter")
            frames.append([event.anchor, isinstance(event, yaml.MappingStartEvent), 0, True])
        elif frames:
            _advance(frames[-1], event.value if isinstance(event, yaml.ScalarEvent) else None)
    return aliases


def _frame_part(frame: list[Any]) -> str | int:
    """The path component of the value being read in an open collection (see _scan_events)."""
    _, is_mapping, where, awaiting_key = frame
    if not is_mapping:
        return where
    return "?" if awaiting_key or where is None else where  # "?": a key that is no string


def _advance(frame: list[Any], scalar: str | None) -> None:
    """A node of ``frame``'s collection is complete: move to the next index or key."""
    if not frame[1]:
        frame[2] += 1
    elif frame[3]:  # that node was a key: its value comes next
        frame[2], frame[3] = scalar, False
    else:
        frame[2], frame[3] = 0, True


def to_data(root: yaml.Node, file: str) -> Document:
    """Turn a composed YAML node tree into plain data, recording positions.

    Raises
    ------
    MissionError
        At the first value that is not plain data (see the module docstring).
    """
    # An alias's value is located where the alias is written (walk keeps the first mark).
    values: dict[FieldPath, Mark] = dict(getattr(root, "odinc_alias_marks", {}))
    keys: dict[FieldPath, Mark] = {}
    count = 0

    def fail(node: yaml.Node, path: FieldPath, message: str) -> NoReturn:
        m = node.start_mark
        raise MissionError(Problem(path, message, file, m.line + 1, m.column + 1))

    def scalar(node: yaml.ScalarNode, path: FieldPath) -> Any:
        text, tag = node.value, node.tag
        if tag == _STR:
            return text
        if tag == _NULL and text in _NULL_TEXTS:
            return None
        if tag == _BOOL and _BOOL_RE.match(text):
            return text.lower() == "true"
        if tag == _INT and _INT_RE.match(text):
            if len(text.lstrip("+-")) > MAX_INT_DIGITS:
                fail(node, path, f"an integer of {len(text.lstrip('+-'))} digits is out of any "
                     "physical range")
            return int(text)
        if tag == _FLOAT and _FLOAT_RE.match(text):
            low = text.lower()
            value = math.nan if low == ".nan" else float(low.replace(".inf", "inf"))
            if value == 0.0 and any(c in "123456789" for c in low.split("e")[0]):
                fail(node, path, f"{clip(text)} is too small to be represented: it would read as 0 "
                     "(write 0 if 0 is meant)")
            return value
        allowed = {_BOOL: "true or false", _INT: "a decimal integer",
                   _NULL: "null (or leave the value out)"}.get(tag, "a decimal number")
        fail(node, path, f"{clip(text)!r} is not a valid {_tag(tag)} value: write {allowed}")

    def walk(node: yaml.Node, path: FieldPath, depth: int) -> Any:
        nonlocal count
        count += 1
        if count > MAX_NODES:
            fail(node, path, f"the document expands to more than {MAX_NODES} values "
                 "(aliases repeated too often?); a mission is far smaller")
        if depth > MAX_DEPTH:
            fail(node, path, f"nesting deeper than {MAX_DEPTH} levels (aliases inside aliases?)")
        values.setdefault(path, (node.start_mark.line + 1, node.start_mark.column + 1))
        if isinstance(node, yaml.MappingNode):
            if node.tag != "tag:yaml.org,2002:map":
                fail(node, path, f"YAML tag {_tag(node.tag)} is not allowed: only plain mappings, "
                     "lists, strings, numbers, booleans and null")
            out: dict[str, Any] = {}
            for k, v in node.value:
                if k.tag == "tag:yaml.org,2002:merge":
                    fail(k, path, "merge keys ('<<') are not supported; write the keys out")
                if not isinstance(k, yaml.ScalarNode) or k.tag != _STR:
                    what = ("a list" if isinstance(k, yaml.SequenceNode)
                            else "a mapping" if isinstance(k, yaml.MappingNode)
                            else f"{_SCALAR_KINDS.get(k.tag, _tag(k.tag))} ({clip(k.value)!r})")
                    fail(k, path, f"mapping keys must be plain strings (field names), not {what}")
                name = k.value
                if name in out:
                    first = keys[path + (name,)]
                    fail(k, path + (name,), f"duplicate key {clip(name)!r} (first given at line "
                         f"{first[0]}): give each key once")
                keys[path + (name,)] = (k.start_mark.line + 1, k.start_mark.column + 1)
                out[name] = walk(v, path + (name,), depth + 1)
            return out
        if isinstance(node, yaml.SequenceNode):
            if node.tag != "tag:yaml.org,2002:seq":
                fail(node, path, f"YAML tag {_tag(node.tag)} is not allowed: only plain lists, "
                     "mappings, strings, numbers, booleans and null")
            return [walk(item, path + (i,), depth + 1) for i, item in enumerate(node.value)]
        if node.tag not in _CORE_SCALARS:
            fail(node, path, f"YAML tag {_tag(node.tag)} is not allowed: only plain strings, "
                 "numbers, booleans and null (quote the value if it is text)")
        return scalar(node, path)

    over = _past_the_node_limit(root)
    if over is not None:  # found without expanding (a billion laughs took 0.5 s to reach it)
        fail(over[0], over[1], f"the document expands to more than {MAX_NODES} values "
             "(aliases repeated too often?); a mission is far smaller")
    data = walk(root, (), 0)
    return Document(data, SourceMap(file, values, keys))


def _past_the_node_limit(root: yaml.Node) -> tuple[yaml.Node, FieldPath] | None:
    """The value that :func:`to_data`'s walk would count as its ``MAX_NODES + 1``-th (a
    value in pre-order, each alias expanded again; mapping keys are not values) and its
    field path, or None when the document expands to no more than :data:`MAX_NODES`, or
    when the walk would stop at a value nested deeper than :data:`MAX_DEPTH` before it
    (it then says that, as before). From each node's expanded size and height, computed
    once per node (aliases share nodes), without recursion (a chain of anchors in mapping
    keys is as long as the file), so that a file whose aliases double thirty times is
    refused at once: the walk would expand 100 000 of its values first. Another problem
    the walk would have met before that value (a tag, a duplicate key) is then not the one
    reported: the file is refused either way."""
    def children(node: yaml.Node) -> list[tuple[str | int, yaml.Node]]:
        if isinstance(node, yaml.MappingNode):
            return [(k.value if isinstance(k, yaml.ScalarNode) else "?", v)
                    for k, v in node.value]
        if isinstance(node, yaml.SequenceNode):
            return list(enumerate(node.value))
        return []

    measured: dict[int, tuple[int, int]] = {}  # id → (values it expands to, its height)
    stack = [(root, False)]
    while stack:
        node, ready = stack.pop()
        if id(node) in measured:
            continue
        kids = [child for _, child in children(node)]
        if not ready:  # its children first
            stack.append((node, True))
            stack.extend((child, False) for child in kids if id(child) not in measured)
            continue
        measured[id(node)] = (1 + sum(measured[id(child)][0] for child in kids),
                              1 + max((measured[id(child)][1] for child in kids), default=-1))
    if measured[id(root)][0] <= MAX_NODES:
        return None
    path: FieldPath = ()
    node, depth, left = root, 0, MAX_NODES  # the MAX_NODES + 1-th: MAX_NODES after the root
    while left > 0:
        for key, child in children(node):
            values, height = measured[id(child)]
            if left <= values:
                node, path, depth, left = child, path + (key,), depth + 1, left - 1
                if left > 0 and depth > MAX_DEPTH:
                    return None  # the walk stops at this value, too deep
                break
            if depth + 1 + height > MAX_DEPTH:
                return None  # a value before it is too deep: the walk stops there
            left -= values
    return node, path


def position(raw: bytes, index: int) -> Mark:
    """1-based line and column (in characters) of byte ``index`` of ``raw`` (YAML 1.2's line
    breaks, :func:`text_position`)."""
    head = raw[:index].decode("utf-8", "replace")
    return text_position(head, len(head))



def _tag(tag: str) -> str:
    """A YAML tag as written: ``!!python/object/apply:os.system``, ``!foo``."""
    short = "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") else tag
    return repr(clip(short, 60))
