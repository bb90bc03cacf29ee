"""odinc._record: records behave as the frozen dataclasses they replace.

The oracle is the standard library itself: each record class is compared with the same
fields declared ``@dataclass(frozen=True, eq=False)`` or ``@dataclass(frozen=True)``.
"""

import copy
import dataclasses
import pickle
from dataclasses import FrozenInstanceError, dataclass, field

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from odinc._record import Record, ValueRecord, record


@record
class Rec(Record):
    a: float
    b: tuple = ()
    hidden: str = field(default="x", repr=False)
    derived: float = field(init=False, default=0.0)

    def __post_init__(self):
        object.__setattr__(self, "derived", 2.0 * self.a)


@dataclass(frozen=True, eq=False)
class Std:
    a: float
    b: tuple = ()
    hidden: str = field(default="x", repr=False)
    derived: float = field(init=False, default=0.0)

    def __post_init__(self):
        object.__setattr__(self, "derived", 2.0 * self.a)


@record
class Val(ValueRecord):
    x: int
    y: str = "y"
    ignored: int = field(default=0, compare=False)


@dataclass(frozen=True)
class StdVal:
    x: int
    y: str = "y"
    ignored: int = field(default=0, compare=False)


def test_repr_is_the_dataclass_repr():
    assert repr(Rec(1.5, (1, 2))).replace("Rec(", "") == repr(Std(1.5, (1, 2))).replace("Std(", "")
    assert repr(Rec(1.5)) == "Rec(a=1.5, b=(), derived=3.0)"


@pytest.mark.parametrize("cls", [Rec, Std])
def test_immutable_like_frozen(cls):
    r = cls(1.0)
    for name in ("a", "b", "hidden", "derived"):
        with pytest.raises(FrozenInstanceError):
            setattr(r, name, 5)
        with pytest.raises(FrozenInstanceError):
            delattr(r, name)
    if cls is Rec:  # stricter than frozen=True's: no attribute bolted on
        with pytest.raises(FrozenInstanceError):
            r.other = 1
    assert (r.a, r.b, r.hidden, r.derived) == (1.0, (), "x", 2.0)


def test_no_field_assigned_after_construction():
    """Neither a field ``__init__`` does not take (init=False with a class default, never
    in the instance) nor a ClassVar name can be assigned later, as with frozen=True."""
    from typing import ClassVar

    @record
    class Lazy(Record):
        a: float
        b: int = field(init=False, default=0)
        C: ClassVar[int] = 1

    r = Lazy(1.0)
    for name in ("a", "b", "C"):
        with pytest.raises(FrozenInstanceError):
            setattr(r, name, 5)
    assert (r.a, r.b, Lazy.C) == (1.0, 0, 1)


def test_identity_equality_and_hash():
    a, b = Rec(1.0), Rec(1.0)
    assert a != b and hash(a) != hash(b) and len({a, a, b}) == 2 and [a].index(a) == 0


@given(st.integers(), st.text(max_size=5), st.integers(), st.integers(), st.text(max_size=5),
       st.integers())
def test_value_equality_and_hash_are_the_dataclass_ones(x1, y1, i1, x2, y2, i2):
    ours = Val(x1, y1, i1), Val(x2, y2, i2)
    std = StdVal(x1, y1, i1), StdVal(x2, y2, i2)
    assert (ours[0] == ours[1]) == (std[0] == std[1])
    assert hash(ours[0]) == hash(std[0])  # both hash (x, y)
    assert ours[0] != std[0] and ours[0].__eq__(1) is NotImplemented


def test_dataclass_helpers_pickle_and_copy():
    r = Rec(1.0, (np.arange(3.0),))
    assert dataclasses.is_dataclass(r)
    assert [f.name for f in dataclasses.fields(r)] == ["a", "b", "hidden", "derived"]
    s = dataclasses.replace(r, a=4.0)
    assert (s.a, s.derived, r.a) == (4.0, 8.0, 1.0)
    for c in (pickle.loads(pickle.dumps(r)), copy.copy(r), copy.deepcopy(r)):
        assert type(c) is Rec and c.a == 1.0 and c.derived == 2.0
        np.testing.assert_array_equal(c.b[0], r.b[0])
        with pytest.raises(FrozenInstanceError):
            c.a = 3.0
    assert pickle.loads(pickle.dumps(Val(3))) == Val(3)


def test_odinc_records_are_records():
    """Every dataclass of odinc is a Record (or a ValueRecord): none is left ``frozen=True``
    (each of those costs the start-up ~2 M more instructions), and none is mutable but
    survey_size's private accumulator."""
    import importlib
    import pkgutil

    import odinc

    seen = 0
    for info in pkgutil.walk_packages(odinc.__path__, "odinc."):
        if info.name.endswith("__main__") or info.name.startswith("odinc.report.plots"):
            continue
        mod = importlib.import_module(info.name)
        for obj in vars(mod).values():
            if isinstance(obj, type) and obj.__module__ == info.name and dataclasses.is_dataclass(obj):
                if obj.__name__ == "_Tally":  # survey_size's accumulator: mutable on purpose
                    continue
                seen += 1
                params = obj.__dataclass_params__  # type: ignore[attr-defined]
                assert issubclass(obj, Record), obj
                assert not params.frozen and not params.repr and not params.eq, obj
                assert not params.init, obj  # @record's __init__, not a compiled one
    assert seen > 40


