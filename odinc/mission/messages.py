"""Pydantic's validation errors as located :class:`~odinc.errors.Problem` s.

Each error's location is mapped onto the mission's data (union tags and model names
dropped), its message rephrased to say what is allowed, with a "did you mean" for an
unknown key, leg kind or literal, and placed at the value's line and column.
"""

from __future__ import annotations

import difflib
import re
import typing
from typing import Any

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from odinc.errors import FieldPath, Problem
from odinc.mission.legs import LEG_KINDS, leg_model
from odinc.mission.quoting import show, yaml11_hint
from odinc.mission.schema import (
    Mission,
)
from odinc.mission.yaml12 import SourceMap


def _data_path(loc: tuple[str | int, ...], data: Any) -> FieldPath:
    """Map a Pydantic error location onto the data: drop union tags and model names."""
    out: list[str | int] = []
    node = data
    for part in loc:
        if _has(node, part):
            out.append(part)
            node = node[part]
        elif isinstance(node, dict) and isinstance(part, str) and part in LEG_KINDS + ("function-after",):
            continue  # the discriminator's tag: not part of the file
        elif isinstance(node, dict) and isinstance(part, str) and not part[:1].islower():
            continue  # a model or union-member name
        else:
            out.append(part)
            node = None
    return tuple(out)


def _has(node: Any, part: str | int) -> bool:
    """Whether ``node`` (a mapping or list of the data) has an item ``part``."""
    return (isinstance(node, dict) and part in node
            or isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node))


