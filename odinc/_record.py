"""Immutable records: the values passed between stages.

A record is a class declared ``@record`` on one of the two bases here: a dataclass (its
fields, ``dataclasses.fields``, ``replace``, ``is_dataclass``, pickling and copying work as
for any) whose instances cannot change once constructed. :class:`Record` makes them
immutable, as ``frozen=True`` would, and prints them as a dataclass does;
:class:`ValueRecord` adds a dataclass's value equality and hash
(``@dataclass(frozen=True)``'s), for the few records compared by value.

Why not ``@dataclass(frozen=True)``: on Python < 3.13 ``dataclass`` writes the source of
every method it generates and compiles it when the class is created, so each record cost
every odinc run ~3 M instructions at import: ~60 % for ``__setattr__``, ``__delattr__``,
``__repr__`` (and ``__eq__``, ``__hash__``), which are the same code for every record and
are written once here, and most of the rest for ``__init__``, which :func:`record` makes
from the fields without compiling anything (issue #12's start-up; ``python
benchmarks/bench_scale.py --only startup-instructions``).
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import MISSING, FrozenInstanceError, dataclass, field, fields
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:  # (typing's from Python 3.11; mypy checks for 3.10)
    from typing_extensions import dataclass_transform
elif sys.version_info >= (3, 11):
    from typing import dataclass_transform
else:  # only type checkers read it
    def dataclass_transform(**_: Any):
        return lambda decorator: decorator

_R = TypeVar("_R", bound=type)


@dataclass_transform(eq_default=False, field_specifiers=(field,))
def record(cls: _R) -> _R:
    """The dataclass of ``cls`` (a subclass of :class:`Record`), with the ``__init__``
    ``@dataclass`` would generate made by :func:`_init_of` instead.

    Like ``@dataclass(eq=False, repr=False)`` for everything else: the fields are the
    class's annotations, ``field(...)`` and defaults as usual; ``__post_init__`` is called
    after the fields are set."""
    if not issubclass(cls, Record):
        raise TypeError(f"@record: {cls.__qualname__} is not a subclass of odinc._record.Record")
    dataclass(cls, init=False, eq=False, repr=False)  # adds the fields to cls itself
    unsupported = [f.name for f in cls.__dataclass_fields__.values()  # type: ignore[attr-defined]
                   if f.kw_only is True or f._field_type is dataclasses._FIELD_INITVAR]  # type: ignore[attr-defined]
    if unsupported:  # _init_of does not make them; no odinc record has one
        raise TypeError(f"@record: {cls.__qualname__}: keyword-only and InitVar fields are not "
                        f"supported ({', '.join(unsupported)})")
    cls.__init__ = _init_of(cls)  # type: ignore[method-assign]
    return cls


def _init_of(cls: type):
    """``cls.__init__`` as ``@dataclass`` writes it, without compiling source: the fields
    with ``init=True`` as parameters in order (positional or keyword), their defaults (a
    ``default_factory`` called per instance), the other fields' factories, then
    ``__post_init__``; the same TypeErrors for arguments missing, extra or given twice.
    The values go straight into the instance (as frozen dataclasses' ``object.__setattr__``).
    Its signature reads ``(*args, **kwargs)`` (``inspect.signature`` would cost every run
    its parameters' objects); the fields are ``dataclasses.fields(cls)``."""
    all_fields = fields(cls)
    params = [f for f in all_fields if f.init]
    names = tuple(f.name for f in params)
    seen_default = None
    for f in params:
        if f.default is not MISSING or f.default_factory is not MISSING:
            seen_default = f.name
        elif seen_default is not None:
            raise TypeError(f"non-default argument {f.name!r} follows default argument")
    defaults = {f.name: f.default for f in params if f.default is not MISSING}
    factories = {f.name: f.default_factory for f in all_fields
                 if f.default is MISSING and f.default_factory is not MISSING}
    required = tuple(f.name for f in params if f.name not in defaults and f.name not in factories)
    known = frozenset(names)
    # What __init__ sets, in the fields' order: its parameters and the factories of the
    # fields it does not take (dataclass sets those too).
    order = tuple(f.name for f in all_fields if f.init or f.name in factories)
    made_only = len(order) > len(names)
    post_init = getattr(cls, "__post_init__", None)
    qualname = f"{cls.__qualname__}.__init__"
    arity = len(names)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        values = dict(zip(names, args))
        if kwargs:  # checked before the positional count, as Python does
            for name in kwargs:
                if name not in known:
                    raise TypeError(f"{qualname}() got an unexpected keyword argument {name!r}")
                if name in values:
                    raise TypeError(f"{qualname}() got multiple values for argument {name!r}")
            values.update(kwargs)
        if len(args) > arity:
            raise TypeError(_too_many(qualname, arity, len(required), len(args)))
        if kwargs or len(values) < arity or made_only:  # in the fields' order, defaults filled in
            missing = [name for name in required if name not in values]
            if missing:
                raise TypeError(_missing(qualname, missing))
            values = {name: values[name] if name in values else defaults[name] if name in defaults
                      else factories[name]() for name in order}
        for name, value in values.items():  # arrays read-only, as records promise
            flags = getattr(value, "flags", None)
            if flags is not None and getattr(flags, "writeable", False) and hasattr(value, "view"):
                value = value.view()
                value.flags.writeable = False
                values[name] = value
        self.__dict__.update(values)
        if post_init is not None:
            post_init(self)

    __init__.__qualname__ = qualname
    __init__.__module__ = cls.__module__
    return __init__


def _too_many(qualname: str, arity: int, required: int, given: int) -> str:
    takes = f"{arity + 1}" if required == arity else f"from {required + 1} to {arity + 1}"
    plural = "" if takes == "1" else "s"
    were = "was" if given + 1 == 1 else "were"
    return f"{qualname}() takes {takes} positional argument{plural} but {given + 1} {were} given"


def _missing(qualname: str, missing: list[str]) -> str:
    quoted = [repr(name) for name in missing]
    listed = (quoted[0] if len(quoted) == 1 else f"{quoted[0]} and {quoted[1]}" if len(quoted) == 2
              else ", ".join(quoted[:-1]) + f", and {quoted[-1]}")
    plural = "" if len(missing) == 1 else "s"
    return f"{qualname}() missing {len(missing)} required positional argument{plural}: {listed}"


class Record:
    """Base of an immutable record, ``@record class R(Record)``.

    Every field is set by ``__init__`` (``__post_init__`` sets derived fields with
    ``object.__setattr__``, as in a frozen dataclass); no field can be assigned after that,
    no attribute added and none deleted: :class:`dataclasses.FrozenInstanceError`, as for
    ``frozen=True``. A writeable numpy array given to a field is held as a read-only view
    (the caller's array stays as it was): a plan leg's start position changed in place
    changed the next flight (found by an attack). Equality is identity (``eq=False``): records hold arrays, which compare
    element by element.
    """

    __slots__ = ()

    def __setattr__(self, name: str, value: Any) -> None:
        raise FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"cannot delete field {name!r}")

    def __repr__(self) -> str:  # dataclass's: the fields with repr=True, in order
        shown = ", ".join(f"{f.name}={getattr(self, f.name)!r}" for f in fields(self) if f.repr)  # type: ignore[arg-type]
        return f"{type(self).__qualname__}({shown})"


class ValueRecord(Record):
    """A :class:`Record` equal to another of its class with equal fields (those with
    ``compare=True``), and hashable by them: what ``@dataclass(frozen=True)`` generates."""

    __slots__ = ()

    def _compared(self) -> tuple:
        return tuple(getattr(self, f.name) for f in fields(self) if f.compare)  # type: ignore[arg-type]

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self._compared() == other._compared()

    def __hash__(self) -> int:
        return hash(tuple(getattr(self, f.name) for f in fields(self)  # type: ignore[arg-type]
                          if (f.compare if f.hash is None else f.hash)))