@record
class Many(Record):
    a: float
    b: int
    c: str = "c"
    d: list = field(default_factory=list)
    e: list = field(init=False, default_factory=lambda: [1])
    f: int = field(init=False, default=7)
    g: str = "g"  # a parameter after the fields __init__ does not take


@dataclass(frozen=True, eq=False)
class StdMany:
    a: float
    b: int
    c: str = "c"
    d: list = field(default_factory=list)
    e: list = field(init=False, default_factory=lambda: [1])
    f: int = field(init=False, default=7)
    g: str = "g"  # a parameter after the fields __init__ does not take


_CALLS = [((), {}), ((1.0,), {}), ((1.0, 2), {}), ((1.0, 2, "x", [3]), {}),
          ((1.0, 2, "x", [3], 5), {}), ((), {"b": 2, "a": 1.0}), ((1.0,), {"a": 2.0}),
          ((1.0,), {"z": 1}), ((), {"c": "x"}), ((1.0, 2), {"e": [2]}), ((), {"d": [1], "b": 2, "a": 0.5}),
          ((1.0, 2, "x", [3], 5, 6, 7), {}), ((1.0, 2, "x", [3], 5), {"zz": 1}),
          ((1.0, 2, "x", [3], 5), {"a": 1}), ((1.0, 2, "x", [3], 5), {"d": [1]})]


@pytest.mark.parametrize(("args", "kwargs"), _CALLS)
def test_init_is_the_dataclass_init(args, kwargs):
    """@record's __init__ binds arguments as the generated one: the same fields (and their
    order in ``vars``) for every call that works, the same TypeError message (up to the
    class's name) for every call that does not."""

    def call(cls):
        try:
            return cls(*args, **kwargs), None
        except TypeError as exc:
            return None, str(exc).replace(cls.__qualname__, "C")

    ours, ours_error = call(Many)
    std, std_error = call(StdMany)
    assert ours_error == std_error
    if std is not None:  # the same fields, set in the same order (factories included)
        assert vars(ours) == vars(std) and list(vars(ours)) == list(vars(std))
        assert ours.d is not Many(1.0, 2).d  # a factory per instance


def test_single_field_and_no_field_records():
    @record
    class One(Record):
        x: int

    @record
    class Empty(Record):
        pass

    @dataclass(frozen=True, eq=False)
    class StdOne:
        x: int

    for args in ((), (1,), (1, 2)):
        got = []
        for cls in (One, StdOne):
            try:
                got.append(vars(cls(*args)))
            except TypeError as exc:
                got.append(str(exc).replace(cls.__qualname__, "C"))
        assert got[0] == got[1]
    assert vars(Empty()) == {}
    with pytest.raises(TypeError, match=r"takes 1 positional argument but 2 were given"):
        Empty(1)


def test_record_refuses_what_its_init_does_not_make():
    from dataclasses import InitVar

    with pytest.raises(TypeError, match="keyword-only and InitVar fields are not supported"):
        @record
        class KwOnly(Record):
            a: int = field(kw_only=True, default=1)
    with pytest.raises(TypeError, match="keyword-only and InitVar fields are not supported"):
        @record
        class WithInitVar(Record):
            a: int
            scale: InitVar[float] = 1.0


def test_record_checks_what_dataclass_checks():
    with pytest.raises(TypeError, match="non-default argument 'b' follows default argument"):
        @record
        class Bad(Record):
            a: int = 0
            b: int
    with pytest.raises(TypeError, match="not a subclass"):
        @record
        class Plain:
            a: int


def test_an_array_field_is_held_read_only_and_the_callers_stays_as_it_was():
    """A writeable array given to a field is held as a read-only view of it (no copy): the
    record's cannot be changed in place; the caller's array is not frozen behind its back.
    A read-only one is held as given."""
    given = np.arange(3.0)
    r = Rec(given)
    assert not r.a.flags.writeable and np.shares_memory(r.a, given) and given.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        r.a[0] = 9.0
    frozen = np.zeros(2)
    frozen.flags.writeable = False
    assert Rec(frozen).a is frozen


def test_a_compiled_missions_arrays_cannot_be_changed_in_place():
    """Through odinc.api, a compiled plan's leg start, its flows' vectors and the schedule's
    plateaus were writeable: setting a start position to 100 m changed the next flight's
    final error from 0.0765 m to 1.0765 m (found by an attack)."""
    from conftest import PAPER

    from odinc import api

    c = api.compile_mission(api.load_mission(PAPER / "example1-surge.yaml").mission)
    leg = c.plan.legs[0]
    for array in (leg.start_position_m, leg.start_rotation, leg.flows[0].vector,
                  c.schedule.plateaus[0].wrench, c.schedule.t_s):
        with pytest.raises(ValueError, match="read-only"):
            array[...] = 100.0