def pydantic_problems(exc: ValidationError, data: Any, source: SourceMap) -> list[Problem]:
    """One located problem per distinct error of ``exc``, raised validating ``data``."""
    problems: list[Problem] = []
    seen: set[tuple[FieldPath, str]] = set()
    errors = exc.errors(include_url=False)
    lengths: dict[FieldPath, int] = {}  # fixed-length list → its length, from the items Pydantic found missing
    for err in errors:
        loc = _data_path(tuple(err["loc"]), data)
        if err["type"] == "missing" and loc and isinstance(loc[-1], int):
            lengths[loc[:-1]] = max(lengths.get(loc[:-1], 0), loc[-1] + 1)
    for err in errors:
        path = _data_path(tuple(err["loc"]), data)
        ctx = err.get("ctx") or {}
        msg = error_message(err)
        key = False
        if err["type"] == "extra_forbidden":
            parent = path[:-1]
            allowed = allowed_keys(parent, _get(data, parent))
            close = difflib.get_close_matches(str(path[-1]), allowed, n=1, cutoff=0.6)
            hint = f"did you mean '{close[0]}'? " if close else ""
            msg = f"unknown key {show(path[-1])}: {hint}allowed here: {', '.join(allowed)}"
            key = True
        elif (err["type"] == "missing" and path and isinstance(path[-1], int)
              and isinstance(_get(data, path[:-1]), list)):
            got = len(_get(data, path[:-1]))
            path = path[:-1]
            msg = f"has {got} items; expected {lengths[path]}"
        elif "at" in ctx:  # a model validator naming the field it is about
            at = ctx["at"]
            path = path + (tuple(at) if isinstance(at, tuple) else (at,))
        elif err["type"] == "leg_kind" and not isinstance(_get(data, path), dict):
            msg = (f"a leg is a mapping with 'kind' (one of: {', '.join(LEG_KINDS)}), "
                   f"got {show(_get(data, path))}")
        elif err["type"] == "leg_kind" and "kind" in _get(data, path):
            kind = _get(data, path)["kind"]
            close = difflib.get_close_matches(str(kind), LEG_KINDS, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            path = path + ("kind",)
            msg = f"unknown leg kind {show(kind)}: {hint}allowed: {', '.join(LEG_KINDS)}"
        ident = (path, msg)
        if ident in seen:
            continue
        seen.add(ident)
        problems.append(source.problem(path, msg, key=key))
    return problems


def _one_model(annotation: Any) -> type[BaseModel] | None:
    """The one model an annotation holds (``X | None``, ``list[X]``, ``Annotated[X, …]``),
    or None for none or several (the union of the leg kinds)."""
    found: list[type[BaseModel]] = []

    def walk(a: Any) -> None:
        if isinstance(a, type) and issubclass(a, BaseModel):
            found.append(a)
        for arg in typing.get_args(a):
            walk(arg)

    walk(annotation)
    return found[0] if len(set(found)) == 1 else None


def _model_at(path: FieldPath) -> type[BaseModel] | None:
    """The model of the mapping at ``path``, followed from :class:`Mission` through the
    fields' annotations (a list's items are its item model), or None where the path leaves
    the models or passes a leg (whose model its kind gives)."""
    model: type[BaseModel] | None = Mission
    for part in path:
        if isinstance(part, int):
            continue  # an item: the list field's annotation named its model
        if model is None:
            return None
        fields = {f.alias or name: f for name, f in model.model_fields.items()}
        if part not in fields:
            return None
        model = _one_model(fields[part].annotation)
    return model


def allowed_keys(parent_path: FieldPath, parent: Any) -> list[str]:
    """The keys the mapping at ``parent_path`` may have, for "did you mean" hints: a leg's
    by its kind, any other mapping's by the model its path leads to (``feedback.depth``:
    the depth loop's keys, not the mission's); the mission's where the path leads nowhere."""
    in_legs = len(parent_path) >= 2 and parent_path[-2] == "legs" and isinstance(parent_path[-1], int)
    leg = leg_model(parent.get("kind")) if in_legs and isinstance(parent, dict) else None
    model = leg or _model_at(parent_path) or Mission
    return [f.alias or name for name, f in model.model_fields.items()]


def _get(data: Any, path: FieldPath) -> Any:
    for part in path:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def bound_text(bound: Any, lower: bool) -> str:
    """A limit as a message shows it: as written when short (``0.01``, ``180``), else to six
    significant digits rounded away from the allowed side's inside, so that the value shown
    is allowed itself (a lower bound of 1/60 Hz: ``0.0166667``, not 0.016666666666666666).

    >>> bound_text(1 / 60, True), bound_text(1 / 60, False), bound_text(0.01, True)
    ('0.0166667', '0.0166666', '0.01')
    """
    text = str(bound)
    if len(text) <= 12 or not isinstance(bound, float):
        return text
    from decimal import ROUND_CEILING, ROUND_FLOOR, Decimal

    exact = Decimal(bound)
    step = Decimal(1).scaleb(exact.adjusted() - 5)  # the sixth significant digit
    rounded = exact.quantize(step, rounding=ROUND_CEILING if lower else ROUND_FLOOR)
    return f"{float(rounded):.6g}"


def error_message(err: ErrorDetails) -> str:
    """Pydantic's message for one error, rephrased to say what is allowed."""
    t, ctx, got = err["type"], err.get("ctx") or {}, err.get("input")
    shown = show(got)
    if t == "missing":
        return "required field is missing"
    if t in ("float_type", "float_parsing"):
        return f"must be a number, got {shown}" + yaml11_hint(got)
    if t == "finite_number":
        return f"must be a finite number, got {shown}"
    if t in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        key, sign = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="),
                     "less_than": ("lt", "<"), "less_than_equal": ("le", "<=")}[t]
        return f"{shown} is out of range: must be {sign} {bound_text(ctx[key], key in ('gt', 'ge'))}"
    if t == "literal_error":
        expected = str(ctx.get("expected"))
        close = difflib.get_close_matches(str(got), re.findall(r"'([^']*)'", expected), n=1)
        hint = f"did you mean '{close[0]}'? " if close and isinstance(got, str) else ""
        return f"{shown} is not allowed: {hint}expected {expected}"
    if t in ("tuple_type", "list_type"):
        return f"must be a list, got {shown}"
    if t == "too_long" and ctx.get("field_type") == "Tuple":
        return f"has {ctx.get('actual_length')} items; expected {ctx.get('max_length')}"
    if t in ("too_short", "too_long"):
        return (f"has {ctx.get('actual_length')} items; "
                f"expected {'at least ' + str(ctx.get('min_length')) if t == 'too_short' else 'at most ' + str(ctx.get('max_length'))}")
    if t == "model_type" or t == "model_attributes_type" or t == "dict_type":
        return f"must be a mapping of keys, got {shown}"
    if t == "string_type":
        return f"must be a string, got {shown}"
    if t == "string_pattern_mismatch":
        return (f"{shown} is not a valid name: letters, digits, '.', '_', '-', starting with a "
                "letter or digit (at most 64, no spaces)")
    if t == "bool_type":
        return f"must be true or false, got {shown}"
    if t == "string_too_long":
        return f"is too long: at most {ctx.get('max_length')} characters"
    return err["msg"]

