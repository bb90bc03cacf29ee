"""Immutable records: the values passed between stages.

A record is a dataclass declared ``@dataclass(eq=False, repr=False)`` on one of the two
bases here. :class:`Record` makes it immutable once constructed, as ``frozen=True`` would,
and prints it as a dataclass does; :class:`ValueRecord` adds a dataclass's value equality and
hash (``@dataclass(frozen=True)``'s), for the few records compared by value.

Why not ``frozen=True``: on Python < 3.13 ``dataclass`` writes the source of every method it
generates and compiles it when the class is created, so each record cost every odinc run
~3 M instructions at import, ~60 % of it for ``__setattr__``, ``__delattr__``, ``__repr__``
(and ``__eq__``, ``__hash__``), which are the same code for every record. Written once here,
the records on ``odinc table``'s path cost ~45 M instructions fewer per run (issue #12's
start-up; ``python benchmarks/bench_scale.py --only startup-instructions``). Only
``__init__``, which differs per record, is still generated. ``dataclasses.fields``,
``replace``, ``is_dataclass``, pickling and copying work as before.
"""

from __future__ import annotations

from dataclasses import FrozenInstanceError, fields
from typing import Any

_INIT_FIELDS: dict[type, frozenset[str]] = {}


def _init_fields(cls: type) -> frozenset[str]:
    """The fields a record's generated ``__init__`` assigns (those with ``init=True``)."""
    names = _INIT_FIELDS.get(cls)
    if names is None:
        names = _INIT_FIELDS[cls] = frozenset(f.name for f in fields(cls) if f.init)
    return names


class Record:
    """Base of an immutable record, ``@dataclass(eq=False, repr=False) class R(Record)``.

    Every field ``__init__`` takes is assigned once, by the generated ``__init__``
    (``__post_init__`` sets derived fields with ``object.__setattr__``, as in a frozen
    dataclass); after that no field can be assigned, no attribute added and none deleted:
    :class:`dataclasses.FrozenInstanceError`, as for ``frozen=True``. Equality is identity
    (``eq=False``): records hold arrays, which compare element by element.
    """

    __slots__ = ()

    def __setattr__(self, name: str, value: Any) -> None:
        # Only __init__'s own assignments pass: a field it takes, not yet set.
        if name in self.__dict__ or name not in _init_fields(type(self)):
            raise FrozenInstanceError(f"cannot assign to field {name!r}")
        object.__setattr__(self, name, value)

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
